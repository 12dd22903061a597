//! Rigs: the joint entities an actor drives, and how the canonical solve maps onto them.
//!
//! A [`MocapRig`] lists bones in parent-first order, each with its rest local rotation
//! and, for bones that play a canonical joint, the bone's world rotation at the
//! canonical T-pose (`t_pose`). All rotations live in *rig space*, the frame of the rig
//! root's parent. With `S` a canonical segment's solved rotation (actor space) and
//! `F` the actor → rig-space rotation, a played bone's world rotation is
//! `G = F · S · F⁻¹ · t_pose`, an unplayed bone's is `G = G_parent · rest_local`, and the
//! bone's `Transform.rotation` is `G_parent⁻¹ · G`. So a rig whose rest pose is not a
//! T-pose and whose bone axes are arbitrary (like RiggedFigure) is driven correctly: each
//! played bone points where its canonical segment points.
//!
//! The rig's root bone also moves with the actor's root (`ActorPose`'s
//! `solved.pose.root_position`: actor space, Y up, floor `y = 0`, metres): its
//! `Transform.translation` (rig space, rig units) is `t_rest + F · (r − r₀) · s`, with
//! `r₀` the canonical rest hips position and `s` = [`MocapRig::root_scale`], the rig's leg
//! length (thigh + shank) over the canonical one (without legs: hips heights), so a rig of
//! other proportions or units (centimetres) keeps its feet on its floor and steps its own
//! length. See [`mocap_core::solve::rig`].
//!
//! - [`spawn_canonical_rig`] builds joint entities for the canonical skeleton itself
//!   (`t_pose` and `rest_local` identity, rig space = actor space).
//! - [`bind_named_rig`] adopts an existing hierarchy (a glTF scene) by joint names, with
//!   name presets ([`RigNames`]) for Mixamo, VRM, the canonical names and RiggedFigure.

use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Skeleton};

/// One bone of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigBone {
    /// The joint entity.
    pub entity: Entity,
    /// Index of the parent bone in [`MocapRig::bones`] (`None` for the rig root).
    pub parent: Option<usize>,
    /// Rest local rotation (kept for bones no canonical joint plays).
    pub rest_local: Quat,
    /// The canonical joint this bone plays, with its world rotation at the T-pose.
    pub plays: Option<(Joint, Quat)>,
}

/// The bones an actor drives. On the actor entity.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct MocapRig {
    /// Parent-first.
    pub bones: Vec<RigBone>,
    /// `F`: actor space → rig space.
    pub actor_to_rig: Quat,
    /// The root bone's rest translation (its parent's frame, rig units).
    pub root_rest: Vec3,
    /// The canonical skeleton's rest hips position (actor space, metres).
    pub rest_root: Vec3,
    /// Rig units per canonical metre of root motion (1 for [`spawn_canonical_rig`]).
    pub root_scale: f32,
}

impl MocapRig {
    /// The root bone and its `Transform.translation` for an actor-space root position
    /// `root` (metres): `root_rest + F · (root − rest_root) · root_scale`. `None` for a
    /// rig without bones or a non-finite result.
    pub fn root_translation(&self, root: Vec3) -> Option<(Entity, Vec3)> {
        let bone = self.bones.first()?;
        mocap_core::solve::rig::rig_root_translation(
            self.root_rest,
            self.actor_to_rig,
            self.rest_root,
            self.root_scale,
            root,
        )
        .map(|t| (bone.entity, t))
    }

    /// The world rotations (rig space) of every bone for solved canonical rotations
    /// `segment` (actor space), and each bone's new local rotation.
    pub fn drive(&self, segment: &[Quat; Joint::COUNT], out: &mut Vec<(Entity, Quat)>) {
        let mut locals = Vec::with_capacity(self.bones.len());
        mocap_core::solve::drive_rig(
            self.bones.iter().map(|b| (b.parent, b.rest_local, b.plays)),
            self.actor_to_rig,
            segment,
            &mut locals,
        );
        out.extend(self.bones.iter().map(|b| b.entity).zip(locals));
    }

