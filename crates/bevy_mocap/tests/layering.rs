//! Mocap over authored animation, on the shipped RiggedFigure loaded by Bevy's own glTF
//! loader (its scene and its authored "Wave" clip, played by `AnimationPlayer`), bound to
//! actors by the declarative `SceneRig`:
//!
//! - `anim`: the figure playing its clip, no actor;
//! - `arms`: the same, with an actor whose `MocapLayer` has weight 1 on the arms only;
//! - `half`: the same at weight 0.5 on the arms;
//! - `mocap`: an actor driving the figure with no animation.
//!
//! Every frame, every bone's local rotation of `arms` must be the animation's (`anim`) off
//! the arms and pure mocap (`mocap`) on them, and `half`'s arms the slerp midpoint; the
//! root translation (hips weight 0) stays the animation's. Then a take of `mocap` recorded
//! into an `AnimationClip` is played back through `AnimationPlayer` on a fresh figure and
//! must reproduce the live pose.

mod common;

use bevy_animation::prelude::*;
use bevy_animation::{AnimationPlugin, AnimationTargetId, animated_field};
use bevy_app::App;
use bevy_asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_gltf::{GltfAssetLabel, GltfPlugin};
use bevy_mesh::MeshPlugin;
use bevy_mocap::prelude::*;
use bevy_mocap::take_clip::{ClipRecorded, StartClipRecording, StopClipRecording};
use bevy_time::TimeUpdateStrategy;
use bevy_transform::components::Transform;
use bevy_world_serialization::{WorldAssetRoot, WorldSerializationPlugin};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::solve::CalibrationSettings;
use std::collections::HashMap;
use std::time::Duration;

const FIGURE: &str = "characters/RiggedFigure.glb";

fn app() -> App {
    let clip = common::clip();
    let sim = SimulatedSuit {
        suit: SuitConfig {
            errors: ImuErrors::default().without_drift(),
            seed: 5,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.add_plugins((
        AssetPlugin {
            file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets").into(),
            ..Default::default()
        },
        MeshPlugin,
        WorldSerializationPlugin,
        AnimationPlugin,
        GltfPlugin::default(),
    ));
    app.finish();
    app.cleanup();
    app
}

fn actor() -> MocapActor {
    let mut a = MocapActor::ten_sensor_suit(1.75);
    a.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    a
}

/// Spawns a figure (optionally under a new actor with the given layer) and returns the
/// scene root and the actor.
fn spawn_figure(app: &mut App, driven: Option<Option<MocapLayer>>) -> (Entity, Option<Entity>) {
    let scene = app
        .world()
        .resource::<AssetServer>()
        .load(GltfAssetLabel::Scene(0).from_asset(FIGURE));
    let world = app.world_mut();
    match driven {
        None => (
            world
                .spawn((WorldAssetRoot(scene), Transform::default()))
                .id(),
            None,
        ),
        Some(layer) => {
            let actor = world.spawn((actor(), Transform::default())).id();
            if let Some(layer) = layer {
                world.entity_mut(actor).insert(layer);
            }
            let root = world
                .spawn((
                    WorldAssetRoot(scene),
                    Transform::default(),
                    SceneRig::preset(NamePreset::RiggedFigure),
                    ChildOf(actor),
                ))
                .id();
            (root, Some(actor))
        }
    }
}

/// The named descendants of `root`.
fn named(app: &mut App, root: Entity) -> HashMap<String, Entity> {
    let mut out = HashMap::new();
    let mut stack = vec![root];
    while let Some(e) = stack.pop() {
        if let Some(name) = app.world().get::<Name>(e) {
            out.insert(name.as_str().to_owned(), e);
        }
        if let Some(children) = app.world().get::<Children>(e) {
            stack.extend(children.iter());
        }
    }
    out
}

/// The animation player below `root`.
fn player_of(app: &mut App, root: Entity) -> Option<Entity> {
    let names = named(app, root);
    names
        .values()
        .copied()
        .find(|&e| app.world().get::<AnimationPlayer>(e).is_some())
}

/// Starts `clip` on every player in the same frame (after the frame Bevy needs to
/// prepare a new graph for evaluation when it sees the asset's event).
fn play(app: &mut App, players: &[Entity], clip: Handle<AnimationClip>) {
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    for &player in players {
        app.world_mut()
            .entity_mut(player)
            .insert(AnimationGraphHandle(graph.clone()));
    }
    app.update();
    for &player in players {
        app.world_mut()
            .get_mut::<AnimationPlayer>(player)
            .unwrap()
            .play(node)
            .repeat();
    }
}

/// An authored clip for the figure under `root`: every bone swings ±20° about its own X
/// axis around its rest rotation, once a second (the figure's own "Wave" clip holds the
/// legs still, which would make "the legs follow the clip" say little).
fn swing_clip(app: &mut App, root: Entity) -> Handle<AnimationClip> {
    let names = named(app, root);
    let mut clip = AnimationClip::default();
    for (i, name) in BONES.iter().enumerate() {
        let e = names[*name];
        let id = *app
            .world()
            .get::<AnimationTargetId>(e)
            .expect("the glTF loader gives animated nodes target ids");
        let rest = local(app, e).rotation;
        let keys = (0..=20).map(|k| {
            let t = k as f32 * 0.05;
            let phase = std::f32::consts::TAU * t + i as f32;
            (
                t,
                rest * Quat::from_rotation_x(20f32.to_radians() * phase.sin()),
            )
        });
        clip.add_curve_to_target(
            id,
            AnimatableCurve::new(
                animated_field!(Transform::rotation),
                bevy_math::curve::UnevenSampleAutoCurve::new(keys).unwrap(),
            ),
        );
    }
    clip.set_duration(1.0);
    app.world_mut()
        .resource_mut::<Assets<AnimationClip>>()
        .add(clip)
}

fn local(app: &App, e: Entity) -> Transform {
    *app.world().get::<Transform>(e).unwrap()
}

/// The angle between two rotations, degrees (precise near zero, unlike `acos` of a dot
/// product in f32).
fn angle(a: Quat, b: Quat) -> f32 {
    let d = a.inverse() * b;
    (2.0 * d.xyz().length().atan2(d.w.abs())).to_degrees()
}

/// Runs until `ready` holds, with the app's clock stopped (the simulated suit waits, so
/// its calibration prelude is still ahead however long loading takes on a busy machine),
/// at most a minute of wall-clock time; then the clock runs at 60 frames per second again.
fn update_until(app: &mut App, mut ready: impl FnMut(&mut App) -> bool) {
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::ZERO));
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    loop {
        app.update();
        if ready(app) {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "not ready after a minute"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 60.0,
    )));
}

