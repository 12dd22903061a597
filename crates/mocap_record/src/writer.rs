//! The writer thread: receives readings, resamples and solves frames
//! ([`FrameSampler`]), appends them to the journal (and samples to the raw take), hands
//! both to the OS every flush interval and syncs them to disk about once a second. On a
//! normal stop it writes the take from the journal atomically (BVH, or glTF binary for a
//! `.glb` path) and removes the journal. On
//! a write error it stops, keeps the journal and reports how many frames are safe. A panic
//! (a bug) is caught and reported as [`RecordError::WriterPanicked`], never a silent end.

use crate::error::RecordError;
use crate::files::{AtomicFile, Existing, sync_dir};
use crate::header::TakeLayout;
use crate::journal::{self, FrameRecords};
use crate::raw::{self, RawSample};
use crate::sampler::FrameSampler;
use crate::settings::{Progress, Reading, RecorderEvent, RecorderSettings, TakeSummary};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};
use mocap_core::fusion::gyro_clipped;
use mocap_core::sample::Payload;
use mocap_core::solve::Calibration;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a take whose journal already exists is told.
pub(crate) const UNFINISHED_JOURNAL: &str = "a journal of an unfinished take is already there: recover it with `mocap recover` or remove it";

/// How often written data is forced to the disk (not only to the OS).
const SYNC_INTERVAL: Duration = Duration::from_secs(1);

/// What the caller sends.
pub(crate) enum Message {
    Readings(Vec<Reading>),
    Calibration(Calibration, f64),
    Stop { end: Option<f64> },
}

/// Counters shared with the caller.
#[derive(Default)]
pub(crate) struct Shared {
    frames: AtomicU64,
    frames_safe: AtomicU64,
    readings: AtomicU64,
    pub dropped: AtomicU64,
    /// Frames the finish has gone through (read back from the journal, written to the
    /// take): while it grows, the writer is not stalled.
    pub finishing: AtomicU64,
    stopped: AtomicBool,
    /// A stop asked for by the caller (with its end time), seen even when the `Stop`
    /// message could not be queued.
    stop: Mutex<Option<Option<f64>>>,
    /// Tests only: the writer panics at its next batch of readings.
    #[cfg(test)]
    pub panic_next: AtomicBool,
}

impl Shared {
    pub fn request_stop(&self, end: Option<f64>) {
        if let Ok(mut s) = self.stop.lock() {
            s.get_or_insert(end);
        }
    }

    fn stop_requested(&self) -> Option<Option<f64>> {
        self.stop.lock().ok().and_then(|s| *s)
    }

    pub fn progress(&self) -> Progress {
        Progress {
            frames: self.frames.load(Ordering::Relaxed),
            frames_safe: self.frames_safe.load(Ordering::Relaxed),
            readings: self.readings.load(Ordering::Relaxed),
            dropped_readings: self.dropped.load(Ordering::Relaxed),
            stopped: self.stopped.load(Ordering::Relaxed),
        }
    }
}

pub(crate) fn spawn(
    settings: RecorderSettings,
    rx: Receiver<Message>,
    spare: Sender<Vec<Reading>>,
    events: Sender<RecorderEvent>,
    shared: Arc<Shared>,
) -> Result<JoinHandle<()>, RecordError> {
    std::thread::Builder::new()
        .name("mocap-recorder".into())
        .spawn(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run(&settings, &rx, &spare, &events, &shared)
            }))
            .unwrap_or_else(|panic| {
                Err(RecordError::WriterPanicked {
                    reason: mocap_core::panic_message::panic_message(&*panic),
                    journal: settings.journal_path(),
                })
            });
            shared.stopped.store(true, Ordering::Relaxed);
            let _ = events.send(match outcome {
                Ok(summary) => RecorderEvent::Finished(summary),
                Err(e) => RecorderEvent::Failed(e),
            });
        })
        .map_err(|e| RecordError::Settings(format!("cannot start the writer thread: {e}")))
}

/// A file being appended to, with its path for messages.
struct Sink {
    path: PathBuf,
    out: BufWriter<File>,
}

impl Sink {
    /// Creates `path`; with `exists` (what to tell the user when it is already there) it
    /// must not exist, else it is truncated.
    fn create(path: &Path, exists: Option<&str>) -> Result<Sink, RecordError> {
        let mut o = OpenOptions::new();
        o.write(true);
        if exists.is_some() {
            o.create_new(true);
        } else {
            o.create(true).truncate(true);
        }
        let file = o.open(path).map_err(|e| {
            if let (io::ErrorKind::AlreadyExists, Some(hint)) = (e.kind(), exists) {
                RecordError::create(path, io::Error::new(e.kind(), hint.to_owned()))
            } else {
                RecordError::create(path, e)
            }
        })?;
        Ok(Sink {
            path: path.to_owned(),
            out: BufWriter::with_capacity(1 << 16, file),
        })
    }
}

