//! Driving another humanoid's skeleton (a rig) from the canonical solve, Bevy-free, and
//! writing takes on that skeleton as BVH.
//!
//! A rig lists bones parent-first, each with its rest translation and rotation (relative
//! to its parent) and, if it plays a canonical joint, the bone's world rotation at the
//! canonical T-pose (`t_pose`). Rotations live in *rig space* (the frame of the rig root's
//! parent); `actor_to_rig` (`F`) maps actor space into it. With `S` a canonical segment's
//! world rotation, a playing bone's world rotation is `G = F · S · F⁻¹ · t_pose`, any other
//! bone's is `G = G_parent · rest`, and its local rotation is `G_parent⁻¹ · G`. So rigs whose
//! rest pose is not a T-pose and whose bone axes are arbitrary are driven correctly.
//!
//! ## Root translation
//! The rig's root bone moves with the actor's root (`Pose::root_position`, actor space:
//! Y up, floor `y = 0`, metres). With `r` the root, `r₀` the canonical skeleton's rest
//! hips position and `s` the [`RigSkeleton::root_scale`] (rig units per canonical metre:
//! the rig's leg length over the canonical one, see [`root_scale`]), the root bone's
//! translation (in rig space, rig units) is `t = t_rest + F · (r − r₀) · s`. At rest it
//! stands where it was bound; a crouch that lowers the canonical hips by `d` lowers the
//! rig's hips by `d · s`, which is what its own legs, bent the same way, need: a rig of
//! other proportions or units keeps its feet on its own floor and steps its own length.

use crate::bvh::{Bvh, BvhJoint, EulerOrder};
use crate::skeleton::{Joint, Pose, Skeleton};
use glam::{DVec3, Quat, Vec3};

/// One bone of a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigBoneSpec {
    /// Its name (written to BVH).
    pub name: String,
    /// Index of the parent bone (`None` for the root).
    pub parent: Option<usize>,
    /// Rest translation relative to the parent, metres.
    pub rest_translation: Vec3,
    /// Rest rotation relative to the parent.
    pub rest_local: Quat,
    /// The canonical joint it plays and its world rotation at the canonical T-pose.
    pub plays: Option<(Joint, Quat)>,
}

/// A rig's skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct RigSkeleton {
    /// Parent-first.
    pub bones: Vec<RigBoneSpec>,
    /// Actor space → rig space.
    pub actor_to_rig: Quat,
    /// The canonical skeleton's rest hips position (actor space, metres): where the root
    /// is when the rig's root bone stands at its rest translation.
    pub rest_root: Vec3,
    /// Rig units per canonical metre for root motion (see the [module docs](self) and
    /// [`root_scale`]).
    pub root_scale: f32,
}

/// Height of the hips above the lowest rest point (joints and tips) of a canonical
/// skeleton, in its units; 0 for a skeleton with nothing below its hips.
pub fn hips_height(skeleton: &Skeleton) -> f32 {
    let lowest = skeleton
        .bones()
        .iter()
        .filter_map(|b| {
            skeleton
                .rest_position(b.joint)
                .map(|p| p.y.min((p + b.tip).y))
        })
        .fold(f32::INFINITY, f32::min);
    let hips = skeleton.rest_pose().root_position.y;
    if lowest.is_finite() {
        (hips - lowest).max(0.0)
    } else {
        0.0
    }
}

/// Mean leg length (thigh + shank: hip joint → knee → ankle) over the legs whose three
/// joints `position` knows, in its units; `None` without a whole leg.
pub fn leg_length(position: impl Fn(Joint) -> Option<Vec3>) -> Option<f32> {
    let legs = [
        (Joint::LeftUpperLeg, Joint::LeftLowerLeg, Joint::LeftFoot),
        (Joint::RightUpperLeg, Joint::RightLowerLeg, Joint::RightFoot),
    ];
    let lengths: Vec<f32> = legs
        .iter()
        .filter_map(|&(hip, knee, ankle)| {
            let (h, k, a) = (position(hip)?, position(knee)?, position(ankle)?);
            Some(h.distance(k) + k.distance(a))
        })
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    (!lengths.is_empty()).then(|| lengths.iter().sum::<f32>() / lengths.len() as f32)
}

