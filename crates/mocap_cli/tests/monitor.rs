//! `mocap monitor` as a user runs it: against a pseudo-terminal carrying an emulated
//! master+slave pair, and against ports that do not exist.

use mocap_core::glam::Quat;
use mocap_core::protocol::text;
use mocap_core::sample::SensorId;
use mocap_ingest::pty::{PtyLink, spawn_paced_writer};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");

#[test]
fn json_summary_reports_both_sensors_at_their_true_rates() {
    let pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    // Master at 200 Hz, slave at 100 Hz (every other tick), interleaved on one link.
    let writer = spawn_paced_writer(pty, 200.0, stop.clone(), |n, wire| {
        let q = Quat::from_rotation_x(n as f32 * 0.005);
        text::encode_line(SensorId(b'm'), q, 2, wire);
        if n % 2 == 0 {
            text::encode_line(SensorId(b's'), q.inverse(), 2, wire);
        }
        true
    });
    let out = Command::new(MOCAP)
        .args(["monitor", &path, "--duration", "3", "--json"])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON document");
    let sensors = summary["sensors"].as_array().unwrap();
    assert_eq!(sensors.len(), 2, "{summary:#}");
    for (id, truth) in [("m", 200.0), ("s", 100.0)] {
        let s = sensors
            .iter()
            .find(|s| s["id"] == id)
            .unwrap_or_else(|| panic!("sensor {id} missing: {summary:#}"));
        let rate = s["rate_hz"].as_f64().unwrap();
        assert!(
            (rate / truth - 1.0).abs() < 0.10,
            "sensor {id}: {rate} Hz, truth {truth}"
        );
        assert_eq!(s["link"], path.as_str());
        assert!(s["samples"].as_u64().unwrap() > (truth * 2.5) as u64);
        assert!(s["errors"].as_object().unwrap().is_empty());
    }
    let link = &summary["links"][0];
    assert_eq!(link["port"], path.as_str());
    assert_eq!(link["reconnects"], 0);
    assert!(link["bytes"].as_u64().unwrap() > 3 * 300 * 20);
}

