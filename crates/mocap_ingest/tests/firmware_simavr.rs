//! The real sensor firmware (`firmware/`), compiled for the ATmega328P, boots in simavr with a
//! simulated MPU-6050 on I2C that follows a scripted motion; its UART is a pseudo-terminal
//! that the real [`Ingest`] reads, exactly as it reads an HC-05's `/dev/rfcomm0`.
//!
//! What is checked, in degrees against the scripted truth, on the firmware's own clock (the
//! simulator runs faster or slower than real time, so host arrival times mean nothing here):
//! - **Calibration, then raw mode** (the default firmware): the calibration sketch finds the
//!   simulated sensor's biases and stores them in EEPROM; the sensor firmware boots with that
//!   EEPROM, streams raw 6-axis binary frames at 200 Hz, and the host fuses them with
//!   [`Mahony`] on the frames' device timestamps. The result must follow the rotation.
//! - **On-board fusion**: the binary-orientation build (timestamps on every frame) and the
//!   seed-text build (no timestamps: sample `k` is taken `k / 100` s after the start byte).
//!
//! Needs avr-gcc, Debian's Arduino core and simavr (see `.ci/run`). Without them the build
//! script marks these tests ignored (`cargo test` lists them as such); under `CI=true` they
//! run and fail.

use mocap_core::fusion::OrientationFilter;
use mocap_core::fusion::{FusionMode, mahony::Mahony};
use mocap_core::glam::{DQuat, DVec3, Quat};
use mocap_core::protocol::{ErrorCounts, Protocol};
use mocap_core::sample::{DecodedSample, Payload};
use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The scripted motion: rest, then a constant-rate rotation about this axis (sensor frame,
/// normalised by the simulator) starting this long after the start byte.
const AXIS: [f64; 3] = [2.0, 1.0, 0.5];
const RATE_DPS: f64 = 90.0;
const MOTION_DELAY_S: f64 = 0.5;
/// Simulated seconds streamed after the start byte.
const RUN_S: f64 = 3.0;
const MAX_ERROR_DEG: f64 = 5.0;

fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware")
}

/// Why the firmware cannot be built and simulated here, if it cannot.
fn missing_tools() -> Option<String> {
    let avr_gcc = Command::new("avr-gcc")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !avr_gcc {
        return Some(
            "avr-gcc not found (apt-get install gcc-avr avr-libc arduino-core-avr)".into(),
        );
    }
    for (file, package) in [
        (
            "/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h",
            "arduino-core-avr",
        ),
        (
            "/usr/include/simavr/sim_avr.h",
            "simavr libsimavr-dev libelf-dev",
        ),
    ] {
        if !Path::new(file).exists() {
            return Some(format!("{file} not found (apt-get install {package})"));
        }
    }
    None
}

