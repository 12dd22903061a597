//! The caller's side of a recording: cheap, allocation-free pushes on the application
//! thread; everything else (resampling, solving, disk I/O) on the writer thread.
//!
//! ```no_run
//! use mocap_record::{Recorder, RecorderEvent, RecorderSettings};
//! # fn demo(skeleton: mocap_core::skeleton::Skeleton, calibration: mocap_core::solve::Calibration,
//! #         key: mocap_core::solve::SensorKey, q: mocap_core::glam::Quat) -> Result<(), mocap_record::RecordError> {
//! let mut settings = RecorderSettings::new("take.bvh", skeleton, 0.0);
//! settings.calibration = Some(calibration);
//! let mut recorder = Recorder::start(settings)?;
//! // Every app frame: every new reading with its sensor timestamp, then one send.
//! recorder.push(key, 0.004, q);
//! recorder.end_frame();
//! while let Some(event) = recorder.poll_event() {
//!     if let RecorderEvent::Failed(e) = event { eprintln!("{e}"); }
//! }
//! recorder.stop(None); // returns at once; `Finished` arrives when the BVH is written
//! # Ok(()) }
//! ```

use crate::error::RecordError;
use crate::files::{Existing, Output, check_paths};
use crate::writer::{self, Message, Shared};
use crate::{DEFAULT_FPS, MAX_FPS, MIN_FPS};
use crossbeam_channel::{Receiver, Sender, TrySendError};
use mocap_core::bvh::EulerOrder;
use mocap_core::glam::Quat;
use mocap_core::sample::DecodedSample;
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{Calibration, HeadingSettings, RootMotionSettings, SensorKey};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How a take is recorded.
#[derive(Clone, Debug)]
pub struct RecorderSettings {
    /// The BVH to write (atomically, when the take ends).
    pub bvh: PathBuf,
    /// Whether an existing BVH (and raw take) may be replaced. Default: refuse, checked
    /// before the take starts and again when the BVH is written.
    pub existing: Existing,
    /// The journal; default: the BVH path with `.journal` appended. Must not exist yet
    /// (an existing one belongs to a take that was never finished: recover it first).
    pub journal: Option<PathBuf>,
    /// Also write the raw take here.
    pub raw: Option<PathBuf>,
    /// Output frame rate, frames per second, in [1, 240]. Default 100.
    pub fps: f64,
    /// Rotation channel order of every joint. Default ZXY.
    pub order: EulerOrder,
    /// The skeleton to record (the canonical humanoid scaled to the actor).
    pub skeleton: Skeleton,
    /// Time of frame 0 on the readings' clock, seconds.
    pub take_start: f64,
    /// The calibration to solve with; can also be given later with
    /// [`Recorder::set_calibration`] (frames wait for it).
    pub calibration: Option<Calibration>,
    /// End the take by itself after this many frames.
    pub frame_limit: Option<u64>,
    /// How long a frame waits for a lagging sensor before it holds its last value,
    /// seconds. Default 0.25.
    pub max_latency: f64,
    /// How often the journal is handed to the OS, at most 1 s. Default 250 ms.
    pub flush_interval: Duration,
    /// Batches ([`Recorder::end_frame`] calls) that may wait for the writer before new
    /// ones are dropped (and counted). Default 4096 (45 s at 90 frames per second).
    pub queue_capacity: usize,
    /// How long [`Recorder::finish`] and dropping the recorder wait for the writer to
    /// finish the BVH before they give up ([`RecordError::StopTimedOut`]; the writer goes
    /// on in the background). Default 60 s.
    pub stop_timeout: Duration,
    /// Root motion: floor contact (default) or the hips held at their rest position.
    pub root_motion: RootMotionSettings,
    /// Heading correction: from the body's constraints (default) or off.
    pub heading: HeadingSettings,
}

impl RecorderSettings {
    /// Defaults (100 fps, ZXY, journal beside the BVH, no raw take) for a take written to
    /// `bvh` on `skeleton`, frame 0 at `take_start` seconds.
    pub fn new(bvh: impl Into<PathBuf>, skeleton: Skeleton, take_start: f64) -> Self {
        RecorderSettings {
            bvh: bvh.into(),
            existing: Existing::Refuse,
            journal: None,
            raw: None,
            fps: DEFAULT_FPS,
            order: EulerOrder::ZXY,
            skeleton,
            take_start,
            calibration: None,
            frame_limit: None,
            max_latency: 0.25,
            flush_interval: Duration::from_millis(250),
            queue_capacity: 4096,
            stop_timeout: Duration::from_secs(60),
            root_motion: RootMotionSettings::default(),
            heading: HeadingSettings::default(),
        }
    }

