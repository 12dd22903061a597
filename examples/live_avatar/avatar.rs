//! The avatar: a `MocapActor` at the origin driving either the built-in mannequin (the
//! canonical rig with a procedural skinned mesh) or a glTF humanoid given with
//! `--character`, bound by joint names once its scene has spawned (both declared:
//! `Mannequin` and `SceneRig`, no rig code here).
//!
//! The body walks around the room with its root motion (actor space = the room: Y up,
//! floor `y = 0`, metres, the room's centre at `x = z = 0`). With the simulated suit the
//! performer starts again at the centre each time its looping clip starts again (the clip
//! walks about 2.9 m; without this every loop would walk on, out of the room).

use bevy::camera::visibility::DynamicSkinnedMeshBounds;
use bevy::gltf::GltfAssetLabel;
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use bevy_mocap::prelude::*;
use mocap_core::skeleton::Joint;

pub struct AvatarPlugin;

impl Plugin for AvatarPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, spawn_avatar)
            .add_observer(dress_mannequin)
            .add_observer(follow_bound_rig)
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
    mut last_loop: Local<Option<(f64, i64)>>,
) {
    let Some(suit) = links.simulated_suit() else {
        return;
    };
    // The clip's start in the performance under way: a calibration (K) calls the actor
    // into the poses again, and the clip starts over after them.
    let (start, length) = (
        suit.timeline().current_clip_start(),
        suit.timeline().clip().duration(),
    );
    let t = suit.time();
    if !(suit.config().looping && length > 0.0 && t >= start) {
        return;
    }
    let n = ((t - start) / length).floor() as i64;
    if last_loop.is_some_and(|(was, last)| was == start && n > last)
        && let Ok(root) = avatar.single()
    {
        reset_position(&mut commands, root.actor);
    }
    *last_loop = Some((start, n));
}

fn spawn_avatar(mut commands: Commands, args: Res<crate::Args>, assets: Res<AssetServer>) {
    let entity = commands
        .spawn((
            MocapActor::ten_sensor_suit(1.75),
            Transform::default(),
            Visibility::default(),
            Name::new("actor"),
        ))
        .id();
    commands.entity(entity).insert(AvatarRoot {
        actor: entity,
        head: None,
        hips: None,
    });
    match &args.character {
        // The built-in mannequin on the canonical rig.
        None => {
            commands.entity(entity).insert(Mannequin);
        }
        // A glTF humanoid, bound by its joint names once its scene is ready.
        Some(path) => {
            let file = path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            let scene =
                assets.load(GltfAssetLabel::Scene(0).from_asset(format!("character://{file}")));
            commands.spawn((
                WorldAssetRoot(scene),
                SceneRig::detect(),
                Transform::default(),
                ChildOf(entity),
            ));
        }
    }
}

/// The mannequin's skin colour, and culling that follows the skinned body as it walks
/// (not its bind pose at the origin).
fn dress_mannequin(
    add: On<Add, MannequinBody>,
    mut commands: Commands,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let skin = materials.add(StandardMaterial {
        base_color: Color::srgb(0.86, 0.62, 0.36),
        perceptual_roughness: 0.6,
        ..default()
    });
    commands
        .entity(add.entity)
        .insert((MeshMaterial3d(skin), DynamicSkinnedMeshBounds));
}

/// The cameras follow the bound rig's head and hips.
fn follow_bound_rig(
    bound: On<RigBound>,
    rigs: Query<&MocapRig>,
    mut avatars: Query<&mut AvatarRoot>,
) {
    if let (Ok(rig), Ok(mut avatar)) = (rigs.get(bound.entity), avatars.get_mut(bound.entity)) {
        avatar.head = rig.bone(Joint::Head);
        avatar.hips = rig.bone(Joint::Hips);
        info!(
            "live_avatar: rig bound ({} bones, unmapped {:?})",
            bound.bones, bound.report.unmapped
        );
    }
}
