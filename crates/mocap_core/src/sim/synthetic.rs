//! Procedural motions with exact ground truth: where the body is in the room and which
//! points touch the floor, known by construction rather than measured.
//!
//! Each motion is a [`SyntheticClip`]: a [`PoseClip`] on a given canonical [`Skeleton`]
//! (see [`Skeleton::humanoid`]) at [`FPS`] frames per second plus, for every frame, the
//! [`ContactPoint`]s held on the floor in that frame. They exist to test what a take can
//! only approximate: the root-motion solver (does the body travel the right distance, do
//! the feet stay planted, does a jump land where it took off) and the truth report of
//! `mocap record --simulate`.
//!
//! ## Frames and units
//! The skeleton's own frame: right-handed, +Y up, the body starts facing +Z (its left is
//! +X), the floor is `y = 0`; metres, seconds, radians. Time 0 is the first frame; frame
//! `k` is at `k / FPS`. The root position is the world position of `Hips`.
//!
//! ## How the exactness is built in
//! The pelvis (root position and rotation), the upper body and every foot are scripted;
//! the legs are then solved by analytic two-bone inverse kinematics from each hip joint to
//! its ankle target, the knee bending towards the pelvis' front (for the straight-ahead
//! motions here that is the sagittal plane). A foot's target is derived from the point it
//! rests on, so what rests stays put:
//!
//! - **flat**: heel and ball (and the toe tip) on the floor: the rest pose's foot, turned
//!   about the vertical;
//! - **rolling on the heel** (heel strike): the foot turns about its heel point, toes up;
//! - **rolling on the ball** (heel rise, toe-off, tucked toes when kneeling): the foot
//!   turns about the ball of the foot while the toes stay flat on the floor, so ball and
//!   toe tip stay put;
//!
//! (The toe tip is not a [`ContactPoint`], but it never goes below the floor either.)
//! - **swing**: in the air, between two such states, with zero velocity at both ends.
//!
//! The frame lists exactly the points of those states ([`SyntheticClip::contacts`]) plus
//! knees resting on the floor. Those points are at `y = 0` and do not move while listed
//! (to float precision, about 1e-6 m); no point of the body is ever below the floor;
//! the lowest contact point is at `y = 0` in every frame that lists a contact (every
//! frame but a jump's flight). Hip heights are chosen so both legs reach their targets:
//! for walking, the highest hips the legs allow at each instant
//! (`ankle height + √(L² − horizontal²)`, `L` the leg length), smoothed by a morphological
//! opening (a running minimum, then a running mean of the same width) that never exceeds
//! that limit; this is also what makes the hips bob.
//!
//! | motion | what is exact |
//! |---|---|
//! | [`stand`] | both feet flat and still throughout; the hips sway a centimetre or so |
//! | [`walk`] | the root travels exactly `distance_m` along +Z (x and heading unchanged), from and to feet together; every footfall still while on the floor |
//! | [`turn_and_walk`] | a metre straight, an arc turning by a given angle, a metre straight: the root follows the path and ends turned by exactly that angle; footfalls still |
//! | [`kneel`] | the right knee then the left come down onto the floor (kneecaps and tucked toes resting), hold, and rise back through the same poses in reverse; the pelvis height while kneeling follows from the leg lengths |
//! | [`sit`] | both feet flat and still while the seat comes down behind them onto the floor, sits 2 s and rises back through the same poses; the root height while sitting follows from the seat's place below the pelvis |
//! | [`vertical_jump`] | crouch, push-off, a ballistic flight of the whole body under [`GRAVITY`] whose apex is `height_m` above take-off, landing on the take-off footprints, recovery |
//!
//! Same arguments, same clip: nothing is random.

use crate::bvh::{EulerOrder, WriteOptions, from_pose_clip};
use crate::skeleton::{ClipError, Joint, MAX_FRAMES, Pose, PoseClip, Skeleton};
use crate::solve::{ContactPoint, ContactPoints};
use glam::{Mat3, Quat, Vec3};
use std::f32::consts::PI;

/// Frame rate of every synthetic clip, frames per second.
pub const FPS: f64 = 120.0;

/// Gravity of the jump's flight, m/s².
pub const GRAVITY: f32 = 9.81;

/// Why a synthetic motion could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SyntheticError {
    /// A parameter is outside the range the motion supports.
    #[error("{name} must be {expected}, got {value}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// What it must be.
        expected: &'static str,
        /// What was given.
        value: f64,
    },
    /// The skeleton lacks a joint the motions need (both legs with feet and toes).
    #[error(
        "the skeleton has no {0}: synthetic motions need a canonical humanoid with both legs, feet and toes"
    )]
    MissingJoint(Joint),
    /// The legs cannot reach where the motion puts the feet.
    #[error(
        "{motion}: at {time:.3} s the {leg} leg would need {needed:.3} m but is {length:.3} m long{hint}"
    )]
    Unreachable {
        /// The motion.
        motion: &'static str,
        /// When, seconds from the first frame.
        time: f64,
        /// `left` or `right`.
        leg: &'static str,
        /// Hip-to-ankle distance asked for, metres.
        needed: f32,
        /// The leg's length, metres.
        length: f32,
        /// What to change, if the user can.
        hint: &'static str,
    },
    /// The skeleton's proportions do not allow the motion's poses.
    #[error("{0}")]
    Proportions(&'static str),
    /// The motion would make too many frames.
    #[error(transparent)]
    Clip(#[from] ClipError),
}

/// A synthetic motion: the clip and which points rest on the floor in each frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticClip {
    /// Short name (`walk`, `kneel`, …), also the file stem the clip generator uses.
    pub name: &'static str,
    /// The poses at [`FPS`].
    pub clip: PoseClip,
    /// Per frame, the contact points resting on the floor (at `y = 0`, not moving while
    /// listed); empty only while the body is in the air.
    pub contacts: Vec<Vec<ContactPoint>>,
}

impl SyntheticClip {
    /// Whether anything rests on the floor in `frame` (false in flight or past the end).
    pub fn is_supported(&self, frame: usize) -> bool {
        self.contacts.get(frame).is_some_and(|c| !c.is_empty())
    }

    /// Whether `point` rests on the floor in `frame`.
    pub fn in_contact(&self, frame: usize, point: ContactPoint) -> bool {
        self.contacts.get(frame).is_some_and(|c| c.contains(&point))
    }
}

// ---------------------------------------------------------------------------------------
// Geometry of the body
// ---------------------------------------------------------------------------------------

const LEFT: usize = 0;
const RIGHT: usize = 1;
const LEG_NAMES: [&str; 2] = ["left", "right"];

struct LegJoints {
    upper: Joint,
    lower: Joint,
    foot: Joint,
    toes: Joint,
    heel: ContactPoint,
    ball: ContactPoint,
    knee: ContactPoint,
}

const LEGS: [LegJoints; 2] = [
    LegJoints {
        upper: Joint::LeftUpperLeg,
        lower: Joint::LeftLowerLeg,
        foot: Joint::LeftFoot,
        toes: Joint::LeftToes,
        heel: ContactPoint::LeftHeel,
        ball: ContactPoint::LeftBall,
        knee: ContactPoint::LeftKnee,
    },
    LegJoints {
        upper: Joint::RightUpperLeg,
        lower: Joint::RightLowerLeg,
        foot: Joint::RightFoot,
        toes: Joint::RightToes,
        heel: ContactPoint::RightHeel,
        ball: ContactPoint::RightBall,
        knee: ContactPoint::RightKnee,
    },
];

/// One leg's rest geometry, each vector in its bone's frame (rest rotations are identity).
#[derive(Clone, Copy, Debug)]
struct LegGeom {
    /// Hip joint relative to `Hips`, in the pelvis frame.
    hip: Vec3,
    /// Knee relative to the hip joint (thigh).
    thigh: Vec3,
    /// Ankle relative to the knee (shank).
    shank: Vec3,
    /// Ball of the foot relative to the ankle.
    foot: Vec3,
    /// Heel contact point relative to the ankle.
    heel: Vec3,
    /// Kneecap contact point relative to the knee, in the shank frame.
    kneecap: Vec3,
    /// Rest position of the ankle in the world.
    ankle_rest: Vec3,
}

impl LegGeom {
    fn length(&self) -> f32 {
        self.thigh.length() + self.shank.length()
    }
}

/// The skeleton plus what the motions need to know about it.
struct Rig<'a> {
    skeleton: &'a Skeleton,
    height: f32,
    legs: [LegGeom; 2],
    /// The seat contact point relative to `Hips`, in the pelvis frame.
    seat: Vec3,
}