/// Builds the firmware images and the simulator once per test run.
fn build() -> PathBuf {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let result = BUILT.get_or_init(|| {
        if let Some(why) = missing_tools() {
            return Err(why);
        }
        let out = Command::new("make")
            .arg("-C")
            .arg(firmware_dir())
            .arg("sim")
            .output()
            .map_err(|e| format!("cannot run make: {e}"))?;
        if !out.status.success() {
            panic!(
                "make -C firmware sim failed:\n{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        Ok(firmware_dir().join("build"))
    });
    match result {
        Ok(dir) => dir.clone(),
        Err(why) => panic!("the firmware simulation cannot run: {why}"),
    }
}

/// A running `mocap_sim`, its `mocap_sim: ...` report lines arriving on a channel.
struct Sim {
    child: Child,
    lines: mpsc::Receiver<String>,
    log: Vec<String>,
}

impl Sim {
    fn spawn(build: &Path, args: &[&str], stdout: Stdio) -> Sim {
        let mut child = Command::new(build.join("sim/mocap_sim"))
            .args(args)
            .stdout(stdout)
            .stderr(Stdio::piped())
            .spawn()
            .expect("start mocap_sim");
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Sim {
            child,
            lines,
            log: Vec::new(),
        }
    }

    /// Waits for a report line starting with `mocap_sim: {prefix}` (or finds it among those
    /// already seen); returns the rest.
    fn expect(&mut self, prefix: &str, timeout: Duration) -> String {
        let end = Instant::now() + timeout;
        let wanted = format!("mocap_sim: {prefix}");
        if let Some(rest) = self.log.iter().find_map(|l| l.strip_prefix(&wanted)) {
            return rest.trim().to_owned();
        }
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.log.push(line.clone());
                    if let Some(rest) = line.strip_prefix(&wanted) {
                        return rest.trim().to_owned();
                    }
                }
                Err(_) => panic!(
                    "no `{wanted}` from the simulator; it said:\n{}",
                    self.log.join("\n")
                ),
            }
        }
    }

    /// Waits for the simulator to finish its run; returns its speed report.
    fn finish(mut self) -> String {
        let report = self.expect("simulated", Duration::from_secs(120));
        let status = self.child.wait().expect("wait for mocap_sim");
        assert!(
            status.success(),
            "mocap_sim failed: {report}\n{}",
            self.log.join("\n")
        );
        format!("simulated {report}")
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The first number in `s` (after `prefix`).
fn number_after(s: &str, prefix: &str) -> f64 {
    let rest = &s[s
        .find(prefix)
        .unwrap_or_else(|| panic!("`{prefix}` in `{s}`"))
        + prefix.len()..];
    let token: String = rest
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    token
        .parse()
        .unwrap_or_else(|_| panic!("number after `{prefix}` in `{s}`"))
}

/// The scripted truth, sensor → world, at simulated time `t_us`.
fn truth(motion_start_us: f64, t_us: f64) -> DQuat {
    truth_of(AXIS, RATE_DPS, motion_start_us, t_us)
}

/// A rotation at `rate_dps` about `axis` from `motion_start_us`, at `t_us`.
fn truth_of(axis: [f64; 3], rate_dps: f64, motion_start_us: f64, t_us: f64) -> DQuat {
    let angle = rate_dps.to_radians() * ((t_us - motion_start_us) * 1e-6).max(0.0);
    DQuat::from_axis_angle(DVec3::from_array(axis).normalize(), angle)
}

/// How well a stream followed its scripted rotation.
struct Followed {
    samples: usize,
    while_rotating: usize,
    turned_deg: f64,
    worst_deg: f64,
}

impl std::fmt::Display for Followed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} samples, {} while rotating ({:.0}° turned), worst error {:.2}°",
            self.samples, self.while_rotating, self.turned_deg, self.worst_deg
        )
    }
}

impl Followed {
    fn assert_follows(&self, what: &str) {
        assert!(
            self.while_rotating >= 100 && self.turned_deg > 90.0,
            "{what}: {self}"
        );
        assert!(self.worst_deg < MAX_ERROR_DEG, "{what} off: {self}");
    }
}

/// Fuses one sensor's raw samples on the host with Mahony on their device timestamps and
/// compares every estimate with the scripted rotation.
fn fuse_raw(raw: &[&DecodedSample], axis: [f64; 3], rate_dps: f64, motion_us: f64) -> Followed {
    let mut filter = Mahony::new(FusionMode::SixAxis);
    let mut previous: Option<f64> = None;
    let mut worst: f64 = 0.0;
    let mut while_rotating = 0;
    let mut last = 0.0;
    for s in raw {
        let Payload::Raw(imu) = s.payload else {
            panic!("not a raw sample: {s:?}")
        };
        let t = f64::from(s.device_time_us.expect("binary frames carry device time"));
        let dt = previous.map_or(0.005, |p| (t - p) * 1e-6);
        previous = Some(t);
        filter
            .update_f32(imu.gyro, imu.accel, None, dt as f32)
            .expect("a valid sample");
        let error = angle_deg(
            filter.orientation_f64(),
            truth_of(axis, rate_dps, motion_us, t),
        );
        worst = worst.max(error);
        while_rotating += usize::from(t > motion_us);
        last = t;
    }
    Followed {
        samples: raw.len(),
        while_rotating,
        turned_deg: rate_dps.abs() * (last - motion_us).max(0.0) * 1e-6,
        worst_deg: worst,
    }
}

fn angle_deg(a: DQuat, b: DQuat) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos().to_degrees()
}

const SIM_BIAS: [&str; 5] = [
    "--gyro-bias",
    "1.5,-2.0,0.8",
    "--accel-bias",
    "0.02,-0.03,0.05",
    "--noise",
];

/// What one firmware image streamed into the ingest over the simulator's pty.
struct Streamed {
    samples: Vec<DecodedSample>,
    /// Rejected lines or frames, by kind.
    errors: ErrorCounts,
    /// When the ingest's start byte reached the AVR, simulated µs.
    start_us: f64,
    /// When the firmware sent its first byte, simulated µs.
    first_output_us: f64,
    /// When the rotation began, simulated µs.
    motion_us: f64,
    /// The simulator's speed report.
    report: String,
}

