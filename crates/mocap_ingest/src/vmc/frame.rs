//! The performer's state as a receiver has it ([`VmcFrame`]), and poses of our skeletons
//! made from it.

use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose, Skeleton};
use std::net::SocketAddr;
use std::time::Instant;

/// A position and rotation, **in our axes** (already converted from Unity's, see
/// [`super::axes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoneTransform {
    /// Metres: a bone's offset in its parent's frame; for the root, its world position.
    pub position: Vec3,
    /// A bone's `bone_to_parent`; for the root, `root_to_world`.
    pub rotation: Quat,
}

impl BoneTransform {
    /// No offset, no rotation.
    pub const IDENTITY: BoneTransform = BoneTransform {
        position: Vec3::ZERO,
        rotation: Quat::IDENTITY,
    };
}

/// The performer as last received: the root and every humanoid bone we model that the
/// sender has sent so far (each with its newest value), in our axes, local to the Unity
/// humanoid parent ([`Joint::parent`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VmcFrame {
    /// When the datagram that completed this state was received.
    pub host_time: Instant,
    /// The `/VMC/Ext/T` of that datagram, seconds on the sender's clock (`None` if it
    /// carried none).
    pub sender_time: Option<f64>,
    /// Who sent it.
    pub from: SocketAddr,
    /// The root transform; identity until a `/VMC/Ext/Root/Pos` arrives.
    pub root: BoneTransform,
    /// Each joint's local transform, indexed by [`Joint::index`]; `None` until sent.
    pub bones: [Option<BoneTransform>; Joint::COUNT],
}

impl VmcFrame {
    /// Whether the sender has sent this bone.
    pub fn has(&self, joint: Joint) -> bool {
        self.bones[joint.index()].is_some()
    }

    /// Every joint's `bone_to_world` in our world, composed over the full humanoid
    /// hierarchy from the root: `world[j] = world[parent] · local[j]`, a bone never sent
    /// counting as identity (it follows its parent).
    pub fn world_rotations(&self) -> [Quat; Joint::COUNT] {
        let mut world = [Quat::IDENTITY; Joint::COUNT];
        for j in Joint::ALL {
            let parent = j.parent().map_or(self.root.rotation, |p| world[p.index()]);
            let local = self.bones[j.index()].map_or(Quat::IDENTITY, |b| b.rotation);
            world[j.index()] = (parent * local).normalize();
        }
        world
    }

    /// Where `Hips` is in our world: the root transform applied to its local position
    /// (the root position when `Hips` was never sent).
    pub fn hips_position(&self) -> Vec3 {
        let hips = self.bones[Joint::Hips.index()].map_or(Vec3::ZERO, |b| b.position);
        self.root.position + self.root.rotation * hips
    }

    /// Which way the performer faces: the heading of its hips' forward (+Z in the bone's
    /// frame) about the vertical, radians, 0 facing +Z and positive towards +X (a turn to
    /// the actor's left). Undefined (0) when the hips point straight up or down.
    pub fn heading(&self) -> f32 {
        let hips = self.world_rotations()[Joint::Hips.index()];
        let f = hips * Vec3::Z;
        if f.x.abs() + f.z.abs() < 1e-6 {
            0.0
        } else {
            f.x.atan2(f.z)
        }
    }

    /// The same performer turned by `yaw` radians about the vertical through the origin
    /// (the root transform is turned, so every bone follows). A heading reset is
    /// `frame.turned(-captured.heading())` with `captured` a frame of the performer
    /// facing the way that should become +Z.
    pub fn turned(&self, yaw: f32) -> VmcFrame {
        let r = Quat::from_rotation_y(yaw);
        VmcFrame {
            root: BoneTransform {
                position: r * self.root.position,
                rotation: (r * self.root.rotation).normalize(),
            },
            ..*self
        }
    }

