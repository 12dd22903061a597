//! `mocap eval-broad` end to end on one real BROAD trial (trimmed, in `tests/data/broad/`).

use std::path::PathBuf;
use std::process::Command;

#[test]
fn json_has_the_documented_shape_and_sane_numbers() {
    let trial = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/broad/24_disturbed_tapping_A.mat");
    let dir = std::env::temp_dir().join(format!("mocap-eval-broad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(&trial, dir.join("24_disturbed_tapping_A.mat")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args([
            "eval-broad",
            dir.to_str().unwrap(),
            "--filter",
            "vqf",
            "--json",
        ])
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mean = &v["filters"]["vqf"];
    for mode in ["6d", "9d"] {
        for metric in ["total", "heading", "inclination"] {
            assert!(
                mean[mode][metric].is_f64(),
                "missing filters.vqf.{mode}.{metric}"
            );
        }
    }
    let incl = mean["6d"]["inclination"].as_f64().unwrap();
    assert!(incl > 0.0 && incl < 1.5, "6D inclination {incl}°");
    assert!(mean["9d"]["total"].as_f64().unwrap() < 5.0);
    // One trial: its breakdown equals the mean.
    assert_eq!(v["trials"]["24_disturbed_tapping_A"]["vqf"], *mean);
}

#[test]
fn unknown_filter_and_empty_dir_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("mocap-eval-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_mocap"))
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(&["eval-broad", dir.to_str().unwrap(), "--filter", "ekf"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown filter `ekf`"));
    let out = run(&["eval-broad", dir.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).ok();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no .mat files"));
}
