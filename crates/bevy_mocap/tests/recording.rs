//! Recording through the plugin: simulated suit → calibration → StartRecording →
//! StopRecording → a BVH that our strict reader reads back, matching the ground truth.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::bvh::{Bvh, NamePreset, retarget};
use mocap_core::frames::angle_between;
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::skeleton::Joint;
use mocap_core::solve::CalibrationSettings;

#[derive(Resource, Default)]
struct Log(Vec<String>);

#[test]
fn a_take_recorded_in_the_app_matches_the_truth_and_reads_back() {
    let Some(clip) = common::clip() else { return };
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
    app.init_resource::<Log>();
    app.add_observer(|e: On<RecordingFinished>, mut log: ResMut<Log>| {
        log.0.push(format!("finished {}", e.frames))
    });
    app.add_observer(|e: On<RecordingFailed>, mut log: ResMut<Log>| {
        log.0.push(format!("failed {}", e.reason))
    });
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
    });
    app.update();
    assert!(
        app.world()
            .resource::<Log>()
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
            .resource::<Log>()
            .0
            .iter()
            .any(|l| l.starts_with("finished"))
        {
            break;
        }
    }
    let log = app.world().resource::<Log>().0.clone();
    let finished: Vec<&String> = log.iter().filter(|l| l.starts_with("finished")).collect();
    assert_eq!(finished.len(), 1, "{log:?}");
    let bvh = Bvh::parse(std::fs::read(&path).unwrap()).unwrap();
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
