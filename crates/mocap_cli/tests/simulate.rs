//! `mocap simulate --pty` feeds the real ingest: all ten sensors arrive at the configured
//! rate in both protocols, and injected faults show up in the ingest's counters.

mod cli_run;

use mocap_core::protocol::Protocol;
use mocap_ingest::{Ingest, IngestConfig, LinkConfig, LinkStats};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

struct Run {
    links: Vec<LinkStats>,
    summary: serde_json::Value,
}

fn run(protocol: Protocol, extra: &[&str], rate: f64, drop_p: f64, corrupt: f64) -> Run {
    assert!(
        std::path::Path::new(CLIP).exists(),
        "{CLIP} is missing from the repo"
    );
    let (rate_s, drop_s, corrupt_s) = (rate.to_string(), drop_p.to_string(), corrupt.to_string());
    let mut args = vec![
        "simulate",
        "--clip",
        CLIP,
        "--pty",
        "--json",
        "--duration",
        "6",
        "--loop",
        "--seed",
        "3",
    ];
    args.extend([
        "--protocol",
        protocol.name(),
        "--rate",
        &rate_s,
        "--drop",
        &drop_s,
        "--corrupt",
        &corrupt_s,
    ]);
    args.extend(extra);
    let (mut child, mut out, paths) = start_simulator(&args);
    let mut ingest = Ingest::new(IngestConfig::default());
    for p in &paths {
        ingest.add_link(LinkConfig::new(p.clone()).with_protocol(protocol));
    }
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(4) {
        ingest.receiver().try_iter().for_each(drop);
        std::thread::sleep(Duration::from_millis(10));
    }
    let links = ingest.stats().into_iter().map(|(_, s)| s).collect();
    drop(ingest);
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert!(child.wait().unwrap().success());
    let summary: serde_json::Value =
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
    Run { links, summary }
}

