//! The plugin's contract with the app: no added lag, stale sensors keep their pose, NaN
//! never reaches a Transform, unknown sensors are reported once, calibration events fire.

mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::calibration::{load_calibration, save_calibration};
use bevy_mocap::prelude::*;
use bevy_transform::components::{GlobalTransform, Transform};
use mocap_core::frames::{ZUP_TO_YUP, angle_between};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use mocap_core::skeleton::Joint;
use mocap_core::solve::{
    BodyMap, Calibration, CalibrationMethod, SensorBinding, SensorCalibration, SensorKey,
};

/// An actor with one sensor (`injected` link, id `m`) on the left lower arm, calibrated
/// as if mounted aligned and with a known heading, and its canonical rig.
fn one_sensor_actor(app: &mut bevy_app::App) -> (Entity, u16, SensorKey) {
    app.update(); // Startup opens sources.
    let link = app
        .world_mut()
        .resource_mut::<MocapLinks>()
        .add_injected_link("test");
    let key = SensorKey {
        link,
        id: SensorId(b'm'),
    };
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
    (entity, link, key)
}

fn orientation_sample(id: u8, q: Quat) -> DecodedSample {
    DecodedSample {
        sensor: SensorId(id),
        sequence: None,
        device_time_us: None,
        payload: Payload::Orientation(q),
    }
}

fn joint_entity(app: &mut bevy_app::App, joint: Joint) -> Entity {
    let mut q = app.world_mut().query::<(Entity, &MocapJoint)>();
    q.iter(app.world())
        .find(|(_, j)| j.joint == joint)
        .map(|(e, _)| e)
        .unwrap()
}

#[test]
fn a_sample_before_pre_update_is_in_transform_and_global_transform_that_frame() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    let (_, link, _) = one_sensor_actor(&mut app);
    let forearm = joint_entity(&mut app, Joint::LeftLowerArm);
    app.update();
    // Lower arm pointing straight down: segment = Rz(-90°) in the Bevy world.
    let segment = Quat::from_rotation_z(-90f32.to_radians());
    let reading = ZUP_TO_YUP.inverse() * segment;
    app.world_mut()
        .resource_mut::<MocapLinks>()
        .inject(link, orientation_sample(b'm', reading));
    app.update();
    let local = app.world().get::<Transform>(forearm).unwrap().rotation;
    let global = app
        .world()
        .get::<GlobalTransform>(forearm)
        .unwrap()
        .rotation();
    assert!(
        angle_between(local, segment) < 1e-4,
        "parent (upper arm) is at rest, so local = segment: {local}"
    );
    assert!(
        angle_between(global, segment) < 1e-4,
        "GlobalTransform shows it in the same frame: {global}"
    );
    let hand = joint_entity(&mut app, Joint::LeftHand);
    let hand_global = app.world().get::<GlobalTransform>(hand).unwrap();
    let elbow = app
        .world()
        .get::<GlobalTransform>(forearm)
        .unwrap()
        .translation();
    assert!(
        (hand_global.translation() - elbow)
            .normalize()
            .abs_diff_eq(-Vec3::Y, 1e-4),
        "the hand hangs below the elbow"
    );
}

#[test]
fn silent_sensors_keep_their_pose_and_turn_stale() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    let (_, link, key) = one_sensor_actor(&mut app);
    let forearm = joint_entity(&mut app, Joint::LeftLowerArm);
    let segment = Quat::from_rotation_x(0.7);
    app.world_mut().resource_mut::<MocapLinks>().inject(
        link,
        orientation_sample(b'm', ZUP_TO_YUP.inverse() * segment),
    );
    app.update();
    assert!(
        !app.world()
            .resource::<SensorReadings>()
            .get(key)
            .unwrap()
            .stale
    );
    for _ in 0..60 {
        app.update(); // one second of silence
    }
    let state = app
        .world()
        .resource::<SensorReadings>()
        .get(key)
        .unwrap()
        .clone();
    assert!(state.stale, "silent for 1 s: stale");
    let local = app.world().get::<Transform>(forearm).unwrap().rotation;
    assert!(
        angle_between(local, segment) < 1e-4,
        "the last pose is kept"
    );
}

#[test]
fn a_nan_sample_never_reaches_a_transform() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    let (_, link, key) = one_sensor_actor(&mut app);
    let forearm = joint_entity(&mut app, Joint::LeftLowerArm);
    let segment = Quat::from_rotation_y(0.3);
    app.world_mut().resource_mut::<MocapLinks>().inject(
        link,
        orientation_sample(b'm', ZUP_TO_YUP.inverse() * segment),
    );
    app.update();
    let nan = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    app.world_mut()
        .resource_mut::<MocapLinks>()
        .inject(link, orientation_sample(b'm', nan));
    app.world_mut().resource_mut::<MocapLinks>().inject(
        link,
        orientation_sample(b'm', Quat::from_xyzw(0.0, 0.0, 0.0, 3.0)),
    );
    app.update();
    let mut q = app.world_mut().query::<&Transform>();
    assert!(
        q.iter(app.world())
            .all(|t| t.rotation.is_finite() && t.translation.is_finite())
    );
    let local = app.world().get::<Transform>(forearm).unwrap().rotation;
    assert!(
        angle_between(local, segment) < 1e-4,
        "the previous good sample stays"
    );
    assert_eq!(
        app.world()
            .resource::<SensorReadings>()
            .get(key)
            .unwrap()
            .rejected,
        2
    );
}

