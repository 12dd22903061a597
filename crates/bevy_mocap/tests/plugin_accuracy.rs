//! Headless acceptance runs through the whole plugin: simulated suit → ingest → calibration
//! (started like the UI does, during the suit's prelude) → solve → rig. Errors against
//! the simulator's ground truth.

mod common;

use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::frames::angle_between;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{ImuErrors, SuitConfig, SuitMode};
use mocap_core::solve::CalibrationSettings;
use std::collections::HashMap;

struct Errors {
    segment: Vec<(String, f32)>,
    relative: Vec<(String, f32)>,
}

fn run(suit: SuitConfig, protocol: Protocol, second_pose: bool) -> Option<Errors> {
    let clip = common::clip()?;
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
    let mut actor = MocapActor::thesis(1.75);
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
    let (clip_start, end) = {
        let suit = app
            .world()
            .resource::<MocapLinks>()
            .simulated_suit()
            .unwrap();
        (suit.timeline().clip_start(), suit.timeline().duration())
    };
    let mut sq: HashMap<String, (f64, usize)> = HashMap::new();
    let mut sq_rel: HashMap<String, (f64, usize)> = HashMap::new();
    loop {
        app.update();
        let pose = app.world().get::<ActorPose>(entity).unwrap().clone();
        if pose.time >= end - 0.05 {
            break;
        }
        if pose.time < clip_start {
            continue;
        }
        let solved = pose.solved.expect("calibrated by the time the clip plays");
        let (_, truth) = app
            .world()
            .resource::<MocapLinks>()
            .simulated_suit()
            .unwrap()
            .truth_at(pose.time);
        for b in &map.bindings {
            let t = truth.rotation(b.joint).unwrap();
            let s = solved.world[b.joint.index()];
            let e = angle_between(t, s).to_degrees() as f64;
            let acc = sq.entry(b.name.clone()).or_default();
            acc.0 += e * e;
            acc.1 += 1;
            let mut parent = b.joint.parent();
            while let Some(p) = parent {
                if map.binding_for(p).is_some() {
                    break;
                }
                parent = p.parent();
            }
            if let Some(p) = parent {
                let tp = truth.rotation(p).unwrap();
                let e = angle_between(tp.inverse() * t, solved.world[p.index()].inverse() * s)
                    .to_degrees() as f64;
                let acc = sq_rel
                    .entry(format!("{} / {}", b.name, map.binding_for(p).unwrap().name))
                    .or_default();
                acc.0 += e * e;
                acc.1 += 1;
            }
        }
    }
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
    let rmse = |m: HashMap<String, (f64, usize)>| {
        let mut v: Vec<_> = m
            .into_iter()
            .map(|(k, (s, n))| (k, (s / n as f64).sqrt() as f32))
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    Some(Errors {
        segment: rmse(sq),
        relative: rmse(sq_rel),
    })
}

fn check(label: &str, e: &Errors, seg: f32, rel: f32) {
    println!("{label}");
    for (n, v) in e.segment.iter().chain(&e.relative) {
        println!("  {n:<34} {v:5.2}°");
    }
    assert_eq!(e.segment.len(), 10, "every mapped segment was compared");
    for (n, v) in &e.segment {
        assert!(*v <= seg, "{label}: {n} {v:.2}° > {seg}°");
    }
    for (n, v) in &e.relative {
        assert!(*v <= rel, "{label}: {n} {v:.2}° > {rel}°");
    }
}

#[test]
fn fused_suit_random_mountings_and_headings_two_pose_calibration() {
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 30.0,
        seed: 21,
        ..SuitConfig::default()
    };
    let Some(e) = run(suit, Protocol::Text, true) else {
        return;
    };
    check(
        "plugin: fused, ±30° mountings, random headings, two-pose",
        &e,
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
    let Some(e) = run(suit, Protocol::Text, false) else {
        return;
    };
    check("plugin: fused, ±1° mountings, T-pose only", &e, 2.0, 3.0);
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
    let Some(e) = run(suit, Protocol::Binary, true) else {
        return;
    };
    check(
        "plugin: raw 200 Hz with gyro bias, VQF per sensor",
        &e,
        2.0,
        3.0,
    );
}