const BONES: [&str; 19] = [
    "torso_joint_1",
    "torso_joint_2",
    "torso_joint_3",
    "neck_joint_1",
    "neck_joint_2",
    "arm_joint_L_1",
    "arm_joint_L_2",
    "arm_joint_L_3",
    "arm_joint_R_1",
    "arm_joint_R_2",
    "arm_joint_R_3",
    "leg_joint_L_1",
    "leg_joint_L_2",
    "leg_joint_L_3",
    "leg_joint_L_5",
    "leg_joint_R_1",
    "leg_joint_R_2",
    "leg_joint_R_3",
    "leg_joint_R_5",
];

#[test]
fn mocap_layers_over_the_figures_own_animation_and_records_a_clip_it_plays_back() {
    let mut app = app();
    app.update();
    let (anim, _) = spawn_figure(&mut app, None);
    let (arms, arms_actor) = spawn_figure(
        &mut app,
        Some(Some(MocapLayer::masked(1.0, JointMask::ARMS))),
    );
    let (half, half_actor) = spawn_figure(
        &mut app,
        Some(Some(MocapLayer::masked(0.5, JointMask::ARMS))),
    );
    let (mocap, mocap_actor) = spawn_figure(&mut app, Some(None));
    let actors = [
        arms_actor.unwrap(),
        half_actor.unwrap(),
        mocap_actor.unwrap(),
    ];
    update_until(&mut app, |app| {
        actors
            .iter()
            .all(|&a| app.world().get::<MocapRig>(a).is_some())
            && player_of(app, anim).is_some()
    });
    for &a in &actors {
        let rig = app.world().get::<MocapRig>(a).unwrap();
        assert_eq!(rig.bones.iter().filter(|b| b.plays.is_some()).count(), 19);
    }
    let wave = swing_clip(&mut app, anim);
    let players: Vec<Entity> = [anim, arms, half]
        .iter()
        .map(|&root| player_of(&mut app, root).expect("the glTF loader adds a player"))
        .collect();
    play(&mut app, &players, wave);
    app.add_observer(|failed: On<CalibrationFailed>| {
        panic!("calibration of {} failed: {}", failed.entity, failed.error)
    });
    for &a in &actors {
        app.world_mut().write_message(StartCalibration { actor: a });
    }
    let names: Vec<HashMap<String, Entity>> = [anim, arms, half, mocap]
        .iter()
        .map(|&r| named(&mut app, r))
        .collect();
    let bone = |figure: usize, name: &str| names[figure][name];

    let mut frames = 0;
    let mut animated_legs_moved = 0f32;
    let mut arms_apart = 0f32;
    let first_leg = local(&app, bone(0, "leg_joint_L_1")).rotation;
    for _ in 0..(60 * 14) {
        app.update();
        if app
            .world()
            .get::<ActorPose>(actors[0])
            .unwrap()
            .solved
            .is_none()
        {
            continue;
        }
        frames += 1;
        for name in BONES {
            let [a, l, h, m] = [0, 1, 2, 3].map(|f| local(&app, bone(f, name)));
            if name.starts_with("arm_") {
                let d = angle(l.rotation, m.rotation);
                assert!(
                    d < 1e-3,
                    "{name}: arm at weight 1 is {d}° off pure mocap (frame {frames})"
                );
                let mid = a.rotation.slerp(m.rotation, 0.5);
                let d = angle(h.rotation, mid);
                assert!(
                    d < 1e-3,
                    "{name}: arm at weight 0.5 is {d}° off the slerp midpoint"
                );
                arms_apart = arms_apart.max(angle(a.rotation, m.rotation));
            } else {
                let d = angle(l.rotation, a.rotation);
                assert!(
                    d < 1e-3,
                    "{name}: at weight 0 it is {d}° off the animation (frame {frames})"
                );
                let d = angle(h.rotation, a.rotation);
                assert!(
                    d < 1e-3,
                    "{name}: at weight 0 (half layer) {d}° off the animation"
                );
            }
        }
        let root = |f: usize| local(&app, bone(f, "torso_joint_1")).translation;
        assert!(
            root(1).distance(root(0)) < 1e-5,
            "hips weight 0: the root stays the animation's"
        );
        animated_legs_moved = animated_legs_moved.max(angle(
            first_leg,
            local(&app, bone(0, "leg_joint_L_1")).rotation,
        ));
    }
    assert!(frames > 300, "driven for {frames} frames");
    // The comparison means something: mocap and animation disagree on the arms, and the
    // clip moves the legs.
    assert!(
        arms_apart > 20.0,
        "mocap and animation arms differ by at most {arms_apart}°"
    );
    assert!(
        animated_legs_moved > 0.5,
        "the clip moves the legs {animated_legs_moved}°"
    );
    println!(
        "layering: {frames} frames; arms apart up to {arms_apart:.1}°, legs animated {animated_legs_moved:.2}°"
    );

    // A take of the pure-mocap figure into an AnimationClip, then played back.
    let recorded = std::sync::Arc::new(std::sync::Mutex::new(None));
    let sink = recorded.clone();
    app.add_observer(move |r: On<ClipRecorded>| {
        *sink.lock().unwrap() = Some((r.clip.clone(), r.targets.clone(), r.frames));
    });
    app.world_mut()
        .write_message(StartClipRecording { actor: actors[2] });
    let mut live: Vec<Vec<Quat>> = Vec::new();
    let mut live_root: Vec<Vec3> = Vec::new();
    for _ in 0..120 {
        app.update();
        live.push(
            BONES
                .iter()
                .map(|n| local(&app, bone(3, n)).rotation)
                .collect(),
        );
        live_root.push(local(&app, bone(3, "torso_joint_1")).translation);
    }
    app.world_mut()
        .write_message(StopClipRecording { actor: actors[2] });
    app.update();
    let (clip, targets, keys) = recorded.lock().unwrap().clone().expect("ClipRecorded");
    assert!(keys >= 119, "{keys} key frames for 120 recorded frames");
    for (bone, id) in &targets {
        assert_eq!(app.world().get::<AnimationTargetId>(*bone), Some(id));
    }
    let (replay, _) = spawn_figure(&mut app, None);
    update_until(&mut app, |app| player_of(app, replay).is_some());
    let player = player_of(&mut app, replay).unwrap();
    play(&mut app, &[player], clip);
    let replay_names = named(&mut app, replay);
    for name in BONES {
        let mocap_id = app.world().get::<AnimationTargetId>(bone(3, name));
        let replay_id = app.world().get::<AnimationTargetId>(replay_names[name]);
        assert_eq!(
            mocap_id, replay_id,
            "{name}: both figures' loader ids agree"
        );
        assert!(
            targets.iter().any(|(_, id)| Some(id) == replay_id),
            "{name} is in the clip"
        );
    }
    let dt = 1.0 / 60.0;
    let mut compared = 0;
    let mut worst = 0f32;
    for _ in 0..110 {
        app.update();
        let p = app.world().get::<AnimationPlayer>(player).unwrap();
        let Some(seek) = p.playing_animations().next().map(|(_, a)| a.seek_time()) else {
            continue;
        };
        let k = (seek / dt).round() as usize;
        if (seek - k as f32 * dt).abs() > 1e-4 || k >= live.len() {
            continue;
        }
        compared += 1;
        for (i, name) in BONES.iter().enumerate() {
            let d = angle(local(&app, replay_names[*name]).rotation, live[k][i]);
            worst = worst.max(d);
            assert!(
                d <= 0.5,
                "{name}: played back {d}° off the live pose (key {k})"
            );
        }
        let root = local(&app, replay_names["torso_joint_1"]).translation;
        assert!(
            root.distance(live_root[k]) < 1e-4,
            "root {root} vs live {}",
            live_root[k]
        );
    }
    assert!(compared > 90, "compared {compared} frames");
    println!("clip take: {compared} frames played back, worst bone {worst:.4}°");
}
