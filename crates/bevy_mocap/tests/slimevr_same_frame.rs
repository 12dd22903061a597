//! Packet to `Transform` in the same frame, for SlimeVR trackers as for serial links
//! (`plugin_basics.rs`): a rotation datagram that the server thread has handled before an
//! `app.update()` is in the driven joint's `Transform` and `GlobalTransform` when that
//! update returns. An emulated tracker (`mocap_ingest::slimevr::emulator`) on an
//! ephemeral port; the test waits for the server's per-sensor sample counter, which the
//! server raises under the same lock in which it queues the sample for the plugin, so
//! "counted" means "delivered" and nothing depends on timing.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_mocap::sources::FusionSettings;
use bevy_transform::components::{GlobalTransform, Transform};
use mocap_core::frames::{ZUP_TO_YUP, angle_between};
use mocap_core::fusion::smoothing::SmoothingSettings;
use mocap_core::glam::Quat;
use mocap_core::skeleton::Joint;
use mocap_core::solve::{
    BodyMap, Calibration, CalibrationMethod, SensorBinding, SensorCalibration,
};
use mocap_ingest::slimevr::SlimeSensorId;
use mocap_ingest::slimevr::emulator::{EmulatedTracker, simulated_mac};
use std::net::{Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};

/// Samples the server has counted for `sensor`.
fn counted(app: &bevy_app::App, sensor: SlimeSensorId) -> u64 {
    app.world()
        .resource::<MocapLinks>()
        .slimevr_stats()
        .and_then(|s| {
            s.trackers
                .iter()
                .flat_map(|t| &t.sensors)
                .find(|x| x.id == sensor)
                .map(|x| x.samples)
        })
        .unwrap_or(0)
}

fn joint_entity(app: &mut bevy_app::App, joint: Joint) -> Entity {
    let mut q = app.world_mut().query::<(Entity, &MocapJoint)>();
    q.iter(app.world())
        .find(|(_, j)| j.joint == joint)
        .map(|(e, _)| e)
        .unwrap()
}

#[test]
fn a_slimevr_datagram_before_pre_update_is_in_transform_and_global_transform_that_frame() {
    // The datagram's orientation itself, unsmoothed: this test is about when it arrives.
    let fusion = FusionSettings {
        smoothing: SmoothingSettings::OFF,
        ..FusionSettings::default()
    };
    let mut app = common::app(
        MocapPlugin::new()
            .with_source(MocapSource::slimevr(0))
            .with_fusion(fusion),
        60.0,
    );
    app.update(); // Startup starts the server.
    let sensor = SlimeSensorId {
        mac: simulated_mac(0),
        imu: 0,
    };
    let key = app
        .world_mut()
        .resource_mut::<MocapLinks>()
        .slimevr_key(sensor)
        .expect("the SlimeVR source is running");
    // One sensor on the left lower arm, mounted aligned, with a known heading.
    let mut actor = MocapActor::ten_sensor_suit(1.75).with_map(BodyMap {
        bindings: vec![SensorBinding {
            key,
            joint: Joint::LeftLowerArm,
            name: "left_lower_arm".into(),
        }],
    });
    actor.calibration = Some(Calibration {
        method: CalibrationMethod::TPoseOnly,
        sensors: vec![SensorCalibration {
            key,
            joint: Joint::LeftLowerArm,
            world_from_sensor_world: ZUP_TO_YUP,
            sensor_to_bone: Quat::IDENTITY,
        }],
    });
    let skeleton = actor.skeleton.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &skeleton);
    commands.entity(entity).insert(rig);
    app.world_mut().flush();
    app.update();
    let forearm = joint_entity(&mut app, Joint::LeftLowerArm);

    let port = app
        .world()
        .resource::<MocapLinks>()
        .slimevr_addr()
        .unwrap()
        .port();
    let mut tracker = EmulatedTracker::new(
        sensor.mac,
        &[sensor.imu],
        SocketAddr::from((Ipv4Addr::LOCALHOST, port)),
    )
    .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !tracker.is_connected() {
        assert!(Instant::now() < deadline, "the tracker did not connect");
        tracker.poll(Instant::now()).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }

    // Two orientations in turn, each checked after exactly one update: lower arm straight
    // down (Rz(-90°) in the Bevy world), then forward and twisted.
    let segments = [
        Quat::from_rotation_z(-90f32.to_radians()),
        Quat::from_rotation_y(-90f32.to_radians()) * Quat::from_rotation_x(0.4),
    ];
    for (n, segment) in segments.into_iter().enumerate() {
        let reading = ZUP_TO_YUP.inverse() * segment;
        tracker.poll(Instant::now()).unwrap();
        tracker
            .send_rotations(&[(sensor.imu, reading.to_array())])
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while counted(&app, sensor) < n as u64 + 1 {
            assert!(Instant::now() < deadline, "sample {n} not received");
            std::thread::sleep(Duration::from_micros(300));
        }
        app.update();
        let local = app.world().get::<Transform>(forearm).unwrap().rotation;
        let global = app
            .world()
            .get::<GlobalTransform>(forearm)
            .unwrap()
            .rotation();
        assert!(
            angle_between(local, segment) < 1e-4,
            "sample {n}: the upper arm is at rest, so local = segment: {local}"
        );
        assert!(
            angle_between(global, segment) < 1e-4,
            "sample {n}: GlobalTransform shows it in the same frame: {global}"
        );
    }
}
