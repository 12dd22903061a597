//! A take written as `.glb` (what `mocap convert IN.bvh OUT.glb` and `mocap record --out
//! take.glb` write, `mocap_record::gltf_out`) loaded by Bevy's own glTF loader and played
//! by `AnimationPlayer`: every bone of the spawned scene points where the BVH's bone
//! points, frame by frame, within 0.1°, and the root is where the BVH puts it.

use bevy_animation::AnimationPlugin;
use bevy_animation::prelude::*;
use bevy_app::{App, TaskPoolPlugin};
use bevy_asset::{AssetPlugin, AssetServer, Assets};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_gltf::{GltfAssetLabel, GltfPlugin};
use bevy_mesh::MeshPlugin;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::{GlobalTransform, Transform};
use bevy_world_serialization::{WorldAssetRoot, WorldSerializationPlugin};
use mocap_core::bvh::Bvh;
use mocap_core::glam::DVec3;
use mocap_record::gltf_out::{GlbOptions, bvh_to_glb};
use std::collections::HashMap;
use std::time::Duration;

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);
/// The CMU files' unit in metres (inches × 1 / 0.45).
const CMU_UNIT: f64 = 0.056444;

#[test]
fn bevys_gltf_loader_plays_a_glb_take_as_the_bvh_poses_it() {
    let bvh = Bvh::parse(std::fs::read(CLIP).expect("the clip is in the repo")).unwrap();
    let glb = bvh_to_glb(
        &bvh,
        &GlbOptions {
            metres_per_unit: CMU_UNIT,
            mesh: false,
        },
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("bevy-mocap-glb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("take.glb"), glb).unwrap();
    let (compared, worst) = play_against_bvh(&dir, "take.glb", &bvh, CMU_UNIT, 400);
    assert!(compared > 300, "compared {compared} frames");
    println!("glb in Bevy: {compared} frames, worst bone {worst:.4}°");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Loads `dir/file` with Bevy's glTF loader, plays its animation with `AnimationPlayer`
/// for `updates` frames of the BVH's frame time, and checks every frame that falls on a
/// key: each bone's direction (world positions of the joint nodes) within 0.1° of the
/// BVH's, the root within 1 mm (`unit`: metres per BVH unit). Returns the frames
/// compared and the worst bone.
fn play_against_bvh(
    dir: &std::path::Path,
    file: &str,
    bvh: &Bvh,
    unit: f64,
    updates: usize,
) -> (usize, f64) {
    let frame_time = bvh.frame_time();
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        TimePlugin,
        TransformPlugin,
        AssetPlugin {
            file_path: dir.to_string_lossy().into_owned(),
            ..Default::default()
        },
        MeshPlugin,
        WorldSerializationPlugin,
        AnimationPlugin,
        GltfPlugin::default(),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        frame_time,
    )));
    app.finish();
    app.cleanup();
    let server = app.world().resource::<AssetServer>().clone();
    app.world_mut().spawn((
        WorldAssetRoot(server.load(GltfAssetLabel::Scene(0).from_asset(file.to_owned()))),
        Transform::default(),
    ));
    // The joints by name, once the scene exists.
    let mut joints: HashMap<String, Entity> = HashMap::new();
    let mut player = None;
    // Loading runs on other threads: wait in wall-clock time (a loaded machine needs more
    // frames), at most a minute.
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while std::time::Instant::now() < deadline {
        app.update();
        std::thread::sleep(Duration::from_millis(2));
        let mut q = app.world_mut().query::<(Entity, &Name)>();
        joints = q
            .iter(app.world())
            .map(|(e, n)| (n.as_str().to_owned(), e))
            .collect();
        let mut players = app
            .world_mut()
            .query_filtered::<Entity, With<AnimationPlayer>>();
        player = players.iter(app.world()).next();
        if player.is_some() && joints.contains_key("Hips") {
            break;
        }
    }
    let player = player.expect("the loader gives the animated scene a player");
    let (graph, node) = AnimationGraph::from_clip(
        server.load(GltfAssetLabel::Animation(0).from_asset(file.to_owned())),
    );
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    app.world_mut()
        .entity_mut(player)
        .insert(AnimationGraphHandle(graph));
    while std::time::Instant::now() < deadline {
        app.update();
        std::thread::sleep(Duration::from_millis(2));
        if server
            .get_load_state(
                &server.load::<AnimationClip>(
                    GltfAssetLabel::Animation(0).from_asset(file.to_owned()),
                ),
            )
            .is_some_and(|s| s.is_loaded())
        {
            break;
        }
    }
    app.update();
    app.world_mut()
        .get_mut::<AnimationPlayer>(player)
        .unwrap()
        .play(node);

    // Bones: every joint with a parent joint, compared as directions.
    let names: Vec<String> = bvh.joints().iter().map(|j| j.name.clone()).collect();
    let bones: Vec<(usize, usize)> = bvh
        .joints()
        .iter()
        .enumerate()
        .filter_map(|(i, j)| j.parent.map(|p| (p, i)))
        .filter(|&(p, i)| {
            let rest = bvh.rest_positions();
            rest[i].distance(rest[p]) > 1e-6
        })
        .collect();
    let mut compared = 0;
    let mut worst = 0f64;
    for _ in 0..updates {
        app.update();
        let Some(seek) = app
            .world()
            .get::<AnimationPlayer>(player)
            .unwrap()
            .playing_animations()
            .next()
            .map(|(_, a)| a.seek_time() as f64)
        else {
            continue;
        };
        let k = (seek / frame_time).round() as usize;
        if (seek - k as f64 * frame_time).abs() > 1e-4 || k >= bvh.frame_count() {
            continue;
        }
        compared += 1;
        let truth = bvh.world_transforms(k);
        let at = |name: &str| -> DVec3 {
            let g = app.world().get::<GlobalTransform>(joints[name]).unwrap();
            g.translation().as_dvec3()
        };
        for &(p, i) in &bones {
            let want = (truth[i].position - truth[p].position).normalize();
            let got = (at(&names[i]) - at(&names[p])).normalize();
            let angle = want.angle_between(got).to_degrees();
            worst = worst.max(angle);
            assert!(
                angle <= 0.1,
                "{}: {angle:.3}° off the BVH at frame {k}",
                names[i]
            );
        }
        let root = truth[0].position * unit;
        assert!(
            at(&names[0]).distance(root) < 1e-3,
            "root {} vs the BVH's {root}",
            at(&names[0])
        );
    }
    (compared, worst)
}

