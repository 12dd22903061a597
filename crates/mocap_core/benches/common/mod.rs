//! What the per-frame solver benches share: the bundled CMU clip measured as the thesis'
//! ten sensors would measure it, the body fill over those frames (the baseline each bench
//! times in the same run), and the comparison itself: criterion's runs of both, then the
//! side-by-side per-frame timing of the summary against the goal.

use criterion::Criterion;
use mocap_core::glam::Quat;
use mocap_core::sim::load_clip;
use mocap_core::skeleton::{Joint, Pose, PoseClip, SensorPreset, Skeleton};
use mocap_core::solve::fill_body;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// One frame's measured segments (`bone_to_world`, actor space) by joint index.
pub type Measured = [Option<Quat>; Joint::COUNT];

/// The bundled CMU clip on the canonical skeleton of a 1.75 m actor.
pub fn cmu_clip() -> (Skeleton, PoseClip) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/cmu_131_01.bvh"
    );
    let bytes = std::fs::read(path).expect("the bundled clip is in the repo");
    load_clip(&bytes, 1.75).expect("the bundled clip loads")
}

/// `poses` as the thesis' ten sensors measure them: each sensor segment's world
/// rotation, turned on the bone side by `error()` (the identity for perfect readings).
pub fn thesis10(
    skeleton: &Skeleton,
    poses: impl IntoIterator<Item = Pose>,
    mut error: impl FnMut() -> Quat,
) -> Vec<Measured> {
    poses
        .into_iter()
        .map(|p| {
            let world = skeleton.forward_kinematics(&p);
            let mut m = [None; Joint::COUNT];
            for site in SensorPreset::Thesis10.sites() {
                m[site.joint.index()] = world.rotation(site.joint).map(|q| q * error());
            }
            m
        })
        .collect()
}

/// The body fill over every frame: the baseline.
pub fn fill_all(skeleton: &Skeleton, measured: &[Measured]) {
    for m in measured {
        black_box(fill_body(skeleton, *black_box(m)));
    }
}

/// Microseconds per frame of `f`, a pass over `frames` frames, run repeatedly for
/// `seconds`.
pub fn per_frame_us(frames: usize, seconds: u64, f: &mut dyn FnMut()) -> f64 {
    let start = Instant::now();
    let mut rounds = 0u32;
    while start.elapsed() < Duration::from_secs(seconds) {
        f();
        rounds += 1;
    }
    start.elapsed().as_secs_f64() * 1e6 / (f64::from(rounds) * frames as f64)
}

/// "met" or "NOT met" for a cost against its goal.
pub fn verdict(cost_us: f64, goal_us: f64) -> &'static str {
    if cost_us <= goal_us { "met" } else { "NOT met" }
}

/// How a solver bench compares its solver with the body fill ([`against_body_fill`]).
pub struct Comparison<'a> {
    /// Criterion's group, and the solver's run in it.
    pub group: &'a str,
    pub run: &'a str,
    /// Criterion's samples (`None`: its default) and measurement time, seconds.
    pub samples: Option<usize>,
    pub measure_seconds: u64,
    /// Seconds each of the summary's two side-by-side timings runs.
    pub summary_seconds: u64,
    /// Frames one pass covers, and how the summary names them (`", ten sensors"`).
    pub frames: usize,
    pub frames_note: &'a str,
    /// The summary's names for the solver's pass (`"with heading correction"`) and for
    /// the solver (`"heading correction"`).
    pub with: &'a str,
    pub solver: &'a str,
    /// The solver's own goal per frame, µs.
    pub goal_us: f64,
}

/// Times `fill_all` (the baseline) and `with_solver` with criterion, then side by side
/// for the summary, and prints the solver's own cost per frame, its ratio to the body
/// fill and whether it meets its goal.
pub fn against_body_fill(
    c: &Comparison,
    fill_all: &mut dyn FnMut(),
    with_solver: &mut dyn FnMut(),
) {
    let mut criterion = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(c.measure_seconds));
    if let Some(n) = c.samples {
        criterion = criterion.sample_size(n);
    }
    let mut group = criterion.benchmark_group(c.group);
    group.bench_function("body fill (baseline)", |b| b.iter(&mut *fill_all));
    group.bench_function(c.run, |b| b.iter(&mut *with_solver));
    group.finish();
    criterion.final_summary();

    // The same two loops, timed side by side for the summary.
    let base = per_frame_us(c.frames, c.summary_seconds, fill_all);
    let both = per_frame_us(c.frames, c.summary_seconds, with_solver);
    let own = both - base;
    println!(
        "\nper actor per frame ({} frames{}): body fill {base:.2} µs, {} {both:.2} µs; {} \
         {own:.2} µs = {:.2}x the body fill (goal <= {} µs: {})",
        c.frames,
        c.frames_note,
        c.with,
        c.solver,
        own / base,
        c.goal_us,
        verdict(own, c.goal_us)
    );
}
