//! Where a body can touch the floor: named points fixed to its bones.
//!
//! A skeleton's joints are inside the body; the floor touches its surface. Each
//! [`ContactPoint`] is a point fixed in one bone's frame, placed from the skeleton's own
//! rest pose (rest rotations are identity, so bone frames have the world's axes: +Y up,
//! +Z the character's front, +X its left; see [`crate::skeleton`]):
//!
//! | point | bone | where (rest pose) |
//! |---|---|---|
//! | heel | `Foot` | below the ankle on the floor, half the ankle → ball distance behind it |
//! | ball | `Toes` | the `Toes` joint (the ball of the foot, on the floor) |
//! | knee | `LowerLeg` | in front of the knee joint by a twentieth of the shank: the kneecap |
//! | fingertips | `Hand` | the hand bone's tip |
//! | seat | `Hips` | below the pelvis, at the height of the hip joints minus a tenth of the thigh (the sitting bones) |
//!
//! The toe tips are not contact points: toes bend up where they meet the floor (in a
//! kneel or on tiptoe the ball and the toe pads carry the weight), while a skeleton's
//! toe joint is driven stiff, so its tip would poke through the floor.
//!
//! Joints a skeleton lacks drop their points (a skeleton without `Toes` has heels only).
//! Lengths are metres when the skeleton is in metres; positions are in the frame the
//! [`WorldPose`] is in (actor space for solved poses).

use crate::skeleton::{Joint, Skeleton, WorldPose};
use glam::Vec3;

/// A named point where the body may rest on the floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ContactPoint {
    /// Back of the left foot.
    LeftHeel,
    /// Ball of the left foot.
    LeftBall,
    /// Back of the right foot.
    RightHeel,
    /// Ball of the right foot.
    RightBall,
    /// Front of the left knee.
    LeftKnee,
    /// Front of the right knee.
    RightKnee,
    /// Left fingertips.
    LeftHand,
    /// Right fingertips.
    RightHand,
    /// The sitting bones below the pelvis.
    Seat,
}

impl ContactPoint {
    /// Every point, feet first.
    pub const ALL: [ContactPoint; 9] = [
        ContactPoint::LeftHeel,
        ContactPoint::LeftBall,
        ContactPoint::RightHeel,
        ContactPoint::RightBall,
        ContactPoint::LeftKnee,
        ContactPoint::RightKnee,
        ContactPoint::LeftHand,
        ContactPoint::RightHand,
        ContactPoint::Seat,
    ];

    /// The bone it is fixed to.
    pub fn joint(self) -> Joint {
        use ContactPoint::*;
        match self {
            LeftHeel => Joint::LeftFoot,
            LeftBall => Joint::LeftToes,
            RightHeel => Joint::RightFoot,
            RightBall => Joint::RightToes,
            LeftKnee => Joint::LeftLowerLeg,
            RightKnee => Joint::RightLowerLeg,
            LeftHand => Joint::LeftHand,
            RightHand => Joint::RightHand,
            Seat => Joint::Hips,
        }
    }

    /// Whether it is a point of a foot (heel, ball or toe tip).
    pub fn is_foot(self) -> bool {
        self.foot().is_some()
    }

    /// The foot it belongs to: `Some(LeftFoot)` / `Some(RightFoot)` for foot points.
    pub fn foot(self) -> Option<Joint> {
        use ContactPoint::*;
        match self {
            LeftHeel | LeftBall => Some(Joint::LeftFoot),
            RightHeel | RightBall => Some(Joint::RightFoot),
            _ => None,
        }
    }
}

/// The contact points of one skeleton, each as (point, bone, offset in the bone's frame).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactPoints {
    points: Vec<(ContactPoint, Joint, Vec3)>,
}

impl ContactPoints {
    /// The points of `skeleton`, placed from its rest pose (see the module docs).
    pub fn new(skeleton: &Skeleton) -> ContactPoints {
        let rest = |j: Joint| skeleton.rest_position(j);
        let mut points = Vec::new();
        for p in ContactPoint::ALL {
            let j = p.joint();
            let Some(at) = rest(j) else { continue };
            let offset = match p {
                ContactPoint::LeftHeel | ContactPoint::RightHeel => {
                    let toes = j.primary_child().and_then(rest);
                    let back = toes.map_or(0.0, |t| 0.5 * (t.z - at.z).max(0.0));
                    let ground = toes.map_or(0.0, |t| t.y);
                    Vec3::new(0.0, ground - at.y, -back)
                }
                ContactPoint::LeftBall | ContactPoint::RightBall => Vec3::ZERO,
                ContactPoint::LeftHand | ContactPoint::RightHand => {
                    skeleton.bone(j).map_or(Vec3::ZERO, |b| b.tip)
                }
                ContactPoint::LeftKnee | ContactPoint::RightKnee => {
                    let shank = skeleton.segment(j).map_or(0.0, Vec3::length);
                    Vec3::new(0.0, 0.0, 0.05 * shank)
                }
                ContactPoint::Seat => {
                    let hip = rest(Joint::LeftUpperLeg).or(rest(Joint::RightUpperLeg));
                    let thigh = skeleton
                        .segment(Joint::LeftUpperLeg)
                        .map_or(0.0, Vec3::length);
                    let y = hip.map_or(0.0, |h| h.y - at.y) - 0.1 * thigh;
                    Vec3::new(0.0, y, 0.0)
                }
            };
            points.push((p, j, offset));
        }
        ContactPoints { points }
    }