#[path = "common/mod.rs"]
mod common;

#[derive(Resource, Default)]
struct Finished(Vec<std::path::PathBuf>);

#[derive(Resource, Default)]
struct Failed(Vec<String>);

/// The plugin's `StartRecording::new(actor, "….glb")`: two actors on one simulated suit,
/// calibrated together, one recording a BVH and the other a glTF binary over the same
/// frames; Bevy's loader then plays the glb as the BVH poses it.
#[test]
fn a_take_recorded_by_the_plugin_to_glb_plays_as_its_bvh_twin() {
    use bevy_mocap::prelude::*;
    use mocap_core::sim::{ImuErrors, SuitConfig};
    use mocap_core::solve::CalibrationSettings;
    let sim = SimulatedSuit {
        suit: SuitConfig {
            errors: ImuErrors::default().without_drift(),
            seed: 77,
            looping: false,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(common::clip())
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.init_resource::<Finished>();
    app.add_observer(|e: On<RecordingFinished>, mut f: ResMut<Finished>| f.0.push(e.path.clone()));
    app.init_resource::<Failed>();
    app.add_observer(|e: On<RecordingFailed>, mut f: ResMut<Failed>| {
        assert!(
            matches!(e.error, RecordingError::RigTakeNeedsBvh(_)),
            "recording failed: {}",
            e.error
        );
        f.0.push(e.error.to_string())
    });
    app.update();
    let actor = || {
        let mut a = MocapActor::ten_sensor_suit(1.75);
        a.calibration_settings = CalibrationSettings {
            countdown: 1.9,
            ..CalibrationSettings::default()
        };
        (a, Transform::default())
    };
    let actors = [
        app.world_mut().spawn(actor()).id(),
        app.world_mut().spawn(actor()).id(),
    ];
    app.update();
    for a in actors {
        app.world_mut().write_message(StartCalibration { actor: a });
    }
    let dir = std::env::temp_dir().join(format!("bevy-mocap-glbrec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (bvh_path, glb_path) = (dir.join("twin.bvh"), dir.join("take.glb"));
    let mut started = false;
    for frame in 0..(60 * 20) {
        app.update();
        let solved = actors
            .iter()
            .all(|&a| app.world().get::<ActorPose>(a).unwrap().solved.is_some());
        if solved && !started {
            // A take on the rig's skeleton is made from a BVH take: refused for a .glb.
            app.world_mut().write_message(StartRecording {
                rig_bvh: Some(dir.join("rig.glb")),
                ..StartRecording::new(actors[1], &glb_path)
            });
            app.update();
            assert_eq!(app.world().resource::<Failed>().0.len(), 1);
            assert!(!glb_path.exists());
            app.world_mut()
                .write_message(StartRecording::new(actors[0], &bvh_path));
            app.world_mut()
                .write_message(StartRecording::new(actors[1], &glb_path));
            started = true;
            println!("recording from frame {frame}");
        }
        if started && frame % 60 == 0 && app.world().resource::<Finished>().0.is_empty() {
            // Stop after about four seconds of take.
            let active = app
                .world()
                .get::<bevy_mocap::recording::ActiveRecording>(actors[0])
                .is_some_and(|r| {
                    app.world().get::<ActorPose>(actors[0]).unwrap().time - r.take_start() > 4.0
                });
            if active {
                for a in actors {
                    app.world_mut().write_message(StopRecording { actor: a });
                }
            }
        }
        if app.world().resource::<Finished>().0.len() == 2 {
            break;
        }
        if app.world().resource::<Finished>().0.is_empty() {
            continue;
        }
        // The recorders write on their own threads.
        std::thread::sleep(Duration::from_millis(5));
    }
    let finished = &app.world().resource::<Finished>().0;
    assert_eq!(finished.len(), 2, "both takes finished: {finished:?}");
    assert!(finished.contains(&glb_path));
    let glb = std::fs::read(&glb_path).unwrap();
    assert_eq!(&glb[..4], b"glTF", "a glTF binary");
    let bvh = Bvh::parse(std::fs::read(&bvh_path).unwrap()).unwrap();
    assert!(bvh.frame_count() > 300, "{} frames", bvh.frame_count());
    let updates = bvh.frame_count().min(420);
    let (compared, worst) = play_against_bvh(&dir, "take.glb", &bvh, 1.0, updates);
    assert!(
        compared + 20 > updates,
        "compared {compared} of {updates} frames"
    );
    println!("plugin glb take: {compared} frames as its BVH twin, worst bone {worst:.4}°");
    let _ = std::fs::remove_dir_all(&dir);
}
