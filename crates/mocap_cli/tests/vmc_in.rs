//! `mocap record --vmc` from an independent sender: python-osc replays the clip (retargeted
//! onto the canonical skeleton by `mocap convert`, parsed by the sender's own BVH reader,
//! converted to Unity's axes there) as a VMC performer in real time; the take's every
//! joint is within 1° of the clip. Garbage sent before the performer starts is counted
//! and changes nothing. The raw take resolves to the same take.

mod vmc_peer;

use mocap_core::bvh::Bvh;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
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
    let d = std::env::temp_dir().join(format!("mocap_cli_vmc_in_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
#[cfg_attr(
    not(has_python_osc),
    ignore = "needs python3 with the python-osc package (python3 -m pip install python-osc==1.10.2)"
)]
fn a_take_of_an_independent_vmc_sender_is_within_a_degree_of_its_clip() {
    let dir = temp_dir("replay");
    let canon = dir.join("canon.bvh");
    let o = Command::new(MOCAP)
        .args(["convert", CLIP])
        .arg(&canon)
        .args(["--skeleton", "canonical"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let clip = Bvh::parse(std::fs::read(&canon).unwrap()).unwrap();

    let take = dir.join("take.bvh");
    // 8.2 s of the 8.28 s clip at its own rate; the take ends by itself.
    let mut record = Command::new(MOCAP)
        .args([
            "record",
            "--vmc",
            "0",
            "--fps",
            "120",
            "--duration",
            "8.2",
            "--out",
        ])
        .arg(&take)
        .arg("--raw")
        .arg(dir.join("take.raw"))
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

    // Garbage first: counted, and it does not start the take.
    let garbage = UdpSocket::bind("127.0.0.1:0").unwrap();
    for i in 0..200u32 {
        let bytes: Vec<u8> = (0..(i % 97) + 1).map(|b| (b * 31 + i) as u8).collect();
        garbage.send_to(&bytes, ("127.0.0.1", port)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }

    let sender = vmc_peer::script(&dir, "sender.py", vmc_peer::SENDER);
    let o = Command::new("python3")
        .arg(&sender)
        .arg(&canon)
        .arg(port.to_string())
        .arg("1.0")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let status = record.wait().unwrap();
    while let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
        log.push(line);
    }
    let log = log.join("\n");
    assert!(status.success(), "{log}");
    assert!(log.contains("rejected: undecodable"), "{log}");

    let bvh = Bvh::parse(std::fs::read(&take).unwrap()).unwrap();
    assert_eq!(bvh.frame_count(), 984, "{log}");
    let mut worst: f64 = 0.0;
    let mut worst_at = String::new();
    for k in 0..bvh.frame_count() {
        let ours = bvh.world_transforms(k);
        let theirs = clip.world_transforms(k);
        for (i, j) in bvh.joints().iter().enumerate() {
            let c = clip.joint_index(&j.name).unwrap();
            let e = ours[i]
                .rotation
                .angle_between(theirs[c].rotation)
                .to_degrees();
            if e > worst {
                worst = e;
                worst_at = format!("{} at frame {k}", j.name);
            }
        }
        for (a, b) in vmc_peer::LIMBS {
            let d = |w: &[mocap_core::bvh::WorldTransform], bvh: &Bvh| {
                w[bvh.joint_index(b).unwrap()].position - w[bvh.joint_index(a).unwrap()].position
            };
            let e = vmc_peer::angle_deg(d(&ours, &bvh), d(&theirs, &clip));
            assert!(e <= 1.0, "{a} at frame {k}: {e}°");
        }
    }
    println!("take of the VMC replay: worst joint rotation error {worst:.3}° ({worst_at})");
    assert!(worst <= 1.0, "{worst}° ({worst_at})");

    // The raw take keeps the bones: resolved again with headings left alone and root
    // motion off (resolve cannot tell a take of VMC stand-ins from one of sensors, and
    // would turn its legs onto held feet), the same bones.
    let again = dir.join("again.bvh");
    let o = Command::new(MOCAP)
        .arg("resolve")
        .arg(dir.join("take.raw"))
        .args([
            "--heading-correction",
            "off",
            "--root-motion",
            "off",
            "--out",
        ])
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = Bvh::parse(std::fs::read(&again).unwrap()).unwrap();
    assert_eq!(again.frame_count(), bvh.frame_count());
    for k in 0..bvh.frame_count() {
        for (x, y) in bvh
            .world_transforms(k)
            .iter()
            .zip(again.world_transforms(k))
        {
            let e = x.rotation.angle_between(y.rotation).to_degrees();
            assert!(e < 0.01, "frame {k}: {e}°");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
