//! Soak: ten sensors at 200 Hz for one simulated hour through the plugin (the simulated
//! suit's bytes through the same stream decoder the serial link threads run, calibration,
//! the solver, the rig) and the recorder, on manual time as fast as the machine goes.
//! Checks what a long session needs: resident memory flat after warm-up (≤ 1 MB growth
//! from minute 5 to the end of the take, once the recorder has written it; the peak in between is printed with how far the recorder's
//! writer was behind, since its queue is the one buffer allowed to grow, up to
//! `queue_capacity`), no sample missed or rejected by the plugin and at most 0.5 % held
//! back by the plausibility gates, no reading dropped by the recorder, and a take with
//! exactly one frame per 1/100 s.
//!
//! A script, not a test (it takes minutes): `cargo run -p bevy_mocap --example soak`
//! prints the figures and exits with an error if a check fails. The figures are in
//! docs/RECORDING.md ("Soak").

#[path = "../tests/common/mod.rs"]
mod common;

use bevy_ecs::prelude::*;
use bevy_mocap::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::sim::SuitConfig;
use mocap_core::solve::CalibrationSettings;
use std::time::{Duration, Instant};

#[derive(Resource, Default)]
struct Outcome(Vec<String>);

/// Resident set size of this process, bytes (Linux).
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .expect("VmRSS line");
    kb * 1024
}

