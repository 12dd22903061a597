//! Takes as glTF binary, checked with an independent reader: the `gltf` crate parses and
//! validates every `.glb` we write; its nodes, skin and animation (sampled with our own
//! LINEAR evaluator at every frame time) are put through forward kinematics here and
//! must reproduce the BVH's bone world directions and rotations within 0.1° for every
//! joint and frame, and the root position within 1 mm. For the CMU clip, a synthetic
//! clip with scrambled channel orders, a canonical take with the mannequin (skin joints,
//! weights, inverse bind matrices), and takes from the recorder and from `recover`.

mod common;

use mocap_core::bvh::{self, Bvh, EulerOrder};
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::{DMat4, DQuat, DVec3, EulerRot, Quat, Vec3};
use mocap_core::skeleton::{Joint, Pose, PoseClip, Skeleton};
use mocap_core::solve::Calibration;
use mocap_record::gltf_out::{GlbOptions, bvh_to_glb, is_canonical_hierarchy, poses_to_glb};
use mocap_record::{Existing, Recorder, RecorderSettings, recover};
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

/// Metres per CMU length unit.
const CMU_UNIT: f64 = 0.056444;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_glb_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A `.glb` as the independent reader sees it: per node its name, parent and rest
/// transform; per node its animation channels; the skin; the mesh primitive's data.
struct Loaded {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    rest: Vec<(DVec3, DQuat)>,
    rotations: HashMap<usize, (Vec<f32>, Vec<Quat>)>,
    translations: HashMap<usize, (Vec<f32>, Vec<Vec3>)>,
    skin: Option<Skin>,
}

struct Skin {
    joints: Vec<usize>,
    inverse_bind: Vec<DMat4>,
    mesh: Option<MeshData>,
}

struct MeshData {
    positions: Vec<[f32; 3]>,
    joints: Vec<[u16; 4]>,
    weights: Vec<[f32; 4]>,
    indices: Vec<u32>,
    min_max: (Vec<f64>, Vec<f64>),
}

