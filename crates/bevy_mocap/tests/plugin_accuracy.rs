//! Headless acceptance runs through the whole plugin: simulated suit → ingest → calibration
//! (started like the UI does, during the suit's prelude) → solve → rig. Errors against
//! the simulator's ground truth.

mod common;

use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::frames::angle_between;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{ImuErrors, SuitConfig, SuitMode};
use mocap_core::solve::{AccuracyReport, CalibrationSettings};

fn run(suit: SuitConfig, protocol: Protocol, second_pose: bool) -> AccuracyReport {
    let clip = common::clip();
    let sim = SimulatedSuit {
        suit: SuitConfig {
            looping: false,
            ..suit
        },
        protocol,
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        60.0,
    );
    app.update();
    let mut actor = MocapActor::ten_sensor_suit(1.75);
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        second_pose,
        ..CalibrationSettings::default()
    };
    let skeleton = actor.skeleton.clone();
    let map = actor.map.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
    commands.entity(entity).insert(rig);
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let mut report = AccuracyReport::new();
    common::each_clip_frame(&mut app, entity, |_, solved, truth| {
        report.add(&map, |j| truth.rotation(j), &solved.world);
    });
    // The rig shows the solve: every driven joint's local rotation matches the solved pose.
    let solved = app
        .world()
        .get::<ActorPose>(entity)
        .unwrap()
        .solved
        .clone()
        .unwrap();
    let mut joints = app.world_mut().query::<(&MocapJoint, &Transform)>();
    for (j, t) in joints.iter(app.world()) {
        assert!(
            angle_between(t.rotation, solved.pose.rotation(j.joint)) < 1e-4,
            "{}",
            j.joint
        );
    }
    report
}

fn check(label: &str, report: &AccuracyReport, segment_limit: f32, relative_limit: f32) {
    assert_eq!(
        report.segment_rmse().len(),
        10,
        "every mapped segment was compared"
    );
    report
        .print_and_check(label, segment_limit, relative_limit)
        .unwrap();
}

#[test]
fn fused_suit_random_mountings_and_headings_two_pose_calibration() {
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 30.0,
        seed: 21,
        ..SuitConfig::default()
    };
    let r = run(suit, Protocol::Text, true);
    check(
        "plugin: fused, ±30° mountings, random headings, two-pose",
        &r,
        2.0,
        3.0,
    );
}

#[test]
fn thesis_style_nearly_aligned_t_pose_only() {
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 1.0,
        seed: 22,
        ..SuitConfig::default()
    };
    let r = run(suit, Protocol::Text, false);
    check("plugin: fused, ±1° mountings, T-pose only", &r, 2.0, 3.0);
}

#[test]
fn raw_suit_with_gyro_bias_fused_per_sample_on_the_host() {
    let errors = ImuErrors {
        gyro_scale_error: 0.0,
        ..ImuErrors::default()
    };
    let suit = SuitConfig {
        mode: SuitMode::Raw {
            magnetometer: false,
        },
        rate_hz: 200.0,
        errors,
        seed: 23,
        ..SuitConfig::default()
    };
    let r = run(suit, Protocol::Binary, true);
    check(
        "plugin: raw 200 Hz with gyro bias, VQF per sensor",
        &r,
        2.0,
        3.0,
    );
}
