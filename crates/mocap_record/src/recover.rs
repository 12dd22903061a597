//! Turning a journal into a BVH or a glTF binary: after a crash (`mocap recover`), and at
//! every normal stop (the recorder writes its take this way too, so both paths are the
//! same code). The output's extension chooses the format: `.glb` (any case) is glTF
//! ([`crate::gltf_out`], with the mannequin), anything else BVH.
//!
//! Two passes over the journal: the first counts the intact frames (stopping quietly at a
//! cut or damaged last record), the second streams them into the BVH, which is written
//! atomically. Memory use does not grow with the take's length. A `.glb` holds each
//! channel's keys together, so its second pass gathers the poses in memory (about 370
//! bytes a frame, 130 MB for an hour at 100 fps) before the file is written atomically.

use crate::bvh_out::{self, AtomicWriteError};
use crate::error::{FormatError, RecordError};
use crate::files::{Existing, Output, check_paths};
use crate::gltf_out::{GlbOptions, is_glb_path, poses_to_glb};
use crate::journal::JournalReader;
use crate::record::Tail;
use mocap_core::bvh::EulerOrder;
use mocap_core::skeleton::{Pose, Skeleton};
use std::path::Path;

/// What [`recover`] made of a journal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recovered {
    /// Frames in the BVH.
    pub frames: u64,
    /// Its frame rate.
    pub fps: f64,
    /// Time of frame 0 on the recording's clock, seconds.
    pub take_start: f64,
    /// Why the journal's end was not clean (the process died mid-write), if it was not.
    pub tail: Option<Tail>,
    /// Whether a recording was still writing the journal (it holds the journal's lock):
    /// what was recovered is the take so far.
    pub still_recording: bool,
}

/// Writes the take in `journal` to `out` (atomically): a glTF binary with the mannequin
/// when `out` ends in `.glb` (any case), else a BVH. The journal is left as it is. `out`
/// must not be the journal, and an existing `out` is replaced only with
/// [`Existing::Replace`].
pub fn recover(journal: &Path, out: &Path, existing: Existing) -> Result<Recovered, RecordError> {
    check_paths(
        &[("journal", journal)],
        &[Output {
            role: take_role(out),
            path: out,
            existing: Some(existing),
        }],
    )?;
    journal_to_take(journal, out, existing, None, &GlbOptions::default(), None)
}

/// How messages name a take file: "the BVH", or "the glTF file" for a `.glb`.
pub(crate) fn take_role(out: &Path) -> &'static str {
    if is_glb_path(out) {
        "the glTF file"
    } else {
        "the BVH"
    }
}

/// [`recover`] without the path check, optionally checking that the journal holds
/// `expected` frames; `glb` applies when `out` is a `.glb`.
pub(crate) fn journal_to_take(
    journal: &Path,
    out: &Path,
    existing: Existing,
    expected: Option<u64>,
    glb: &GlbOptions,
    progress: Option<&std::sync::atomic::AtomicU64>,
) -> Result<Recovered, RecordError> {
    let step = || {
        if let Some(p) = progress {
            p.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let read_err = |e: FormatError| RecordError::read(journal, e);
    let mut counter = JournalReader::open(journal).map_err(read_err)?;
    while counter.next_frame().map_err(read_err)?.is_some() {
        step();
    }
    let frames = counter.frames_read();
    let tail = counter.tail();
    let layout = counter.layout().clone();
    if frames == 0 {
        return Err(RecordError::no_frames(journal, tail, layout.take_start));
    }
    if let Some(n) = expected
        && n != frames
    {
        return Err(read_err(FormatError::BadRecord {
            index: frames,
            message: format!("the journal holds {frames} frames, {n} were written"),
        }));
    }
    let mut reader = JournalReader::open(journal).map_err(read_err)?;
    let still_recording = std::fs::File::open(journal)
        .is_ok_and(|f| matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)));
    let recovered = Recovered {
        frames,
        fps: layout.fps,
        take_start: layout.take_start,
        tail,
        still_recording,
    };
    let poses = (0..frames).map(|i| match reader.next_frame() {
        Ok(Some(p)) => {
            step();
            Ok(p)
        }
        Ok(None) => Err(FormatError::BadRecord {
            index: i,
            message: "the journal changed while it was read".into(),
        }),
        Err(e) => Err(e),
    });
    let take = TakeOut {
        path: out,
        existing,
        order: layout.order,
        fps: layout.fps,
        frames,
        glb,
    };
    take.write(&layout.skeleton, journal, poses)?;
    Ok(recovered)
}

/// Where and how a take of poses is written: [`TakeOut::write`].
pub(crate) struct TakeOut<'a> {
    /// The output: a glTF binary when it ends in `.glb` (any case), else a BVH.
    pub path: &'a Path,
    pub existing: Existing,
    /// BVH rotation channels.
    pub order: EulerOrder,
    pub fps: f64,
    /// Frames the poses must make.
    pub frames: u64,
    /// For a `.glb`.
    pub glb: &'a GlbOptions,
}

impl TakeOut<'_> {
    /// Writes `poses` (of `skeleton`, read from `source`, which their errors name)
    /// atomically: a BVH streamed as they come, a `.glb` once all are gathered (it holds
    /// each channel's keys together). Fewer or more poses than `frames` is an error and
    /// writes nothing.
    pub(crate) fn write(
        &self,
        skeleton: &Skeleton,
        source: &Path,
        poses: impl Iterator<Item = Result<Pose, FormatError>>,
    ) -> Result<(), RecordError> {
        let out = self.path;
        if !is_glb_path(out) {
            return bvh_out::write_atomically(
                out,
                self.existing,
                skeleton,
                self.order,
                self.fps,
                self.frames,
                poses,
            )
            .map_err(|e| match e {
                AtomicWriteError::Io(io) => RecordError::create(out, io),
                AtomicWriteError::Source(f) => RecordError::read(source, f),
            });
        }
        let poses = poses
            .collect::<Result<Vec<_>, _>>()
            .map_err(|f| RecordError::read(source, f))?;
        if poses.len() as u64 != self.frames {
            return Err(RecordError::create(
                out,
                std::io::Error::other(format!(
                    "expected {} frames, got {}",
                    self.frames,
                    poses.len()
                )),
            ));
        }
        let bytes = poses_to_glb(skeleton, self.fps, &poses, self.glb).map_err(|error| {
            RecordError::Glb {
                path: out.to_owned(),
                error,
            }
        })?;
        crate::files::write_atomically(out, self.existing, &bytes)
            .map_err(|e| RecordError::create(out, e))
    }
}