fn main() {
    const HOUR: f64 = 3600.0;
    const APP_FPS: f64 = 60.0;
    let clip = common::clip();
    let sim = SimulatedSuit {
        suit: SuitConfig {
            rate_hz: 200.0,
            seed: 7,
            looping: true,
            ..SuitConfig::default()
        },
        ..SimulatedSuit::new(clip)
    };
    let mut app = common::app(
        MocapPlugin::new().with_source(MocapSource::Simulated(sim)),
        APP_FPS,
    );
    app.init_resource::<Outcome>();
    app.add_observer(|e: On<RecordingFinished>, mut o: ResMut<Outcome>| {
        o.0.push(format!("finished {}", e.frames))
    });
    app.add_observer(|e: On<RecordingFailed>, mut o: ResMut<Outcome>| {
        o.0.push(format!("failed {}", e.error))
    });
    app.update();
    let mut actor = MocapActor::ten_sensor_suit(1.75);
    actor.calibration_settings = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let map = actor.map.clone();
    let entity = app.world_mut().spawn((actor, Transform::default())).id();
    app.update();
    app.world_mut()
        .write_message(StartCalibration { actor: entity });
    let dir = std::env::temp_dir().join(format!("bevy-mocap-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("hour.bvh");
    let clip_start = app
        .world()
        .resource::<MocapLinks>()
        .simulated_suit()
        .unwrap()
        .timeline()
        .clip_start();

    let wall = Instant::now();
    let (mut started_at, mut stopped) = (None::<f64>, false);
    let mut rss_at_5_min = None;
    let mut rss_max_after = 0u64;
    let mut next_report = 0.0;
    let (mut next_sample, mut peak_lag) = (300.0, 0i64);
    loop {
        app.update();
        let t = app.world().get::<ActorPose>(entity).unwrap().time;
        if started_at.is_none() && t >= clip_start {
            assert!(
                app.world()
                    .get::<MocapActor>(entity)
                    .unwrap()
                    .calibration
                    .is_some(),
                "calibrated during the prelude"
            );
            app.world_mut().write_message(StartRecording {
                actor: entity,
                path: path.clone(),
                fps: 100.0,
                raw: None,
                rig_bvh: None,
                overwrite: false,
            });
            started_at = Some(t);
        }
        if rss_at_5_min.is_none() && t >= 300.0 {
            rss_at_5_min = Some(rss_bytes());
        }
        if rss_at_5_min.is_some() && t >= next_sample {
            next_sample += 1.0;
            let rss = rss_bytes();
            if rss > rss_max_after {
                rss_max_after = rss;
                // How far the recorder's writer is behind: frames due minus frames made.
                peak_lag = app
                    .world()
                    .get::<bevy_mocap::recording::ActiveRecording>(entity)
                    .map_or(0, |r| {
                        ((t - r.take_start()) * 100.0) as i64 - r.frames() as i64
                    });
            }
        }
        if t >= next_report {
            eprintln!(
                "soak: {t:.0} s of suit time, {:.0} s of wall time, RSS {:.1} MB",
                wall.elapsed().as_secs_f64(),
                rss_bytes() as f64 / 1e6
            );
            next_report += 300.0;
        }
        assert!(
            wall.elapsed() < Duration::from_secs(3 * 3600),
            "the soak stalled at {t:.1} s of suit time"
        );
        if !stopped && started_at.is_some_and(|s| t >= s + HOUR) {
            app.world_mut()
                .write_message(StopRecording { actor: entity });
            stopped = true;
        }
        if stopped {
            break;
        }
    }
    let deadline = Instant::now() + Duration::from_secs(120);
    while app.world().resource::<Outcome>().0.is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
        app.update();
    }
    // Measured once the writer has caught up (its queue is the buffer that may grow).
    let rss_end = rss_bytes();
    let outcome = app.world().resource::<Outcome>().0.clone();
    let readings = app.world().resource::<SensorReadings>();
    let mut samples = 0;
    for b in &map.bindings {
        let s = readings.get(b.key).expect("every sensor was heard");
        assert_eq!(s.rejected, 0, "{:?} rejected samples", b.key);
        assert_eq!(s.missed, 0, "{:?} missed samples", b.key);
        samples += s.samples;
    }
    let suit_seconds = app.world().get::<ActorPose>(entity).unwrap().time;
    let rss_5 = rss_at_5_min.unwrap();
    let growth = rss_end.saturating_sub(rss_5);
    println!(
        "soak: {suit_seconds:.0} s of suit time in {:.0} s of wall time; {samples} samples \
         ({:.1} per sensor per second); RSS at 5 min {:.1} MB, at the end {:.1} MB \
         (growth {:.0} kB), peak {:.1} MB with the writer {peak_lag} frames behind; \
         recorder: {outcome:?}",
        wall.elapsed().as_secs_f64(),
        samples as f64 / map.bindings.len() as f64 / suit_seconds,
        rss_5 as f64 / 1e6,
        rss_end as f64 / 1e6,
        growth as f64 / 1e3,
        rss_max_after as f64 / 1e6,
    );
    // The plausibility gates drop a few genuine samples at the clip's hardest jerks (about
    // 0.15 % at 200 Hz, see docs/PROTOCOL.md); anything beyond that is lost data.
    assert!(
        samples as f64 >= 0.995 * 200.0 * suit_seconds * map.bindings.len() as f64,
        "{samples} samples"
    );
    assert!(growth <= 1 << 20, "resident memory grew {growth} bytes");
    assert_eq!(outcome.len(), 1, "{outcome:?}");
    let frames: u64 = outcome[0]
        .strip_prefix("finished ")
        .unwrap_or_else(|| panic!("{outcome:?}"))
        .parse()
        .unwrap();
    // The file (about 200 MB) is checked by streaming it: the header's frame count and the
    // number of motion lines match, and the last line is whole.
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let (mut header_frames, mut motion_lines, mut in_motion) = (None, 0u64, false);
    for line in std::io::BufRead::lines(file) {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("Frames:") {
            header_frames = Some(n.trim().parse::<u64>().unwrap());
        } else if line.starts_with("Frame Time:") {
            in_motion = true;
        } else if in_motion && !line.trim().is_empty() {
            motion_lines += 1;
        }
    }
    assert_eq!(header_frames, Some(frames));
    assert_eq!(motion_lines, frames);
    // One hour at 100 fps, give or take the app frame in which the stop arrived.
    assert!(
        (359_995..=360_005).contains(&frames),
        "{frames} frames for an hour at 100 fps"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
