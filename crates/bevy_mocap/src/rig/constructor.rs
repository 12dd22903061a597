//! Rigs declared, not coded: components that build an actor's [`MocapRig`] when what it
//! needs exists, in the manner of avian's `ColliderConstructorHierarchy`.
//!
//! - [`SceneRig`] on a glTF scene's root entity (the one holding the scene handle, the
//!   actor itself or any entity below it): when Bevy reports the scene instance ready
//!   (`WorldInstanceReady`, with the `scene` feature), the hierarchy below it is bound by
//!   joint names ([`super::bind_rig`], the preset detected unless the component names
//!   one or gives a map) and the rig is inserted on the actor, the nearest ancestor with a
//!   [`MocapActor`] (or the root itself). For a hierarchy that is not a scene, trigger
//!   [`BindSceneRig`] on its root once it is spawned.
//! - [`CanonicalRig`] on the actor: the canonical skeleton's joints are spawned under it
//!   at once; with the `mannequin` feature, [`crate::mannequin::Mannequin`] adds the
//!   skinned body too.
//!
//! Either way the actor then gets [`RigBound`] (the bones, the preset and the
//! [`BindReport`]) or [`RigBindFailed`] (a typed [`RigError`]); the constructor component
//! is removed once it has acted.
//!
//! ```
//! use bevy_app::App;
//! use bevy_ecs::prelude::*;
//! use bevy_mocap::prelude::*;
//!
//! let mut app = App::new();
//! app.add_plugins(MocapPlugin::new());
//! app.add_observer(|bound: On<RigBound>| {
//!     assert_eq!(bound.bones, 22);
//! });
//! let actor = app
//!     .world_mut()
//!     .spawn((MocapActor::ten_sensor_suit(1.75), CanonicalRig))
//!     .id();
//! app.world_mut().flush();
//! assert!(app.world().get::<MocapRig>(actor).is_some());
//! ```

use super::{BindReport, MocapRig, RigError, RigNaming, RigNode, bind_rig, spawn_canonical_rig};
use crate::actor::MocapActor;
use bevy_ecs::prelude::*;
use bevy_log::{info, warn};
use bevy_transform::components::Transform;
use mocap_core::bvh::NamePreset;
use mocap_core::glam::Quat;
use mocap_core::skeleton::Joint;

/// Binds the actor to the hierarchy below this entity when it is ready (see the
/// [module docs](self)).
#[derive(Component, Clone, Debug, Default, PartialEq, Eq)]
pub struct SceneRig {
    /// How node names map onto canonical joints.
    pub naming: RigNaming,
}

impl SceneRig {
    /// Detects the joint-name preset.
    pub fn detect() -> Self {
        SceneRig::default()
    }

    /// Uses this preset.
    pub fn preset(preset: NamePreset) -> Self {
        SceneRig {
            naming: RigNaming::Preset(preset),
        }
    }

    /// Uses these node names (joints not listed are not played).
    pub fn map(map: impl IntoIterator<Item = (Joint, String)>) -> Self {
        SceneRig {
            naming: RigNaming::Map(map.into_iter().collect()),
        }
    }
}

/// Spawns the canonical skeleton's joints under the actor and binds them.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CanonicalRig;

/// Trigger on an entity holding a [`SceneRig`] once the hierarchy below it exists (done
/// for you when a glTF scene is ready).
#[derive(EntityEvent, Clone, Copy, Debug, PartialEq, Eq)]
pub struct BindSceneRig {
    /// The hierarchy's root.
    pub entity: Entity,
}

/// Triggered on the actor when its rig is bound (and written as a message).
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RigBound {
    /// The actor.
    pub entity: Entity,
    /// How many bones the rig drives.
    pub bones: usize,
    /// Names mapped, missing and ambiguous (for a [`CanonicalRig`], every joint mapped
    /// under its own name).
    pub report: BindReport,
}

/// Triggered on the actor (or on the hierarchy's root when no actor is above it) when a
/// rig could not be bound (and written as a message).
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RigBindFailed {
    /// The actor, or the root.
    pub entity: Entity,
    /// Why.
    pub error: RigBindError,
}

/// Why a declared rig was not bound.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RigBindError {
    /// The names did not make a rig.
    #[error(transparent)]
    Names(#[from] RigError),
    /// No entity with a [`MocapActor`] is at or above the hierarchy's root.
    #[error("no MocapActor at or above the rig's root {0}")]
    NoActor(Entity),
}

