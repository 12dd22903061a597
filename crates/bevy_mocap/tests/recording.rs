//! Recording through the plugin: simulated suit → calibration → StartRecording →
//! StopRecording → a BVH that our strict reader reads back, matching the ground truth.

mod common;
#[path = "../../../tests/independent_reader.rs"]
mod independent_reader;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::bvh::{Bvh, NamePreset, retarget};
use mocap_core::frames::angle_between;
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::skeleton::Joint;
use mocap_core::solve::CalibrationSettings;

#[test]
fn a_take_recorded_in_the_app_matches_the_truth_and_reads_back() {
    let clip = common::clip();
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        seed: 51,
        looping: false,
        ..SuitConfig::default()
    };
    let sim = SimulatedSuit {
        suit,
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    common::log_recording_outcomes(&mut app);
    app.update();
    let mut actor = MocapActor::thesis(1.75);
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let skeleton = actor.skeleton.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    app.update();
    let dir = std::env::temp_dir().join(format!("bevy-mocap-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("take.bvh");
    let _ = std::fs::remove_file(&path);
    // Recording before calibration fails with a reason.
    app.world_mut().write_message(StartRecording {
        actor: entity,
        path: path.clone(),
        fps: 100.0,
        raw: None,
        rig_bvh: None,
        overwrite: false,
    });
    app.update();
    assert!(
        app.world()
            .resource::<common::RecordingLog>()
            .0
            .iter()
            .any(|l| l.contains("calibrate the actor before recording"))
    );
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let clip_start = app
        .world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .unwrap()
        .timeline()
        .clip_start();
    let (mut started, mut stopped) = (None::<f64>, false);
    let mut take_start = None;
    for _ in 0..(60 * 20) {
        app.update();
        let t = app.world().get::<ActorPose>(entity).unwrap().time;
        if started.is_none() && t >= clip_start {
            app.world_mut().write_message(StartRecording {
                actor: entity,
                path: path.clone(),
                fps: 100.0,
                raw: None,
                rig_bvh: None,
                overwrite: false,
            });
            started = Some(t);
        }
        if take_start.is_none() {
            take_start = app
                .world()
                .get::<bevy_mocap::recording::ActiveRecording>(entity)
                .map(|r| r.take_start());
        }
        if !stopped && started.is_some_and(|s| t >= s + 6.0) {
            app.world_mut()
                .write_message(StopRecording { actor: entity });
            stopped = true;
        }
        if app
            .world()
            .resource::<common::RecordingLog>()
            .0
            .iter()
            .any(|l| l.starts_with("finished"))
        {
            break;
        }
    }
    // The recorder writes on its own thread: give it (wall-clock) time to finish.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while !app
        .world()
        .resource::<common::RecordingLog>()
        .0
        .iter()
        .any(|l| l.starts_with("finished"))
        && std::time::Instant::now() < deadline
    {
        std::thread::sleep(std::time::Duration::from_millis(10));
        app.update();
    }
    let log = app.world().resource::<common::RecordingLog>().0.clone();
    let finished: Vec<&String> = log.iter().filter(|l| l.starts_with("finished")).collect();
    assert_eq!(finished.len(), 1, "{log:?}");
    let bvh = Bvh::parse(std::fs::read(&path).unwrap()).unwrap();
    independent_reader::check(&path, &bvh);
    let frames = bvh.frame_count();
    assert!((595..=605).contains(&frames), "6 s at 100 fps: {frames}");
    assert!((bvh.frame_time() - 0.01).abs() < 1e-9);
    assert_eq!(finished[0], &format!("finished {frames}"));
    // Frame k is at take_start + k / 100 on the suit's clock; compare with the truth.
    let take = retarget(&bvh, NamePreset::detect(&bvh).unwrap().map(&bvh), &skeleton).unwrap();
    let suit = app
        .world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .unwrap();
    let take_start = take_start.expect("the recording ran");
    let mapped = [
        Joint::Head,
        Joint::Chest,
        Joint::LeftUpperArm,
        Joint::LeftLowerArm,
        Joint::RightUpperArm,
        Joint::RightLowerArm,
        Joint::LeftUpperLeg,
        Joint::LeftLowerLeg,
        Joint::RightUpperLeg,
        Joint::RightLowerLeg,
    ];
    let mut sq = 0f64;
    let mut n = 0;
    for k in 0..frames {
        let world = skeleton.forward_kinematics(&take.poses()[k]);
        let (_, truth) = suit.truth_at(take_start + k as f64 / 100.0);
        for j in mapped {
            let e = angle_between(world.rotation(j).unwrap(), truth.rotation(j).unwrap())
                .to_degrees() as f64;
            sq += e * e;
            n += 1;
        }
    }
    let rmse = (sq / n as f64).sqrt();
    println!("plugin take: {frames} frames, RMSE vs truth {rmse:.2}°");
    assert!(rmse < 3.0, "{rmse:.2}°");
    assert!(
        !path.with_extension("bvh.journal").exists(),
        "the journal is removed after a normal stop"
    );
}

#[derive(Resource, Default)]
struct RigLog(Vec<(String, u64)>);

#[test]
fn a_take_on_the_rigged_figures_own_skeleton_points_its_bones_like_the_canonical_take() {
    let clip = common::clip();
    let gltf = common::rigged_figure_gltf();
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        seed: 52,
        ..SuitConfig::default()
    };
    let sim = SimulatedSuit {
        suit,
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.init_resource::<RigLog>();
    app.add_observer(|e: On<RigTakeWritten>, mut log: ResMut<RigLog>| {
        log.0.push((e.path.display().to_string(), e.frames))
    });
    app.add_observer(|e: On<RecordingFailed>, mut log: ResMut<RigLog>| {
        log.0.push((format!("failed {}", e.error), 0))
    });
    app.update();
    let mut actor = MocapActor::thesis(1.75);
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    common::spawn_gltf_nodes(app.world_mut(), entity, &gltf);
    common::bind_rigged_figure(app.world_mut(), entity);
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let dir = std::env::temp_dir().join(format!("bevy-mocap-rigtake-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (canonical, on_rig) = (dir.join("take.bvh"), dir.join("take.rig.bvh"));
    let _ = std::fs::remove_file(&canonical);
    let clip_start = app
        .world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .unwrap()
        .timeline()
        .clip_start();
    let (mut started, mut stopped) = (None::<f64>, false);
    for _ in 0..(60 * 20) {
        app.update();
        let t = app.world().get::<ActorPose>(entity).unwrap().time;
        if started.is_none() && t >= clip_start {
            app.world_mut().write_message(StartRecording {
                actor: entity,
                path: canonical.clone(),
                fps: 60.0,
                raw: None,
                rig_bvh: Some(on_rig.clone()),
                overwrite: false,
            });
            started = Some(t);
        }
        if !stopped && started.is_some_and(|s| t >= s + 3.0) {
            app.world_mut()
                .write_message(StopRecording { actor: entity });
            stopped = true;
        }
        if !app.world().resource::<RigLog>().0.is_empty() {
            break;
        }
    }
    // The recorder and the conversion run on their own threads: give them wall-clock time.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while app.world().resource::<RigLog>().0.is_empty() && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(10));
        app.update();
    }
    let log = app.world().resource::<RigLog>().0.clone();
    assert_eq!(log.len(), 1, "{log:?}");
    let theirs = Bvh::parse(std::fs::read(&on_rig).unwrap()).unwrap();
    let ours = Bvh::parse(std::fs::read(&canonical).unwrap()).unwrap();
    assert_eq!(
        theirs.joints().len(),
        19,
        "the RiggedFigure's bones below its hips"
    );
    assert_eq!(theirs.frame_count(), ours.frame_count());
    assert_eq!(log[0].1 as usize, theirs.frame_count());
    assert!((theirs.frame_time() - ours.frame_time()).abs() < 1e-12);
    let find = |bvh: &Bvh, name: &str| bvh.joints().iter().position(|j| j.name == name).unwrap();
    let pairs = [
        (
            "arm_joint_L_1",
            "arm_joint_L_2",
            "LeftUpperArm",
            "LeftLowerArm",
        ),
        (
            "leg_joint_R_1",
            "leg_joint_R_2",
            "RightUpperLeg",
            "RightLowerLeg",
        ),
        ("neck_joint_1", "neck_joint_2", "Neck", "Head"),
    ];
    let mut worst = 0f64;
    for f in 0..theirs.frame_count() {
        let (wt, wo) = (theirs.world_transforms(f), ours.world_transforms(f));
        for (a, b, c, d) in pairs {
            let dt = (wt[find(&theirs, b)].position - wt[find(&theirs, a)].position).normalize();
            let dc = (wo[find(&ours, d)].position - wo[find(&ours, c)].position).normalize();
            worst = worst.max(dt.angle_between(dc).to_degrees());
        }
    }
    println!(
        "rig take: {} frames, worst bone direction difference {worst:.3}°",
        theirs.frame_count()
    );
    assert!(worst < 3.0, "{worst:.2}°");
}