    /// The points this skeleton has, with their bones and offsets in the bone's frame.
    pub fn points(&self) -> &[(ContactPoint, Joint, Vec3)] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the skeleton has no contact point at all.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Each point's position for a world pose, in the order of [`ContactPoints::points`].
    pub fn positions(&self, world: &WorldPose, out: &mut Vec<Vec3>) {
        out.clear();
        out.extend(
            self.points
                .iter()
                .map(|&(_, j, o)| world.point(j, o).unwrap_or(Vec3::ZERO)),
        );
    }

    /// Height (y) of the lowest contact point for a world pose; `None` without points.
    pub fn lowest(&self, world: &WorldPose) -> Option<f32> {
        self.points
            .iter()
            .filter_map(|&(_, j, o)| world.point(j, o))
            .map(|p| p.y)
            .reduce(f32::min)
    }
}

/// Height of the body's lowest contact point in a world pose of `skeleton` (the
/// definition the truth report and the root-motion solver share); `None` for a skeleton
/// without contact points.
pub fn lowest_point_height(skeleton: &Skeleton, world: &WorldPose) -> Option<f32> {
    ContactPoints::new(skeleton).lowest(world)
}

/// Percentile of a motion's lowest-point heights that is taken as its floor: a clip's
/// feet rest at slightly different heights from frame to frame and a retargeted clip's
/// soles need not touch `y = 0`, while its lowest two percent are where it stands (a
/// stray low frame does not decide it).
pub const FLOOR_PERCENTILE: f64 = 2.0;

/// Linear-interpolation percentile (`p` in 0..=100) of `values`, which it sorts; the
/// definition numpy uses by default. `None` for no values.
pub fn percentile(values: &mut [f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let x = (p / 100.0).clamp(0.0, 1.0) * (values.len() - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(values.len() - 1);
    Some(values[i] + (values[j] - values[i]) * (x - i as f64))
}

/// The floor of a motion of `skeleton` (its poses' forward kinematics): the
/// [`FLOOR_PERCENTILE`]th percentile over frames of the lowest contact point's height
/// (non-finite heights ignored); `None` without contact points or frames. BVH playback
/// puts a clip's floor at `y = 0` with it and the truth report shifts its truth by it.
pub fn motion_floor(
    skeleton: &Skeleton,
    worlds: impl IntoIterator<Item = WorldPose>,
) -> Option<f64> {
    let points = ContactPoints::new(skeleton);
    let mut lowest: Vec<f64> = worlds
        .into_iter()
        .filter_map(|w| points.lowest(&w))
        .filter(|h| h.is_finite())
        .map(f64::from)
        .collect();
    percentile(&mut lowest, FLOOR_PERCENTILE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_is_the_second_percentile_interpolated() {
        assert_eq!(percentile(&mut [], 50.0), None);
        assert_eq!(percentile(&mut [3.0, 1.0, 2.0], 50.0), Some(2.0));
        // 101 values 0..=100 shuffled: the 2nd percentile is exactly 2; 51 values 0..=50:
        // x = 0.02 · 50 = 1.0 → 1.
        let mut v: Vec<f64> = (0..=100).map(|i| f64::from((i * 37) % 101)).collect();
        assert_eq!(percentile(&mut v, FLOOR_PERCENTILE), Some(2.0));
        let mut v: Vec<f64> = (0..=10).map(f64::from).collect();
        assert!((percentile(&mut v, FLOOR_PERCENTILE).unwrap() - 0.2).abs() < 1e-12);
        let s = Skeleton::humanoid(1.75).unwrap();
        let mut lifted = s.rest_pose();
        lifted.root_position.y += 0.5;
        let standing = s.forward_kinematics(&s.rest_pose());
        let floor = motion_floor(&s, [standing, standing, s.forward_kinematics(&lifted)]).unwrap();
        assert!(floor.abs() < 1e-6, "{floor}");
    }

    #[test]
    fn in_the_rest_pose_the_feet_stand_on_the_floor_and_the_rest_is_above_it() {
        let s = Skeleton::humanoid(1.75).unwrap();
        let c = ContactPoints::new(&s);
        assert_eq!(c.len(), ContactPoint::ALL.len());
        let world = s.forward_kinematics(&s.rest_pose());
        let mut at = Vec::new();
        c.positions(&world, &mut at);
        for ((p, _, _), pos) in c.points().iter().zip(&at) {
            if p.is_foot() {
                assert!(pos.y.abs() < 1e-6, "{p:?} at {pos}");
            } else {
                assert!(pos.y > 0.3, "{p:?} at {pos}");
            }
        }
        // Heel behind the ankle, ball in front of it: three quarters of a foot apart.
        let (heel, ball) = (at[0], at[1]);
        let ankle = world.position(Joint::LeftFoot).unwrap();
        assert!(heel.z < ankle.z && ball.z > ankle.z);
        assert!(((ball.z - heel.z) / 1.75 - 0.75 * 0.152).abs() < 0.005);
        assert_eq!(lowest_point_height(&s, &world), Some(heel.y.min(ball.y)));
    }
}
