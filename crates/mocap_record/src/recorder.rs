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
use crate::settings::Reading;
pub use crate::settings::{Progress, RecorderEvent, RecorderSettings, TakeSummary};
use crate::writer::{self, Message, Shared};
use crossbeam_channel::{Receiver, Sender, TrySendError};
use mocap_core::glam::Quat;
use mocap_core::sample::DecodedSample;
use mocap_core::solve::{Calibration, SensorKey};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

    /// Stops (if not yet stopped) and blocks until the BVH is written, giving up when the
    /// writer makes no progress for [`RecorderSettings::stop_timeout`].
    pub fn finish(mut self) -> Result<TakeSummary, RecordError> {
        self.stop(None);
        self.join(Some(self.stop_timeout))
    }

    /// [`Recorder::finish`] for a recorder its owner cannot give up (one held in a
    /// component that is being despawned): stops, blocks until the BVH is written (giving
    /// up after [`RecorderSettings::stop_timeout`] without progress) and returns the
    /// outcome; a second call
    /// returns the same outcome at once.
    pub fn finish_in_place(&mut self) -> Result<TakeSummary, RecordError> {
        self.stop(None);
        self.join(Some(self.stop_timeout))
    }

    /// Blocks until the writer ends by itself (frame limit reached, or failure) or after
    /// [`Recorder::stop`], and returns the outcome. Without a stop or a frame limit this
    /// waits as long as the take goes on.
    pub fn wait(mut self) -> Result<TakeSummary, RecordError> {
        self.join(None)
    }

    /// Waits for the writer's final event (giving up when it has not moved for `timeout`),
    /// then for its thread.
    fn join(&mut self, timeout: Option<Duration>) -> Result<TakeSummary, RecordError> {
        // The writer is looked at ten times per timeout: while it goes through frames
        // (a long take's BVH being written) the wait starts again, so it gives up about
        // `timeout` after the writer last moved.
        let mut deadline = timeout.map(|t| Instant::now() + t);
        let look = timeout.map(|t| (t / 10).max(Duration::from_millis(1)));
        let mut finishing = self.shared.finishing.load(Ordering::Relaxed);
        while self.finished.is_none() {
            let event = match (deadline, look) {
                (Some(d), Some(look)) => self
                    .events
                    .recv_timeout(d.saturating_duration_since(Instant::now()).min(look))
                    .map_err(|e| e.is_timeout()),
                _ => self.events.recv().map_err(|_| false),
            };
            match event {
                Ok(e) => self.note(&e),
                Err(true) => {
                    let now = self.shared.finishing.load(Ordering::Relaxed);
                    if now != finishing {
                        finishing = now;
                        deadline = timeout.map(|t| Instant::now() + t);
                    } else if deadline.is_some_and(|d| Instant::now() >= d) {
                        // Stalled: the writer goes on in the background, detached.
                        self.thread = None;
                        return Err(RecordError::StopTimedOut {
                            seconds: timeout.unwrap_or_default().as_secs_f64(),
                            journal: self.journal.clone(),
                        });
                    }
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
    /// Stops the take and waits for the BVH to be written, giving up when the writer
    /// makes no progress for [`RecorderSettings::stop_timeout`].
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
    use mocap_core::skeleton::Skeleton;

    /// A recorder whose writer is `writer`, given the shared counters and the event
    /// sender (the real writer's thread stands in for by a test's own).
    fn with_writer(
        stop_timeout: Duration,
        writer: impl FnOnce(Arc<Shared>, crossbeam_channel::Sender<RecorderEvent>) + Send + 'static,
    ) -> Recorder {
        let (tx, _rx) = crossbeam_channel::bounded(4);
        let (_spare_tx, spare) = crossbeam_channel::bounded(1);
        let (event_tx, events) = crossbeam_channel::unbounded();
        let shared = Arc::new(Shared::default());
        let s = shared.clone();
        Recorder {
            batch: Vec::new(),
            tx,
            spare,
            events,
            shared,
            thread: Some(std::thread::spawn(move || writer(s, event_tx))),
            journal: PathBuf::from("take.bvh.journal"),
            stop_timeout,
            stopped: false,
            dropped: 0,
            finished: None,
        }
    }

    #[test]
    fn a_long_finish_that_moves_is_waited_for_and_a_stalled_one_is_not() {
        let summary = TakeSummary {
            bvh: PathBuf::from("take.bvh"),
            raw: None,
            frames: 3000,
            fps: 100.0,
            dropped_readings: 0,
        };
        // Writing the take for 1.5 s, five times the stop timeout, a frame every 2 ms.
        let done = summary.clone();
        let moving = with_writer(Duration::from_millis(300), move |shared, events| {
            for _ in 0..750 {
                shared.finishing.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(2));
            }
            let _ = events.send(RecorderEvent::Finished(done));
        });
        assert_eq!(moving.finish().unwrap(), summary);
        // The same wait with nothing moving: given up after the timeout.
        let stalled = with_writer(Duration::from_millis(300), move |_, events| {
            std::thread::sleep(Duration::from_millis(2000));
            let _ = events.send(RecorderEvent::Finished(summary));
        });
        let started = Instant::now();
        let err = stalled.finish().unwrap_err();
        assert!(matches!(err, RecordError::StopTimedOut { .. }), "{err}");
        assert!(started.elapsed() < Duration::from_millis(1500));
    }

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
