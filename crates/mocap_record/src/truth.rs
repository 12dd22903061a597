//! Scoring a take against the motion it was recorded from: the truth report of
//! `mocap record --simulate CLIP --truth-report report.json`.
//!
//! The simulated suit performs a clip, so the truth is known: the clip on the take's own
//! canonical skeleton ([`mocap_core::sim::load_clip`]). Frame `k` of a simulated take is
//! clip time `k / fps` (frame 0 is the clip's first frame); a take longer than the clip
//! loops it the way the suit does, at `(k / fps) mod duration` ([`truth_poses`]). Both
//! are compared frame by frame, in the take's frame: Bevy-style right-handed, +Y up, the
//! floor at `y = 0`, metres, seconds; angles in degrees.
//!
//! ## Definitions
//! *Lowest point* is the height of the lowest [`ContactPoint`](mocap_core::solve::ContactPoint) of a frame (heels, balls,
//! kneecaps, fingertips, seat; [`ContactPoints::lowest`]). The truth's floor is not the
//! take's: the truth is shifted vertically by `truth_floor_shift_m` so that the
//! [`FLOOR_PERCENTILE`]th percentile over frames of its lowest point is 0 (percentiles
//! interpolate linearly between sorted values, as numpy's default does). The take is not
//! shifted: its floor is `y = 0`.
//!
//! - `floor_mean_m`: mean over frames of |lowest point (take) − lowest point (shifted
//!   truth)|.
//! - `hips_height_mean_m`: mean over frames of |hips height (take) − (shifted truth)|.
//! - `horizontal_rms_m`: RMS over frames of the horizontal (x, z) hips position error after
//!   aligning the take to the truth: translated so the first frames' hips coincide, then
//!   turned about the vertical through that point by the heading that minimises the RMS
//!   (closed-form 2-D Procrustes: `θ = atan2(Σ a × b, Σ a · b)` over the take's and the
//!   truth's displacements `a`, `b` from their first frame), reported as
//!   `alignment_heading_deg` (positive: counter-clockwise seen from above, about +Y).
//! - `truth_path_m`, `take_path_m`: the horizontal hips path length, the sum of
//!   frame-to-frame horizontal distances.
//! - `horizontal_fraction`: `horizontal_rms_m / truth_path_m`; `null` when the truth's
//!   path is shorter than [`MIN_PATH_M`] (a clip that stays in place has no path to be a
//!   fraction of).
//! - A foot (its heel and ball points) is *in contact in the truth* at frame `k ≥ 1` when,
//!   in the shifted truth, its lowest point is at most [`CONTACT_HEIGHT_M`] (3 cm) above
//!   the frame's lowest point and at most [`CONTACT_FLOOR_M`] (10 cm) above the floor, and
//!   its horizontal speed from frame `k − 1` to `k` is below [`CONTACT_SPEED_MPS`]
//!   (0.2 m/s). A foot's horizontal speed is the mean over its points of their horizontal
//!   displacement from frame `k − 1` to `k`, in the world, times the frame rate. (Relative
//!   to the frame's lowest point rather than to the floor alone, because a retargeted clip
//!   need not keep its soles at one height: `cmu_131_01.bvh` stands with its heels 2.5 to
//!   4 cm above the floor its crouch defines.)
//! - `foot_skate_mps`: how fast the take's foot slides while the truth's is planted: the
//!   mean over the (foot, frame) pairs where the truth has that foot in contact of the
//!   take's horizontal foot speed there, the mean over the foot's points of
//!   `|Δp_take| · fps` with `Δp` the point's horizontal displacement from frame `k − 1`
//!   to `k` in the world (`null` if the truth never has a foot in contact); per foot in
//!   `feet`. A foot that stays put wherever the truth's is planted scores 0.
//! - `foot_skate_relative_mps`: the same pairs, the take's foot speed *relative to the
//!   truth's*, `|Δp_take − Δp_truth| · fps`. A planted truth foot is still only to within
//!   the contact limits (a heel rising while the ball stays put moves the foot's mean
//!   point; a retargeted clip slides its feet a little): this one scores a take against
//!   itself at 0 and counts a take that holds its feet still where the truth's slide as
//!   skating by the truth's own slide (`truth_skate_mps`, the truth's foot speed over the
//!   same pairs). `truth_contact_fraction`: the share of
//!   (foot, frame) pairs, frames `1..n`, in contact.
//! - Segment direction errors: per frame, the angle between the take's and the truth's
//!   world direction of a chord; for a segment, the bone vector
//!   [`Skeleton::segment`] turned by its world rotation; `torso` is the Hips → Neck joint
//!   chord, `neck` the Neck → Head joint chord (positions). The scored set
//!   ([`scored_chords`]) is every segment with a sensor in the body map plus `torso` and
//!   `neck`; each gets `mean_deg` and `p95_deg` over frames, and `segment_mean_deg`,
//!   `segment_p95_deg` pool every (chord, frame) of the set.
//! - `per_minute`: for each started minute of the take (frames with `k / fps` in
//!   `[60 m, 60 (m + 1))`), the mean over the eight limb segments ([`LIMBS`]: upper and
//!   lower arms and legs, whether or not they carry sensors) and the scored set's mean and
//!   p95; each scored chord's mean and p95 (`segments`, with `heading_deg` for a
//!   segment: the mean signed turn about +Y of `take rotation · truth rotation⁻¹`, the
//!   rotation part about the vertical, so a sensor's heading drift shows even on a
//!   vertical segment whose direction it does not change); the whole body's heading error
//!   `heading_offset_deg`, the mean over the minute's frames of the turn about +Y that
//!   best aligns the take's scored chords with the truth's in that frame (the same 2-D
//!   Procrustes as above, on the chords' unit directions, so a chord weighs by its
//!   horizontal extent); and `limb_aligned_mean_deg`, the limb mean once each frame's
//!   take is turned by that frame's heading error. Without a magnetometer nothing on the
//!   body senses its heading in the room, so a heading common to every sensor can drift
//!   unseen (a heading reset removes it); `limb_aligned_mean_deg` is the part that no
//!   single turn can fix, the body drifting apart.
//! - `lag_ms`: how far the take runs behind the motion, on the sensors' clock: the time
//!   shift `τ` for which frame `k` of the take (time `t = k / fps`) is closest to the
//!   clip at `t − τ`, the mean direction error over the scored set being the measure
//!   ([`take_lag`]: searched over [`LAG_SEARCH_MS`], frames in the take's first
//!   [`LAG_WINDOW_S`] seconds, at least [`LAG_SEARCH_MS`]'s reach from either end of a
//!   clip that does not loop; `null` for a take too short for that, and for a motion too
//!   still to show a lag, [`LAG_MIN_RISE`]). Positive: the take
//!   lags. `lag_segment_mean_deg` is that error at `τ`, against `segment_mean_deg` at 0
//!   over all frames: what lag costs. It is the algorithmic delay (smoothing, filters,
//!   the recorder's sampling), not the wire's or the operating system's: the simulated
//!   suit stamps each sample with the time it stands for.

