//! `mocap record --slimevr` with `mocap simulate --slimevr` as the trackers: the same
//! take session as serial links (T-pose, ski pose), sensors assigned by MAC, and the
//! take's limbs follow what the simulated actor performed; a sensor map (`--map`) learnt
//! by one take and kept by the next, which finds the actor dancing and calls it into the
//! calibration poses. Also the usage errors.

mod cli_run;
#[path = "../../mocap_ingest/tests/slimevr_emulator/mod.rs"]
mod slimevr_emulator;

use cli_run::{MOCAP, lines_of};
use mocap_core::bvh::Bvh;
use mocap_core::sim::{Prelude, Timeline, load_clip};
use mocap_core::skeleton::{Joint, SensorPreset};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    cli_run::temp_dir("slimevr_rec", name)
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
    let rx = lines_of(&mut record);
    let mut log = Vec::new();
    let port: u16 = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("record --slimevr says where it listens");
        log.push(line.clone());
        if let Some(port) = listening_port(&line) {
            break port;
        }
    };
    let sim = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--t-pose",
            "3",
            "--json",
            "--slimevr",
        ])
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
    // The prelude the suit played (`--t-pose 3`: the in-process default), and any call
    // for the poses it took (record's call as the suit starts is ignored unless a stalled
    // machine delayed it; then the actor did the poses again, and so does the truth).
    let mut truth = Timeline::new(&skeleton, clip, Prelude::default(), false);
    for line in String::from_utf8_lossy(&sim.stdout).lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if let Some(at) = v["called"]["at_s"].as_f64() {
            assert!(
                truth.recall(at),
                "the suit took a call its timeline refuses: {line}"
            );
        }
    }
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
    let rx = lines_of(&mut record);
    let mut next_line = || {
        rx.recv_timeout(Duration::from_secs(30))
            .expect("record --slimevr goes on talking")
    };
    let port: u16 = loop {
        if let Some(port) = listening_port(&next_line()) {
            break port;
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

/// The port in record's "listening for SlimeVR trackers on UDP ADDR:PORT …" line.
fn listening_port(line: &str) -> Option<u16> {
    let rest = line.strip_prefix("listening for SlimeVR trackers on UDP ")?;
    rest.split_whitespace()
        .next()?
        .rsplit(':')
        .next()?
        .parse()
        .ok()
}

/// Kills and reaps a child process when dropped (a failed assertion included).
struct Reaped(std::process::Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `record --slimevr` on `port` to the end (`on_listen` gets the port it listens
/// on); returns whether it succeeded and its stderr.
fn record_slimevr(port: u16, extra: &[&str], on_listen: impl FnOnce(u16)) -> (bool, String) {
    let mut child = Reaped(
        Command::new(MOCAP)
            .args(["record", "--slimevr", "--udp-port", &port.to_string()])
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let rx = lines_of(&mut child.0);
    let mut log = Vec::new();
    let mut on_listen = Some(on_listen);
    let end = std::time::Instant::now() + Duration::from_secs(120);
    loop {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(line) => {
                if let Some(port) = listening_port(&line)
                    && let Some(f) = on_listen.take()
                {
                    f(port);
                }
                log.push(line);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if std::time::Instant::now() > end {
                    panic!("record --slimevr did not end:\n{}", log.join("\n"));
                }
            }
        }
    }
    (child.0.wait().unwrap().success(), log.join("\n"))
}

/// The assignment lines a take printed, as (sensor, bone): `MAC/IMU → Bone (name)` in
/// discovery order, `  MAC/IMU = Bone (name)` under "trackers' bones from FILE:".
fn printed_assignment(log: &str, separator: &str) -> Vec<(String, String)> {
    log.lines()
        .filter_map(|l| {
            let (sensor, rest) = l.trim_start().split_once(separator)?;
            Some((
                sensor.to_owned(),
                rest.split_whitespace().next()?.to_owned(),
            ))
        })
        .collect()
}

/// A map file read with an independent TOML parser, as (sensor, bone).
fn map_file(path: &std::path::Path) -> Vec<(String, String)> {
    let v: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["sensor"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["slimevr"].as_str().unwrap().to_owned(),
                e["bone"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

#[test]
fn a_sensor_map_is_learnt_once_kept_after_and_the_dancing_actor_is_called_to_calibrate() {
    let dir = temp_dir("map");
    let map = dir.join("trackers.toml");
    let map_arg = map.to_str().unwrap().to_owned();
    let take = |n: u32| {
        dir.join(format!("take{n}.bvh"))
            .to_str()
            .unwrap()
            .to_owned()
    };
    // The simulator keeps dancing between the takes (`--loop`), as a person wearing the
    // trackers would.
    let sim = std::sync::Arc::new(std::sync::Mutex::new(None::<Reaped>));
    let start_sim = {
        let sim = sim.clone();
        move |port: u16| {
            let child = Command::new(MOCAP)
                .args([
                    "simulate",
                    "--clip",
                    CLIP,
                    "--loop",
                    "--json",
                    "--duration",
                    "600",
                ])
                .arg("--slimevr")
                .arg(format!("127.0.0.1:{port}"))
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            *sim.lock().unwrap() = Some(Reaped(child));
        }
    };
    // The first take: no map yet, so discovery order, saved once calibrated.
    let (ok, first) = record_slimevr(
        0,
        &["--map", &map_arg, "--duration", "1", "--out", &take(1)],
        start_sim,
    );
    assert!(ok, "{first}");
    let port = first.lines().find_map(listening_port).unwrap();
    assert!(
        first.contains("saved which tracker is which bone to"),
        "{first}"
    );
    let first_frame0: f64 = first
        .lines()
        .find_map(|l| l.split("; frame 0 at ").nth(1))
        .and_then(|r| r.trim_end_matches(" s").parse().ok())
        .unwrap_or_else(|| panic!("no calibration in\n{first}"));
    let learnt = printed_assignment(&first, " → ");
    assert_eq!(learnt.len(), 10, "{first}");
    let bones: Vec<String> = SensorPreset::Thesis10
        .sites()
        .iter()
        .map(|s| s.joint.name().to_owned())
        .collect();
    assert_eq!(
        learnt.iter().map(|(_, b)| b.clone()).collect::<Vec<_>>(),
        bones,
        "discovery order fills the thesis bones in order"
    );
    assert_eq!(map_file(&map), learnt, "the map holds what the take used");
    let saved = std::fs::read(&map).unwrap();

    // The second take, with the actor dancing: the map decides, and the call brings the
    // actor into the poses, so the first capture calibrates.
    let (ok, second) = record_slimevr(
        port,
        &["--map", &map_arg, "--duration", "1", "--out", &take(2)],
        |_| {},
    );
    let mut sim = sim.lock().unwrap().take().expect("the simulator ran");
    let _ = sim.0.kill();
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut sim.0.stdout.take().unwrap(), &mut stdout).unwrap();
    // When the simulated actor took a call, seconds on its clock (which started with the
    // first take's first orientation, as that take's clock did).
    let calls: Vec<f64> = stdout
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["called"]["at_s"].as_f64())
        .collect();
    assert!(ok, "{second}");
    assert!(!second.contains("calibration failed"), "{second}");
    assert!(
        second.contains("calibrated (10 sensors, TwoPose)"),
        "{second}"
    );
    assert!(
        printed_assignment(&second, " → ").is_empty(),
        "nothing assigned by discovery:\n{second}"
    );
    assert_eq!(
        printed_assignment(&second, " = "),
        learnt,
        "the second take's bones are the map's:\n{second}"
    );
    assert_eq!(
        std::fs::read(&map).unwrap(),
        saved,
        "the map is left as it was"
    );
    // The second take called the actor, dancing since the first take's frame 0, into
    // the poses (the first take's own call, as the actor started, is ignored unless a
    // stalled machine delayed it; then the actor did the poses once more).
    assert!(
        calls.last().is_some_and(|&at| at > first_frame0),
        "calls at {calls:?} s, the first take's frame 0 at {first_frame0} s"
    );
    assert!(calls.len() <= 2, "{calls:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_sensor_map_is_refused_before_anything_starts() {
    let dir = temp_dir("badmap");
    let link_map = dir.join("links.toml");
    std::fs::write(
        &link_map,
        "[[sensor]]\nlink = 0\nid = \"m\"\nbone = \"Head\"\n",
    )
    .unwrap();
    let garbage = dir.join("garbage.toml");
    std::fs::write(&garbage, "garbage [").unwrap();
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "sensor = []\n").unwrap();
    let out = dir.join("take.bvh");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(MOCAP)
            .args(["record", "--udp-port", "0"])
            .args(args)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    // `--slimevr --map MAP --out OUT`.
    let with_map = |map: &std::path::Path, out: &std::path::Path| {
        vec![
            os("--slimevr"),
            os("--map"),
            map.into(),
            os("--out"),
            out.into(),
        ]
    };
    let new_map = dir.join("new.toml");
    let dangling = dir.join("dangling.toml");
    std::os::unix::fs::symlink(dir.join("nowhere.toml"), &dangling).unwrap();
    for (args, says) in [
        (with_map(&link_map, &out), "slimevr = \"MAC/IMU\""),
        (with_map(&garbage, &out), "garbage.toml"),
        (with_map(&empty, &out), "names no sensor"),
        (with_map(&link_map, &link_map), "same file"),
        (with_map(&new_map, &new_map), "same file"),
        (with_map(&dangling, &out), "a symbolic link to nothing"),
        (
            vec![
                os("--map"),
                link_map.clone().into(),
                os("--port"),
                os("/dev/null"),
                os("--out"),
                out.clone().into(),
            ],
            "pass --slimevr too",
        ),
        (
            [
                with_map(&link_map, &out),
                vec![os("--assign"), os("02:6d:6f:63:00:00=Head")],
            ]
            .concat(),
            "cannot be used with",
        ),
    ] {
        let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let (code, stderr) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    assert!(!out.exists() && !new_map.exists(), "nothing was written");
    std::fs::remove_dir_all(&dir).unwrap();
}
