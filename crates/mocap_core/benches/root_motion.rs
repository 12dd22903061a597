//! Cost of the root-motion solver per actor per frame, next to the body solve it follows.
//!
//! The bundled CMU clip (994 frames) is solved once as the thesis' ten sensors would
//! measure it (perfect readings: the body solver fills hips, spine, neck and feet); the
//! bench then runs, over the whole clip, the body fill alone (the baseline, measured in
//! the same run) and the body fill followed by [`RootMotion::apply`]. It prints the root
//! solver's own cost per frame and its ratio to the body fill. Goal: ≤ 5 µs per actor
//! per frame.

use criterion::Criterion;
use mocap_core::glam::Quat;
use mocap_core::sim::load_clip;
use mocap_core::skeleton::{Joint, SensorPreset};
use mocap_core::solve::{RootMotion, RootMotionSettings, fill_body};
use std::hint::black_box;
use std::time::{Duration, Instant};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn main() {
    let bytes = std::fs::read(CLIP).expect("the bundled clip is in the repo");
    let (skeleton, clip) = load_clip(&bytes, 1.75).expect("the bundled clip loads");
    let measured: Vec<[Option<Quat>; Joint::COUNT]> = clip
        .poses()
        .iter()
        .map(|p| {
            let world = skeleton.forward_kinematics(p);
            let mut m = [None; Joint::COUNT];
            for site in SensorPreset::Thesis10.sites() {
                m[site.joint.index()] = world.rotation(site.joint);
            }
            m
        })
        .collect();
    let frame_time = clip.frame_time();
    let fill_all = || {
        for m in &measured {
            black_box(fill_body(&skeleton, *black_box(m)));
        }
    };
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
    let per_frame = |f: &mut dyn FnMut()| {
        let start = Instant::now();
        let mut rounds = 0u32;
        while start.elapsed() < Duration::from_secs(2) {
            f();
            rounds += 1;
        }
        start.elapsed().as_secs_f64() * 1e6 / (f64::from(rounds) * measured.len() as f64)
    };
    let base = per_frame(&mut || fill_all());
    let both = per_frame(&mut || {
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
        if own <= 5.0 { "met" } else { "NOT met" }
    );
}
