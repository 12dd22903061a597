//! Shared helpers: a headless app (MinimalPlugins' task pool and time, plus transforms)
//! on manual time.

#![allow(dead_code)]

use bevy_app::{App, TaskPoolPlugin};
use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_mocap::rig::RigNode;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use mocap_core::glam::{Mat4, Quat, Vec3};
use std::time::Duration;

pub const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

/// A headless app stepping `1 / fps` seconds per update.
pub fn app(plugin: MocapPlugin, fps: f64) -> App {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        TimePlugin,
        TransformPlugin,
        plugin,
    ));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / fps,
    )));
    app
}

/// Every recording outcome of the app, in order: `finished FRAMES` or `failed ERROR`.
#[derive(Resource, Default)]
pub struct RecordingLog(pub Vec<String>);

/// Adds a [`RecordingLog`] and the observers of `RecordingFinished` / `RecordingFailed`
/// that fill it.
pub fn log_recording_outcomes(app: &mut App) {
    app.init_resource::<RecordingLog>();
    app.add_observer(|e: On<RecordingFinished>, mut log: ResMut<RecordingLog>| {
        log.0.push(format!("finished {}", e.frames))
    });
    app.add_observer(|e: On<RecordingFailed>, mut log: ResMut<RecordingLog>| {
        log.0.push(format!("failed {}", e.error))
    });
}

/// The bundled CMU clip (in the repo: a test that cannot read it fails).
pub fn clip() -> ClipSource {
    clip_at(CLIP)
}

/// The clip at `path` in the repo (a test that cannot read it fails).
pub fn clip_at(path: &str) -> ClipSource {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path} (in the repo): {e}"));
    ClipSource::Bytes(bytes.into())
}

/// Spawns the thesis' ten-sensor actor (1.75 m, a 1.9 s calibration countdown) at the
/// origin, runs one update, and starts its calibration.
pub fn calibrating_actor(app: &mut App) -> Entity {
    calibrating_actor_with(app, MocapActor::ten_sensor_suit(1.75))
}

/// [`calibrating_actor`] for any actor (its countdown set to 1.9 s).
pub fn calibrating_actor_with(app: &mut App, mut actor: MocapActor) -> Entity {
    actor.calibration_settings = mocap_core::solve::CalibrationSettings {
        countdown: 1.9,
        ..mocap_core::solve::CalibrationSettings::default()
    };
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    entity
}

/// The simulated suit's timeline: (its clip's first frame, its end), seconds on the
/// suit's clock. Panics without a simulated suit.
pub fn suit_span(app: &App) -> (f64, f64) {
    let timeline = simulated_suit(app).timeline();
    (timeline.clip_start(), timeline.duration())
}

/// Runs the app through the simulated suit's clip (its prelude skipped, up to its end)
/// and hands `frame` each of `actor`'s solved poses in it, with the truth at its time.
/// Panics if the actor is not calibrated by the time the clip plays.
pub fn each_clip_frame(
    app: &mut App,
    actor: Entity,
    mut frame: impl FnMut(&App, &mocap_core::solve::SolvedBody, &mocap_core::skeleton::WorldPose),
) {
    let (clip_start, end) = suit_span(app);
    loop {
        app.update();
        let pose = app.world().get::<ActorPose>(actor).unwrap().clone();
        if pose.time >= end - 0.05 {
            return;
        }
        if pose.time < clip_start {
            continue;
        }
        let solved = pose.solved.expect("calibrated by the time the clip plays");
        frame(app, &solved, &truth_at(app, pose.time));
    }
}

/// What the simulated suit's actor really did at `t` seconds on the suit's clock: every
/// segment's world rotation and position.
pub fn truth_at(app: &App, t: f64) -> mocap_core::skeleton::WorldPose {
    simulated_suit(app).truth_at(t).1
}

/// The simulated suit's clip root position at `t` seconds on the suit's clock.
pub fn truth_root(app: &App, t: f64) -> Vec3 {
    simulated_suit(app).timeline().pose_at(t).root_position
}

fn simulated_suit(app: &App) -> &mocap_core::sim::Suit {
    app.world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .expect("the simulated suit runs")
}

/// The character shipped in the repo (glTF binary).
pub const GLB: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/characters/RiggedFigure.glb"
);

/// The JSON document of the shipped RiggedFigure: the first chunk of the `.glb` (a
/// 12-byte header `glTF`, version, length; then chunks of length, type, data).
pub fn rigged_figure_gltf() -> serde_json::Value {
    let bytes = std::fs::read(GLB).unwrap_or_else(|e| panic!("{GLB} (in the repo): {e}"));
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF", "{GLB} is not a glTF binary");
    let (len, kind) = (u32_at(12), &bytes[16..20]);
    assert_eq!(kind, b"JSON", "the first chunk of {GLB} is not JSON");
    serde_json::from_slice(&bytes[20..20 + len]).expect("the glTF JSON parses")
}

fn f32s(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_f64())
                .map(|x| x as f32)
                .collect()
        })
        .unwrap_or_default()
}

/// Spawns the glTF's scene hierarchy under `parent`; returns the nodes parent-first.
pub fn spawn_gltf_nodes(
    world: &mut World,
    parent: Entity,
    gltf: &serde_json::Value,
) -> Vec<RigNode> {
    let nodes = gltf["nodes"].as_array().unwrap();
    let mut out: Vec<RigNode> = Vec::new();
    let mut stack: Vec<(usize, Option<usize>, Entity)> = gltf["scenes"][0]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n.as_u64().unwrap() as usize, None, parent))
        .collect();
    while let Some((i, parent_index, parent_entity)) = stack.pop() {
        let n = &nodes[i];
        let rest = if n.get("matrix").is_some() {
            Transform::from_matrix(Mat4::from_cols_slice(&f32s(&n["matrix"])))
        } else {
            let t = f32s(&n["translation"]);
            let r = f32s(&n["rotation"]);
            let s = f32s(&n["scale"]);
            Transform {
                translation: if t.len() == 3 {
                    Vec3::from_slice(&t)
                } else {
                    Vec3::ZERO
                },
                rotation: if r.len() == 4 {
                    Quat::from_slice(&r).normalize()
                } else {
                    Quat::IDENTITY
                },
                scale: if s.len() == 3 {
                    Vec3::from_slice(&s)
                } else {
                    Vec3::ONE
                },
            }
        };
        let name = n["name"].as_str().unwrap_or("").to_owned();
        let entity = world
            .spawn((
                bevy_ecs::name::Name::new(name.clone()),
                rest,
                ChildOf(parent_entity),
            ))
            .id();
        out.push(RigNode {
            entity,
            name,
            parent: parent_index,
            rest,
        });
        let me = out.len() - 1;
        for c in n["children"].as_array().into_iter().flatten().rev() {
            stack.push((c.as_u64().unwrap() as usize, Some(me), entity));
        }
    }
    out
}

/// Binds the glTF nodes spawned under `actor` (by [`spawn_gltf_nodes`]) the declarative
/// way: a [`SceneRig`] with the RiggedFigure preset on the actor, then [`BindSceneRig`]
/// (what a scene's `WorldInstanceReady` triggers). Returns the rig it inserted.
pub fn bind_rigged_figure(world: &mut World, actor: Entity) -> MocapRig {
    world
        .entity_mut(actor)
        .insert(SceneRig::preset(NamePreset::RiggedFigure));
    world.trigger(BindSceneRig { entity: actor });
    world.flush();
    world
        .get::<MocapRig>(actor)
        .expect("the RiggedFigure binds")
        .clone()
}
