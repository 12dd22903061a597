//! Driving another humanoid's skeleton (a rig) from the canonical solve, Bevy-free, and
//! writing takes on that skeleton as BVH.
//!
//! A rig lists bones parent-first, each with its rest translation and rotation (relative
//! to its parent) and, if it plays a canonical joint, the bone's world rotation at the
//! canonical T-pose (`t_pose`). Rotations live in *rig space* (the frame of the rig root's
//! parent); `actor_to_rig` (`F`) maps actor space into it. With `S` a canonical segment's
//! world rotation, a playing bone's world rotation is `G = F · S · F⁻¹ · t_pose`, any other
//! bone's is `G = G_parent · rest`, and its local rotation is `G_parent⁻¹ · G`. So rigs whose
//! rest pose is not a T-pose and whose bone axes are arbitrary are driven correctly.

use crate::bvh::{Bvh, BvhJoint, EulerOrder};
use crate::skeleton::{Joint, Pose, Skeleton};
use glam::{DVec3, Quat, Vec3};

/// One bone of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigBoneSpec {
    /// Its name (written to BVH).
    pub name: String,
    /// Index of the parent bone (`None` for the root).
    pub parent: Option<usize>,
    /// Rest translation relative to the parent, metres.
    pub rest_translation: Vec3,
    /// Rest rotation relative to the parent.
    pub rest_local: Quat,
    /// The canonical joint it plays and its world rotation at the canonical T-pose.
    pub plays: Option<(Joint, Quat)>,
}

/// A rig's skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct RigSkeleton {
    /// Parent-first.
    pub bones: Vec<RigBoneSpec>,
    /// Actor space → rig space.
    pub actor_to_rig: Quat,
}

/// Local rotations (parent-first, one per bone) for canonical world rotations `segment`
/// (actor space), given each bone's `(parent, rest_local, plays)`.
pub fn drive_rig(
    bones: impl IntoIterator<Item = (Option<usize>, Quat, Option<(Joint, Quat)>)>,
    actor_to_rig: Quat,
    segment: &[Quat; Joint::COUNT],
    out: &mut Vec<Quat>,
) {
    let f = actor_to_rig;
    let mut world: Vec<Quat> = Vec::new();
    for (parent, rest_local, plays) in bones {
        let parent = parent
            .and_then(|p| world.get(p).copied())
            .unwrap_or(Quat::IDENTITY);
        let g = match plays {
            Some((joint, t_pose)) => {
                (f * segment[joint.index()] * f.inverse() * t_pose).normalize()
            }
            None => (parent * rest_local).normalize(),
        };
        world.push(g);
        out.push((parent.inverse() * g).normalize());
    }
}

impl RigSkeleton {
    /// Local rotations of every bone for canonical world rotations `segment`.
    pub fn drive(&self, segment: &[Quat; Joint::COUNT], out: &mut Vec<Quat>) {
        drive_rig(
            self.bones.iter().map(|b| (b.parent, b.rest_local, b.plays)),
            self.actor_to_rig,
            segment,
            out,
        );
    }

    /// A canonical take (`poses` on `canonical`, one per frame) as BVH on this rig's
    /// skeleton: joint names and rest offsets of the rig, position channels on the root
    /// (its rest translation), three rotation channels in `order` everywhere. The BVH world
    /// is actor space (Y up, the actor facing +Z), whatever frame the rig lives in.
    pub fn bvh_from_poses(
        &self,
        canonical: &Skeleton,
        poses: &[Pose],
        frame_time: f64,
        order: EulerOrder,
    ) -> Bvh {
        let joints: Vec<BvhJoint> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| BvhJoint {
                name: b.name.replace(char::is_whitespace, "_"),
                parent: b.parent,
                offset: if b.parent.is_none() {
                    (self.actor_to_rig.inverse() * b.rest_translation).as_dvec3()
                } else {
                    b.rest_translation.as_dvec3()
                },
                channels: crate::bvh::layout::conventional_channels(b.parent.is_none(), order),
                end_site: (!self.bones.iter().any(|c| c.parent == Some(i))).then_some(DVec3::ZERO),
            })
            .collect();
        let mut enc = crate::bvh::layout::Encoder::new(joints);
        let mut locals = Vec::with_capacity(self.bones.len());
        for pose in poses {
            let world = canonical.forward_kinematics(pose);
            let segment: [Quat; Joint::COUNT] = core::array::from_fn(|i| {
                Joint::from_index(i)
                    .and_then(|j| world.rotation(j))
                    .unwrap_or(Quat::IDENTITY)
            });
            locals.clear();
            self.drive(&segment, &mut locals);
            let to_actor = self.actor_to_rig.inverse();
            enc.push(
                |i| match i {
                    0 => (
                        (to_actor * self.bones[0].rest_translation).as_dvec3(),
                        (to_actor * locals[0]).as_dquat().normalize(),
                    ),
                    _ => (DVec3::ZERO, locals[i].as_dquat().normalize()),
                },
                |_| None,
            );
        }
        enc.finish(frame_time)
    }
}

/// Reads a canonical take written by the recorder (joints named as [`Joint::name`]) back
/// into poses. Joints the skeleton lacks are ignored.
pub fn canonical_poses(bvh: &Bvh, skeleton: &Skeleton) -> Vec<Pose> {
    let joints: Vec<Option<Joint>> = bvh
        .joints()
        .iter()
        .map(|j| Joint::from_name(&j.name))
        .collect();
    (0..bvh.frame_count())
        .map(|f| {
            let mut pose = skeleton.rest_pose();
            for (i, j) in joints.iter().enumerate() {
                if let Some(j) = j {
                    pose.set_rotation(*j, bvh.local_rotation(f, i).as_quat());
                }
            }
            pose
        })
        .collect()
}
