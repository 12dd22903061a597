//! `mocap record`, `mocap recover` and `mocap resolve` end to end, as a user runs them:
//! takes from the simulated suit (in-process and over pseudo-terminals), a recording
//! killed with SIGKILL and recovered, a recording that hits a file-size limit mid-take,
//! unwritable output paths. Every BVH is read back by our strict reader and by an
//! independent one.

mod cli_run;
#[path = "../../../tests/independent_reader.rs"]
mod independent_reader;

use cli_run::{MOCAP, lines_of, mocap, port_args, simulated_links, text};

use mocap_core::bvh::Bvh;
use mocap_core::sim::load_clip;
use mocap_core::skeleton::SensorPreset;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn assert_clip_present() {
    assert!(Path::new(CLIP).exists(), "{CLIP} is missing from the repo");
}

fn temp_dir(name: &str) -> PathBuf {
    cli_run::temp_dir("record", name)
}

/// Parses with our strict reader and checks with the independent one.
fn read_back(path: &Path) -> Bvh {
    let bvh = Bvh::parse(std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    independent_reader::check(path, &bvh);
    bvh
}

/// Worst per-joint segment RMSE (degrees) of the sensor-driven joints against the clip.
fn worst_rmse(bvh: &Bvh) -> f64 {
    let (skeleton, clip) = load_clip(&std::fs::read(CLIP).unwrap(), 1.75).unwrap();
    let mut worst: f64 = 0.0;
    for site in SensorPreset::Thesis10.sites() {
        let i = bvh.joint_index(site.joint.name()).unwrap();
        let mut sq = 0.0;
        for k in 0..bvh.frame_count() {
            let truth = skeleton.forward_kinematics(&clip.sample(k as f64 * bvh.frame_time()));
            let want = truth.rotation(site.joint).unwrap().as_dquat();
            let e = want
                .angle_between(bvh.world_transforms(k)[i].rotation)
                .to_degrees();
            sq += e * e;
        }
        worst = worst.max((sq / bvh.frame_count() as f64).sqrt());
    }
    worst
}

#[test]
#[cfg_attr(
    not(has_python_bvh),
    ignore = "needs python3 with the bvh package (python3 -m pip install bvh==0.3)"
)]
fn the_independent_bvh_reader_reads_our_takes() {
    let dir = temp_dir("independent");
    let out = dir.join("take.bvh");
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let ours = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    let found = independent_reader::read(&out);
    assert_eq!(found.frames, 50);
    assert_eq!(found.rows, ours.frame_count());
    assert_eq!(found.joints, ours.joints().len());
    assert_eq!(found.channels, ours.channel_count());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--out -`: `record`, `resolve` and `recover` write the take to standard output, all
/// of it and nothing else (their lines go to stderr), and no file named `-` appears. A
/// take written in place (standard output, a device) needs `--journal`, since none can
/// go beside it, and cannot have a truth report, which reads the take back.
#[test]
fn takes_written_to_standard_output_are_all_the_pipe_gets() {
    assert_clip_present();
    let dir = temp_dir("stdout");
    let run = |args: &[&str]| {
        Command::new(MOCAP)
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let record = |extra: &[&str]| {
        let base = ["record", "--simulate", CLIP, "--fast", "--duration", "1"];
        run(&[&base[..], extra].concat())
    };
    let o = record(&[
        "--out",
        "-",
        "--journal",
        "take.journal",
        "--raw",
        "take.raw",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let take = dir.join("from_record.bvh");
    std::fs::write(&take, &o.stdout).unwrap();
    assert_eq!(read_back(&take).frame_count(), 100);
    assert!(String::from_utf8_lossy(&o.stderr).contains("wrote "));
    assert!(!dir.join("take.journal").exists(), "the journal stays");

    let o = run(&["resolve", "take.raw", "--out", "-"]);
    assert!(o.status.success(), "{}", text(&o));
    let resolved = dir.join("from_resolve.bvh");
    std::fs::write(&resolved, &o.stdout).unwrap();
    assert_eq!(read_back(&resolved).frame_count(), 100);
    assert!(String::from_utf8_lossy(&o.stderr).contains("into standard output"));

    // A journal left by a recording killed mid-take, recovered to standard output.
    let mut child = Command::new(MOCAP)
        .args(["record", "--simulate", CLIP, "--out", "killed.bvh"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let deadline = Instant::now() + Duration::from_secs(60);
    while let Some(Ok(line)) = lines.next() {
        if line.contains("recording: frame 0") || Instant::now() > deadline {
            break;
        }
    }
    // The journal is synced every second.
    std::thread::sleep(Duration::from_millis(2500));
    child.kill().unwrap();
    child.wait().unwrap();
    let o = run(&["recover", "killed.bvh.journal", "--out", "-"]);
    assert!(o.status.success(), "{}", text(&o));
    let recovered = dir.join("from_recover.bvh");
    std::fs::write(&recovered, &o.stdout).unwrap();
    assert!(read_back(&recovered).frame_count() > 0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("into standard output"));

    // Written in place: a journal must be named, a truth report cannot be made, and `-`
    // does not allow replacing the raw take.
    for (extra, says) in [
        (&["--out", "-"][..], "give --journal PATH"),
        (
            &["--out", "/dev/null", "--force"][..],
            "give --journal PATH",
        ),
        (
            &["--out", "-", "--journal", "j", "--truth-report", "r.json"][..],
            "cannot be read back",
        ),
        (
            &["--out", "-", "--journal", "j", "--raw", "take.raw"][..],
            "`take.raw` already exists",
        ),
    ] {
        let o = record(extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{extra:?}: {}", text(&o));
        assert!(o.stdout.is_empty(), "{extra:?}");
    }
    for (extra, says) in [
        (
            &["--out", "t.bvh", "--raw", "-"][..],
            "--raw - would make a file named `-`",
        ),
        (
            &["--out", "t.bvh", "--journal", "-"][..],
            "--journal - would make a file named `-`",
        ),
    ] {
        let o = record(extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{extra:?}: {}", text(&o));
    }
    assert!(!dir.join("-").exists(), "a file named `-` was written");
    assert!(!dir.join("j").exists() && !dir.join("r.json").exists());

    // Standard output redirected to a file by a shell is written through, in place: what
    // the shell wrote before and after stays, and so does a file opened to append.
    let shell = |script: &str| {
        Command::new("sh")
            .args(["-c", script])
            .env("MOCAP", MOCAP)
            .env("CLIP", CLIP)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let o = shell(
        r#"{ echo header; "$MOCAP" record --simulate "$CLIP" --fast --duration 1 --out - --journal j.journal; echo trailer; } > framed.bvh"#,
    );
    assert!(o.status.success(), "{}", text(&o));
    let framed = std::fs::read_to_string(dir.join("framed.bvh")).unwrap();
    assert!(framed.starts_with("header\nHIERARCHY"), "{}", &framed[..40]);
    assert!(framed.ends_with("\ntrailer\n"));
    let take = &framed["header\n".len()..framed.len() - "trailer\n".len()];
    std::fs::write(dir.join("unframed.bvh"), take).unwrap();
    assert_eq!(read_back(&dir.join("unframed.bvh")).frame_count(), 100);
    std::fs::write(dir.join("appended.bvh"), "old\n").unwrap();
    let o = shell(r#""$MOCAP" resolve take.raw --out - >> appended.bvh"#);
    assert!(o.status.success(), "{}", text(&o));
    let appended = std::fs::read_to_string(dir.join("appended.bvh")).unwrap();
    assert!(
        appended.starts_with("old\nHIERARCHY"),
        "{}",
        &appended[..40]
    );
    // `/dev/stdout` redirected to a file is written in place too, so it needs a journal.
    let o = shell(
        r#""$MOCAP" record --simulate "$CLIP" --fast --duration 1 --out /dev/stdout --force > named.bvh"#,
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("give --journal PATH"), "{}", text(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulated_take_is_accurate_and_resolves_at_another_rate() {
    assert_clip_present();
    let dir = temp_dir("sim");
    let (out, raw) = (dir.join("take.bvh"), dir.join("take.raw"));
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--fps",
        "120",
        "--out",
        out.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bvh = read_back(&out);
    // The clip: 994 frames at 1/120 s (8.275 s); frame 0 is its first frame.
    let expected = (993.0 * 0.0083333 * 120.0 + 1e-6f64).floor() as usize + 1;
    assert_eq!(bvh.frame_count(), expected);
    assert_eq!(bvh.frame_time(), 1.0 / 120.0);
    let worst = worst_rmse(&bvh);
    println!("mocap record --simulate: worst mapped-joint RMSE {worst:.2}°");
    assert!(worst <= 3.0, "{worst}");
    assert!(text(&o).contains("wrote"), "{}", text(&o));
    assert!(!dir.join("take.bvh.journal").exists());

    let again = dir.join("again.bvh");
    let o = mocap(&[
        "resolve",
        raw.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "--fps",
        "50",
        "--order",
        "YXZ",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let b = read_back(&again);
    assert_eq!(b.frame_count(), (8.275f64 * 50.0).floor() as usize + 1);
    assert_eq!(b.frame_time(), 1.0 / 50.0);
    assert!(worst_rmse(&b) <= 3.0);

    // Recalibrating with the default 3 s countdown captures the simulated actor between
    // its poses: a failed calibration (exit 1, not a usage error) that says what to move.
    let o = mocap(&[
        "resolve",
        raw.to_str().unwrap(),
        "--out",
        dir.join("recal.bvh").to_str().unwrap(),
        "--recalibrate",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("the recalibration failed"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("--countdown"), "{}", text(&o));
    assert!(!dir.join("recal.bvh").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_recording_is_recovered_up_to_its_last_second() {
    assert_clip_present();
    let dir = temp_dir("kill");
    let out = dir.join("take.bvh");
    let mut child = Command::new(MOCAP)
        .args([
            "record",
            "--simulate",
            CLIP,
            "--duration",
            "20",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            if line.starts_with("recording: frame 0") {
                let _ = tx.send(Instant::now());
            }
        }
    });
    let frame0 = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the take starts after the calibration prelude");
    // Recovered while the recording still runs: the take so far, and a warning that it
    // is still being written.
    std::thread::sleep(Duration::from_secs(3).saturating_sub(frame0.elapsed()));
    let journal = dir.join("take.bvh.journal");
    let live = dir.join("live.bvh");
    let o = mocap(&[
        "recover",
        journal.to_str().unwrap(),
        "--out",
        live.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("still writing this journal"),
        "{}",
        text(&o)
    );
    assert!(read_back(&live).frame_count() > 100);
    std::thread::sleep(Duration::from_secs(10).saturating_sub(frame0.elapsed()));
    child.kill().unwrap(); // SIGKILL
    let recorded = frame0.elapsed().as_secs_f64();
    child.wait().unwrap();
    assert!(!out.exists(), "no BVH: the take was never finished");
    assert!(journal.exists());

    let recovered = dir.join("recovered.bvh");
    let o = mocap(&[
        "recover",
        journal.to_str().unwrap(),
        "--out",
        recovered.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // The killed recording holds no lock any more.
    assert!(!text(&o).contains("still writing"), "{}", text(&o));
    let bvh = read_back(&recovered);
    let frames = bvh.frame_count() as f64;
    println!("killed after {recorded:.2} s of take: {frames} frames recovered (100 fps)");
    // Frame 0 was announced when the simulation reached it; every frame up to the last
    // second before the kill must be there, none from the future.
    assert!(
        frames >= (recorded - 1.0) * 100.0,
        "{frames} frames after {recorded:.2} s"
    );
    assert!(
        frames <= recorded * 100.0 + 5.0,
        "{frames} frames after {recorded:.2} s"
    );
    assert_eq!(bvh.frame_time(), 0.01);

    // One flipped bit in the journal's first record: reading stops there, and recover
    // says so (it said only that the take had no frames).
    let mut bytes = std::fs::read(&journal).unwrap();
    let records = records_start(&bytes);
    bytes[records + 10] ^= 0x10;
    let damaged = dir.join("damaged.journal");
    std::fs::write(&damaged, &bytes).unwrap();
    let o = mocap(&[
        "recover",
        damaged.to_str().unwrap(),
        "--out",
        dir.join("d.bvh").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("is damaged at byte 0 of its records"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where a journal's or raw take's records start: after its `end` header line.
fn records_start(bytes: &[u8]) -> usize {
    bytes
        .windows(5)
        .position(|w| w == b"\nend\n")
        .expect("a header that ends")
        + 5
}

#[test]
fn a_damaged_raw_take_is_named_damaged_and_solved_up_to_the_damage() {
    assert_clip_present();
    let dir = temp_dir("damaged_raw");
    let (out, raw) = (dir.join("take.bvh"), dir.join("take.raw"));
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--out",
        out.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(&raw).unwrap();
    let records = records_start(&bytes);
    let flipped = |at: usize| {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        let p = dir.join(format!("flipped_{at}.raw"));
        std::fs::write(&p, b).unwrap();
        p
    };
    // Early: before frame 0 (the calibration prelude), nothing can be solved.
    let early = flipped(records + 500);
    let a = dir.join("a.bvh");
    let o = mocap(&[
        "resolve",
        early.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("is damaged at byte"), "{}", text(&o));
    assert!(!a.exists());
    // Late: the take is solved up to the damage, and the damage is named (it said the
    // end record was missing, which was there).
    let late = flipped(bytes.len() - 2000);
    let b = dir.join("b.bvh");
    let o = mocap(&[
        "resolve",
        late.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("warning: the raw take is damaged at byte"),
        "{}",
        text(&o)
    );
    assert!(!text(&o).contains("no end record"), "{}", text(&o));
    let (whole, cut) = (read_back(&out), read_back(&b));
    assert!(cut.frame_count() < whole.frame_count());
    assert!(
        cut.frame_count() + 100 > whole.frame_count(),
        "{} of {}",
        cut.frame_count(),
        whole.frame_count()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn a_write_error_mid_take_stops_clearly_and_keeps_what_was_recorded() {
    use std::os::unix::process::CommandExt;
    assert_clip_present();
    let dir = temp_dir("full");
    let out = dir.join("take.bvh");
    // Files of this process may not grow past 300 kB (the journal reaches that after
    // about 800 frames); SIGXFSZ ignored, so the write fails with EFBIG like a full disk.
    let mut cmd = Command::new(MOCAP);
    cmd.args([
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    // SAFETY: the closure runs in the forked child before exec and only calls
    // async-signal-safe functions (signal, setrlimit) on values it owns; it allocates
    // nothing and touches no lock.
    #[allow(unsafe_code, reason = "a file-size limit for the child needs pre_exec")]
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let limit = libc::rlimit {
                rlim_cur: 300_000,
                rlim_max: 300_000,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(msg.contains("recording stopped: cannot write"), "{msg}");
    assert!(msg.contains("mocap recover"), "{msg}");
    let safe: u64 = msg
        .split("The ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no frame count in: {msg}"));
    assert!(safe > 100, "{msg}");
    assert!(!out.exists());
    let recovered = dir.join("recovered.bvh");
    let o = mocap(&[
        "recover",
        dir.join("take.bvh.journal").to_str().unwrap(),
        "--out",
        recovered.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bvh = read_back(&recovered);
    println!(
        "write error after {safe} safe frames; {} recovered",
        bvh.frame_count()
    );
    assert!(bvh.frame_count() as u64 >= safe);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unwritable_outputs_fail_at_once_with_the_path_named() {
    assert_clip_present();
    let dir = temp_dir("unwritable");
    // A regular file where a directory should be: unwritable even for root.
    let blocker = dir.join("not_a_dir");
    std::fs::write(&blocker, b"x").unwrap();
    let bad = blocker.join("take.bvh");
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--out",
        bad.to_str().unwrap(),
    ]);
    let msg = text(&o);
    // Refused before anything starts.
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("not_a_dir") && msg.contains("is a file, not a directory"),
        "{msg}"
    );
    assert!(!msg.contains("calibrat"), "{msg}");

    // A journal left by an unfinished take is never overwritten.
    let out = dir.join("take.bvh");
    std::fs::write(dir.join("take.bvh.journal"), b"MOCAP-JOURNAL 1\n").unwrap();
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--out",
        out.to_str().unwrap(),
    ]);
    let msg = text(&o);
    // Refused before anything starts (before a person would calibrate), as a usage error.
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(msg.contains("unfinished take"), "{msg}");
    assert!(!msg.contains("calibrat"), "{msg}");
    std::fs::remove_file(dir.join("take.bvh.journal")).unwrap();

    // A path ending in a separator names a directory: refused at once, nothing written
    // (it passed the check and failed after the whole take).
    for args in [
        vec!["record", "--simulate", CLIP, "--fast", "--out"],
        vec!["convert", CLIP],
    ] {
        let slash = format!("{}/", dir.join("x.bvh").display());
        let mut args = args.clone();
        args.push(&slash);
        let o = mocap(&args);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains("ends in a separator"), "{}", text(&o));
        assert!(!text(&o).contains("calibrat"), "{}", text(&o));
    }
    assert!(!dir.join("x.bvh").exists());

    // Serial links: the thesis layout's five, each once, or nothing starts.
    let o = mocap(&[
        "record",
        "--port",
        "/dev/a",
        "--port",
        "/dev/b",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("has 5 links") && text(&o).contains("2 --port given"),
        "{}",
        text(&o)
    );
    let mut args = vec!["record"];
    for p in ["/dev/a", "/dev/b", "/dev/c", "/dev/b", "/dev/e"] {
        args.extend(["--port", p]);
    }
    args.extend(["--out", out.to_str().unwrap()]);
    let o = mocap(&args);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--port /dev/b and --port /dev/b are the same port"),
        "{}",
        text(&o)
    );
    // An unknown filter is a usage error too.
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--filter",
        "foo",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("unknown filter `foo`"), "{}", text(&o));
    assert!(!out.exists());

    let o = mocap(&[
        "recover",
        blocker.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("not a recording journal"), "{}", text(&o));
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--out",
        out.to_str().unwrap(),
        "--fps",
        "500",
    ]);
    assert_eq!(o.status.code(), Some(2), "a usage error: {}", text(&o));
    assert!(
        text(&o).contains("'--fps <FPS>': must be between 1 and 240"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `mocap record` over the five links of a simulated suit on pseudo-terminals in `links`
/// (the clip looping for `sim_seconds`; a 5 s T-pose leaves room around the 1.9 s
/// countdown for the time between the two processes' starts), a take of `seconds` to
/// `out`; the simulator is stopped afterwards.
fn record_from_simulated_links(
    links: &Path,
    sim_seconds: &str,
    seconds: &str,
    out: &Path,
) -> std::process::Output {
    let (mut sim, ports) = simulated_links(
        links,
        &[
            "--clip",
            CLIP,
            "--loop",
            "--duration",
            sim_seconds,
            "--t-pose",
            "5",
        ],
    );
    let mut args: Vec<String> = vec!["record".into()];
    args.extend(port_args(&ports));
    args.extend(
        ["--countdown", "1.9", "--duration", seconds, "--out"]
            .iter()
            .map(|s| s.to_string()),
    );
    args.push(out.to_string_lossy().into_owned());
    let o = Command::new(MOCAP).args(&args).output().unwrap();
    let _ = sim.kill();
    let _ = sim.wait();
    o
}

#[test]
fn real_links_over_pseudo_terminals_calibrate_and_record() {
    assert_clip_present();
    let dir = temp_dir("ports");
    let links = dir.join("links");
    let out = dir.join("take.bvh");
    let o = record_from_simulated_links(&links, "40", "3", &out);
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    assert!(msg.contains("calibrated (10 sensors"), "{msg}");
    let bvh = read_back(&out);
    assert_eq!(bvh.frame_count(), 300);
    assert_eq!(bvh.frame_time(), 0.01);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_take_whose_sensors_fall_silent_ends_after_its_duration_with_what_it_has() {
    // Frames are made from readings: a take whose sensors all stop (here the simulator
    // ends 14 s after it started, a few seconds into the take) used to wait forever for
    // the frames `--duration` asks for.
    assert_clip_present();
    let dir = temp_dir("silent");
    let links = dir.join("links");
    let out = dir.join("take.bvh");
    let began = std::time::Instant::now();
    let o = record_from_simulated_links(&links, "14", "8", &out);
    let took = began.elapsed().as_secs_f64();
    let msg = text(&o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(msg.contains("the sensors stopped sending"), "{msg}");
    assert!(msg.contains("of the 8 s --duration asked"), "{msg}");
    // It ends: frame 0 comes about 9 s after the start, the deadline 8 + 3 s later (not
    // a timed goal: a bound far from both the hang and the expected end).
    assert!(took < 60.0, "{took} s");
    // What was recorded is written, shorter than asked, and reads back.
    assert!(msg.contains("wrote "), "{msg}");
    let bvh = read_back(&out);
    assert!(
        (100..800).contains(&bvh.frame_count()),
        "{} frames",
        bvh.frame_count()
    );
    assert!(!dir.join("take.bvh.journal").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_host_that_connects_while_the_simulated_actor_dances_gets_the_calibration_poses() {
    assert_clip_present();
    let dir = temp_dir("called");
    let links = dir.join("links");
    let (mut sim, ports) = simulated_links(
        &links,
        &[
            "--clip",
            CLIP,
            "--loop",
            "--duration",
            "40",
            "--t-pose",
            "1",
            "--to-ski",
            "0.5",
            "--ski",
            "2",
            "--to-clip",
            "0.5",
        ],
    );
    // A first host starts the actor and leaves once it dances (its 4 s prelude is over).
    let o = Command::new(MOCAP)
        .arg("monitor")
        .args(&ports)
        .args(["--duration", "6", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // A second host calibrates with the default 3 s countdown: the actor, called by the
    // calibration call its links send when they connect, moves into the T-pose and does
    // the poses, so the first attempt works.
    let out = dir.join("take.bvh");
    let mut args: Vec<String> = vec!["record".into()];
    args.extend(port_args(&ports));
    args.extend(["--duration", "2", "--out"].iter().map(|s| s.to_string()));
    args.push(out.to_string_lossy().into_owned());
    let o = Command::new(MOCAP).args(&args).output().unwrap();
    let _ = sim.kill();
    let sim_out = sim.wait_with_output().unwrap();
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    assert!(msg.contains("calibrated (10 sensors, TwoPose)"), "{msg}");
    assert!(!msg.contains("calibration failed"), "{msg}");
    let said = String::from_utf8_lossy(&sim_out.stderr);
    assert_eq!(
        said.matches("the host called for a calibration").count(),
        1,
        "{said}"
    );
    assert_eq!(read_back(&out).frame_count(), 200);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn ctrl_c_during_a_resolve_leaves_no_partial_file() {
    assert_clip_present();
    let dir = temp_dir("interrupted_resolve");
    let (out, raw) = (dir.join("take.bvh"), dir.join("take.raw"));
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--loop",
        "--duration",
        "300",
        "--out",
        out.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let again = dir.join("again.bvh");
    let mut child = Command::new(MOCAP)
        .args([
            "resolve",
            raw.to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let temps = || {
        std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect::<Vec<_>>()
    };
    // Once the output is being written (its temporary file is there), Ctrl-C.
    let deadline = Instant::now() + Duration::from_secs(60);
    while temps().is_empty() {
        assert!(Instant::now() < deadline, "no temporary file appeared");
        assert!(
            child.try_wait().unwrap().is_none(),
            "resolve ended before it could be interrupted"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: a plain signal to a child process this test started and still owns.
    #[allow(unsafe_code, reason = "sending SIGINT needs libc::kill")]
    let sent = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(sent, 0);
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("interrupted"));
    assert_eq!(temps(), Vec::<String>::new());
    assert!(!again.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C before a take has started (during the calibration over serial links; a
/// SlimeVR or VMC listener before anything arrived) ends `record` with exit code 130, as
/// an interrupted `convert` or `resolve` does, and writes nothing. (It was exit code 1,
/// the code of a failure.)
#[cfg(unix)]
#[test]
fn ctrl_c_before_the_take_starts_exits_130_and_writes_nothing() {
    assert_clip_present();
    let dir = temp_dir("interrupted_calibration");
    let (mut sim, ports) = simulated_links(
        &dir.join("links"),
        &[
            "--clip",
            CLIP,
            "--loop",
            "--duration",
            "120",
            "--t-pose",
            "30",
        ],
    );
    let out = dir.join("take.bvh");
    let mut serial = port_args(&ports);
    serial.extend(["--countdown".to_string(), "20".to_string()]);
    let listener = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let cases = [
        (
            serial,
            "stand in a T-pose",
            "stopped before the calibration finished",
        ),
        (
            listener(&["--slimevr", "--udp-port", "0"]),
            "listening for SlimeVR trackers",
            "stopped before any tracker sent an orientation",
        ),
        (
            listener(&["--vmc", "0"]),
            "listening for a VMC performer",
            "stopped before any VMC data arrived",
        ),
    ];
    for (args, ready, said) in cases {
        let mut child = Command::new(MOCAP)
            .arg("record")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let rx = lines_of(&mut child);
        let mut seen = Vec::new();
        while !seen.iter().any(|l: &String| l.contains(ready)) {
            match rx.recv_timeout(Duration::from_secs(30)) {
                Ok(line) => seen.push(line),
                Err(_) => {
                    let _ = child.kill();
                    panic!("{ready:?} never said: {seen:?}");
                }
            }
        }
        // SAFETY: a plain signal to a child process this test started and still owns.
        #[allow(unsafe_code, reason = "sending SIGINT needs libc::kill")]
        let sent = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
        assert_eq!(sent, 0);
        let status = child.wait().unwrap();
        seen.extend(rx.iter());
        assert_eq!(status.code(), Some(130), "{args:?}: {seen:#?}");
        assert!(seen.iter().any(|l| l.contains(said)), "{args:?}: {seen:#?}");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "links")
            .collect();
        assert!(left.is_empty(), "{args:?}: left {left:?}");
    }
    let _ = sim.kill();
    let _ = sim.wait();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_simulated_clip_that_ends_before_the_calibration_says_so() {
    assert_clip_present();
    let dir = temp_dir("late_countdown");
    let out = dir.join("take.bvh");
    // The capture timed after the whole clip: nothing stopped the take, the clip ended.
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--countdown",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("clip ended at"), "{}", text(&o));
    assert!(text(&o).contains("--countdown"), "{}", text(&o));
    assert!(!text(&o).contains("stopped before"), "{}", text(&o));
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
