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

use common::{cmu_clip, fill_all, per_frame_us, thesis10, verdict};
use criterion::Criterion;
use mocap_core::glam::Quat;
use mocap_core::sim::looped_clip_pose;
use mocap_core::solve::{HeadingCorrector, HeadingSettings, fill_body};
use std::hint::black_box;
use std::time::Duration;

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
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    let mut group = c.benchmark_group("heading");
    group.bench_function("body fill (baseline)", |b| b.iter(fill_all));
    group.bench_function("heading correction + body fill", |b| b.iter(with_heading));
    group.finish();
    c.final_summary();

    // The same two loops, timed side by side for the summary.
    let base = per_frame_us(measured.len(), 3, &mut || fill_all());
    let both = per_frame_us(measured.len(), 3, &mut || with_heading());
    let own = both - base;
    println!(
        "\nper actor per frame ({} frames, ten sensors): body fill {base:.2} µs, with heading \
         correction {both:.2} µs; heading correction {own:.2} µs = {:.2}x the body fill \
         (goal <= 5 µs: {})",
        measured.len(),
        own / base,
        verdict(own, 5.0)
    );
}
