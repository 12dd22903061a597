//! A glTF humanoid whose rest pose is not a T-pose and whose bone axes are arbitrary
//! (Cesium's RiggedFigure), driven by the same solve as the canonical skeleton: every
//! mapped bone must point where the canonical bone points.
//!
//! The glTF node hierarchy is read from the .gltf JSON and spawned as entities with
//! `Name` and `Transform`, which is what a glTF scene spawn gives the plugin.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_transform::components::{GlobalTransform, Transform};
use mocap_core::sim::{ImuErrors, SuitConfig};
use mocap_core::skeleton::Joint;
use mocap_core::solve::CalibrationSettings;

#[test]
fn rigged_figure_bones_point_where_the_canonical_bones_point() {
    let clip = common::clip();
    let gltf = common::rigged_figure_gltf();
    let suit = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        seed: 31,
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
    app.update();
    let settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let make_actor = || {
        let mut a = MocapActor::ten_sensor_suit(1.75);
        a.calibration_settings = settings;
        a
    };
    let canonical_actor = make_actor();
    let skeleton = canonical_actor.skeleton.clone();
    let canonical = app
        .world_mut()
        .spawn((canonical_actor, Transform::default()))
        .id();
    let figure = app
        .world_mut()
        .spawn((make_actor(), Transform::default()))
        .id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, canonical, &skeleton);
    commands.entity(canonical).insert(rig);
    app.world_mut().flush();
    let nodes = common::spawn_gltf_nodes(app.world_mut(), figure, &gltf);
    let rig = common::bind_rigged_figure(app.world_mut(), figure);
    assert_eq!(rig.bones.iter().filter(|b| b.plays.is_some()).count(), 19);
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: canonical });
    app.world_mut()
        .write_message(StartCalibration { actor: figure });

    let position = |app: &bevy_app::App, e: Entity| {
        app.world().get::<GlobalTransform>(e).unwrap().translation()
    };
    let canonical_entity = |app: &mut bevy_app::App, j: Joint| {
        let mut q = app.world_mut().query::<(Entity, &MocapJoint)>();
        q.iter(app.world())
            .find(|(_, m)| m.joint == j && m.actor == canonical)
            .map(|(e, _)| e)
            .unwrap()
    };
    let figure_entity = |name: &str| nodes.iter().find(|n| n.name == name).unwrap().entity;
    // Bones compared: (joint, child joint, figure joint name, figure child name).
    let bones = [
        (
            Joint::LeftUpperArm,
            Joint::LeftLowerArm,
            "arm_joint_L_1",
            "arm_joint_L_2",
        ),
        (
            Joint::LeftLowerArm,
            Joint::LeftHand,
            "arm_joint_L_2",
            "arm_joint_L_3",
        ),
        (
            Joint::RightUpperArm,
            Joint::RightLowerArm,
            "arm_joint_R_1",
            "arm_joint_R_2",
        ),
        (
            Joint::RightLowerArm,
            Joint::RightHand,
            "arm_joint_R_2",
            "arm_joint_R_3",
        ),
        (
            Joint::LeftUpperLeg,
            Joint::LeftLowerLeg,
            "leg_joint_L_1",
            "leg_joint_L_2",
        ),
        (
            Joint::LeftLowerLeg,
            Joint::LeftFoot,
            "leg_joint_L_2",
            "leg_joint_L_3",
        ),
        (
            Joint::RightUpperLeg,
            Joint::RightLowerLeg,
            "leg_joint_R_1",
            "leg_joint_R_2",
        ),
        (
            Joint::RightLowerLeg,
            Joint::RightFoot,
            "leg_joint_R_2",
            "leg_joint_R_3",
        ),
        (Joint::Neck, Joint::Head, "neck_joint_1", "neck_joint_2"),
    ];
    let pairs: Vec<_> = bones
        .iter()
        .map(|&(j, c, a, b)| {
            (
                j,
                canonical_entity(&mut app, j),
                canonical_entity(&mut app, c),
                figure_entity(a),
                figure_entity(b),
            )
        })
        .collect();
    let mut worst = 0f32;
    let mut frames = 0;
    for _ in 0..(60 * 14) {
        app.update();
        if app
            .world()
            .get::<ActorPose>(figure)
            .unwrap()
            .solved
            .is_none()
        {
            continue;
        }
        frames += 1;
        for &(joint, cj, cc, fj, fc) in &pairs {
            let dc = (position(&app, cc) - position(&app, cj)).normalize();
            let df = (position(&app, fc) - position(&app, fj)).normalize();
            let angle = dc.angle_between(df).to_degrees();
            assert!(
                angle < 3.0,
                "{joint}: figure bone {angle:.2}° off the canonical bone (frame {frames})"
            );
            worst = worst.max(angle);
        }
    }
    assert!(frames > 300, "calibrated and driven for {frames} frames");
    println!("RiggedFigure: worst bone direction difference {worst:.3}° over {frames} frames");
}