    /// The journal path in use.
    pub fn journal_path(&self) -> PathBuf {
        self.journal.clone().unwrap_or_else(|| {
            let mut p = self.bvh.clone().into_os_string();
            p.push(".journal");
            PathBuf::from(p)
        })
    }

    /// Checks the output paths (and `more_outputs`, e.g. a take on another skeleton)
    /// against each other and against `inputs` (role, path): no two name one file, no
    /// existing output is replaced without [`RecorderSettings::existing`].
    /// [`Recorder::start`] does this without the extras; call it first to fail before a
    /// calibration rather than after.
    pub fn check_paths(
        &self,
        inputs: &[(&str, &std::path::Path)],
        more_outputs: &[Output<'_>],
    ) -> Result<(), RecordError> {
        let journal = self.journal_path();
        let mut outputs = vec![
            Output {
                role: "the BVH",
                path: &self.bvh,
                existing: Some(self.existing),
            },
            // An existing journal is an unfinished take: the writer refuses it with advice.
            Output {
                role: "the journal",
                path: &journal,
                existing: None,
            },
        ];
        if let Some(raw) = &self.raw {
            outputs.push(Output {
                role: "the raw take",
                path: raw,
                existing: Some(self.existing),
            });
        }
        outputs.extend_from_slice(more_outputs);
        check_paths(inputs, &outputs)?;
        Ok(())
    }

    fn check(&self) -> Result<(), RecordError> {
        let bad = |m: String| Err(RecordError::Settings(m));
        if !(self.fps.is_finite() && (MIN_FPS..=MAX_FPS).contains(&self.fps)) {
            return bad(format!(
                "the frame rate must be between {MIN_FPS} and {MAX_FPS} fps, got {}",
                self.fps
            ));
        }
        if !self.take_start.is_finite() {
            return bad(format!(
                "take_start must be finite, got {}",
                self.take_start
            ));
        }
        if !(self.max_latency.is_finite() && self.max_latency >= 0.0) {
            return bad(format!(
                "max_latency must be non-negative seconds, got {}",
                self.max_latency
            ));
        }
        if self.flush_interval.is_zero() || self.flush_interval > Duration::from_secs(1) {
            return bad("the flush interval must be between 0 and 1 s".into());
        }
        if self.bvh.as_os_str().is_empty() || self.bvh.file_name().is_none() {
            return bad(format!("`{}` is not a file path", self.bvh.display()));
        }
        if self.frame_limit == Some(0) {
            return bad("a frame limit of 0 records nothing".into());
        }
        if self.stop_timeout.is_zero() {
            return bad("the stop timeout must be positive".into());
        }
        self.check_paths(&[], &[])
    }
}

/// One timestamped reading, as queued for the writer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Reading {
    pub key: SensorKey,
    pub time: f64,
    pub orientation: Quat,
    pub sample: Option<DecodedSample>,
}

/// What the writer reports.
#[derive(Clone, Debug)]
pub enum RecorderEvent {
    /// The journal (and raw take) exist and recording runs.
    Started {
        /// The journal.
        journal: PathBuf,
    },
    /// Recording stopped with an error; what was recorded is in the journal (the error
    /// says where and how to recover it).
    Failed(RecordError),
    /// The BVH is written and the journal removed.
    Finished(TakeSummary),
}

/// A finished take.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeSummary {
    /// The BVH written.
    pub bvh: PathBuf,
    /// The raw take written, if any.
    pub raw: Option<PathBuf>,
    /// Frames in the BVH.
    pub frames: u64,
    /// Its frame rate.
    pub fps: f64,
    /// Readings dropped because the writer fell behind.
    pub dropped_readings: u64,
}

/// Counters, readable at any time without blocking.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Progress {
    /// Frames solved and appended to the journal.
    pub frames: u64,
    /// Frames handed to the OS (survive a crash of the application).
    pub frames_safe: u64,
    /// Readings the writer received.
    pub readings: u64,
    /// Readings dropped because the writer fell behind (its queue was full).
    pub dropped_readings: u64,
    /// Whether the writer has stopped (finished or failed).
    pub stopped: bool,
}

/// A running recording. See the [module docs](self).
pub struct Recorder {
    batch: Vec<Reading>,
    tx: Sender<Message>,
    spare: Receiver<Vec<Reading>>,
    events: Receiver<RecorderEvent>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    journal: PathBuf,
    stop_timeout: Duration,
    stopped: bool,
    dropped: u64,
    finished: Option<Result<TakeSummary, RecordError>>,
}