fn load(bytes: &[u8]) -> Loaded {
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len()
    );
    assert!(bytes.len().is_multiple_of(4));
    // The two chunks: JSON padded with spaces, BIN padded with zeros, both 4-aligned.
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    assert_eq!(&bytes[16..20], b"JSON");
    assert!(json_len.is_multiple_of(4));
    let json = std::str::from_utf8(&bytes[20..20 + json_len]).unwrap();
    assert!(
        json.trim_end_matches(' ').ends_with('}'),
        "JSON padded with spaces"
    );
    let bin = 20 + json_len;
    assert_eq!(&bytes[bin + 4..bin + 8], b"BIN\0");
    assert_eq!(bin + 8 + word(bin), bytes.len());
    let gltf = gltf::Gltf::from_slice(bytes).expect("a valid glTF binary");
    let blob = gltf.blob.clone().expect("a BIN chunk");
    let get = |b: gltf::Buffer| (b.index() == 0).then_some(blob.as_slice());
    let n = gltf.nodes().count();
    let mut parents = vec![None; n];
    let mut names = Vec::new();
    let mut rest = Vec::new();
    for node in gltf.nodes() {
        for c in node.children() {
            assert!(
                parents[c.index()].is_none(),
                "node {} has two parents",
                c.index()
            );
            parents[c.index()] = Some(node.index());
        }
        names.push(node.name().expect("every node is named").to_owned());
        let (t, r, s) = node.transform().decomposed();
        assert_eq!(s, [1.0; 3]);
        rest.push((Vec3::from(t).as_dvec3(), Quat::from_array(r).as_dquat()));
    }
    let mut rotations = HashMap::new();
    let mut translations = HashMap::new();
    for anim in gltf.animations() {
        for ch in anim.channels() {
            assert_eq!(
                ch.sampler().interpolation(),
                gltf::animation::Interpolation::Linear
            );
            let r = ch.reader(get);
            let times: Vec<f32> = r.read_inputs().unwrap().collect();
            // The input accessor's min/max (required) are its first and last times.
            let input = ch.sampler().input();
            let bound =
                |v: Option<gltf::json::Value>| v.expect("input min/max")[0].as_f64().unwrap();
            assert_eq!(bound(input.min()), f64::from(times[0]));
            assert_eq!(bound(input.max()), f64::from(times[times.len() - 1]));
            let node = ch.target().node().index();
            match r.read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Rotations(q) => {
                    let q: Vec<Quat> = q.into_f32().map(Quat::from_array).collect();
                    assert!(rotations.insert(node, (times, q)).is_none());
                }
                gltf::animation::util::ReadOutputs::Translations(t) => {
                    let t: Vec<Vec3> = t.map(Vec3::from).collect();
                    assert!(translations.insert(node, (times, t)).is_none());
                }
                _ => panic!("unexpected channel"),
            }
        }
    }
    let skin = gltf.skins().next().map(|s| {
        let r = s.reader(get);
        let inverse_bind = r
            .read_inverse_bind_matrices()
            .unwrap()
            .map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from))))
            .collect();
        let mesh = gltf
            .nodes()
            .find(|n| n.skin().is_some_and(|k| k.index() == s.index()))
            .and_then(|n| n.mesh())
            .map(|m| {
                let p = m.primitives().next().unwrap();
                let acc = p.get(&gltf::Semantic::Positions).unwrap();
                let v = |x: Option<gltf::json::Value>| -> Vec<f64> {
                    x.expect("POSITION min/max")
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|c| c.as_f64().unwrap())
                        .collect()
                };
                let min_max = (v(acc.min()), v(acc.max()));
                let r = p.reader(get);
                MeshData {
                    positions: r.read_positions().unwrap().collect(),
                    joints: r.read_joints(0).unwrap().into_u16().collect(),
                    weights: r.read_weights(0).unwrap().into_f32().collect(),
                    indices: r.read_indices().unwrap().into_u32().collect(),
                    min_max,
                }
            });
        Skin {
            joints: s.joints().map(|j| j.index()).collect(),
            inverse_bind,
            mesh,
        }
    });
    Loaded {
        names,
        parents,
        rest,
        rotations,
        translations,
        skin,
    }
}

/// LINEAR sampling at `t` as the glTF specification defines it (slerp for rotations,
/// clamped outside the keys).
fn sample<T: Copy>(times: &[f32], values: &[T], t: f32, mix: impl Fn(T, T, f32) -> T) -> T {
    let k = times.partition_point(|&x| x <= t);
    if k == 0 {
        return values[0];
    }
    if k >= times.len() {
        return values[times.len() - 1];
    }
    let (t0, t1) = (times[k - 1], times[k]);
    mix(values[k - 1], values[k], (t - t0) / (t1 - t0))
}

impl Loaded {
    fn node(&self, name: &str) -> usize {
        self.names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no node {name}"))
    }

    /// World (position, rotation) of every node at time `t`.
    fn world(&self, t: f32) -> Vec<(DVec3, DQuat)> {
        let n = self.names.len();
        let local: Vec<(DVec3, DQuat)> = (0..n)
            .map(|i| {
                let (mut p, mut r) = self.rest[i];
                if let Some((times, q)) = self.rotations.get(&i) {
                    r = sample(times, q, t, |a, b, s| a.slerp(b, s)).as_dquat();
                }
                if let Some((times, v)) = self.translations.get(&i) {
                    p = sample(times, v, t, |a, b, s| a.lerp(b, s)).as_dvec3();
                }
                (p, r)
            })
            .collect();
        let mut world: Vec<Option<(DVec3, DQuat)>> = vec![None; n];
        fn resolve(
            i: usize,
            parents: &[Option<usize>],
            local: &[(DVec3, DQuat)],
            world: &mut [Option<(DVec3, DQuat)>],
        ) -> (DVec3, DQuat) {
            if let Some(w) = world[i] {
                return w;
            }
            let (p, r) = local[i];
            let w = match parents[i] {
                None => (p, r),
                Some(q) => {
                    let (pp, pr) = resolve(q, parents, local, world);
                    (pp + pr * p, (pr * r).normalize())
                }
            };
            world[i] = Some(w);
            w
        }
        (0..n)
            .map(|i| resolve(i, &self.parents, &local, &mut world))
            .collect()
    }
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.angle_between(b).to_degrees()
}