impl<'a> Rig<'a> {
    fn new(skeleton: &'a Skeleton) -> Result<Rig<'a>, SyntheticError> {
        let need = |j: Joint| {
            if skeleton.contains(j) {
                Ok(())
            } else {
                Err(SyntheticError::MissingJoint(j))
            }
        };
        need(Joint::Hips)?;
        let contacts = ContactPoints::new(skeleton);
        let offset_of = |p: ContactPoint| {
            contacts
                .points()
                .iter()
                .find(|(q, _, _)| *q == p)
                .map(|&(_, _, o)| o)
        };
        let mut legs = [None, None];
        for (slot, lj) in legs.iter_mut().zip(&LEGS) {
            for j in [lj.upper, lj.lower, lj.foot, lj.toes] {
                need(j)?;
            }
            if skeleton.parent(lj.upper) != Some(Joint::Hips) {
                return Err(SyntheticError::MissingJoint(Joint::Hips));
            }
            let offset = |j: Joint| skeleton.bone(j).map_or(Vec3::ZERO, |b| b.offset);
            *slot = Some(LegGeom {
                hip: offset(lj.upper),
                thigh: offset(lj.lower),
                shank: offset(lj.foot),
                foot: offset(lj.toes),
                heel: offset_of(lj.heel).unwrap_or(Vec3::ZERO),
                kneecap: offset_of(lj.knee).unwrap_or(Vec3::ZERO),
                ankle_rest: skeleton.rest_position(lj.foot).unwrap_or(Vec3::ZERO),
            });
        }
        let [Some(left), Some(right)] = legs else {
            return Err(SyntheticError::MissingJoint(Joint::LeftUpperLeg));
        };
        Ok(Rig {
            skeleton,
            height: skeleton.height(),
            legs: [left, right],
            seat: offset_of(ContactPoint::Seat).unwrap_or(Vec3::ZERO),
        })
    }

    fn rest_root(&self) -> Vec3 {
        self.skeleton.rest_pose().root_position
    }
}

// ---------------------------------------------------------------------------------------
// Feet
// ---------------------------------------------------------------------------------------

/// Which points of a foot rest on the floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rest {
    Air,
    Flat,
    Heel,
    Ball,
}

/// Where a foot is: ankle position, foot and toes world rotations, what rests.
#[derive(Clone, Copy, Debug)]
struct FootState {
    ankle: Vec3,
    foot: Quat,
    toes: Quat,
    rest: Rest,
}

/// A flat footprint: the ankle's position with the foot flat, and the foot's heading.
#[derive(Clone, Copy, Debug)]
struct Print {
    ankle: Vec3,
    yaw: f32,
}

impl Print {
    /// The rest footprint of a leg moved by `(dx, dz)`.
    fn rest(g: &LegGeom, dx: f32, dz: f32) -> Print {
        Print {
            ankle: g.ankle_rest + Vec3::new(dx, 0.0, dz),
            yaw: 0.0,
        }
    }

    fn heading(&self) -> Quat {
        Quat::from_rotation_y(self.yaw)
    }

    fn flat(&self) -> FootState {
        FootState {
            ankle: self.ankle,
            foot: self.heading(),
            toes: self.heading(),
            rest: Rest::Flat,
        }
    }

    /// Turned about the ball by `pitch` (positive: heel up), toes flat on the floor.
    fn on_ball(&self, g: &LegGeom, pitch: f32) -> FootState {
        let ball = self.ankle + self.heading() * g.foot;
        let foot = self.heading() * Quat::from_rotation_x(pitch);
        FootState {
            ankle: ball - foot * g.foot,
            foot,
            toes: self.heading(),
            rest: if pitch == 0.0 { Rest::Flat } else { Rest::Ball },
        }
    }

    /// Turned about the heel by `pitch` (negative: toes up), toes following the foot.
    fn on_heel(&self, g: &LegGeom, pitch: f32) -> FootState {
        let heel = self.ankle + self.heading() * g.heel;
        let foot = self.heading() * Quat::from_rotation_x(pitch);
        FootState {
            ankle: heel - foot * g.heel,
            foot,
            toes: foot,
            rest: if pitch == 0.0 { Rest::Flat } else { Rest::Heel },
        }
    }
}

/// In the air between two states at fraction `s` ∈ [0, 1]: the ankle eases from one to
/// the other and rises by `lift · sin²(πs)`; the foot and toes turn with the same ease.
/// Velocity is zero at both ends. At `s = 1` it is `to`, resting as `to` rests.
fn swing(from: &FootState, to: &FootState, s: f32, lift: f32) -> FootState {
    if s >= 1.0 {
        return *to;
    }
    if s <= 0.0 {
        return *from;
    }
    let e = ease(s);
    let bump = (PI * s).sin().powi(2);
    let toes_from = from.foot.inverse() * from.toes;
    let toes_to = to.foot.inverse() * to.toes;
    let foot = from.foot.slerp(to.foot, e).normalize();
    FootState {
        ankle: from.ankle.lerp(to.ankle, e) + Vec3::Y * (lift * bump),
        foot,
        toes: (foot * toes_from.slerp(toes_to, e)).normalize(),
        rest: Rest::Air,
    }
}

fn foot_points(leg: usize, rest: Rest, out: &mut Vec<ContactPoint>) {
    let l = &LEGS[leg];
    match rest {
        Rest::Air => {}
        Rest::Flat => out.extend([l.heel, l.ball]),
        Rest::Heel => out.push(l.heel),
        Rest::Ball => out.push(l.ball),
    }
}

/// Quintic ease 0 → 1 with zero first and second derivatives at both ends.
fn ease(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// Fraction of the way through `[start, start + length]` at `t`, clamped to [0, 1].
fn phase(t: f64, start: f64, length: f64) -> f32 {
    if length <= 0.0 {
        return if t >= start { 1.0 } else { 0.0 };
    }
    ((t - start) / length).clamp(0.0, 1.0) as f32
}

// ---------------------------------------------------------------------------------------
// Whole-body poses
// ---------------------------------------------------------------------------------------

/// The scripted upper body.
#[derive(Clone, Copy, Debug)]
struct Upper {
    /// Heading of the trunk, head and arms about +Y (0: facing +Z).
    heading: f32,
    /// Pelvis world rotation.
    pelvis: Quat,
    /// Forward lean of the trunk relative to the pelvis, spread over the spine joints.
    lean: f32,
    /// Twist of the trunk relative to the pelvis about its long axis.
    twist: f32,
    /// Sideways bend of the trunk (positive: towards the body's right).
    side: f32,
    /// Arms swung forward from hanging at the sides (left, right), radians.
    arm: [f32; 2],
    /// Elbow flexion (left, right), radians.
    elbow: [f32; 2],
}

impl Default for Upper {
    fn default() -> Self {
        Upper {
            heading: 0.0,
            pelvis: Quat::IDENTITY,
            lean: 0.0,
            twist: 0.0,
            side: 0.0,
            arm: [0.0; 2],
            elbow: [0.2; 2],
        }
    }
}

/// A hip-to-ankle distance the legs cannot reach.
#[derive(Clone, Copy, Debug)]
struct Reach {
    leg: usize,
    needed: f32,
    length: f32,
}

impl Rig<'_> {
    fn hip_joint(&self, leg: usize, root: Vec3, pelvis: Quat) -> Vec3 {
        root + pelvis * self.legs[leg].hip
    }

    /// Thigh and shank world rotations putting the ankle on `ankle` (two-bone IK, knee
    /// towards `pole`).
    fn leg_ik(
        &self,
        leg: usize,
        root: Vec3,
        pelvis: Quat,
        ankle: Vec3,
    ) -> Result<(Quat, Quat), Reach> {
        let g = &self.legs[leg];
        let hip = self.hip_joint(leg, root, pelvis);
        let (l1, l2) = (g.thigh.length(), g.shank.length());
        let d = ankle - hip;
        let dist = d.length();
        let reach = Reach {
            leg,
            needed: dist,
            length: l1 + l2,
        };
        if !(dist.is_finite() && dist <= (l1 + l2) * (1.0 + 2e-6) && dist > (l1 - l2).abs() + 1e-4)
        {
            return Err(reach);
        }
        let dist = dist.min(l1 + l2);
        let dn = d / d.length();
        let pole = pelvis * Vec3::Z;
        let pp = (pole - dn * pole.dot(dn)).normalize_or(pelvis * -Vec3::Y);
        let a = (l1 * l1 - l2 * l2 + dist * dist) / (2.0 * dist);
        let r = (l1 * l1 - a * a).max(0.0).sqrt();
        let knee = hip + dn * a + pp * r;
        let hinge = pp.cross(dn).normalize();
        let thigh = frame_rotation(g.thigh, Vec3::X, knee - hip, hinge);
        let shank = frame_rotation(g.shank, Vec3::X, ankle - knee, hinge);
        Ok((thigh, shank))
    }

    /// The pose for a root position, upper body and both feet; the legs are solved.
    fn pose(&self, root: Vec3, upper: &Upper, feet: &[FootState; 2]) -> Result<Pose, Reach> {
        let mut world: [Option<Quat>; Joint::COUNT] = [None; Joint::COUNT];
        let mut local: [Option<Quat>; Joint::COUNT] = [None; Joint::COUNT];
        world[Joint::Hips.index()] = Some(upper.pelvis);
        let spine: Vec<Joint> = [Joint::Spine, Joint::Chest, Joint::UpperChest]
            .into_iter()
            .filter(|&j| self.skeleton.contains(j))
            .collect();
        let n = spine.len().max(1) as f32;
        for j in &spine {
            local[j.index()] = Some(
                Quat::from_rotation_y(upper.twist / n)
                    * Quat::from_rotation_x(upper.lean / n)
                    * Quat::from_rotation_z(-upper.side / n),
            );
        }
        let heading = Quat::from_rotation_y(upper.heading);
        world[Joint::Head.index()] = Some(heading);
        let hang = [
            Quat::from_rotation_z(-PI / 2.0),
            Quat::from_rotation_z(PI / 2.0),
        ];
        let arms = [
            (Joint::LeftUpperArm, Joint::LeftLowerArm),
            (Joint::RightUpperArm, Joint::RightLowerArm),
        ];
        for (i, (upper_arm, fore_arm)) in arms.into_iter().enumerate() {
            let swing = upper.arm[i];
            world[upper_arm.index()] = Some(heading * Quat::from_rotation_x(-swing) * hang[i]);
            world[fore_arm.index()] =
                Some(heading * Quat::from_rotation_x(-swing - upper.elbow[i]) * hang[i]);
        }
        for (leg, foot) in feet.iter().enumerate() {
            let lj = &LEGS[leg];
            let (thigh, shank) =
                self.leg_ik(leg, root, upper.pelvis, foot.ankle)
                    .map_err(|mut r| {
                        r.leg = leg;
                        r
                    })?;
            world[lj.upper.index()] = Some(thigh);
            world[lj.lower.index()] = Some(shank);
            world[lj.foot.index()] = Some(foot.foot);
            world[lj.toes.index()] = Some(foot.toes);
        }
        let mut solved = [Quat::IDENTITY; Joint::COUNT];
        let mut pose = Pose::identity(root);
        for bone in self.skeleton.bones() {
            let j = bone.joint;
            let parent = self
                .skeleton
                .parent(j)
                .map_or(Quat::IDENTITY, |p| solved[p.index()]);
            let w = world[j.index()]
                .unwrap_or_else(|| parent * local[j.index()].unwrap_or(Quat::IDENTITY))
                .normalize();
            solved[j.index()] = w;
            pose.set_rotation(j, parent.inverse() * w);
        }
        Ok(pose)
    }
}

