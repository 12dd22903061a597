//! The work a BVH file causes is bounded by its size (issue #14):
//!
//! - a frame count no line backs is refused (`CHANNELS 0` with `Frames: 1000000000000`
//!   used to abort `convert` on an allocation failure);
//! - nesting deeper than [`MAX_DEPTH`] is refused with its line (a 1.6 MB file 20,000
//!   joints deep used to make a 1 GB file: indentation grew with depth);
//! - the writer's output is linear in the clip, however deep it nests or however many
//!   joints have no channels;
//! - retargeting through long chains of static joints gives the same poses as without
//!   them (it folds them instead of walking them every frame).

use glam::DVec3;
use mocap_core::bvh::{
    self, Bvh, BvhError, BvhJoint, Channel, MAX_DEPTH, NamePreset, WriteOptions,
};
use mocap_core::frames::angle_between;
use mocap_core::skeleton::{Joint, Skeleton};

/// A chain `depth` joints deep; only the root has channels (one), `frames` frames.
fn chain_text(depth: usize, frames: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
    for i in 1..depth {
        s.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\n"));
    }
    s.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    for _ in 0..depth {
        s.push_str("}\n");
    }
    s.push_str(&format!("MOTION\nFrames: {frames}\nFrame Time: 0.01\n"));
    for f in 0..frames {
        s.push_str(&format!("{f}\n"));
    }
    s
}

fn chain_clip(depth: usize, frames: usize) -> Bvh {
    let joints = (0..depth)
        .map(|i| BvhJoint {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            offset: DVec3::Y,
            channels: if i == 0 {
                vec![Channel::Xrotation]
            } else {
                vec![]
            },
            end_site: (i + 1 == depth).then_some(DVec3::Y),
        })
        .collect();
    let values = (0..frames).map(|f| f as f64).collect();
    Bvh::new(joints, 0.01, frames, values).unwrap()
}

#[test]
fn a_frame_count_no_line_backs_is_refused() {
    // The 200-byte file of the issue.
    let text = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 1000000000000\nFrame Time: 0.0333333\n";
    assert!(text.len() <= 200);
    assert_eq!(
        Bvh::parse(text),
        Err(BvhError::FrameCountMismatch {
            line: 13,
            declared: 1_000_000_000_000,
            found: 0,
        })
    );
    // Without channels each frame is an empty line: a count the line breaks back is read.
    let three = text.replace("Frames: 1000000000000", "Frames: 3") + "\n\n\n";
    let b = Bvh::parse(&three).unwrap();
    assert_eq!(b.frame_count(), 3);
    let back = Bvh::parse(b.to_bvh_string(&WriteOptions::default())).unwrap();
    assert_eq!(back.frame_count(), 3);
    let two_lines = text.replace("Frames: 1000000000000", "Frames: 3") + "\n\n";
    assert_eq!(
        Bvh::parse(&two_lines),
        Err(BvhError::FrameCountMismatch {
            line: 13,
            declared: 3,
            found: 2,
        })
    );
}

#[test]
fn nesting_deeper_than_the_limit_is_refused_with_its_line() {
    // The 20,000-deep file of the issue (1.6 MB once indented; here unindented).
    let text = chain_text(20_000, 1);
    let err = Bvh::parse(&text).unwrap_err();
    // Joint j1 is on line 6, each takes 3 lines; j{MAX_DEPTH} is one level too deep.
    let line = 6 + 3 * (MAX_DEPTH - 1);
    assert_eq!(
        err,
        BvhError::TooDeep {
            line,
            limit: MAX_DEPTH
        }
    );
    assert!(err.to_string().contains(&format!("line {line}")), "{err}");
    // At the limit it reads, writes and reads back the same.
    let deepest = Bvh::parse(chain_text(MAX_DEPTH, 2)).unwrap();
    assert_eq!(deepest.joints().len(), MAX_DEPTH);
    let back = Bvh::parse(deepest.to_bvh_string(&WriteOptions::default())).unwrap();
    assert_eq!(back.joints().len(), MAX_DEPTH);
    assert_eq!(back.joints()[MAX_DEPTH - 1].parent, Some(MAX_DEPTH - 2));
}

#[test]
fn the_writer_is_linear_in_depth() {
    // Built through the API, which has no depth limit: 20,000 levels.
    let clip = chain_clip(20_000, 2);
    let text = clip.to_bvh_string(&WriteOptions::default());
    // Each joint is five short lines at most MAX_INDENT tabs deep (was ~1 GB).
    let bound = 20_000 * 5 * (bvh::write::MAX_INDENT + 32);
    assert!(text.len() < bound, "{} bytes", text.len());
    assert!(text.contains(&format!("\n{}JOINT j19999\n", "\t".repeat(32))));
}

