//! Round trip: CMU clip → simulated suit (default noise, ±30° mountings, no drift) → wire
//! → decoder → calibration from the prelude → recorder → BVH → read back by our strict
//! reader and an independent one. Per mapped joint, the segment orientation in the BVH
//! against the canonical retargeted clip at the take's frame times: RMSE ≤ 3°. Frame
//! count and frame time exact. Run with `--nocapture` for the tables.

#[path = "../../../tests/independent_reader.rs"]
mod independent_reader;

use mocap_core::bvh::{Bvh, EulerOrder};
use mocap_core::fusion::FilterKind;
use mocap_core::fusion::smoothing::SmoothingSettings;
use mocap_core::glam::DQuat;
use mocap_core::protocol::{Protocol, StreamDecoder};
use mocap_core::sim::{ImuErrors, LinkFaults, Suit, SuitConfig, SuitMode, SuitStream, load_clip};
use mocap_core::skeleton::{Joint, PoseClip, Skeleton};
use mocap_core::solve::{BodyMap, CalibrationSettings, SensorKey};
use mocap_record::{
    CalibrationChoice, RecordError, RecorderSettings, ResolveOptions, SessionEvent, TakeSession,
    TakeStart, resolve,
};
use std::path::{Path, PathBuf};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_round_trip_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Take {
    skeleton: Skeleton,
    clip: PoseClip,
    map: BodyMap,
    bvh: PathBuf,
    raw: PathBuf,
    frames: u64,
}

/// Runs the simulated suit through the headless session and records at `fps`.
fn record(dir: &Path, fps: f64, protocol: Protocol, mode: SuitMode) -> Take {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let raw_mode = mode != SuitMode::Fused;
    let config = SuitConfig {
        mode,
        rate_hz: if raw_mode { 200.0 } else { 100.0 },
        // Raw sensors: gyro scale error off, as in mocap_core's solve_accuracy (a 6-axis
        // filter cannot see the heading error it builds up).
        errors: if raw_mode {
            ImuErrors {
                gyro_scale_error: 0.0,
                ..ImuErrors::default()
            }
        } else {
            ImuErrors::default().without_drift()
        },
        mounting_error_deg: 30.0,
        seed: 21,
        ..SuitConfig::default()
    };
    let (skeleton, clip) = load_clip(&bytes, config.body_height).unwrap();
    let preset = config.preset;
    let suit = Suit::new(config, skeleton.clone(), clip.clone()).unwrap();
    let clip_start = suit.timeline().clip_start();
    let clip_end = suit.timeline().duration();
    let frames = (clip.duration() * fps + 1e-6).floor() as u64 + 1;
    let mut stream = SuitStream::new(suit, protocol, 2, LinkFaults::default()).unwrap();
    let mut decoders: Vec<StreamDecoder> = (0..stream.link_count())
        .map(|_| StreamDecoder::new(protocol))
        .collect();
    let map = BodyMap::from_preset(preset);
    let bvh = dir.join("take.bvh");
    let raw = dir.join("take.raw");
    let mut settings = RecorderSettings::new(&bvh, skeleton.clone(), 0.0);
    settings.fps = fps;
    settings.raw = Some(raw.clone());
    settings.frame_limit = Some(frames);
    let calibration = CalibrationSettings {
        countdown: 1.9,
        ..CalibrationSettings::default()
    };
    let mut session = TakeSession::new(
        map.clone(),
        calibration,
        FilterKind::Vqf,
        settings,
        TakeStart::At(clip_start),
        0.0,
    );
    let mut links = Vec::new();
    let mut calibrated = false;
    while stream.suit().time() < clip_end + 0.5 {
        links.iter_mut().for_each(Vec::clear);
        let t = stream.suit().time();
        stream.tick(&mut links);
        for (link, bytes) in links.iter().enumerate() {
            decoders[link].feed(bytes, |r| {
                let s = r.expect("clean link");
                let key = SensorKey {
                    link: link as u16,
                    id: s.sensor,
                };
                session.push(key, t, &s);
            });
        }
        match session.update(t).unwrap() {
            Some(SessionEvent::Calibrated { take_start, .. }) => {
                assert!(t < clip_start, "calibrated at {t}, after the clip started");
                assert_eq!(take_start, clip_start);
                calibrated = true;
            }
            Some(SessionEvent::CalibrationFailed { error, .. }) => panic!("calibration: {error}"),
            Some(e @ SessionEvent::GyroClipped { .. }) => panic!("the clip is within range: {e:?}"),
            None => {}
        }
        session.end_frame();
    }
    assert!(calibrated);
    let summary = session.into_recorder().unwrap().wait().unwrap();
    assert_eq!(summary.frames, frames);
    assert_eq!(summary.dropped_readings, 0);
    Take {
        skeleton,
        clip,
        map,
        bvh,
        raw,
        frames,
    }
}

