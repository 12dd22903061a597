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
//! - [`bind_rig`] adopts an existing hierarchy (a glTF scene) by joint names: a name
//!   preset ([`NamePreset`]: Mixamo with any `prefix:`, VRM/Unity and our canonical
//!   names, CMU, Blender `.L/.R`, the `_l/_r` game style, RiggedFigure), detected or
//!   given, or an explicit map ([`RigNaming`]); its [`BindReport`] lists what it mapped,
//!   which canonical joints have no node and which had more than one candidate.
//! - Declared instead of called ([`constructor`]): [`SceneRig`] on a glTF scene root binds
//!   the actor once the scene instance is ready, [`CanonicalRig`] spawns the canonical
//!   joints; both trigger [`RigBound`] (or [`RigBindFailed`]) on the actor.

use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::{Joint, Skeleton};

mod bind;
pub mod constructor;

pub use bind::{BindReport, RigBinding, RigError, RigNaming, RigNode, bind_rig};
pub use constructor::{
    BindSceneRig, CanonicalRig, RigBindError, RigBindFailed, RigBound, SceneRig,
};
#[cfg(feature = "mannequin")]
pub use constructor::{Mannequin, MannequinBody};
pub use mocap_core::bvh::NamePreset;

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

    /// Whether the rig's bones are exactly `entities`, in order (it was not bound again
    /// since they were taken).
    pub fn has_bones<'a>(&self, entities: impl ExactSizeIterator<Item = &'a Entity>) -> bool {
        self.bones.len() == entities.len()
            && self.bones.iter().zip(entities).all(|(b, e)| b.entity == *e)
    }

    /// The entity of the bone playing `joint`, if the rig has one.
    pub fn bone(&self, joint: Joint) -> Option<Entity> {
        self.bones
            .iter()
            .find(|b| b.plays.is_some_and(|(j, _)| j == joint))
            .map(|b| b.entity)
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