    /// The rig as a Bevy-free skeleton (for recording takes on it), with each bone's name
    /// and rest translation looked up by entity (the root's is [`MocapRig::root_rest`],
    /// since its `Transform` moves with the actor).
    pub fn skeleton(
        &self,
        name: impl Fn(Entity) -> String,
        rest_translation: impl Fn(Entity) -> Vec3,
    ) -> mocap_core::solve::RigSkeleton {
        mocap_core::solve::RigSkeleton {
            bones: self
                .bones
                .iter()
                .map(|b| mocap_core::solve::RigBoneSpec {
                    name: name(b.entity),
                    parent: b.parent,
                    rest_translation: match b.parent {
                        None => self.root_rest,
                        Some(_) => rest_translation(b.entity),
                    },
                    rest_local: b.rest_local,
                    plays: b.plays,
                })
                .collect(),
            actor_to_rig: self.actor_to_rig,
            rest_root: self.rest_root,
            root_scale: self.root_scale,
        }
    }
}

/// Marks a joint entity with the canonical joint it is (or plays) and its actor.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct MocapJoint {
    /// The actor driving it.
    pub actor: Entity,
    /// The canonical joint.
    pub joint: Joint,
}

/// Spawns the canonical skeleton's joints as children of `actor` (named after the
/// joints, at their rest offsets) and returns the rig to insert on the actor.
pub fn spawn_canonical_rig(
    commands: &mut Commands,
    actor: Entity,
    skeleton: &Skeleton,
) -> MocapRig {
    let mut bones: Vec<RigBone> = Vec::new();
    let mut entities: Vec<(Joint, Entity)> = Vec::new();
    for bone in skeleton.bones() {
        let parent_joint = skeleton.parent(bone.joint);
        let parent_entity = parent_joint
            .and_then(|p| entities.iter().find(|(j, _)| *j == p))
            .map_or(actor, |&(_, e)| e);
        let entity = commands
            .spawn((
                bevy_ecs::name::Name::new(bone.joint.name()),
                Transform::from_translation(bone.offset),
                MocapJoint {
                    actor,
                    joint: bone.joint,
                },
                ChildOf(parent_entity),
            ))
            .id();
        let parent = parent_joint.and_then(|p| {
            bones
                .iter()
                .position(|b| b.plays.is_some_and(|(j, _)| j == p))
        });
        entities.push((bone.joint, entity));
        bones.push(RigBone {
            entity,
            parent,
            rest_local: Quat::IDENTITY,
            plays: Some((bone.joint, Quat::IDENTITY)),
        });
    }
    let rest_root = skeleton.rest_pose().root_position;
    MocapRig {
        bones,
        actor_to_rig: Quat::IDENTITY,
        root_rest: rest_root,
        rest_root,
        root_scale: 1.0,
    }
}

/// Joint-name presets for existing humanoid rigs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigNames {
    /// The canonical names (`Hips`, `LeftUpperArm`, ...), as exported by [`spawn_canonical_rig`].
    Canonical,
    /// VRM humanoid bone names (`hips`, `leftUpperArm`, ...).
    Vrm,
    /// Mixamo (`mixamorig:Hips`, `mixamorig:LeftArm`, ...; the prefix is optional).
    Mixamo,
    /// Cesium's RiggedFigure (`torso_joint_1`, `arm_joint_L_1`, ...).
    RiggedFigure,
}

