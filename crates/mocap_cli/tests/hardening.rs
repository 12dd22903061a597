//! The careless-user cases of issue #14, each with the built `mocap` binary: two paths
//! naming one file, replacing an existing take, writing into an input, absurd numbers and
//! hostile BVH files. Each must end in a clear refusal (exit code 2 for usage errors) or a
//! correct result, never a panic, and nothing the user has may be lost.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_hardening_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `mocap` in `dir` (so relative paths are relative to it).
fn mocap(dir: &Path, args: &[&str]) -> Output {
    Command::new(MOCAP)
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Names of the entries in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn record(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["record", "--simulate", CLIP, "--fast", "--duration", "0.3"];
    args.extend_from_slice(extra);
    mocap(dir, &args)
}

#[test]
fn two_spellings_of_one_file_are_refused_before_anything_is_written() {
    let dir = temp_dir("spellings");
    let o = record(&dir, &["--out", "take.bvh", "--journal", "./take.bvh"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("same file"), "{}", text(&o));
    assert!(!text(&o).contains("wrote"), "{}", text(&o));
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));

    let o = record(&dir, &["--out", "take2.bvh", "--raw", "./take2.bvh"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("same file"), "{}", text(&o));
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));

    // The clip itself as the output: refused, the clip untouched.
    let before = std::fs::read(CLIP).unwrap();
    let o = record(&dir, &["--out", CLIP, "--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read(CLIP).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_existing_take_is_replaced_only_with_force() {
    let dir = temp_dir("existing");
    std::fs::write(dir.join("take.bvh"), b"an earlier take").unwrap();
    let o = record(&dir, &["--out", "take.bvh"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("already exists"), "{}", text(&o));
    assert!(text(&o).contains("--force"), "{}", text(&o));
    assert_eq!(
        std::fs::read(dir.join("take.bvh")).unwrap(),
        b"an earlier take"
    );
    assert_eq!(listing(&dir), ["take.bvh"]);

    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir.join("take.bvh"), std::fs::Permissions::from_mode(0o640))
            .unwrap();
    }
    let o = record(&dir, &["--out", "take.bvh", "--force", "--raw", "take.raw"]);
    assert!(o.status.success(), "{}", text(&o));
    let bvh = std::fs::read_to_string(dir.join("take.bvh")).unwrap();
    assert!(bvh.starts_with("HIERARCHY"), "replaced by the new take");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(dir.join("take.bvh"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o640, "the replaced file's mode is kept");
    }
    assert_eq!(
        listing(&dir),
        ["take.bvh", "take.raw"],
        "no temporary file left"
    );

    // resolve and recover refuse to replace too, and never write into their input.
    let raw_before = std::fs::read(dir.join("take.raw")).unwrap();
    let o = mocap(&dir, &["resolve", "take.raw", "--out", "take.raw"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("same file"), "{}", text(&o));
    let o = mocap(
        &dir,
        &["resolve", "take.raw", "--out", "./take.raw", "--force"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read(dir.join("take.raw")).unwrap(), raw_before);
    let o = mocap(&dir, &["resolve", "take.raw", "--out", "take.bvh"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = mocap(&dir, &["resolve", "take.raw", "--out", "again.bvh"]);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn convert_refuses_its_own_input_and_existing_outputs_and_writes_atomically() {
    let dir = temp_dir("convert");
    std::fs::copy(CLIP, dir.join("a.bvh")).unwrap();
    let before = std::fs::read(dir.join("a.bvh")).unwrap();
    let o = mocap(&dir, &["convert", "a.bvh", "./a.bvh", "--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read(dir.join("a.bvh")).unwrap(), before);
    std::fs::write(dir.join("b.bvh"), b"keep me").unwrap();
    let o = mocap(&dir, &["convert", "a.bvh", "b.bvh"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read(dir.join("b.bvh")).unwrap(), b"keep me");
    let o = mocap(&dir, &["convert", "a.bvh", "b.bvh", "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        std::fs::read_to_string(dir.join("b.bvh"))
            .unwrap()
            .starts_with("HIERARCHY")
    );
    assert_eq!(listing(&dir), ["a.bvh", "b.bvh"], "no temporary file left");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn absurd_numbers_are_usage_errors_not_panics() {
    let dir = temp_dir("numbers");
    for (args, option) in [
        (
            vec![
                "record",
                "--simulate",
                CLIP,
                "--fast",
                "--out",
                "t.bvh",
                "--fps",
                "1e-320",
            ],
            "--fps",
        ),
        (
            vec![
                "record",
                "--simulate",
                CLIP,
                "--out",
                "t.bvh",
                "--duration",
                "1e30",
            ],
            "--duration",
        ),
        (
            vec!["monitor", "/dev/null", "--duration", "1e30"],
            "--duration",
        ),
        (
            vec!["monitor", "/dev/null", "--duration", "NaN"],
            "--duration",
        ),
        (
            vec!["simulate", "--clip", CLIP, "--pty", "--corrupt", "2"],
            "--corrupt",
        ),
        (vec!["convert", CLIP, "x.bvh", "--fps", "0"], "--fps"),
        (
            vec!["resolve", "x.raw", "--out", "x.bvh", "--fps", "inf"],
            "--fps",
        ),
    ] {
        let o = mocap(&dir, &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let t = text(&o);
        assert!(
            t.contains(option) && !t.contains("panicked"),
            "{args:?}: {t}"
        );
    }
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn hostile_bvh_files_are_refused_quickly_with_a_reason() {
    let dir = temp_dir("hostile");
    // 200 bytes that promise a trillion frames of nothing.
    let zero = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 1000000000000\nFrame Time: 0.01\n";
    std::fs::write(dir.join("zero.bvh"), zero).unwrap();
    let o = mocap(&dir, &["convert", "zero.bvh", "out.bvh"]);
    assert!(!o.status.success(), "{}", text(&o));
    assert_eq!(
        o.status.code(),
        Some(1),
        "an error, not an abort: {}",
        text(&o)
    );
    assert!(!dir.join("out.bvh").exists());

    // 20,000 joints deep (1.6 MB): refused or converted, but never a huge output.
    let depth = 20_000;
    let mut deep = String::from(
        "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    );
    for i in 1..depth {
        deep.push_str(&format!(
            "JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        ));
    }
    deep.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    for _ in 0..depth {
        deep.push_str("}\n");
    }
    deep.push_str("MOTION\nFrames: 1\nFrame Time: 0.01\n");
    deep.push_str(&"0 ".repeat(3 * depth));
    deep.push('\n');
    std::fs::write(dir.join("deep.bvh"), &deep).unwrap();
    let started = std::time::Instant::now();
    let o = mocap(&dir, &["convert", "deep.bvh", "deep_out.bvh"]);
    assert!(o.status.code().is_some_and(|c| c <= 2), "{}", text(&o));
    if o.status.success() {
        let written = std::fs::metadata(dir.join("deep_out.bvh")).unwrap().len();
        assert!(
            written < 4 * deep.len() as u64,
            "{written} bytes written from {} bytes",
            deep.len()
        );
    } else {
        assert!(!dir.join("deep_out.bvh").exists());
    }
    assert!(started.elapsed().as_secs() < 60, "{:?}", started.elapsed());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A reader that goes away (`mocap simulate … --json | head -1`) ends nothing with a
/// panic: the output is dropped, the command finishes and succeeds.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--pty",
            "--json",
            "--duration",
            "1",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    assert!(first.contains("\"links\""), "{first}");
    // Gone before the summary line is written at the end.
    drop(out);
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{:?}: {err}", done.status);
    assert!(!err.contains("panicked"), "{err}");
}
