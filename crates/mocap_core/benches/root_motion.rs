//! Cost of the root-motion solver per actor per frame, next to the body solve it follows.
//!
//! The bundled CMU clip (994 frames) is solved once as the thesis' ten sensors would
//! measure it (perfect readings: the body solver fills hips, spine, neck and feet); the
//! bench then runs, over the whole clip, the body fill alone (the baseline, measured in
//! the same run) and the body fill followed by [`RootMotion::apply`]. It prints the root
//! solver's own cost per frame and its ratio to the body fill. Goal: ≤ 5 µs per actor
//! per frame.

mod common;

use common::{Comparison, against_body_fill, cmu_clip, fill_all, thesis10};
use mocap_core::glam::Quat;
use mocap_core::solve::{RootMotion, RootMotionSettings, fill_body};
use std::hint::black_box;

fn main() {
    let (skeleton, clip) = cmu_clip();
    let measured = thesis10(&skeleton, clip.poses().iter().copied(), || Quat::IDENTITY);
    let frame_time = clip.frame_time();
    let fill_all = || fill_all(&skeleton, &measured);
    let with_root = |root: &mut RootMotion| {
        for (k, m) in measured.iter().enumerate() {
            let mut body = fill_body(&skeleton, *black_box(m));
            root.apply(k as f64 * frame_time, &mut body);
            black_box(&body);
        }
    };
    let new_root = || RootMotion::new(&skeleton, RootMotionSettings::default());
    against_body_fill(
        &Comparison {
            group: "root_motion",
            run: "body fill + root motion",
            samples: None,
            measure_seconds: 3,
            summary_seconds: 2,
            frames: measured.len(),
            frames_note: "",
            with: "with root motion",
            solver: "root motion",
            goal_us: 5.0,
        },
        &mut || fill_all(),
        &mut || with_root(&mut new_root()),
    );
}
