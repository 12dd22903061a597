//! `mocap convert` end to end: the built binary converts the CMU clip shipped in
//! `assets/clips/` and the output is read back and checked against the input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mocap_core::bvh::{Bvh, Channel, NamePreset};
use mocap_core::glam::{DQuat, DVec3};
use mocap_core::skeleton::Joint;

fn cmu_path() -> PathBuf {
    let path: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "..",
        "assets",
        "clips",
        "cmu_131_01.bvh",
    ]
    .iter()
    .collect();
    assert!(
        path.is_file(),
        "{} is missing from the repo",
        path.display()
    );
    path
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mocap-convert-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn mocap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(args)
        .output()
        .expect("the mocap binary runs")
}

fn read(path: &Path) -> Bvh {
    Bvh::parse(std::fs::read(path).unwrap()).unwrap()
}

fn angle_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * DVec3::new(d.x, d.y, d.z)
        .length()
        .atan2(d.w.abs())
        .to_degrees()
}

#[test]
fn converts_cmu_onto_the_canonical_skeleton() {
    let input = cmu_path();
    let out = scratch("canonical.bvh");
    let run = mocap(&[
        "convert",
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        "--skeleton",
        "canonical",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("cmu-joints, 22 of 22"), "{stdout}");

    let source = read(&input);
    let got = read(&out);
    let names: Vec<&str> = got.joints().iter().map(|j| j.name.as_str()).collect();
    let want: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
    assert_eq!(names, want);
    assert_eq!(got.frame_count(), source.frame_count());
    assert_eq!(got.frame_time(), source.frame_time());
    use Channel::*;
    assert_eq!(
        got.joints()[0].channels,
        vec![
            Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation
        ]
    );

    // Limbs point where the CMU limbs point, in every checked frame.
    let map = NamePreset::CmuJoints.map(&source);
    let canon = |j: Joint| got.joint_index(j.name()).unwrap();
    let limbs = [
        (Joint::LeftUpperArm, Joint::LeftLowerArm),
        (Joint::RightLowerArm, Joint::RightHand),
        (Joint::LeftUpperLeg, Joint::LeftLowerLeg),
        (Joint::RightLowerLeg, Joint::RightFoot),
    ];
    let mut worst = 0.0f64;
    for f in (0..source.frame_count()).step_by(11) {
        let s = source.world_transforms(f);
        let c = got.world_transforms(f);
        for (a, b) in limbs {
            let ds = s[map.get(b).unwrap()].position - s[map.get(a).unwrap()].position;
            let dc = c[canon(b)].position - c[canon(a)].position;
            worst = worst.max(ds.angle_between(dc).to_degrees());
        }
    }
    eprintln!("canonical output: worst limb direction difference {worst:.2e}°");
    assert!(worst < 1e-2, "{worst}°");
}

#[test]
fn reorders_and_resamples_the_source_skeleton() {
    let input = cmu_path();
    let out = scratch("zxy30.bvh");
    let run = mocap(&[
        "convert",
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        "--order",
        "ZXY",
        "--fps",
        "30",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let source = read(&input);
    let got = read(&out);
    assert_eq!(got.joints().len(), source.joints().len());
    assert_eq!(got.frame_time(), 1.0 / 30.0);
    let span = (source.frame_count() - 1) as f64 * source.frame_time();
    assert_eq!(got.frame_count(), (span * 30.0).floor() as usize + 1);
    for j in got.joints() {
        let rot: Vec<Channel> = j
            .channels
            .iter()
            .copied()
            .filter(|c| c.is_rotation())
            .collect();
        assert_eq!(
            rot,
            vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]
        );
    }
    // Output frame k is at k/30 s, within 0.005 source frames of frame 4k (the CMU
    // frame time .0083333 is a hair under 1/120 s), so it must nearly equal that frame.
    let mut worst = 0.0f64;
    for k in (0..got.frame_count()).step_by(5) {
        let i = ((k as f64 / 30.0) / source.frame_time()).round() as usize;
        for j in 0..got.joints().len() {
            worst = worst.max(angle_deg(
                got.local_rotation(k, j),
                source.local_rotation(i, j),
            ));
        }
    }
    eprintln!("30 fps output vs nearest 120 fps source frame: worst {worst:.3}°");
    assert!(worst < 0.2, "{worst}°");
    // And exactly what the library's resampler gives.
    let lib = source.resample(30.0).unwrap();
    for k in 0..got.frame_count() {
        for j in 0..got.joints().len() {
            assert!(angle_deg(got.local_rotation(k, j), lib.local_rotation(k, j)) < 1e-4);
        }
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let bad = scratch("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Qrotation Xrotation Yrotation\n}\nMOTION\nFrames: 0\nFrame Time: 0.1\n").unwrap();
    let run = mocap(&[
        "convert",
        bad.to_str().unwrap(),
        scratch("never.bvh").to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("bad.bvh is not a valid BVH file"),
        "{stderr}"
    );
    assert!(
        stderr.contains("line 5: unknown channel `Qrotation`"),
        "{stderr}"
    );

    let run = mocap(&["convert", "/nonexistent/in.bvh", "out.bvh"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("cannot read /nonexistent/in.bvh"));

    let run = mocap(&["convert", "a.bvh", "b.bvh", "--order", "XXY"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("not a rotation order"));

    // Options that would do nothing are usage errors, not silently ignored.
    for (args, option) in [
        (&["a.bvh", "b.bvh", "--names", "mixamo"][..], "--names"),
        (&["a.bvh", "b.bvh", "--height", "1.6"][..], "--height"),
        (&["a.bvh", "b.bvh", "--no-mesh"][..], "--no-mesh"),
        (
            &["a.bvh", "b.bvh", "--metres-per-unit", "0.05"][..],
            "--metres-per-unit",
        ),
        (&["a.bvh", "b.glb", "--decimals", "2"][..], "--decimals"),
    ] {
        let run = mocap(&[&["convert"][..], args].concat());
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(&format!("{option} does nothing here")),
            "{args:?}: {stderr}"
        );
    }
}

/// `-` (or `/dev/stdout`) as the output: the clip is all that goes down the pipe, and
/// what convert says goes to stderr; an independent reader takes the bytes as the clip.
#[test]
fn a_clip_written_to_stdout_is_all_the_pipe_gets() {
    let stand = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/synthetic/stand.bvh"
    );
    let source = read(Path::new(stand));
    for output in [&["-"][..], &["/dev/stdout", "--force"][..]] {
        let run = mocap(&[&["convert", stand][..], output].concat());
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{output:?}: {stderr}");
        assert!(
            stderr.contains("read ") && stderr.contains("wrote standard output: "),
            "{stderr}"
        );
        let clip = Bvh::parse(&run.stdout).unwrap_or_else(|e| {
            panic!("{output:?}: {e}: {}", String::from_utf8_lossy(&run.stdout))
        });
        assert_eq!(clip.frame_count(), source.frame_count());
        assert_eq!(clip.joints().len(), source.joints().len());
    }
    assert!(!Path::new("-").exists(), "a file named `-` was written");
    // A reader that goes away (`| head -1`): the write fails, said of standard output
    // (not of `/dev/stdout`, which nobody typed).
    let cmu = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/clips/cmu_131_01.bvh"
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_mocap"))
        .args(["convert", cmu, "-"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut first,
    )
    .unwrap();
    assert_eq!(first, "HIERARCHY\n");
    let run = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot write standard output: Broken pipe"),
        "{stderr}"
    );
}