fn rotation_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * DVec3::new(d.x, d.y, d.z)
        .length()
        .atan2(d.w.abs())
        .to_degrees()
}

/// Worst bone direction (degrees), joint rotation (degrees) and root position (metres)
/// differences between the BVH and the `.glb` over every frame; also that every rotation
/// key is unit and in the hemisphere of the previous one.
fn compare(clip: &Bvh, scale: f64, glb: &Loaded) -> (f64, f64, f64) {
    let joints = clip.joints();
    let nodes: Vec<usize> = joints.iter().map(|j| glb.node(&j.name)).collect();
    assert_eq!(glb.parents[nodes[0]], None);
    for (j, joint) in joints.iter().enumerate() {
        assert_eq!(glb.parents[nodes[j]], joint.parent.map(|p| nodes[p]));
        let (times, keys) = &glb.rotations[&nodes[j]];
        assert_eq!(times.len(), clip.frame_count());
        for (k, q) in keys.iter().enumerate() {
            assert!(
                (q.length() - 1.0).abs() < 1e-6,
                "{} key {k} not unit",
                joint.name
            );
            if k > 0 {
                assert!(
                    keys[k - 1].dot(*q) >= 0.0,
                    "{} key {k} flips sign",
                    joint.name
                );
            }
        }
    }
    // End sites: a child node of the joint that is not a BVH joint.
    let end_nodes: Vec<Option<usize>> = nodes
        .iter()
        .map(|&n| (0..glb.names.len()).find(|&c| glb.parents[c] == Some(n) && !nodes.contains(&c)))
        .collect();
    let (mut dir, mut rot, mut root) = (0.0f64, 0.0f64, 0.0f64);
    for f in 0..clip.frame_count() {
        let want = clip.world_transforms(f);
        let got = glb.world((f as f64 * clip.frame_time()) as f32);
        root = root.max((want[0].position * scale - got[nodes[0]].0).length());
        for (j, joint) in joints.iter().enumerate() {
            rot = rot.max(rotation_deg(want[j].rotation, got[nodes[j]].1));
            let mut bones: Vec<(DVec3, DVec3)> = clip
                .children(j)
                .filter(|&c| joints[c].offset.length() > 1e-6)
                .map(|c| {
                    (
                        want[c].position - want[j].position,
                        got[nodes[c]].0 - got[nodes[j]].0,
                    )
                })
                .collect();
            if let Some(end) = joint.end_site {
                let e = end_nodes[j].unwrap_or_else(|| panic!("{}: no end-site node", joint.name));
                bones.push((want[j].rotation * end, got[e].0 - got[nodes[j]].0));
            }
            for (a, b) in bones {
                dir = dir.max(angle_deg(a, b));
            }
        }
    }
    (dir, rot, root)
}

