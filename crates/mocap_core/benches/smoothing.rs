//! Cost of smoothing a body's fused readings per frame, next to the body solve they feed.
//!
//! The bundled CMU clip for 60 s at 100 frames per second, measured as the thesis' ten
//! fused sensors would (each segment turned by the simulated DMP's 0.3° of white noise
//! per axis). The bench runs over those frames the body fill alone (the baseline,
//! measured in the same run) and the ten sensors' [`OrientationSmoother`]s followed by the
//! body fill, and prints the smoothing's own cost per frame and its ratio to the body
//! fill. Goal: ≤ 1 µs per actor per frame for ten sensors (a fifth of what the heading
//! corrector may cost).

mod common;

use common::{Comparison, against_body_fill, cmu_clip, fill_all, thesis10};
use mocap_core::fusion::smoothing::{OrientationSmoother, SmoothingSettings};
use mocap_core::glam::Quat;
use mocap_core::sim::{SimRng, looped_clip_pose};
use mocap_core::skeleton::Joint;
use mocap_core::solve::fill_body;
use std::hint::black_box;

const FPS: f64 = 100.0;

fn main() {
    let (skeleton, clip) = cmu_clip();
    let poses = (0..(60.0 * FPS) as usize).map(|k| looped_clip_pose(&clip, k as f64 / FPS));
    let mut rng = SimRng::new(1);
    let measured = thesis10(&skeleton, poses, || {
        Quat::from_scaled_axis(rng.normal_vec3(0.3f32.to_radians()))
    });
    let fill_all = || fill_all(&skeleton, &measured);
    let with_smoothing = || {
        let mut smoothers = [OrientationSmoother::new(SmoothingSettings::default()); Joint::COUNT];
        for (k, m) in measured.iter().enumerate() {
            let mut m = *black_box(m);
            for (q, s) in m.iter_mut().zip(&mut smoothers) {
                if let Some(q) = q {
                    *q = s.smooth(k as f64 / FPS, *q);
                }
            }
            black_box(fill_body(&skeleton, m));
        }
    };
    against_body_fill(
        &Comparison {
            group: "smoothing",
            run: "smoothing + body fill",
            samples: Some(10),
            measure_seconds: 5,
            summary_seconds: 3,
            frames: measured.len(),
            frames_note: ", ten sensors",
            with: "with smoothing",
            solver: "smoothing",
            goal_us: 1.0,
        },
        &mut || fill_all(),
        &mut || with_smoothing(),
    );
}