impl Recorder {
    /// Checks `settings` and starts the writer thread, which creates the journal (and raw
    /// take) and reports [`RecorderEvent::Started`] or [`RecorderEvent::Failed`]. No file
    /// is touched on the calling thread.
    pub fn start(settings: RecorderSettings) -> Result<Recorder, RecordError> {
        settings.check()?;
        let (tx, rx) = crossbeam_channel::bounded(settings.queue_capacity.max(1));
        let (spare_tx, spare) = crossbeam_channel::bounded(16);
        let (event_tx, events) = crossbeam_channel::unbounded();
        let shared = Arc::new(Shared::default());
        let (journal, stop_timeout) = (settings.journal_path(), settings.stop_timeout);
        let thread = writer::spawn(settings, rx, spare_tx, event_tx, shared.clone())?;
        Ok(Recorder {
            batch: Vec::with_capacity(64),
            tx,
            spare,
            events,
            shared,
            thread: Some(thread),
            journal,
            stop_timeout,
            stopped: false,
            dropped: 0,
            finished: None,
        })
    }

    /// Queues a reading (`sensor → sensor-world`) taken at `time` seconds. Call for every
    /// new reading, in time order per sensor; sent with the next [`Recorder::end_frame`].
    pub fn push(&mut self, key: SensorKey, time: f64, orientation: Quat) {
        self.batch.push(Reading {
            key,
            time,
            orientation,
            sample: None,
        });
    }

    /// Like [`Recorder::push`], also keeping the decoded sample for the raw take (raw IMU
    /// payloads are stored with `orientation`, the host filter's output). Status samples
    /// go to the raw take only.
    pub fn push_sample(
        &mut self,
        key: SensorKey,
        time: f64,
        orientation: Quat,
        sample: &DecodedSample,
    ) {
        self.batch.push(Reading {
            key,
            time,
            orientation,
            sample: Some(*sample),
        });
    }

    /// Uses `calibration` for frames at or after `from` seconds (a new calibration or a
    /// heading reset during the take). Sends what was pushed so far first.
    pub fn set_calibration(&mut self, calibration: Calibration, from: f64) {
        self.end_frame();
        self.send(Message::Calibration(calibration, from));
    }