#[test]
fn a_missing_port_is_a_clear_error() {
    let out = Command::new(MOCAP)
        .args(["monitor", "/dev/ttyNOPE-mocap", "--duration", "0.5"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/dev/ttyNOPE-mocap: no such port"),
        "{stderr}"
    );
    assert!(stderr.contains("no samples received"), "{stderr}");
}

#[test]
fn bad_arguments_are_rejected_before_anything_opens() {
    let out = Command::new(MOCAP)
        .args(["monitor", "/dev/null", "--protocol", "morse"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown protocol `morse`"));
    let out = Command::new(MOCAP)
        .args(["monitor", "/dev/null", "--duration", "-1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn corrupted_samples_that_still_parse_are_rejected_and_counted_by_kind() {
    let pty = PtyLink::open().unwrap();
    let path = pty.path().to_string_lossy().into_owned();
    let stop = Arc::new(AtomicBool::new(false));
    // A sensor held still, 250 lines at 100 Hz; every 20th has one flipped bit that keeps
    // the line valid and its norm within what two decimals carry (`0.10` → `0.00`: 11.5°).
    let writer = spawn_paced_writer(pty, 100.0, stop.clone(), |n, wire| {
        if n >= 250 {
            return false;
        }
        wire.extend_from_slice(if n % 20 == 10 {
            b"m0.15;0.00;0.05;0.98\r\n"
        } else {
            b"m0.15;0.10;0.05;0.98\r\n"
        });
        true
    });
    let out = Command::new(MOCAP)
        .args(["monitor", &path, "--duration", "4", "--json"])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let _pty = writer.join().unwrap();
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sensors = summary["sensors"].as_array().unwrap();
    assert_eq!(sensors.len(), 1, "{summary:#}");
    let m = &sensors[0];
    // 12 flips rejected as off the (resting) sensor's path; the first two lines were
    // withheld until confirmed; everything else passed.
    assert_eq!(m["errors"]["off_path"], 12, "{summary:#}");
    assert_eq!(m["rejected"], 12, "{summary:#}");
    assert_eq!(m["samples"], 250 - 12 - 2, "{summary:#}");
    assert_eq!(summary["links"][0]["errors"]["off_path"], 12, "{summary:#}");
    // The existing fields are all still there.
    for field in [
        "id",
        "link",
        "samples",
        "rate_hz",
        "missed",
        "errors",
        "last_seen_ms",
    ] {
        assert!(m.get(field).is_some(), "{field} missing: {summary:#}");
    }
}

/// The port is named by a long path (a link in a deep directory, as `simulate --link-dir`
/// makes): the columns widen with it, so every figure stays under its heading.
#[test]
fn the_table_shows_rejected_samples_per_sensor() {
    let pty = PtyLink::open().unwrap();
    let dir = std::env::temp_dir().join(format!(
        "mocap-monitor-a-directory-with-a-long-name-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("link0");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(pty.path(), &link).unwrap();
    let path = link.to_string_lossy().into_owned();
    assert!(path.len() > 40, "{path}");
    let stop = Arc::new(AtomicBool::new(false));
    let writer = spawn_paced_writer(pty, 100.0, stop.clone(), |n, wire| {
        if n >= 150 {
            return false;
        }
        wire.extend_from_slice(if n % 30 == 15 {
            b"m0.15;0.00;0.05;0.98\r\n"
        } else {
            b"m0.15;0.10;0.05;0.98\r\n"
        });
        true
    });
    let out = Command::new(MOCAP)
        .args(["monitor", &path, "--duration", "2.5"])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let _pty = writer.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    // The last table printed (not a terminal: once a second and at the end).
    let table = stdout.rsplit("mocap monitor").next().unwrap();
    let header = table.lines().nth(1).unwrap();
    let columns: Vec<&str> = header.split_whitespace().collect();
    let col = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    let row: Vec<&str> = table
        .lines()
        .find(|l| l.starts_with("m "))
        .unwrap_or_else(|| panic!("{table}"))
        .split_whitespace()
        .collect();
    // "RATE Hz" and "AGE ms" are two words each in the header, one value in a row.
    let value = |name: &str| {
        let i = col(name);
        let shift = usize::from(i > col("RATE"));
        row[i - shift]
    };
    assert_eq!(value("REJECTED"), "5", "{table}");
    assert_eq!(value("ERRORS"), "0", "{table}");
    assert!(table.contains("off_path=5"), "{table}");
    // Right-aligned figures end where their heading ends, in both tables.
    let ends_under = |header: &str, row: &str, heading: &str, value: &str| {
        let end = header.find(heading).unwrap() + heading.len();
        assert_eq!(&row[end - value.len()..end], value, "{heading}:\n{table}");
    };
    let sensor_row = table.lines().find(|l| l.starts_with("m ")).unwrap();
    ends_under(header, sensor_row, "REJECTED", "5");
    let port_header = table.lines().find(|l| l.starts_with("PORT")).unwrap();
    let port_row = table.lines().find(|l| l.starts_with(&path)).unwrap();
    ends_under(port_header, port_row, "REJECTED", "5");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `mocap ports --json` is what scripts read: one array, every port with its kind and its
/// adapter's latency timer (a number of milliseconds or null), and the same ports as the
/// table.
#[test]
fn ports_json_lists_every_port_with_its_latency_timer() {
    let json = Command::new(MOCAP)
        .args(["ports", "--json"])
        .output()
        .unwrap();
    assert!(json.status.success());
    let list: serde_json::Value =
        serde_json::from_slice(&json.stdout).expect("stdout is one JSON document");
    let list = list.as_array().expect("a JSON array");
    for p in list {
        let path = p["path"].as_str().expect("a path");
        assert!(path.starts_with("/dev/"), "{p}");
        assert!(
            ["usb", "bluetooth", "pci", "other"].contains(&p["kind"].as_str().unwrap()),
            "{p}"
        );
        assert!(p["description"].is_string(), "{p}");
        assert!(
            p.as_object().unwrap().contains_key("latency_timer_ms"),
            "{p}"
        );
        let timer = &p["latency_timer_ms"];
        assert!(
            timer.is_null() || timer.as_u64().is_some_and(|ms| ms <= 255),
            "{p}"
        );
    }
    let table = Command::new(MOCAP).arg("ports").output().unwrap();
    let table = String::from_utf8(table.stdout).unwrap();
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with("/dev/"))
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    let paths: Vec<&str> = list.iter().map(|p| p["path"].as_str().unwrap()).collect();
    assert_eq!(rows, paths, "{table}");
}
