//! `mocap convert IN.bvh OUT.glb` and `mocap record … --out TAKE.glb` end to end: the
//! built binary writes glTF binaries that the independent `gltf` crate parses and
//! validates, with the BVH's joints and motion; existing outputs are refused without
//! `--force` exactly as for BVH; `--order` is refused for a `.glb`.

mod cli_run;

use cli_run::{mocap, text};
use mocap_core::bvh::Bvh;
use mocap_core::glam::{DVec3, Quat};
use std::path::{Path, PathBuf};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn temp_dir(name: &str) -> PathBuf {
    assert!(Path::new(CLIP).exists(), "{CLIP} is missing from the repo");
    cli_run::temp_dir("glb", name)
}

/// A `.glb` as the `gltf` crate reads it: node names, per node the rotation keys (x, y,
/// z, w) and whether it has a translation channel, whether a skinned mesh is present.
struct Glb {
    names: Vec<String>,
    rotations: Vec<Option<Vec<Quat>>>,
    translated: Vec<bool>,
    mesh: bool,
}

fn read_glb(path: &Path) -> Glb {
    let bytes = std::fs::read(path).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes)
        .unwrap_or_else(|e| panic!("{}: not a valid glTF binary: {e}", path.display()));
    let blob = gltf.blob.clone().expect("a BIN chunk");
    let get = |b: gltf::Buffer| (b.index() == 0).then_some(blob.as_slice());
    let n = gltf.nodes().count();
    let mut rotations = vec![None; n];
    let mut translated = vec![false; n];
    for anim in gltf.animations() {
        for ch in anim.channels() {
            let node = ch.target().node().index();
            match ch.reader(get).read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Rotations(q) => {
                    rotations[node] = Some(q.into_f32().map(Quat::from_array).collect());
                }
                gltf::animation::util::ReadOutputs::Translations(_) => translated[node] = true,
                _ => panic!("unexpected channel"),
            }
        }
    }
    Glb {
        names: gltf
            .nodes()
            .map(|n| n.name().unwrap_or_default().to_owned())
            .collect(),
        rotations,
        translated,
        mesh: gltf
            .nodes()
            .any(|n| n.mesh().is_some() && n.skin().is_some()),
    }
}

/// Every joint's keys against the BVH's local rotations (as the same rotation).
fn worst_key_error(glb: &Glb, bvh: &Bvh) -> f64 {
    let mut worst = 0.0f64;
    for (j, joint) in bvh.joints().iter().enumerate() {
        let node = glb.names.iter().position(|n| *n == joint.name).unwrap();
        let keys = glb.rotations[node].as_ref().unwrap();
        assert_eq!(keys.len(), bvh.frame_count(), "{}", joint.name);
        for (f, q) in keys.iter().enumerate() {
            let d = bvh.local_rotation(f, j).inverse() * q.as_dquat();
            let angle = 2.0 * DVec3::new(d.x, d.y, d.z).length().atan2(d.w.abs());
            worst = worst.max(angle.to_degrees());
        }
    }
    worst
}

