//! `mocap monitor --slimevr` against trackers emulated in the test from the documented
//! format, and `mocap simulate --slimevr` into `mocap monitor --slimevr`.

#[path = "../../mocap_ingest/tests/slimevr_emulator/mod.rs"]
mod slimevr_emulator;

use serde_json::Value;
use slimevr_emulator::{Quats, Tracker, mac_string};
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

/// A UDP port that was free a moment ago.
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Starts `monitor --slimevr --json` and waits until it listens.
fn monitor(port: u16, duration: f64) -> Child {
    let mut child = Command::new(MOCAP)
        .args([
            "monitor",
            "--slimevr",
            "--udp-port",
            &port.to_string(),
            "--duration",
            &duration.to_string(),
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start mocap monitor");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(stderr).lines();
        for line in lines.by_ref().map_while(Result::ok) {
            if line.contains("listening for SlimeVR trackers") {
                let _ = tx.send(());
            }
            eprintln!("monitor: {line}");
        }
    });
    rx.recv_timeout(Duration::from_secs(30))
        .expect("monitor did not start listening");
    child
}

fn finish(child: Child) -> Value {
    let out = child.wait_with_output().expect("monitor output");
    assert!(out.status.success(), "monitor failed: {:?}", out.status);
    serde_json::from_slice(&out.stdout).expect("monitor JSON")
}

fn sensors(report: &Value) -> &Vec<Value> {
    report["sensors"].as_array().expect("sensors array")
}

#[test]
fn four_imus_on_three_trackers_at_100_hz_bit_exact() {
    let port = free_port();
    let child = monitor(port, 7.0);
    let server: SocketAddr = ([127, 0, 0, 1], port).into();
    // Tracker A: two IMUs, bundled; B: one IMU, bundled; C: one IMU, one datagram per
    // sample (it never asks for feature flags, like old firmware).
    let macs = [
        [0xA0, 0x1B, 0x2C, 0x3D, 0x4E, 0x01],
        [0xA0, 0x1B, 0x2C, 0x3D, 0x4E, 0x02],
        [0xA0, 0x1B, 0x2C, 0x3D, 0x4E, 0x03],
    ];
    let imus: [&[u8]; 3] = [&[0, 1], &[0], &[0]];
    let mut trackers: Vec<Tracker> = macs.iter().map(|m| Tracker::new(server, *m)).collect();
    for (i, t) in trackers.iter_mut().enumerate() {
        assert!(
            t.connect(Duration::from_secs(20)),
            "tracker {i}: no handshake reply"
        );
        if i < 2 {
            assert!(
                t.negotiate(Duration::from_secs(20)),
                "tracker {i}: no feature flags"
            );
            assert!(t.bundles);
        }
    }
    // 3 s at 100 Hz, on the emulator's own schedule (late ticks catch up).
    let ticks = 300u64;
    let period = Duration::from_millis(10);
    let mut q = Quats(2026);
    let mut last = vec![vec![[0f32; 4]; 2]; 3];
    let t0 = Instant::now();
    for k in 0..ticks {
        let due = t0 + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        for (i, t) in trackers.iter_mut().enumerate() {
            let rotations: Vec<(u8, [f32; 4])> = imus[i]
                .iter()
                .map(|&imu| {
                    let xyzw = q.next_xyzw();
                    last[i][usize::from(imu)] = xyzw;
                    (imu, xyzw)
                })
                .collect();
            t.send_rotations(&rotations);
            if k % 10 == 0 {
                t.answer();
            }
        }
    }
    let report = finish(child);
    let list = sensors(&report);
    assert_eq!(list.len(), 4, "{report:#}");
    for (i, mac) in macs.iter().enumerate() {
        for &imu in imus[i] {
            let mac = mac_string(*mac);
            let s = list
                .iter()
                .find(|s| s["mac"] == mac.as_str() && s["sensor"] == imu)
                .unwrap_or_else(|| panic!("no sensor {mac}/{imu} in {report:#}"));
            assert_eq!(s["link"], "slimevr");
            assert_eq!(s["id"], format!("{mac}/{imu}"));
            assert_eq!(s["samples"], ticks, "{s:#}");
            assert_eq!(s["missed"], 0, "{s:#}");
            assert_eq!(s["errors"], serde_json::json!({}), "{s:#}");
            let rate = s["rate_hz"].as_f64().unwrap();
            assert!((90.0..=110.0).contains(&rate), "{mac}/{imu}: {rate} Hz");
            let [x, y, z, w] = last[i][usize::from(imu)];
            let quat: Vec<u32> = s["quat"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| (v.as_f64().unwrap() as f32).to_bits())
                .collect();
            assert_eq!(quat, [w, x, y, z].map(f32::to_bits), "{mac}/{imu}");
        }
    }
}

