//! Suit → `mocap simulate --vmc` → `mocap record --vmc` → take: within 1° of the take
//! `mocap record --simulate` solves from the same suit (same seed, protocol, decimals and
//! calibration), frame for frame, every joint.

use mocap_core::bvh::Bvh;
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
    let d = std::env::temp_dir().join(format!("mocap_cli_vmc_rt_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn suit_through_vmc_out_and_in_matches_the_suits_own_take() {
    let dir = temp_dir("suit");
    let via_vmc = dir.join("vmc.bvh");
    // From the first VMC frame (the calibration, ~3.2 s before the clip) to the clip's end.
    let mut record = Command::new(MOCAP)
        .args([
            "record",
            "--vmc",
            "0",
            "--fps",
            "100",
            "--duration",
            "11.5",
            "--out",
        ])
        .arg(&via_vmc)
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
            .expect("record --vmc says where it listens");
        log.push(line.clone());
        if let Some(rest) = line.strip_prefix("listening for a VMC performer on UDP ") {
            let addr = rest.split(';').next().unwrap();
            break addr.rsplit(':').next().unwrap().parse().unwrap();
        }
    };
    let sim = Command::new(MOCAP)
        .args([
            "simulate",
            "--clip",
            CLIP,
            "--json",
            "--decimals",
            "4",
            // The in-process suit's prelude (`mocap simulate` holds its T-pose 5 s for
            // hosts that calibrate when they connect).
            "--t-pose",
            "3",
            "--vmc-rate",
            "100",
            "--vmc",
        ])
        .arg(format!("127.0.0.1:{port}"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&sim.stdout).into_owned();
    assert!(
        sim.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let status = record.wait().unwrap();
    while let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
        log.push(line);
    }
    let log = log.join("\n");
    assert!(status.success(), "{log}");
    let mut out = stdout.lines();
    let info: serde_json::Value = serde_json::from_str(out.next().unwrap()).unwrap();
    let summary: serde_json::Value = serde_json::from_str(out.last().unwrap()).unwrap();
    let clip_start = info["clip_start_s"].as_f64().unwrap();
    let first = summary["summary"]["first_frame_s"].as_f64().unwrap();
    let offset = ((clip_start - first) * 100.0).round() as usize;
    assert!(
        (clip_start - first - offset as f64 / 100.0).abs() < 1e-6,
        "{first}"
    );

    let own = dir.join("own.bvh");
    let o = Command::new(MOCAP)
        .args([
            "record",
            "--simulate",
            CLIP,
            "--fast",
            "--fps",
            "100",
            "--out",
        ])
        .arg(&own)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let a = Bvh::parse(std::fs::read(&via_vmc).unwrap()).unwrap();
    let b = Bvh::parse(std::fs::read(&own).unwrap()).unwrap();
    assert_eq!(a.frame_count(), 1150, "{log}");
    let frames = b.frame_count().min(a.frame_count() - offset);
    assert!(frames > 800, "{frames}");
    // A planted foot keeps the heading it settled with, within `hold_heading_deg`; the
    // sender's solve has held its feet since its own calibration, the suit's own take
    // since its first frame, so until a foot lifts the two may differ by up to that much
    // on the feet (a difference of history, not of the VMC path). Feet are measured
    // against 1° plus that; every other joint against 1°.
    let hold = f64::from(mocap_core::solve::RootMotionSettings::default().hold_heading_deg);
    let (mut worst, mut sum, mut n) = (0f64, 0f64, 0usize);
    let mut worst_at = String::new();
    let mut worst_foot = 0f64;
    for k in 0..frames {
        let wa = a.world_transforms(k + offset);
        let wb = b.world_transforms(k);
        for (i, j) in a.joints().iter().enumerate() {
            let e = wa[i]
                .rotation
                .angle_between(wb[b.joint_index(&j.name).unwrap()].rotation)
                .to_degrees();
            sum += e;
            n += 1;
            if j.name.ends_with("Foot") || j.name.ends_with("Toes") {
                worst_foot = worst_foot.max(e);
                continue;
            }
            if e > worst {
                worst = e;
                worst_at = format!("{} at clip frame {k}", j.name);
            }
        }
    }
    assert!(
        worst_foot <= 1.0 + hold,
        "feet: {worst_foot}° (hold {hold}°)"
    );
    println!(
        "suit → VMC → take vs the suit's own take: {:.3}° mean, worst {worst:.3}° ({worst_at}), feet {worst_foot:.3}°, over {frames} frames",
        sum / n as f64
    );
    assert!(worst <= 1.0, "{worst}° ({worst_at})");
    std::fs::remove_dir_all(&dir).unwrap();
}
