//! Cost of taking raw sensors' acceleration tilt out, per actor per frame, next to the
//! body fill it comes with.
//!
//! The bundled CMU clip, looped for 60 s at 100 frames per second, measured as the thesis'
//! ten sensors would (perfect readings), every segment tracked as a raw sensor's. The
//! bench runs over those frames the body fill alone (the baseline, measured in the same
//! run) and the tilt's correction, the body fill and the tilt's observation of the filled
//! body (what the frame sampler and the plugin do per frame), and prints the tilt's own
//! cost per frame and its ratio to the body fill. Goal: ≤ 5 µs per actor per frame for
//! ten sensors (the budget the other per-frame solvers have).

mod common;

use common::{Comparison, against_body_fill, cmu_clip, fill_all, thesis10};
use mocap_core::glam::Quat;
use mocap_core::sim::looped_clip_pose;
use mocap_core::skeleton::{Joint, SensorPreset};
use mocap_core::solve::{AccelerationTilt, fill_body};
use std::hint::black_box;

const FPS: f64 = 100.0;

fn main() {
    let (skeleton, clip) = cmu_clip();
    let poses = (0..(60.0 * FPS) as usize).map(|k| looped_clip_pose(&clip, k as f64 / FPS));
    let measured = thesis10(&skeleton, poses, || Quat::IDENTITY);
    let fill_all = || fill_all(&skeleton, &measured);
    let joints: Vec<Joint> = SensorPreset::Thesis10
        .sites()
        .iter()
        .map(|s| s.joint)
        .collect();
    assert_eq!(joints.len(), 10);
    let with_tilt = || {
        let mut tilt = AccelerationTilt::new(&skeleton, 3.0);
        for &j in &joints {
            tilt.track(j);
        }
        for (k, m) in measured.iter().enumerate() {
            let mut m = *black_box(m);
            tilt.correct(&mut m, |_| Some(0.0));
            let body = fill_body(&skeleton, m);
            tilt.observe(k as f64 / FPS, &body);
            black_box(body);
        }
    };
    against_body_fill(
        &Comparison {
            group: "acceleration_tilt",
            run: "acceleration tilt + body fill",
            samples: Some(10),
            measure_seconds: 5,
            summary_seconds: 3,
            frames: measured.len(),
            frames_note: ", ten sensors",
            with: "with the acceleration tilt",
            solver: "acceleration tilt",
            goal_us: 5.0,
        },
        &mut || fill_all(),
        &mut || with_tilt(),
    );
}
