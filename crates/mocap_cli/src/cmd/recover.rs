//! `mocap recover JOURNAL --out take.bvh`: the BVH of a take whose recording was cut short
//! (crash, power loss, kill), from its journal. The journal is left in place; remove it
//! once the BVH is checked.

use clap::Args;
use mocap_record::{Tail, recover};
use std::path::PathBuf;

/// Arguments of `mocap recover`.
#[derive(Args, Debug)]
pub struct RecoverArgs {
    /// The journal of the unfinished take (`TAKE.bvh.journal`).
    journal: PathBuf,
    /// The take to write: BVH, or glTF binary (skeleton, animation and the mannequin
    /// mesh) when it ends in `.glb`; `-` writes the BVH to standard output.
    #[arg(long)]
    out: PathBuf,
    /// Replace the output if it exists (by default an existing file is never overwritten).
    #[arg(long)]
    force: bool,
}

/// Runs `mocap recover`.
pub fn run(args: RecoverArgs) -> anyhow::Result<()> {
    crate::cmd::end_cleanly_on_interrupt();
    // `-` is standard output (crate::cmd::OutputTarget).
    let target = crate::cmd::OutputTarget::of(&args.out);
    let r = recover(&args.journal, &target.path, target.existing(args.force))?;
    target.say(format_args!(
        "recovered {} frames at {} fps ({:.2} s) into {}",
        r.frames,
        r.fps,
        r.frames.saturating_sub(1) as f64 / r.fps,
        target.name()
    ));
    if r.still_recording {
        // A record being written is no damage: the recording is still going.
        eprintln!(
            "warning: a recording is still writing this journal: this is the take so far (the recording writes the whole take when it ends, and removes the journal)"
        );
    } else {
        // A recording refuses a journal that is there (an unfinished take), so say whose
        // it is to remove.
        eprintln!(
            "note: the journal {} stays: remove it once the take is checked (a recording to the same take refuses to start while it is there)",
            args.journal.display()
        );
        match r.tail {
            None => {}
            Some(Tail::Truncated { bytes }) => eprintln!(
                "note: the journal's last record was cut short ({bytes} bytes ignored): the recording stopped mid-write"
            ),
            Some(Tail::Damaged { offset }) => eprintln!(
                "warning: the journal is damaged at byte {offset} of its records; the frames before it were recovered"
            ),
        }
    }
    Ok(())
}
