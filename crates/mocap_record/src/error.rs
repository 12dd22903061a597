//! What can go wrong while recording, recovering and re-solving, worded for the person
//! who has to act on it.

use std::io;
use std::path::PathBuf;
use std::sync::Arc;

/// A journal or raw take that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// Reading failed.
    #[error("read failed: {0}")]
    Io(#[from] io::Error),
    /// The file does not start with the expected magic line.
    #[error("this is not a {what} (it does not start with the expected header line)")]
    NotThisKind {
        /// `"recording journal"`, `"raw take"`.
        what: &'static str,
    },
    /// A version this build does not read.
    #[error("{what} version {found} is not supported (this build reads version {supported})")]
    Version {
        /// The kind of file.
        what: &'static str,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        supported: u32,
    },
    /// A bad header line.
    #[error("header line {line}: {message}")]
    Header {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A required header line is missing.
    #[error("the header has no `{key}` line")]
    MissingKey {
        /// The key.
        key: String,
    },
    /// A record that passed its checksum but does not make sense.
    #[error("record {index}: {message}")]
    BadRecord {
        /// 0-based record index.
        index: u64,
        /// What is wrong.
        message: String,
    },
}

/// Why a recording, recovery or re-solve failed.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RecordError {
    /// Settings that cannot work.
    #[error("invalid recording settings: {0}")]
    Settings(String),
    /// Calibrating again from a raw take's poses failed (the poses were not held when
    /// the capture was timed).
    #[error(
        "the recalibration failed: {reason} (the T-pose capture was timed {countdown} s after the raw take's first sample; `--countdown` moves it, and a take of `mocap record --simulate` has its poses at 1.9 s)"
    )]
    Recalibration {
        /// Why.
        reason: String,
        /// The countdown to the T-pose capture, seconds.
        countdown: f64,
    },
    /// Input and output paths that would lose data (one file named twice, an existing
    /// file that may not be replaced).
    #[error(transparent)]
    Paths(#[from] crate::files::PathError),
    /// A file could not be created (unwritable directory, missing directory, disk full).
    #[error("cannot create {}: {error}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: Arc<io::Error>,
    },
    /// Writing the journal (or raw take) failed mid-take: the recording stopped.
    #[error(
        "recording stopped: cannot write {}: {error}. The {frames_safe} frames written before the failure are safe in {}; free some space and run `mocap recover {} --out TAKE.bvh`",
        path.display(),
        journal.display(),
        journal.display()
    )]
    Write {
        /// The file that failed.
        path: PathBuf,
        /// The OS error.
        error: Arc<io::Error>,
        /// Frames safely in the journal.
        frames_safe: u64,
        /// The journal holding them.
        journal: PathBuf,
    },
    /// Writing the final BVH (or `.glb`) failed; the journal is kept.
    #[error(
        "cannot write {}: {error}. The take is safe in {}; run `mocap recover {} --out TAKE.bvh`",
        finalise_target(path),
        journal.display(),
        journal.display()
    )]
    Finalise {
        /// The BVH or `.glb`.
        path: PathBuf,
        /// The OS error.
        error: Arc<io::Error>,
        /// The journal that still holds the take.
        journal: PathBuf,
    },
    /// The take cannot be written as a glTF binary (a number too large for it, or more
    /// than 4 GiB).
    #[error("cannot write the glTF file {}: {error}", path.display())]
    Glb {
        /// The `.glb`.
        path: PathBuf,
        /// Why.
        error: crate::gltf_out::GlbError,
    },
    /// A journal or raw take could not be read.
    #[error("{}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        error: Arc<FormatError>,
    },
    /// Frames were due but no calibration was ever given.
    #[error("no calibration was given, so no frame could be solved")]
    NoCalibration,
    /// The take ended before its first frame.
    #[error("the take has no frames (it ended before frame 0 at {take_start:.3} s)")]
    Empty {
        /// Time of frame 0, seconds.
        take_start: f64,
    },
    /// A journal or raw take is damaged before the records of its first frame: reading
    /// stopped at the damage, so nothing was made of it.
    #[error(
        "`{}` is damaged at byte {offset} of its records, before frame 0 at {take_start:.3} s: no frame could be made (reading stops at a damaged record)",
        path.display()
    )]
    DamagedBeforeFrames {
        /// The file.
        path: PathBuf,
        /// Offset of the damaged record from the start of the records.
        offset: u64,
        /// Time of frame 0, seconds.
        take_start: f64,
    },
    /// The background writer died (a bug): the journal keeps what it wrote.
    #[error("the recorder's writer thread ended unexpectedly; the journal keeps what it wrote")]
    WriterGone,
    /// The writer thread panicked (a bug); the journal keeps what it wrote.
    #[error(
        "the recorder's writer thread failed: {reason}. The frames written so far are in {}; run `mocap recover {} --out TAKE.bvh`",
        journal.display(),
        journal.display()
    )]
    WriterPanicked {
        /// The panic message.
        reason: String,
        /// The journal.
        journal: PathBuf,
    },
    /// The writer made no progress for the stop timeout (a stalled disk); it goes on in
    /// the background and the journal keeps what it wrote.
    #[error(
        "the recorder wrote nothing for {seconds} s while finishing the take (is the disk stalled?); the journal {} keeps the take",
        journal.display()
    )]
    StopTimedOut {
        /// The timeout.
        seconds: f64,
        /// The journal.
        journal: PathBuf,
    },
}

impl RecordError {
    pub(crate) fn create(path: impl Into<PathBuf>, source: io::Error) -> Self {
        RecordError::Create {
            path: path.into(),
            error: Arc::new(source),
        }
    }

    /// A journal or raw take at `path` that yields no frame: damaged before them (when
    /// reading stopped at a damaged record, `tail`), else simply empty.
    pub(crate) fn no_frames(
        path: &std::path::Path,
        tail: Option<crate::record::Tail>,
        take_start: f64,
    ) -> Self {
        match tail {
            Some(crate::record::Tail::Damaged { offset }) => RecordError::DamagedBeforeFrames {
                path: path.to_owned(),
                offset,
                take_start,
            },
            _ => RecordError::Empty { take_start },
        }
    }

    pub(crate) fn read(path: impl Into<PathBuf>, source: FormatError) -> Self {
        RecordError::Read {
            path: path.into(),
            error: Arc::new(source),
        }
    }
}

/// What [`RecordError::Finalise`] could not write: "the BVH out.bvh", or "the BVH to
/// standard output".
fn finalise_target(path: &std::path::Path) -> String {
    let role = crate::recover::take_role(path);
    if crate::files::is_standard_output(path) {
        format!("{role} to {}", crate::files::STANDARD_OUTPUT)
    } else {
        format!("{role} {}", path.display())
    }
}