/// Rig units per canonical metre for root motion.
///
/// The rig's leg length over the canonical skeleton's ([`leg_length`]; `rig_leg` in rig
/// units): root motion comes from legs (steps, crouches and kneels move the hips by
/// multiples of the leg's length), so this keeps a rig's feet on its floor and its
/// steps its own length whatever its units and proportions. Without legs on either side:
/// the rig's hips height above its lowest rest point over the canonical one
/// ([`hips_height`]), with `rest_positions` the rig's rest joint positions in rig space,
/// the hips first, and `up` the actor's up in rig space (`F · Y`); then the ratio of
/// vertical extents (rig over stature); then 1. Never 0 nor non-finite.
pub fn root_scale(
    rig_leg: Option<f32>,
    rest_positions: &[Vec3],
    up: Vec3,
    skeleton: &Skeleton,
) -> f32 {
    const MIN: f32 = 1e-6;
    let usable = |r: f32| r.is_finite() && r > 0.0;
    if let (Some(rig), Some(canonical)) = (rig_leg, leg_length(|j| skeleton.rest_position(j)))
        && rig > MIN
        && canonical > MIN
        && usable(rig / canonical)
    {
        return rig / canonical;
    }
    let up = up.normalize_or(Vec3::Y);
    let heights = rest_positions
        .iter()
        .map(|p| p.dot(up))
        .filter(|h| h.is_finite());
    let (lo, hi) = heights.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), h| {
        (lo.min(h), hi.max(h))
    });
    let rig_hips = rest_positions.first().map_or(0.0, |p| p.dot(up) - lo);
    let can_hips = hips_height(skeleton);
    let ratio = if rig_hips > MIN && can_hips > MIN {
        rig_hips / can_hips
    } else if hi - lo > MIN && skeleton.height() > MIN {
        (hi - lo) / skeleton.height()
    } else {
        1.0
    };
    if usable(ratio) { ratio } else { 1.0 }
}

/// The root bone's translation (rig space, rig units) for an actor-space root `root`:
/// `rest_translation + actor_to_rig · (root − rest_root) · scale` (see the
/// [module docs](self)). `None` when the result is not finite.
pub fn rig_root_translation(
    rest_translation: Vec3,
    actor_to_rig: Quat,
    rest_root: Vec3,
    scale: f32,
    root: Vec3,
) -> Option<Vec3> {
    let t = rest_translation + actor_to_rig * ((root - rest_root) * scale);
    t.is_finite().then_some(t)
}

/// Local rotations (parent-first, one per bone) for canonical world rotations `segment`
/// (actor space), given each bone's `(parent, rest_local, plays)`.
pub fn drive_rig(
    bones: impl IntoIterator<Item = (Option<usize>, Quat, Option<(Joint, Quat)>)>,
    actor_to_rig: Quat,
    segment: &[Quat; Joint::COUNT],
    out: &mut Vec<Quat>,
) {
    let f = actor_to_rig;
    let mut world: Vec<Quat> = Vec::new();
    for (parent, rest_local, plays) in bones {
        let parent = parent
            .and_then(|p| world.get(p).copied())
            .unwrap_or(Quat::IDENTITY);
        let g = match plays {
            Some((joint, t_pose)) => {
                (f * segment[joint.index()] * f.inverse() * t_pose).normalize()
            }
            None => (parent * rest_local).normalize(),
        };
        world.push(g);
        out.push((parent.inverse() * g).normalize());
    }
}

impl RigSkeleton {
    /// Local rotations of every bone for canonical world rotations `segment`.
    pub fn drive(&self, segment: &[Quat; Joint::COUNT], out: &mut Vec<Quat>) {
        drive_rig(
            self.bones.iter().map(|b| (b.parent, b.rest_local, b.plays)),
            self.actor_to_rig,
            segment,
            out,
        );
    }

    /// The root bone's translation (rig space, rig units) for an actor-space root (see
    /// the [module docs](self)); its rest translation when the result is not finite.
    pub fn root_translation(&self, root: Vec3) -> Vec3 {
        let rest = self
            .bones
            .first()
            .map_or(Vec3::ZERO, |b| b.rest_translation);
        rig_root_translation(
            rest,
            self.actor_to_rig,
            self.rest_root,
            self.root_scale,
            root,
        )
        .unwrap_or(rest)
    }