/// The rotation taking `rest` to the direction of `target` and the rest hinge axis to
/// `hinge` (each made orthogonal to its vector): a bone aimed without spurious twist.
fn frame_rotation(rest: Vec3, rest_hinge: Vec3, target: Vec3, hinge: Vec3) -> Quat {
    let basis = |v: Vec3, h: Vec3| {
        let a = v.normalize();
        let b = (h - a * h.dot(a)).normalize();
        Mat3::from_cols(a, b, a.cross(b))
    };
    let m = basis(target, hinge) * basis(rest, rest_hinge).transpose();
    Quat::from_mat3(&m).normalize()
}

/// One frame of a motion: pose and resting points.
struct Frame {
    pose: Pose,
    contacts: Vec<ContactPoint>,
}

/// Samples `at(t)` at every frame time in `[0, duration]` into a clip.
fn sample(
    name: &'static str,
    duration: f64,
    mut at: impl FnMut(f64) -> Result<Frame, SyntheticError>,
) -> Result<SyntheticClip, SyntheticError> {
    let count = (duration * FPS + 1e-6).floor() + 1.0;
    if !(count.is_finite() && count <= MAX_FRAMES as f64) {
        return Err(ClipError::TooManyFrames(count).into());
    }
    let mut poses = Vec::with_capacity(count as usize);
    let mut contacts = Vec::with_capacity(count as usize);
    for k in 0..count as usize {
        let f = at(k as f64 / FPS)?;
        poses.push(f.pose);
        contacts.push(f.contacts);
    }
    Ok(SyntheticClip {
        name,
        clip: PoseClip::new(1.0 / FPS, poses)?,
        contacts,
    })
}

fn unreachable(motion: &'static str, time: f64, r: Reach, hint: &'static str) -> SyntheticError {
    SyntheticError::Unreachable {
        motion,
        time,
        leg: LEG_NAMES[r.leg],
        needed: r.needed,
        length: r.length,
        hint,
    }
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), SyntheticError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SyntheticError::BadParameter {
            name,
            expected,
            value,
        })
    }
}

fn frame(
    rig: &Rig,
    motion: &'static str,
    t: f64,
    root: Vec3,
    upper: &Upper,
    feet: &[FootState; 2],
    extra: &[ContactPoint],
) -> Result<Frame, SyntheticError> {
    let pose = rig
        .pose(root, upper, feet)
        .map_err(|r| unreachable(motion, t, r, ""))?;
    let mut contacts = Vec::new();
    for (leg, f) in feet.iter().enumerate() {
        foot_points(leg, f.rest, &mut contacts);
    }
    contacts.extend_from_slice(extra);
    Ok(Frame { pose, contacts })
}

/// Highest root height at which both legs still reach their ankles (pelvis rotation
/// `pelvis`, root at `(x, ·, z)`); `None` if an ankle is horizontally out of reach.
fn reach_cap(rig: &Rig, root_xz: Vec3, pelvis: Quat, feet: &[FootState; 2]) -> Option<f32> {
    let mut cap = f32::INFINITY;
    for (leg, f) in feet.iter().enumerate() {
        let g = &rig.legs[leg];
        let hip = rig.hip_joint(leg, Vec3::new(root_xz.x, 0.0, root_xz.z), pelvis);
        let d = f.ankle - hip;
        let horizontal = (d.x * d.x + d.z * d.z).sqrt();
        let l = g.length();
        if horizontal >= l {
            return None;
        }
        // hip.y is the hip joint's height for a root at y = 0.
        cap = cap.min(f.ankle.y - hip.y + (l * l - horizontal * horizontal).sqrt());
    }
    Some(cap)
}