impl RigNames {
    /// The node name playing `joint`, if the preset has one.
    pub fn name(self, joint: Joint) -> Option<String> {
        use Joint::*;
        match self {
            RigNames::Canonical => Some(joint.name().to_owned()),
            RigNames::Vrm => Some(joint.vrm_name()),
            RigNames::Mixamo => Some(
                match joint {
                    Hips => "Hips",
                    Spine => "Spine",
                    Chest => "Spine1",
                    UpperChest => "Spine2",
                    Neck => "Neck",
                    Head => "Head",
                    LeftShoulder => "LeftShoulder",
                    LeftUpperArm => "LeftArm",
                    LeftLowerArm => "LeftForeArm",
                    LeftHand => "LeftHand",
                    RightShoulder => "RightShoulder",
                    RightUpperArm => "RightArm",
                    RightLowerArm => "RightForeArm",
                    RightHand => "RightHand",
                    LeftUpperLeg => "LeftUpLeg",
                    LeftLowerLeg => "LeftLeg",
                    LeftFoot => "LeftFoot",
                    LeftToes => "LeftToeBase",
                    RightUpperLeg => "RightUpLeg",
                    RightLowerLeg => "RightLeg",
                    RightFoot => "RightFoot",
                    RightToes => "RightToeBase",
                }
                .to_owned(),
            ),
            RigNames::RiggedFigure => match joint {
                Hips => Some("torso_joint_1"),
                Spine => Some("torso_joint_2"),
                Chest => Some("torso_joint_3"),
                Neck => Some("neck_joint_1"),
                Head => Some("neck_joint_2"),
                LeftUpperArm => Some("arm_joint_L_1"),
                LeftLowerArm => Some("arm_joint_L_2"),
                LeftHand => Some("arm_joint_L_3"),
                RightUpperArm => Some("arm_joint_R_1"),
                RightLowerArm => Some("arm_joint_R_2"),
                RightHand => Some("arm_joint_R_3"),
                LeftUpperLeg => Some("leg_joint_L_1"),
                LeftLowerLeg => Some("leg_joint_L_2"),
                LeftFoot => Some("leg_joint_L_3"),
                LeftToes => Some("leg_joint_L_5"),
                RightUpperLeg => Some("leg_joint_R_1"),
                RightLowerLeg => Some("leg_joint_R_2"),
                RightFoot => Some("leg_joint_R_3"),
                RightToes => Some("leg_joint_R_5"),
                _ => None,
            }
            .map(str::to_owned),
        }
    }

    /// Whether a node name means `joint` in this preset (Mixamo prefixes such as
    /// `mixamorig:` are ignored; VRM names compare case-insensitively).
    pub fn matches(self, joint: Joint, node: &str) -> bool {
        let Some(want) = self.name(joint) else {
            return false;
        };
        let node = node.rsplit(':').next().unwrap_or(node);
        match self {
            RigNames::Vrm => node.eq_ignore_ascii_case(&want),
            _ => node == want,
        }
    }
}

/// Why a hierarchy could not be bound as a rig.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RigError {
    /// No node plays `Hips`.
    #[error("no node named for Hips ({0:?} names); is this the right name preset?")]
    NoHips(RigNames),
}

/// A node of an existing hierarchy, as [`bind_named_rig`] needs it.
#[derive(Clone, Debug)]
pub struct RigNode {
    /// The entity.
    pub entity: Entity,
    /// Its name.
    pub name: String,
    /// Parent index in the list (`None` for the top node given).
    pub parent: Option<usize>,
    /// Its rest local transform.
    pub rest: Transform,
}

