//! What the per-frame solver benches share: the bundled CMU clip measured as the thesis'
//! ten sensors would measure it, the body fill over those frames (the baseline each bench
//! times in the same run), and the side-by-side per-frame timing of the summary.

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
