//! The recorder under storage failures: a full disk mid-take (a tiny tmpfs, when this
//! process may mount one) and unwritable paths. Recording must stop with a clear error
//! value and keep every frame it reported safe.

#[path = "../../../tests/independent_reader.rs"]
mod independent_reader;

use mocap_core::bvh::Bvh;
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::skeleton::{SensorPreset, Skeleton};
use mocap_core::solve::{BodyMap, Calibration, CalibrationMethod, SensorCalibration};
use mocap_record::{RecordError, Recorder, RecorderEvent, RecorderSettings, recover};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_failures_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn calibration() -> Calibration {
    Calibration {
        method: CalibrationMethod::TwoPose,
        sensors: BodyMap::from_preset(SensorPreset::Thesis10)
            .bindings
            .iter()
            .map(|b| SensorCalibration {
                key: b.key,
                joint: b.joint,
                world_from_sensor_world: ZUP_TO_YUP,
                sensor_to_bone: Quat::IDENTITY,
            })
            .collect(),
    }
}

fn settings(bvh: &Path) -> RecorderSettings {
    let mut s = RecorderSettings::new(bvh, Skeleton::humanoid(1.75).unwrap(), 0.0);
    s.calibration = Some(calibration());
    s.fps = 240.0;
    s
}

/// Pushes 10 sensors at 240 Hz, one batch per 1/90 s of sensor time, until the recorder
/// stops by itself or `seconds` of sensor time have passed.
fn feed(recorder: &mut Recorder, seconds: f64) -> Option<RecorderEvent> {
    let keys: Vec<_> = calibration().sensors.iter().map(|s| s.key).collect();
    let mut tick = 0u64;
    let deadline = Instant::now() + Duration::from_secs(60);
    while (tick as f64) / 240.0 < seconds && Instant::now() < deadline {
        for _ in 0..3 {
            let t = tick as f64 / 240.0;
            for (i, k) in keys.iter().enumerate() {
                recorder.push(*k, t, Quat::from_rotation_x((t + i as f64) as f32));
            }
            tick += 1;
        }
        recorder.end_frame();
        while let Some(e) = recorder.poll_event() {
            if matches!(e, RecorderEvent::Failed(_) | RecorderEvent::Finished(_)) {
                return Some(e);
            }
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    None
}

/// A tmpfs mounted for the test, unmounted when dropped.
struct Mount(PathBuf);

impl Mount {
    fn tiny(at: &Path, size: &str) -> Option<Mount> {
        std::fs::create_dir_all(at).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then(|| Mount(at.to_owned()))
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_stops_the_take_with_an_error_and_keeps_every_safe_frame() {
    let dir = temp_dir("full");
    let mnt = dir.join("tiny");
    let Some(mount) = Mount::tiny(&mnt, "160k") else {
        eprintln!(
            "SKIPPED: cannot mount a tmpfs here (needs root); the file-size-limit test of `mocap record` covers write errors"
        );
        return;
    };
    let mut recorder = Recorder::start(settings(&mnt.join("take.bvh"))).unwrap();
    recorder.wait_started().unwrap();
    let event = feed(&mut recorder, 60.0).expect("the disk fills up");
    let RecorderEvent::Failed(err) = event else {
        panic!("expected a failure, got {event:?}");
    };
    let message = err.to_string();
    println!("{message}");
    let RecordError::Write {
        frames_safe,
        journal,
        error,
        ..
    } = err
    else {
        panic!("expected a write error: {message}");
    };
    assert_eq!(error.raw_os_error(), Some(28), "ENOSPC: {error}");
    assert!(message.contains("No space left on device"), "{message}");
    assert!(message.contains("mocap recover"), "{message}");
    assert!(frames_safe > 100, "{frames_safe}");
    assert!(recorder.progress().stopped);
    // Pushing after the failure is harmless.
    feed(&mut recorder, 0.1);
    drop(recorder);

    let out = dir.join("recovered.bvh");
    let r = recover(&journal, &out).unwrap();
    assert!(r.frames >= frames_safe, "{} < {frames_safe}", r.frames);
    let bvh = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(bvh.frame_count() as u64, r.frames);
    independent_reader::check(&out, &bvh);
    println!(
        "disk full after {frames_safe} safe frames; {} recovered",
        r.frames
    );
    drop(mount);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unwritable_paths_fail_before_the_take_with_the_path_named() {
    let dir = temp_dir("unwritable");
    let file = dir.join("a_file");
    std::fs::write(&file, b"x").unwrap();
    let mut r = Recorder::start(settings(&file.join("take.bvh"))).unwrap();
    let err = r.wait_started().unwrap_err();
    assert!(matches!(err, RecordError::Create { .. }), "{err}");
    assert!(err.to_string().contains("a_file"), "{err}");
    // The recorder stays usable as a value: pushes go nowhere, stop returns the error.
    feed(&mut r, 0.05);
    assert!(r.finish().is_err());

    let mut s = settings(&dir.join("ok.bvh"));
    s.raw = Some(file.join("take.raw"));
    let mut r = Recorder::start(s).unwrap();
    let err = r.wait_started().unwrap_err();
    assert!(err.to_string().contains("take.raw"), "{err}");
    drop(r);
    // Nothing was recorded, so no journal is left to look like an unfinished take.
    assert!(!dir.join("ok.bvh").exists());
    assert!(!dir.join("ok.bvh.journal").exists());

    for bad in [0.0, -1.0, 241.0, f64::NAN] {
        let mut s = settings(&dir.join("x.bvh"));
        s.fps = bad;
        assert!(matches!(Recorder::start(s), Err(RecordError::Settings(_))));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
