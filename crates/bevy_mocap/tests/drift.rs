//! Heading drift of 6-axis fused sensors: the heading correction (on by default) and the
//! rest-based heading hold each keep a still actor from drifting, and a heading reset
//! re-aligns a drifted one without a calibration.

mod common;

use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::bvh::{EulerOrder, WriteOptions, from_pose_clip};
use mocap_core::frames::angle_between;
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::skeleton::{PoseClip, Skeleton};
use mocap_core::solve::{CalibrationSettings, HeadingMode, HeadingSettings};

/// A BVH of the canonical skeleton standing still in the T-pose for `seconds`.
fn standing_clip(seconds: f64) -> ClipSource {
    let body = Skeleton::humanoid(1.75).unwrap();
    let fps = 10.0;
    let clip = PoseClip::new(
        1.0 / fps,
        vec![body.rest_pose(); (seconds * fps) as usize + 1],
    )
    .unwrap();
    let text =
        from_pose_clip(&body, &clip, EulerOrder::ZXY).to_bvh_string(&WriteOptions::default());
    ClipSource::Bytes(text.into_bytes().into())
}

/// Runs a still actor with drifting sensors; returns the mean segment error (degrees,
/// over all sensors and frames) in each of the given time windows (suit time), after an optional heading reset at
/// `reset_at`.
fn run(
    yaw_hold: bool,
    heading: HeadingMode,
    reset_at: Option<f64>,
    windows: &[(f64, f64)],
) -> Vec<f32> {
    let errors = ImuErrors {
        yaw_drift_deg_per_min: 12.0,
        ..ImuErrors::default()
    };
    let sim = SimulatedSuit {
        suit: SuitConfig {
            errors,
            seed: 41,
            looping: false,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(standing_clip(60.0))
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        30.0,
    );
    app.update();
    let mut actor = MocapActor::ten_sensor_suit(1.75);
    actor.yaw_hold = yaw_hold;
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.0,
        ..CalibrationSettings::default()
    };
    let map = actor.map.clone();
    let mut correction = ActorHeading::default();
    correction.set_settings(HeadingSettings {
        mode: heading,
        ..HeadingSettings::default()
    });
    let entity = app
        .world_mut()
        .spawn((actor, correction, Transform::default()))
        .id();
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let mut sums = vec![(0f64, 0usize); windows.len()];
    let mut reset_done = false;
    loop {
        app.update();
        let pose = app.world().get::<ActorPose>(entity).unwrap().clone();
        if pose.time > windows.iter().map(|w| w.1).fold(0.0, f64::max) {
            break;
        }
        if let Some(at) = reset_at
            && !reset_done
            && pose.time >= at
        {
            app.world_mut()
                .write_message(ResetHeading { actor: entity });
            reset_done = true;
        }
        let Some(solved) = pose.solved else { continue };
        let truth = common::truth_at(&app, pose.time);
        for (w, (a, b)) in sums.iter_mut().zip(windows) {
            if (*a..*b).contains(&pose.time) {
                for bind in &map.bindings {
                    let e = angle_between(
                        truth.rotation(bind.joint).unwrap(),
                        solved.world[bind.joint.index()],
                    )
                    .to_degrees();
                    w.0 += f64::from(e);
                    w.1 += 1;
                }
            }
        }
    }
    sums.into_iter()
        .map(|(s, n)| (s / n.max(1) as f64) as f32)
        .collect()
}

#[test]
fn a_still_actor_does_not_drift_with_the_heading_hold() {
    // 12°/min drift per sensor (×0.5–1, 6× the default): standing still from 9 s on
    // (end of the prelude), 46 s more of it is 4.6–9° (3–7° on average) without the hold. The hold cannot
    // undo drift from before the actor came to rest, so compare the error's growth.
    let windows = [(12.0, 13.0), (58.0, 60.0)];
    let free = run(false, HeadingMode::Off, None, &windows);
    let held = run(true, HeadingMode::Off, None, &windows);
    println!(
        "mean segment error at 12 s / 58 s: without hold {:.2}° / {:.2}°, with hold {:.2}° / {:.2}°",
        free[0], free[1], held[0], held[1]
    );
    assert!(
        free[1] - free[0] > 3.0,
        "the drift is real: {:.2}° → {:.2}°",
        free[0],
        free[1]
    );
    assert!(
        (held[1] - held[0]).abs() < 0.5,
        "the hold stops it: {:.2}° → {:.2}°",
        held[0],
        held[1]
    );
}

#[test]
fn a_heading_reset_realigns_drifted_sensors() {
    let worst = run(
        false,
        HeadingMode::Off,
        Some(50.0),
        &[(48.0, 50.0), (51.0, 53.0)],
    );
    println!(
        "mean segment error: before reset {:.2}°, after {:.2}°",
        worst[0], worst[1]
    );
    assert!(worst[0] > 3.0, "drifted before the reset: {:.2}°", worst[0]);
    assert!(worst[1] < 1.0, "re-aligned after it: {:.2}°", worst[1]);
}

#[test]
fn a_still_actor_does_not_drift_with_the_heading_correction() {
    // The same still actor and drift as above, with the default heading correction and
    // no hold: each sensor's drift rate is learned while it rests and cancelled.
    let windows = [(12.0, 13.0), (58.0, 60.0)];
    let free = run(false, HeadingMode::Off, None, &windows);
    let corrected = run(false, HeadingMode::Body, None, &windows);
    println!(
        "mean segment error at 12 s / 58 s: without correction {:.2}° / {:.2}°, with it {:.2}° / {:.2}°",
        free[0], free[1], corrected[0], corrected[1]
    );
    assert!(free[1] - free[0] > 3.0, "the drift is real: {free:?}");
    assert!(
        corrected[1] < corrected[0] + 0.3,
        "the correction stops it: {corrected:?}"
    );
}
