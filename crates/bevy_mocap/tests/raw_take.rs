//! A raw take recorded through the plugin (`StartRecording { raw: Some(..) }`) holds the
//! samples as they arrived, so `mocap_record::resolve` of it gives the take the app
//! recorded live.

mod common;

use bevy_app::App;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::bvh::Bvh;
use mocap_core::frames::angle_between;
use mocap_core::protocol::Protocol;
use mocap_core::sample::Payload;
use mocap_core::sim::{ImuErrors, SuitConfig, SuitMode};
use mocap_core::skeleton::Joint;
use mocap_core::solve::{CalibrationSettings, canonical_poses};
use mocap_record::{RawEvent, RawReader, ResolveOptions, resolve};
use std::time::{Duration, Instant};

const FPS: f64 = 60.0;
const SECONDS: f64 = 4.0;

#[test]
fn a_raw_take_from_the_plugin_holds_the_samples_and_resolves_to_the_live_take() {
    let clip = common::clip();
    let suit = SuitConfig {
        mode: SuitMode::Raw {
            magnetometer: false,
        },
        errors: ImuErrors::default().without_drift(),
        seed: 61,
        looping: true,
        ..SuitConfig::default()
    };
    let rate = suit.rate_hz;
    let sim = SimulatedSuit {
        suit,
        protocol: Protocol::Binary,
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        FPS,
    );
    common::log_recording_outcomes(&mut app);
    app.update();
    let mut actor = MocapActor::thesis(1.75);
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let skeleton = actor.skeleton.clone();
    let mapped: Vec<_> = actor.map.bindings.iter().map(|b| b.key).collect();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let clip_start = app
        .world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .expect("the simulated suit runs")
        .timeline()
        .clip_start();

    let dir = std::env::temp_dir().join(format!("bevy-mocap-raw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (live, raw, resolved) = (
        dir.join("live.bvh"),
        dir.join("live.raw"),
        dir.join("resolved.bvh"),
    );
    for p in [&live, &raw, &resolved] {
        let _ = std::fs::remove_file(p);
    }
    let finished = |app: &App| {
        app.world()
            .resource::<common::RecordingLog>()
            .0
            .iter()
            .any(|l| l.starts_with("finished") || l.starts_with("failed"))
    };
    let (mut started, mut stopped) = (None::<f64>, false);
    for _ in 0..(FPS as usize * 30) {
        app.update();
        let calibrated = app
            .world()
            .get::<MocapActor>(entity)
            .is_some_and(|a| a.calibration.is_some());
        let t = app.world().get::<ActorPose>(entity).unwrap().time;
        if started.is_none() && calibrated && t >= clip_start {
            app.world_mut().write_message(StartRecording {
                actor: entity,
                path: live.clone(),
                fps: 100.0,
                raw: Some(raw.clone()),
                rig_bvh: None,
                overwrite: false,
            });
            started = Some(t);
        }
        if !stopped && started.is_some_and(|s| t >= s + SECONDS) {
            app.world_mut()
                .write_message(StopRecording { actor: entity });
            stopped = true;
        }
        if finished(&app) {
            break;
        }
    }
    // The recorder writes on its own thread: give it (wall-clock) time to finish.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !finished(&app) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
        app.update();
    }
    let log = app.world().resource::<common::RecordingLog>().0.clone();
    assert!(stopped, "the actor was calibrated and recorded: {log:?}");
    assert!(
        log.iter().any(|l| l.starts_with("finished")),
        "the take finished: {log:?}"
    );

    // The raw take holds every mapped sensor's raw IMU samples for the whole take.
    let mut reader = RawReader::open(&raw).expect("the raw take reads");
    let mut per_sensor = vec![0usize; mapped.len()];
    let mut raw_payloads = 0usize;
    while let Some(event) = reader.next_event().expect("every record reads") {
        if let RawEvent::Sample(s) = event {
            if let Some(i) = mapped.iter().position(|&k| k == s.key) {
                per_sensor[i] += 1;
            }
            if matches!(s.sample.payload, Payload::Raw(_)) {
                raw_payloads += 1;
                assert!(
                    s.orientation.is_some_and(|q| q.is_finite()),
                    "a raw sample is stored with the host filter's orientation: {s:?}"
                );
            }
        }
    }
    let expected = (SECONDS * rate) as usize;
    for (key, n) in mapped.iter().zip(&per_sensor) {
        assert!(
            *n >= expected * 9 / 10,
            "{key}: {n} samples in the raw take, expected about {expected}"
        );
    }
    assert_eq!(
        raw_payloads,
        per_sensor.iter().sum::<usize>(),
        "a raw suit's samples are raw IMU payloads"
    );

    // Solving the raw take again gives the take the app wrote live.
    let summary =
        resolve(&raw, &resolved, &ResolveOptions::default()).expect("the raw take resolves");
    let live_bvh = Bvh::parse(std::fs::read(&live).unwrap()).unwrap();
    let resolved_bvh = Bvh::parse(std::fs::read(&resolved).unwrap()).unwrap();
    assert_eq!(summary.frames as usize, resolved_bvh.frame_count());
    let (a, b) = (
        canonical_poses(&live_bvh, &skeleton),
        canonical_poses(&resolved_bvh, &skeleton),
    );
    assert!(
        a.len().abs_diff(b.len()) <= 1 && a.len() as f64 >= SECONDS * 100.0 * 0.95,
        "live {} frames, resolved {}",
        a.len(),
        b.len()
    );
    let mut worst = 0f32;
    for (p, q) in a.iter().zip(&b) {
        for j in Joint::ALL {
            worst = worst.max(angle_between(p.rotation(j), q.rotation(j)).to_degrees());
        }
        assert!(
            (p.root_position - q.root_position).length() < 0.01,
            "root {} vs {}",
            p.root_position,
            q.root_position
        );
    }
    println!(
        "resolved vs live: {} frames, worst joint {worst:.3}°",
        a.len()
    );
    assert!(
        worst < 0.5,
        "resolved take differs from the live one by {worst:.3}°"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