    /// A canonical take (`poses` on `canonical`, one per frame) as BVH on this rig's
    /// skeleton: joint names and rest offsets of the rig, position channels on the root
    /// (each pose's root through [`RigSkeleton::root_translation`], turned into actor
    /// space), three rotation channels in `order` everywhere. The BVH world is actor space
    /// (Y up, the actor facing +Z), whatever frame the rig lives in; lengths are in rig
    /// units.
    pub fn bvh_from_poses(
        &self,
        canonical: &Skeleton,
        poses: &[Pose],
        frame_time: f64,
        order: EulerOrder,
    ) -> Bvh {
        let joints: Vec<BvhJoint> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| BvhJoint {
                name: b.name.replace(char::is_whitespace, "_"),
                parent: b.parent,
                offset: if b.parent.is_none() {
                    (self.actor_to_rig.inverse() * b.rest_translation).as_dvec3()
                } else {
                    b.rest_translation.as_dvec3()
                },
                channels: crate::bvh::layout::conventional_channels(b.parent.is_none(), order),
                end_site: (!self.bones.iter().any(|c| c.parent == Some(i))).then_some(DVec3::ZERO),
            })
            .collect();
        let mut enc = crate::bvh::layout::Encoder::new(joints);
        let mut locals = Vec::with_capacity(self.bones.len());
        for pose in poses {
            let world = canonical.forward_kinematics(pose);
            let segment: [Quat; Joint::COUNT] = core::array::from_fn(|i| {
                Joint::from_index(i)
                    .and_then(|j| world.rotation(j))
                    .unwrap_or(Quat::IDENTITY)
            });
            locals.clear();
            self.drive(&segment, &mut locals);
            let to_actor = self.actor_to_rig.inverse();
            let root = to_actor * self.root_translation(pose.root_position);
            enc.push(
                |i| match i {
                    0 => (
                        root.as_dvec3(),
                        (to_actor * locals[0]).as_dquat().normalize(),
                    ),
                    _ => (DVec3::ZERO, locals[i].as_dquat().normalize()),
                },
                |_| None,
            );
        }
        enc.finish(frame_time)
    }
}