use mocap_core::bvh::{Bvh, BvhError};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sim::{ClipLoadError, load_clip, looped_clip_pose};
use mocap_core::skeleton::{Joint, Pose, PoseClip, Skeleton, WorldPose};
use mocap_core::solve::calibrate::vertical_twist;
use mocap_core::solve::{BodyMap, ContactPoints, canonical_poses, motion_floor};
use serde::Serialize;

/// Percentile of the truth's lowest-point height that is put on the floor (the one
/// definition of a motion's floor, [`mocap_core::solve::motion_floor`]).
pub use mocap_core::solve::FLOOR_PERCENTILE;
/// A truth foot whose lowest point is at most this far above the frame's lowest point
/// bears weight, metres.
pub const CONTACT_HEIGHT_M: f32 = 0.03;
/// … if it is also at most this high above the (shifted) floor, metres: in flight
/// nothing bears weight.
pub const CONTACT_FLOOR_M: f32 = 0.10;
/// A truth foot slower than this across the floor is planted, m/s.
pub const CONTACT_SPEED_MPS: f32 = 0.2;
/// The lags `lag_ms` is searched over, milliseconds (from, to).
pub const LAG_SEARCH_MS: (f64, f64) = (-100.0, 200.0);
/// How far either side of the best lag the take is shifted to see if the motion resolves
/// a lag at all, seconds.
pub const LAG_PROBE_S: f64 = 0.02;
/// … and by how much (a fraction) the error must rise there at least: moving clips rise
/// by 14–250 % (CMU dance, synthetic walks, kneel and jump, fused and raw), an actor
/// standing quietly by under 2 %, where the best shift is noise.
pub const LAG_MIN_RISE: f64 = 0.05;
/// `lag_ms` is measured over at most this many seconds from the take's start.
pub const LAG_WINDOW_S: f64 = 60.0;
/// A truth hips path shorter than this has no `horizontal_fraction`, metres.
pub const MIN_PATH_M: f64 = 0.1;
/// The eight limb segments of `per_minute`'s limb mean.
pub const LIMBS: [Joint; 8] = [
    Joint::LeftUpperArm,
    Joint::LeftLowerArm,
    Joint::RightUpperArm,
    Joint::RightLowerArm,
    Joint::LeftUpperLeg,
    Joint::LeftLowerLeg,
    Joint::RightUpperLeg,
    Joint::RightLowerLeg,
];

/// Why a take could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// The take has no frames.
    #[error("the take has no frames")]
    EmptyTake,
    /// Take and truth differ in length.
    #[error("the take has {take} frames but the truth {truth}")]
    FrameCount {
        /// Frames of the take.
        take: usize,
        /// Frames of the truth.
        truth: usize,
    },
    /// The frame rate is not a positive number.
    #[error("the frame rate must be a positive number of frames per second, got {0}")]
    BadFps(f64),
    /// The take's BVH did not parse.
    #[error("the take: {0}")]
    TakeBvh(#[from] BvhError),
    /// The take is not on the canonical skeleton.
    #[error("the take is not a canonical-skeleton BVH (its root is not `Hips`)")]
    NotCanonical,
    /// The clip could not be loaded.
    #[error("the clip: {0}")]
    Clip(#[from] ClipLoadError),
    /// The skeleton lacks a joint a chord or a foot needs.
    #[error("the skeleton has no {0}, which the truth report scores")]
    MissingJoint(Joint),
    /// A pose holds NaN or infinite numbers.
    #[error("frame {frame} of the {which} holds a non-finite rotation or root position")]
    NonFinite {
        /// `take` or `truth`.
        which: &'static str,
        /// The frame.
        frame: usize,
    },
}

/// What a scored direction is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chord {
    /// A bone: [`Skeleton::segment`] turned by the bone's world rotation.
    Segment(Joint),
    /// From one joint's position to another's.
    Between(Joint, Joint),
}

impl Chord {
    fn direction(self, skeleton: &Skeleton, world: &WorldPose) -> Option<Vec3> {
        match self {
            Chord::Segment(j) => Some(world.rotation(j)? * skeleton.segment(j)?),
            Chord::Between(a, b) => Some(world.position(b)? - world.position(a)?),
        }
    }

    fn joints(self) -> [Joint; 2] {
        match self {
            Chord::Segment(j) => [j, j],
            Chord::Between(a, b) => [a, b],
        }
    }
}

/// A named chord of the scored set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScoredChord {
    /// Its name in the report (the sensor's name, `torso`, `neck`).
    pub name: String,
    /// What it is.
    pub chord: Chord,
}

/// The scored set for a body map: each mapped segment under its sensor's name, then
/// `torso` (Hips → Neck joint) and `neck` (Neck → Head joint).
pub fn scored_chords(map: &BodyMap) -> Vec<ScoredChord> {
    let mut v: Vec<ScoredChord> = map
        .bindings
        .iter()
        .map(|b| ScoredChord {
            name: b.name.clone(),
            chord: Chord::Segment(b.joint),
        })
        .collect();
    v.push(ScoredChord {
        name: "torso".into(),
        chord: Chord::Between(Joint::Hips, Joint::Neck),
    });
    v.push(ScoredChord {
        name: "neck".into(),
        chord: Chord::Between(Joint::Neck, Joint::Head),
    });
    v
}

/// The clip as the simulated suit played it for a take of `frames` at `fps`: frame `k` at
/// clip time `k / fps`, repeated with [`looped_clip_pose`] when `looping`, exactly as
/// [`mocap_core::sim::Timeline`] does after its prelude; otherwise held at the last frame
/// past the end.
pub fn truth_poses(clip: &PoseClip, frames: usize, fps: f64, looping: bool) -> Vec<Pose> {
    (0..frames)
        .map(|k| {
            let t = k as f64 / fps;
            if looping {
                looped_clip_pose(clip, t)
            } else {
                clip.sample(t)
            }
        })
        .collect()
}

/// Per-foot skate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootScore {
    /// `left` or `right`.
    pub foot: &'static str,
    /// Mean horizontal speed of the take's foot while the truth's is in contact, m/s.
    pub skate_mps: Option<f64>,
    /// The same, relative to the truth's foot, m/s.
    pub relative_skate_mps: Option<f64>,
    /// The truth's own foot speed over the same frames, m/s.
    pub truth_skate_mps: Option<f64>,
    /// Share of frame pairs with the truth's foot in contact.
    pub truth_contact_fraction: f64,
}

/// One chord's direction error.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChordScore {
    /// The chord's name.
    pub name: String,
    /// Mean over frames, degrees.
    pub mean_deg: f64,
    /// 95th percentile over frames, degrees.
    pub p95_deg: f64,
    /// For a segment: mean signed heading error over frames, degrees about +Y (the turn
    /// about the vertical in `take rotation · truth rotation⁻¹`); `null` for the joint
    /// chords. A drifting sensor shows here even where its segment is vertical and
    /// its direction cannot show it.
    pub heading_deg: Option<f64>,
}

