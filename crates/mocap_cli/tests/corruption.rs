//! Corrupted serial lines, as a user meets them (issue 16): the simulated suit on
//! pseudo-terminals in the text protocol with one bit flipped in 5 % and in 20 % of the
//! lines (`mocap simulate --corrupt`), recorded with `mocap record --port …` ×5. The
//! calibration must succeed on the first try, and the take's limb error against the
//! performed clip must stay within 1.25× of the same run on clean links.
//!
//! The take starts when the calibration ends, on the recorder's clock; the simulator's
//! clock starts when the first link is opened. The offset between them is found by
//! searching the one that fits the truth best (the same search for every run), then the
//! error is the RMS angle between each sensor-driven joint's orientation in the BVH and in
//! the simulated performance. Run with `--nocapture` for the figures.

use mocap_core::bvh::Bvh;
use mocap_core::glam::DQuat;
use mocap_core::sim::{Prelude, Suit, SuitConfig, load_clip};
use mocap_core::skeleton::SensorPreset;
use std::path::{Path, PathBuf};
use std::process::Command;

mod cli_run;
use cli_run::{MOCAP, port_args, simulated_links};
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);
/// The simulator's T-pose hold: room around the recorder's 1.9 s countdown for the time
/// between the two processes' starts.
const T_POSE: f64 = 5.0;
const TAKE_SECONDS: f64 = 8.0;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_corrupt_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What one run produced: the recorder's messages and the take.
struct Run {
    log: String,
    bvh: Bvh,
}

