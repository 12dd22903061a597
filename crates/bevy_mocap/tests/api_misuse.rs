//! The plugin's public API given what a game's code can get wrong: each bad input gets a
//! clear outcome and loses nothing else (found by a reviewer driving the API as a new
//! user; each test failed before its fix).

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_mocap::playback::BvhPlayback;
use bevy_mocap::prelude::*;
use bevy_mocap::recording::ActiveRecording;
use bevy_mocap::rig::MocapJoint;
use bevy_transform::components::Transform;
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use mocap_core::skeleton::Joint;
use mocap_core::solve::{
    BodyMap, BodyMapError, Calibration, CalibrationMethod, SensorBinding, SensorCalibration,
    SensorKey,
};
use std::time::Duration;

/// Every outcome, in order.
#[derive(Resource, Default)]
struct Outcomes(Vec<String>);

fn log_outcomes(app: &mut App) {
    app.init_resource::<Outcomes>();
    app.add_observer(|e: On<CalibrationFailed>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("calibration failed: {:?}", e.error))
    });
    app.add_observer(|e: On<CalibrationStarted>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("calibration started {}", e.entity))
    });
    app.add_observer(|e: On<HeadingReset>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("heading reset {}", e.sensors))
    });
    app.add_observer(|e: On<RecordingStarted>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("recording started {}", e.journal.display()))
    });
    app.add_observer(|e: On<RecordingFinished>, mut l: ResMut<Outcomes>| {
        l.0.push(format!(
            "recording finished {} {}",
            e.frames,
            e.path.display()
        ))
    });
    app.add_observer(|e: On<RecordingFailed>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("recording failed: {}", e.error))
    });
    app.add_observer(|e: On<RigBound>, mut l: ResMut<Outcomes>| {
        l.0.push(format!(
            "rig bound {} repaired {:?}",
            e.bones, e.report.repaired
        ))
    });
    app.add_observer(|e: On<RigBindFailed>, mut l: ResMut<Outcomes>| {
        l.0.push(format!("rig not bound: {}", e.error))
    });
}

fn outcomes(app: &App) -> Vec<String> {
    app.world().resource::<Outcomes>().0.clone()
}

fn sample(q: Quat) -> DecodedSample {
    DecodedSample {
        sensor: SensorId(b'm'),
        sequence: None,
        device_time_us: None,
        payload: Payload::Orientation(q),
    }
}

/// An actor with one sensor (`m` on an injected link) on the left forearm, calibrated or
/// not, with a canonical rig.
fn one_sensor_actor(app: &mut App, calibrated: bool) -> (Entity, u16, SensorKey) {
    app.update();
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
    if calibrated {
        actor.calibration = Some(Calibration {
            method: CalibrationMethod::TPoseOnly,
            sensors: vec![SensorCalibration {
                key,
                joint: Joint::LeftLowerArm,
                world_from_sensor_world: ZUP_TO_YUP,
                sensor_to_bone: Quat::IDENTITY,
            }],
        });
    }
    let entity = app
        .world_mut()
        .spawn((actor, Transform::default(), CanonicalRig))
        .id();
    app.world_mut().flush();
    (entity, link, key)
}

fn inject_at(app: &mut App, link: u16, t: f64, q: Quat) {
    app.world_mut()
        .resource_mut::<MocapLinks>()
        .inject_at(link, t, sample(q));
}

/// `frames` app frames, each with one sample 20 ms after the one before (`t` is the last
/// sample's time), turned about z by its time.
fn stream(app: &mut App, link: u16, t: &mut f64, frames: usize) {
    for _ in 0..frames {
        *t += 0.02;
        inject_at(app, link, *t, Quat::from_rotation_z(*t as f32));
        app.update();
    }
}