    /// Hands the readings pushed since the last call to the writer (one channel send).
    /// Call once per application frame.
    pub fn end_frame(&mut self) {
        if self.batch.is_empty() || self.stopped {
            self.batch.clear();
            return;
        }
        let next = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(64));
        let batch = std::mem::replace(&mut self.batch, next);
        let n = batch.len() as u64;
        match self.tx.try_send(Message::Readings(batch)) {
            Ok(()) => {}
            Err(TrySendError::Full(Message::Readings(b)))
            | Err(TrySendError::Disconnected(Message::Readings(b))) => {
                self.dropped += n;
                self.shared.dropped.fetch_add(n, Ordering::Relaxed);
                self.batch = b;
                self.batch.clear();
            }
            Err(_) => {}
        }
    }

    /// Batches handed over and not yet taken by the writer. A producer that is not bound
    /// to real time (a simulation run as fast as possible) waits while this is high
    /// instead of outrunning the writer, which would drop readings.
    pub fn queued(&self) -> usize {
        self.tx.len()
    }

    fn send(&mut self, m: Message) {
        // Control messages are rare; if the queue is full, wait for room rather than lose them.
        let _ = self.tx.send_timeout(m, Duration::from_secs(1));
    }

    /// Counters for a progress display.
    pub fn progress(&self) -> Progress {
        self.shared.progress()
    }

    /// The next event from the writer, if any (never blocks). A writer that ended without
    /// saying how is reported once as [`RecorderEvent::Failed`] with
    /// [`RecordError::WriterGone`], so a caller never waits for an outcome that cannot come.
    pub fn poll_event(&mut self) -> Option<RecorderEvent> {
        match self.events.try_recv() {
            Ok(e) => {
                self.note(&e);
                Some(e)
            }
            Err(crossbeam_channel::TryRecvError::Disconnected) if self.finished.is_none() => {
                let e = RecorderEvent::Failed(RecordError::WriterGone);
                self.note(&e);
                Some(e)
            }
            Err(_) => None,
        }
    }

    fn note(&mut self, e: &RecorderEvent) {
        match e {
            RecorderEvent::Failed(err) => self.finished = Some(Err(err.clone())),
            RecorderEvent::Finished(s) => self.finished = Some(Ok(s.clone())),
            RecorderEvent::Started { .. } => {}
        }
    }

    /// Ends the take: frames up to `end` seconds (default: the newest reading) are
    /// written, the BVH is finalised and the journal removed, all on the writer thread;
    /// this returns at once. [`RecorderEvent::Finished`] (or `Failed`) follows. The stop
    /// request is never lost, even when the writer's queue is full: the writer sees it as
    /// soon as it has written what was queued before it.
    pub fn stop(&mut self, end: Option<f64>) {
        if self.stopped {
            return;
        }
        self.end_frame();
        self.shared.request_stop(end);
        // Wakes a writer waiting for readings; when the queue is full the flag suffices.
        let _ = self.tx.try_send(Message::Stop { end });
        self.stopped = true;
    }

    /// Blocks until the writer has started (journal created) or failed.
    pub fn wait_started(&mut self) -> Result<(), RecordError> {
        match self.events.recv() {
            Ok(e) => {
                self.note(&e);
                match e {
                    RecorderEvent::Failed(err) => Err(err),
                    _ => Ok(()),
                }
            }
            Err(_) => Err(RecordError::WriterGone),
        }
    }

    /// Stops (if not yet stopped) and blocks until the BVH is written, at most
    /// [`RecorderSettings::stop_timeout`].
    pub fn finish(mut self) -> Result<TakeSummary, RecordError> {
        self.stop(None);
        self.join(Some(self.stop_timeout))
    }

    /// Blocks until the writer ends by itself (frame limit reached, or failure) or after
    /// [`Recorder::stop`], and returns the outcome. Without a stop or a frame limit this
    /// waits as long as the take goes on.
    pub fn wait(mut self) -> Result<TakeSummary, RecordError> {
        self.join(None)
    }

    /// Waits for the writer's final event (at most `timeout`), then for its thread.
    fn join(&mut self, timeout: Option<Duration>) -> Result<TakeSummary, RecordError> {
        let deadline = timeout.map(|t| Instant::now() + t);
        while self.finished.is_none() {
            let event = match deadline {
                Some(d) => self
                    .events
                    .recv_timeout(d.saturating_duration_since(Instant::now()))
                    .map_err(|e| e.is_timeout()),
                None => self.events.recv().map_err(|_| false),
            };
            match event {
                Ok(e) => self.note(&e),
                // Timed out: the writer goes on in the background, detached.
                Err(true) => {
                    self.thread = None;
                    return Err(RecordError::StopTimedOut {
                        seconds: timeout.unwrap_or_default().as_secs_f64(),
                        journal: self.journal.clone(),
                    });
                }
                // The writer ended without a final event.
                Err(false) => break,
            }
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.finished
            .clone()
            .unwrap_or(Err(RecordError::WriterGone))
    }
}

impl Drop for Recorder {
    /// Stops the take and waits for the BVH to be written, at most
    /// [`RecorderSettings::stop_timeout`].
    fn drop(&mut self) {
        self.stop(None);
        if self.thread.is_some() {
            let _ = self.join(Some(self.stop_timeout));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_writer_panic_becomes_a_failure_event_naming_the_journal() {
        let dir = std::env::temp_dir().join(format!("mocap_writer_panic_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let mut recorder =
            Recorder::start(RecorderSettings::new(dir.join("t.bvh"), skeleton, 0.0)).unwrap();
        recorder.wait_started().unwrap();
        recorder.shared.panic_next.store(true, Ordering::Relaxed);
        let key = SensorKey {
            link: 0,
            id: mocap_core::sample::SensorId(b'm'),
        };
        recorder.push(key, 0.0, Quat::IDENTITY);
        recorder.end_frame();
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        let event = loop {
            if let Some(e) = recorder.poll_event() {
                break e;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "no event after the panic"
            );
            std::thread::sleep(Duration::from_millis(5));
        };
        let RecorderEvent::Failed(err @ RecordError::WriterPanicked { .. }) = event else {
            panic!("expected WriterPanicked, got {event:?}");
        };
        assert!(err.to_string().contains("injected writer panic"), "{err}");
        assert!(err.to_string().contains("t.bvh.journal"), "{err}");
        assert!(recorder.progress().stopped);
        drop(recorder);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_recorder_can_live_in_an_ecs_resource() {
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<Recorder>();
        send_sync::<RecorderEvent>();
        send_sync::<RecordError>();
    }
}
