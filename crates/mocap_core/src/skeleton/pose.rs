//! [`Pose`] (what drives a skeleton) and [`WorldPose`] (what forward kinematics yields).
//!
//! A pose holds one local rotation per joint, `bone_to_parent`: it rotates vectors from
//! the bone's frame into its parent's frame, on top of the rest offset (rest rotations are
//! identity, see [`super::Skeleton`]). The root's rotation is `bone_to_world`. The root
//! position is where `Hips` is in the world, metres.

use glam::{Quat, Vec3};

use super::joint::Joint;

/// Local joint rotations plus the root position: one frame of animation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose {
    /// World position of `Hips`, metres.
    pub root_position: Vec3,
    rotations: [Quat; Joint::COUNT],
}

impl Pose {
    /// All rotations identity (the rest pose), `Hips` at `root_position`.
    pub fn identity(root_position: Vec3) -> Pose {
        Pose {
            root_position,
            rotations: [Quat::IDENTITY; Joint::COUNT],
        }
    }

    /// A joint's local rotation, `bone_to_parent`.
    pub fn rotation(&self, joint: Joint) -> Quat {
        self.rotations[joint.index()]
    }

    /// Sets a joint's local rotation, `bone_to_parent` (normalised on the way in).
    pub fn set_rotation(&mut self, joint: Joint, bone_to_parent: Quat) {
        self.rotations[joint.index()] = bone_to_parent.normalize();
    }

    /// Every joint's local rotation, indexed by [`Joint::index`].
    pub fn rotations(&self) -> &[Quat; Joint::COUNT] {
        &self.rotations
    }

    /// Interpolates between two poses: slerp of every rotation (shortest way), lerp of
    /// the root position; `t = 0` gives `self`, `t = 1` gives `other`.
    pub fn interpolate(&self, other: &Pose, t: f32) -> Pose {
        let mut out = Pose::identity(self.root_position.lerp(other.root_position, t));
        for (o, (a, b)) in out
            .rotations
            .iter_mut()
            .zip(self.rotations.iter().zip(other.rotations.iter()))
        {
            *o = a.slerp(*b, t).normalize();
        }
        out
    }
}

/// Result of [`Skeleton::forward_kinematics`](super::Skeleton::forward_kinematics): each
/// joint's world position (metres) and world rotation (`bone_to_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldPose {
    pub(super) positions: [Vec3; Joint::COUNT],
    pub(super) rotations: [Quat; Joint::COUNT],
    present: [bool; Joint::COUNT],
}

impl WorldPose {
    pub(super) fn empty() -> WorldPose {
        WorldPose {
            positions: [Vec3::ZERO; Joint::COUNT],
            rotations: [Quat::IDENTITY; Joint::COUNT],
            present: [false; Joint::COUNT],
        }
    }

    pub(super) fn set(&mut self, joint: Joint, position: Vec3, rotation: Quat) {
        let i = joint.index();
        self.positions[i] = position;
        self.rotations[i] = rotation;
        self.present[i] = true;
    }

    /// World position of the joint; `None` if the skeleton lacks it.
    pub fn position(&self, joint: Joint) -> Option<Vec3> {
        self.present[joint.index()].then(|| self.positions[joint.index()])
    }

    /// World rotation of the bone, `bone_to_world`; `None` if the skeleton lacks it.
    pub fn rotation(&self, joint: Joint) -> Option<Quat> {
        self.present[joint.index()].then(|| self.rotations[joint.index()])
    }

    /// World position of a point fixed to the bone, given in the bone's frame (e.g. a
    /// sensor's mounting point `0.5 * skeleton.segment(joint)`).
    pub fn point(&self, joint: Joint, in_bone: Vec3) -> Option<Vec3> {
        let i = joint.index();
        self.present[i].then(|| self.positions[i] + self.rotations[i] * in_bone)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_takes_the_short_way_and_hits_the_ends() {
        let mut a = Pose::identity(Vec3::ZERO);
        let mut b = Pose::identity(Vec3::new(2.0, 0.0, 0.0));
        a.set_rotation(Joint::Head, Quat::from_rotation_y(0.2));
        // The same rotation as +0.6 rad, written as the negated quaternion.
        b.set_rotation(Joint::Head, -Quat::from_rotation_y(0.6));
        let mid = a.interpolate(&b, 0.5);
        let expect = Quat::from_rotation_y(0.4);
        assert!(crate::frames::angle_between(mid.rotation(Joint::Head), expect) < 1e-5);
        assert_eq!(mid.root_position, Vec3::new(1.0, 0.0, 0.0));
        let end = a.interpolate(&b, 1.0);
        assert!(
            crate::frames::angle_between(end.rotation(Joint::Head), b.rotation(Joint::Head)) < 1e-5
        );
    }
}
