//! The simulated suit sent as SlimeVR trackers (one emulated tracker per sensor, as
//! `mocap simulate --slimevr` sends it, `mocap_ingest::slimevr::emulator`) over UDP into
//! `MocapSource::slimevr` on an ephemeral port: the plugin's segment accuracy must be the
//! bound `plugin_accuracy.rs` holds the serial-link path to (2° per segment, 3° relative),
//! and `StartCalibration` calls each tracker into the poses once (a vibrate packet).
//!
//! SlimeVR carries no device time: samples are stamped when they arrive, so the test runs
//! at the suit's real pace (each 1/60 s frame sends the suit's samples up to that time,
//! then waits until the server has received every one of them before the app updates).
//! What is compared is therefore exact whatever the machine's load: the solve of frame N
//! against the truth at the time of the last sample sent before it.

mod common;

use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::sample::{Payload, SensorId};
use mocap_core::sim::{ImuErrors, Suit, SuitConfig, load_clip};
use mocap_core::solve::{AccuracyReport, BodyMap, CalibrationSettings, SensorKey};
use mocap_ingest::slimevr::emulator::{EmulatedTracker, simulated_mac};
use std::net::{Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};

const FPS: f64 = 60.0;

/// Samples the server has taken in, over every sensor.
fn received(app: &bevy_app::App) -> u64 {
    app.world()
        .resource::<MocapLinks>()
        .slimevr_stats()
        .map_or(0, |s| {
            s.trackers
                .iter()
                .flat_map(|t| &t.sensors)
                .map(|x| x.samples)
                .sum()
        })
}

#[test]
fn simulated_suit_as_slimevr_trackers_reaches_serial_accuracy() {
    let bytes = std::fs::read(common::CLIP).expect("the clip is in the repo");
    let config = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 30.0,
        seed: 21,
        looping: false,
        ..SuitConfig::default()
    };
    let (skeleton, clip) = load_clip(&bytes, config.body_height).unwrap();
    let mut suit = Suit::new(config, skeleton, clip).unwrap();
    let macs: Vec<_> = (0..suit.sensors().len()).map(simulated_mac).collect();

    // Tracker i (sensor i of the suit) is link i: listed in the source, in order.
    let source = MocapSource::SlimeVr(SlimeVrSource {
        port: 0,
        trackers: macs.clone(),
    });
    let mut app = common::app(MocapPlugin::new().with_source(source), FPS);
    app.update();
    let port = app
        .world()
        .resource::<MocapLinks>()
        .slimevr_addr()
        .expect("the server listens")
        .port();
    let server = SocketAddr::from((Ipv4Addr::LOCALHOST, port));

    // The thesis map, each sensor's key replaced by its tracker's: (link i, IMU 0).
    let mut actor = MocapActor::ten_sensor_suit(1.75);
    let mut map = BodyMap::default();
    for b in &actor.map.bindings {
        let i = suit
            .sensors()
            .iter()
            .position(|s| s.link == usize::from(b.key.link) && s.id == b.key.id)
            .expect("every mapped sensor is on the suit");
        let mut b = b.clone();
        b.key = SensorKey {
            link: i as u16,
            id: SensorId(0),
        };
        map.bindings.push(b);
    }
    actor.map = map.clone();
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        second_pose: true,
        ..CalibrationSettings::default()
    };
    let rig_skeleton = actor.skeleton.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    let mut commands = app.world_mut().commands();
    let rig = spawn_canonical_rig(&mut commands, entity, &rig_skeleton);
    commands.entity(entity).insert(rig);

    let mut trackers: Vec<EmulatedTracker> = macs
        .iter()
        .map(|&m| EmulatedTracker::new(m, &[0], server).unwrap())
        .collect();
    let connect_by = Instant::now() + Duration::from_secs(20);
    while !trackers.iter().all(EmulatedTracker::is_connected) {
        assert!(Instant::now() < connect_by, "trackers did not connect");
        for t in &mut trackers {
            t.poll(Instant::now()).unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });

    let (clip_start, end) = (suit.timeline().clip_start(), suit.timeline().duration());
    let mut report = AccuracyReport::new();
    let mut samples = Vec::new();
    let mut sent = received(&app);
    let mut last_sample_time = None;
    let start = Instant::now();
    let mut frame = 0u64;
    while !suit.finished() && suit.time() < end - 0.05 {
        frame += 1;
        let frame_time = frame as f64 / FPS;
        // Real pace: the calibration's countdown and stillness are on the arrival clock.
        let due = start + Duration::from_secs_f64(frame_time);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        for t in &mut trackers {
            t.poll(Instant::now()).unwrap();
        }
        while suit.time() <= frame_time && !suit.finished() {
            let t = suit.time();
            samples.clear();
            suit.step(&mut samples);
            for s in &samples {
                if let Payload::Orientation(q) = s.sample.payload {
                    trackers[s.sensor]
                        .send_rotations(&[(0, [q.x, q.y, q.z, q.w])])
                        .unwrap();
                    sent += 1;
                    last_sample_time = Some(t);
                }
            }
        }
        // Everything sent is in before the frame (localhost UDP does not lose datagrams
        // at this rate; the deadline only keeps a broken run from hanging).
        let deadline = Instant::now() + Duration::from_secs(5);
        while received(&app) < sent && Instant::now() < deadline {
            std::thread::sleep(Duration::from_micros(300));
        }
        app.update();
        let Some(t) = last_sample_time else { continue };
        if t < clip_start {
            continue;
        }
        let pose = app.world().get::<ActorPose>(entity).unwrap();
        let solved = pose
            .solved
            .as_ref()
            .expect("calibrated by the time the clip plays");
        let (_, truth) = suit.truth_at(t);
        report.add(&map, |j| truth.rotation(j), &solved.world);
    }
    assert_eq!(report.segment_rmse().len(), 10, "every mapped segment");
    let stats = app
        .world()
        .resource::<MocapLinks>()
        .slimevr_stats()
        .unwrap();
    assert_eq!(stats.trackers.len(), macs.len());
    // The readings know the sensors by the documented keys and none went stale.
    let readings = app.world().resource::<SensorReadings>();
    for (i, mac) in macs.iter().enumerate() {
        let key = SensorKey {
            link: i as u16,
            id: SensorId(0),
        };
        let state = readings.get(key).expect("every tracker reported");
        assert_eq!(state.link_name, format!("slimevr/{mac}"));
        assert!(!state.stale, "{key}");
    }
    // `StartCalibration` called every tracker into the poses once: one vibrate packet
    // each (`mocap simulate --slimevr` takes it as the call; this test drives its suit
    // itself).
    assert!(
        trackers.iter().all(|t| t.vibrations() == 1),
        "{:?}",
        trackers
            .iter()
            .map(EmulatedTracker::vibrations)
            .collect::<Vec<_>>()
    );
    assert!(stats.trackers.iter().all(|t| t.calibration_calls == 1));
    report
        .print_and_check(
            "plugin via SlimeVR: fused, ±30° mountings, two-pose",
            2.0,
            3.0,
        )
        .unwrap();
}
