//! Journal, raw-take and header inputs that the issue #14 review or the fuzzers (`fuzz/`,
//! docs/FUZZING.md) found to yield NaN rotations, unbounded work or a crash, kept in
//! `tests/fuzz_regressions/{journal,raw_take,take_header}/`.
//!
//! Every file goes through the fuzz targets' checks (whatever reads is usable: unit
//! rotations, a BVH without NaN, counts backed by the file), and each file's expected
//! outcome is stated below, so a regression shows which input broke.

use std::path::{Path, PathBuf};

use mocap_core::bvh::{self, EulerOrder, WriteOptions};
use mocap_core::sample::Payload;
use mocap_core::skeleton::{Joint, Pose, PoseClip};
use mocap_record::{FormatError, JournalReader, RawEvent, RawReader, Tail};

fn dir(kind: &str) -> PathBuf {
    [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "fuzz_regressions",
        kind,
    ]
    .iter()
    .collect()
}

fn files(kind: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir(kind))
        .unwrap_or_else(|e| panic!("{kind}: {e}"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    out.sort();
    out
}

fn unit(q: mocap_core::glam::Quat) -> bool {
    q.is_finite() && (q.length() - 1.0).abs() < 1e-3
}

/// Reads a journal as `mocap recover` does; checks every frame and the BVH made of them.
fn read_journal(path: &Path) -> Result<(Vec<Pose>, Option<Tail>), FormatError> {
    let mut r = JournalReader::open(path)?;
    let mut poses = Vec::new();
    while let Some(p) = r.next_frame()? {
        for j in Joint::ALL {
            assert!(
                unit(p.rotation(j)),
                "{}: {j} {}",
                path.display(),
                p.rotation(j)
            );
        }
        poses.push(p);
    }
    if let Ok(clip) = PoseClip::new(1.0 / r.layout().fps, poses.clone()) {
        let bvh = bvh::from_pose_clip(&r.layout().skeleton, &clip, EulerOrder::ZXY);
        let text = bvh.to_bvh_string(&WriteOptions::default());
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "{}",
            path.display()
        );
    }
    Ok((poses, r.tail()))
}

/// Reads a raw take to its end or first error; checks every sample.
fn read_raw(path: &Path) -> Result<Vec<RawEvent>, FormatError> {
    let mut r = RawReader::open(path)?;
    let mut events = Vec::new();
    while let Some(e) = r.next_event()? {
        if let RawEvent::Sample(s) = &e {
            if let Payload::Orientation(q) = s.sample.payload {
                assert!(unit(q.normalize()), "{}: {q}", path.display());
            }
            if let Some(q) = s.orientation {
                assert!(unit(q.normalize()), "{}: {q}", path.display());
            }
        }
        events.push(e);
    }
    Ok(events)
}

fn name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}

#[test]
fn journals_never_yield_unusable_rotations() {
    for path in files("journal") {
        let got = read_journal(&path);
        match name(&path).as_str() {
            // Frame 1 has a valid CRC and the quaternion (1e20, 0, 0, 1e20): finite, but
            // its f32 norm overflows, so it normalised to 0 0 0 0 and wrote NaN.
            "huge_quaternion.journal" => {
                let (poses, tail) = got.unwrap();
                assert_eq!(poses.len(), 1);
                assert_eq!(tail, Some(Tail::Damaged { offset: 1 }));
            }
            other => panic!("{other}: no expected outcome stated"),
        }
    }
}

#[test]
fn raw_takes_refuse_unusable_records() {
    for path in files("raw_take") {
        let n = name(&path);
        let got = read_raw(&path);
        // Each file holds one good sample, then the bad record (index 1).
        let err = match got {
            Err(FormatError::BadRecord { index: 1, message }) => message,
            other => panic!("{n}: expected record 1 refused, got {other:?}"),
        };
        let expected = match n.as_str() {
            "huge_orientation.raw" | "huge_fused_raw_imu.raw" => "malformed sample",
            "calibration_count_beyond_record.raw" | "huge_calibration_quaternion.raw" => {
                "malformed calibration"
            }
            "end_claims_1e18_frames.raw" => "claims 1000000000000000000 frames",
            "end_time_far_future.raw" => "malformed end",
            "sample_time_far_future.raw" => "more than 604800 s from take_start",
            other => panic!("{other}: no expected outcome stated"),
        };
        assert!(err.contains(expected), "{n}: {err}");
    }
}

#[test]
fn headers_refuse_values_that_break_the_take() {
    for path in files("take_header") {
        let n = name(&path);
        let err = if n.ends_with(".journal") {
            JournalReader::open(&path).err()
        } else {
            RawReader::open(&path).err()
        };
        let expected = match n.as_str() {
            "fps_1e-320.raw" => "fps must be in [1, 240]",
            "huge_bone.journal" => "not a length within ±100 m",
            "huge_sensor_quaternion.raw" => "finite unit quaternions",
            other => panic!("{other}: no expected outcome stated"),
        };
        match err {
            Some(e @ FormatError::Header { .. }) => {
                assert!(e.to_string().contains(expected), "{n}: {e}")
            }
            other => panic!("{n}: expected a header error, got {other:?}"),
        }
    }
}
