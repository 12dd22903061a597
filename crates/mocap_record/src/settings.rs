//! What a take is made of and what it reports: [`RecorderSettings`] going in, the
//! readings the caller queues, [`RecorderEvent`]s, [`TakeSummary`] and [`Progress`]
//! coming out. Both sides of a recording use these types: the caller's
//! [`Recorder`](crate::Recorder) and the writer thread; keeping them here makes the
//! dependency one-way (recorder → writer → settings) instead of the two modules using
//! each other.

use crate::error::RecordError;
use crate::files::{Existing, Output, check_paths};
use crate::gltf_out::GlbOptions;
use crate::{DEFAULT_FPS, MAX_FPS, MIN_FPS};
use mocap_core::bvh::EulerOrder;
use mocap_core::fusion::FilterKind;
use mocap_core::glam::Quat;
use mocap_core::sample::DecodedSample;
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{Calibration, HeadingSettings, RootMotionSettings, SensorKey};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How a take is recorded.
#[derive(Clone, Debug)]
pub struct RecorderSettings {
    /// The take to write (atomically, when the take ends): a BVH, or a glTF binary
    /// ([`crate::gltf_out`]) when the path ends in `.glb` (any case).
    pub bvh: PathBuf,
    /// How a `.glb` take is written (units, mannequin or not); unused for a BVH.
    /// Default: metres, with the mannequin.
    pub glb: GlbOptions,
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
    /// [`Recorder::set_calibration`](crate::Recorder::set_calibration) (frames wait for it).
    pub calibration: Option<Calibration>,
    /// End the take by itself after this many frames.
    pub frame_limit: Option<u64>,
    /// How long a frame waits for a lagging sensor before it holds its last value,
    /// seconds. Default 0.25.
    pub max_latency: f64,
    /// How often the journal is handed to the OS, at most 1 s. Default 250 ms.
    pub flush_interval: Duration,
    /// Batches ([`Recorder::end_frame`](crate::Recorder::end_frame) calls) that may wait for the writer before new
    /// ones are dropped (and counted). Default 4096 (45 s at 90 frames per second).
    pub queue_capacity: usize,
    /// How long [`Recorder::finish`](crate::Recorder::finish) and dropping the recorder
    /// wait for a writer that makes no progress before they give up
    /// ([`RecordError::StopTimedOut`]; the writer goes on in the background). A long
    /// take's BVH takes as long as it takes: the wait starts again whenever the writer has
    /// gone through more frames. Default 60 s.
    pub stop_timeout: Duration,
    /// Root motion: floor contact (default) or the hips held at their rest position.
    pub root_motion: RootMotionSettings,
    /// Heading correction: from the body's constraints (default) or off.
    pub heading: HeadingSettings,
    /// Raw sensors: take the tilt the body's own acceleration gives their host filter
    /// back out of their orientations ([`mocap_core::solve::AccelerationTilt`],
    /// docs/FUSION.md). Default on; it needs a filter whose accelerometer low-pass it
    /// knows ([`FilterKind::accelerometer_time_constant`]: the VQF).
    pub acceleration_tilt: bool,
    /// The host filter that fuses the raw sensors (what `acceleration_tilt` undoes
    /// depends on it). Default VQF; [`crate::TakeSession`] sets its own.
    pub host_filter: FilterKind,
    /// Sensors fused by another filter than `host_filter` (the plugin's per-sensor
    /// filters). Default none.
    pub host_filter_overrides: Vec<(SensorKey, FilterKind)>,
}

impl RecorderSettings {
    /// Defaults (100 fps, ZXY, journal beside the BVH, no raw take) for a take written to
    /// `bvh` on `skeleton`, frame 0 at `take_start` seconds.
    pub fn new(bvh: impl Into<PathBuf>, skeleton: Skeleton, take_start: f64) -> Self {
        RecorderSettings {
            bvh: bvh.into(),
            glb: GlbOptions::default(),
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
            acceleration_tilt: true,
            host_filter: FilterKind::default(),
            host_filter_overrides: Vec::new(),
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
    /// [`Recorder::start`](crate::Recorder::start) does this without the extras; call it first to fail before a
    /// calibration rather than after.
    pub fn check_paths(
        &self,
        inputs: &[(&str, &std::path::Path)],
        more_outputs: &[Output<'_>],
    ) -> Result<(), RecordError> {
        let journal = self.journal_path();
        let mut outputs = vec![
            Output {
                role: crate::recover::take_role(&self.bvh),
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
        // An existing journal is never replaced (the writer refuses it too): said now,
        // before anyone calibrates.
        if std::fs::symlink_metadata(&journal).is_ok() {
            let reason = existing_journal(&journal);
            return Err(RecordError::Paths(crate::files::PathError::Unusable {
                role: "the journal".to_owned(),
                path: journal,
                reason,
            }));
        }
        Ok(())
    }

    pub(crate) fn check(&self) -> Result<(), RecordError> {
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

/// What is at an existing journal path, said so the user knows what to do: a recording
/// writing it now, an unfinished take's journal, or something else (never replaced).
fn existing_journal(path: &Path) -> String {
    use std::io::Read;
    let Ok(mut file) = std::fs::File::open(path) else {
        return crate::writer::UNFINISHED_JOURNAL.to_owned();
    };
    if matches!(
        file.try_lock_shared(),
        Err(std::fs::TryLockError::WouldBlock)
    ) {
        return "a recording is writing this journal now: give this take another --out (or --journal)"
            .to_owned();
    }
    let magic = crate::journal::JOURNAL_MAGIC.as_bytes();
    let mut head = vec![0u8; magic.len()];
    let is_journal = file.read_exact(&mut head).is_ok() && head == magic;
    if is_journal {
        crate::writer::UNFINISHED_JOURNAL.to_owned()
    } else {
        "a file that is not a journal is already there (it is never replaced): choose another --out or --journal"
            .to_owned()
    }
}
