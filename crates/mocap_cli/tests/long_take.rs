//! A long take as a user runs it: `mocap record --simulate CLIP --loop --duration 240`
//! with the suit's default heading drift (fused sensors, 1–2 °/min each), scored by the
//! truth report's per-minute figures, with the heading correction on (the default) and
//! off. Minutes of drift are seconds of machine time (`--fast`).

use std::path::PathBuf;
use std::process::Command;

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_long_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Per-minute (limb mean, heading-aligned limb mean, the whole body's heading error) of
/// a looping take, degrees.
fn per_minute(correction: &str) -> Vec<(f64, f64, f64)> {
    per_minute_with(correction, &[])
}

fn per_minute_with(correction: &str, extra: &[&str]) -> Vec<(f64, f64, f64)> {
    let dir = temp_dir(&format!("{correction}{}", extra.join("")));
    let out = Command::new(MOCAP)
        .current_dir(&dir)
        .args([
            "record",
            "--simulate",
            CLIP,
            "--fast",
            "--loop",
            "--duration",
            "240",
            "--out",
            "take.bvh",
            "--truth-report",
            "report.json",
            "--heading-correction",
            correction,
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["looping"], true);
    let minutes = report["per_minute"].as_array().unwrap();
    assert_eq!(minutes.len(), 4);
    minutes
        .iter()
        .map(|m| {
            (
                m["limb_mean_deg"].as_f64().unwrap(),
                m["limb_aligned_mean_deg"].as_f64().unwrap(),
                m["heading_offset_deg"].as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_body_keeps_drifting_sensors_together_over_minutes() {
    let off = per_minute("off");
    let on = per_minute("body");
    eprintln!("off {off:?}\non  {on:?}");
    // Without correction the limbs drift apart steadily (measured 0.6° → 2.8°).
    assert!(off[3].0 > 2.0 && off[3].0 > 3.0 * off[0].0, "{off:?}");
    // With it, the first minute loses nothing (within 0.1°; the fit only starts after
    // 30 s), the fourth stays within 2° and 1.5× the first (measured 0.65° → 0.79°), and
    // well below no correction, in the room and relative to the body.
    assert!(on[0].0 < off[0].0 + 0.1, "{on:?} vs {off:?}");
    assert!(on[3].0 < 2.0, "{on:?}");
    assert!(on[3].0 < 1.5 * on[0].0, "{on:?}");
    assert!(on[3].0 < 0.5 * off[3].0, "{on:?} vs {off:?}");
    assert!(on[3].1 < 0.5 * off[3].1, "{on:?} vs {off:?}");
}

#[test]
fn raw_sensors_stay_together_too() {
    // Raw gyro + accelerometer fused on the host (default bias ±1 °/s per axis, random
    // walk): the heading common to the whole body drifts unseen (no magnetometer), so
    // the body-relative (heading-aligned) error is what the correction can hold.
    let raw = ["--mode", "raw", "--protocol", "binary"];
    let off = per_minute_with("off", &raw);
    let on = per_minute_with("body", &raw);
    eprintln!("raw off {off:?}\nraw on  {on:?}");
    // Measured (aligned): off 1.3° → 4.2°, on 1.2° → 1.2°.
    assert!(on[3].1 < 2.0, "{on:?}");
    assert!(on[3].1 < 1.5 * on[0].1, "{on:?}");
    assert!(on[3].1 < 0.6 * off[3].1, "{on:?} vs {off:?}");
}

#[test]
fn nine_axis_sensors_keep_the_body_facing_where_it_faces() {
    // The same raw suit with a magnetometer on every sensor (`--mode raw9`, the
    // simulated field undisturbed): the host filter takes its heading from the field,
    // so the body's heading in the room holds too, which no 6-axis suit can do. Raw
    // 6-axis on this seed, measured: the body turns 5.1° by the fourth minute, limbs
    // 3.0° in the room.
    let raw9 = ["--mode", "raw9", "--protocol", "binary"];
    let on = per_minute_with("body", &raw9);
    eprintln!("raw9 on {on:?}");
    // Measured: limbs 1.13° → 1.24° in the room, the body's heading −1.0° in the fourth
    // minute.
    assert!(on[3].0 < 2.0, "{on:?}");
    assert!(on[3].0 < 1.5 * on[0].0, "{on:?}");
    assert!(on.iter().all(|m| m.2.abs() < 2.0), "{on:?}");
}