/// Direction errors in one started minute of the take.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MinuteScore {
    /// Which minute (0: the first).
    pub minute: usize,
    /// Frames in it.
    pub frames: usize,
    /// Mean over the eight limb segments, degrees.
    pub limb_mean_deg: f64,
    /// Mean over the scored set, degrees.
    pub segment_mean_deg: f64,
    /// 95th percentile over the scored set, degrees.
    pub segment_p95_deg: f64,
    /// Mean over the eight limb segments once each frame's common heading error
    /// (`heading_offset_deg`) is taken out, degrees: how far the body has drifted apart.
    pub limb_aligned_mean_deg: f64,
    /// Mean over the minute of the whole body's heading error, degrees about +Y: the
    /// turn that best aligns the take's scored chords with the truth's, frame by frame.
    pub heading_offset_deg: f64,
    /// Each chord of the scored set over the minute.
    pub segments: Vec<ChordScore>,
}

/// The numbers of a truth report (see the [module docs](self) for each definition).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthScores {
    /// Frames scored.
    pub frames: usize,
    /// Frame rate of the take.
    pub fps: f64,
    /// Mean |lowest point error|, metres.
    pub floor_mean_m: f64,
    /// How far the truth was moved up to put its floor at `y = 0`, metres.
    pub truth_floor_shift_m: f64,
    /// Mean |hips height error|, metres.
    pub hips_height_mean_m: f64,
    /// RMS horizontal hips error after aligning start and heading, metres.
    pub horizontal_rms_m: f64,
    /// That RMS over the truth's path length; `None` for a path under [`MIN_PATH_M`].
    pub horizontal_fraction: Option<f64>,
    /// The truth's horizontal hips path, metres.
    pub truth_path_m: f64,
    /// The take's horizontal hips path, metres.
    pub take_path_m: f64,
    /// The heading the take was turned by to align it, degrees about +Y.
    pub alignment_heading_deg: f64,
    /// Mean take foot speed while the truth's foot is in contact, m/s.
    pub foot_skate_mps: Option<f64>,
    /// The same relative to the truth's foot, m/s.
    pub foot_skate_relative_mps: Option<f64>,
    /// The truth's own foot speed over those pairs, m/s.
    pub truth_skate_mps: Option<f64>,
    /// Share of (foot, frame) pairs in contact in the truth.
    pub truth_contact_fraction: f64,
    /// Skate per foot.
    pub feet: Vec<FootScore>,
    /// Mean direction error over the scored set, degrees.
    pub segment_mean_deg: f64,
    /// 95th percentile direction error over the scored set, degrees.
    pub segment_p95_deg: f64,
    /// Per chord of the scored set.
    pub segments: Vec<ChordScore>,
    /// Per started minute.
    pub per_minute: Vec<MinuteScore>,
    /// How far the take runs behind the motion, milliseconds ([`take_lag`]); `None`
    /// where it was not measured.
    pub lag_ms: Option<f64>,
    /// The scored set's mean direction error with the take shifted back by `lag_ms`
    /// over the frames the lag was measured on, degrees.
    pub lag_segment_mean_deg: Option<f64>,
}

/// What [`take_lag`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TakeLag {
    /// The shift with the least error, seconds (positive: the take lags).
    pub lag_s: f64,
    /// The scored set's mean direction error at that shift, degrees.
    pub mean_deg: f64,
}

/// How far `take` (frames at `fps`, frame `k` at clip time `k / fps`) runs behind `clip`
/// (looping as the suit played it, [`truth_poses`]): the shift `τ` within
/// [`LAG_SEARCH_MS`] that minimises the scored set's mean direction error between take
/// frame `k` and the clip at `k / fps − τ`, over the frames of the first
/// [`LAG_WINDOW_S`] seconds (frames whose shifted time could leave a clip that does not
/// loop are left out). Searched every 10 ms, then every 1 ms about the best, then
/// interpolated by a parabola through the best and its neighbours. `None` when no frame
/// qualifies, nothing can be scored, or the motion does not resolve a lag (shifting the
/// take [`LAG_PROBE_S`] either way raises its error by less than [`LAG_MIN_RISE`]: a
/// still actor).
pub fn take_lag(
    skeleton: &Skeleton,
    take: &[Pose],
    clip: &PoseClip,
    fps: f64,
    looping: bool,
    chords: &[ScoredChord],
) -> Option<TakeLag> {
    if !(fps.is_finite() && fps > 0.0) || chords.is_empty() {
        return None;
    }
    let (from, to) = (LAG_SEARCH_MS.0 / 1000.0, LAG_SEARCH_MS.1 / 1000.0);
    let last = if looping {
        LAG_WINDOW_S
    } else {
        (clip.duration() + from).min(LAG_WINDOW_S)
    };
    let frames: Vec<(f64, WorldPose)> = take
        .iter()
        .enumerate()
        .map(|(k, p)| (k as f64 / fps, p))
        .filter(|&(t, p)| t >= to && t <= last && finite(p))
        .map(|(t, p)| (t, skeleton.forward_kinematics(p)))
        .collect();
    if frames.is_empty() {
        return None;
    }
    let error = |tau: f64| -> f64 {
        let mut sum = 0.0;
        let mut count = 0usize;
        for (t, w) in &frames {
            let c = t - tau;
            let truth = if looping {
                looped_clip_pose(clip, c)
            } else {
                clip.sample(c)
            };
            let truth = skeleton.forward_kinematics(&truth);
            for chord in chords {
                if let (Some(a), Some(b)) = (
                    chord.chord.direction(skeleton, w),
                    chord.chord.direction(skeleton, &truth),
                ) {
                    sum += angle_deg(a, b);
                    count += 1;
                }
            }
        }
        if count == 0 {
            f64::NAN
        } else {
            sum / count as f64
        }
    };
    let best = |taus: &mut dyn Iterator<Item = f64>| -> Option<(f64, f64)> {
        taus.map(|tau| (tau, error(tau)))
            .filter(|(_, e)| e.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let steps = ((to - from) / 0.01).round() as i32;
    let (coarse, _) = best(&mut (0..=steps).map(|i| from + f64::from(i) * 0.01))?;
    let (fine, e0) =
        best(&mut (-10..=10).map(|i| (coarse + f64::from(i) * 0.001).clamp(from, to)))?;
    // A parabola through the best millisecond and its neighbours.
    let (em, ep) = (error(fine - 0.001), error(fine + 0.001));
    let curve = em + ep - 2.0 * e0;
    let lag_s = if curve > 0.0 && em.is_finite() && ep.is_finite() {
        fine + 0.001 * 0.5 * (em - ep) / curve
    } else {
        fine
    };
    // Only a motion that resolves a lag has one: shifted by LAG_PROBE_S either way, the
    // take must be clearly worse.
    let rise = |d: f64| error((fine + d).clamp(from, to)) / e0 - 1.0;
    let resolved = rise(-LAG_PROBE_S).max(rise(LAG_PROBE_S));
    if resolved.is_nan() || resolved < LAG_MIN_RISE {
        return None;
    }
    Some(TakeLag {
        lag_s,
        mean_deg: error(lag_s),
    })
}

/// What was recorded, for the report's reader.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TakeInfo {
    /// The clip the suit performed.
    pub clip: String,
    /// The take's BVH.
    pub take: String,
    /// Actor stature, metres.
    pub height_m: f32,
    /// The suit's sensor layout.
    pub preset: String,
    /// What the sensors sent (`fused`, `raw`).
    pub sensors: String,
    /// Root-motion mode of the take (`contact`, `off`).
    pub root_motion: String,
    /// Smoothing of fused sensors' orientations (`adaptive`, `off`).
    pub smoothing: String,
    /// The take's `--acceleration-tilt` setting: raw sensors' tilt from the body's
    /// acceleration taken out (`body`) or not (`off`); it acts only on raw sensors fused
    /// by the VQF.
    pub acceleration_tilt: String,
    /// Whether the clip looped (a take longer than the clip).
    pub looping: bool,
    /// Simulation seed.
    pub seed: u64,
    /// Samples per second per sensor.
    pub rate_hz: f64,
}

/// A whole truth report: what was recorded and how well.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthReport {
    /// The take.
    #[serde(flatten)]
    pub take: TakeInfo,
    /// The scores.
    #[serde(flatten)]
    pub scores: TruthScores,
}

