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

use common::{cmu_clip, fill_all, per_frame_us, thesis10, verdict};
use criterion::Criterion;
use mocap_core::glam::Quat;
use mocap_core::sim::looped_clip_pose;
use mocap_core::skeleton::{Joint, SensorPreset};
use mocap_core::solve::{AccelerationTilt, fill_body};
use std::hint::black_box;
use std::time::Duration;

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
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    let mut group = c.benchmark_group("acceleration_tilt");
    group.bench_function("body fill (baseline)", |b| b.iter(fill_all));
    group.bench_function("acceleration tilt + body fill", |b| b.iter(with_tilt));
    group.finish();
    c.final_summary();

    // The same two loops, timed side by side for the summary.
    let base = per_frame_us(measured.len(), 3, &mut || fill_all());
    let both = per_frame_us(measured.len(), 3, &mut || with_tilt());
    let own = both - base;
    println!(
        "\nper actor per frame ({} frames, ten sensors): body fill {base:.2} µs, with the \
         acceleration tilt {both:.2} µs; acceleration tilt {own:.2} µs = {:.2}x the body fill \
         (goal <= 5 µs: {})",
        measured.len(),
        own / base,
        verdict(own, 5.0)
    );
}
