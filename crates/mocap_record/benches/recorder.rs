//! What recording costs the application: pushing every reading of 10 sensors at 240 Hz
//! and one `end_frame` per application frame at 90 frames per second (240/90 readings
//! per sensor per frame), against the same loop without recording, both in this run.
//!
//! One measured iteration is a 100-second take (9000 application frames) on a fresh
//! recorder; only the application's side of each frame is timed. Between frames (untimed)
//! the bench waits for the writer to take the batch, as a real 11 ms frame gives it time
//! to, so the queue stays as short as in an application. Afterwards the bench prints µs
//! per frame and the added cost; target: ≤ 5 µs per frame on average.

use criterion::Criterion;
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::skeleton::{SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, Calibration, CalibrationMethod, SensorCalibration, SensorKey};
use mocap_record::{Recorder, RecorderSettings};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

const APP_FPS: u64 = 90;
const SENSOR_HZ: u64 = 240;
const FRAMES: u64 = 9000;

struct Setup {
    keys: Vec<SensorKey>,
    skeleton: Skeleton,
    calibration: Calibration,
    dir: PathBuf,
}

fn setup() -> Setup {
    let map = BodyMap::from_preset(SensorPreset::Thesis10);
    let calibration = Calibration {
        method: CalibrationMethod::TwoPose,
        sensors: map
            .bindings
            .iter()
            .map(|b| SensorCalibration {
                key: b.key,
                joint: b.joint,
                world_from_sensor_world: ZUP_TO_YUP,
                sensor_to_bone: Quat::IDENTITY,
            })
            .collect(),
    };
    let dir = std::env::temp_dir().join(format!("mocap_record_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    Setup {
        keys: map.bindings.iter().map(|b| b.key).collect(),
        skeleton: Skeleton::humanoid(1.75).expect("skeleton"),
        calibration,
        dir,
    }
}

/// The application's per-frame work on its input: the latest orientation of every sensor.
#[inline(always)]
fn reading(sensor: usize, t: f64) -> Quat {
    Quat::from_rotation_y((t * 0.7) as f32 + sensor as f32)
}

/// Runs one take of `FRAMES` application frames; returns the time spent in the
/// application's side of the frames.
fn take(s: &Setup, record: bool) -> Duration {
    let mut recorder = record.then(|| {
        let mut settings = RecorderSettings::new(s.dir.join("bench.bvh"), s.skeleton.clone(), 0.0);
        settings.fps = SENSOR_HZ as f64;
        settings.calibration = Some(s.calibration.clone());
        let mut r = Recorder::start(settings).expect("recorder");
        r.wait_started().expect("writer started");
        r
    });
    let mut latest = [Quat::IDENTITY; 10];
    let mut ticks = 0u64;
    let mut pushed = 0u64;
    let mut busy = Duration::ZERO;
    for frame in 0..FRAMES {
        let start = Instant::now();
        let due = (frame + 1) * SENSOR_HZ / APP_FPS;
        while ticks < due {
            let t = ticks as f64 / SENSOR_HZ as f64;
            for (i, key) in s.keys.iter().enumerate() {
                let q = reading(i, t);
                latest[i] = q;
                if let Some(r) = &mut recorder {
                    r.push(*key, t, q);
                    pushed += 1;
                }
            }
            ticks += 1;
        }
        if let Some(r) = &mut recorder {
            r.end_frame();
        }
        black_box(&latest);
        busy += start.elapsed();
        if let Some(r) = &recorder {
            while r.progress().readings < pushed {
                std::thread::yield_now();
            }
        }
    }
    if let Some(r) = recorder {
        let summary = r.finish().expect("take finishes");
        assert_eq!(summary.dropped_readings, 0);
        assert!(summary.frames >= FRAMES * SENSOR_HZ / APP_FPS - SENSOR_HZ);
    }
    busy
}

fn main() {
    let s = setup();
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(5));
    let mut group = c.benchmark_group("take_of_9000_app_frames");
    for (name, record) in [("baseline", false), ("recording", true)] {
        group.bench_function(name, |b| {
            b.iter_custom(|iters| (0..iters).map(|_| take(&s, record)).sum())
        });
    }
    group.finish();
    c.final_summary();

    let per_frame = |record: bool| {
        let rounds = 5;
        let total: Duration = (0..rounds).map(|_| take(&s, record)).sum();
        total.as_secs_f64() * 1e6 / (rounds as f64 * FRAMES as f64)
    };
    let base = per_frame(false);
    let rec = per_frame(true);
    let added = rec - base;
    println!(
        "\ncaller-side cost per app frame ({APP_FPS} fps, 10 sensors at {SENSOR_HZ} Hz, {:.2} readings per frame):",
        10.0 * SENSOR_HZ as f64 / APP_FPS as f64
    );
    println!("  baseline  {base:8.3} µs/frame");
    println!("  recording {rec:8.3} µs/frame");
    println!(
        "  added     {added:8.3} µs/frame (target <= 5 µs: {})",
        if added <= 5.0 { "met" } else { "NOT met" }
    );
    let _ = std::fs::remove_dir_all(&s.dir);
}