/// Linear-interpolation percentile (`p` in 0..=100) of `values`; 0 for none.
fn percentile(values: &mut [f64], p: f64) -> f64 {
    mocap_core::solve::percentile(values, p).unwrap_or(0.0)
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    let (a, b) = (a.as_dvec3(), b.as_dvec3());
    let (la, lb) = (a.length(), b.length());
    if la == 0.0 || lb == 0.0 {
        return 0.0;
    }
    // atan2 of |a × b| and a · b: accurate for tiny angles too.
    a.cross(b).length().atan2(a.dot(b)).to_degrees()
}

/// The turn about +Y (radians, counter-clockwise seen from above) that best aligns the
/// directions `take` with `truth` (pairwise): 2-D Procrustes on their horizontal parts,
/// so a chord counts by its horizontal length (a vertical chord has no heading).
fn best_heading(take: &[Vec3], truth: &[Vec3]) -> f64 {
    let (dot, cross) = take.iter().zip(truth).fold((0.0, 0.0), |(d, c), (a, b)| {
        let (a, b) = (a.normalize_or_zero(), b.normalize_or_zero());
        let (a, b) = (horizontal(a), horizontal(b));
        (d + a[0] * b[0] + a[1] * b[1], c + b[0] * a[1] - b[1] * a[0])
    });
    if dot == 0.0 && cross == 0.0 {
        0.0
    } else {
        cross.atan2(dot)
    }
}

fn horizontal(v: Vec3) -> [f64; 2] {
    [f64::from(v.x), f64::from(v.z)]
}

