//! `mocap simulate --vmc` read by an independent OSC parser (python-osc) and rebuilt in
//! Unity's axes by forward kinematics written in the test: the limb directions match the
//! clip the simulated suit performed as closely as the take `mocap record --simulate`
//! solves from the same suit (same seed, same protocol and decimals, same calibration).

mod vmc_peer;

use mocap_core::bvh::Bvh;
use mocap_core::glam::DVec3;
use mocap_core::sim::load_clip;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use vmc_peer::{LIMBS, angle_deg, from_unity, mean_p95, read_datagrams, unity_fk};

const MOCAP: &str = env!("CARGO_BIN_EXE_mocap");
const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_cli_vmc_out_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
#[cfg_attr(
    not(has_python_osc),
    ignore = "needs python3 with the python-osc package (python3 -m pip install python-osc==1.10.2)"
)]
fn vmc_out_rebuilt_by_python_osc_matches_the_clip_as_closely_as_the_solved_take() {
    let dir = temp_dir("limbs");
    let receiver = vmc_peer::script(&dir, "receiver.py", vmc_peer::RECEIVER);
    let jsonl = dir.join("vmc.jsonl");
    let mut python = Command::new("python3")
        .arg(&receiver)
        .arg("300")
        .arg(&jsonl)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3");
    let mut lines = BufReader::new(python.stdout.take().unwrap()).lines();
    let port: u16 = lines.next().unwrap().unwrap().trim().parse().unwrap();

    // The whole clip in real time (prelude 9 s + 8.3 s); decimals as record --simulate.
    let sim = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--json",
            "--decimals",
            "4",
            "--vmc",
        ])
        .arg(format!("127.0.0.1:{port}"))
        .output()
        .unwrap();
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .send_to(b"stop", ("127.0.0.1", port))
        .unwrap();
    let received: usize = lines.next().unwrap().unwrap().trim().parse().unwrap();
    assert!(python.wait().unwrap().success());
    let stdout = String::from_utf8_lossy(&sim.stdout).into_owned();
    assert!(
        sim.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let mut out = stdout.lines();
    let info: serde_json::Value = serde_json::from_str(out.next().unwrap()).unwrap();
    let summary: serde_json::Value = serde_json::from_str(out.last().unwrap()).unwrap();
    let clip_start = info["clip_start_s"].as_f64().unwrap();
    let sent = summary["summary"]["sent"].as_u64().unwrap();
    // Localhost loses a datagram only when the peer stalls long enough to fill its
    // socket buffer; a loaded machine may do that, and it must not decide the result.
    assert!(
        received as f64 >= sent as f64 * 0.95 && received as u64 <= sent,
        "{received} of {sent} datagrams"
    );

    let (skeleton, clip) = load_clip(&std::fs::read(CLIP).unwrap(), 1.75).unwrap();
    let truth_limbs = |t: f64| -> Vec<DVec3> {
        let world = skeleton.forward_kinematics(&clip.sample(t));
        LIMBS
            .iter()
            .map(|(a, b)| {
                let p = |n: &str| {
                    world
                        .position(mocap_core::skeleton::Joint::from_name(n).unwrap())
                        .unwrap()
                        .as_dvec3()
                };
                p(b) - p(a)
            })
            .collect()
    };

    // VMC: frames from the clip's first frame to its end.
    let datagrams = read_datagrams(&jsonl);
    let mut vmc_errors = Vec::new();
    let mut calibrating = 0;
    for d in &datagrams {
        let ok = d.ok.clone().expect("every bundle carries /VMC/Ext/OK");
        if d.bones.is_empty() {
            assert_eq!(ok, [1, 2, 0, 0]);
            calibrating += 1;
            continue;
        }
        assert_eq!(ok, [1, 3, 0, 1]);
        assert_eq!(d.bones.len(), 22, "every bone of the canonical skeleton");
        let t = d.t.expect("/VMC/Ext/T") - clip_start;
        if !(0.0..=clip.duration()).contains(&t) {
            continue;
        }
        let world: HashMap<String, DVec3> = unity_fk(&d.bones, d.root);
        for ((a, b), truth) in LIMBS.iter().zip(truth_limbs(t)) {
            let dir = from_unity(world[*b] - world[*a]);
            vmc_errors.push(angle_deg(dir, truth));
        }
    }
    assert!(
        calibrating > 100,
        "status-only bundles while calibrating: {calibrating}"
    );
    let frames = vmc_errors.len() / LIMBS.len();
    assert!(
        frames as f64 >= clip.duration() * 60.0 * 0.95,
        "{frames} VMC frames over the clip"
    );
    let (vmc_mean, vmc_p95) = mean_p95(&mut vmc_errors);

    // The solved take of the same suit.
    let take = dir.join("take.bvh");
    let o = Command::new(MOCAP)
        .args(["record", "--simulate", CLIP, "--fast", "--out"])
        .arg(&take)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bvh = Bvh::parse(std::fs::read(&take).unwrap()).unwrap();
    let mut take_errors = Vec::new();
    for k in 0..bvh.frame_count() {
        let world = bvh.world_transforms(k);
        let p = |n: &str| world[bvh.joint_index(n).unwrap()].position;
        for ((a, b), truth) in LIMBS.iter().zip(truth_limbs(k as f64 * bvh.frame_time())) {
            take_errors.push(angle_deg(p(b) - p(a), truth));
        }
    }
    let (take_mean, take_p95) = mean_p95(&mut take_errors);
    println!(
        "limb directions against the clip: VMC out {vmc_mean:.2}° mean, {vmc_p95:.2}° p95 over {frames} frames; solved take {take_mean:.2}° mean, {take_p95:.2}° p95"
    );
    assert!(vmc_mean <= take_mean + 0.3, "{vmc_mean} vs {take_mean}");
    assert!(vmc_p95 <= take_p95 + 0.6, "{vmc_p95} vs {take_p95}");
    std::fs::remove_dir_all(&dir).unwrap();
}