/// Starts `mocap ARGS` (a `simulate --pty --json`) and reads its first line: the child,
/// the rest of its stdout and its five links' paths.
fn start_simulator(args: &[&str]) -> (Child, BufReader<ChildStdout>, Vec<String>) {
    let mut child = Command::new(MOCAP)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let info: serde_json::Value =
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
    let paths: Vec<String> = info["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["path"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(paths.len(), 5, "ten sensors on five links: {info}");
    (child, out, paths)
}

/// Checks counts and rates; returns (accepted samples, errors, missed) over all links.
fn check_rates(run: &Run, rate: f64, expected_loss: f64) -> (u64, u64, u64) {
    let mut totals = (0, 0, 0);
    let all: Vec<_> = run
        .links
        .iter()
        .flat_map(|l| l.sensors.iter().map(move |s| (l, s)))
        .collect();
    // A flipped bit in a text line's id letter makes another letter: such phantom ids
    // appear once or twice; the plugin reports unknown ids. The real ones are m and s.
    let (sensors, phantoms): (Vec<_>, Vec<_>) = all
        .into_iter()
        .partition(|(_, s)| matches!(s.id.0, b'm' | b's'));
    assert_eq!(sensors.len(), 10, "all ten sensors: {:?}", run.links);
    assert!(phantoms.iter().all(|(_, s)| s.samples <= 3), "{phantoms:?}");
    for (link, s) in sensors {
        let expected = rate * (1.0 - expected_loss);
        assert!(
            (s.rate_hz / expected - 1.0).abs() < 0.10,
            "{} on {}: {:.1} Hz, expected {expected:.1}",
            s.id,
            link.port,
            s.rate_hz
        );
        totals.0 += s.samples;
        totals.2 += s.missed;
    }
    totals.1 = run.links.iter().map(|l| l.errors.total()).sum();
    totals
}

#[test]
fn text_protocol_ten_sensors_at_100_hz_with_corrupted_lines() {
    let (drop, corrupt) = (0.01, 0.03);
    let run = run(Protocol::Text, &[], 100.0, drop, corrupt);
    let (samples, errors, _) = check_rates(&run, 100.0, drop + corrupt / 2.0);
    // A flipped bit in a text line is caught when it breaks the grammar or the norm
    // (about half the time; a flipped newline costs two lines): the counters show it.
    let seen = errors as f64 / (samples + errors) as f64;
    assert!(
        seen > 0.25 * corrupt && seen < 1.5 * corrupt,
        "error fraction {seen:.4} for corruption {corrupt}"
    );
    let injected: u64 = run.summary["summary"]["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["corrupted"].as_u64().unwrap())
        .sum();
    assert!(
        injected > 0 && errors <= injected,
        "{errors} errors for {injected} corrupted lines"
    );
}

#[test]
fn binary_raw_ten_sensors_at_200_hz_with_drops_and_bit_flips() {
    let (drop, corrupt) = (0.02, 0.02);
    let run = run(Protocol::Binary, &["--mode", "raw"], 200.0, drop, corrupt);
    let (samples, errors, missed) = check_rates(&run, 200.0, drop + corrupt);
    // Every flipped bit fails the CRC (or splits the frame): errors ≈ corrupted frames.
    let seen = errors as f64 / (samples + missed) as f64;
    assert!(
        seen > 0.7 * corrupt && seen < 1.6 * corrupt,
        "error fraction {seen:.4} for corruption {corrupt}"
    );
    // Dropped and rejected frames both leave sequence gaps.
    let gaps = missed as f64 / (samples + missed) as f64;
    assert!(
        (gaps / (drop + corrupt) - 1.0).abs() < 0.35,
        "missed fraction {gaps:.4}, expected {}",
        drop + corrupt
    );
    for l in &run.links {
        assert_eq!(
            l.errors.get(mocap_core::protocol::DecodeErrorKind::BadNorm),
            0
        );
    }
}

#[test]
fn raw_mode_over_text_and_nowhere_to_stream_are_refused_with_a_reason() {
    let out = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--pty",
            "--mode",
            "raw",
            "--protocol",
            "text",
        ])
        .output()
        .unwrap();
    // A usage error (exit code 2), as for `record --simulate`.
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("text protocol carries only fused"));
    // Refused where the suit is made, before any file is written.
    let take = std::env::temp_dir().join(format!("mocap_raw_text_{}.bvh", std::process::id()));
    let out = Command::new(MOCAP)
        .args(["record", "--simulate", CLIP, "--mode", "raw", "--out"])
        .arg(&take)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("text protocol carries only fused"));
    assert!(!take.exists() && !take.with_extension("bvh.journal").exists());
    // Nowhere to stream to is a usage error too.
    let out = Command::new(MOCAP)
        .args(["simulate", "--clip", CLIP])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to stream to"));
    let out = Command::new(MOCAP)
        .args(["simulate", "--clip", "/nonexistent.bvh", "--pty"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read clip /nonexistent.bvh"));
}

#[cfg(unix)]
#[test]
fn the_link_names_go_when_the_simulator_ends() {
    // A pseudo-terminal's number is reused by the next terminal opened: a name left
    // behind led `monitor` into a tmux pane, where it typed its start byte.
    let dir = std::env::temp_dir().join(format!("mocap_cli_sim_names_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // At the end of --duration, and on Ctrl-C.
    for (sub, args) in [
        ("duration", &["--clip", CLIP, "--duration", "1"][..]),
        (
            "interrupted",
            &["--clip", CLIP, "--loop", "--t-pose", "5"][..],
        ),
    ] {
        let links = dir.join(sub);
        let (mut sim, names) = cli_run::simulated_links(&links, args);
        for n in &names {
            assert!(std::fs::read_link(n).is_ok(), "{n} while it runs");
        }
        if sub == "interrupted" {
            // SAFETY: a plain signal to a child process this test started and still owns.
            #[allow(unsafe_code, reason = "sending SIGINT needs libc::kill")]
            let sent = unsafe { libc::kill(sim.id() as libc::pid_t, libc::SIGINT) };
            assert_eq!(sent, 0);
        }
        let status = sim.wait().unwrap();
        assert!(status.success(), "{sub}: {status}");
        for n in &names {
            assert!(
                std::fs::symlink_metadata(n).is_err(),
                "{sub}: {n} left behind"
            );
        }
        // The simulator made the directory, and it is left empty: it goes too.
        assert!(!links.exists(), "{sub}: {} left behind", links.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn link_names_that_are_taken_are_left_alone() {
    let dir = std::env::temp_dir().join(format!("mocap_cli_sim_taken_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("link1")).unwrap();
    std::fs::write(dir.join("link0"), "precious").unwrap();
    let dir_s = dir.to_str().unwrap();
    // A simulator for a second onto the links in `links`.
    let simulate_into = |links: &str| {
        Command::new(MOCAP)
            .args([
                "simulate",
                "--clip",
                CLIP,
                "--pty",
                "--link-dir",
                links,
                "--duration",
                "1",
            ])
            .output()
            .unwrap()
    };
    let out = simulate_into(dir_s);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(&format!("{dir_s}/link0: it already exists and is a file")),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("link0")).unwrap(),
        "precious"
    );
    assert!(dir.join("link1").is_dir());
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
    std::fs::remove_dir_all(&dir).unwrap();

    // A second simulator on the first one's directory: refused, the first's links stay.
    let links = dir.join("first");
    // It runs until told to stop, however slowly the second one starts.
    let (mut first, names) = cli_run::simulated_links(&links, &["--clip", CLIP, "--loop"]);
    let before: Vec<_> = names
        .iter()
        .map(|n| std::fs::read_link(n).unwrap())
        .collect();
    let out = simulate_into(links.to_str().unwrap());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("another simulator's link?"), "{err}");
    let after: Vec<_> = names
        .iter()
        .map(|n| std::fs::read_link(n).unwrap())
        .collect();
    assert_eq!(before, after);
    // SAFETY: a plain signal to a child process this test started and still owns.
    #[allow(unsafe_code, reason = "sending SIGINT needs libc::kill")]
    let sent = unsafe { libc::kill(first.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(sent, 0);
    assert!(first.wait().unwrap().success());
    // A link left behind by a simulator that was killed (its pty gone) is taken over.
    std::fs::create_dir_all(&links).unwrap();
    std::os::unix::fs::symlink("/dev/pts/999999", links.join("link0")).unwrap();
    let (mut again, names) = cli_run::simulated_links(&links, &["--clip", CLIP, "--duration", "1"]);
    assert!(
        std::fs::read_link(&names[0])
            .unwrap()
            .starts_with("/dev/pts")
    );
    assert_ne!(
        std::fs::read_link(&names[0]).unwrap(),
        Path::new("/dev/pts/999999")
    );
    assert!(again.wait().unwrap().success());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--link-jitter-ms` delays each link's bytes as a Bluetooth link does: the lines reach
/// the ingest up to that late and bunched, and binary samples, which carry their sensor's
/// clock, are still timed when they were taken.
#[test]
fn late_links_arrive_jittered_and_binary_samples_keep_their_sensor_clock() {
    let (mut child, _out, paths) = start_simulator(&[
        "simulate",
        "--clip",
        CLIP,
        "--pty",
        "--json",
        "--duration",
        "6",
        "--loop",
        "--protocol",
        "binary",
        "--link-jitter-ms",
        "25",
    ]);
    let mut ingest = Ingest::new(IngestConfig::default());
    for path in paths {
        ingest.add_link(LinkConfig::new(path).with_protocol(Protocol::Binary));
    }
    let mut samples = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(4) {
        samples.extend(ingest.receiver().try_iter().filter_map(|e| match e {
            mocap_ingest::IngestEvent::Sample(s) => Some(s),
            mocap_ingest::IngestEvent::Link(_) => None,
        }));
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(ingest);
    assert!(child.wait().unwrap().success());
    // Per sensor: how far each time is from the sensor's clock, against its first
    // sample's; the spread of that after its first two seconds (the line's slope needs
    // two finished seconds 1.5 s apart).
    let device =
        |s: &mocap_ingest::ReceivedSample| f64::from(s.sample.device_time_us.unwrap()) * 1e-6;
    let mut sensors: Vec<_> = samples.iter().map(|s| (s.link, s.sample.sensor)).collect();
    sensors.sort_unstable();
    sensors.dedup();
    assert_eq!(sensors.len(), 10, "{sensors:?}");
    let (mut arrivals, mut taken) = (Vec::new(), Vec::new());
    for key in &sensors {
        let own: Vec<_> = samples
            .iter()
            .filter(|s| (s.link, s.sample.sensor) == *key)
            .collect();
        assert!(own.len() > 250, "{key:?}: {} samples", own.len());
        assert!(own.iter().all(|s| s.sample_time <= s.host_time));
        let first = own[0];
        let spread = |time: &dyn Fn(&mocap_ingest::ReceivedSample) -> Instant| {
            let offsets: Vec<f64> = own
                .iter()
                .filter(|s| device(s) - device(first) >= 2.0)
                .map(|s| {
                    time(s).duration_since(time(first)).as_secs_f64() - (device(s) - device(first))
                })
                .collect();
            let max = offsets.iter().copied().fold(f64::MIN, f64::max);
            let min = offsets.iter().copied().fold(f64::MAX, f64::min);
            max - min
        };
        arrivals.push(spread(&|s| s.host_time));
        taken.push(spread(&|s| s.sample_time));
    }
    println!(
        "arrivals spread {arrivals:.4?} s about the sensors' clocks, taken times {taken:.4?} s"
    );
    // Uniform delays of 0–25 ms: nearly 25 ms apart over 300 samples (load only adds).
    assert!(
        arrivals.iter().all(|&a| a > 0.015),
        "the links were not late: {arrivals:?}"
    );
    assert!(
        taken.iter().all(|&t| t < 0.005),
        "taken times spread {taken:?} s about the sensors' clocks"
    );
}

#[test]
fn link_jitter_is_refused_without_pseudo_terminals() {
    let out = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--slimevr",
            "127.0.0.1:6969",
            "--link-jitter-ms",
            "10",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--link-jitter-ms delays the serial links of --pty"),
        "{out:?}"
    );
}
