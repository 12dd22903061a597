//! The CMU clip shipped in `assets/clips/cmu_131_01.bvh`: read → write → read is
//! lossless to 1e-4°, in its own rotation order and re-encoded in every other; and
//! retargeting keeps every canonical bone pointing where its CMU bone points.

use std::path::PathBuf;

use glam::{DQuat, DVec3};
use mocap_core::bvh::{Bvh, EulerOrder, NamePreset, Retargeter, WriteOptions};
use mocap_core::skeleton::{Joint, Skeleton};

fn cmu_clip() -> Bvh {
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
    let bytes =
        std::fs::read(&path).unwrap_or_else(|e| panic!("{} (in the repo): {e}", path.display()));
    Bvh::parse(bytes).expect("the CMU clip parses")
}

fn angle_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * DVec3::new(d.x, d.y, d.z)
        .length()
        .atan2(d.w.abs())
        .to_degrees()
}

/// Largest rotation difference (degrees) and translation difference over all frames
/// and joints, after checking the hierarchies agree.
fn compare(a: &Bvh, b: &Bvh) -> (f64, f64) {
    assert_eq!(a.joints().len(), b.joints().len());
    assert_eq!(a.frame_count(), b.frame_count());
    assert_eq!(a.frame_time(), b.frame_time());
    for (x, y) in a.joints().iter().zip(b.joints()) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.parent, y.parent);
        assert!(x.offset.abs_diff_eq(y.offset, 1e-6));
        assert_eq!(x.end_site.is_some(), y.end_site.is_some());
    }
    let (mut rot, mut pos) = (0.0f64, 0.0f64);
    for f in 0..a.frame_count() {
        for j in 0..a.joints().len() {
            rot = rot.max(angle_deg(a.local_rotation(f, j), b.local_rotation(f, j)));
            pos = pos.max(
                (a.local_translation(f, j) - b.local_translation(f, j))
                    .abs()
                    .max_element(),
            );
        }
    }
    (rot, pos)
}

#[test]
fn cmu_clip_has_the_documented_shape() {
    let clip = cmu_clip();
    assert_eq!(clip.joints().len(), 31);
    assert_eq!(clip.frame_count(), 994);
    assert_eq!(clip.frame_time(), 0.0083333);
    assert_eq!(clip.channel_count(), 96);
    assert_eq!(clip.joints()[0].name, "Hips");
    assert_eq!(clip.joints()[0].channels.len(), 6);
    assert_eq!(NamePreset::detect(&clip), Some(NamePreset::CmuJoints));
}

#[test]
fn cmu_read_write_read_is_lossless() {
    let clip = cmu_clip();
    let text = clip.to_bvh_string(&WriteOptions::default());
    for token in text.split_whitespace() {
        if token.parse::<f64>().is_ok() {
            assert!(!token.contains(['e', 'E']), "exponent written: {token}");
        }
    }
    assert!(!text.contains('\r'));
    let back = Bvh::parse(&text).unwrap();
    let (rot, pos) = compare(&clip, &back);
    eprintln!(
        "CMU round trip, own orders: max rotation error {rot:.2e}°, max translation error {pos:.2e}"
    );
    assert!(rot < 1e-4, "{rot}°");
    assert!(pos < 1e-6);

    for order in EulerOrder::ALL {
        let opts = WriteOptions {
            order: Some(order),
            ..Default::default()
        };
        let back = Bvh::parse(clip.to_bvh_string(&opts)).unwrap();
        for j in back.joints() {
            let rotations: Vec<_> = j.channels.iter().filter(|c| c.is_rotation()).collect();
            assert_eq!(rotations.len(), 3);
        }
        let (rot, pos) = compare(&clip, &back);
        eprintln!("CMU round trip via {order}: max rotation error {rot:.2e}°");
        assert!(rot < 1e-4, "{order}: {rot}°");
        assert!(pos < 1e-6);
    }
}