#[derive(Resource, Default)]
struct Seen(Vec<SensorKey>);

#[test]
fn an_unknown_sensor_is_reported_once_not_per_sample() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.init_resource::<Seen>();
    app.add_systems(
        bevy_app::Update,
        |mut r: MessageReader<UnknownSensor>, mut seen: ResMut<Seen>| {
            seen.0.extend(r.read().map(|u| u.key))
        },
    );
    let (_, link, _) = one_sensor_actor(&mut app);
    for _ in 0..30 {
        app.world_mut()
            .resource_mut::<MocapLinks>()
            .inject(link, orientation_sample(b'x', Quat::IDENTITY));
        app.world_mut()
            .resource_mut::<MocapLinks>()
            .inject(link, orientation_sample(b'm', Quat::IDENTITY));
        app.update();
    }
    assert_eq!(
        app.world().resource::<Seen>().0,
        vec![SensorKey {
            link,
            id: SensorId(b'x')
        }]
    );
}

#[derive(Resource, Default)]
struct Outcomes(Vec<String>);

#[test]
fn calibration_without_data_fails_with_a_reason_and_calibrations_round_trip_through_files() {
    let mut app = common::app(MocapPlugin::new(), 60.0);
    app.init_resource::<Outcomes>();
    app.add_observer(|e: On<CalibrationFailed>, mut o: ResMut<Outcomes>| {
        o.0.push(format!("failed: {}", e.error))
    });
    app.add_observer(|_: On<CalibrationStarted>, mut o: ResMut<Outcomes>| {
        o.0.push("started".into())
    });
    let (actor, _, _) = one_sensor_actor(&mut app);
    app.world_mut().write_message(StartCalibration { actor });
    app.update();
    let outcomes = &app.world().resource::<Outcomes>().0;
    assert_eq!(outcomes.len(), 1);
    assert!(
        outcomes[0].contains("no sensor of this actor has sent data"),
        "{outcomes:?}"
    );

    let cal = app
        .world()
        .get::<MocapActor>(actor)
        .unwrap()
        .calibration
        .clone()
        .unwrap();
    let dir = std::env::temp_dir().join(format!("bevy-mocap-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("actor.toml");
    save_calibration(&cal, &path).unwrap();
    assert_eq!(load_calibration(&path).unwrap(), cal);
    std::fs::write(&path, "method = \"TwoPose\"\nsensors = 3\n").unwrap();
    let err = load_calibration(&path).unwrap_err().to_string();
    assert!(err.contains("not a calibration file"), "{err}");
    assert!(load_calibration(&dir.join("missing.toml")).is_err());
}

#[test]
fn sensor_rates_are_the_sensors_own_even_at_a_low_frame_rate() {
    let clip = common::clip();
    let sim = SimulatedSuit::new(clip);
    // 2.3 frames per second (the demo on software rendering): each frame delivers
    // 0.43 s of samples.
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        2.3,
    );
    for _ in 0..16 {
        app.update();
    }
    let readings = app.world().resource::<SensorReadings>();
    let rates: Vec<f64> = readings.iter().map(|(_, s)| s.rate_hz).collect();
    assert_eq!(rates.len(), 10);
    assert!(rates.iter().all(|r| (r - 100.0).abs() <= 1.0), "{rates:?}");
}

#[test]
fn each_fused_sensors_reading_noise_is_measured() {
    // The simulated suit's DMP readings carry 0.3° of white noise and the text
    // protocol's two decimals (about 0.3° more: ±0.005 per component), together about
    // 0.45°: the smoothing measures that for every sensor, within the motion's share,
    // and knows nothing of a sensor that never sent.
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(SimulatedSuit::new(common::clip()))),
        30.0,
    );
    for _ in 0..150 {
        app.update();
    }
    let keys: Vec<SensorKey> = app
        .world()
        .resource::<SensorReadings>()
        .iter()
        .map(|(k, _)| k)
        .collect();
    assert_eq!(keys.len(), 10);
    let links = app.world().resource::<MocapLinks>();
    let noise: Vec<f32> = keys
        .iter()
        .map(|&k| {
            links
                .reading_noise_deg(k)
                .expect("a fused sensor has a smoother")
        })
        .collect();
    eprintln!("measured reading noise: {noise:?}");
    assert!(noise.iter().all(|n| (0.3..0.7).contains(n)), "{noise:?}");
    let unknown = SensorKey {
        link: 0,
        id: SensorId(b'#'),
    };
    assert_eq!(links.reading_noise_deg(unknown), None);
}
