//! `mocap record --simulate CLIP --truth-report REPORT` as a user runs it: the report is
//! written as JSON with the documented fields (read back here and by Python's own JSON
//! parser), an existing report is kept unless `--force`, and the option without
//! `--simulate` is a usage error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_truth_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A simulated take of the bundled clip in `dir` (`take.bvh`, `seconds` long) with a truth
/// report in `report`.
fn record_to(dir: &Path, seconds: &str, report: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        seconds,
        "--out",
        "take.bvh",
        "--truth-report",
        report,
    ];
    args.extend_from_slice(extra);
    Command::new(MOCAP)
        .current_dir(dir)
        .args(&args)
        .output()
        .unwrap()
}

/// A one-second take with its report in `report.json`.
fn record(dir: &Path, extra: &[&str]) -> Output {
    record_to(dir, "1", "report.json", extra)
}

/// The report `record` wrote to `report.json` in `dir`.
fn read_report(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap()
}

/// The names of the report's scored segments, in its order.
fn segment_names(v: &serde_json::Value) -> Vec<&str> {
    v["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect()
}

/// `mocap record` on a serial link with `option`, which needs `--simulate`: a usage error
/// saying `message`, and nothing written.
fn refused_without_simulate(name: &str, option: &[&str], message: &str) {
    let dir = temp_dir(name);
    let o = Command::new(MOCAP)
        .current_dir(&dir)
        .args(["record", "--port", "/dev/null", "--out", "take.bvh"])
        .args(option)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains(message), "{}", text(&o));
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

#[test]
fn the_report_is_written_with_every_documented_field() {
    let dir = temp_dir("fields");
    let o = record(&dir, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("truth report over 100 frames"),
        "{}",
        text(&o)
    );
    assert!(
        text(&o).contains("wrote the truth report report.json"),
        "{}",
        text(&o)
    );
    let v = read_report(&dir);
    assert_eq!(v["frames"], 100);
    assert_eq!(number(&v, "fps"), 100.0);
    assert_eq!(v["clip"], CLIP);
    assert_eq!(v["preset"], "thesis10");
    assert_eq!(v["sensors"], "fused");
    assert_eq!(v["root_motion"], "contact");
    assert_eq!(v["smoothing"], "adaptive");
    assert_eq!(v["acceleration_tilt"], "body");
    assert_eq!(v["looping"], true);
    for key in [
        "floor_mean_m",
        "hips_height_mean_m",
        "horizontal_rms_m",
        "truth_path_m",
        "take_path_m",
        "alignment_heading_deg",
        "truth_contact_fraction",
        "truth_floor_shift_m",
        "segment_mean_deg",
        "segment_p95_deg",
        "lag_ms",
        "lag_segment_mean_deg",
    ] {
        assert!(number(&v, key).is_finite(), "{key}");
    }
    // A second of this clip: the truth walks less than a metre, errors stay small.
    assert!(number(&v, "floor_mean_m") < 0.2, "{v}");
    assert!((0.0..1.0).contains(&number(&v, "truth_path_m")));
    assert!(v["horizontal_fraction"].is_null() || v["horizontal_fraction"].is_f64());
    let mean = number(&v, "segment_mean_deg");
    assert!(mean > 0.0 && mean < 5.0, "{mean}");
    assert!(number(&v, "segment_p95_deg") >= mean);
    // The thesis ten sensors plus the torso and neck chords.
    let names = segment_names(&v);
    assert_eq!(names.len(), 12, "{names:?}");
    assert!(names.contains(&"left_lower_leg") && names.ends_with(&["torso", "neck"]));
    assert_eq!(v["feet"].as_array().unwrap().len(), 2);
    let minutes = v["per_minute"].as_array().unwrap();
    assert_eq!(minutes.len(), 1);
    assert_eq!(minutes[0]["frames"], 100);
    assert!(number(&minutes[0], "limb_mean_deg") < 5.0);
    // The take itself was written as usual.
    assert!(dir.join("take.bvh").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn with_the_hips_pinned_the_report_shows_the_missing_root_motion() {
    let dir = temp_dir("pinned");
    let o = record_to(&dir, "3", "report.json", &["--root-motion", "off"]);
    assert!(o.status.success(), "{}", text(&o));
    let v = read_report(&dir);
    assert_eq!(v["root_motion"], "off");
    // The take stands still while the clip walks: the horizontal error is most of what
    // the truth travels, and the take has no path at all.
    assert!(number(&v, "take_path_m") < 1e-6, "{v}");
    let path = number(&v, "truth_path_m");
    assert!(path > 0.5, "{path}");
    assert!(number(&v, "horizontal_rms_m") > 0.2 * path, "{v}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The root's height in every frame of a BVH take (its first channel triple is the
/// root position), read straight from the text.
fn root_heights(bvh: &str) -> Vec<f64> {
    let motion = bvh.split("MOTION").nth(1).expect("a MOTION section");
    motion
        .lines()
        .skip(3)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn raw_sensors_jump_off_the_floor_fused_ones_cannot() {
    let dir = temp_dir("jump");
    let jump = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/synthetic/vertical_jump.bvh"
    );
    let mut rises = Vec::new();
    for (mode, extra) in [
        ("fused", &[][..]),
        ("raw", &["--mode", "raw", "--protocol", "binary"][..]),
    ] {
        let out = format!("{mode}.bvh");
        let report = format!("{mode}.json");
        let mut args = vec![
            "record",
            "--simulate",
            jump,
            "--fast",
            "--out",
            &out,
            "--truth-report",
            &report,
        ];
        args.extend_from_slice(extra);
        let o = Command::new(MOCAP)
            .current_dir(&dir)
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        let heights = root_heights(&std::fs::read_to_string(dir.join(&out)).unwrap());
        let rise = heights.iter().cloned().fold(f64::MIN, f64::max) - heights[0];
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(&report)).unwrap()).unwrap();
        rises.push((
            rise,
            number(&v, "hips_height_mean_m"),
            number(&v, "floor_mean_m"),
        ));
    }
    let [
        (fused_rise, fused_hips, fused_floor),
        (raw_rise, raw_hips, raw_floor),
    ] = rises[..]
    else {
        unreachable!()
    };
    // The clip's hips rise 0.3 m above where they stand (0.3 m jump from a stand on the
    // balls of the feet): the accelerometers carry the raw take most of the way up, the
    // fused take keeps its lowest point on the floor.
    assert!(raw_rise > 0.2, "raw take rises {raw_rise} m");
    assert!(fused_rise < 0.05, "fused take rises {fused_rise} m");
    assert!(
        raw_hips < 0.8 * fused_hips,
        "hips error raw {raw_hips} fused {fused_hips}"
    );
    assert!(
        raw_floor < 0.5 * fused_floor,
        "floor error raw {raw_floor} fused {fused_floor}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_existing_report_is_kept_unless_force() {
    let dir = temp_dir("existing");
    std::fs::write(dir.join("report.json"), b"an earlier report").unwrap();
    let o = record(&dir, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("the truth report `report.json` already exists"),
        "{}",
        text(&o)
    );
    // Refused before anything started: no take either.
    assert!(!dir.join("take.bvh").exists());
    assert_eq!(
        std::fs::read(dir.join("report.json")).unwrap(),
        b"an earlier report"
    );
    let o = record(&dir, &["--force"]);
    assert!(o.status.success(), "{}", text(&o));
    let v = read_report(&dir);
    assert_eq!(v["frames"], 100);
    // The report and the take cannot be one file.
    let o = record_to(&dir, "1", "./take.bvh", &["--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("same file"), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_full_suit_scores_its_seventeen_segments() {
    // `--preset full17`: the suit wears a pelvis, shoulder, hand and foot sensor too, and the
    // report scores each of them.
    let dir = temp_dir("full17");
    let o = record(&dir, &["--preset", "full17"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("17 sensors"), "{}", text(&o));
    let v = read_report(&dir);
    assert_eq!(v["preset"], "full17");
    let names = segment_names(&v);
    assert_eq!(names.len(), 19, "{names:?}");
    for name in [
        "hips",
        "left_foot",
        "right_hand",
        "left_shoulder",
        "torso",
        "neck",
    ] {
        assert!(names.contains(&name), "{name} in {names:?}");
    }
    let mean = number(&v, "segment_mean_deg");
    assert!(mean > 0.0 && mean < 5.0, "{mean}");
    // Not a preset: a usage error naming the choices, nothing written.
    let bad = temp_dir("bad_preset");
    let o = record(&bad, &["--preset", "full18"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("full17"), "{}", text(&o));
    assert!(std::fs::read_dir(&bad).unwrap().next().is_none());
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&bad).unwrap();
}

#[test]
fn a_gyro_that_reaches_its_range_is_reported_by_name() {
    // 1.97 s into the clip its right wrist turns 7761 °/s (a glitch of the CMU data):
    // the full suit's right-hand sensor clips at ±2000 °/s and the take says so, once
    // for that burst, and so does `mocap resolve` fusing the raw take again; the other
    // sensors, and the thesis suit (no hand sensor), never clip.
    let dir = temp_dir("clipped");
    let raw = ["--mode", "raw", "--protocol", "binary"];
    let o = record_to(
        &dir,
        "3",
        "full.json",
        &[&["--preset", "full17", "--raw", "take.raw"][..], &raw].concat(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let warnings: Vec<String> = text(&o)
        .lines()
        .filter(|l| l.contains("warning:"))
        .map(str::to_owned)
        .collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("right_hand (")
            && warnings[0].contains("the gyro reached its ±2000 °/s range at 10.9")
            && warnings[0].contains("its orientation is off for a few seconds"),
        "{}",
        warnings[0]
    );
    // The filter levels the hand again at once and the heading correction finds its
    // heading from the forearm: 12° off on average over the take, 4° in heading (32° and
    // 30° before either).
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("full.json")).unwrap()).unwrap();
    let hand = report["segments"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "right_hand")
        .unwrap();
    let heading = hand["heading_deg"].as_f64().unwrap();
    assert!(heading.abs() < 15.0, "right hand heading {heading}°");
    let direction = hand["mean_deg"].as_f64().unwrap();
    assert!(direction < 20.0, "right hand {direction}°");
    // Fusing the raw take again tells it too.
    let o = Command::new(MOCAP)
        .current_dir(&dir)
        .args([
            "resolve",
            "take.raw",
            "--out",
            "again.bvh",
            "--filter",
            "vqf",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let warnings: Vec<&str> = std::str::from_utf8(&o.stderr)
        .unwrap()
        .lines()
        .filter(|l| l.contains("warning:"))
        .collect();
    assert_eq!(warnings.len(), 1, "{}", text(&o));
    assert!(
        warnings[0].contains("RightHand (") && warnings[0].contains("its range 1 time(s)"),
        "{}",
        warnings[0]
    );
    let o = record_to(&dir, "3", "thesis.json", &[&["--force"][..], &raw].concat());
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("warning:"), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn smoothing_steadies_the_fused_readings_and_can_be_turned_off() {
    // The fused suit's 0.3° of white noise per reading: smoothed (the default), the
    // segments are nearer the clip and planted feet slide less than with `--smoothing off`.
    let on = temp_dir("smoothing_on");
    let off = temp_dir("smoothing_off");
    assert!(record_to(&on, "8", "report.json", &[]).status.success());
    let o = record_to(&off, "8", "report.json", &["--smoothing", "off"]);
    assert!(o.status.success(), "{}", text(&o));
    let (a, b) = (read_report(&on), read_report(&off));
    assert_eq!(b["smoothing"], "off");
    let (seg_on, seg_off) = (
        number(&a, "segment_mean_deg"),
        number(&b, "segment_mean_deg"),
    );
    let (skate_on, skate_off) = (number(&a, "foot_skate_mps"), number(&b, "foot_skate_mps"));
    println!(
        "8 s of the CMU clip: segments {seg_on:.3}° smoothed, {seg_off:.3}° off; foot skate {skate_on:.3} against {skate_off:.3} m/s"
    );
    assert!(seg_on < seg_off, "{seg_on} against {seg_off}");
    assert!(
        skate_on < 0.85 * skate_off,
        "{skate_on} against {skate_off}"
    );
    // Without delaying them: the take is as close to the clip's present as without
    // smoothing (measured 0.4 and 0.1 ms behind it; the search reaches ±100 ms and more).
    let (lag_on, lag_off) = (number(&a, "lag_ms"), number(&b, "lag_ms"));
    println!("lag {lag_on:.2} ms smoothed, {lag_off:.2} ms off");
    assert!(
        lag_on.abs() < 2.0 && lag_off.abs() < 2.0,
        "{lag_on} and {lag_off} ms"
    );
    // Not a mode: a usage error naming the choices, nothing written.
    let bad = temp_dir("bad_smoothing");
    let o = record(&bad, &["--smoothing", "heavy"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("adaptive"), "{}", text(&o));
    assert!(std::fs::read_dir(&bad).unwrap().next().is_none());
    for d in [on, off, bad] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn raw_sensors_lose_the_tilt_the_bodys_acceleration_gives_their_filter() {
    // The synthetic walk with raw sensors: the host filter takes the body's own
    // acceleration for part of gravity; with `--acceleration-tilt body` (the default) the
    // recorder turns each reading back by the tilt that gives, from the solved body's
    // motion, and every segment is nearer the clip than with `off`.
    let walk = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/synthetic/walk.bvh"
    );
    let run = |dir: &Path, extra: &[&str]| {
        let mut args = vec![
            "record",
            "--simulate",
            walk,
            "--fast",
            "--mode",
            "raw",
            "--protocol",
            "binary",
            "--out",
            "take.bvh",
            "--truth-report",
            "report.json",
        ];
        args.extend_from_slice(extra);
        let o = Command::new(MOCAP)
            .current_dir(dir)
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        read_report(dir)
    };
    let on = temp_dir("tilt_on");
    let off = temp_dir("tilt_off");
    let (a, b) = (run(&on, &[]), run(&off, &["--acceleration-tilt", "off"]));
    assert_eq!(a["acceleration_tilt"], "body");
    assert_eq!(b["acceleration_tilt"], "off");
    let (seg_on, seg_off) = (
        number(&a, "segment_mean_deg"),
        number(&b, "segment_mean_deg"),
    );
    let (p95_on, p95_off) = (number(&a, "segment_p95_deg"), number(&b, "segment_p95_deg"));
    println!(
        "raw walk: segments {seg_on:.3}° (p95 {p95_on:.2}°) with the tilt taken out, \
         {seg_off:.3}° (p95 {p95_off:.2}°) without"
    );
    // Measured (seeds 1-3): 0.70° against 1.21°, p95 1.57° against 2.69°.
    assert!(seg_on < 0.75 * seg_off, "{seg_on} against {seg_off}");
    assert!(p95_on < 0.8 * p95_off, "{p95_on} against {p95_off}");
    // Not a mode: a usage error naming the choices, nothing written.
    let bad = temp_dir("bad_tilt");
    let o = record(&bad, &["--acceleration-tilt", "on"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("body"), "{}", text(&o));
    assert!(std::fs::read_dir(&bad).unwrap().next().is_none());
    for d in [on, off, bad] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// A BVH's motion values, frame by frame.
fn motion(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| l.trim() != "MOTION").skip(3);
    std::iter::from_fn(|| lines.next())
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_raw_take_resolves_to_the_recorded_take_whatever_filter_fused_it() {
    // `mocap resolve` of a raw take with its recorded orientations solves it as it was
    // recorded: with the VQF (the default) the acceleration tilt is taken out again; with
    // another filter, which it does not model, it is left out again (the raw take says
    // which filter fused it live).
    let walk = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/synthetic/walk.bvh"
    );
    let dir = temp_dir("resolve_filters");
    for filter in ["vqf", "madgwick"] {
        let (take, raw, again) = (
            format!("{filter}.bvh"),
            format!("{filter}.raw"),
            format!("{filter}-again.bvh"),
        );
        let args = [
            "record",
            "--simulate",
            walk,
            "--fast",
            "--duration",
            "4",
            "--mode",
            "raw",
            "--protocol",
            "binary",
            "--filter",
            filter,
            "--out",
            &take,
            "--raw",
            &raw,
        ];
        let o = Command::new(MOCAP)
            .current_dir(&dir)
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        let o = Command::new(MOCAP)
            .current_dir(&dir)
            .args(["resolve", &raw, "--out", &again])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        // The same motion, to the last printed digit (the raw take keeps orientations
        // as f32, the live solve had them as they came).
        let (a, b) = (motion(&dir.join(&take)), motion(&dir.join(&again)));
        assert_eq!(a.len(), b.len());
        let worst = a
            .iter()
            .zip(&b)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(x, y)| (x - y).abs()))
            .fold(0.0f64, f64::max);
        assert!(
            worst < 1e-4,
            "{filter}: resolved {worst} from the recorded take"
        );
        let header = std::fs::read(dir.join(&raw)).unwrap();
        let needle = format!("host_filter {filter}\n");
        assert!(
            header.windows(needle.len()).any(|w| w == needle.as_bytes()),
            "{filter}: the raw take names its filter"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_preset_needs_a_simulated_suit() {
    refused_without_simulate(
        "preset_needs_sim",
        &["--preset", "full17"],
        "--preset needs --simulate",
    );
}

#[test]
fn a_truth_report_needs_a_simulated_take() {
    refused_without_simulate(
        "needs_sim",
        &["--truth-report", "report.json"],
        "--truth-report needs --simulate",
    );
}

#[test]
#[cfg_attr(
    not(has_python_bvh),
    ignore = "needs python3 (the build probe looks for python3 with the bvh package: python3 -m pip install bvh==0.3)"
)]
fn python_reads_the_report() {
    let dir = temp_dir("python");
    let o = record(&dir, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let script = "import json, math, sys\n\
        r = json.load(open(sys.argv[1]))\n\
        assert r['frames'] == 100, r['frames']\n\
        assert len(r['segments']) == 12\n\
        assert all(math.isfinite(s['mean_deg']) for s in r['segments'])\n\
        print(r['floor_mean_m'], r['segment_mean_deg'], r['per_minute'][0]['segment_p95_deg'])\n";
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(dir.join("report.json"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ours = read_report(&dir);
    let theirs: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(theirs.len(), 3);
    // Equal to the last digit or so (serde_json's default parser may round the last bit).
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1e-300);
    assert!(same(theirs[0], number(&ours, "floor_mean_m")), "{theirs:?}");
    assert!(
        same(theirs[1], number(&ours, "segment_mean_deg")),
        "{theirs:?}"
    );
    let p95 = number(&ours["per_minute"][0], "segment_p95_deg");
    assert!(same(theirs[2], p95), "{theirs:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Links that deliver up to 25 ms late, bunched (`--link-jitter-ms 25`): text samples,
/// timed by their arrival, lose accuracy and lag; binary ones, timed by their sensor's
/// clock, score as if the links were on time.
#[test]
fn a_jittery_link_costs_text_samples_not_binary_ones() {
    let score = |protocol: &str, jitter: &str| {
        let dir = temp_dir(&format!("jitter_{protocol}_{jitter}"));
        let o = record_to(
            &dir,
            "20",
            "report.json",
            &["--protocol", protocol, "--link-jitter-ms", jitter],
        );
        assert!(o.status.success(), "{}", text(&o));
        let r = read_report(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        (number(&r, "segment_mean_deg"), number(&r, "lag_ms"))
    };
    let (text_on_time, _) = score("text", "0");
    let (text_late, text_lag) = score("text", "25");
    let (binary_on_time, _) = score("binary", "0");
    let (binary_late, binary_lag) = score("binary", "25");
    assert!(
        text_late > text_on_time + 0.5 && text_lag > 10.0,
        "text: {text_on_time}° on time, {text_late}° late (lag {text_lag} ms)"
    );
    assert!(
        binary_late < binary_on_time + 0.15 && binary_lag < 3.0,
        "binary: {binary_late}° late (lag {binary_lag} ms), {binary_on_time}° on time"
    );
}

#[test]
fn link_jitter_and_loop_need_a_simulated_suit() {
    refused_without_simulate(
        "jitter",
        &["--link-jitter-ms", "10"],
        "--link-jitter-ms needs --simulate",
    );
    refused_without_simulate("loop", &["--loop"], "--loop needs --simulate");
    refused_without_simulate("fast", &["--fast"], "--fast needs --simulate");
}