/// Per mapped joint: RMSE (degrees) of the BVH's segment orientation against the clip.
fn segment_rmse(take: &Take, bvh: &Bvh) -> Vec<(Joint, f64)> {
    let fps = bvh.fps();
    let mut out = Vec::new();
    let truth: Vec<_> = (0..bvh.frame_count())
        .map(|k| {
            take.skeleton
                .forward_kinematics(&take.clip.sample(k as f64 / fps))
        })
        .collect();
    let worlds: Vec<_> = (0..bvh.frame_count())
        .map(|k| bvh.world_transforms(k))
        .collect();
    for b in &take.map.bindings {
        let i = bvh.joint_index(b.joint.name()).expect("joint in the BVH");
        let mut sq = 0.0;
        for (t, w) in truth.iter().zip(&worlds) {
            let want: DQuat = t.rotation(b.joint).unwrap().as_dquat();
            let e = want.angle_between(w[i].rotation).to_degrees();
            sq += e * e;
        }
        out.push((b.joint, (sq / truth.len() as f64).sqrt()));
    }
    out
}

fn check_take(label: &str, take: &Take, path: &Path, fps: f64) {
    let bvh = Bvh::parse(std::fs::read(path).unwrap()).unwrap();
    assert_eq!(
        bvh.frame_count() as u64,
        take.frames,
        "{label}: frame count"
    );
    assert_eq!(bvh.frame_time(), 1.0 / fps, "{label}: frame time");
    assert_eq!(bvh.joints().len(), take.skeleton.bones().len());
    independent_reader::check(path, &bvh);
    println!(
        "{label}: segment orientation RMSE vs the clip (deg), {} frames",
        bvh.frame_count()
    );
    let rmse = segment_rmse(take, &bvh);
    for (j, e) in &rmse {
        println!("  {:<16} {e:6.2}", j.name());
    }
    assert_eq!(rmse.len(), 10);
    for (j, e) in rmse {
        assert!(e <= 3.0, "{label}: {j} RMSE {e:.2}° > 3°");
    }
}

fn max_difference_deg(a: &Path, b: &Path) -> f64 {
    let a = Bvh::parse(std::fs::read(a).unwrap()).unwrap();
    let b = Bvh::parse(std::fs::read(b).unwrap()).unwrap();
    assert_eq!(a.frame_count(), b.frame_count());
    let mut worst: f64 = 0.0;
    for k in 0..a.frame_count() {
        for j in 0..a.joints().len() {
            let e = a
                .local_rotation(k, j)
                .angle_between(b.local_rotation(k, j))
                .to_degrees();
            worst = worst.max(e);
        }
    }
    worst
}

/// Resolving `take` with `options` is refused as a setting that would change nothing,
/// with `says` in the message, and writes nothing.
fn refused(take: &Take, options: &ResolveOptions, says: &str) {
    let out = take.raw.with_file_name("refused.bvh");
    let err = resolve(&take.raw, &out, options).unwrap_err();
    assert!(matches!(err, RecordError::Settings(_)), "{err}");
    assert!(err.to_string().contains(says), "{err}");
    assert!(!out.exists());
}