/// Builds a rig from an existing hierarchy (parent-first `nodes`, all at rest), whose
/// top node's parent frame is `rig_space_in_actor` as seen from the actor (the rotation
/// of the top node's parent relative to the actor entity). Each played bone's T-pose is
/// its rest rotation turned (shortest arc) so that the bone points along the canonical
/// T-pose direction of its joint; the bone direction runs from the joint to the node
/// playing the next joint along the limb (or its first child).
pub fn bind_named_rig(
    nodes: &[RigNode],
    names: RigNames,
    skeleton: &Skeleton,
    rig_space_in_actor: Quat,
) -> Result<MocapRig, RigError> {
    let plays: Vec<Option<Joint>> = nodes
        .iter()
        .map(|n| Joint::ALL.into_iter().find(|&j| names.matches(j, &n.name)))
        .collect();
    let Some(root) = plays.iter().position(|p| *p == Some(Joint::Hips)) else {
        return Err(RigError::NoHips(names));
    };
    // Keep the hips' subtree only, parent-first.
    let mut keep = vec![false; nodes.len()];
    keep[root] = true;
    for i in root + 1..nodes.len() {
        keep[i] = nodes[i].parent.is_some_and(|p| keep[p]);
    }
    // Rest world transforms in rig space (the frame of the hips' parent).
    let mut world: Vec<Transform> = vec![Transform::IDENTITY; nodes.len()];
    for i in root..nodes.len() {
        if keep[i] {
            let parent = if i == root {
                Transform::IDENTITY
            } else {
                nodes[i].parent.map_or(Transform::IDENTITY, |p| world[p])
            };
            world[i] = parent.mul_transform(nodes[i].rest);
        }
    }
    let f = rig_space_in_actor.inverse();
    let index_of = |j: Joint| (0..nodes.len()).find(|&i| keep[i] && plays[i] == Some(j));
    let mut bones = Vec::new();
    let mut new_index = vec![usize::MAX; nodes.len()];
    for i in (root..nodes.len()).filter(|&i| keep[i]) {
        let parent = if i == root {
            None
        } else {
            nodes[i].parent.map(|p| new_index[p])
        };
        let t_pose = plays[i].map(|joint| {
            let mut child = joint.primary_child();
            let mut tip = None;
            while let Some(c) = child {
                if let Some(ci) = index_of(c) {
                    tip = Some(world[ci].translation);
                    break;
                }
                child = c.primary_child();
            }
            let tip = tip.or_else(|| {
                (i + 1..nodes.len())
                    .find(|&c| nodes[c].parent == Some(i))
                    .map(|c| world[c].translation)
            });
            let rest_rot = world[i].rotation;
            let swing = match (
                tip.map(|t| (t - world[i].translation).normalize_or_zero()),
                skeleton.segment(joint),
            ) {
                (Some(d_rig), Some(seg)) if d_rig != Vec3::ZERO => {
                    Quat::from_rotation_arc(d_rig, (f * seg.normalize()).normalize())
                }
                _ => Quat::IDENTITY,
            };
            (joint, (swing * rest_rot).normalize())
        });
        new_index[i] = bones.len();
        bones.push(RigBone {
            entity: nodes[i].entity,
            parent,
            rest_local: nodes[i].rest.rotation,
            plays: t_pose,
        });
    }
    // Root motion scale: the rig's leg length over the canonical one (else hips heights
    // along the actor's up in rig space).
    let rest_positions: Vec<Vec3> = (root..nodes.len())
        .filter(|&i| keep[i])
        .map(|i| world[i].translation)
        .collect();
    let rig_leg = mocap_core::solve::rig::leg_length(|j| index_of(j).map(|i| world[i].translation));
    Ok(MocapRig {
        bones,
        actor_to_rig: f,
        root_rest: nodes[root].rest.translation,
        rest_root: skeleton.rest_pose().root_position,
        root_scale: mocap_core::solve::rig::root_scale(
            rig_leg,
            &rest_positions,
            f * Vec3::Y,
            skeleton,
        ),
    })
}

/// [`bind_named_rig`] for a hierarchy whose top node is a child of the actor entity (a
/// glTF scene spawned under it): the rig space is then the product of the rest rotations
/// of the hips' ancestors in `nodes`.
pub fn bind_named_rig_in_actor(
    nodes: &[RigNode],
    names: RigNames,
    skeleton: &Skeleton,
) -> Result<MocapRig, RigError> {
    let hips = nodes
        .iter()
        .position(|n| names.matches(Joint::Hips, &n.name))
        .ok_or(RigError::NoHips(names))?;
    let mut rig_space = Quat::IDENTITY;
    let mut parent = nodes[hips].parent;
    while let Some(i) = parent {
        rig_space = nodes[i].rest.rotation * rig_space;
        parent = nodes[i].parent;
    }
    bind_named_rig(nodes, names, skeleton, rig_space)
}

/// `PostUpdate` ([`crate::MocapSystems::WritePose`]): moves each rig's root bone with its
/// actor's root ([`MocapRig::root_translation`] of `solved.pose.root_position`). Rigs of
/// actors without a solved pose stay where they are.
pub(crate) fn write_rig_roots(
    actors: Query<(&crate::actor::ActorPose, &MocapRig)>,
    mut transforms: Query<&mut Transform>,
) {
    for (pose, rig) in &actors {
        let Some(solved) = &pose.solved else { continue };
        let Some((entity, translation)) = rig.root_translation(solved.pose.root_position) else {
            continue;
        };
        if let Ok(mut t) = transforms.get_mut(entity) {
            t.translation = translation;
        }
    }
}
