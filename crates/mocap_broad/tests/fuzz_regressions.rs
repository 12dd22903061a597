//! `.mat` inputs that crashed or blew up the BROAD trial loader (issue #14, `fuzz/`, see
//! docs/FUZZING.md), kept in `tests/fuzz_regressions/mat/`: each now gives a clear
//! error. The decompression bomb is generated here rather than committed.

use std::path::{Path, PathBuf};

use mocap_broad::mat_limits::MAX_INFLATED_BYTES;
use mocap_broad::{Trial, TrialError};

fn mat_error(path: &Path) -> String {
    match Trial::load(path) {
        Err(TrialError::Mat { reason, .. }) => reason,
        other => panic!("{}: expected a .mat error, got {other:?}", path.display()),
    }
}

#[test]
fn crafted_dimensions_are_refused() {
    let dir: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "fuzz_regressions",
        "mat",
    ]
    .iter()
    .collect();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for path in files {
        let reason = mat_error(&path);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let expected = match name.as_str() {
            // 65536 × 65536 overflowed matfile's i32 product: a panic in debug builds.
            "dims_overflow_i32.mat" => "65536×65536 overflow",
            // 1431655766 × 3 wraps to 2 in i32: matfile accepted two values and the
            // loader reserved and indexed 1.4 billion rows.
            "dims_wrap_to_two_values.mat" => "1431655766×3 overflow",
            "negative_dimension.mat" => "negative dimension -1",
            // Found by the mat_trial fuzzer: a sub-element size near u32::MAX overflowed
            // matfile's round-up to a multiple of 8 (a panic in debug builds).
            "subelement_size_overflows_round_up.mat" => "sub-element at byte",
            // Found by the mat_trial fuzzer in the checker itself: a matrix body shorter
            // than its 16-byte array flags underflowed the sub-element walk.
            "matrix_shorter_than_its_flags.mat" => "no array flags",
            other => panic!("{other}: no expected outcome stated"),
        };
        assert!(reason.contains(expected), "{name}: {reason}");
    }
}

#[test]
fn a_decompression_bomb_is_refused() {
    // One compressed variable that inflates to more than MAX_INFLATED_BYTES of zeros
    // (about a quarter of a megabyte on disk); it used to be inflated whole.
    let mut z = Vec::new();
    let mut enc = libflate::zlib::Encoder::new(&mut z).unwrap();
    let zeros = vec![0u8; 1 << 20];
    for _ in 0..(MAX_INFLATED_BYTES >> 20) + 1 {
        std::io::Write::write_all(&mut enc, &zeros).unwrap();
    }
    enc.finish().into_result().unwrap();
    let mut file = b"MATLAB 5.0 MAT-file, bomb".to_vec();
    file.resize(116, b' ');
    file.extend([0; 8]);
    file.extend([0x00, 0x01]);
    file.extend(b"IM");
    file.extend(15u32.to_le_bytes());
    file.extend((z.len() as u32).to_le_bytes());
    file.extend(&z);
    let dir = std::env::temp_dir().join(format!("mocap_broad_bomb_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bomb.mat");
    std::fs::write(&path, &file).unwrap();
    let reason = mat_error(&path);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(reason.contains("inflate to more than"), "{reason}");
}
