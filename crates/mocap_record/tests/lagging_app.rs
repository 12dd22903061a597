//! A take does not depend on when the application hands readings over: batches of one
//! app frame at 90 Hz, or stalls of up to 400 ms with readings out of step between
//! sensors, give the same BVH, whose frames match the motion at their exact times.
//! A calibration given during the take applies from its time on.

mod common;

use mocap_core::bvh::Bvh;
use mocap_core::frames::{ZUP_TO_YUP, angle_between};
use mocap_core::glam::{DQuat, Quat};
use mocap_core::skeleton::{Joint, SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, Calibration};
use mocap_record::{Recorder, RecorderSettings};
use std::path::PathBuf;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_lagging_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn calibration(heading: f32) -> Calibration {
    common::thesis_calibration(heading)
}

/// Segment orientation of sensor `i` at time `t`: a different smooth motion per sensor.
fn segment(i: usize, t: f64) -> Quat {
    let a = (t * (1.0 + 0.2 * i as f64)) as f32;
    Quat::from_rotation_x(0.8 * a.sin()) * Quat::from_rotation_z(0.5 * (1.3 * a).cos())
}

/// Records 4 s of 10 sensors at 100 Hz (each sensor's clock offset by `i` ms) into a
/// 240 fps take; `batch(k)` says how many 10 ms sensor ticks the app frame `k` carries.
fn take(name: &str, batch: impl Fn(usize) -> usize, reset_at: Option<f64>) -> Bvh {
    let out = dir(name).join("take.bvh");
    let mut s = RecorderSettings::new(&out, Skeleton::humanoid(1.75).unwrap(), 0.5);
    s.fps = 240.0;
    s.frame_limit = Some(600);
    s.calibration = Some(calibration(0.0));
    let mut r = Recorder::start(s).unwrap();
    let keys: Vec<_> = calibration(0.0).sensors.iter().map(|c| c.key).collect();
    let w = ZUP_TO_YUP.inverse();
    let (mut tick, mut frame) = (0usize, 0usize);
    while tick < 420 {
        for _ in 0..batch(frame) {
            for (i, key) in keys.iter().enumerate() {
                let t = tick as f64 * 0.01 + i as f64 * 0.001;
                r.push(*key, t, w * segment(i, t));
            }
            tick += 1;
            if let Some(at) = reset_at
                && (tick as f64 - 1.0) * 0.01 < at
                && tick as f64 * 0.01 >= at
            {
                r.set_calibration(calibration(1.0), at);
            }
        }
        r.end_frame();
        frame += 1;
    }
    let summary = r.finish().unwrap();
    assert_eq!(summary.frames, 600);
    let bvh = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    std::fs::remove_dir_all(out.parent().unwrap()).unwrap();
    bvh
}

#[test]
fn stalls_and_batching_do_not_change_the_take() {
    let smooth = take("smooth", |_| 1, None);
    let lagging = take("lagging", |k| [1, 0, 0, 40, 3, 0, 7, 1, 25][k % 9], None);
    for k in 0..smooth.frame_count() {
        assert_eq!(smooth.frame(k), lagging.frame(k), "frame {k}");
    }
    // Every frame is the motion at its exact time (slerp between 100 Hz readings).
    let head = smooth.joint_index("Head").unwrap();
    let arm = smooth.joint_index("LeftLowerArm").unwrap();
    let map = BodyMap::from_preset(SensorPreset::Thesis10);
    let sensor_of = |j: Joint| map.bindings.iter().position(|b| b.joint == j).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..smooth.frame_count() {
        let t = 0.5 + k as f64 / 240.0;
        let w = smooth.world_transforms(k);
        for (idx, joint) in [(head, Joint::Head), (arm, Joint::LeftLowerArm)] {
            let want: DQuat = segment(sensor_of(joint), t).as_dquat();
            worst = worst.max(want.angle_between(w[idx].rotation).to_degrees());
        }
    }
    println!("worst frame error vs the exact motion: {worst:.4}°");
    assert!(worst < 0.05, "{worst}°");
}

#[test]
fn a_calibration_given_during_the_take_applies_from_its_time() {
    let plain = take("plain", |_| 2, None);
    let reset = take("reset", |_| 2, Some(2.0));
    let chest = plain.joint_index("Chest").unwrap();
    for k in 0..plain.frame_count() {
        let t = 0.5 + k as f64 / 240.0;
        let a = plain.world_transforms(k)[chest].rotation.as_quat();
        let b = reset.world_transforms(k)[chest].rotation.as_quat();
        let turned = angle_between(Quat::from_rotation_y(1.0) * a, b);
        if t < 2.0 {
            assert!(angle_between(a, b) < 1e-4, "frame {k} at {t}");
        } else {
            assert!(turned < 1e-3, "frame {k} at {t}: {turned}");
        }
    }
}
