//! Checks a BVH with an independent reader: `tests/read_bvh.py`, which parses it with the
//! `bvh` package from PyPI. Included by the Rust tests of several crates with
//! `#[path = "../../../tests/independent_reader.rs"] mod independent_reader;`.
//!
//! Without Python 3 or the package the check is skipped with a message, except under
//! `CI=true`, where it fails (CI installs the package, see .ci/run).

use std::path::Path;
use std::process::Command;

/// What the independent reader found.
#[derive(Debug, PartialEq)]
pub struct Found {
    /// Joints (ROOT and JOINT entries).
    pub joints: usize,
    /// The `Frames:` count.
    pub frames: usize,
    /// Motion lines actually present.
    pub rows: usize,
    /// Channels per frame.
    pub channels: usize,
    /// `Frame Time:` as the reader parsed it.
    pub frame_time: f64,
}

fn skip_or_fail(why: &str) -> Option<Found> {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("independent BVH reader unavailable under CI=true: {why}");
    }
    eprintln!("SKIPPED independent BVH reader check: {why}");
    None
}

/// Reads `bvh` with the independent reader; `None` if it is not available (outside CI).
/// Panics if the reader rejects the file.
pub fn read(bvh: &Path) -> Option<Found> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/read_bvh.py");
    let out = match Command::new("python3").arg(&script).arg(bvh).output() {
        Ok(o) => o,
        Err(e) => return skip_or_fail(&format!("cannot run python3: {e}")),
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(3) => return skip_or_fail(stderr.trim()),
        _ => panic!(
            "the independent reader rejected {}: {stderr}",
            bvh.display()
        ),
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let value = |key: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(' ')?.trim().parse().ok())
            .unwrap_or_else(|| panic!("no `{key}` in the reader's output: {text}"))
    };
    Some(Found {
        joints: value("joints") as usize,
        frames: value("frames") as usize,
        rows: value("rows") as usize,
        channels: value("channels") as usize,
        frame_time: value("frame_time"),
    })
}

/// Checks joint, frame and channel counts against what our strict reader found.
pub fn check(bvh: &Path, ours: &mocap_core::bvh::Bvh) {
    let Some(found) = read(bvh) else { return };
    assert_eq!(found.joints, ours.joints().len(), "joint count");
    assert_eq!(found.frames, ours.frame_count(), "frame count");
    assert_eq!(found.rows, ours.frame_count(), "motion lines");
    assert_eq!(found.channels, ours.channel_count(), "channels per frame");
    assert!(
        (found.frame_time - ours.frame_time()).abs() < 1e-12,
        "frame time {} vs {}",
        found.frame_time,
        ours.frame_time()
    );
}
