//! Cost of the root-motion solver per actor per frame, next to the body solve it follows.
//!
//! The bundled CMU clip (994 frames) is solved once as the thesis' ten sensors would
//! measure it (perfect readings: the body solver fills hips, spine, neck and feet); the
//! bench then runs, over the whole clip, the body fill alone (the baseline, measured in
//! the same run) and the body fill followed by [`RootMotion::apply`]. It prints the root
//! solver's own cost per frame and its ratio to the body fill. Goal: ≤ 5 µs per actor
//! per frame.

mod common;

use common::{cmu_clip, fill_all, per_frame_us, thesis10, verdict};
use criterion::Criterion;
use mocap_core::glam::Quat;
use mocap_core::solve::{RootMotion, RootMotionSettings, fill_body};
use std::hint::black_box;
use std::time::Duration;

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
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(3));
    let mut group = c.benchmark_group("root_motion");
    group.bench_function("body fill (baseline)", |b| b.iter(fill_all));
    group.bench_function("body fill + root motion", |b| {
        b.iter(|| {
            with_root(&mut RootMotion::new(
                &skeleton,
                RootMotionSettings::default(),
            ))
        })
    });
    group.finish();
    c.final_summary();

    // The same two loops, timed side by side for the summary.
    let base = per_frame_us(measured.len(), 2, &mut || fill_all());
    let both = per_frame_us(measured.len(), 2, &mut || {
        with_root(&mut RootMotion::new(
            &skeleton,
            RootMotionSettings::default(),
        ))
    });
    let own = both - base;
    println!(
        "\nper actor per frame ({} frames): body fill {base:.2} µs, with root motion {both:.2} µs; \
         root motion {own:.2} µs = {:.2}x the body fill (goal <= 5 µs: {})",
        measured.len(),
        own / base,
        verdict(own, 5.0)
    );
}