#[test]
fn cmu_retarget_points_every_bone_like_the_source() {
    let clip = cmu_clip();
    let body = Skeleton::humanoid(1.75).unwrap();
    let map = NamePreset::CmuJoints.map(&clip);
    assert_eq!(map.mapped_count(), Joint::COUNT);
    let rt = Retargeter::new(&clip, map, &body).unwrap();
    // CMU's rest pose hangs the arms down: its T-pose lifts them 90° about the facing
    // axis; CMU already faces +Z.
    assert!(angle_deg(rt.facing(), DQuat::IDENTITY) < 1e-6);
    let lift = rt.source_t_pose(Joint::LeftUpperArm).unwrap();
    let src_arm = (clip.rest_positions()[map.get(Joint::LeftLowerArm).unwrap()]
        - clip.rest_positions()[map.get(Joint::LeftUpperArm).unwrap()])
    .normalize();
    assert!((lift * src_arm).abs_diff_eq(DVec3::X, 1e-9));
    eprintln!("CMU retarget scale: {:.4} m per CMU unit", rt.scale());
    assert!((rt.scale() - 0.0564).abs() < 0.01, "scale {}", rt.scale());

    let pairs = [
        (Joint::LeftUpperArm, Joint::LeftLowerArm),
        (Joint::RightLowerArm, Joint::RightHand),
        (Joint::LeftUpperLeg, Joint::LeftLowerLeg),
        (Joint::RightLowerLeg, Joint::RightFoot),
        (Joint::Spine, Joint::Chest),
    ];
    // A foot is the exception: its ankle-to-ball slope is each skeleton's own (CMU's
    // ankle sits 10° above its ball, the canonical one 27°), so it keeps its rotation
    // relative to the rest pose instead (checked below), and the canonical foot stands
    // as flat as CMU's whenever CMU's does.
    let rest = clip.rest_positions();
    let slope = |d: DVec3| d.y.atan2(d.x.hypot(d.z)).to_degrees();
    let src_slope =
        slope(rest[map.get(Joint::LeftToes).unwrap()] - rest[map.get(Joint::LeftFoot).unwrap()]);
    let can_slope = slope(
        (body.rest_position(Joint::LeftToes).unwrap()
            - body.rest_position(Joint::LeftFoot).unwrap())
        .as_dvec3(),
    );
    let mut worst = 0.0f64;
    let mut neck_bend = 0.0f64;
    for f in (0..clip.frame_count()).step_by(7) {
        let src = clip.world_transforms(f);
        let pose = rt.pose(f);
        let can = body.forward_kinematics(&pose);
        for (a, b) in pairs {
            let (sa, sb) = (map.get(a).unwrap(), map.get(b).unwrap());
            let d_src = (src[sb].position - src[sa].position).normalize();
            let d_can = (can.position(b).unwrap() - can.position(a).unwrap())
                .normalize()
                .as_dvec3();
            worst = worst.max(d_src.angle_between(d_can).to_degrees());
        }
        // CMU's neck is two bones (lowerneck, Neck): the canonical neck points along
        // their chord, from lowerneck to the head joint, as it is in this frame; where
        // lowerneck alone would put it differs by the Neck joint's bend.
        let (ln, head) = (map.get(Joint::Neck).unwrap(), map.get(Joint::Head).unwrap());
        let rest = clip.rest_positions();
        let d_src = (src[head].position - src[ln].position).normalize();
        let d_can = (can.position(Joint::Head).unwrap() - can.position(Joint::Neck).unwrap())
            .normalize()
            .as_dvec3();
        worst = worst.max(d_src.angle_between(d_can).to_degrees());
        let first_bone_only = (src[ln].rotation * (rest[head] - rest[ln])).normalize();
        neck_bend = neck_bend.max(first_bone_only.angle_between(d_src).to_degrees());
        // Every segment's world rotation relative to its T-pose matches the source's (the
        // neck's only up to that bend: it is swung onto the chord).
        for joint in Joint::ALL.into_iter().filter(|&j| j != Joint::Neck) {
            let s = map.get(joint).unwrap();
            let canonical = can.rotation(joint).unwrap().as_dquat() * rt.facing().inverse();
            let source = src[s].rotation * rt.source_t_pose(joint).unwrap().inverse();
            let e = angle_deg(canonical, source);
            assert!(e < 1e-4, "frame {f} {joint}: {e}°");
        }
        // The root follows the source root, scaled.
        let root = src[0].position * rt.scale();
        assert!(pose.root_position.as_dvec3().abs_diff_eq(root, 1e-5));
    }
    eprintln!(
        "CMU retarget: worst bone direction difference {worst:.2e}°; rest foot slopes {src_slope:.1}° (CMU) and {can_slope:.1}° (canonical); the neck's chord bends up to {neck_bend:.1}° from its first bone"
    );
    assert!(neck_bend > 5.0, "{neck_bend}°");
    assert!((can_slope - src_slope).abs() > 10.0);
    assert!(worst < 1e-3, "{worst}°");
}