    /// A pose of `skeleton`: each of its bones gets the world rotation the performer's
    /// bone has, made local on the skeleton's own parents (`local = world_parent⁻¹ ·
    /// world`), and `Hips` the performer's hips position. Rest offsets stay the
    /// skeleton's: only rotations and the root position come from the sender.
    pub fn pose(&self, skeleton: &Skeleton) -> Pose {
        let world = self.world_rotations();
        let mut pose = Pose::identity(self.hips_position());
        for bone in skeleton.bones() {
            let w = world[bone.joint.index()];
            let local = match skeleton.parent(bone.joint) {
                Some(p) => world[p.index()].inverse() * w,
                None => w,
            };
            pose.set_rotation(bone.joint, local);
        }
        pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::frames::angle_between;
    use mocap_core::skeleton::HumanoidSpec;

    fn frame() -> VmcFrame {
        VmcFrame {
            host_time: Instant::now(),
            sender_time: None,
            from: "127.0.0.1:1".parse().unwrap(),
            root: BoneTransform::IDENTITY,
            bones: [None; Joint::COUNT],
        }
    }

    /// A performer with an UpperChest drives a skeleton without one: the neck's world
    /// rotation is kept, its local rotation now includes the upper chest's.
    #[test]
    fn missing_upper_chest_keeps_world_rotations() {
        let mut f = frame();
        let turn = |deg: f32| Quat::from_rotation_x(deg.to_radians());
        f.bones[Joint::Chest.index()] = Some(BoneTransform {
            position: Vec3::ZERO,
            rotation: turn(10.0),
        });
        f.bones[Joint::UpperChest.index()] = Some(BoneTransform {
            position: Vec3::ZERO,
            rotation: turn(20.0),
        });
        f.bones[Joint::Neck.index()] = Some(BoneTransform {
            position: Vec3::ZERO,
            rotation: turn(5.0),
        });
        let spec = HumanoidSpec {
            height: 1.75,
            upper_chest: false,
        };
        let body = Skeleton::from_spec(&spec).unwrap();
        assert!(!body.contains(Joint::UpperChest));
        let world = body.forward_kinematics(&f.pose(&body));
        assert!(angle_between(world.rotation(Joint::Neck).unwrap(), turn(35.0)) < 1e-5);
        let full = Skeleton::humanoid(1.75).unwrap();
        let world = full.forward_kinematics(&f.pose(&full));
        assert!(angle_between(world.rotation(Joint::UpperChest).unwrap(), turn(30.0)) < 1e-5);
    }

    /// A heading reset: a performer facing 70° to its left, turned back, faces +Z; the
    /// limbs keep their pose relative to the hips.
    #[test]
    fn a_heading_reset_turns_the_whole_performer() {
        let mut f = frame();
        let yaw = 70f32.to_radians();
        f.bones[Joint::Hips.index()] = Some(BoneTransform {
            position: Vec3::new(1.0, 0.9, 0.0),
            rotation: Quat::from_rotation_y(yaw) * Quat::from_rotation_x(0.2),
        });
        f.bones[Joint::LeftUpperArm.index()] = Some(BoneTransform {
            position: Vec3::ZERO,
            rotation: Quat::from_rotation_z(-1.0),
        });
        assert!((f.heading() - yaw).abs() < 1e-5);
        let reset = f.turned(-f.heading());
        assert!(reset.heading().abs() < 1e-5);
        let body = Skeleton::humanoid(1.75).unwrap();
        let (a, b) = (
            body.forward_kinematics(&f.pose(&body)),
            body.forward_kinematics(&reset.pose(&body)),
        );
        let back = Quat::from_rotation_y(-yaw);
        for j in Joint::ALL {
            let e = angle_between(back * a.rotation(j).unwrap(), b.rotation(j).unwrap());
            assert!(e < 1e-5, "{j}");
        }
        assert!((back * f.hips_position()).abs_diff_eq(reset.hips_position(), 1e-5));
    }

    /// The root transform applies to the hips: position and rotation.
    #[test]
    fn root_transform_moves_and_turns_the_hips() {
        let mut f = frame();
        f.root = BoneTransform {
            position: Vec3::new(1.0, 0.0, 2.0),
            rotation: Quat::from_rotation_y(90f32.to_radians()),
        };
        f.bones[Joint::Hips.index()] = Some(BoneTransform {
            position: Vec3::new(0.0, 0.9, 0.5),
            rotation: Quat::IDENTITY,
        });
        assert!(
            f.hips_position()
                .abs_diff_eq(Vec3::new(1.5, 0.9, 2.0), 1e-5)
        );
        let body = Skeleton::humanoid(1.75).unwrap();
        let pose = f.pose(&body);
        assert!(angle_between(pose.rotation(Joint::Hips), f.root.rotation) < 1e-6);
    }
}