#[test]
fn simulated_suit_as_slimevr_trackers_into_monitor() {
    let port = free_port();
    let child = monitor(port, 8.0);
    let sim = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--slimevr",
            &format!("127.0.0.1:{port}"),
            "--duration",
            "4",
            "--json",
        ])
        .output()
        .expect("run mocap simulate");
    assert!(
        sim.status.success(),
        "simulate failed: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let stdout = String::from_utf8_lossy(&sim.stdout);
    let mut lines = stdout.lines();
    let announce: Value = serde_json::from_str(lines.next().expect("announce")).unwrap();
    let summary: Value = serde_json::from_str(lines.next().expect("summary")).unwrap();
    let report = finish(child);
    let announced = announce["trackers"].as_array().unwrap();
    assert_eq!(announced.len(), 10, "the thesis suit: ten trackers");
    let list = sensors(&report);
    assert_eq!(list.len(), 10, "{report:#}");
    let sent: Vec<u64> = summary["summary"]["trackers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["sent"].as_u64().unwrap())
        .collect();
    for (a, sent) in announced.iter().zip(sent) {
        let s = list
            .iter()
            .find(|s| s["mac"] == a["mac"])
            .unwrap_or_else(|| panic!("{a} not seen by monitor: {report:#}"));
        assert_eq!(s["sensor"], 0);
        // Every datagram the simulated tracker sent arrived (loopback loses nothing).
        assert_eq!(s["samples"].as_u64(), Some(sent), "{s:#}");
        assert!(sent > 250, "{sent} samples in 4 s");
        assert_eq!(s["missed"], 0);
        let rate = s["rate_hz"].as_f64().unwrap();
        assert!((90.0..=110.0).contains(&rate), "{}: {rate} Hz", a["mac"]);
    }
    let trackers = report["trackers"].as_array().unwrap();
    assert!(
        trackers
            .iter()
            .all(|t| t["protocol_version"] == 22 && t["lost"] == 0)
    );
}

#[test]
fn slimevr_options_are_checked() {
    let out = Command::new(MOCAP)
        .args(["monitor", "--slimevr", "--duration", "1", "/dev/ttyUSB0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "ports and --slimevr together");
    let out = Command::new(MOCAP)
        .args([
            "monitor",
            "--udp-port",
            "7000",
            "--duration",
            "1",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "--udp-port without --slimevr");
    let out = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--slimevr",
            "127.0.0.1:9",
            "--mode",
            "raw",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--mode fused"));
    // A port in use is named.
    let taken = UdpSocket::bind("0.0.0.0:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let out = Command::new(MOCAP)
        .args([
            "monitor",
            "--slimevr",
            "--udp-port",
            &port.to_string(),
            "--duration",
            "1",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("0.0.0.0:{port}")) && err.contains("--udp-port"),
        "{err}"
    );
}

#[test]
fn the_table_lists_sensors_and_trackers() {
    let port = free_port();
    let child = Command::new(MOCAP)
        .args([
            "monitor",
            "--slimevr",
            "--udp-port",
            &port.to_string(),
            "--duration",
            "4",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start mocap monitor");
    let server: SocketAddr = ([127, 0, 0, 1], port).into();
    let mac = [0xDE, 0xAD, 0xBE, 0xEF, 0x00, 0x07];
    let mut t = Tracker::new(server, mac);
    assert!(t.connect(Duration::from_secs(20)), "no handshake reply");
    let mut q = Quats(5);
    for _ in 0..50 {
        t.send_rotations(&[(2, q.next_xyzw())]);
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("monitor output");
    let table = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("tracker de:ad:be:ef:00:07 connected from 127.0.0.1:"),
        "{stderr}"
    );
    let row = table
        .lines()
        .rev()
        .find(|l| l.starts_with("de:ad:be:ef:00:07/2"))
        .unwrap_or_else(|| panic!("no sensor row in\n{table}"));
    assert!(row.contains("slimevr") && row.contains(" 50 "), "{row}");
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("de:ad:be:ef:00:07 ") && l.contains("127.0.0.1:")),
        "no tracker row in\n{table}"
    );
    assert!(table.contains("50 samples in"), "{table}");
}

#[test]
fn datagrams_lost_by_the_simulated_trackers_are_counted_as_missed() {
    let port = free_port();
    let child = monitor(port, 8.0);
    let sim = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--slimevr",
            &format!("127.0.0.1:{port}"),
            "--preset",
            "sparse6",
            "--drop",
            "0.1",
            "--duration",
            "4",
            "--json",
        ])
        .output()
        .expect("run mocap simulate");
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let stdout = String::from_utf8_lossy(&sim.stdout);
    let summary: Value = serde_json::from_str(stdout.lines().nth(1).expect("summary")).unwrap();
    let dropped = summary["summary"]["dropped"].as_u64().unwrap();
    let report = finish(child);
    let list = sensors(&report);
    assert_eq!(list.len(), 6);
    let missed: u64 = list.iter().map(|s| s["missed"].as_u64().unwrap()).sum();
    let lost: u64 = report["trackers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["lost"].as_u64().unwrap())
        .sum();
    // ~10 % of 6 × 400 samples.
    assert!((120..=360).contains(&dropped), "{dropped} dropped");
    // A loss is seen when a later datagram arrives: only a tracker's last few can escape.
    assert!(
        lost <= dropped && lost + 6 * 3 >= dropped,
        "lost {lost}, dropped {dropped}"
    );
    assert!(
        missed <= lost && missed + 6 * 3 >= dropped,
        "missed {missed}, dropped {dropped}"
    );
}