/// Reads a canonical take written by the recorder (joints named as [`Joint::name`]) back
/// into poses: rotations, and the root position from the root `Hips` joint's translation
/// (actor space, metres; the rest position when the take's root is not `Hips` or a value
/// is not finite). Joints the skeleton lacks are ignored.
pub fn canonical_poses(bvh: &Bvh, skeleton: &Skeleton) -> Vec<Pose> {
    let joints: Vec<Option<Joint>> = bvh
        .joints()
        .iter()
        .map(|j| Joint::from_name(&j.name))
        .collect();
    let hips = joints
        .iter()
        .position(|j| *j == Some(Joint::Hips))
        .filter(|&h| bvh.joints()[h].parent.is_none());
    (0..bvh.frame_count())
        .map(|f| {
            let mut pose = skeleton.rest_pose();
            if let Some(h) = hips {
                let root = bvh.local_translation(f, h).as_vec3();
                if root.is_finite() {
                    pose.root_position = root;
                }
            }
            for (i, j) in joints.iter().enumerate() {
                if let Some(j) = j {
                    pose.set_rotation(*j, bvh.local_rotation(f, i).as_quat());
                }
            }
            pose
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{WriteOptions, from_pose_clip};
    use crate::skeleton::PoseClip;

    /// The canonical skeleton as a rig in centimetres whose rig space is Z-up (`F` turns
    /// actor +Y onto +Z), like a glTF exported from a Z-up tool.
    fn centimetre_z_up_rig(skeleton: &Skeleton) -> RigSkeleton {
        let f = Quat::from_rotation_x(core::f32::consts::FRAC_PI_2);
        let bones = skeleton.bones();
        let index = |j: Joint| bones.iter().position(|b| b.joint == j);
        let rest: Vec<Vec3> = bones
            .iter()
            .map(|b| f * skeleton.rest_position(b.joint).unwrap() * 100.0)
            .collect();
        RigSkeleton {
            bones: bones
                .iter()
                .enumerate()
                .map(|(i, b)| RigBoneSpec {
                    name: format!("cm_{}", b.joint.name()),
                    parent: skeleton.parent(b.joint).and_then(index),
                    rest_translation: if i == 0 { rest[0] } else { b.offset * 100.0 },
                    rest_local: if i == 0 { f } else { Quat::IDENTITY },
                    plays: Some((b.joint, f)),
                })
                .collect(),
            actor_to_rig: f,
            rest_root: skeleton.rest_pose().root_position,
            root_scale: root_scale(
                leg_length(|j| index(j).map(|i| rest[i])),
                &rest,
                f * Vec3::Y,
                skeleton,
            ),
        }
    }

    /// A crouching walk: the root travels 1.2 m along x and −0.6 m along z and drops
    /// 0.25 m while the knees bend and the body turns.
    fn moving_poses(skeleton: &Skeleton) -> Vec<Pose> {
        let rest = skeleton.rest_pose().root_position;
        (0..40)
            .map(|k| {
                let t = k as f32 / 39.0;
                let mut p = Pose::identity(rest + Vec3::new(1.2 * t, -0.25 * t, -0.6 * t));
                p.set_rotation(Joint::Hips, Quat::from_rotation_y(0.8 * t));
                p.set_rotation(Joint::LeftUpperLeg, Quat::from_rotation_x(-1.1 * t));
                p.set_rotation(Joint::LeftLowerLeg, Quat::from_rotation_x(1.6 * t));
                p.set_rotation(Joint::RightUpperLeg, Quat::from_rotation_x(-0.4 * t));
                p
            })
            .collect()
    }

    #[test]
    fn the_canonical_hips_stand_at_their_height_above_the_soles() {
        let s = Skeleton::humanoid(1.75).unwrap();
        assert!((hips_height(&s) - 0.545 * 1.75).abs() < 1e-5);
        let rig = centimetre_z_up_rig(&s);
        assert!((rig.root_scale - 100.0).abs() < 1e-3, "{}", rig.root_scale);
        let leg = leg_length(|j| s.rest_position(j)).unwrap();
        assert!((leg - (0.245 + 0.246) * 1.75).abs() < 1e-5, "{leg}");
        // Without legs: the hips height above the lowest rest point (along the rig's up).
        let legless = [Vec3::new(0.0, 0.0, 2.0), Vec3::new(0.3, 0.0, 0.5)];
        let by_hips = root_scale(None, &legless, Vec3::Z, &s);
        assert!((by_hips - 1.5 / hips_height(&s)).abs() < 1e-5, "{by_hips}");
        // Degenerate rigs fall back, never to 0 or NaN.
        assert_eq!(root_scale(None, &[], Vec3::Y, &s), 1.0);
        let one = root_scale(Some(0.0), &[Vec3::new(0.0, 5.0, 0.0)], Vec3::Y, &s);
        assert_eq!(one, 1.0);
        let nan = root_scale(Some(f32::NAN), &[Vec3::NAN, Vec3::ZERO], Vec3::Y, &s);
        assert!(nan.is_finite() && nan > 0.0);
        assert_eq!(
            rig_root_translation(Vec3::ZERO, Quat::IDENTITY, Vec3::ZERO, 1.0, Vec3::NAN),
            None
        );
        assert_eq!(
            rig.root_translation(Vec3::INFINITY),
            rig.bones[0].rest_translation
        );
    }

    #[test]
    fn a_rig_take_moves_its_root_with_the_poses_and_keeps_the_body_in_shape() {
        let s = Skeleton::humanoid(1.75).unwrap();
        let rig = centimetre_z_up_rig(&s);
        let poses = moving_poses(&s);
        let bvh = rig.bvh_from_poses(&s, &poses, 0.01, EulerOrder::ZXY);
        let text = bvh.to_bvh_string(&WriteOptions::default());
        let back = Bvh::parse(text.as_bytes()).unwrap();
        assert_eq!(back.frame_count(), poses.len());
        let mut worst = 0f64;
        for (f, pose) in poses.iter().enumerate() {
            // Root channel: the pose's root in centimetres (the rig's hips height over the
            // canonical one is exactly 100 here).
            let root = back.local_translation(f, 0);
            let want = (pose.root_position * 100.0).as_dvec3();
            assert!(
                root.distance(want) < 1e-3,
                "frame {f}: root {root} want {want}"
            );
            // Every joint where the canonical body has it, in centimetres.
            let canonical = s.forward_kinematics(pose);
            let world = back.world_transforms(f);
            for (i, b) in s.bones().iter().enumerate() {
                let want = (canonical.position(b.joint).unwrap() * 100.0).as_dvec3();
                let d = world[i].position.distance(want);
                worst = worst.max(d);
                assert!(d < 0.05, "frame {f} {}: {} cm off", b.joint, d);
            }
        }
        // The root really moved: 1.2 m, −0.25 m, −0.6 m over the take.
        let last = back.local_translation(poses.len() - 1, 0) - back.local_translation(0, 0);
        assert!(
            (last - glam::DVec3::new(120.0, -25.0, -60.0)).length() < 1e-2,
            "{last}"
        );
        assert!(worst < 0.05, "{worst}");
    }

    #[test]
    fn canonical_takes_read_back_with_their_root() {
        let s = Skeleton::humanoid(1.75).unwrap();
        let poses = moving_poses(&s);
        let clip = PoseClip::new(0.01, poses.clone()).unwrap();
        let text =
            from_pose_clip(&s, &clip, EulerOrder::ZXY).to_bvh_string(&WriteOptions::default());
        let back = canonical_poses(&Bvh::parse(text.as_bytes()).unwrap(), &s);
        assert_eq!(back.len(), poses.len());
        for (a, b) in poses.iter().zip(&back) {
            assert!(a.root_position.distance(b.root_position) < 1e-5);
            for j in Joint::ALL {
                assert!(crate::frames::angle_between(a.rotation(j), b.rotation(j)) < 1e-4);
            }
        }
    }
}