#[test]
fn raw_imu_take_resolves_with_the_same_or_another_filter() {
    let dir = temp_dir("raw");
    let take = record(
        &dir,
        100.0,
        Protocol::Binary,
        SuitMode::Raw {
            magnetometer: false,
        },
    );
    check_take("raw 200 Hz + VQF, 100 fps", &take, &take.bvh, 100.0);
    // The same filter re-run from the raw take's first sample reproduces the take.
    let vqf = dir.join("vqf.bvh");
    let options = ResolveOptions {
        filter: Some(FilterKind::Vqf),
        ..ResolveOptions::default()
    };
    resolve(&take.raw, &vqf, &options).unwrap();
    let same = max_difference_deg(&take.bvh, &vqf);
    assert!(same < 1e-3, "{same}°");
    // Smoothing is for fused orientations: for raw samples it would change nothing.
    let options = ResolveOptions {
        smoothing: Some(SmoothingSettings::OFF),
        ..ResolveOptions::default()
    };
    refused(
        &take,
        &options,
        "fused orientations, and this take has none",
    );
    // Another filter (recalibrated, since its heading differs) changes the result and
    // still makes a complete take; Madgwick has no gyro-bias estimation, so it is worse.
    let madgwick = dir.join("madgwick.bvh");
    let options = ResolveOptions {
        filter: Some(FilterKind::Madgwick),
        calibration: CalibrationChoice::Recalibrate(CalibrationSettings {
            countdown: 1.9,
            ..CalibrationSettings::default()
        }),
        ..ResolveOptions::default()
    };
    resolve(&take.raw, &madgwick, &options).unwrap();
    let other = max_difference_deg(&take.bvh, &madgwick);
    println!("re-solved with madgwick: differs from the VQF take by up to {other:.2}°");
    assert!(other > 1e-3);
    let bvh = Bvh::parse(std::fs::read(&madgwick).unwrap()).unwrap();
    independent_reader::check(&madgwick, &bvh);
    let rmse = segment_rmse(&take, &bvh);
    for (j, e) in &rmse {
        println!("  madgwick {:<16} {e:6.2}", j.name());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recorded_take_matches_the_clip_at_the_default_rate() {
    let dir = temp_dir("100");
    let take = record(&dir, 100.0, Protocol::Text, SuitMode::Fused);
    check_take("100 fps, text wire", &take, &take.bvh, 100.0);
    // The journal is gone after a normal stop; no temporary file is left.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // A host filter for a take of fused sensors would change nothing.
    let options = ResolveOptions {
        filter: Some(FilterKind::Madgwick),
        ..ResolveOptions::default()
    };
    refused(&take, &options, "raw IMU samples, and this take has none");

    // Re-solving the raw take with the recorded calibration reproduces the take.
    let again = dir.join("again.bvh");
    let r = resolve(&take.raw, &again, &ResolveOptions::default()).unwrap();
    assert_eq!(r.frames, take.frames);
    assert!(r.complete);
    let a = Bvh::parse(std::fs::read(&take.bvh).unwrap()).unwrap();
    let b = Bvh::parse(std::fs::read(&again).unwrap()).unwrap();
    for k in 0..a.frame_count() {
        for j in 0..a.joints().len() {
            let e = a
                .local_rotation(k, j)
                .angle_between(b.local_rotation(k, j))
                .to_degrees();
            assert!(e < 1e-3, "frame {k} joint {j}: {e}°");
        }
    }
    // Smoothing the fused readings again with the live settings reproduces it too; with
    // smoothing off the take is solved from the readings as they came (it differs, by
    // about the readings' noise, and stays accurate).
    let resmoothed = dir.join("resmoothed.bvh");
    let options = ResolveOptions {
        smoothing: Some(SmoothingSettings::default()),
        ..ResolveOptions::default()
    };
    resolve(&take.raw, &resmoothed, &options).unwrap();
    assert!(max_difference_deg(&take.bvh, &resmoothed) < 1e-3);
    let unsmoothed = dir.join("unsmoothed.bvh");
    let options = ResolveOptions {
        smoothing: Some(SmoothingSettings::OFF),
        ..ResolveOptions::default()
    };
    resolve(&take.raw, &unsmoothed, &options).unwrap();
    let d = max_difference_deg(&take.bvh, &unsmoothed);
    println!("smoothing off against the live (adaptive) take: up to {d:.2}° apart");
    assert!(d > 0.1, "{d}°");
    check_take("re-solved unsmoothed", &take, &unsmoothed, 100.0);
    std::fs::remove_file(&resmoothed).unwrap();
    std::fs::remove_file(&unsmoothed).unwrap();

    // Calibrating again from the poses in the raw stream also gives an accurate take,
    // and a different frame rate keeps the span.
    let recal = dir.join("recal.bvh");
    let options = ResolveOptions {
        fps: Some(60.0),
        order: Some(EulerOrder::XYZ),
        calibration: CalibrationChoice::Recalibrate(CalibrationSettings {
            countdown: 1.9,
            ..CalibrationSettings::default()
        }),
        ..ResolveOptions::default()
    };
    let r = resolve(&take.raw, &recal, &options).unwrap();
    let expect = (take.clip.duration() * 60.0 + 1e-6).floor() as u64 + 1;
    assert_eq!(r.frames, expect);
    let t60 = Take {
        frames: expect,
        ..take
    };
    check_take("re-solved at 60 fps, recalibrated, XYZ", &t60, &recal, 60.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn recorded_take_matches_the_clip_at_240_fps_from_100_hz_sensors() {
    let dir = temp_dir("240");
    let take = record(&dir, 240.0, Protocol::Binary, SuitMode::Fused);
    check_take("240 fps from 100 Hz, binary wire", &take, &take.bvh, 240.0);
    std::fs::remove_dir_all(&dir).unwrap();
}