/// With the `scene` feature: a ready scene instance with a [`SceneRig`] is bound.
#[cfg(feature = "scene")]
pub(crate) fn scene_ready(
    ready: On<bevy_world_serialization::WorldInstanceReady>,
    rigs: Query<(), With<SceneRig>>,
    mut commands: Commands,
) {
    if rigs.contains(ready.entity) {
        commands.trigger(BindSceneRig {
            entity: ready.entity,
        });
    }
}

/// Binds the hierarchy below a [`SceneRig`].
pub(crate) fn bind_scene_rig(
    bind: On<BindSceneRig>,
    mut commands: Commands,
    rigs: Query<&SceneRig>,
    children: Query<&Children>,
    nodes: Query<(Option<&bevy_ecs::name::Name>, &Transform)>,
    parents: Query<&ChildOf>,
    actors: Query<&MocapActor>,
) {
    let root = bind.entity;
    let Ok(scene_rig) = rigs.get(root) else {
        return;
    };
    // The actor: the root or its nearest ancestor with a MocapActor; `above` turns the
    // root's parent frame into the actor's.
    let mut actor = None;
    let mut above = Quat::IDENTITY;
    let mut at = root;
    loop {
        if actors.contains(at) {
            actor = Some(at);
            break;
        }
        let Ok(&ChildOf(parent)) = parents.get(at) else {
            break;
        };
        if at != root {
            above = nodes.get(at).map_or(Quat::IDENTITY, |(_, t)| t.rotation) * above;
        }
        at = parent;
    }
    commands.entity(root).remove::<SceneRig>();
    let Some(actor_entity) = actor else {
        warn!("bevy_mocap: SceneRig on {root}: no MocapActor at or above it");
        crate::announce(
            &mut commands,
            RigBindFailed {
                entity: root,
                error: RigBindError::NoActor(root),
            },
        );
        return;
    };
    let Ok(actor) = actors.get(actor_entity) else {
        return;
    };
    // The root's own transform is the top node when the actor is above it; when the root
    // is the actor, its transform places the actor in the world and is not part of the rig.
    let mut list: Vec<RigNode> = Vec::new();
    let mut stack: Vec<(Entity, Option<usize>)> = if root == actor_entity {
        children
            .get(root)
            .map(|c| c.iter().rev().map(|e| (e, None)).collect())
            .unwrap_or_default()
    } else {
        vec![(root, None)]
    };
    while let Some((e, parent)) = stack.pop() {
        let Ok((name, rest)) = nodes.get(e) else {
            continue;
        };
        list.push(RigNode {
            entity: e,
            name: name.map(|n| n.as_str().to_owned()).unwrap_or_default(),
            parent,
            rest: *rest,
        });
        let me = list.len() - 1;
        if let Ok(c) = children.get(e) {
            stack.extend(c.iter().rev().map(|child| (child, Some(me))));
        }
    }
    match bind_rig(&list, &scene_rig.naming, &actor.skeleton, above) {
        Ok(binding) => {
            // Nodes whose rest transform was not one get the transform they were bound
            // with, so what is shown and what a take on the rig writes agree.
            for n in &list {
                let (fixed, ok) = super::bind::repaired_rest(n.rest);
                if !ok {
                    commands.entity(n.entity).insert(fixed);
                }
            }
            let report = binding.report;
            if !report.ambiguous.is_empty() {
                warn!(
                    "bevy_mocap: rig of {actor_entity}: more than one node could play {:?}; took the first of each",
                    report.ambiguous.iter().map(|(j, _)| *j).collect::<Vec<_>>()
                );
            }
            if !report.repaired.is_empty() {
                warn!(
                    "bevy_mocap: rig of {actor_entity}: nodes {:?} have a rest transform that is not one (a zero or non-finite rotation, a non-finite translation or scale); bound at identity instead",
                    report.repaired
                );
            }
            info!(
                "bevy_mocap: rig of {actor_entity} bound with {}: {} bones, {} joints mapped, unmapped {:?}",
                report
                    .preset
                    .map_or("an explicit map".to_owned(), |p| format!("{p} names")),
                binding.rig.bones.len(),
                report.mapped.len(),
                report.unmapped
            );
            let bones = binding.rig.bones.len();
            commands.entity(actor_entity).insert(binding.rig);
            crate::announce(
                &mut commands,
                RigBound {
                    entity: actor_entity,
                    bones,
                    report,
                },
            );
        }
        Err(e) => {
            warn!("bevy_mocap: rig of {actor_entity} not bound: {e}");
            crate::announce(
                &mut commands,
                RigBindFailed {
                    entity: actor_entity,
                    error: e.into(),
                },
            );
        }
    }
}

