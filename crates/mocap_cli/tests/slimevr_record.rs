//! `mocap record --slimevr` with `mocap simulate --slimevr` as the trackers: the same
//! take session as serial links (T-pose, ski pose), sensors assigned by MAC, and the
//! take's limbs follow what the simulated actor performed. Also the usage errors.

#[path = "../../mocap_ingest/tests/slimevr_emulator/mod.rs"]
mod slimevr_emulator;

use mocap_core::bvh::Bvh;
use mocap_core::sim::{Prelude, Timeline, load_clip};
use mocap_core::skeleton::{Joint, SensorPreset};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "mocap_cli_slimevr_rec_{name}_{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const LIMBS: [(Joint, Joint); 8] = [
    (Joint::LeftUpperArm, Joint::LeftLowerArm),
    (Joint::LeftLowerArm, Joint::LeftHand),
    (Joint::RightUpperArm, Joint::RightLowerArm),
    (Joint::RightLowerArm, Joint::RightHand),
    (Joint::LeftUpperLeg, Joint::LeftLowerLeg),
    (Joint::LeftLowerLeg, Joint::LeftFoot),
    (Joint::RightUpperLeg, Joint::RightLowerLeg),
    (Joint::RightLowerLeg, Joint::RightFoot),
];

#[test]
fn simulated_trackers_calibrate_and_record() {
    let dir = temp_dir("take");
    let take = dir.join("take.bvh");
    // simulate --slimevr gives sensor i the MAC 02:6d:6f:63:00:i (its --json says so too).
    let mut args: Vec<String> = [
        "record",
        "--slimevr",
        "--udp-port",
        "0",
        "--countdown",
        "1.9",
        "--duration",
        "8",
        "--out",
    ]
    .map(String::from)
    .to_vec();
    args.push(take.to_str().unwrap().into());
    for (i, site) in SensorPreset::Thesis10.sites().iter().enumerate() {
        args.push("--assign".into());
        args.push(format!("02:6d:6f:63:00:{i:02x}/0={}", site.joint.name()));
    }
    let mut record = Command::new(MOCAP)
        .args(&args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = record.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut log = Vec::new();
    let port: u16 = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("record --slimevr says where it listens");
        log.push(line.clone());
        if let Some(rest) = line.strip_prefix("listening for SlimeVR trackers on UDP ") {
            let addr = rest.split_whitespace().next().unwrap();
            break addr.rsplit(':').next().unwrap().parse().unwrap();
        }
    };
    let sim = Command::new(MOCAP)
        .args(["simulate", "--clip", CLIP, "--t-pose", "3", "--slimevr"])
        .arg(format!("127.0.0.1:{port}"))
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let status = record.wait().unwrap();
    while let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
        log.push(line);
    }
    let log = log.join("\n");
    assert!(status.success(), "{log}");
    // "calibrated (10 sensors, TwoPose); frame 0 at X s" (seconds since the first sample).
    let frame0: f64 = log
        .lines()
        .find_map(|l| l.split("; frame 0 at ").nth(1))
        .and_then(|r| r.trim_end_matches(" s").parse().ok())
        .unwrap_or_else(|| panic!("no calibration in\n{log}"));
    assert!(log.contains("calibrated (10 sensors, TwoPose)"), "{log}");

    let bvh = Bvh::parse(std::fs::read(&take).unwrap()).unwrap();
    assert_eq!(bvh.frame_count(), 800);
    let (skeleton, clip) = load_clip(&std::fs::read(CLIP).unwrap(), 1.75).unwrap();
    // The prelude the suit played (`--t-pose 3`: the in-process default).
    let truth = Timeline::new(&skeleton, clip, Prelude::default(), false);
    // The suit's clock starts when its first tracker is answered, ours with the first
    // orientation: the same instant to a few milliseconds. Find it (±0.1 s).
    let error_at = |shift: f64| -> f64 {
        let mut sum = 0.0;
        for k in (0..bvh.frame_count()).step_by(4) {
            let t = frame0 + k as f64 * bvh.frame_time() + shift;
            let world = skeleton.forward_kinematics(&truth.pose_at(t));
            let w = bvh.world_transforms(k);
            for (a, b) in LIMBS {
                let p = |j: Joint| w[bvh.joint_index(j.name()).unwrap()].position;
                let dir = p(b) - p(a);
                let want = (world.position(b).unwrap() - world.position(a).unwrap()).as_dvec3();
                sum += dir
                    .normalize()
                    .dot(want.normalize())
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
            }
        }
        sum / ((bvh.frame_count() / 4) as f64 * LIMBS.len() as f64)
    };
    let (shift, mean) = (-20..=20)
        .map(|i| i as f64 * 0.005)
        .map(|s| (s, error_at(s)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    println!(
        "record --slimevr: limbs {mean:.2}° mean against the performance (clock offset {shift:+.3} s)"
    );
    assert!(mean <= 3.0, "{mean}° at {shift} s\n{log}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn slimevr_options_need_slimevr() {
    for args in [
        &[
            "record",
            "--udp-port",
            "6969",
            "--port",
            "/dev/null",
            "--out",
            "x.bvh",
        ][..],
        &[
            "record",
            "--assign",
            "02:6d:6f:63:00:00=Head",
            "--port",
            "/dev/null",
            "--out",
            "x.bvh",
        ],
        &[
            "record",
            "--udp-port",
            "6969",
            "--vmc",
            "39539",
            "--out",
            "x.bvh",
        ],
    ] {
        let o = Command::new(MOCAP).args(args).output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let o = Command::new(MOCAP)
        .args(["record", "--slimevr", "--vmc", "39539", "--out", "x.bvh"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = Command::new(MOCAP)
        .args([
            "record",
            "--slimevr",
            "--assign",
            "nonsense",
            "--out",
            "x.bvh",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("MAC/IMU=BONE"));
}

/// Without `--assign`, sensors take the thesis layout's bones in the order their first
/// orientation arrives (trackers emulated from the documented format), IMU by IMU.
#[test]
fn sensors_take_bones_in_discovery_order() {
    let mut record = Command::new(MOCAP)
        .args(["record", "--slimevr", "--udp-port", "0", "--out"])
        .arg(temp_dir("discovery").join("never.bvh"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = record.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut next_line = || {
        rx.recv_timeout(Duration::from_secs(30))
            .expect("record --slimevr goes on talking")
    };
    let port: u16 = loop {
        let line = next_line();
        if let Some(rest) = line.strip_prefix("listening for SlimeVR trackers on UDP ") {
            let addr = rest.split_whitespace().next().unwrap();
            break addr.rsplit(':').next().unwrap().parse().unwrap();
        }
    };
    let server = ([127, 0, 0, 1], port).into();
    let (a, b) = ([0xA0, 0, 0, 0, 0, 0x0a], [0xA0, 0, 0, 0, 0, 0x0b]);
    let mut ta = slimevr_emulator::Tracker::new(server, a);
    let mut tb = slimevr_emulator::Tracker::new(server, b);
    assert!(ta.connect(Duration::from_secs(10)) && tb.connect(Duration::from_secs(10)));
    let q = [0.0, 0.0, 0.0, 1.0];
    let expect = |who: String, bone: &str, next_line: &mut dyn FnMut() -> String| loop {
        let line = next_line();
        if line.starts_with(&who) && line.contains(" → ") {
            assert!(line.contains(&format!("→ {bone} ")), "{line}");
            break;
        }
    };
    tb.send_rotations(&[(0, q)]);
    expect(
        format!("{}/0", slimevr_emulator::mac_string(b)),
        "Head",
        &mut next_line,
    );
    ta.send_rotations(&[(1, q)]);
    expect(
        format!("{}/1", slimevr_emulator::mac_string(a)),
        "Chest",
        &mut next_line,
    );
    ta.send_rotations(&[(0, q), (1, q)]);
    expect(
        format!("{}/0", slimevr_emulator::mac_string(a)),
        "LeftUpperArm",
        &mut next_line,
    );
    let _ = record.kill();
    let _ = record.wait();
}