/// The frame count of the first `RecordingFinished` in `log`.
fn finished_frames(log: &[String]) -> u64 {
    log.iter()
        .find_map(|o| o.strip_prefix("recording finished "))
        .and_then(|o| o.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no RecordingFinished: {log:?}"))
}

fn all_transforms_finite(app: &mut App) -> bool {
    let mut q = app.world_mut().query::<&Transform>();
    q.iter(app.world())
        .all(|t| t.rotation.is_finite() && t.translation.is_finite())
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mocap_api_misuse_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn node(app: &mut App, name: &str, parent: Entity, t: Transform) -> Entity {
    app.world_mut()
        .spawn((
            bevy_ecs::name::Name::new(name.to_owned()),
            t,
            ChildOf(parent),
        ))
        .id()
}

/// Updates until `done` holds (at most `frames` updates, 10 ms apart in wall time, for
/// the recorder's writer thread).
fn update_until(app: &mut App, frames: usize, done: impl Fn(&App) -> bool) {
    for _ in 0..frames {
        app.update();
        if done(app) {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_scene_node_with_a_zero_rotation_is_bound_at_identity_and_driven() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let (actor, link, _) = one_sensor_actor(&mut app, true);
    app.world_mut().entity_mut(actor).remove::<MocapRig>();
    let root = node(&mut app, "Rig", actor, Transform::default());
    let hips = node(&mut app, "pelvis", root, Transform::from_xyz(0.0, 1.0, 0.0));
    let arm = node(&mut app, "arm", hips, Transform::from_xyz(0.2, 0.4, 0.0));
    let fore = node(&mut app, "fore", arm, Transform::from_xyz(0.3, 0.0, 0.0));
    let zero = Transform {
        rotation: Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        ..Transform::from_xyz(0.3, 0.0, 0.0)
    };
    node(&mut app, "prop", fore, zero);
    app.world_mut().entity_mut(root).insert(SceneRig::map([
        (Joint::Hips, "pelvis".to_owned()),
        (Joint::LeftUpperArm, "arm".to_owned()),
        (Joint::LeftLowerArm, "fore".to_owned()),
    ]));
    app.world_mut().trigger(BindSceneRig { entity: root });
    app.update();
    assert!(
        outcomes(&app).contains(&"rig bound 4 repaired [\"prop\"]".to_owned()),
        "{:?}",
        outcomes(&app)
    );
    // Driving it used to compute a NaN rotation for the prop (a debug build panicked).
    for k in 1..=5 {
        inject_at(
            &mut app,
            link,
            k as f64 * 0.02,
            Quat::from_rotation_z(0.1 * k as f32),
        );
        app.update();
    }
    assert!(all_transforms_finite(&mut app));
}

#[test]
fn a_sensor_map_naming_a_bone_or_a_sensor_twice_is_refused_at_calibration() {
    for twice in ["bone", "sensor"] {
        let mut app = common::app(MocapPlugin::new(), 50.0);
        log_outcomes(&mut app);
        app.update();
        let mut actor = MocapActor::ten_sensor_suit(1.75);
        if twice == "bone" {
            actor.map.bindings[1].joint = actor.map.bindings[0].joint;
        } else {
            actor.map.bindings[1].key = actor.map.bindings[0].key;
        }
        let expected = actor.map.validate().unwrap_err();
        assert!(matches!(
            (twice, &expected),
            ("bone", BodyMapError::DuplicateJoint(Joint::Head))
                | ("sensor", BodyMapError::DuplicateSensor(_))
        ));
        let e = app.world_mut().spawn(actor).id();
        app.world_mut().write_message(StartCalibration { actor: e });
        app.update();
        assert_eq!(
            outcomes(&app),
            [format!(
                "calibration failed: {:?}",
                CalibrationFailure::InvalidMap(expected)
            )],
            "a map with a {twice} twice"
        );
        assert!(app.world().get::<CalibrationInProgress>(e).is_none());
    }
}

#[test]
fn a_heading_reset_before_any_reading_fails_and_keeps_the_calibration() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let (e, _, _) = one_sensor_actor(&mut app, true);
    let before = app
        .world()
        .get::<MocapActor>(e)
        .unwrap()
        .calibration
        .clone();
    app.world_mut().write_message(ResetHeading { actor: e });
    app.update();
    let log: Vec<String> = outcomes(&app)
        .into_iter()
        .filter(|o| !o.starts_with("rig bound"))
        .collect();
    assert_eq!(log, ["calibration failed: NoData"]);
    assert_eq!(
        app.world().get::<MocapActor>(e).unwrap().calibration,
        before
    );
}

#[test]
fn a_second_start_in_the_same_frame_is_refused_and_the_first_take_is_written() {
    let dir = temp_dir("two_starts");
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let (e, link, _) = one_sensor_actor(&mut app, true);
    let mut t = 0.0;
    stream(&mut app, link, &mut t, 5);
    app.world_mut()
        .write_message(StartRecording::new(e, dir.join("a.bvh")));
    app.world_mut()
        .write_message(StartRecording::new(e, dir.join("b.bvh")));
    stream(&mut app, link, &mut t, 30);
    app.world_mut().write_message(StopRecording { actor: e });
    update_until(&mut app, 200, |app| {
        outcomes(app)
            .iter()
            .any(|o| o.starts_with("recording finished"))
    });
    let log = outcomes(&app);
    assert!(
        log.contains(&"recording failed: already recording".to_owned()),
        "{log:?}"
    );
    assert!(
        log.iter()
            .any(|o| o.starts_with("recording finished") && o.ends_with("a.bvh")),
        "{log:?}"
    );
    let bvh = mocap_core::bvh::Bvh::parse(std::fs::read(dir.join("a.bvh")).unwrap()).unwrap();
    assert!(bvh.frame_count() > 0);
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|f| f.file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["a.bvh"], "no journal, no b.bvh");
}

#[test]
fn a_stop_in_the_frame_of_its_start_ends_the_take() {
    let dir = temp_dir("start_stop");
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let (e, link, _) = one_sensor_actor(&mut app, true);
    let mut t = 0.0;
    stream(&mut app, link, &mut t, 5);
    app.world_mut()
        .write_message(StartRecording::new(e, dir.join("short.bvh")));
    app.world_mut().write_message(StopRecording { actor: e });
    for _ in 0..200 {
        t += 0.02;
        inject_at(&mut app, link, t, Quat::IDENTITY);
        app.update();
        if app.world().get::<ActiveRecording>(e).is_none()
            && outcomes(&app)
                .iter()
                .any(|o| o.starts_with("recording finished"))
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let log = outcomes(&app);
    let frames = finished_frames(&log);
    assert!(
        frames <= 3,
        "{frames} frames for a take stopped as it started"
    );
}

#[test]
fn an_actor_despawned_while_it_records_has_its_take_written_and_announced() {
    let dir = temp_dir("despawn");
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let finished = app.world_mut().register_system(
        |mut m: MessageReader<RecordingFinished>, mut log: ResMut<Outcomes>| {
            for f in m.read() {
                log.0.push(format!("message: finished {}", f.frames));
            }
        },
    );
    let (e, link, _) = one_sensor_actor(&mut app, true);
    let mut t = 0.0;
    stream(&mut app, link, &mut t, 5);
    app.world_mut()
        .write_message(StartRecording::new(e, dir.join("take.bvh")));
    stream(&mut app, link, &mut t, 60);
    assert!(app.world().get::<ActiveRecording>(e).is_some());
    app.world_mut().despawn(e);
    app.update();
    app.world_mut().run_system(finished).unwrap();
    let log = outcomes(&app);
    let frames = finished_frames(&log);
    assert!(frames > 30, "{log:?}");
    assert!(
        log.contains(&format!("message: finished {frames}")),
        "{log:?}"
    );
    let bvh = mocap_core::bvh::Bvh::parse(std::fs::read(dir.join("take.bvh")).unwrap()).unwrap();
    assert_eq!(bvh.frame_count() as u64, frames);
    assert!(!dir.join("take.bvh.journal").exists());
}

#[test]
fn impossible_sample_times_are_rejected_and_the_sensor_keeps_its_clock() {
    for bad in [f64::NAN, f64::INFINITY, 1.0e6, -1.0e6] {
        let mut app = common::app(MocapPlugin::new(), 50.0);
        let (e, link, key) = one_sensor_actor(&mut app, true);
        for f in 0..300 {
            let t = f as f64 * 0.02;
            inject_at(&mut app, link, t, Quat::IDENTITY);
            inject_at(&mut app, link, t + 0.01, Quat::IDENTITY);
            if f == 10 {
                inject_at(&mut app, link, bad, Quat::IDENTITY);
            }
            app.update();
        }
        let s = app.world().resource::<SensorReadings>().get(key).unwrap();
        assert!((s.rate_hz - 100.0).abs() <= 2.0, "{bad}: {} Hz", s.rate_hz);
        assert_eq!(s.samples, 600, "{bad}");
        assert_eq!(s.rejected, 1, "{bad}");
        let pose_time = app.world().get::<ActorPose>(e).unwrap().time;
        assert!(
            (pose_time - 5.99).abs() < 1e-9,
            "{bad}: pose at {pose_time}"
        );
    }
}

#[test]
fn a_link_back_after_an_outage_costs_one_sample() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    let (e, link, key) = one_sensor_actor(&mut app, true);
    let mut t = 0.0;
    stream(&mut app, link, &mut t, 50);
    t += 5.0;
    stream(&mut app, link, &mut t, 50);
    let s = app.world().resource::<SensorReadings>().get(key).unwrap();
    assert_eq!((s.samples, s.rejected), (99, 1));
    let pose_time = app.world().get::<ActorPose>(e).unwrap().time;
    assert!((pose_time - t).abs() < 1e-9, "{pose_time} for {t}");
}

#[test]
fn a_sparse_stream_and_a_clock_that_restarts_keep_their_sensor() {
    // One sample every 3 s of app time, on a clock that keeps pace with the app's.
    let mut app = common::app(MocapPlugin::new(), 50.0);
    let (_, link, key) = one_sensor_actor(&mut app, true);
    for k in 0..5 {
        inject_at(&mut app, link, 3.0 * k as f64, Quat::IDENTITY);
        for _ in 0..150 {
            app.update();
        }
    }
    let s = app.world().resource::<SensorReadings>().get(key).unwrap();
    assert_eq!((s.samples, s.rejected), (5, 0), "sparse");
    // The same source restarts its clock at 0: the sample that shows it is held, the
    // next (3 s later) confirms it, and the sensor goes on.
    for k in 0..4 {
        inject_at(&mut app, link, 3.0 * k as f64, Quat::IDENTITY);
        for _ in 0..150 {
            app.update();
        }
    }
    let s = app.world().resource::<SensorReadings>().get(key).unwrap();
    assert_eq!((s.samples, s.rejected), (8, 1), "sparse, restarted");
    // A sample a little before the latest (reordered) is dropped, and changes nothing.
    let latest = s.latest.unwrap().time;
    inject_at(&mut app, link, 9.0 - 0.5, Quat::IDENTITY);
    app.update();
    let s = app.world().resource::<SensorReadings>().get(key).unwrap();
    assert_eq!(
        (s.samples, s.rejected, s.latest.unwrap().time),
        (8, 2, latest)
    );

    // A take replayed in a loop (its clock back to 0 every 2 s), and a first stamp from
    // far in the future: the sensor goes on at 100 Hz, its times never run back.
    for first in [None, Some(1.0e6)] {
        let mut app = common::app(MocapPlugin::new(), 50.0);
        let (e, link, key) = one_sensor_actor(&mut app, true);
        if let Some(t) = first {
            inject_at(&mut app, link, t, Quat::IDENTITY);
        }
        let mut last = f64::NEG_INFINITY;
        for f in 0..300 {
            let t = (f % 100) as f64 * 0.02;
            inject_at(&mut app, link, t, Quat::IDENTITY);
            inject_at(&mut app, link, t + 0.01, Quat::IDENTITY);
            app.update();
            let now = app.world().get::<ActorPose>(e).unwrap().time;
            assert!(now >= last, "{first:?}: pose time ran back {last} -> {now}");
            last = now;
        }
        let s = app.world().resource::<SensorReadings>().get(key).unwrap();
        assert!(
            (s.rate_hz - 100.0).abs() <= 2.0,
            "{first:?}: {} Hz",
            s.rate_hz
        );
        // One sample held (and not used) at each of the two restarts, and at the first
        // stamp's jump back.
        let restarts = 2 + u64::from(first.is_some());
        assert_eq!(s.rejected, restarts, "{first:?}");
        assert_eq!(
            s.samples,
            600 + u64::from(first.is_some()) - restarts,
            "{first:?}"
        );
    }
}

#[test]
fn a_playback_speed_or_time_that_is_not_finite_is_recovered_from() {
    let skeleton = MocapActor::default().skeleton;
    let clip = BvhPlayback::load(std::path::Path::new(common::CLIP), &skeleton).unwrap();
    for (speed, time) in [
        (f64::NAN, 0.0),
        (f64::INFINITY, 0.0),
        (1.0, f64::NAN),
        (1.0, f64::NEG_INFINITY),
    ] {
        let mut app = common::app(MocapPlugin::new(), 50.0);
        let (e, _, _) = one_sensor_actor(&mut app, true);
        let mut playback = clip.clone();
        playback.speed = speed;
        playback.time = time;
        app.world_mut().entity_mut(e).insert(playback);
        app.update();
        app.world_mut().get_mut::<BvhPlayback>(e).unwrap().speed = 1.0;
        let at = app.world().get::<BvhPlayback>(e).unwrap().time;
        for _ in 0..10 {
            app.update();
        }
        let later = app.world().get::<BvhPlayback>(e).unwrap().time;
        assert!(
            at.is_finite() && at < 0.1,
            "speed {speed}, time {time}: at {at}"
        );
        assert!(
            (later - at - 0.2).abs() < 1e-6,
            "speed {speed}, time {time}: {at} -> {later}"
        );
        assert!(all_transforms_finite(&mut app));
    }
}

#[test]
fn a_canonical_rig_added_again_is_built_anew() {
    let mut app = common::app(MocapPlugin::new(), 50.0);
    log_outcomes(&mut app);
    let (e, link, _) = one_sensor_actor(&mut app, true);
    app.update();
    let joints = |app: &mut App| {
        let mut q = app.world_mut().query::<(Entity, &MocapJoint)>();
        q.iter(app.world())
            .filter(|(_, j)| j.actor == e)
            .map(|(entity, _)| entity)
            .collect::<Vec<_>>()
    };
    let first = joints(&mut app);
    assert_eq!(first.len(), 22);
    let old_hand = app
        .world()
        .get::<MocapRig>(e)
        .unwrap()
        .bone(Joint::LeftHand)
        .unwrap();
    let sword = app
        .world_mut()
        .spawn((Transform::default(), ChildOf(old_hand)))
        .id();
    app.world_mut().entity_mut(e).insert(CanonicalRig);
    app.update();
    let new_hand = app
        .world()
        .get::<MocapRig>(e)
        .unwrap()
        .bone(Joint::LeftHand)
        .unwrap();
    assert_ne!(new_hand, old_hand);
    assert_eq!(
        app.world().get::<ChildOf>(sword).map(|c| c.parent()),
        Some(new_hand),
        "what the app held in the old hand is in the new one"
    );
    let second = joints(&mut app);
    assert_eq!(second.len(), 22, "old joints left behind");
    assert!(second.iter().all(|j| !first.contains(j)));
    let mut bones: Vec<Entity> = app
        .world()
        .get::<MocapRig>(e)
        .unwrap()
        .bones
        .iter()
        .map(|b| b.entity)
        .collect();
    bones.sort();
    let mut second = second;
    second.sort();
    assert_eq!(bones, second, "the rig drives the new joints");
    // The new rig is driven.
    let turned = ZUP_TO_YUP.inverse() * Quat::from_rotation_y(0.7) * ZUP_TO_YUP;
    inject_at(&mut app, link, 0.02, turned);
    app.update();
    let forearm = app
        .world()
        .get::<MocapRig>(e)
        .unwrap()
        .bone(Joint::LeftLowerArm)
        .unwrap();
    let r = app.world().get::<Transform>(forearm).unwrap().rotation;
    assert!(r.angle_between(Quat::IDENTITY) > 0.5, "{r}");
}

#[test]
fn absurd_statures_and_stale_times_fall_back_to_the_defaults() {
    for h in [100.0, 0.1, f32::NAN, -1.0] {
        let height = MocapActor::ten_sensor_suit(h).skeleton.height();
        assert!((height - 1.75).abs() < 1e-4, "{h} m: {height}");
    }
    let height = MocapActor::ten_sensor_suit(1.6).skeleton.height();
    assert!((height - 1.6).abs() < 1e-4);

    for (stale_after, stale) in [(f64::NAN, true), (-1.0, true), (f64::INFINITY, false)] {
        let mut app = common::app(
            MocapPlugin::new().with_settings(MocapSettings { stale_after }),
            50.0,
        );
        let (_, link, key) = one_sensor_actor(&mut app, true);
        inject_at(&mut app, link, 0.01, Quat::IDENTITY);
        app.update();
        let fresh = app
            .world()
            .resource::<SensorReadings>()
            .get(key)
            .unwrap()
            .stale;
        for _ in 0..30 {
            app.update();
        }
        let later = app
            .world()
            .resource::<SensorReadings>()
            .get(key)
            .unwrap()
            .stale;
        assert_eq!((fresh, later), (false, stale), "stale_after {stale_after}");
    }
}
