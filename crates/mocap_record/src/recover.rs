//! Turning a journal into a BVH: after a crash (`mocap recover`), and at every normal
//! stop (the recorder writes its BVH this way too, so both paths are the same code).
//!
//! Two passes over the journal: the first counts the intact frames (stopping quietly at a
//! cut or damaged last record), the second streams them into the BVH, which is written
//! atomically. Memory use does not grow with the take's length.

use crate::bvh_out::{self, AtomicWriteError};
use crate::error::{FormatError, RecordError};
use crate::files::{Existing, Output, check_paths};
use crate::journal::JournalReader;
use crate::record::Tail;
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
}

/// Writes the BVH of the take in `journal` to `out` (atomically). The journal is left as
/// it is. `out` must not be the journal, and an existing `out` is replaced only with
/// [`Existing::Replace`].
pub fn recover(journal: &Path, out: &Path, existing: Existing) -> Result<Recovered, RecordError> {
    check_paths(
        &[("journal", journal)],
        &[Output {
            role: "the BVH",
            path: out,
            existing: Some(existing),
        }],
    )?;
    journal_to_bvh(journal, out, existing, None)
}

/// [`recover`] without the path check, optionally checking that the journal holds
/// `expected` frames.
pub(crate) fn journal_to_bvh(
    journal: &Path,
    out: &Path,
    existing: Existing,
    expected: Option<u64>,
) -> Result<Recovered, RecordError> {
    let read_err = |e: FormatError| RecordError::read(journal, e);
    let mut counter = JournalReader::open(journal).map_err(read_err)?;
    while counter.next_frame().map_err(read_err)?.is_some() {}
    let frames = counter.frames_read();
    let tail = counter.tail();
    let layout = counter.layout().clone();
    if frames == 0 {
        return Err(RecordError::Empty {
            take_start: layout.take_start,
        });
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
    let poses = (0..frames).map(|i| match reader.next_frame() {
        Ok(Some(p)) => Ok(p),
        Ok(None) => Err(FormatError::BadRecord {
            index: i,
            message: "the journal changed while it was read".into(),
        }),
        Err(e) => Err(e),
    });
    bvh_out::write_atomically(
        out,
        existing,
        &layout.skeleton,
        layout.order,
        layout.fps,
        frames,
        poses,
    )
    .map_err(|e| match e {
        AtomicWriteError::Io(io) => RecordError::create(out, io),
        AtomicWriteError::Source(f) => read_err(f),
    })?;
    Ok(Recovered {
        frames,
        fps: layout.fps,
        take_start: layout.take_start,
        tail,
    })
}