fn path_length(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

fn finite(p: &Pose) -> bool {
    p.root_position.is_finite() && p.rotations().iter().all(|q| q.is_finite())
}

/// Scores `take` against `truth`, both poses of `skeleton` at `fps`, frame by frame, on
/// the scored set `chords` (see [`scored_chords`]).
pub fn score(
    skeleton: &Skeleton,
    take: &[Pose],
    truth: &[Pose],
    fps: f64,
    chords: &[ScoredChord],
) -> Result<TruthScores, TruthError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(TruthError::BadFps(fps));
    }
    if take.is_empty() {
        return Err(TruthError::EmptyTake);
    }
    if take.len() != truth.len() {
        return Err(TruthError::FrameCount {
            take: take.len(),
            truth: truth.len(),
        });
    }
    for (which, poses) in [("take", take), ("truth", truth)] {
        if let Some(frame) = poses.iter().position(|p| !finite(p)) {
            return Err(TruthError::NonFinite { which, frame });
        }
    }
    let needed = chords
        .iter()
        .flat_map(|c| c.chord.joints())
        .chain(LIMBS)
        .chain([Joint::Hips, Joint::LeftFoot, Joint::RightFoot]);
    for j in needed {
        if !skeleton.contains(j) {
            return Err(TruthError::MissingJoint(j));
        }
    }
    let points = ContactPoints::new(skeleton);
    let n = take.len();
    let take_w: Vec<WorldPose> = take
        .iter()
        .map(|p| skeleton.forward_kinematics(p))
        .collect();
    let truth_w: Vec<WorldPose> = truth
        .iter()
        .map(|p| skeleton.forward_kinematics(p))
        .collect();
    let lowest = |w: &WorldPose| f64::from(points.lowest(w).unwrap_or(0.0));
    let hips = |w: &WorldPose| w.position(Joint::Hips).unwrap_or(Vec3::ZERO);

    // Floor and hips height.
    let take_low: Vec<f64> = take_w.iter().map(lowest).collect();
    let truth_low: Vec<f64> = truth_w.iter().map(lowest).collect();
    let shift = -motion_floor(skeleton, truth_w.iter().copied()).unwrap_or(0.0);
    let floor: Vec<f64> = take_low
        .iter()
        .zip(&truth_low)
        .map(|(a, b)| (a - (b + shift)).abs())
        .collect();
    let hips_height: Vec<f64> = take_w
        .iter()
        .zip(&truth_w)
        .map(|(a, b)| (f64::from(hips(a).y) - (f64::from(hips(b).y) + shift)).abs())
        .collect();

    // Horizontal path, aligned at the start and by the best heading.
    let p: Vec<[f64; 2]> = take_w.iter().map(|w| horizontal(hips(w))).collect();
    let q: Vec<[f64; 2]> = truth_w.iter().map(|w| horizontal(hips(w))).collect();
    let a: Vec<[f64; 2]> = p.iter().map(|v| [v[0] - p[0][0], v[1] - p[0][1]]).collect();
    let b: Vec<[f64; 2]> = q.iter().map(|v| [v[0] - q[0][0], v[1] - q[0][1]]).collect();
    // A turn by θ about +Y maps (x, z) to (x cos θ + z sin θ, −x sin θ + z cos θ);
    // Σ b · R(θ) a = cos θ Σ a·b + sin θ Σ (b_x a_z − b_z a_x) is largest at:
    let (dot, cross) = a.iter().zip(&b).fold((0.0, 0.0), |(d, c), (a, b)| {
        (d + a[0] * b[0] + a[1] * b[1], c + b[0] * a[1] - b[1] * a[0])
    });
    let theta = if dot == 0.0 && cross == 0.0 {
        0.0
    } else {
        cross.atan2(dot)
    };
    let (s, c) = theta.sin_cos();
    let sq: f64 = a
        .iter()
        .zip(&b)
        .map(|(a, b)| {
            let r = [a[0] * c + a[1] * s, -a[0] * s + a[1] * c];
            (r[0] - b[0]).powi(2) + (r[1] - b[1]).powi(2)
        })
        .sum();
    let horizontal_rms = (sq / n as f64).sqrt();
    let truth_path = path_length(&q);
    let take_path = path_length(&p);

    // Foot skate while the truth's foot is planted.
    let feet_points: Vec<Vec<usize>> = [Joint::LeftFoot, Joint::RightFoot]
        .iter()
        .map(|&f| {
            points
                .points()
                .iter()
                .enumerate()
                .filter(|(_, (p, _, _))| p.foot() == Some(f))
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let positions = |worlds: &[WorldPose]| -> Vec<Vec<Vec3>> {
        let mut out = Vec::new();
        worlds
            .iter()
            .map(|w| {
                points.positions(w, &mut out);
                out.clone()
            })
            .collect()
    };
    let (take_pts, truth_pts) = (positions(&take_w), positions(&truth_w));
    // Mean over a foot's points of the horizontal length of `step(i)` (a displacement from
    // frame k − 1 to k), per second.
    let speed = |foot: &[usize], step: &dyn Fn(usize) -> Vec3| -> f64 {
        let sum: f64 = foot
            .iter()
            .map(|&i| {
                let d = step(i);
                f64::from(d.x).hypot(f64::from(d.z))
            })
            .sum();
        sum / foot.len().max(1) as f64 * fps
    };
    let mut feet = Vec::new();
    let (mut all_skate, mut all_pairs) = (Vec::new(), 0usize);
    let (mut all_relative, mut all_truth) = (Vec::new(), Vec::new());
    let some_mean = |v: &[f64]| (!v.is_empty()).then(|| mean(v));
    for (foot, idx) in ["left", "right"].into_iter().zip(&feet_points) {
        let (mut skate, mut relative, mut truth_speed) = (Vec::new(), Vec::new(), Vec::new());
        for k in 1..n {
            if idx.is_empty() {
                break;
            }
            let low = idx
                .iter()
                .map(|&i| f64::from(truth_pts[k][i].y) + shift)
                .fold(f64::INFINITY, f64::min);
            let truth_step = |i: usize| truth_pts[k][i] - truth_pts[k - 1][i];
            let truth_speed_now = speed(idx, &truth_step);
            let planted = low - (truth_low[k] + shift) <= f64::from(CONTACT_HEIGHT_M)
                && low <= f64::from(CONTACT_FLOOR_M)
                && truth_speed_now < f64::from(CONTACT_SPEED_MPS);
            if planted {
                let take_step = |i: usize| take_pts[k][i] - take_pts[k - 1][i];
                let slide = |i: usize| take_step(i) - truth_step(i);
                skate.push(speed(idx, &take_step));
                relative.push(speed(idx, &slide));
                truth_speed.push(truth_speed_now);
            }
        }
        all_pairs += n - 1;
        feet.push(FootScore {
            foot,
            skate_mps: some_mean(&skate),
            relative_skate_mps: some_mean(&relative),
            truth_skate_mps: some_mean(&truth_speed),
            truth_contact_fraction: if n > 1 {
                skate.len() as f64 / (n - 1) as f64
            } else {
                0.0
            },
        });
        all_skate.extend(skate);
        all_relative.extend(relative);
        all_truth.extend(truth_speed);
    }

    // Direction errors: per chord per frame.
    let errors = |chord: Chord| -> Vec<f64> {
        take_w
            .iter()
            .zip(&truth_w)
            .map(
                |(a, b)| match (chord.direction(skeleton, a), chord.direction(skeleton, b)) {
                    (Some(x), Some(y)) => angle_deg(x, y),
                    _ => 0.0,
                },
            )
            .collect()
    };
    let scored: Vec<Vec<f64>> = chords.iter().map(|c| errors(c.chord)).collect();
    let headings: Vec<Option<Vec<f64>>> = chords
        .iter()
        .map(|c| match c.chord {
            Chord::Segment(j) => Some(
                take_w
                    .iter()
                    .zip(&truth_w)
                    .map(|(a, b)| match (a.rotation(j), b.rotation(j)) {
                        (Some(x), Some(y)) => {
                            f64::from(vertical_twist(x * y.inverse())).to_degrees()
                        }
                        _ => 0.0,
                    })
                    .collect(),
            ),
            Chord::Between(..) => None,
        })
        .collect();
    let limbs: Vec<Vec<f64>> = LIMBS.iter().map(|&j| errors(Chord::Segment(j))).collect();
    // The whole body's heading error per frame, and the limb errors without it.
    let directions = |w: &WorldPose, set: &mut dyn Iterator<Item = Chord>| -> Vec<Vec3> {
        set.map(|c| c.direction(skeleton, w).unwrap_or(Vec3::ZERO))
            .collect()
    };
    let body_heading: Vec<f64> = take_w
        .iter()
        .zip(&truth_w)
        .map(|(a, b)| {
            let mut set = chords.iter().map(|c| c.chord);
            let take_dirs = directions(a, &mut set);
            let mut set = chords.iter().map(|c| c.chord);
            best_heading(&take_dirs, &directions(b, &mut set))
        })
        .collect();
    let limbs_aligned: Vec<Vec<f64>> = LIMBS
        .iter()
        .map(|&j| {
            take_w
                .iter()
                .zip(&truth_w)
                .zip(&body_heading)
                .map(|((a, b), &theta)| {
                    let chord = Chord::Segment(j);
                    match (chord.direction(skeleton, a), chord.direction(skeleton, b)) {
                        (Some(x), Some(y)) => angle_deg(Quat::from_rotation_y(theta as f32) * x, y),
                        _ => 0.0,
                    }
                })
                .collect()
        })
        .collect();
    let segments = chords
        .iter()
        .zip(&scored)
        .zip(&headings)
        .map(|((c, e), h)| ChordScore {
            name: c.name.clone(),
            mean_deg: mean(e),
            p95_deg: percentile(&mut e.clone(), 95.0),
            heading_deg: h.as_ref().map(|h| mean(h)),
        })
        .collect();
    let pooled = |range: std::ops::Range<usize>, set: &[Vec<f64>]| -> Vec<f64> {
        set.iter()
            .flat_map(|e| e[range.clone()].iter().copied())
            .collect()
    };
    let mut all = pooled(0..n, &scored);
    let per_frames = (60.0 * fps).max(1.0);
    let minutes = (n as f64 / per_frames).ceil() as usize;
    let per_minute = (0..minutes)
        .map(|m| {
            let start = ((m as f64 * per_frames).ceil() as usize).min(n);
            let end = ((((m + 1) as f64) * per_frames).ceil() as usize).min(n);
            let mut set = pooled(start..end, &scored);
            MinuteScore {
                minute: m,
                frames: end - start,
                limb_mean_deg: mean(&pooled(start..end, &limbs)),
                segment_mean_deg: mean(&set),
                segment_p95_deg: percentile(&mut set, 95.0),
                limb_aligned_mean_deg: mean(&pooled(start..end, &limbs_aligned)),
                heading_offset_deg: mean(&body_heading[start..end]).to_degrees(),
                segments: chords
                    .iter()
                    .zip(&scored)
                    .zip(&headings)
                    .map(|((c, e), h)| ChordScore {
                        name: c.name.clone(),
                        mean_deg: mean(&e[start..end]),
                        p95_deg: percentile(&mut e[start..end].to_vec(), 95.0),
                        heading_deg: h.as_ref().map(|h| mean(&h[start..end])),
                    })
                    .collect(),
            }
        })
        .filter(|m| m.frames > 0)
        .collect();
    Ok(TruthScores {
        frames: n,
        fps,
        floor_mean_m: mean(&floor),
        truth_floor_shift_m: shift,
        hips_height_mean_m: mean(&hips_height),
        horizontal_rms_m: horizontal_rms,
        horizontal_fraction: (truth_path >= MIN_PATH_M).then(|| horizontal_rms / truth_path),
        // `+ 0.0`: a sum of no steps is −0.0 in Rust, shown as `-0.00`.
        truth_path_m: truth_path + 0.0,
        take_path_m: take_path + 0.0,
        alignment_heading_deg: theta.to_degrees(),
        foot_skate_mps: some_mean(&all_skate),
        foot_skate_relative_mps: some_mean(&all_relative),
        truth_skate_mps: some_mean(&all_truth),
        truth_contact_fraction: if all_pairs > 0 {
            all_skate.len() as f64 / all_pairs as f64
        } else {
            0.0
        },
        feet,
        segment_mean_deg: mean(&all),
        segment_p95_deg: percentile(&mut all, 95.0),
        segments,
        per_minute,
        lag_ms: None,
        lag_segment_mean_deg: None,
    })
}

/// Scores a simulated take (the BVH the recorder wrote, on the canonical skeleton of
/// `height`) against the clip the suit performed (its BVH bytes), looping as the suit did,
/// on the scored set of `map`.
pub fn score_take(
    take_bvh: &[u8],
    clip_bvh: &[u8],
    height: f32,
    looping: bool,
    map: &BodyMap,
) -> Result<TruthScores, TruthError> {
    let bvh = Bvh::parse(take_bvh)?;
    if bvh
        .joints()
        .first()
        .is_none_or(|j| j.name != Joint::Hips.name())
    {
        return Err(TruthError::NotCanonical);
    }
    let (skeleton, clip) = load_clip(clip_bvh, height)?;
    let take = canonical_poses(&bvh, &skeleton);
    let fps = bvh.fps();
    let truth = truth_poses(&clip, take.len(), fps, looping);
    let chords = scored_chords(map);
    let mut scores = score(&skeleton, &take, &truth, fps, &chords)?;
    if let Some(lag) = take_lag(&skeleton, &take, &clip, fps, looping, &chords) {
        scores.lag_ms = Some(lag.lag_s * 1000.0);
        scores.lag_segment_mean_deg = Some(lag.mean_deg);
    }
    Ok(scores)
}

impl TruthScores {
    /// A few lines for people: the headline numbers and the worst chord.
    pub fn summary(&self) -> String {
        let opt = |v: Option<f64>, unit: &str, scale: f64, digits: usize| {
            v.map_or("n/a".to_owned(), |x| {
                format!("{:.*}{unit}", digits, x * scale)
            })
        };
        let lag = match (self.lag_ms, self.lag_segment_mean_deg) {
            (Some(ms), Some(deg)) => format!(
                "\n  lag {:.1} ms behind the motion (segments {deg:.2}° mean with it taken out)",
                // Rounded first, so a lag of −0.04 ms is `0.0`, not `-0.0`.
                (ms * 10.0).round() / 10.0 + 0.0
            ),
            _ => String::new(),
        };
        let worst = self
            .segments
            .iter()
            .max_by(|a, b| a.p95_deg.total_cmp(&b.p95_deg))
            .map(|s| {
                format!(
                    " (worst: {} {:.1}° mean, {:.1}° p95)",
                    s.name, s.mean_deg, s.p95_deg
                )
            })
            .unwrap_or_default();
        format!(
            "truth report over {} frames ({:.1} s):\n  floor {:.3} m, hips height {:.3} m\n  horizontal {:.3} m RMS = {} of the {:.2} m path (take {:.2} m, aligned by {:.1}°)\n  foot skate {} with the feet planted {:.0} % of the time ({} relative to the truth's feet, which move {})\n  segment directions {:.2}° mean, {:.2}° p95{worst}{lag}",
            self.frames,
            self.frames.saturating_sub(1) as f64 / self.fps,
            self.floor_mean_m,
            self.hips_height_mean_m,
            self.horizontal_rms_m,
            opt(self.horizontal_fraction, " %", 100.0, 1),
            self.truth_path_m,
            self.take_path_m,
            self.alignment_heading_deg,
            opt(self.foot_skate_mps, " m/s", 1.0, 3),
            100.0 * self.truth_contact_fraction,
            opt(self.foot_skate_relative_mps, " m/s", 1.0, 3),
            opt(self.truth_skate_mps, " m/s", 1.0, 3),
            self.segment_mean_deg,
            self.segment_p95_deg,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::glam::Quat;
    use mocap_core::sim::synthetic;
    use mocap_core::skeleton::SensorPreset;

    fn body() -> Skeleton {
        Skeleton::humanoid(1.75).unwrap()
    }

    fn chords() -> Vec<ScoredChord> {
        scored_chords(&BodyMap::from_preset(SensorPreset::Thesis10))
    }

    /// `poses` with frame `k`'s root moved by `offset(k)`.
    fn moved(poses: &[Pose], offset: impl Fn(usize) -> Vec3) -> Vec<Pose> {
        poses
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let mut q = *p;
                q.root_position += offset(k);
                q
            })
            .collect()
    }

    fn walk() -> Vec<Pose> {
        synthetic::walk(&body(), 3.0, 0.7, 1.8)
            .unwrap()
            .clip
            .poses()
            .to_vec()
    }

    #[test]
    fn a_take_that_runs_behind_the_clip_has_that_lag() {
        let clip = synthetic::walk(&body(), 3.0, 0.7, 1.8).unwrap().clip;
        let fps = 100.0;
        let n = (clip.duration() * fps) as usize;
        let shifted =
            |tau: f64| -> Vec<Pose> { (0..n).map(|k| clip.sample(k as f64 / fps - tau)).collect() };
        for (tau, want_ms) in [(0.0, 0.0), (0.02, 20.0), (-0.015, -15.0), (0.0375, 37.5)] {
            let lag = take_lag(&body(), &shifted(tau), &clip, fps, false, &chords()).unwrap();
            assert!(
                (lag.lag_s * 1000.0 - want_ms).abs() < 0.5,
                "shifted by {want_ms} ms: measured {} ms",
                lag.lag_s * 1000.0
            );
            assert!(lag.mean_deg < 0.05, "{lag:?}");
        }
        // A take that does not follow the clip at all has no lag: no shift makes it
        // clearly better than the shifts beside it.
        let still = vec![clip.sample(0.0); n];
        assert_eq!(
            take_lag(&body(), &still, &clip, fps, false, &chords()),
            None
        );
        // Nor has a quiet stand, however well it is followed: with 0.3° of noise on a
        // body standing still, the best shift is the noise's.
        let stand = synthetic::stand(&body(), 10.0).unwrap().clip;
        let mut rng = mocap_core::sim::SimRng::new(7);
        let noisy: Vec<Pose> = (0..1000)
            .map(|k| {
                let mut p = stand.sample(k as f64 / fps);
                for j in Joint::ALL {
                    let axis = Vec3::new(rng.unit() as f32 - 0.5, rng.unit() as f32 - 0.5, 0.3)
                        .normalize();
                    let q = Quat::from_axis_angle(axis, 0.3f32.to_radians()) * p.rotation(j);
                    p.set_rotation(j, q);
                }
                p
            })
            .collect();
        assert_eq!(
            take_lag(&body(), &noisy, &stand, fps, false, &chords()),
            None
        );
        // Too short to measure: every frame is within the search's reach of the start.
        assert_eq!(
            take_lag(&body(), &shifted(0.0)[..20], &clip, fps, false, &chords()),
            None
        );
        assert_eq!(
            take_lag(&body(), &shifted(0.0), &clip, f64::NAN, false, &chords()),
            None
        );
    }

    #[test]
    fn a_take_scored_against_itself_is_all_zeros() {
        let poses = walk();
        let r = score(&body(), &poses, &poses, 120.0, &chords()).unwrap();
        assert_eq!(r.frames, poses.len());
        assert!(r.floor_mean_m < 1e-5 && r.hips_height_mean_m < 1e-5);
        assert!(r.horizontal_rms_m < 1e-9 && r.alignment_heading_deg.abs() < 1e-9);
        assert!(r.horizontal_fraction.unwrap() < 1e-9);
        assert!((r.truth_path_m - 3.0).abs() < 1e-4 && r.take_path_m == r.truth_path_m);
        // The take's planted feet move exactly as the truth's do.
        assert_eq!(r.foot_skate_relative_mps, Some(0.0));
        assert_eq!(r.foot_skate_mps, r.truth_skate_mps);
        // No negative zeros for people: a lag a hair below 0, a path of one frame.
        let mut shown = r.clone();
        (shown.lag_ms, shown.lag_segment_mean_deg) = (Some(-0.04), Some(0.5));
        assert!(
            shown.summary().contains("lag 0.0 ms"),
            "{}",
            shown.summary()
        );
        let one = score(&body(), &poses[..1], &poses[..1], 120.0, &chords()).unwrap();
        assert!(one.truth_path_m.is_sign_positive() && one.take_path_m.is_sign_positive());
        assert!(!one.summary().contains("-0.0"), "{}", one.summary());
        assert!(r.foot_skate_mps.unwrap() < 0.03, "{:?}", r.foot_skate_mps);
        assert!(
            r.truth_contact_fraction > 0.4,
            "{}",
            r.truth_contact_fraction
        );
        assert_eq!(r.segment_mean_deg, 0.0);
        assert_eq!(r.segment_p95_deg, 0.0);
        // thesis ten + torso + neck
        assert_eq!(r.segments.len(), 12);
        assert!(
            r.segments
                .iter()
                .all(|s| s.mean_deg == 0.0 && s.p95_deg == 0.0)
        );
        assert_eq!(r.per_minute.len(), 1);
        assert_eq!(r.per_minute[0].frames, poses.len());
        // The synthetic walk stands on y = 0: the truth needs no shift.
        assert!(r.truth_floor_shift_m.abs() < 1e-5);
    }

    #[test]
    fn a_truth_moved_rigidly_in_the_room_has_no_horizontal_error_after_alignment() {
        let take = walk();
        let turn = Quat::from_rotation_y(30f32.to_radians());
        let shift = Vec3::new(2.0, 0.0, -1.0);
        let truth: Vec<Pose> = take
            .iter()
            .map(|p| {
                let mut q = *p;
                q.root_position = turn * p.root_position + shift;
                q.set_rotation(Joint::Hips, turn * p.rotation(Joint::Hips));
                q
            })
            .collect();
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        assert!(r.horizontal_rms_m < 1e-4, "{}", r.horizontal_rms_m);
        assert!(
            (r.alignment_heading_deg - 30.0).abs() < 1e-3,
            "{}",
            r.alignment_heading_deg
        );
        assert!(r.floor_mean_m < 1e-5 && r.hips_height_mean_m < 1e-5);
        // Directions are compared in the world, unaligned: a turned body shows there.
        assert!(r.segment_p95_deg > 10.0, "{}", r.segment_p95_deg);
    }

    #[test]
    fn a_take_that_walks_too_far_has_the_known_horizontal_error() {
        // The take covers 10 % more ground along the same line: the error at each frame
        // is 10 % of the truth's displacement from the start.
        let truth = walk();
        let start = truth[0].root_position;
        let take: Vec<Pose> = truth
            .iter()
            .map(|p| {
                let mut q = *p;
                q.root_position.z = start.z + 1.1 * (p.root_position.z - start.z);
                q
            })
            .collect();
        let expected = (truth
            .iter()
            .map(|p| (0.1 * f64::from(p.root_position.z - start.z)).powi(2))
            .sum::<f64>()
            / truth.len() as f64)
            .sqrt();
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        assert!(r.alignment_heading_deg.abs() < 1e-6);
        assert!(
            (r.horizontal_rms_m - expected).abs() < 1e-5,
            "{} vs {expected}",
            r.horizontal_rms_m
        );
        assert!((r.take_path_m - 3.3).abs() < 1e-3, "{}", r.take_path_m);
        let fraction = r.horizontal_fraction.unwrap();
        assert!((fraction - expected / 3.0).abs() < 1e-4, "{fraction}");
        // Feet planted in the truth slide in the take wherever the take's root moves.
        assert!(r.foot_skate_mps.unwrap() > 0.01);
    }

    #[test]
    fn a_take_lifted_by_five_centimetres_is_five_centimetres_off_the_floor() {
        let truth = synthetic::kneel(&body()).unwrap().clip.poses().to_vec();
        let take = moved(&truth, |_| 0.05 * Vec3::Y);
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        assert!((r.floor_mean_m - 0.05).abs() < 1e-6, "{}", r.floor_mean_m);
        assert!(
            (r.hips_height_mean_m - 0.05).abs() < 1e-6,
            "{}",
            r.hips_height_mean_m
        );
        assert!(r.horizontal_rms_m < 1e-9);
        // Its feet move across the floor exactly as the truth's.
        assert!(r.foot_skate_relative_mps.unwrap() < 1e-4);
        assert!((r.foot_skate_mps.unwrap() - r.truth_skate_mps.unwrap()).abs() < 1e-4);
        assert!(r.segment_p95_deg < 1e-4, "{}", r.segment_p95_deg);
        // A body that stays in place has no path to be a fraction of.
        let still = synthetic::stand(&body(), 0.5)
            .unwrap()
            .clip
            .poses()
            .to_vec();
        let r = score(&body(), &still, &still, 120.0, &chords()).unwrap();
        assert!(r.truth_path_m < MIN_PATH_M);
        assert_eq!(r.horizontal_fraction, None);
    }

    #[test]
    fn a_floor_that_is_lower_in_the_truth_is_shifted_away() {
        // The truth's floor at y = −0.2 (its whole motion 20 cm lower): shifted back up.
        let take = synthetic::vertical_jump(&body(), 0.3)
            .unwrap()
            .clip
            .poses()
            .to_vec();
        let truth = moved(&take, |_| -0.2 * Vec3::Y);
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        assert!(
            (r.truth_floor_shift_m - 0.2).abs() < 1e-5,
            "{}",
            r.truth_floor_shift_m
        );
        assert!(r.floor_mean_m < 1e-5 && r.hips_height_mean_m < 1e-5);
    }

    #[test]
    fn feet_sliding_during_truth_contact_skate_at_their_speed() {
        // The take drifts forward at 0.1 m/s on top of the walk: wherever the truth has a
        // foot planted, the take's foot moves at exactly that speed; swinging feet (fast
        // in the truth) are not counted.
        let truth = walk();
        let take = moved(&truth, |k| 0.1 * k as f32 / 120.0 * Vec3::Z);
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        for f in &r.feet {
            let v = f.relative_skate_mps.unwrap();
            assert!((v - 0.1).abs() < 2e-3, "{}: {v}", f.foot);
            assert!((0.3..0.9).contains(&f.truth_contact_fraction), "{f:?}");
            // The take's own foot speed: the drift on top of the truth's small motion.
            let (take, truth) = (f.skate_mps.unwrap(), f.truth_skate_mps.unwrap());
            assert!(truth < 0.03 && take > 0.07, "{f:?}");
        }
        assert!((r.foot_skate_relative_mps.unwrap() - 0.1).abs() < 2e-3);
        // A foot sliding in the truth itself is not in contact: in a truth that drifts at
        // 0.3 m/s (above the 0.2 m/s limit) no foot is ever planted.
        let drifting = moved(&truth, |k| 0.3 * k as f32 / 120.0 * Vec3::Z);
        let r = score(&body(), &truth, &drifting, 120.0, &chords()).unwrap();
        assert_eq!(r.truth_contact_fraction, 0.0);
        assert_eq!(r.foot_skate_mps, None);
    }

    #[test]
    fn a_take_that_stands_still_where_the_truth_slides_does_not_skate() {
        // The truth stands and slides backwards at 5 cm/s (slow enough to count as
        // planted); the take stands still. Its feet do not move: no skate, while relative
        // to the truth's feet it moves at their 5 cm/s.
        let take = synthetic::stand(&body(), 4.0)
            .unwrap()
            .clip
            .poses()
            .to_vec();
        let truth = moved(&take, |k| -0.05 * k as f32 / 120.0 * Vec3::Z);
        let r = score(&body(), &take, &truth, 120.0, &chords()).unwrap();
        assert!(
            r.truth_contact_fraction > 0.99,
            "{}",
            r.truth_contact_fraction
        );
        assert!(r.foot_skate_mps.unwrap() < 1e-4, "{:?}", r.foot_skate_mps);
        for v in [r.foot_skate_relative_mps, r.truth_skate_mps] {
            assert!((v.unwrap() - 0.05).abs() < 1e-3, "{v:?}");
        }
        for f in &r.feet {
            assert!(f.skate_mps.unwrap() < 1e-4, "{f:?}");
            assert!((f.relative_skate_mps.unwrap() - 0.05).abs() < 1e-3, "{f:?}");
        }
    }

    #[test]
    fn minutes_are_scored_separately() {
        // Three minutes of standing, the take's head tipped 10° in the second minute only.
        let s = body();
        let truth = synthetic::stand(&s, 150.0).unwrap().clip.poses().to_vec();
        let mut take = truth.clone();
        for p in &mut take[60 * 120..120 * 120] {
            let q = p.rotation(Joint::Head);
            p.set_rotation(Joint::Head, Quat::from_rotation_x(10f32.to_radians()) * q);
        }
        let r = score(&s, &take, &truth, 120.0, &chords()).unwrap();
        assert_eq!(r.per_minute.len(), 3);
        assert_eq!(r.per_minute[0].frames, 7200);
        assert_eq!(r.per_minute[2].frames, truth.len() - 14400);
        assert_eq!(r.per_minute[0].segment_mean_deg, 0.0);
        assert!(r.per_minute[1].segment_mean_deg > 0.5);
        assert_eq!(r.per_minute[1].limb_mean_deg, 0.0);
        assert_eq!(r.per_minute[2].segment_p95_deg, 0.0);
        let head = r.segments.iter().find(|c| c.name == "head").unwrap();
        assert!((head.p95_deg - 10.0).abs() < 0.05, "{}", head.p95_deg);
    }

    #[test]
    fn the_truth_loops_like_the_suit() {
        let clip = synthetic::vertical_jump(&body(), 0.2).unwrap().clip;
        let d = clip.duration();
        let frames = (2.5 * d * 100.0) as usize;
        let looped = truth_poses(&clip, frames, 100.0, true);
        let held = truth_poses(&clip, frames, 100.0, false);
        let k = (1.5 * d * 100.0) as usize;
        assert_eq!(looped[k], looped_clip_pose(&clip, k as f64 / 100.0));
        assert_ne!(looped[k], clip.sample(k as f64 / 100.0 - d));
        assert_eq!(held[k], *clip.poses().last().unwrap());
        assert_eq!(looped[3], clip.sample(0.03));
        // Exactly what the suit's timeline plays after its prelude.
        let timeline = mocap_core::sim::Timeline::new(
            &body(),
            clip.clone(),
            mocap_core::sim::Prelude::NONE,
            true,
        );
        assert_eq!(looped[k], timeline.pose_at(k as f64 / 100.0));
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let s = body();
        let poses = walk();
        let e = score(&s, &poses, &poses[1..], 120.0, &chords()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "the take has {} frames but the truth {}",
                poses.len(),
                poses.len() - 1
            )
        );
        assert!(matches!(
            score(&s, &[], &[], 120.0, &chords()),
            Err(TruthError::EmptyTake)
        ));
        assert!(matches!(
            score(&s, &poses, &poses, 0.0, &chords()),
            Err(TruthError::BadFps(_))
        ));
        let mut bad = poses.clone();
        bad[7].root_position.x = f32::NAN;
        let e = score(&s, &bad, &poses, 120.0, &chords()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "frame 7 of the take holds a non-finite rotation or root position"
        );
        let e = score_take(b"not a bvh", b"", 1.75, false, &BodyMap::default()).unwrap_err();
        assert!(e.to_string().starts_with("the take: "), "{e}");
    }
}