/// Morphological opening of `v` with half-width `w` (running minimum over `±w`, then a
/// Hann-weighted running mean over `±w`): smooth, and never above `v`.
fn opening(v: &[f32], w: usize) -> Vec<f32> {
    let n = v.len();
    let window = |i: usize| (i.saturating_sub(w), (i + w).min(n.saturating_sub(1)));
    let eroded: Vec<f32> = (0..n)
        .map(|i| {
            let (a, b) = window(i);
            v[a..=b].iter().copied().fold(f32::INFINITY, f32::min)
        })
        .collect();
    (0..n)
        .map(|i| {
            let (a, b) = window(i);
            let mut sum = 0.0f64;
            let mut weight = 0.0f64;
            for (j, &e) in eroded.iter().enumerate().take(b + 1).skip(a) {
                let x = (j as f64 - i as f64) / (w as f64 + 1.0);
                let k = 0.5 * (1.0 + (std::f64::consts::PI * x).cos());
                sum += k * f64::from(e);
                weight += k;
            }
            (sum / weight) as f32
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// The motions
// ---------------------------------------------------------------------------------------

/// Quiet standing for `seconds` (at least one frame's worth, at most an hour): feet flat
/// and still at their rest footprints, knees soft, the hips swaying by about a
/// centimetre front to back and side to side, the trunk and arms following a little.
///
/// Exact: every foot point (heel and ball of both feet) is listed as resting in
/// every frame and does not move; the lowest contact point is at `y = 0` throughout.
pub fn stand(skeleton: &Skeleton, seconds: f64) -> Result<SyntheticClip, SyntheticError> {
    check(
        "seconds",
        seconds,
        (0.0..=3600.0).contains(&seconds),
        "between 0 and 3600 seconds",
    )?;
    let rig = Rig::new(skeleton)?;
    let h = rig.height;
    let feet = [
        Print::rest(&rig.legs[LEFT], 0.0, 0.0).flat(),
        Print::rest(&rig.legs[RIGHT], 0.0, 0.0).flat(),
    ];
    let rest = rig.rest_root();
    sample("stand", seconds, |t| {
        // Sway envelope: grows in over the first second, so frame 0 is a calm stance.
        let env = ease((t / 1.0) as f32);
        let tf = t as f32;
        let ap =
            0.006 * h * ((2.0 * PI * 0.23 * tf).sin() + 0.4 * (2.0 * PI * 0.61 * tf + 1.0).sin());
        let ml =
            0.005 * h * ((2.0 * PI * 0.17 * tf + 0.5).sin() + 0.3 * (2.0 * PI * 0.47 * tf).sin());
        let xz = Vec3::new(rest.x + env * ml, 0.0, rest.z + env * ap);
        let upper = Upper {
            lean: env * 0.03 * (2.0 * PI * 0.31 * tf + 0.7).sin(),
            twist: env * 0.04 * (2.0 * PI * 0.13 * tf).sin(),
            side: env * 0.02 * (2.0 * PI * 0.19 * tf + 2.0).sin(),
            arm: [
                env * 0.05 * (2.0 * PI * 0.21 * tf).sin(),
                env * 0.05 * (2.0 * PI * 0.21 * tf + 2.5).sin(),
            ],
            ..Upper::default()
        };
        let cap = reach_cap(&rig, xz, upper.pelvis, &feet).ok_or(SyntheticError::Proportions(
            "stand: the legs cannot reach the feet",
        ))?;
        // Knees a little soft: 3 mm below straight legs.
        let root = Vec3::new(xz.x, cap - 0.003 * h / 1.75, xz.z);
        frame(&rig, "stand", t, root, &upper, &feet, &[])
    })
}

/// Walking along +Z from standing (feet together at the rest footprints) to standing
/// (feet together `distance_m` further on).
///
/// - `distance_m`: how far the root travels, metres (0.1 to 1000);
/// - `step_length_m`: wanted distance between successive footfalls (0.1 to 1.2 m; the
///   walk takes the nearest whole number of equal steps, at least one);
/// - `cadence_steps_per_s`: footfalls per second (0.5 to 3).
///
/// Each step lasts `1 / cadence`: a foot swings for 80 % of a step and stands for 120 %
/// (two double-support phases of 20 %); it strikes with the heel (toes up 15°), rolls
/// flat, rises on the ball (to 35°) and pushes off. The hips move at a constant speed
/// `step · cadence` between a one-step start-up and slow-down, bob as high as the legs
/// allow (see the module docs), and turn ±5° with the steps, the chest turning back; the
/// arms swing in counter-phase with the legs.
///
/// Exact: the root ends exactly `distance_m` along +Z from where it starts, at the same
/// x and height, with the same (identity) rotations as the first frame; every resting
/// foot point stays put at `y = 0`. An error says when the legs cannot make the steps.
pub fn walk(
    skeleton: &Skeleton,
    distance_m: f32,
    step_length_m: f32,
    cadence_steps_per_s: f32,
) -> Result<SyntheticClip, SyntheticError> {
    check(
        "distance_m",
        f64::from(distance_m),
        (0.1..=1000.0).contains(&distance_m),
        "between 0.1 and 1000 metres",
    )?;
    check(
        "step_length_m",
        f64::from(step_length_m),
        (0.1..=1.2).contains(&step_length_m),
        "between 0.1 and 1.2 metres",
    )?;
    let cadence = f64::from(cadence_steps_per_s);
    check(
        "cadence_steps_per_s",
        cadence,
        (0.5..=3.0).contains(&cadence_steps_per_s),
        "between 0.5 and 3 steps per second",
    )?;
    walk_along(
        skeleton,
        "walk",
        WalkPath::Straight { length: distance_m },
        step_length_m,
        cadence,
    )
}

/// Walking a straight metre along +Z, a circular arc of `radius_m` (0.5 to 20 m) turning
/// by `turn_deg` (positive: to the left, towards +X; at most 180° either way, not 0),
/// then a straight metre in the new heading, from standing to standing; steps as in
/// [`walk`] (`step_length_m`, `cadence_steps_per_s` likewise), each footprint turned to
/// the path's heading at its place and set half a hip width to its side.
///
/// Exact: the root follows the path (its end is where the path ends, the pelvis and head
/// end turned by exactly `turn_deg`), at the path's arc length `2 + radius · |turn|`;
/// every resting foot point stays put at `y = 0`.
pub fn turn_and_walk(
    skeleton: &Skeleton,
    turn_deg: f32,
    radius_m: f32,
    step_length_m: f32,
    cadence_steps_per_s: f32,
) -> Result<SyntheticClip, SyntheticError> {
    check(
        "turn_deg",
        f64::from(turn_deg),
        turn_deg != 0.0 && (-180.0..=180.0).contains(&turn_deg),
        "between -180 and 180 degrees, not 0",
    )?;
    check(
        "radius_m",
        f64::from(radius_m),
        (0.5..=20.0).contains(&radius_m),
        "between 0.5 and 20 metres",
    )?;
    check(
        "step_length_m",
        f64::from(step_length_m),
        (0.1..=1.2).contains(&step_length_m),
        "between 0.1 and 1.2 metres",
    )?;
    let cadence = f64::from(cadence_steps_per_s);
    check(
        "cadence_steps_per_s",
        cadence,
        (0.5..=3.0).contains(&cadence_steps_per_s),
        "between 0.5 and 3 steps per second",
    )?;
    walk_along(
        skeleton,
        "turn_and_walk",
        WalkPath::Turn {
            before: 1.0,
            radius: radius_m,
            angle: turn_deg.to_radians(),
            after: 1.0,
        },
        step_length_m,
        cadence,
    )
}

/// The ground path of a walk, relative to where it starts.
#[derive(Clone, Copy, Debug)]
enum WalkPath {
    /// Straight along +Z.
    Straight { length: f32 },
    /// Straight along +Z, an arc turning by `angle` (radians, positive to the left), then
    /// straight again.
    Turn {
        before: f32,
        radius: f32,
        angle: f32,
        after: f32,
    },
}

impl WalkPath {
    fn length(&self) -> f32 {
        match *self {
            WalkPath::Straight { length } => length,
            WalkPath::Turn {
                before,
                radius,
                angle,
                after,
            } => before + radius * angle.abs() + after,
        }
    }

    /// Position (y = 0) and heading (about +Y, 0 facing +Z) after `s` metres.
    fn at(&self, s: f32) -> (Vec3, f32) {
        let s = s.clamp(0.0, self.length());
        match *self {
            WalkPath::Straight { .. } => (Vec3::new(0.0, 0.0, s), 0.0),
            WalkPath::Turn {
                before,
                radius,
                angle,
                ..
            } => {
                if s <= before {
                    return (Vec3::new(0.0, 0.0, s), 0.0);
                }
                let sign = angle.signum();
                let left = |psi: f32| Vec3::new(psi.cos(), 0.0, -psi.sin());
                let start = Vec3::new(0.0, 0.0, before);
                let centre = start + left(0.0) * (radius * sign);
                let arc = radius * angle.abs();
                let psi = sign * (s - before).min(arc) / radius;
                let on_arc = centre - left(psi) * (radius * sign);
                let beyond = (s - before - arc).max(0.0);
                let forward = Vec3::new(psi.sin(), 0.0, psi.cos());
                (on_arc + forward * beyond, psi)
            }
        }
    }
}

/// The walk of [`walk`] and [`turn_and_walk`] along `path`.
fn walk_along(
    skeleton: &Skeleton,
    name: &'static str,
    path: WalkPath,
    step_length_m: f32,
    cadence: f64,
) -> Result<SyntheticClip, SyntheticError> {
    let rig = Rig::new(skeleton)?;
    let h = rig.height;
    let distance_m = path.length();
    let steps = (distance_m / step_length_m).round().max(1.0) as usize;
    let s = distance_m / steps as f32;
    let period = 1.0 / cadence;
    let rest = rig.rest_root();
    let start = Vec3::new(rest.x, 0.0, rest.z);
    // The footprint of a leg at arc length `at`: its rest place beside the root, turned
    // to the path's heading there.
    let print_at = |leg: usize, at: f32| {
        let (p, yaw) = path.at(at);
        let beside = rig.legs[leg].ankle_rest - start;
        Print {
            ankle: start + p + Quat::from_rotation_y(yaw) * beside,
            yaw,
        }
    };
    // u: time in steps since the hips start moving; footfall k (1..=steps+1) at u = k.
    let lead = 0.6;
    let u_end = (steps + 1) as f64;
    let duration = lead + (u_end + 0.15) * period + 0.6;
    let u_of = |t: f64| (t - lead) / period;
    let prints = |leg: usize| -> Vec<(f64, Print)> {
        // (landing u, footprint) of this leg's footfalls, after its initial one at u = -inf.
        let mut v = Vec::new();
        for k in 1..=steps + 1 {
            let side = if k % 2 == 1 { LEFT } else { RIGHT };
            if side == leg {
                v.push((k as f64, print_at(leg, k.min(steps) as f32 * s)));
            }
        }
        v
    };
    let schedule = [prints(LEFT), prints(RIGHT)];
    let (a_off, a_hs) = (35f32.to_radians(), -15f32.to_radians());
    let lift = 0.05 * h;
    let foot_at = |leg: usize, u: f64| -> FootState {
        let g = &rig.legs[leg];
        let list = &schedule[leg];
        // The print the foot stands on (or last stood on) and the next landing.
        let mut current = (f64::NEG_INFINITY, print_at(leg, 0.0));
        let mut next: Option<(f64, Print)> = None;
        for &(land, p) in list {
            if land <= u {
                current = (land, p);
            } else {
                next = Some((land, p));
                break;
            }
        }
        let (landed, print) = current;
        // Heel strike → flat over 0.15 steps after landing.
        let rolled = if landed.is_finite() {
            print.on_heel(g, a_hs * (1.0 - ease(((u - landed) / 0.15) as f32)))
        } else {
            print.flat()
        };
        let Some((land_next, print_next)) = next else {
            return rolled;
        };
        let lift_off = land_next - 0.8;
        let off_state = print.on_ball(g, a_off);
        if u >= lift_off {
            let s = ((u - lift_off) / 0.8) as f32;
            return swing(&off_state, &print_next.on_heel(g, a_hs), s, lift);
        }
        let rise = phase(u, lift_off - 0.5, 0.5);
        if rise > 0.0 {
            print.on_ball(g, a_off * ease(rise))
        } else {
            rolled
        }
    };
    // Hips speed profile (in steps per step): eases in over u ∈ [0, 1], out over the last.
    let velocity = |u: f64| -> f64 {
        if u <= 0.0 || u >= u_end {
            0.0
        } else {
            f64::from(ease(u.min(1.0) as f32)).min(f64::from(ease((u_end - u).min(1.0) as f32)))
        }
    };
    let travelled = |u: f64| -> f64 {
        // ∫ ease = 2.5x⁴ − 3x⁵ + x⁶.
        let i = |x: f64| x.powi(4) * (2.5 + x * (-3.0 + x));
        if u <= 0.0 {
            0.0
        } else if u <= 1.0 {
            i(u)
        } else if u <= u_end - 1.0 {
            u - 0.5
        } else if u < u_end {
            u_end - 1.0 - i(u_end - u)
        } else {
            steps as f64
        }
    };
    // Where the hips are over the ground and which way they face.
    let hips_at = |u: f64| -> (Vec3, f32) {
        let (p, yaw) = path.at(s * travelled(u) as f32);
        (start + p, yaw)
    };
    let upper_at = |u: f64, heading: f32| -> Upper {
        let v = velocity(u) as f32;
        let c = (PI * u as f32).cos() * v;
        let yaw = 5f32.to_radians() * c;
        Upper {
            heading,
            pelvis: Quat::from_rotation_y(heading + yaw),
            twist: -yaw,
            lean: 0.05 * v,
            arm: [0.35 * c, -0.35 * c],
            elbow: [0.25 + 0.1 * v, 0.25 + 0.1 * v],
            ..Upper::default()
        }
    };
    // First pass: the highest hips the legs allow at each frame, then the opening.
    let count = (duration * FPS + 1e-6).floor() as usize + 1;
    if count > MAX_FRAMES {
        return Err(ClipError::TooManyFrames(count as f64).into());
    }
    let mut caps = Vec::with_capacity(count);
    for k in 0..count {
        let t = k as f64 / FPS;
        let u = u_of(t);
        let (xz, heading) = hips_at(u);
        let feet = [foot_at(LEFT, u), foot_at(RIGHT, u)];
        let cap = reach_cap(&rig, xz, upper_at(u, heading).pelvis, &feet).ok_or(
            SyntheticError::Unreachable {
                motion: name,
                time: t,
                leg: "trailing",
                needed: s,
                length: rig.legs[0].length(),
                hint: ": take shorter steps",
            },
        )?;
        caps.push(cap.min(rest.y));
    }
    let heights = opening(&caps, (0.12 * FPS) as usize);
    let mut k = 0;
    sample(name, duration, |t| {
        let u = u_of(t);
        let (xz, heading) = hips_at(u);
        let root = Vec3::new(xz.x, heights[k], xz.z);
        k += 1;
        let feet = [foot_at(LEFT, u), foot_at(RIGHT, u)];
        let upper = upper_at(u, heading);
        let pose = rig
            .pose(root, &upper, &feet)
            .map_err(|r| unreachable(name, t, r, ": take shorter steps"))?;
        let mut contacts = Vec::new();
        for (leg, f) in feet.iter().enumerate() {
            foot_points(leg, f.rest, &mut contacts);
        }
        Ok(Frame { pose, contacts })
    })
}

/// Kneeling down and getting up again, about 9 s: stand; step back with the right foot
/// onto its ball; lower the right knee to the floor (a genuflection, left foot flat in
/// front); bring the left knee down beside it (both knees and both feet's tucked toes on
/// the floor, thighs upright); hold 1.5 s; rise back through exactly the same poses in
/// reverse order; stand.
///
/// Exact: the kneecap points touch `y = 0` and stay put while listed, as do the feet's
/// resting points; kneeling upright, each thigh is vertical above its knee, so the root
/// height is `kneecap drop + thigh + (Hips − hip joint)` from the skeleton's lengths; the
/// clip ends in the pose it starts in.
pub fn kneel(skeleton: &Skeleton) -> Result<SyntheticClip, SyntheticError> {
    let rig = Rig::new(skeleton)?;
    let h = rig.height;
    let g = rig.legs[RIGHT];
    let (l1, l2) = (g.thigh.length(), g.shank.length());
    let a_k = 70f32.to_radians();
    let a_step = 30f32.to_radians();
    // Tucked toes: ball on the floor, foot turned a_k about it. Ankle height:
    let ankle_rel = -(Quat::from_rotation_x(a_k) * g.foot);
    let ankle_y = ankle_rel.y;
    // Shank from knee up and back to the ankle at incline β: the kneecap (fixed in the
    // shank frame) must touch the floor. Solve by bisection.
    let kneecap_height = |beta: f32| {
        let dir = Vec3::new(0.0, beta.sin(), -beta.cos());
        let shank = frame_rotation(g.shank, Vec3::X, dir, Vec3::X);
        let knee_y = ankle_y - l2 * beta.sin();
        knee_y + (shank * g.kneecap).y
    };
    let (mut lo, mut hi) = (-0.5f32, 1.2f32);
    if kneecap_height(lo) * kneecap_height(hi) > 0.0 {
        return Err(SyntheticError::Proportions(
            "kneel: no shank angle puts the kneecap on the floor with the toes tucked",
        ));
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if kneecap_height(mid).signum() == kneecap_height(lo).signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let beta = 0.5 * (lo + hi);
    let knee_y = ankle_y - l2 * beta.sin();
    let rest = rig.rest_root();
    // Kneeling: hips 0.12 H behind the rest spot, knees below the hip joints.
    let kneel_z = rest.z - 0.12 * h;
    let knee_z = kneel_z + g.hip.z;
    let ankle_z = knee_z - l2 * beta.cos();
    let ball_z = ankle_z + (Quat::from_rotation_x(a_k) * g.foot).z;
    let rest_ball_z = g.ankle_rest.z + g.foot.z;
    let tucked = |leg: usize| Print::rest(&rig.legs[leg], 0.0, ball_z - rest_ball_z);
    let root_kneel = Vec3::new(rest.x, knee_y + l1 - g.hip.y, kneel_z);
    let rest_print = |leg: usize| Print::rest(&rig.legs[leg], 0.0, 0.0);
    let lift = 0.06 * h;
    // Timeline (seconds), mirrored about the middle of the hold.
    let t_start = 0.6;
    let (rise_r, swing_r) = (0.3, 0.9); // right heel rise, right swing back
    let t_down = t_start + 2.0; // hips reach the kneel; right knee on the floor
    let (rise_l, swing_l) = (0.3, 0.9);
    let t_both = t_down + rise_l + swing_l; // left knee on the floor
    let hold = 1.5;
    let t_mid = t_both + hold / 2.0;
    let duration = 2.0 * t_mid;
    let extra_right = [LEGS[RIGHT].knee];
    let extra_both = [LEGS[RIGHT].knee, LEGS[LEFT].knee];
    sample("kneel", duration, |t| {
        let tm = if t > t_mid { 2.0 * t_mid - t } else { t };
        let p = ease(phase(tm, t_start, t_down - t_start));
        let root = rest.lerp(root_kneel, p);
        let upper = Upper {
            lean: 0.15 * (PI * p).sin(),
            arm: [0.15 * p, 0.1 * p],
            elbow: [0.3, 0.3],
            ..Upper::default()
        };
        // Right foot: heel rise, swing back onto the ball, then tuck about the ball.
        let r_rise = phase(tm, t_start, rise_r);
        let r_swing = phase(tm, t_start + rise_r, swing_r);
        let r_tuck = phase(
            tm,
            t_start + rise_r + swing_r,
            t_down - (t_start + rise_r + swing_r),
        );
        let right = if r_swing <= 0.0 {
            rest_print(RIGHT).on_ball(&g, a_step * ease(r_rise))
        } else if r_swing < 1.0 {
            swing(
                &rest_print(RIGHT).on_ball(&g, a_step),
                &tucked(RIGHT).on_ball(&g, a_step),
                r_swing,
                lift,
            )
        } else {
            tucked(RIGHT).on_ball(&g, a_step + (a_k - a_step) * ease(r_tuck))
        };
        // Left foot: flat until the right knee is down, then heel rise and swing back.
        let gl = &rig.legs[LEFT];
        let l_rise = phase(tm, t_down, rise_l);
        let l_swing = phase(tm, t_down + rise_l, swing_l);
        let left = if l_swing <= 0.0 {
            rest_print(LEFT).on_ball(gl, a_step * ease(l_rise))
        } else {
            swing(
                &rest_print(LEFT).on_ball(gl, a_step),
                &tucked(LEFT).on_ball(gl, a_k),
                l_swing,
                lift,
            )
        };
        let extra: &[ContactPoint] = if l_swing >= 1.0 {
            &extra_both
        } else if tm >= t_down {
            &extra_right
        } else {
            &[]
        };
        frame(&rig, "kneel", t, root, &upper, &[left, right], extra)
    })
}

/// Sitting down on the floor and getting up again, about 8.6 s: stand; squat with both
/// feet flat where they stood, the pelvis and trunk leaning forward and the arms reaching
/// ahead; lower the seat onto the floor behind the heels, the pelvis rolling back and the
/// trunk coming upright, knees up, hands towards the knees; sit 2 s; rise back through
/// exactly the same poses in reverse order; stand.
///
/// Exact: both feet stay flat and still on their rest footprints throughout; the seat
/// (the sitting bones, [`ContactPoint::Seat`]) comes down steadily, touches `y = 0`
/// 0.25 H behind the ankles and stays put while listed; sitting, the pelvis is rolled
/// back 20°, so the root height is the seat's drop below `Hips` turned by that roll; the
/// clip ends in the pose it starts in.
pub fn sit(skeleton: &Skeleton) -> Result<SyntheticClip, SyntheticError> {
    let rig = Rig::new(skeleton)?;
    let h = rig.height;
    let rest = rig.rest_root();
    let (squat_tilt, sit_tilt) = (0.3f32, -20f32.to_radians());
    let root_squat = Vec3::new(rest.x, rest.y - 0.26 * h, rest.z - 0.08 * h);
    let seat_squat = root_squat + Quat::from_rotation_x(squat_tilt) * rig.seat;
    let ankle_z = 0.5 * (rig.legs[LEFT].ankle_rest.z + rig.legs[RIGHT].ankle_rest.z);
    let seat_sit = Vec3::new(rest.x, 0.0, ankle_z - 0.25 * h);
    if seat_squat.y <= 0.0 || rig.seat.y >= 0.0 {
        return Err(SyntheticError::Proportions(
            "sit: the skeleton's seat is not below its hips",
        ));
    }
    let prints = [
        Print::rest(&rig.legs[LEFT], 0.0, 0.0).flat(),
        Print::rest(&rig.legs[RIGHT], 0.0, 0.0).flat(),
    ];
    // Timeline (seconds), mirrored about the middle of the hold.
    let t_start = 0.6;
    let t_squat = t_start + 1.5;
    let t_down = t_squat + 1.2;
    let hold = 2.0;
    let t_mid = t_down + hold / 2.0;
    let duration = 2.0 * t_mid;
    let seated = [ContactPoint::Seat];
    sample("sit", duration, |t| {
        let tm = if t > t_mid { 2.0 * t_mid - t } else { t };
        let squat = ease(phase(tm, t_start, t_squat - t_start));
        let down = ease(phase(tm, t_squat, t_down - t_squat));
        let tilt = squat_tilt * squat + (sit_tilt - squat_tilt) * down;
        let pelvis = Quat::from_rotation_x(tilt);
        // Squatting, the root moves; sitting down, the seat does (so it never dips).
        let root = if tm < t_squat {
            rest.lerp(root_squat, squat)
        } else {
            seat_squat.lerp(seat_sit, down) - pelvis * rig.seat
        };
        let upper = Upper {
            pelvis,
            lean: 0.3 * squat + 0.15 * down,
            arm: [1.2 * squat - 0.6 * down; 2],
            elbow: [0.2 + 0.1 * squat + 0.6 * down; 2],
            ..Upper::default()
        };
        let extra: &[ContactPoint] = if tm >= t_down { &seated } else { &[] };
        frame(&rig, "sit", t, root, &upper, &prints, extra)
    })
}

/// A vertical jump of `height_m` (0.05 to 1 m), about 3.5 s: stand; crouch (hips 0.12 H
/// lower, pelvis and trunk leaning forward, arms back); push off (heels rising, arms
/// swinging forward); fly; land on the same footprints through the same poses in
/// reverse; stand up.
///
/// Exact: from take-off to landing the body is rigid and the root follows
/// `y = y₀ + v₀τ − gτ²/2` with `v₀ = √(2 g · height_m)`: every point rises exactly
/// `height_m` at the apex (which falls on a frame), nothing touches the floor in between,
/// and the flight lasts `2 v₀ / g`; at take-off the root moves straight up at `v₀` with
/// the acceleration `−g`; the motion is symmetric in time about the apex, so it lands
/// on the footprints it took off from and ends in the pose it starts in.
pub fn vertical_jump(skeleton: &Skeleton, height_m: f32) -> Result<SyntheticClip, SyntheticError> {
    check(
        "height_m",
        f64::from(height_m),
        (0.05..=1.0).contains(&height_m),
        "between 0.05 and 1 metre",
    )?;
    let rig = Rig::new(skeleton)?;
    let h = rig.height;
    let rest = rig.rest_root();
    let g = rig.legs[LEFT];
    let v0 = (2.0 * GRAVITY * height_m).sqrt();
    let a_off = 35f32.to_radians();
    let prints = [
        Print::rest(&rig.legs[LEFT], 0.0, 0.0),
        Print::rest(&rig.legs[RIGHT], 0.0, 0.0),
    ];
    // Take-off: legs vertical above the raised ankles, 97 % extended (no locked knee).
    let ankle_off = prints[LEFT].on_ball(&g, a_off).ankle;
    let root_off = Vec3::new(
        rest.x,
        ankle_off.y + 0.97 * g.length() - g.hip.y,
        ankle_off.z - g.hip.z,
    );
    let crouch = Vec3::new(rest.x, rest.y - 0.12 * h, rest.z - 0.03 * h);
    let rise = f64::from(root_off.y - crouch.y);
    let push = (1.6 * rise / f64::from(v0)).clamp(0.12, 0.4);
    let (descent, hold) = (0.6, 0.15);
    let before_off = descent + hold + push;
    let t_flight_half = f64::from(v0 / GRAVITY);
    // Lead-in standing so that the apex falls on a frame.
    let apex_raw = 0.5 + before_off + t_flight_half;
    let t_apex = (apex_raw * FPS).ceil() / FPS;
    let t_start = t_apex - t_flight_half - before_off;
    let t_push = t_start + descent + hold;
    let t_off = t_push + push;
    let duration = 2.0 * t_apex;
    let pelvis_at = |c: f32| Quat::from_rotation_x(0.35 * c);
    // The arms start swinging forward 0.25 s before the push-off.
    let arms_at = |t: f64| ease(phase(t, t_push - 0.25, push + 0.25));
    let upper_at = |crouched: f32, pushed: f32, arms: f32| Upper {
        pelvis: pelvis_at(crouched * (1.0 - pushed)),
        lean: 0.35 * crouched * (1.0 - pushed),
        arm: [-0.7 * crouched + 1.6 * arms; 2],
        elbow: [0.3 + 0.2 * crouched; 2],
        ..Upper::default()
    };
    let push_pos = |t: f64| -> Vec3 {
        let dur = push as f32;
        let s = phase(t, t_push, push);
        let (h0, h3) = (1.0 - ease(s), ease(s));
        let h4 = s.powi(3) * (-4.0 + s * (7.0 - 3.0 * s));
        let h5 = 0.5 * s.powi(3) * (1.0 + s * (-2.0 + s));
        let y = h0 * crouch.y + h3 * root_off.y + h4 * dur * v0 + h5 * dur * dur * -GRAVITY;
        let z = h0 * crouch.z + h3 * root_off.z;
        Vec3::new(rest.x, y, z)
    };
    let off_upper = upper_at(1.0, 1.0, 1.0);
    let off_feet = [
        prints[LEFT].on_ball(&rig.legs[LEFT], a_off),
        prints[RIGHT].on_ball(&rig.legs[RIGHT], a_off),
    ];
    let off_pose = rig
        .pose(root_off, &off_upper, &off_feet)
        .map_err(|r| unreachable("vertical_jump", t_off, r, ""))?;
    sample("vertical_jump", duration, |t| {
        let tm = if t > t_apex { 2.0 * t_apex - t } else { t };
        if tm >= t_off {
            let tau = (tm - t_off) as f32;
            let mut pose = off_pose;
            pose.root_position = root_off + Vec3::Y * (v0 * tau - 0.5 * GRAVITY * tau * tau);
            return Ok(Frame {
                pose,
                contacts: Vec::new(),
            });
        }
        let crouched = ease(phase(tm, t_start, descent));
        let pushed = ease(phase(tm, t_push, push));
        let root = if tm < t_push {
            rest.lerp(crouch, crouched)
        } else {
            push_pos(tm)
        };
        let heel = ease(phase(tm, t_push, push));
        let feet = [
            prints[LEFT].on_ball(&rig.legs[LEFT], a_off * heel),
            prints[RIGHT].on_ball(&rig.legs[RIGHT], a_off * heel),
        ];
        frame(
            &rig,
            "vertical_jump",
            t,
            root,
            &upper_at(crouched, pushed, arms_at(tm)),
            &feet,
            &[],
        )
    })
}

// ---------------------------------------------------------------------------------------
// The committed library
// ---------------------------------------------------------------------------------------

/// Stature of the skeleton the committed clips in `assets/clips/synthetic/` are made on.
pub const LIBRARY_HEIGHT: f32 = 1.75;

/// Rotation order of the committed clips (the recorder's default).
pub const LIBRARY_ORDER: EulerOrder = EulerOrder::ZXY;

/// The clips `assets/clips/synthetic/` holds, in this order, each written as
/// `<name>.bvh` by [`library_bvh`] (the generator is `cargo run -p mocap_core --example
/// make_clips`): 4 s of standing, a 3 m walk (0.7 m steps at 1.8 steps/s), a walk turning
/// 90° left on a 1.5 m radius (0.6 m steps), the kneel, sitting on the floor, and a 0.3 m
/// vertical jump, on
/// `Skeleton::humanoid(LIBRARY_HEIGHT)`.
pub fn library(skeleton: &Skeleton) -> Result<Vec<SyntheticClip>, SyntheticError> {
    Ok(vec![
        stand(skeleton, 4.0)?,
        walk(skeleton, 3.0, 0.7, 1.8)?,
        turn_and_walk(skeleton, 90.0, 1.5, 0.6, 1.8)?,
        kneel(skeleton)?,
        sit(skeleton)?,
        vertical_jump(skeleton, 0.3)?,
    ])
}

/// A synthetic clip as canonical-skeleton BVH text (joints named as [`Joint::name`], rest
/// offsets in metres, [`LIBRARY_ORDER`], 6 decimals).
pub fn library_bvh(skeleton: &Skeleton, clip: &SyntheticClip) -> String {
    let bvh = from_pose_clip(skeleton, &clip.clip, LIBRARY_ORDER);
    crate::bvh::write::to_string(&bvh, &WriteOptions::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{Bvh, NamePreset, Retargeter};
    use crate::sim::load_clip;

    fn body() -> Skeleton {
        Skeleton::humanoid(1.75).unwrap()
    }

    /// Checks the exactness claims every motion shares and returns, per frame, the
    /// contact point positions.
    fn check_contacts(s: &Skeleton, c: &SyntheticClip) -> Vec<Vec<Vec3>> {
        let points = ContactPoints::new(s);
        let mut all = Vec::new();
        let mut since: Vec<Option<Vec3>> = vec![None; points.len()];
        for (k, pose) in c.clip.poses().iter().enumerate() {
            let world = s.forward_kinematics(pose);
            let mut at = Vec::new();
            points.positions(&world, &mut at);
            for ((p, _, _), (pos, first)) in
                points.points().iter().zip(at.iter().zip(since.iter_mut()))
            {
                assert!(
                    pos.y > -1e-5,
                    "{}: frame {k}: {p:?} below the floor at {pos}",
                    c.name
                );
                if c.in_contact(k, *p) {
                    assert!(
                        pos.y.abs() < 1e-5,
                        "{}: frame {k}: resting {p:?} at {pos}",
                        c.name
                    );
                    let start = *first.get_or_insert(*pos);
                    assert!(
                        pos.distance(start) < 1e-4,
                        "{}: frame {k}: resting {p:?} moved {} m",
                        c.name,
                        pos.distance(start)
                    );
                } else {
                    *first = None;
                }
            }
            for toes in [Joint::LeftToes, Joint::RightToes] {
                let tip = world.point(toes, s.bone(toes).unwrap().tip).unwrap();
                assert!(tip.y > -1e-5, "{}: frame {k}: {toes} tip at {tip}", c.name);
            }
            if c.is_supported(k) {
                let low = points.lowest(&world).unwrap();
                assert!(
                    low.abs() < 1e-5,
                    "{}: frame {k}: lowest point at {low}",
                    c.name
                );
            }
            all.push(at);
        }
        assert_eq!(c.contacts.len(), c.clip.poses().len());
        assert!((c.clip.frame_time() - 1.0 / FPS).abs() < 1e-15);
        all
    }

    #[test]
    fn standing_keeps_both_feet_flat_and_still_while_the_hips_sway() {
        let s = body();
        let c = stand(&s, 6.0).unwrap();
        assert_eq!(c.clip.poses().len(), 721);
        check_contacts(&s, &c);
        for k in 0..c.contacts.len() {
            assert_eq!(c.contacts[k].len(), 4, "frame {k}");
        }
        let roots: Vec<Vec3> = c.clip.poses().iter().map(|p| p.root_position).collect();
        let spread = roots
            .iter()
            .map(|r| r.distance(roots[0]))
            .fold(0.0, f32::max);
        assert!((0.005..0.04).contains(&spread), "sway {spread}");
    }

    #[test]
    fn walking_travels_exactly_the_distance_with_planted_footfalls() {
        let s = body();
        let c = walk(&s, 3.0, 0.7, 1.8).unwrap();
        check_contacts(&s, &c);
        let poses = c.clip.poses();
        let (first, last) = (poses[0], poses[poses.len() - 1]);
        let d = last.root_position - first.root_position;
        assert!(
            (d.z - 3.0).abs() < 1e-5 && d.x.abs() < 1e-6 && d.y.abs() < 1e-6,
            "{d}"
        );
        for j in Joint::ALL {
            let e = crate::frames::angle_between(first.rotation(j), last.rotation(j));
            assert!(e < 1e-4, "{j}: {e}");
        }
        // Both ends stand on both flat feet; in between there are single-support frames.
        assert_eq!(c.contacts[0].len(), 4);
        assert_eq!(c.contacts.last().unwrap().len(), 4);
        let single = c.contacts.iter().filter(|k| k.len() <= 2).count();
        assert!(single > 200, "{single} single-support frames");
        // Never in the air; standing at the rest height, walking lower and bobbing.
        assert!((0..poses.len()).all(|k| c.is_supported(k)));
        let rest = s.rest_pose().root_position.y;
        assert!((first.root_position.y - rest).abs() < 1e-6);
        let ys: Vec<f32> = poses[poses.len() / 3..2 * poses.len() / 3]
            .iter()
            .map(|p| p.root_position.y)
            .collect();
        let lo = ys.iter().copied().fold(9.0, f32::min);
        let hi = ys.iter().copied().fold(0.0, f32::max);
        assert!((0.015..0.06).contains(&(hi - lo)), "bob {}", hi - lo);
        assert!((0.03..0.12).contains(&(rest - hi)), "{hi} vs {rest}");
        // Speed in the middle: step · cadence (4 steps of 0.75 m at 1.8/s).
        let mid = poses.len() / 2;
        let v = (poses[mid + 1].root_position.z - poses[mid].root_position.z) as f64 * FPS;
        assert!((v - 0.75 * 1.8).abs() < 1e-3, "{v}");
    }

    #[test]
    fn walking_refuses_bad_parameters_and_impossible_steps() {
        let s = body();
        assert!(matches!(
            walk(&s, f32::NAN, 0.7, 1.8),
            Err(SyntheticError::BadParameter {
                name: "distance_m",
                ..
            })
        ));
        assert!(matches!(
            walk(&s, 3.0, 0.7, 0.0),
            Err(SyntheticError::BadParameter {
                name: "cadence_steps_per_s",
                ..
            })
        ));
        let short = Skeleton::humanoid(0.8).unwrap();
        let e = walk(&short, 3.0, 1.2, 1.8).unwrap_err();
        assert!(e.to_string().contains("shorter steps"), "{e}");
    }

    #[test]
    fn kneeling_puts_both_knees_on_the_floor_and_rises_the_same_way() {
        let s = body();
        let c = kneel(&s).unwrap();
        check_contacts(&s, &c);
        let poses = c.clip.poses();
        let knees = [ContactPoint::LeftKnee, ContactPoint::RightKnee];
        let both: Vec<usize> = (0..poses.len())
            .filter(|&k| knees.iter().all(|&p| c.in_contact(k, p)))
            .collect();
        assert!(
            both.len() as f64 >= 1.4 * FPS,
            "{} frames on both knees",
            both.len()
        );
        let right_only = (0..poses.len())
            .filter(|&k| {
                c.in_contact(k, ContactPoint::RightKnee) && !c.in_contact(k, ContactPoint::LeftKnee)
            })
            .count();
        assert!(right_only > 100);
        // Upright on both knees: thighs vertical, hips at the height the lengths give.
        let w = s.forward_kinematics(&poses[both[both.len() / 2]]);
        for (hip, knee) in [
            (Joint::LeftUpperLeg, Joint::LeftLowerLeg),
            (Joint::RightUpperLeg, Joint::RightLowerLeg),
        ] {
            let d = w.position(hip).unwrap() - w.position(knee).unwrap();
            assert!(d.x.abs() < 1e-4 && d.z.abs() < 1e-4, "{d}");
        }
        let hips = w.position(Joint::Hips).unwrap().y;
        assert!((0.25 * 1.75..0.3 * 1.75).contains(&hips), "{hips}");
        // The rise mirrors the descent: the clip ends where it starts.
        assert_eq!(poses[0], poses[poses.len() - 1]);
        assert_eq!(c.contacts[0].len(), 4);
    }

    #[test]
    fn sitting_puts_the_seat_on_the_floor_behind_still_feet_and_rises_the_same_way() {
        let s = body();
        let c = sit(&s).unwrap();
        let at = check_contacts(&s, &c);
        let poses = c.clip.poses();
        let seated: Vec<usize> = (0..poses.len())
            .filter(|&k| c.in_contact(k, ContactPoint::Seat))
            .collect();
        // One stretch of 2 s on the seat, both feet flat in every frame.
        assert_eq!(seated.len(), seated[seated.len() - 1] - seated[0] + 1);
        assert!((seated.len() as f64 / FPS - 2.0).abs() <= 1.0 / FPS + 1e-9);
        assert!(c.contacts.iter().all(|k| k.len() >= 4));
        // Sitting: the seat 0.25 H behind the ankles, hips low, both knees above them.
        let w = s.forward_kinematics(&poses[seated[seated.len() / 2]]);
        let seat = ContactPoints::new(&s)
            .points()
            .iter()
            .position(|(p, _, _)| *p == ContactPoint::Seat)
            .unwrap();
        let ankle = w.position(Joint::LeftFoot).unwrap();
        let behind = ankle.z - at[seated[0]][seat].z;
        assert!((behind - 0.25 * 1.75).abs() < 1e-4, "{behind}");
        let hips = w.position(Joint::Hips).unwrap().y;
        assert!((0.05..0.12).contains(&hips), "{hips}");
        for knee in [Joint::LeftLowerLeg, Joint::RightLowerLeg] {
            assert!(w.position(knee).unwrap().y > hips + 0.3, "{knee}");
        }
        // The seat only ever comes down on the way there: never below the floor.
        let heights: Vec<f32> = (0..=seated[0]).map(|k| at[k][seat].y).collect();
        assert!(heights.windows(2).all(|p| p[1] <= p[0] + 1e-6));
        assert_eq!(poses[0], poses[poses.len() - 1]);
    }

    #[test]
    fn a_vertical_jump_flies_ballistically_and_lands_where_it_took_off() {
        let s = body();
        let c = vertical_jump(&s, 0.3).unwrap();
        let at = check_contacts(&s, &c);
        let poses = c.clip.poses();
        let flight: Vec<usize> = (0..poses.len()).filter(|&k| !c.is_supported(k)).collect();
        assert!(!flight.is_empty());
        // One contiguous flight, lasting 2 v0 / g.
        assert_eq!(flight.len(), flight[flight.len() - 1] - flight[0] + 1);
        let v0 = (2.0 * 9.81f64 * 0.3).sqrt();
        let lasted = flight.len() as f64 / FPS;
        assert!(
            (lasted - 2.0 * v0 / 9.81).abs() <= 1.0 / FPS + 1e-9,
            "{lasted}"
        );
        // Apex: 0.3 m above take-off, for the root and the lowest point alike.
        let points = ContactPoints::new(&s);
        let apex = flight
            .iter()
            .map(|&k| poses[k].root_position.y)
            .fold(0.0, f32::max);
        let take_off = poses[flight[0] - 1].root_position.y;
        let low_apex = flight
            .iter()
            .map(|&k| points.lowest(&s.forward_kinematics(&poses[k])).unwrap())
            .fold(0.0, f32::max);
        assert!(
            (low_apex - 0.3).abs() < 1e-4,
            "lowest point apex {low_apex}"
        );
        assert!(apex > take_off + 0.29, "{apex} vs {take_off}");
        for &k in &flight {
            let low = points.lowest(&s.forward_kinematics(&poses[k])).unwrap();
            assert!(low > 0.0, "frame {k}: {low}");
            let r = poses[k].root_position;
            assert!((r.x - poses[0].root_position.x).abs() < 1e-6);
        }
        // Lands on the take-off footprints, and ends as it started.
        let (before, after) = (flight[0] - 1, flight[flight.len() - 1] + 1);
        let mut landed = 0;
        for (i, (p, _, _)) in points.points().iter().enumerate() {
            if c.in_contact(before, *p) {
                assert!(c.in_contact(after, *p), "{p:?}");
                assert!(at[before][i].distance(at[after][i]) < 1e-5, "{p:?}");
                landed += 1;
            }
        }
        assert_eq!(landed, 2, "takes off from and lands on both balls");
        assert_eq!(poses[0], poses[poses.len() - 1]);
        assert!(vertical_jump(&s, 2.0).is_err());
    }

    #[test]
    fn turning_follows_the_arc_and_ends_facing_the_new_way() {
        let s = body();
        let c = turn_and_walk(&s, 90.0, 1.5, 0.6, 1.8).unwrap();
        check_contacts(&s, &c);
        let poses = c.clip.poses();
        let (first, last) = (poses[0], poses[poses.len() - 1]);
        // 1 m ahead, a quarter circle of 1.5 m to the left (+X), 1 m along +X.
        let end = first.root_position + Vec3::new(1.5 + 1.0, 0.0, 1.0 + 1.5);
        assert!(
            last.root_position.abs_diff_eq(end, 1e-5),
            "{} vs {end}",
            last.root_position
        );
        let turned = crate::frames::angle_between(
            last.rotation(Joint::Hips),
            Quat::from_rotation_y(PI / 2.0),
        );
        assert!(turned < 1e-5, "{turned}");
        let head = s.forward_kinematics(&last).rotation(Joint::Head).unwrap();
        assert!(crate::frames::angle_between(head, Quat::from_rotation_y(PI / 2.0)) < 1e-5);
        // The root's path is the arc length (its polyline a hair shorter).
        let path: f32 = poses
            .windows(2)
            .map(|w| {
                let d = w[1].root_position - w[0].root_position;
                (d.x * d.x + d.z * d.z).sqrt()
            })
            .sum();
        let arc = 2.0 + 1.5 * PI / 2.0;
        assert!(path <= arc + 1e-3 && path > arc - 2e-3, "{path} vs {arc}");
        assert!(c.contacts.last().unwrap().len() == 4);
        assert!(matches!(
            turn_and_walk(&s, 0.0, 1.5, 0.6, 1.8),
            Err(SyntheticError::BadParameter {
                name: "turn_deg",
                ..
            })
        ));
        // To the right, too.
        let r = turn_and_walk(&s, -45.0, 2.0, 0.7, 1.6).unwrap();
        check_contacts(&s, &r);
        let end = r.clip.poses().last().unwrap().root_position;
        assert!(end.x < -1.0, "{end}");
    }

    fn library_dir() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/synthetic")
    }

    #[test]
    fn the_committed_clips_are_what_the_generator_makes() {
        let s = Skeleton::humanoid(LIBRARY_HEIGHT).unwrap();
        let stale = "is stale: run `cargo run -p mocap_core --example make_clips` and commit assets/clips/synthetic";
        for clip in library(&s).unwrap() {
            let path = library_dir().join(format!("{}.bvh", clip.name));
            let committed = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}; {stale}", path.display()));
            let fresh = library_bvh(&s, &clip);
            if committed == fresh {
                continue;
            }
            // Another libm may round a last digit differently; anything more is a change.
            let (a, b) = (Bvh::parse(&committed).unwrap(), Bvh::parse(&fresh).unwrap());
            assert_eq!(a.joints(), b.joints(), "{} {stale}", clip.name);
            assert_eq!(a.frame_count(), b.frame_count(), "{} {stale}", clip.name);
            assert_eq!(a.frame_time(), b.frame_time(), "{} {stale}", clip.name);
            for (i, (x, y)) in a.values().iter().zip(b.values()).enumerate() {
                assert!(
                    (x - y).abs() < 1e-5,
                    "{} value {i}: {x} vs {y}; {stale}",
                    clip.name
                );
            }
        }
        let mut names: Vec<String> = std::fs::read_dir(library_dir())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".bvh"))
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                "kneel.bvh",
                "sit.bvh",
                "stand.bvh",
                "turn_and_walk.bvh",
                "vertical_jump.bvh",
                "walk.bvh"
            ],
            "{stale}"
        );
    }

    #[test]
    fn the_committed_clips_load_back_onto_the_canonical_skeleton_unchanged() {
        let s = Skeleton::humanoid(LIBRARY_HEIGHT).unwrap();
        let points = ContactPoints::new(&s);
        for clip in library(&s).unwrap() {
            let path = library_dir().join(format!("{}.bvh", clip.name));
            let bytes = std::fs::read(&path).unwrap();
            // Canonical joint names are detected (as the VRM / Unity names)...
            let bvh = Bvh::parse(&bytes).unwrap();
            assert_eq!(
                NamePreset::detect(&bvh),
                Some(NamePreset::Vrm),
                "{}",
                clip.name
            );
            let map = NamePreset::Vrm.map(&bvh);
            assert_eq!(map.mapped_count(), Joint::COUNT);
            // ... and retargeting from them is the identity: no scale, no turn.
            let r = Retargeter::new(&bvh, map, &s).unwrap();
            assert!(
                (r.scale() - 1.0).abs() < 1e-6,
                "{}: scale {}",
                clip.name,
                r.scale()
            );
            assert!(r.facing().angle_between(glam::DQuat::IDENTITY) < 1e-9);
            let (loaded_skeleton, loaded) = load_clip(&bytes, LIBRARY_HEIGHT).unwrap();
            assert_eq!(loaded_skeleton, s);
            assert_eq!(loaded.poses().len(), clip.clip.poses().len());
            assert!((loaded.frame_time() - 1.0 / FPS).abs() < 1e-15);
            let mut worst = (0.0f32, 0.0f32, 0.0f32);
            for (a, b) in clip.clip.poses().iter().zip(loaded.poses()) {
                worst.0 = worst.0.max(a.root_position.distance(b.root_position));
                for j in Joint::ALL {
                    worst.1 = worst
                        .1
                        .max(crate::frames::angle_between(a.rotation(j), b.rotation(j)));
                }
                let (la, lb) = (
                    points.lowest(&s.forward_kinematics(a)).unwrap(),
                    points.lowest(&s.forward_kinematics(b)).unwrap(),
                );
                worst.2 = worst.2.max((la - lb).abs());
            }
            assert!(worst.0 < 2e-6, "{}: root moved {} m", clip.name, worst.0);
            assert!(
                worst.1.to_degrees() < 1e-4,
                "{}: turned {}°",
                clip.name,
                worst.1.to_degrees()
            );
            assert!(
                worst.2 < 1e-5,
                "{}: lowest point moved {} m",
                clip.name,
                worst.2
            );
        }
    }
}