/// `fdatasync`, except that files which cannot be synced (a pipe, a terminal: `EINVAL`)
/// are not an error: there is no disk to sync to.
fn sync_data(file: &File) -> io::Result<()> {
    match file.sync_data() {
        Err(e) if e.kind() == io::ErrorKind::InvalidInput => Ok(()),
        other => other,
    }
}

struct Writer<'a> {
    settings: &'a RecorderSettings,
    journal_path: PathBuf,
    journal: Sink,
    raw: Option<Sink>,
    frames: FrameRecords,
    sampler: FrameSampler,
    shared: &'a Shared,
    appended: u64,
    safe: u64,
    /// Journal bytes given to the `BufWriter` (header included) and the fixed sizes that
    /// turn bytes the OS has into whole frames.
    journal_bytes: u64,
    header_len: u64,
    record_len: u64,
    raw_body: Vec<u8>,
    raw_out: Vec<u8>,
    last_flush: Instant,
    last_sync: Instant,
}

fn run(
    settings: &RecorderSettings,
    rx: &Receiver<Message>,
    spare: &Sender<Vec<Reading>>,
    events: &Sender<RecorderEvent>,
    shared: &Shared,
) -> Result<TakeSummary, RecordError> {
    let mut w = Writer::open(settings, shared)?;
    let _ = events.send(RecorderEvent::Started {
        journal: w.journal_path.clone(),
    });
    let mut end = None;
    loop {
        if w.sampler.done() {
            break;
        }
        if let Some(e) = shared.stop_requested()
            && rx.is_empty()
        {
            end = Some(e);
            break;
        }
        let wait = settings
            .flush_interval
            .saturating_sub(w.last_flush.elapsed());
        match rx.recv_timeout(wait) {
            Ok(Message::Readings(mut batch)) => {
                #[cfg(test)]
                if shared.panic_next.load(Ordering::Relaxed) {
                    panic!("injected writer panic");
                }
                w.readings(&batch)?;
                batch.clear();
                let _ = spare.try_send(batch);
            }
            Ok(Message::Calibration(c, from)) => w.calibration(c, from)?,
            Ok(Message::Stop { end: e }) => {
                end = Some(e);
                break;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        w.flush_if_due()?;
    }
    w.finish(end.flatten())
}

impl<'a> Writer<'a> {
    fn open(settings: &'a RecorderSettings, shared: &'a Shared) -> Result<Writer<'a>, RecordError> {
        let layout = TakeLayout {
            skeleton: settings.skeleton.clone(),
            fps: settings.fps,
            order: settings.order,
            take_start: settings.take_start,
        };
        // Fail now, not at the end of the take, if the BVH's directory is not writable or
        // the BVH exists and may not be replaced (the probe is removed when dropped).
        drop(
            AtomicFile::create(&settings.bvh, settings.existing)
                .map_err(|e| RecordError::create(&settings.bvh, e))?,
        );

        let journal_path = settings.journal_path();
        let mut journal = Sink::create(&journal_path, Some(UNFINISHED_JOURNAL))?;
        // Held while the take is written, so `recover` can tell a journal that is still
        // being written (best effort: a file system without locks just does not say).
        let _ = journal.out.get_ref().try_lock();
        let header_failed = |path: &Path, e| RecordError::create(path, e);
        let header = journal::header_bytes(&layout);
        if let Err(e) = journal
            .out
            .write_all(&header)
            .and_then(|()| journal.out.flush())
        {
            drop(journal);
            let _ = std::fs::remove_file(&journal_path);
            return Err(header_failed(&journal_path, e));
        }
        let raw = match &settings.raw {
            Some(path) => {
                let exists = (settings.existing == Existing::Refuse)
                    .then_some("it already exists (allow replacing it, or choose another name)");
                let created = Sink::create(path, exists).and_then(|mut sink| {
                    sink.out
                        .write_all(&raw::header_bytes(
                            &layout,
                            settings.calibration.as_ref(),
                            (settings.host_filter, &settings.host_filter_overrides),
                        ))
                        .and_then(|()| sink.out.flush())
                        .map_err(|e| header_failed(path, e))?;
                    Ok(sink)
                });
                match created {
                    Ok(sink) => Some(sink),
                    Err(e) => {
                        // Nothing was recorded: leave no journal that looks unfinished.
                        drop(journal);
                        let _ = std::fs::remove_file(&journal_path);
                        return Err(e);
                    }
                }
            }
            None => None,
        };
        let mut sampler = FrameSampler::new(
            settings.skeleton.clone(),
            settings.fps,
            settings.take_start,
            settings.max_latency,
        )
        .with_frame_limit(settings.frame_limit)
        .with_root_motion(settings.root_motion)
        .with_heading(settings.heading)
        .with_acceleration_tilt(
            settings
                .acceleration_tilt
                .then(|| (settings.host_filter, settings.host_filter_overrides.clone())),
        );
        if let Some(c) = &settings.calibration {
            sampler.set_calibration(c.clone(), f64::NEG_INFINITY);
        }
        let now = Instant::now();
        Ok(Writer {
            frames: FrameRecords::new(&layout),
            settings,
            journal_path,
            journal,
            raw,
            sampler,
            shared,
            appended: 0,
            safe: 0,
            journal_bytes: header.len() as u64,
            header_len: header.len() as u64,
            record_len: journal::record_len(&layout),
            raw_body: Vec::new(),
            raw_out: Vec::new(),
            last_flush: now,
            last_sync: now,
        })
    }

    /// Whole frames the OS has: everything given to the journal's buffer minus what is
    /// still in it (a failed write leaves the unwritten bytes there).
    fn note_safe(&mut self) {
        let in_os = self.journal_bytes - self.journal.out.buffer().len() as u64;
        self.safe = in_os.saturating_sub(self.header_len) / self.record_len;
        self.shared.frames_safe.store(self.safe, Ordering::Relaxed);
    }

    fn write_error(&mut self, path: &Path, e: io::Error) -> RecordError {
        // Another file failed (the raw take): the journal's buffered frames can still
        // reach its file, and then the count told is what the journal really holds.
        if path != self.journal_path {
            let _ = self.journal.out.flush();
        }
        self.note_safe();
        RecordError::Write {
            path: path.to_owned(),
            error: Arc::new(e),
            frames_safe: self.safe,
            journal: self.journal_path.clone(),
        }
    }

    fn readings(&mut self, batch: &[Reading]) -> Result<(), RecordError> {
        self.shared
            .readings
            .fetch_add(batch.len() as u64, Ordering::Relaxed);
        for r in batch {
            let status = matches!(r.sample.map(|s| s.payload), Some(Payload::Status(_)));
            if let (Some(raw), Some(sample)) = (&mut self.raw, r.sample) {
                self.raw_out.clear();
                raw::encode_sample(
                    &RawSample {
                        key: r.key,
                        time: r.time,
                        sample,
                        orientation: (!status).then_some(r.orientation),
                    },
                    &mut self.raw_body,
                    &mut self.raw_out,
                );
                if let Err(e) = raw.out.write_all(&self.raw_out) {
                    let path = raw.path.clone();
                    return Err(self.write_error(&path, e));
                }
            }
            if !status {
                self.sampler.push(r.key, r.time, r.orientation);
            }
            if let Some(sample) = r.sample
                && let Payload::Raw(imu) = sample.payload
            {
                self.sampler
                    .push_specific_force(r.key, r.time, r.orientation, imu.accel);
                if gyro_clipped(&imu) {
                    self.sampler.heading_lost(r.key, r.time);
                }
            }
        }
        self.emit_ready()
    }

    fn calibration(&mut self, c: Calibration, from: f64) -> Result<(), RecordError> {
        if let Some(raw) = &mut self.raw {
            self.raw_out.clear();
            raw::encode_calibration(from, &c, &mut self.raw_out);
            if let Err(e) = raw.out.write_all(&self.raw_out) {
                let path = raw.path.clone();
                return Err(self.write_error(&path, e));
            }
        }
        self.sampler.set_calibration(c, from);
        self.emit_ready()
    }

    fn emit_ready(&mut self) -> Result<(), RecordError> {
        let mut failed = None;
        let (frames, journal, appended) = (&mut self.frames, &mut self.journal, &mut self.appended);
        let bytes = &mut self.journal_bytes;
        let record_len = self.record_len;
        self.sampler.drain_ready(|k, pose| {
            if failed.is_none() {
                match frames.write(k, pose, &mut journal.out) {
                    Ok(()) => {
                        *appended += 1;
                        *bytes += record_len;
                    }
                    Err(e) => failed = Some(e),
                }
            }
        });
        self.shared.frames.store(self.appended, Ordering::Relaxed);
        match failed {
            Some(e) => Err(self.write_error(&self.journal_path.clone(), e)),
            None => {
                self.note_safe();
                Ok(())
            }
        }
    }

    fn flush_if_due(&mut self) -> Result<(), RecordError> {
        if self.last_flush.elapsed() < self.settings.flush_interval {
            return Ok(());
        }
        self.flush(self.last_sync.elapsed() >= SYNC_INTERVAL)
    }

    /// Hands buffered bytes to the OS; with `sync`, also to the disk.
    fn flush(&mut self, sync: bool) -> Result<(), RecordError> {
        self.last_flush = Instant::now();
        let appended = self.appended;
        if let Err(e) = self.journal.out.flush() {
            return Err(self.write_error(&self.journal_path.clone(), e));
        }
        debug_assert_eq!(
            self.journal_bytes,
            self.header_len + appended * self.record_len
        );
        self.note_safe();
        if let Some(raw) = &mut self.raw
            && let Err(e) = raw.out.flush()
        {
            let path = raw.path.clone();
            return Err(self.write_error(&path, e));
        }
        if sync {
            self.last_sync = Instant::now();
            if let Err(e) = sync_data(self.journal.out.get_ref()) {
                return Err(self.write_error(&self.journal_path.clone(), e));
            }
            if let Some(raw) = &self.raw
                && let Err(e) = sync_data(raw.out.get_ref())
            {
                return Err(self.write_error(&raw.path.clone(), e));
            }
        }
        Ok(())
    }

    /// Writes the last frames, the BVH (from the journal) and the raw take's end record.
    fn finish(mut self, end: Option<f64>) -> Result<TakeSummary, RecordError> {
        if !self.sampler.done() {
            if !self.sampler.has_calibration() && self.sampler.newest() >= self.settings.take_start
            {
                return Err(RecordError::NoCalibration);
            }
            let end = end.unwrap_or(self.sampler.newest());
            let mut failed = None;
            let (frames, journal, appended) =
                (&mut self.frames, &mut self.journal, &mut self.appended);
            let bytes = &mut self.journal_bytes;
            let record_len = self.record_len;
            self.sampler.drain_until(end, |k, pose| {
                if failed.is_none() {
                    match frames.write(k, pose, &mut journal.out) {
                        Ok(()) => {
                            *appended += 1;
                            *bytes += record_len;
                        }
                        Err(e) => failed = Some(e),
                    }
                }
            });
            self.shared.frames.store(self.appended, Ordering::Relaxed);
            if let Some(e) = failed {
                return Err(self.write_error(&self.journal_path.clone(), e));
            }
        }
        let frames = self.appended;
        if let Some(raw) = &mut self.raw {
            self.raw_out.clear();
            let last = self.sampler.frame_time(frames.saturating_sub(1));
            raw::encode_end(last, frames, &mut self.raw_out);
            if let Err(e) = raw.out.write_all(&self.raw_out) {
                let path = raw.path.clone();
                return Err(self.write_error(&path, e));
            }
        }
        // Each step of the finish counts as progress, as does every frame it goes
        // through (the syncs of a long take can take a while on a slow disk).
        self.shared.finishing.fetch_add(1, Ordering::Relaxed);
        self.flush(true)?;
        self.shared.finishing.fetch_add(1, Ordering::Relaxed);
        if frames == 0 {
            return Err(RecordError::Empty {
                take_start: self.settings.take_start,
            });
        }
        crate::recover::journal_to_take(
            &self.journal_path,
            &self.settings.bvh,
            self.settings.existing,
            Some(frames),
            &self.settings.glb,
            Some(&self.shared.finishing),
        )
        .map_err(|e| match e {
            RecordError::Create { error, .. } => RecordError::Finalise {
                path: self.settings.bvh.clone(),
                error,
                journal: self.journal_path.clone(),
            },
            RecordError::Glb { error, .. } => RecordError::Finalise {
                path: self.settings.bvh.clone(),
                error: Arc::new(io::Error::other(error.to_string())),
                journal: self.journal_path.clone(),
            },
            other => other,
        })?;
        drop(self.journal);
        let _ = std::fs::remove_file(&self.journal_path);
        sync_dir(&self.journal_path);
        Ok(TakeSummary {
            bvh: self.settings.bvh.clone(),
            raw: self.settings.raw.clone(),
            frames,
            fps: self.settings.fps,
            dropped_readings: self.shared.dropped.load(Ordering::Relaxed),
        })
    }
}
