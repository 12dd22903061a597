//! Writing canonical-skeleton motion as BVH.
//!
//! [`from_pose_clip`] builds a [`Bvh`] whose hierarchy is the [`Skeleton`]: joints named
//! as [`Joint::name`] (`Hips`, `LeftUpperArm`, …), rest offsets in metres, an End Site at
//! every leaf (head top, fingertips, toe tips), `Xposition Yposition Zposition` plus
//! three rotations on `Hips`, three rotations on every other joint, all in one order.
//! Its rest pose is the canonical T-pose facing +Z, so any BVH reader shows the clip as
//! the canonical skeleton would.

use glam::DVec3;

use super::euler::EulerOrder;
use super::layout::{Encoder, conventional_channels};
use super::model::{Bvh, BvhJoint};
use crate::skeleton::{PoseClip, Skeleton};

/// The hierarchy of a skeleton as BVH joints with the conventional channels in `order`.
pub fn skeleton_joints(skeleton: &Skeleton, order: EulerOrder) -> Vec<BvhJoint> {
    let bones = skeleton.bones();
    bones
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let is_leaf = !(0..bones.len()).any(|k| skeleton.parent_index(k) == Some(i));
            BvhJoint {
                name: b.joint.name().to_string(),
                parent: skeleton.parent_index(i),
                offset: b.offset.as_dvec3(),
                channels: conventional_channels(i == 0, order),
                end_site: is_leaf.then(|| b.tip.as_dvec3()),
            }
        })
        .collect()
}

/// The clip as BVH on the skeleton's hierarchy, rotations in `order` (continuous from
/// frame to frame).
pub fn from_pose_clip(skeleton: &Skeleton, clip: &PoseClip, order: EulerOrder) -> Bvh {
    let joints = skeleton_joints(skeleton, order);
    let bones = skeleton.bones();
    let mut enc = Encoder::new(joints);
    for pose in clip.poses() {
        enc.push(
            |i| {
                let q = pose.rotation(bones[i].joint).as_dquat().normalize();
                let t = if i == 0 {
                    pose.root_position.as_dvec3()
                } else {
                    DVec3::ZERO
                };
                (t, q)
            },
            |_| None,
        );
    }
    enc.finish(clip.frame_time())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{NamePreset, retarget};
    use crate::frames::angle_between;
    use crate::skeleton::{Joint, Pose};
    use glam::{Quat, Vec3};

    #[test]
    fn canonical_clip_survives_bvh_and_identity_retarget() {
        let body = Skeleton::humanoid(1.8).unwrap();
        let poses: Vec<Pose> = (0..20)
            .map(|f| {
                let t = f as f32 * 0.1;
                let mut p = Pose::identity(Vec3::new(t, 0.98, -t));
                p.set_rotation(Joint::Hips, Quat::from_rotation_y(3.0 * t));
                p.set_rotation(
                    Joint::LeftUpperArm,
                    Quat::from_euler(glam::EulerRot::XYZ, t, -t, 2.0 * t),
                );
                p.set_rotation(Joint::RightLowerLeg, Quat::from_rotation_x(0.8 * t));
                p.set_rotation(Joint::Head, Quat::from_rotation_z(-t));
                p
            })
            .collect();
        let clip = PoseClip::new(1.0 / 60.0, poses).unwrap();
        for order in EulerOrder::ALL {
            let bvh = from_pose_clip(&body, &clip, order);
            assert_eq!(bvh.joints().len(), body.bones().len());
            let text = crate::bvh::write::to_string(&bvh, &Default::default());
            let back = Bvh::parse(text.as_bytes()).unwrap();
            let map = NamePreset::Vrm.map(&back);
            assert_eq!(map.mapped_count(), Joint::COUNT);
            let again = retarget(&back, map, &body).unwrap();
            assert!((again.frame_time() - clip.frame_time()).abs() < 1e-15);
            for (a, b) in clip.poses().iter().zip(again.poses()) {
                assert!(a.root_position.abs_diff_eq(b.root_position, 1e-5));
                for j in Joint::ALL {
                    let err = angle_between(a.rotation(j), b.rotation(j)).to_degrees();
                    // f32 poses: a few 1e-5° of rounding, far below 1e-4°.
                    assert!(err < 1e-4, "{order} {j}: {err}°");
                }
            }
        }
    }
}
