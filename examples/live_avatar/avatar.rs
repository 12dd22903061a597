//! The avatar: a `MocapActor` at the origin driving either the built-in mannequin (the
//! canonical rig with a procedural skinned mesh) or a glTF humanoid given with
//! `--character`, bound by joint names once its scene has spawned.
//!
//! The body walks around the room with its root motion (actor space = the room: Y up,
//! floor `y = 0`, metres, the room's centre at `x = z = 0`). With the simulated suit the
//! performer starts again at the centre each time its looping clip starts again (the clip
//! walks about 2.9 m; without this every loop would walk on, out of the room).

use bevy::asset::io::AssetSourceBuilder;
use bevy::camera::visibility::DynamicSkinnedMeshBounds;
use bevy::gltf::GltfAssetLabel;
use bevy::mesh::skinning::SkinnedMeshInverseBindposes;
use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};
use bevy_mocap::mannequin::spawn_mannequin;
use bevy_mocap::prelude::*;
use bevy_mocap::rig::{RigNode, bind_named_rig_in_actor};
use mocap_core::skeleton::Joint;
use std::path::Path;

pub struct AvatarPlugin;

impl Plugin for AvatarPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, spawn_avatar)
            .add_systems(Update, restart_with_the_clip);
    }
}

/// The demo's actor and the entities of its head bone (for the first-person camera) and
/// hips bone (followed by the third-person camera).
#[derive(Component, Clone, Copy, Debug)]
pub struct AvatarRoot {
    pub actor: Entity,
    pub head: Option<Entity>,
    pub hips: Option<Entity>,
}

/// Sends the message the "Reset position" button sends: the actor back at the room's
/// centre.
pub fn reset_position(commands: &mut Commands, actor: Entity) {
    commands.write_message(ResetActorPosition {
        actor,
        x: 0.0,
        z: 0.0,
    });
}

/// With the simulated suit: each time its looping clip starts again (the performer jumps
/// back to the clip's first frame), the actor goes back to the room's centre too.
fn restart_with_the_clip(
    mut commands: Commands,
    links: Res<MocapLinks>,
    avatar: Query<&AvatarRoot>,
    mut last_loop: Local<Option<i64>>,
) {
    let Some(suit) = links.simulated_suit() else {
        return;
    };
    let (start, length) = (
        suit.timeline().clip_start(),
        suit.timeline().clip().duration(),
    );
    let t = suit.time();
    if !(suit.config().looping && length > 0.0 && t >= start) {
        return;
    }
    let n = ((t - start) / length).floor() as i64;
    if last_loop.is_some_and(|last| n > last)
        && let Ok(root) = avatar.single()
    {
        reset_position(&mut commands, root.actor);
    }
    *last_loop = Some(n);
}

/// The bone playing `joint` in a rig.
fn bone_of(rig: &MocapRig, joint: Joint) -> Option<Entity> {
    rig.bones
        .iter()
        .find(|b| b.plays.is_some_and(|(j, _)| j == joint))
        .map(|b| b.entity)
}

/// Registers the `character://` asset source at the character file's folder (must run
/// before the asset plugin is added).
pub fn register_character_source(app: &mut App, character: &Path) {
    let dir = character
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    app.register_asset_source(
        "character",
        AssetSourceBuilder::platform_default(&dir.to_string_lossy(), None),
    );
}

fn spawn_avatar(
    mut commands: Commands,
    args: Res<crate::Args>,
    assets: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut bindposes: ResMut<Assets<SkinnedMeshInverseBindposes>>,
) {
    let actor = MocapActor::thesis(1.75);
    let skeleton = actor.skeleton.clone();
    let entity = commands
        .spawn((
            actor,
            Transform::default(),
            Visibility::default(),
            Name::new("actor"),
        ))
        .id();
    match &args.character {
        None => {
            let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
            let (head, hips) = (bone_of(&rig, Joint::Head), bone_of(&rig, Joint::Hips));
            let body = spawn_mannequin(
                &mut commands,
                &mut meshes,
                &mut bindposes,
                entity,
                &skeleton,
                &rig,
            );
            let skin = materials.add(StandardMaterial {
                base_color: Color::srgb(0.86, 0.62, 0.36),
                perceptual_roughness: 0.6,
                ..default()
            });
            // Culling follows the skinned body as it walks, not its bind pose at the origin.
            commands
                .entity(body)
                .insert((MeshMaterial3d(skin), DynamicSkinnedMeshBounds));
            commands.entity(entity).insert((
                rig,
                AvatarRoot {
                    actor: entity,
                    head,
                    hips,
                },
            ));
        }
        Some(path) => {
            let file = path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            let scene =
                assets.load(GltfAssetLabel::Scene(0).from_asset(format!("character://{file}")));
            commands.entity(entity).insert(AvatarRoot {
                actor: entity,
                head: None,
                hips: None,
            });
            commands
                .spawn((WorldAssetRoot(scene), Transform::default(), ChildOf(entity)))
                .observe(bind_character);
        }
    }
}

/// Once the glTF scene exists: collect its nodes, pick the joint-name preset that matches
/// the most nodes, and bind it as the actor's rig.
fn bind_character(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    children: Query<&Children>,
    nodes: Query<(Option<&Name>, &Transform)>,
    parents: Query<&ChildOf>,
    mut avatars: Query<(&MocapActor, &mut AvatarRoot)>,
) {
    let root = ready.entity;
    let Ok(&ChildOf(actor_entity)) = parents.get(root) else {
        return;
    };
    let Ok((actor, mut avatar)) = avatars.get_mut(actor_entity) else {
        return;
    };
    let mut list: Vec<RigNode> = Vec::new();
    let mut queue = vec![(root, None)];
    while let Some((e, parent)) = queue.pop() {
        let Ok((name, tf)) = nodes.get(e) else {
            continue;
        };
        list.push(RigNode {
            entity: e,
            name: name.map(|n| n.as_str().to_owned()).unwrap_or_default(),
            parent,
            rest: *tf,
        });
        let me = list.len() - 1;
        if let Ok(c) = children.get(e) {
            for child in c.iter().rev() {
                queue.push((child, Some(me)));
            }
        }
    }
    let presets = [
        RigNames::RiggedFigure,
        RigNames::Mixamo,
        RigNames::Vrm,
        RigNames::Canonical,
    ];
    let best = presets.into_iter().max_by_key(|p| {
        list.iter()
            .filter(|n| Joint::ALL.iter().any(|&j| p.matches(j, &n.name)))
            .count()
    });
    let Some(names) = best else { return };
    match bind_named_rig_in_actor(&list, names, &actor.skeleton) {
        Ok(rig) => {
            avatar.head = bone_of(&rig, Joint::Head);
            avatar.hips = bone_of(&rig, Joint::Hips);
            info!(
                "live_avatar: character bound with {names:?} names, {} bones",
                rig.bones.len()
            );
            commands.entity(actor_entity).insert(rig);
        }
        Err(e) => error!("live_avatar: {e}"),
    }
}
