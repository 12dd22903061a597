//! From segment orientations to a whole skeleton pose.
//!
//! Measured segments come from their sensors (`W · Q · M⁻¹`, see [`super::calibrate`]);
//! the rest are filled in:
//!
//! - **Hips** without a pelvis sensor: [`estimate_pelvis`] from the torso (chest, or
//!   upper chest, or spine) and the thighs: the torso's heading pulled towards the
//!   knees', and half the torso's lean.
//! - **Spine** between hips and chest: halfway between them (slerp).
//! - **Neck** between the upper chest and the head: [`estimate_neck`], half of the
//!   head's bend on the chest and half of its turn about its own axis (the rest happens
//!   at the top of the neck, the atlas joints).
//! - Everything else without a sensor (shoulders, hands, feet, toes, unmeasured limbs)
//!   follows its parent: its local rotation stays the T-pose's identity, so hands and
//!   feet continue their lower limb.
//!
//! Then the thesis' parent-inverse step turns world rotations into the local rotations a
//! skeleton is driven with: `local = world_parent⁻¹ · world`. The root stays at its rest
//! position (IMUs alone give no root translation).

use super::calibrate::{Calibration, vertical_twist};
use crate::skeleton::{Joint, Pose, Skeleton};
use glam::{Quat, Vec3};

/// A solved frame: every joint's world rotation and the local pose.
#[derive(Clone, Debug, PartialEq)]
pub struct SolvedBody {
    /// `bone_to_world` of every joint (Bevy world, Y up).
    pub world: [Quat; Joint::COUNT],
    /// Which joints came from a sensor this frame.
    pub measured: [bool; Joint::COUNT],
    /// Local rotations (`bone_to_parent`) for driving a skeleton.
    pub pose: Pose,
}

/// Solves poses for one skeleton.
#[derive(Clone, Debug)]
pub struct BodySolver {
    skeleton: Skeleton,
}