#[test]
fn convert_writes_glb_for_source_and_canonical_skeletons() {
    let dir = temp_dir("convert");
    let source = Bvh::parse(std::fs::read(CLIP).unwrap()).unwrap();
    let out = dir.join("source.glb");
    let o = mocap(&[
        "convert",
        CLIP,
        out.to_str().unwrap(),
        "--metres-per-unit",
        "0.056444",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("(glTF binary, skeleton only)"),
        "{}",
        text(&o)
    );
    let glb = read_glb(&out);
    assert!(!glb.mesh);
    let root = glb.names.iter().position(|n| n == "Hips").unwrap();
    assert!(glb.translated[root]);
    assert_eq!(glb.translated.iter().filter(|t| **t).count(), 1);
    let worst = worst_key_error(&glb, &source);
    eprintln!("convert source → glb: worst key {worst:.2e}°");
    assert!(worst < 0.01, "{worst}°");

    // Canonical: the same motion as the canonical BVH convert writes, with the mannequin.
    let (bvh_out, glb_out) = (dir.join("canonical.bvh"), dir.join("canonical.GLB"));
    for out in [&bvh_out, &glb_out] {
        let o = mocap(&[
            "convert",
            CLIP,
            out.to_str().unwrap(),
            "--skeleton",
            "canonical",
            "--fps",
            "60",
        ]);
        assert!(o.status.success(), "{}", text(&o));
    }
    let canonical = Bvh::parse(std::fs::read(&bvh_out).unwrap()).unwrap();
    let glb = read_glb(&glb_out);
    assert!(glb.mesh, "a canonical hierarchy gets the mannequin");
    let worst = worst_key_error(&glb, &canonical);
    eprintln!("convert canonical → glb: worst key {worst:.2e}° against the canonical BVH");
    // The BVH holds six decimals of degrees.
    assert!(worst < 0.01, "{worst}°");
    // --no-mesh leaves it out.
    let bare = dir.join("bare.glb");
    let o = mocap(&[
        "convert",
        CLIP,
        bare.to_str().unwrap(),
        "--skeleton",
        "canonical",
        "--no-mesh",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!read_glb(&bare).mesh);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn convert_refuses_an_existing_glb_like_an_existing_bvh_and_refuses_order() {
    let dir = temp_dir("existing");
    let mut outcomes = Vec::new();
    for name in ["old.bvh", "old.glb"] {
        let out = dir.join(name);
        std::fs::write(&out, b"an earlier file").unwrap();
        let o = mocap(&["convert", CLIP, out.to_str().unwrap()]);
        assert!(!o.status.success());
        assert!(text(&o).contains("already exists"), "{}", text(&o));
        assert!(text(&o).contains("--force"), "{}", text(&o));
        assert!(text(&o).contains(name), "{}", text(&o));
        assert_eq!(std::fs::read(&out).unwrap(), b"an earlier file");
        outcomes.push((o.status.code(), text(&o).replace(name, "OUT")));
    }
    assert_eq!(
        outcomes[0], outcomes[1],
        "the same refusal for .bvh and .glb"
    );
    let out = dir.join("old.glb");
    let o = mocap(&["convert", CLIP, out.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    read_glb(&out);

    let o = mocap(&[
        "convert",
        CLIP,
        dir.join("new.glb").to_str().unwrap(),
        "--order",
        "XYZ",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--order"), "{}", text(&o));
    assert!(!dir.join("new.glb").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn record_writes_a_glb_take() {
    let dir = temp_dir("record");
    let out = dir.join("take.glb");
    // Two paths naming one file: refused before anything starts, as for BVH.
    let same = dir.join(".").join("take.glb");
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--out",
        out.to_str().unwrap(),
        "--raw",
        same.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("same file"), "{}", text(&o));
    assert!(!out.exists());
    // --order sets BVH channels: refused for a .glb, as convert refuses it (it was
    // silently ignored).
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--order",
        "XYZ",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("leave --order out"), "{}", text(&o));
    assert!(!out.exists());
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    let frames: usize = t
        .split("take.glb: ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no frame count in {t}"));
    // 20 s at 100 fps.
    assert_eq!(frames, 2000);
    let glb = read_glb(&out);
    assert!(glb.mesh, "a recorded take has the mannequin");
    let hips = glb.names.iter().position(|n| n == "Hips").unwrap();
    assert!(glb.translated[hips]);
    for (name, keys) in glb.names.iter().zip(&glb.rotations) {
        if let Some(keys) = keys {
            assert_eq!(keys.len(), frames, "{name}");
        }
    }
    assert!(!dir.join("take.glb.journal").exists());
    // A second take to the same path is refused without --force, the file untouched.
    let before = std::fs::read(&out).unwrap();
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("already exists"), "{}", text(&o));
    assert_eq!(std::fs::read(&out).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resolve_writes_a_glb_take_too() {
    // `mocap resolve RAW --out X.glb` writes glTF like `record` and `recover` (it wrote
    // BVH text under the `.glb` name), with the same motion as the take it re-solves.
    let dir = temp_dir("resolve");
    let (bvh, raw, glb_out) = (
        dir.join("take.bvh"),
        dir.join("take.raw"),
        dir.join("again.glb"),
    );
    let o = mocap(&[
        "record",
        "--simulate",
        CLIP,
        "--fast",
        "--duration",
        "4",
        "--out",
        bvh.to_str().unwrap(),
        "--raw",
        raw.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = mocap(&[
        "resolve",
        raw.to_str().unwrap(),
        "--out",
        glb_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("again.glb"), "{}", text(&o));
    let glb = read_glb(&glb_out);
    assert!(glb.mesh, "a re-solved take has the mannequin");
    let take = Bvh::parse(std::fs::read(&bvh).unwrap()).unwrap();
    assert_eq!(take.frame_count(), 400);
    // The BVH's angles are printed to four decimals; the re-solve reproduces the take.
    let worst = worst_key_error(&glb, &take);
    assert!(worst < 0.01, "worst key {worst}°");
    // --order is for BVH channels.
    let o = mocap(&[
        "resolve",
        raw.to_str().unwrap(),
        "--out",
        dir.join("ordered.glb").to_str().unwrap(),
        "--order",
        "XYZ",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!dir.join("ordered.glb").exists());
    // An existing `.glb` is refused without --force and left as it was.
    let before = std::fs::read(&glb_out).unwrap();
    let o = mocap(&[
        "resolve",
        raw.to_str().unwrap(),
        "--out",
        glb_out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("the glTF file"), "{}", text(&o));
    assert_eq!(std::fs::read(&glb_out).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}
