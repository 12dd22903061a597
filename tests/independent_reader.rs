//! Checks a BVH with an independent reader: `tests/read_bvh.py`, which parses it with the
//! `bvh` package from PyPI. Included by the Rust tests of several crates with
//! `#[path = "../../../tests/independent_reader.rs"] mod independent_reader;`.
//!
//! The including crate's build script sets `cfg(has_python_bvh)` when Python 3 has the
//! package, or under `CI=true` (see tests/tool_probe.rs). Without it [`check`] does nothing
//! and the crate's test `the_independent_bvh_reader_reads_our_takes` is marked ignored, so
//! `cargo test` shows that the check did not run. With it, an unavailable reader fails.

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

fn unavailable(why: &str) -> ! {
    panic!("the independent BVH reader is unavailable: {why} (python3 -m pip install bvh==0.3)");
}

/// Reads `bvh` with the independent reader. Panics if it is unavailable or rejects the file.
pub fn read(bvh: &Path) -> Found {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/read_bvh.py");
    let out = match Command::new("python3").arg(&script).arg(bvh).output() {
        Ok(o) => o,
        Err(e) => unavailable(&format!("cannot run python3: {e}")),
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(3) => unavailable(stderr.trim()),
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
    Found {
        joints: value("joints") as usize,
        frames: value("frames") as usize,
        rows: value("rows") as usize,
        channels: value("channels") as usize,
        frame_time: value("frame_time"),
    }
}

/// Checks joint, frame and channel counts against what our strict reader found; does
/// nothing where the build script found no reader (see the module docs).
pub fn check(bvh: &Path, ours: &mocap_core::bvh::Bvh) {
    if cfg!(not(has_python_bvh)) {
        return;
    }
    let found = read(bvh);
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
