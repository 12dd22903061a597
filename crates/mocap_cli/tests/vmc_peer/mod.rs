//! The independent side of the VMC tests: python-osc (PyPI) as the OSC parser and sender,
//! and forward kinematics in Unity's axes written here from the VMC conventions (Unity
//! humanoid parents, local transforms, left-handed +X right / +Y up / +Z forward), not
//! from `mocap_ingest::vmc`. Our frame is Unity's with X negated (the actor faces +Z in
//! both, its left is +X here and −X there); that one fact is all the tests assume.

#![allow(dead_code)]

use mocap_core::glam::{DQuat, DVec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Receives VMC datagrams with python-osc's parser and writes one JSON line per datagram:
/// `{"bones": {name: [px,py,pz,qx,qy,qz,qw]}, "root": [...] | null, "t": float | null,
/// "ok": [...] | null}`. Prints its port first; stops on the datagram `stop` (or after
/// argv[1] seconds) and prints the number of datagrams.
pub const RECEIVER: &str = r#"
import json, socket, sys, time
from pythonosc.osc_packet import OscPacket
limit, path = float(sys.argv[1]), sys.argv[2]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
s.bind(("127.0.0.1", 0))
s.settimeout(0.2)
print(s.getsockname()[1], flush=True)
start, n = time.time(), 0
with open(path, "w") as out:
    while time.time() - start < limit:
        try:
            data, _ = s.recvfrom(65536)
        except socket.timeout:
            continue
        if data == b"stop":
            break
        n += 1
        rec = {"bones": {}, "root": None, "t": None, "ok": None}
        for tm in OscPacket(data).messages:
            a, p = tm.message.address, list(tm.message.params)
            if a == "/VMC/Ext/Bone/Pos":
                rec["bones"][p[0]] = p[1:8]
            elif a == "/VMC/Ext/Root/Pos":
                rec["root"] = p[1:8]
            elif a == "/VMC/Ext/T":
                rec["t"] = p[0]
            elif a == "/VMC/Ext/OK":
                rec["ok"] = p
        out.write(json.dumps(rec) + "\n")
print(n, flush=True)
"#;

/// Replays a BVH with Unity humanoid joint names as a VMC performer through python-osc:
/// argv = BVH, port, speed (1 = real time). Its own BVH parser; each frame's local
/// rotations from the Euler channels in their listed order, converted to Unity's axes
/// (position x negated, quaternion (x, -y, -z, w)); one bundle per frame with
/// /VMC/Ext/Root/Pos (identity), every joint's /VMC/Ext/Bone/Pos (Hips: its position
/// channels, others: their offsets), /VMC/Ext/OK 1 and /VMC/Ext/T = frame * frame time.
pub const SENDER: &str = r#"
import math, socket, sys, time
from pythonosc import osc_bundle_builder, osc_message_builder
path, port, speed = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
tok = open(path).read().split()
joints, stack, i = [], [], 0
while tok[i] != "MOTION":
    t = tok[i]
    if t in ("ROOT", "JOINT"):
        joints.append({"name": tok[i + 1], "offset": [0.0] * 3, "channels": []})
        i += 2
    elif t == "End":
        while tok[i] != "}":
            i += 1
        i += 1
    elif t == "{":
        stack.append(len(joints) - 1)
        i += 1
    elif t == "}":
        stack.pop()
        i += 1
    elif t == "OFFSET":
        joints[stack[-1]]["offset"] = [float(v) for v in tok[i + 1:i + 4]]
        i += 4
    elif t == "CHANNELS":
        n = int(tok[i + 1])
        joints[stack[-1]]["channels"] = tok[i + 2:i + 2 + n]
        i += 2 + n
    else:
        i += 1
frames = int(tok[i + 2])
frame_time = float(tok[i + 5])
values = [float(v) for v in tok[i + 6:]]
width = sum(len(j["channels"]) for j in joints)
assert len(values) == frames * width, (len(values), frames, width)

def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)

def axis_rot(axis, deg):
    h = math.radians(deg) / 2
    v = [0.0, 0.0, 0.0]
    v["XYZ".index(axis)] = math.sin(h)
    return (math.cos(h), v[0], v[1], v[2])

sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
target = ("127.0.0.1", port)
start = time.time()
for k in range(frames):
    due = start + k * frame_time / speed
    while time.time() < due:
        time.sleep(min(0.002, max(0.0, due - time.time())))
    row = values[k * width:(k + 1) * width]
    b = osc_bundle_builder.OscBundleBuilder(osc_bundle_builder.IMMEDIATELY)
    def add(addr, args):
        m = osc_message_builder.OscMessageBuilder(address=addr)
        for a in args:
            m.add_arg(a)
        b.add_content(m.build())
    add("/VMC/Ext/Root/Pos", ["root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    c = 0
    for j in joints:
        pos = list(j["offset"])
        q = (1.0, 0.0, 0.0, 0.0)
        for ch in j["channels"]:
            v = row[c]
            c += 1
            if ch.endswith("position"):
                pos["XYZ".index(ch[0])] = v
            else:
                q = qmul(q, axis_rot(ch[0], v))
        w, x, y, z = q
        add("/VMC/Ext/Bone/Pos", [j["name"], -pos[0], pos[1], pos[2], x, -y, -z, w])
    add("/VMC/Ext/OK", [1])
    add("/VMC/Ext/T", [k * frame_time])
    sock.sendto(b.build().dgram, target)
print(frames, flush=True)
"#;

/// Writes a script into `dir`.
pub fn script(dir: &Path, name: &str, code: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, code).unwrap();
    p
}

/// Unity humanoid parents of the bones the tests use.
pub fn unity_parent(name: &str) -> Option<&'static str> {
    Some(match name {
        "Hips" => return None,
        "Spine" | "LeftUpperLeg" | "RightUpperLeg" => "Hips",
        "Chest" => "Spine",
        "UpperChest" => "Chest",
        "Neck" | "LeftShoulder" | "RightShoulder" => "UpperChest",
        "Head" => "Neck",
        "LeftUpperArm" => "LeftShoulder",
        "LeftLowerArm" => "LeftUpperArm",
        "LeftHand" => "LeftLowerArm",
        "RightUpperArm" => "RightShoulder",
        "RightLowerArm" => "RightUpperArm",
        "RightHand" => "RightLowerArm",
        "LeftLowerLeg" => "LeftUpperLeg",
        "LeftFoot" => "LeftLowerLeg",
        "LeftToes" => "LeftFoot",
        "RightLowerLeg" => "RightUpperLeg",
        "RightFoot" => "RightLowerLeg",
        "RightToes" => "RightFoot",
        _ => return None,
    })
}

/// The limbs scored: (bone, the joint its far end is).
pub const LIMBS: [(&str, &str); 8] = [
    ("LeftUpperArm", "LeftLowerArm"),
    ("LeftLowerArm", "LeftHand"),
    ("RightUpperArm", "RightLowerArm"),
    ("RightLowerArm", "RightHand"),
    ("LeftUpperLeg", "LeftLowerLeg"),
    ("LeftLowerLeg", "LeftFoot"),
    ("RightUpperLeg", "RightLowerLeg"),
    ("RightLowerLeg", "RightFoot"),
];

/// World positions in Unity's axes of every received bone, from the local transforms
/// (`[px, py, pz, qx, qy, qz, qw]`) and the root.
pub fn unity_fk(
    bones: &HashMap<String, [f64; 7]>,
    root: Option<[f64; 7]>,
) -> HashMap<String, DVec3> {
    let split = |v: [f64; 7]| {
        (
            DVec3::new(v[0], v[1], v[2]),
            DQuat::from_xyzw(v[3], v[4], v[5], v[6]).normalize(),
        )
    };
    let (rp, rq) = root.map_or((DVec3::ZERO, DQuat::IDENTITY), split);
    let mut world: HashMap<String, (DVec3, DQuat)> = HashMap::new();
    // Parents first: resolve by walking up.
    fn resolve(
        name: &str,
        bones: &HashMap<String, [f64; 7]>,
        root: (DVec3, DQuat),
        world: &mut HashMap<String, (DVec3, DQuat)>,
    ) -> Option<(DVec3, DQuat)> {
        if let Some(w) = world.get(name) {
            return Some(*w);
        }
        let v = bones.get(name)?;
        let (p, q) = (
            DVec3::new(v[0], v[1], v[2]),
            DQuat::from_xyzw(v[3], v[4], v[5], v[6]).normalize(),
        );
        let (pp, pq) = match unity_parent(name) {
            None => root,
            Some(parent) => resolve(parent, bones, root, world)?,
        };
        let w = (pp + pq * p, pq * q);
        world.insert(name.to_owned(), w);
        Some(w)
    }
    let mut out = HashMap::new();
    for name in bones.keys() {
        if let Some((p, _)) = resolve(name, bones, (rp, rq), &mut world) {
            out.insert(name.clone(), p);
        }
    }
    out
}

/// A Unity-axes vector in ours (X negated).
pub fn from_unity(v: DVec3) -> DVec3 {
    DVec3::new(-v.x, v.y, v.z)
}

/// Angle between two directions, degrees.
pub fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize()
        .dot(b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Mean and 95th percentile of `v`.
pub fn mean_p95(v: &mut [f64]) -> (f64, f64) {
    assert!(!v.is_empty());
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean, v[((v.len() as f64 * 0.95) as usize).min(v.len() - 1)])
}

/// One JSON line of the receiver: local transforms by name, root, time.
pub struct Datagram {
    pub bones: HashMap<String, [f64; 7]>,
    pub root: Option<[f64; 7]>,
    pub t: Option<f64>,
    pub ok: Option<Vec<i64>>,
}

pub fn read_datagrams(path: &Path) -> Vec<Datagram> {
    let seven = |v: &serde_json::Value| -> [f64; 7] {
        let a = v.as_array().expect("seven numbers");
        assert_eq!(a.len(), 7, "{v}");
        std::array::from_fn(|i| a[i].as_f64().unwrap())
    };
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            Datagram {
                bones: v["bones"]
                    .as_object()
                    .unwrap()
                    .iter()
                    .map(|(k, b)| (k.clone(), seven(b)))
                    .collect(),
                root: (!v["root"].is_null()).then(|| seven(&v["root"])),
                t: v["t"].as_f64(),
                ok: v["ok"]
                    .as_array()
                    .map(|a| a.iter().map(|x| x.as_i64().unwrap()).collect()),
            }
        })
        .collect()
}
