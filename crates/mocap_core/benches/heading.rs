//! Cost of the heading corrector per actor per frame, next to the body solve it precedes.
//!
//! The bundled CMU clip, looped for 60 s at 100 frames per second (so the corrector is
//! past its 30 s learning phase for half the run, with every hinge, posture and rest
//! observation and a fit solve every 0.1 s), measured as the thesis' ten sensors would
//! (perfect readings). The bench runs over those frames the body fill alone (the
//! baseline, measured in the same run) and the corrector followed by the body fill, and
//! prints the corrector's own cost per frame and its ratio to the body fill. Goal: ≤ 5 µs
//! per actor per frame for ten sensors.

mod common;

use common::{Comparison, against_body_fill, cmu_clip, fill_all, thesis10};
use mocap_core::glam::Quat;
use mocap_core::sim::looped_clip_pose;
use mocap_core::solve::{HeadingCorrector, HeadingSettings, fill_body};
use std::hint::black_box;

const FPS: f64 = 100.0;

fn main() {
    let (skeleton, clip) = cmu_clip();
    let poses = (0..(60.0 * FPS) as usize).map(|k| looped_clip_pose(&clip, k as f64 / FPS));
    let measured = thesis10(&skeleton, poses, || Quat::IDENTITY);
    let fill_all = || fill_all(&skeleton, &measured);
    let with_heading = || {
        let mut heading = HeadingCorrector::new(&skeleton, HeadingSettings::default());
        for (k, m) in measured.iter().enumerate() {
            let mut m = *black_box(m);
            heading.apply(k as f64 / FPS, &mut m);
            black_box(fill_body(&skeleton, m));
        }
    };
    against_body_fill(
        &Comparison {
            group: "heading",
            run: "heading correction + body fill",
            samples: Some(10),
            measure_seconds: 5,
            summary_seconds: 3,
            frames: measured.len(),
            frames_note: ", ten sensors",
            with: "with heading correction",
            solver: "heading correction",
            goal_us: 5.0,
        },
        &mut || fill_all(),
        &mut || with_heading(),
    );
}