#[test]
fn the_cmu_clip_as_glb_reproduces_every_bone_direction() {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let clip = Bvh::parse(&bytes).unwrap();
    let options = GlbOptions {
        metres_per_unit: CMU_UNIT,
        mesh: true,
    };
    let glb = bvh_to_glb(&clip, &options).unwrap();
    let loaded = load(&glb);
    // Not the canonical hierarchy: skeleton only.
    assert!(!is_canonical_hierarchy(&clip));
    assert!(loaded.skin.as_ref().unwrap().mesh.is_none());
    assert_eq!(loaded.translations.len(), 1, "only the root moves");
    let (dir, rot, root) = compare(&clip, CMU_UNIT, &loaded);
    eprintln!(
        "CMU 131_01 ({} frames): worst bone direction {dir:.2e}°, rotation {rot:.2e}°, root {:.3} mm; {} bytes",
        clip.frame_count(),
        root * 1e3,
        glb.len()
    );
    assert!(dir < 0.1 && rot < 0.1, "{dir}° {rot}°");
    assert!(root < 1e-3, "{root} m");
    // Rest translations are the offsets in metres.
    let knee = loaded.node("LeftKnee");
    let want = clip.joints()[clip.joint_index("LeftKnee").unwrap()].offset * CMU_UNIT;
    assert!((loaded.rest[knee].0 - want).length() < 1e-6);
}

/// Joints with every kind of channel list: interleaved position and rotation channels
/// on the root, two rotations only, none at all, a moving non-root joint, orders of all
/// kinds; rotations that wind on past ±180°, written wrapped (where the quaternions of
/// consecutive frames jump to the other hemisphere).
fn synthetic() -> Bvh {
    let text = "HIERARCHY
ROOT pelvis
{
  OFFSET 0 0.9 0
  CHANNELS 6 Zrotation Xposition Yrotation Yposition Xrotation Zposition
  JOINT torso
  {
    OFFSET 0 0.2 0.01
    CHANNELS 3 Yrotation Zrotation Xrotation
    JOINT head
    {
      OFFSET 0 0.35 0
      CHANNELS 2 Xrotation Zrotation
      End Site
      {
        OFFSET 0 0.2 0.02
      }
    }
    JOINT arm
    {
      OFFSET 0.2 0.3 0
      CHANNELS 6 Xrotation Yrotation Zrotation Zposition Yposition Xposition
      JOINT hand
      {
        OFFSET 0.3 0 0
        End Site
        {
          OFFSET 0.1 0 0
        }
      }
    }
  }
  JOINT leg
  {
    OFFSET -0.1 -0.05 0
    CHANNELS 3 Xrotation Zrotation Yrotation
    End Site
    {
      OFFSET 0 -0.8 0.1
    }
  }
}
MOTION
";
    let frames = 120;
    // Angles as a BVH writer that wraps to [-180, 180) writes them.
    let wrap = |a: f64| (a + 180.0).rem_euclid(360.0) - 180.0;
    let mut out = format!("{text}Frames: {frames}\nFrame Time: 0.0166667\n");
    for f in 0..frames {
        let t = f as f64 / 60.0;
        let v = [
            // pelvis: Zrot Xpos Yrot Ypos Xrot Zpos
            wrap(400.0 * t),
            0.3 * t,
            -250.0 * t,
            0.9 + 0.05 * (3.0 * t).sin(),
            170.0 * (2.0 * t).sin(),
            -0.2 * t,
            // torso: Y Z X
            90.0 * (1.3 * t).sin(),
            wrap(720.0 * t),
            30.0,
            // head: X Z
            45.0 * (5.0 * t).cos(),
            -60.0 * t,
            // arm: X Y Z, Zpos Ypos Xpos
            179.0 * (4.0 * t).sin(),
            -179.0,
            360.0 * t,
            0.05 * t,
            0.3 + 0.02 * t,
            0.2,
            // leg: X Z Y
            -80.0 * (2.5 * t).sin(),
            10.0,
            wrap(540.0 * t),
        ];
        let line: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    Bvh::parse(out).unwrap()
}

#[test]
fn unusual_channel_orders_and_moving_joints_survive() {
    let clip = synthetic();
    // The clip's own quaternions (Euler angles composed) jump to the other hemisphere
    // as the angles wind on: the file must not.
    let jumps = (0..clip.joints().len())
        .map(|j| {
            (1..clip.frame_count())
                .filter(|&f| clip.local_rotation(f - 1, j).dot(clip.local_rotation(f, j)) < 0.0)
                .count()
        })
        .sum::<usize>();
    assert!(jumps > 0);
    let glb = bvh_to_glb(&clip, &GlbOptions::default()).unwrap();
    let loaded = load(&glb);
    // The root and the arm have position channels; `hand` (no channels) still gets a
    // rotation channel (identity), and the end sites are leaves.
    let moving: Vec<&str> = {
        let mut v: Vec<&str> = loaded
            .translations
            .keys()
            .map(|&n| loaded.names[n].as_str())
            .collect();
        v.sort();
        v
    };
    assert_eq!(moving, ["arm", "pelvis"]);
    assert_eq!(loaded.rotations.len(), clip.joints().len());
    for end in ["head_end", "hand_end", "leg_end"] {
        loaded.node(end);
    }
    let (dir, rot, root) = compare(&clip, 1.0, &loaded);
    eprintln!(
        "synthetic: worst bone direction {dir:.2e}°, rotation {rot:.2e}°, root {:.3} mm",
        root * 1e3
    );
    assert!(dir < 0.1 && rot < 0.1, "{dir}° {rot}°");
    assert!(root < 1e-3, "{root} m");
}

#[test]
fn bad_options_and_empty_clips_are_errors_or_valid_files_never_panics() {
    let clip = synthetic();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let o = GlbOptions {
            metres_per_unit: bad,
            mesh: true,
        };
        assert!(bvh_to_glb(&clip, &o).is_err(), "{bad}");
    }
    // Offsets that overflow f32 once scaled are refused, not written as `null`.
    let o = GlbOptions {
        metres_per_unit: 1e300,
        mesh: true,
    };
    let e = bvh_to_glb(&clip, &o).unwrap_err();
    assert!(e.to_string().contains("too large"), "{e}");
    // A clip without frames is a skeleton without an animation.
    let empty = Bvh::parse(
        "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 0\nFrame Time: 0.01\n",
    )
    .unwrap();
    let loaded = load(&bvh_to_glb(&empty, &GlbOptions::default()).unwrap());
    assert!(loaded.rotations.is_empty());
    assert_eq!(loaded.names, ["a", "a_end"]);
}