impl BodySolver {
    /// A solver for `skeleton`.
    pub fn new(skeleton: Skeleton) -> Self {
        BodySolver { skeleton }
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Solves a frame. `reading(key)` gives a sensor's latest `sensor → sensor-world`
    /// orientation, or `None` if it has none; non-finite readings are treated as absent.
    pub fn solve(
        &self,
        calibration: &Calibration,
        reading: impl Fn(super::SensorKey) -> Option<Quat>,
    ) -> SolvedBody {
        solve_body(&self.skeleton, calibration, reading)
    }

    /// Fills unmeasured joints and computes local rotations.
    pub fn fill(&self, measured_world: [Option<Quat>; Joint::COUNT]) -> SolvedBody {
        fill_body(&self.skeleton, measured_world)
    }
}

/// [`BodySolver::solve`] on a borrowed skeleton.
pub fn solve_body(
    skeleton: &Skeleton,
    calibration: &Calibration,
    reading: impl Fn(super::SensorKey) -> Option<Quat>,
) -> SolvedBody {
    fill_body(skeleton, measure_segments(calibration, reading))
}

/// The measured segments of a frame: each calibrated sensor's reading turned into its
/// segment's `bone_to_world` (`None` for joints without a reading; non-finite readings
/// count as none). [`fill_body`] makes the rest of the pose from them.
pub fn measure_segments(
    calibration: &Calibration,
    reading: impl Fn(super::SensorKey) -> Option<Quat>,
) -> [Option<Quat>; Joint::COUNT] {
    let mut measured_world: [Option<Quat>; Joint::COUNT] = [None; Joint::COUNT];
    for s in &calibration.sensors {
        if let Some(q) = reading(s.key).filter(|q| q.is_finite() && q.length_squared() > 0.5) {
            let w = s.segment_to_world(q.normalize());
            if w.is_finite() {
                measured_world[s.joint.index()] = Some(w);
            }
        }
    }
    measured_world
}

/// [`BodySolver::fill`] on a borrowed skeleton.
pub fn fill_body(skeleton: &Skeleton, measured_world: [Option<Quat>; Joint::COUNT]) -> SolvedBody {
    let m = |j: Joint| measured_world[j.index()];
    let mut world = [Quat::IDENTITY; Joint::COUNT];
    let torso = [Joint::Chest, Joint::UpperChest, Joint::Spine]
        .into_iter()
        .find_map(m);
    for bone in skeleton.bones() {
        let j = bone.joint;
        let parent = skeleton
            .parent(j)
            .map_or(Quat::IDENTITY, |p| world[p.index()]);
        world[j.index()] = match (m(j), j) {
            (Some(q), _) => q,
            (None, Joint::Hips) => torso.map_or(Quat::IDENTITY, |t| {
                estimate_pelvis(t, m(Joint::LeftUpperLeg), m(Joint::RightUpperLeg))
            }),
            (None, Joint::Spine) => match m(Joint::Chest).or(m(Joint::UpperChest)) {
                Some(chest) => parent.slerp(chest, 0.5),
                None => parent,
            },
            (None, Joint::Neck) => match m(Joint::Head) {
                Some(head) => estimate_neck(parent, head),
                None => parent,
            },
            (None, _) => parent,
        }
        .normalize();
    }
    let mut pose = skeleton.rest_pose();
    for bone in skeleton.bones() {
        let j = bone.joint;
        let parent = skeleton
            .parent(j)
            .map_or(Quat::IDENTITY, |p| world[p.index()]);
        pose.set_rotation(j, parent.inverse() * world[j.index()]);
    }
    let measured = core::array::from_fn(|i| measured_world[i].is_some());
    SolvedBody {
        world,
        measured,
        pose,
    }
}

/// How much of the head's bend on the upper chest (the tilt of its long axis: nodding,
/// bending sideways) the neck segment takes; the rest happens at the top of the neck,
/// at the head's own joints (occiput and atlas). Half: the lower neck and those joints
/// share a nod about evenly in the neck's range of motion.
pub const NECK_BEND_SHARE: f32 = 0.5;

/// How much of the head's turn about its own long axis the neck segment takes: the
/// atlas–axis joint carries about half of a head turn.
pub const NECK_TURN_SHARE: f32 = 0.5;

/// The neck without its own sensor, from the upper chest's and the head's
/// `bone_to_world`. The head's rotation on the chest is split into a turn about the
/// head's own long axis (+Y of its bone, applied first) and the bend that then tilts
/// that axis; the neck takes [`NECK_BEND_SHARE`] of the bend and [`NECK_TURN_SHARE`] of
/// the turn. Only the bend moves the neck's chord (the head joint's position); a single
/// slerp of the whole rotation, as before 2026-12-16, let a turned head tilt the neck
/// when it nodded.
///
/// ```
/// use glam::{Quat, Vec3};
/// use mocap_core::solve::body::{estimate_neck, NECK_BEND_SHARE, NECK_TURN_SHARE};
/// // A nod forward (0.5 rad about the body's left, +X): the neck takes half of it.
/// let neck = estimate_neck(Quat::IDENTITY, Quat::from_rotation_x(0.5));
/// assert!(neck.angle_between(Quat::from_rotation_x(0.5 * NECK_BEND_SHARE)) < 1e-5);
/// // Turning the head alone turns the neck about its own axis and does not tilt it.
/// let neck = estimate_neck(Quat::IDENTITY, Quat::from_rotation_y(1.0));
/// assert!(neck.angle_between(Quat::from_rotation_y(NECK_TURN_SHARE)) < 1e-5);
/// assert!((neck * Vec3::Y).angle_between(Vec3::Y) < 1e-5);
/// ```
pub fn estimate_neck(upper_chest: Quat, head: Quat) -> Quat {
    let mut on_chest = (upper_chest.inverse() * head).normalize();
    if on_chest.w < 0.0 {
        on_chest = -on_chest;
    }
    // Twist about +Y (the head's own axis, applied first), and the swing that follows.
    let twist = Quat::from_xyzw(0.0, on_chest.y, 0.0, on_chest.w);
    let twist = if twist.length_squared() > 1e-12 {
        twist.normalize()
    } else {
        // A half-turn bend: no twist can be told apart; count it all as bend.
        Quat::IDENTITY
    };
    let bend = on_chest * twist.inverse();
    let neck =
        Quat::IDENTITY.slerp(bend, NECK_BEND_SHARE) * Quat::IDENTITY.slerp(twist, NECK_TURN_SHARE);
    (upper_chest * neck).normalize()
}

/// How much of the torso's lean (its tilt away from upright) the pelvis shares.
pub const PELVIS_LEAN_SHARE: f32 = 0.5;

/// Weight of each thigh's facing in the pelvis heading (the torso's counts 1).
pub const THIGH_HEADING_WEIGHT: f32 = 0.25;

/// The pelvis without its own sensor, from the torso (`bone_to_world` of the chest, or
/// the nearest measured torso segment) and the thighs when they are measured.
///
/// - **Heading**: where the torso faces, pulled a little towards where the knees face
///   (each thigh's front plus its direction, so a thigh lifted forward still counts):
///   the pelvis turns with the legs when the upper body twists against them.
/// - **Lean**: half the torso's lean ([`PELVIS_LEAN_SHARE`]): bending forward or
///   sideways is shared between the hips and the lumbar spine (the lumbopelvic rhythm).
pub fn estimate_pelvis(torso: Quat, left_thigh: Option<Quat>, right_thigh: Option<Quat>) -> Quat {
    let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
    let mut facing = flat(torso * Vec3::Z).normalize_or_zero();
    for thigh in [left_thigh, right_thigh].into_iter().flatten() {
        facing += THIGH_HEADING_WEIGHT * (flat(thigh * Vec3::Z) + flat(thigh * Vec3::NEG_Y));
    }
    let torso_heading = Quat::from_rotation_y(vertical_twist(torso));
    let heading = if facing.length_squared() > 1e-8 {
        Quat::from_rotation_y(facing.x.atan2(facing.z))
    } else {
        torso_heading
    };
    let lean = torso_heading.inverse() * torso;
    (heading * Quat::IDENTITY.slerp(lean, PELVIS_LEAN_SHARE)).normalize()
}