/// Spawns and binds a [`CanonicalRig`]. Added again to an actor that has one, it builds
/// the rig anew (for the actor's skeleton now): the old canonical joints are despawned,
/// what the app had parented to them (a prop in a hand, a camera on the head) moves to
/// the new joint of the same name, and a mannequin body skinned to the old joints is
/// despawned (add [`Mannequin`] again for a new one).
pub(crate) fn build_canonical_rig(
    add: On<Add, CanonicalRig>,
    mut commands: Commands,
    actors: Query<&MocapActor>,
    joints: Query<(Entity, &super::MocapJoint)>,
    children: Query<&Children>,
    #[cfg(feature = "mannequin")] bodies: Query<(Entity, &MannequinBody)>,
) {
    let entity = add.entity;
    commands.entity(entity).remove::<CanonicalRig>();
    let Ok(actor) = actors.get(entity) else {
        crate::announce(
            &mut commands,
            RigBindFailed {
                entity,
                error: RigBindError::NoActor(entity),
            },
        );
        return;
    };
    let old: Vec<(Entity, Joint)> = joints
        .iter()
        .filter(|(_, j)| j.actor == entity)
        .map(|(e, j)| (e, j.joint))
        .collect();
    #[cfg(feature = "mannequin")]
    for (e, body) in &bodies {
        if body.actor == entity {
            commands.entity(e).try_despawn();
        }
    }
    let rig: MocapRig = spawn_canonical_rig(&mut commands, entity, &actor.skeleton);
    if !old.is_empty() {
        info!("bevy_mocap: CanonicalRig on {entity} again: its canonical joints are built anew");
        let is_old = |e: Entity| old.iter().any(|&(o, _)| o == e);
        for &(e, joint) in &old {
            let new_joint = rig.bone(joint);
            for child in children.get(e).into_iter().flatten().copied() {
                if !is_old(child) {
                    match new_joint {
                        Some(n) => {
                            commands.entity(child).insert(ChildOf(n));
                        }
                        None => {
                            commands.entity(child).remove::<ChildOf>();
                        }
                    }
                }
            }
        }
        for &(e, joint) in &old {
            if joint == Joint::Hips {
                commands.entity(e).try_despawn();
            }
        }
    }
    let report = BindReport {
        preset: Some(NamePreset::Vrm),
        mapped: actor
            .skeleton
            .bones()
            .iter()
            .map(|b| (b.joint, b.joint.name().to_owned()))
            .collect(),
        ..BindReport::default()
    };
    let bones = rig.bones.len();
    commands.entity(entity).insert(rig);
    crate::announce(
        &mut commands,
        RigBound {
            entity,
            bones,
            report,
        },
    );
}

/// The built-in skinned mannequin for the actor: requires a [`CanonicalRig`], whose
/// joints it is skinned to once they are bound (feature `mannequin`). The mesh entity, a
/// child of the actor, gets [`MannequinBody`]; give it a material (the plugin does not
/// depend on a renderer).
#[cfg(feature = "mannequin")]
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[require(CanonicalRig)]
pub struct Mannequin;

/// Marks the mannequin's mesh entity (see [`Mannequin`]).
#[cfg(feature = "mannequin")]
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct MannequinBody {
    /// The actor it belongs to.
    pub actor: Entity,
}

/// Spawns the mannequin of an actor whose canonical rig was just bound.
#[cfg(feature = "mannequin")]
pub(crate) fn dress_mannequin(
    bound: On<RigBound>,
    mut commands: Commands,
    actors: Query<(&MocapActor, &MocapRig), With<Mannequin>>,
    meshes: Option<ResMut<bevy_asset::Assets<bevy_mesh::Mesh>>>,
    bindposes: Option<ResMut<bevy_asset::Assets<bevy_mesh::skinning::SkinnedMeshInverseBindposes>>>,
) {
    let entity = bound.entity;
    let Ok((actor, rig)) = actors.get(entity) else {
        return;
    };
    let (Some(mut meshes), Some(mut bindposes)) = (meshes, bindposes) else {
        warn!(
            "bevy_mocap: Mannequin on {entity}: the app has no mesh assets (add Bevy's MeshPlugin)"
        );
        return;
    };
    let body = crate::mannequin::spawn_mannequin(
        &mut commands,
        &mut meshes,
        &mut bindposes,
        entity,
        &actor.skeleton,
        rig,
    );
    commands
        .entity(body)
        .insert(MannequinBody { actor: entity });
    commands.entity(entity).remove::<Mannequin>();
}