fn wild_poses(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|f| {
            let t = f as f32 * 0.05;
            let mut p = Pose::identity(Vec3::new(0.3 * t, 0.95 + 0.05 * t.sin(), -0.2 * t));
            for (k, j) in Joint::ALL.iter().enumerate() {
                let a = t * (1.0 + k as f32 * 0.13);
                p.set_rotation(*j, Quat::from_euler(EulerRot::YXZ, a, 0.7 * a.sin(), -a));
            }
            p
        })
        .collect()
}

#[test]
fn a_canonical_take_carries_the_mannequin_skinned_to_its_joints() {
    let body = Skeleton::humanoid(1.83).unwrap();
    let poses = wild_poses(90);
    let clip = PoseClip::new(1.0 / 60.0, poses.clone()).unwrap();
    let as_bvh = bvh::from_pose_clip(&body, &clip, EulerOrder::YZX);
    assert!(is_canonical_hierarchy(&as_bvh));
    for (label, glb) in [
        (
            "poses",
            poses_to_glb(&body, 60.0, &poses, &GlbOptions::default()).unwrap(),
        ),
        ("bvh", bvh_to_glb(&as_bvh, &GlbOptions::default()).unwrap()),
    ] {
        let loaded = load(&glb);
        let (dir, rot, root) = compare(&as_bvh, 1.0, &loaded);
        eprintln!(
            "canonical take via {label}: {dir:.2e}°, {rot:.2e}°, {:.3} mm",
            root * 1e3
        );
        assert!(
            dir < 0.1 && rot < 0.1 && root < 1e-3,
            "{label}: {dir}° {rot}° {root} m"
        );

        let skin = loaded.skin.as_ref().unwrap();
        let mesh = skin.mesh.as_ref().expect("the mannequin");
        // The skin's first joints are the canonical joints in order, then the end sites.
        for (i, bone) in body.bones().iter().enumerate() {
            assert_eq!(loaded.names[skin.joints[i]], bone.joint.name());
        }
        assert_eq!(skin.inverse_bind.len(), skin.joints.len());
        // Inverse bind matrices invert the joints' rest world matrices (from the nodes).
        let rest_world = {
            let mut w = vec![DMat4::IDENTITY; loaded.names.len()];
            let mut done = vec![false; w.len()];
            while done.iter().any(|d| !d) {
                for i in 0..w.len() {
                    let ready = loaded.parents[i].is_none_or(|p| done[p]);
                    if !done[i] && ready {
                        let (t, r) = loaded.rest[i];
                        let local = DMat4::from_rotation_translation(r, t);
                        w[i] = loaded.parents[i].map_or(local, |p| w[p] * local);
                        done[i] = true;
                    }
                }
            }
            w
        };
        for (k, &node) in skin.joints.iter().enumerate() {
            let id = skin.inverse_bind[k] * rest_world[node];
            assert!(id.abs_diff_eq(DMat4::IDENTITY, 1e-5), "joint {k}: {id}");
        }
        // Weights sum to 1; every vertex sits on its joint's bone (within the part's
        // radius), so the joint indices name the right joints.
        let n = mesh.positions.len();
        assert!(n > 1000);
        assert_eq!(mesh.joints.len(), n);
        assert_eq!(mesh.weights.len(), n);
        assert!(mesh.indices.len().is_multiple_of(3));
        assert!(mesh.indices.iter().all(|&i| (i as usize) < n));
        let core = mocap_core::mannequin::mannequin(&body);
        assert_eq!(core.vertex_count(), n);
        for (v, p) in mesh.positions.iter().enumerate() {
            let w = mesh.weights[v];
            assert!(
                (w.iter().sum::<f32>() - 1.0).abs() < 1e-6,
                "vertex {v}: {w:?}"
            );
            let node = skin.joints[mesh.joints[v][0] as usize];
            let joint = Joint::from_name(&loaded.names[node]).expect("a canonical joint");
            assert_eq!(
                joint,
                body.bones()[core.joints[v][0] as usize].joint,
                "vertex {v}"
            );
            let start = body.rest_position(joint).unwrap();
            let end = start + body.segment(joint).unwrap_or(Vec3::ZERO);
            let p = Vec3::from(*p);
            let along = (p - start).dot(end - start) / (end - start).length_squared().max(1e-9);
            let nearest = start + (end - start) * along.clamp(0.0, 1.0);
            // The widest part (the chest) is 0.072 × 1.45 of stature from its bone.
            assert!(
                p.distance(nearest) < 0.11 * 1.83,
                "vertex {v} of {joint:?} is {} m from its bone",
                p.distance(nearest)
            );
        }
        // POSITION min/max as the specification requires, and they bound the data.
        let (lo, hi) = &mesh.min_max;
        for p in &mesh.positions {
            for k in 0..3 {
                assert!(f64::from(p[k]) >= lo[k] && f64::from(p[k]) <= hi[k]);
            }
        }
        assert!(
            (hi[1] - lo[1] - 1.83).abs() < 0.13,
            "height {}",
            hi[1] - lo[1]
        );
    }
    // Without the mesh: skeleton and animation only.
    let bare = GlbOptions {
        mesh: false,
        ..GlbOptions::default()
    };
    let loaded = load(&poses_to_glb(&body, 60.0, &poses, &bare).unwrap());
    assert!(loaded.skin.unwrap().mesh.is_none());
}