#[test]
fn joints_without_channels_add_no_values_per_frame() {
    // 5,000 static joints under a root with one channel, 1,000 frames (0.3 MB): each
    // static joint used to get three rotation channels, 15 million values (135 MB); now
    // the output is the hierarchy plus the root's six conventional channels per frame.
    let mut text = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Yrotation\n");
    for i in 0..5_000 {
        text.push_str(&format!(
            "JOINT s{i}\n{{\nOFFSET 1 0 0\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n"
        ));
    }
    text.push_str("}\nMOTION\nFrames: 1000\nFrame Time: 0.01\n");
    for f in 0..1000 {
        text.push_str(&format!("{}\n", f % 90));
    }
    let clip = Bvh::parse(&text).unwrap();
    let out = clip.to_bvh_string(&WriteOptions::default());
    assert!(
        out.len() < 4 * text.len(),
        "{} bytes from {}",
        out.len(),
        text.len()
    );
    let back = Bvh::parse(&out).unwrap();
    assert_eq!(back.channel_count(), 6);
    assert!(back.joints()[1..].iter().all(|j| j.channels.is_empty()));
    for f in [0, 45, 999] {
        assert!(
            back.local_rotation(f, 0)
                .abs_diff_eq(clip.local_rotation(f, 0), 1e-9)
        );
    }
}

/// The canonical skeleton as a BVH source with one moving frame.
fn body_clip() -> (Skeleton, Bvh) {
    use mocap_core::skeleton::{Pose, PoseClip};
    let body = Skeleton::humanoid(1.7).unwrap();
    let poses = (0..3)
        .map(|k| {
            let t = k as f32 * 0.3;
            let mut p = Pose::identity(glam::Vec3::new(0.1 * t, 0.95, 0.0));
            p.set_rotation(Joint::Spine, glam::Quat::from_rotation_x(0.4 * t));
            p.set_rotation(Joint::Chest, glam::Quat::from_rotation_z(-0.3 * t));
            p.set_rotation(Joint::LeftUpperArm, glam::Quat::from_rotation_y(t));
            p
        })
        .collect();
    let clip = PoseClip::new(0.1, poses).unwrap();
    let bvh = bvh::from_pose_clip(&body, &clip, bvh::EulerOrder::ZXY);
    (body, bvh)
}

#[test]
fn retargeting_folds_long_static_chains() {
    let (body, plain) = body_clip();
    // Split the Chest's offset into 20,000 static joints between Spine and Chest.
    let n = 20_000;
    let chest = plain.joint_index("Chest").unwrap();
    let spine = plain.joint_index("Spine").unwrap();
    let mut joints = Vec::new();
    let remap = |i: usize| if i >= chest { i + n } else { i };
    for (i, j) in plain.joints().iter().enumerate() {
        if i == chest {
            for k in 0..n {
                joints.push(BvhJoint {
                    name: format!("link{k}"),
                    parent: Some(if k == 0 { spine } else { chest + k - 1 }),
                    offset: j.offset / n as f64,
                    channels: vec![],
                    end_site: None,
                });
            }
            joints.push(BvhJoint {
                parent: Some(chest + n - 1),
                offset: DVec3::ZERO,
                ..j.clone()
            });
        } else {
            joints.push(BvhJoint {
                parent: j.parent.map(remap),
                ..j.clone()
            });
        }
    }
    let long = Bvh::new(
        joints,
        plain.frame_time(),
        plain.frame_count(),
        plain.values().to_vec(),
    )
    .unwrap();
    let a = bvh::retarget(&plain, NamePreset::Vrm.map(&plain), &body).unwrap();
    let b = bvh::retarget(&long, NamePreset::Vrm.map(&long), &body).unwrap();
    for (pa, pb) in a.poses().iter().zip(b.poses()) {
        assert!(pa.root_position.abs_diff_eq(pb.root_position, 1e-5));
        for j in Joint::ALL {
            let e = angle_between(pa.rotation(j), pb.rotation(j)).to_degrees();
            assert!(e < 1e-3, "{j}: {e}°");
        }
    }
    // And the folded chain puts the chest where full forward kinematics does.
    let world = long.world_transforms(2);
    let plain_world = plain.world_transforms(2);
    assert!(
        world[chest + n]
            .position
            .abs_diff_eq(plain_world[chest].position, 1e-9)
    );
}