/// `mocap simulate --pty … --corrupt P` and `mocap record --port …` against it.
fn record_over_ptys(corrupt: f64) -> Run {
    assert!(Path::new(CLIP).exists(), "{CLIP} is missing from the repo");
    let dir = temp_dir(&format!("{}", (corrupt * 100.0) as u32));
    let links = dir.join("links");
    let (t_pose, corrupt_p) = (T_POSE.to_string(), corrupt.to_string());
    let (mut sim, ports) = simulated_links(
        &links,
        &[
            "--clip",
            CLIP,
            "--loop",
            "--duration",
            "40",
            "--t-pose",
            &t_pose,
            "--corrupt",
            &corrupt_p,
        ],
    );
    let out = dir.join("take.bvh");
    let mut args: Vec<String> = vec!["record".into()];
    args.extend(port_args(&ports));
    args.extend(
        [
            "--countdown",
            "1.9",
            "--duration",
            &TAKE_SECONDS.to_string(),
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    let o = Command::new(MOCAP).args(&args).output().unwrap();
    let _ = sim.kill();
    let said = sim.wait_with_output().unwrap().stderr;
    let said = String::from_utf8_lossy(&said);
    // The truth below is the performance without calls: the record's call came with its
    // links' start bytes, within the suit's first half second (a link opened late would
    // have called the actor into the poses again, and the figures would not compare).
    assert!(!said.contains("the host called"), "{said}");
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "corrupt {corrupt}: {log}");
    let bvh = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    Run { log, bvh }
}

/// The simulated performance `mocap simulate --t-pose 5 --loop` plays (the truth does not
/// depend on the sensors' seed or errors).
fn performance() -> Suit {
    let (skeleton, clip) = load_clip(&std::fs::read(CLIP).unwrap(), 1.75).unwrap();
    let config = SuitConfig {
        prelude: Prelude {
            t_pose_hold: T_POSE,
            ..Prelude::default()
        },
        looping: true,
        ..SuitConfig::default()
    };
    Suit::new(config, skeleton, clip).unwrap()
}

/// RMS angle (degrees) over the sensor-driven joints of frames `every`-th frames, with
/// frame k at simulator time `offset + k / fps`.
fn rms_at(suit: &Suit, take: &[Vec<DQuat>], fps: f64, offset: f64, every: usize) -> f64 {
    let joints: Vec<_> = SensorPreset::Thesis10
        .sites()
        .iter()
        .map(|s| s.joint)
        .collect();
    let (mut sq, mut n) = (0.0, 0usize);
    for (k, frame) in take.iter().enumerate().step_by(every) {
        let (_, truth) = suit.truth_at(offset + k as f64 / fps);
        for (j, got) in joints.iter().zip(frame) {
            let e = truth.rotation(*j).unwrap().as_dquat().angle_between(*got);
            sq += e * e;
            n += 1;
        }
    }
    (sq / n as f64).sqrt().to_degrees()
}

/// The take's limb error against the performance, at the best-fitting clock offset, the
/// offset, and the error over each second of the take at that offset (a stall of the
/// machine shows in one second, a corruption the gates let through in all).
fn limb_error(suit: &Suit, bvh: &Bvh) -> (f64, f64, Vec<f64>) {
    let indices: Vec<usize> = SensorPreset::Thesis10
        .sites()
        .iter()
        .map(|s| bvh.joint_index(s.joint.name()).unwrap())
        .collect();
    let take: Vec<Vec<DQuat>> = (0..bvh.frame_count())
        .map(|k| {
            let w = bvh.world_transforms(k);
            indices.iter().map(|&i| w[i].rotation).collect()
        })
        .collect();
    let fps = bvh.fps();
    // The take starts when the calibration ends: after the ski-pose capture, before the
    // prelude's end. Coarse search on every 5th frame, then fine around the best.
    let best = |from: f64, to: f64, step: f64, every: usize| {
        let mut best = (f64::INFINITY, from);
        let mut o = from;
        while o <= to {
            let e = rms_at(suit, &take, fps, o, every);
            if e < best.0 {
                best = (e, o);
            }
            o += step;
        }
        best.1
    };
    let coarse = best(T_POSE, T_POSE + 7.0, 0.02, 5);
    let offset = best(coarse - 0.03, coarse + 0.03, 0.002, 1);
    let per_second = take
        .chunks(fps.round().max(1.0) as usize)
        .enumerate()
        .map(|(k, frames)| rms_at(suit, frames, fps, offset + k as f64, 1))
        .collect();
    (rms_at(suit, &take, fps, offset, 1), offset, per_second)
}

/// One recorded run and its figures, printed as they come (`--nocapture`).
fn measured(suit: &Suit, corrupt: f64, attempt: u32) -> f64 {
    let run = record_over_ptys(corrupt);
    assert!(
        run.log.contains("calibrated (10 sensors"),
        "corrupt {corrupt}: {}",
        run.log
    );
    assert!(
        !run.log.contains("calibration failed"),
        "corrupt {corrupt}: not on the first try: {}",
        run.log
    );
    assert_eq!(run.bvh.frame_count(), (TAKE_SECONDS * 100.0) as usize);
    let (error, offset, per_second) = limb_error(suit, &run.bvh);
    let per_second: Vec<String> = per_second.iter().map(|e| format!("{e:.2}")).collect();
    println!(
        "--corrupt {corrupt} (attempt {attempt}): limb RMS error {error:.2}° (take starts at simulator time {offset:.3} s; per second {})",
        per_second.join(" ")
    );
    error
}

/// Both processes run in real time, and the take's frames are timed by when each line
/// arrived. On a loaded machine the link threads can be descheduled for tens of
/// milliseconds, which delays whole stretches of lines and shows as error in any run,
/// clean or not (a clean run once measured 2.59° under heavy load, a run at 5 % 1.13°
/// against 0.73° clean in CI). So a level that misses the bound is measured once more,
/// with a new clean run just before it; it fails only if the second attempt misses too.
/// Both attempts print.
#[test]
fn corrupted_text_links_calibrate_at_once_and_record_as_well_as_clean_ones() {
    let suit = performance();
    let mut clean = measured(&suit, 0.0, 1);
    assert!(clean < 6.0, "the clean run itself is off: {clean:.2}°");
    for corrupt in [0.05, 0.2] {
        let mut error = measured(&suit, corrupt, 1);
        if error > 1.25 * clean {
            clean = measured(&suit, 0.0, 2);
            error = measured(&suit, corrupt, 2);
        }
        assert!(
            error <= 1.25 * clean,
            "--corrupt {corrupt}: {error:.2}° against {clean:.2}° clean, on two attempts"
        );
    }
}