fn calibration() -> Calibration {
    common::thesis_calibration(0.0)
}

#[test]
fn the_recorder_writes_glb_for_a_glb_path_and_recover_does_too() {
    let d = dir("recorder");
    let keys: Vec<_> = calibration().sensors.iter().map(|c| c.key).collect();
    let w = ZUP_TO_YUP.inverse();
    let record = |out: PathBuf, copy_journal: Option<PathBuf>| {
        let mut s = RecorderSettings::new(&out, Skeleton::humanoid(1.75).unwrap(), 0.0);
        s.fps = 100.0;
        s.frame_limit = Some(300);
        s.calibration = Some(calibration());
        let journal = s.journal_path();
        let mut r = Recorder::start(s).unwrap();
        for tick in 0..320 {
            for (i, key) in keys.iter().enumerate() {
                let t = tick as f64 * 0.01;
                let a = (t * (1.0 + 0.2 * i as f64)) as f32;
                let q = Quat::from_rotation_x(0.8 * a.sin()) * Quat::from_rotation_z(1.5 * a);
                r.push(*key, t, w * q);
            }
            r.end_frame();
            if tick == 260
                && let Some(copy) = &copy_journal
            {
                // A crash after the journal reached the disk: copy it mid-take.
                let deadline = Instant::now() + Duration::from_secs(20);
                while r.progress().frames_safe < 200 {
                    assert!(
                        Instant::now() < deadline,
                        "the journal never reached 200 frames"
                    );
                    std::thread::sleep(Duration::from_millis(20));
                }
                std::fs::copy(&journal, copy).unwrap();
            }
        }
        let summary = r.finish().unwrap();
        assert_eq!(summary.frames, 300);
        assert!(
            !journal.exists(),
            "the journal is removed after a normal stop"
        );
    };
    let (bvh_path, glb_path) = (d.join("take.bvh"), d.join("take.GLB"));
    record(bvh_path.clone(), None);
    let crashed = d.join("crashed.journal");
    record(glb_path.clone(), Some(crashed.clone()));
    let clip = Bvh::parse(std::fs::read(&bvh_path).unwrap()).unwrap();
    let bytes = std::fs::read(&glb_path).unwrap();
    let loaded = load(&bytes);
    assert!(
        loaded.skin.as_ref().unwrap().mesh.is_some(),
        "a canonical take has the mannequin"
    );
    let (dir_err, rot, root) = compare(&clip, 1.0, &loaded);
    eprintln!(
        "recorded take: {dir_err:.2e}°, {rot:.2e}°, {:.3} mm",
        root * 1e3
    );
    assert!(dir_err < 0.1 && rot < 0.1 && root < 1e-3);

    // recover() writes a .glb for a .glb path, with the journal's frames.
    let out = d.join("recovered.glb");
    let rec = recover(&crashed, &out, Existing::Refuse).unwrap();
    assert!(rec.frames >= 200, "{}", rec.frames);
    let again = load(&std::fs::read(&out).unwrap());
    let (_, keys0) = &again.rotations[&again.node("Hips")];
    assert_eq!(keys0.len() as u64, rec.frames);
    // The recovered frames are the first frames of the finished take.
    let full = &loaded.rotations[&loaded.node("LeftUpperArm")].1;
    let part = &again.rotations[&again.node("LeftUpperArm")].1;
    for (a, b) in full.iter().zip(part) {
        assert!(a.angle_between(*b) < 1e-5);
    }
    // Existing output refused without permission, file untouched.
    let before = std::fs::read(&out).unwrap();
    let e = recover(&crashed, &out, Existing::Refuse).unwrap_err();
    assert!(e.to_string().contains("already exists"), "{e}");
    assert!(e.to_string().contains("recovered.glb"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // And a recorder refuses an existing .glb before the take starts.
    let mut s = RecorderSettings::new(&glb_path, Skeleton::humanoid(1.75).unwrap(), 0.0);
    s.calibration = Some(calibration());
    let e = Recorder::start(s).err().expect("refused");
    assert!(e.to_string().contains("take.GLB"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Runs an external reader (`command` plus the file and frame numbers as arguments),
/// which prints `frame name x y z` per joint (world position, metres, glTF frame), and
/// returns the worst bone direction (degrees) and root position (metres) against `clip`
/// at `frames`.
fn external_check(
    clip: &Bvh,
    scale: f64,
    mut command: std::process::Command,
    frames: &[usize],
) -> (f64, f64) {
    let out = command
        .args(frames.iter().map(|f| f.to_string()))
        .output()
        .expect("the reader runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut got: HashMap<(usize, String), DVec3> = HashMap::new();
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let f: Vec<&str> = line.split(' ').collect();
        let Some(frame) = f.first().and_then(|k| k.parse::<usize>().ok()) else {
            continue; // the reader's own chatter (Blender prints some)
        };
        assert_eq!(f.len(), 5, "{line}");
        let v = |k: usize| f[k].parse::<f64>().unwrap();
        got.insert((frame, f[1].to_owned()), DVec3::new(v(2), v(3), v(4)));
    }
    let (mut worst_dir, mut worst_root) = (0.0f64, 0.0f64);
    for &k in frames {
        let want = clip.world_transforms(k);
        let at = |name: &str| {
            *got.get(&(k, name.to_owned()))
                .unwrap_or_else(|| panic!("the reader has no joint {name} in frame {k}"))
        };
        worst_root =
            worst_root.max((want[0].position * scale - at(&clip.joints()[0].name)).length());
        for (c, joint) in clip.joints().iter().enumerate() {
            let Some(p) = joint.parent else { continue };
            if joint.offset.length() < 1e-6 {
                continue;
            }
            let a = want[c].position - want[p].position;
            let b = at(&joint.name) - at(&clip.joints()[p].name);
            worst_dir = worst_dir.max(angle_deg(a, b));
        }
    }
    (worst_dir, worst_root)
}

/// The CMU clip as `.glb` in a fresh directory.
fn cmu_glb(name: &str) -> (Bvh, PathBuf) {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let clip = Bvh::parse(&bytes).unwrap();
    let path = dir(name).join("cmu.glb");
    let options = GlbOptions {
        metres_per_unit: CMU_UNIT,
        mesh: true,
    };
    std::fs::write(&path, bvh_to_glb(&clip, &options).unwrap()).unwrap();
    (clip, path)
}

#[test]
#[cfg_attr(
    not(has_python_gltf),
    ignore = "needs python3 with the pygltflib package (python3 -m pip install pygltflib==1.16.5)"
)]
fn pygltflib_reads_the_same_skeleton_and_motion() {
    let (clip, path) = cmu_glb("pygltflib");
    let mut command = std::process::Command::new("python3");
    command
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/read_glb.py"))
        .arg(&path);
    let frames = [0, 1, 250, 600, clip.frame_count() - 1];
    let (dir_err, root) = external_check(&clip, CMU_UNIT, command, &frames);
    eprintln!(
        "pygltflib: worst bone direction {dir_err:.2e}°, root {:.3} mm",
        root * 1e3
    );
    assert!(dir_err < 0.1, "{dir_err}°");
    assert!(root < 1e-3, "{root} m");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
#[cfg_attr(
    not(has_blender),
    ignore = "needs Blender with numpy (apt-get install blender python3-numpy)"
)]
fn blender_imports_the_same_skeleton_and_motion() {
    let (clip, path) = cmu_glb("blender");
    let mut command = std::process::Command::new("blender");
    command
        .args([
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
        ])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/blender_glb.py"))
        .arg("--")
        .arg(&path)
        .arg(format!("{}", clip.fps().round()));
    // The clip is at 120 fps: key k is Blender frame k.
    assert_eq!(clip.fps().round(), 120.0);
    let frames = [0, 1, 250, 600, 992];
    let (dir_err, root) = external_check(&clip, CMU_UNIT, command, &frames);
    eprintln!(
        "Blender: worst bone direction {dir_err:.2e}°, root {:.3} mm",
        root * 1e3
    );
    assert!(dir_err < 0.1, "{dir_err}°");
    assert!(root < 1e-3, "{root} m");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}