fn stream(build: &Path, elf: &str, protocol: Protocol, extra: &[&str]) -> Streamed {
    let elf = build.join(elf);
    let delay = MOTION_DELAY_S.to_string();
    let run = RUN_S.to_string();
    let rotate = format!("{},{},{},{RATE_DPS}", AXIS[0], AXIS[1], AXIS[2]);
    let mut args = vec![
        "--firmware",
        elf.to_str().unwrap(),
        "--rotate",
        &rotate,
        "--motion-delay",
        &delay,
        "--run-after-start",
        &run,
    ];
    args.extend_from_slice(extra);
    let mut sim = Sim::spawn(build, &args, Stdio::null());
    let pty = sim.expect("pty", Duration::from_secs(20));
    let mut ingest = Ingest::new(IngestConfig::default());
    ingest.add_link(LinkConfig::new(pty).with_protocol(protocol));
    let start_us = number_after(&sim.expect("start byte at", Duration::from_secs(20)), "");
    let motion_us = number_after(
        &sim.expect("rotation about", Duration::from_secs(5)),
        "from",
    );
    let first_output_us = number_after(
        &sim.expect("first output byte at", Duration::from_secs(20)),
        "",
    );
    let report = sim.finish();
    // The simulator lingers briefly after its run so the last bytes are read; take them all.
    let mut samples = Vec::new();
    let quiet_for = Duration::from_millis(300);
    while let Ok(event) = ingest.receiver().recv_timeout(quiet_for) {
        if let IngestEvent::Sample(s) = event {
            samples.push(s.sample);
        }
    }
    let errors = ingest.stats().remove(0).1.errors;
    Streamed {
        errors,
        samples,
        start_us,
        first_output_us,
        motion_us,
        report,
    }
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc, arduino-core-avr and simavr (apt-get install gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev)"
)]
fn calibration_then_raw_stream_follows_the_rotation_on_device_time() {
    let build = build();
    let dir = std::env::temp_dir().join(format!("mocap-firmware-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let eeprom = dir.join("eeprom.bin");
    let _ = std::fs::remove_file(&eeprom);
    let eeprom = eeprom.to_str().unwrap();

    // 1. Calibration sketch on the biased, noisy sensor lying flat and still.
    let elf = build.join("mocap_calibrate.elf");
    let mut args = vec![
        "--firmware",
        elf.to_str().unwrap(),
        "--stdout",
        "--start-at",
        "0.1",
        "--seconds",
        "30",
    ];
    args.extend_from_slice(&["--until", "stored in EEPROM", "--eeprom", eeprom]);
    args.extend_from_slice(&SIM_BIAS);
    let mut sim = Sim::spawn(&build, &args, Stdio::piped());
    let stdout = sim.child.stdout.take().unwrap();
    let report = sim.finish();
    let text: Vec<String> = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .collect();
    eprintln!("calibration: {report}\n{}", text.join("\n"));
    let offsets = text
        .iter()
        .find(|l| l.starts_with("offsets gyro"))
        .expect("the sketch printed its offsets");
    // "offsets gyro X Y Z accel X Y Z (counts at 250 deg/s, 2 g)"
    let counts: Vec<f64> = offsets
        .split('(')
        .next()
        .unwrap()
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(counts.len(), 6, "{offsets}");
    // The simulated biases in counts at ±250 °/s (131 LSB per °/s) and ±2 g (16384 LSB per g).
    let expected = [
        1.5 * 131.0,
        -2.0 * 131.0,
        0.8 * 131.0,
        0.02 * 16384.0,
        -0.03 * 16384.0,
        0.05 * 16384.0,
    ];
    for (i, (got, want)) in counts.iter().zip(expected).enumerate() {
        let tolerance = if i < 3 { 2.0 } else { 12.0 };
        assert!(
            (got - want).abs() <= tolerance,
            "offset {i}: {got} counts, bias is {want}"
        );
    }
    assert!(
        text.iter().any(|l| l == "calibration stored in EEPROM"),
        "{text:?}"
    );

    // 2. The default firmware (raw 6-axis at 200 Hz) with that EEPROM, same sensor, rotating.
    let mut extra = vec!["--eeprom", eeprom];
    extra.extend_from_slice(&SIM_BIAS);
    let Streamed {
        samples,
        errors,
        start_us,
        motion_us,
        report,
        ..
    } = stream(&build, "mocap_sensor.elf", Protocol::Binary, &extra);
    assert_eq!(errors.total(), 0, "decode errors: {errors:?}");
    eprintln!("raw stream: {report}");
    let raw: Vec<_> = samples
        .iter()
        .filter(|s| matches!(s.payload, Payload::Raw(_)))
        .collect();
    let status: Vec<_> = samples
        .iter()
        .filter_map(|s| {
            if let Payload::Status(st) = s.payload {
                Some(st)
            } else {
                None
            }
        })
        .collect();
    assert!(
        raw.len() >= 400,
        "only {} raw samples in {RUN_S} simulated seconds",
        raw.len()
    );
    assert!(!status.is_empty(), "no status frames");
    for st in &status {
        assert_eq!(st.flags & 1, 1, "offsets-loaded flag missing: {st:?}");
        assert!(
            (st.battery_mv as i32 - 5000).abs() < 100,
            "supply {} mV",
            st.battery_mv
        );
    }

    // Device clock: 200 Hz, no sequence gaps.
    let times: Vec<f64> = raw
        .iter()
        .map(|s| f64::from(s.device_time_us.unwrap()))
        .collect();
    let period = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    assert!((period - 5000.0).abs() < 50.0, "mean period {period:.1} µs");
    for pair in raw.windows(2) {
        assert_eq!(
            pair[1].sequence.unwrap(),
            pair[0].sequence.unwrap().wrapping_add(1),
            "gap"
        );
    }
    // micros() lags the simulated clock by the few µs the AVR spends before it starts timer 0.
    assert!(
        times[0] > start_us - 1_000.0 && times[0] < start_us + 10_000.0,
        "first sample at {} µs, start at {start_us}",
        times[0]
    );

    let fused = fuse_raw(&raw, AXIS, RATE_DPS, motion_us);
    eprintln!("raw stream: {fused}");
    fused.assert_follows("host-fused raw stream");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc, arduino-core-avr and simavr (apt-get install gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev)"
)]
fn on_board_fusion_binary_orientation_follows_the_rotation() {
    let build = build();
    let Streamed {
        samples,
        errors,
        motion_us,
        report,
        ..
    } = stream(
        &build,
        "mocap_sensor_quat.elf",
        Protocol::Binary,
        &["--noise"],
    );
    eprintln!("orientation stream: {report}");
    assert_eq!(errors.total(), 0, "decode errors: {errors:?}");
    let mut worst: f64 = 0.0;
    let mut count = 0;
    let mut after_motion = 0;
    for s in &samples {
        let Payload::Orientation(q) = s.payload else {
            continue;
        };
        let t = f64::from(s.device_time_us.unwrap());
        worst = worst.max(angle_deg(q.as_dquat(), truth(motion_us, t)));
        count += 1;
        after_motion += usize::from(t > motion_us);
    }
    eprintln!(
        "orientation stream: {count} samples, {after_motion} while rotating, worst error {worst:.2}°"
    );
    assert!(
        count >= 400 && after_motion >= 100,
        "{count} samples, {after_motion} while rotating"
    );
    assert!(worst < MAX_ERROR_DEG, "on-board fusion off by {worst:.2}°");
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc, arduino-core-avr and simavr (apt-get install gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev)"
)]
fn on_board_fusion_text_lines_follow_the_rotation_by_sample_index() {
    let build = build();
    let Streamed {
        samples,
        errors,
        first_output_us,
        motion_us,
        report,
        ..
    } = stream(
        &build,
        "mocap_sensor_text.elf",
        Protocol::Text,
        &["--noise"],
    );
    eprintln!("text stream: {report}");
    assert_eq!(errors.total(), 0, "decode errors: {errors:?}");
    let quats: Vec<Quat> = samples
        .iter()
        .filter_map(|s| {
            if let Payload::Orientation(q) = s.payload {
                Some(q)
            } else {
                None
            }
        })
        .collect();
    // 100 Hz from the first line on (the firmware's first byte); two decimals (≈ 0.6° worst).
    let expected = (RUN_S * 100.0) as usize;
    assert!(
        quats.len().abs_diff(expected) <= 2,
        "{} lines for {RUN_S} s at 100 Hz",
        quats.len()
    );
    let mut worst: f64 = 0.0;
    for (k, q) in quats.iter().enumerate() {
        let t = first_output_us + k as f64 * 10_000.0;
        worst = worst.max(angle_deg(q.as_dquat(), truth(motion_us, t)));
    }
    eprintln!(
        "text stream: {} lines, worst error {worst:.2}°",
        quats.len()
    );
    assert!(worst < MAX_ERROR_DEG, "text stream off by {worst:.2}°");
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc, arduino-core-avr and simavr (apt-get install gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev)"
)]
fn master_forwards_its_slave_over_software_serial() {
    let build = build();
    // Two boards with the same default firmware, the second with its role jumper to GND,
    // wired master D11 -> slave D10 and back; each with its own simulated MPU-6050.
    const SLAVE_AXIS: [f64; 3] = [0.0, 1.0, -1.0];
    const SLAVE_RATE_DPS: f64 = -60.0;
    let elf = build.join("mocap_sensor.elf");
    let slave_rotate = format!(
        "{},{},{},{SLAVE_RATE_DPS}",
        SLAVE_AXIS[0], SLAVE_AXIS[1], SLAVE_AXIS[2]
    );
    let extra = [
        "--slave",
        elf.to_str().unwrap(),
        "--slave-rotate",
        &slave_rotate,
        "--noise",
    ];
    let Streamed {
        samples,
        errors,
        motion_us,
        report,
        ..
    } = stream(&build, "mocap_sensor.elf", Protocol::Binary, &extra);
    eprintln!("pair: {report}; rejected frames: {errors:?}");
    // A bit misread by SoftwareSerial corrupts a forwarded frame; the CRC catches it.
    assert!(
        errors.total() as f64 <= 0.01 * samples.len() as f64,
        "{} of {} frames rejected: {errors:?}",
        errors.total(),
        samples.len()
    );
    let of = |id: u8| -> Vec<&DecodedSample> {
        samples
            .iter()
            .filter(|s| s.sensor.0 == id && matches!(s.payload, Payload::Raw(_)))
            .collect()
    };
    let (master, slave) = (of(b'm'), of(b's'));
    // The master samples at 200 Hz, the slave at 100 Hz (SoftwareSerial's limit, config.h).
    for (name, raw, rate) in [("master", &master, 200.0), ("slave", &slave, 100.0)] {
        assert!(
            raw.len() as f64 >= 0.95 * rate * RUN_S,
            "{name}: {} samples in {RUN_S} s",
            raw.len()
        );
        let gaps: u32 = raw
            .windows(2)
            .map(|w| {
                u32::from(
                    w[1].sequence
                        .unwrap()
                        .wrapping_sub(w[0].sequence.unwrap())
                        .wrapping_sub(1),
                )
            })
            .sum();
        assert!(
            gaps as f64 <= 0.01 * raw.len() as f64,
            "{name}: {gaps} samples missed"
        );
    }
    let slave_status: Vec<_> = samples
        .iter()
        .filter(|s| s.sensor.0 == b's' && matches!(s.payload, Payload::Status(_)))
        .collect();
    assert!(
        !slave_status.is_empty(),
        "the slave's status frames are forwarded too"
    );
    let fused = fuse_raw(&master, AXIS, RATE_DPS, motion_us);
    eprintln!("pair, master: {fused}");
    fused.assert_follows("master");
    let fused = fuse_raw(&slave, SLAVE_AXIS, SLAVE_RATE_DPS, motion_us);
    eprintln!("pair, slave: {fused}");
    fused.assert_follows("slave");
}

#[test]
#[cfg_attr(
    not(has_simavr),
    ignore = "needs avr-gcc, arduino-core-avr and simavr (apt-get install gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev)"
)]
fn text_numbers_print_exactly_as_arduino_prints_them_on_the_avr() {
    let build = build();
    // The print_check image prints 10100 values both with Arduino's Print::print(float, d)
    // and with the firmware's encoder, on the simulated ATmega328P, and reports differences.
    let elf = build.join("print_check.elf");
    let args = [
        "--firmware",
        elf.to_str().unwrap(),
        "--stdout",
        "--seconds",
        "60",
        "--until",
        " mismatches",
    ];
    let mut sim = Sim::spawn(&build, &args, Stdio::piped());
    let stdout = sim.child.stdout.take().unwrap();
    let report = sim.finish();
    let text: Vec<String> = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .collect();
    eprintln!("print check: {report}\n{}", text.join("\n"));
    let summary = text
        .iter()
        .find(|l| l.starts_with("print_check:"))
        .expect("the check finished");
    assert!(
        number_after(summary, "print_check:") >= 10_000.0,
        "{summary}"
    );
    assert_eq!(number_after(summary, "values,"), 0.0, "{}", text.join("\n"));
}
