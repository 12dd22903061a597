//! Layering live mocap over authored animation.
//!
//! A rig can be animated by Bevy's `AnimationPlayer` and driven by an actor at once. The
//! plugin's pose writes ([`crate::MocapSystems::WritePose`]) run after Bevy's
//! `AnimationSystems` in `PostUpdate` (and before transform propagation), so each frame
//! the animation writes first and mocap second: without a [`MocapLayer`] mocap simply
//! wins on every bone it drives.
//!
//! With a [`MocapLayer`] on the actor, each bone's local rotation becomes
//! `slerp(animated, mocap, w)` with `w` = the layer's `weight` × the bone's joint weight
//! ([`JointWeights`], usually from a [`JointMask`]): `w = 0` leaves the animation's
//! rotation untouched, `w = 1` is pure mocap. Blending is in each bone's local space (the
//! rotation relative to its parent bone), as animation layers and avatar masks do: an
//! arm at weight 1 under an animated chest keeps the mocap arm's rotation relative to
//! that chest. Bones that play no canonical joint take the weight of their nearest
//! played ancestor; the root bone's translation (root motion) is blended with the hips'
//! weight. Weights are read every frame, so changing them fades mocap in and out.
//!
//! "Animated" is whatever the bone's `Transform` held before the mocap write this frame.
//! A bone nothing else wrote since the last mocap write (no animation, or a paused one
//! that does not write) keeps the last animated rotation seen, at first its rest pose, so
//! blending never feeds back on its own output.
//!
//! ```
//! use bevy_mocap::layer::{JointMask, MocapLayer};
//! use mocap_core::skeleton::Joint;
//!
//! // Mocap drives the arms fully and the head half way; the rest stays animated.
//! let layer = MocapLayer::masked(1.0, JointMask::ARMS).with_joint(Joint::Head, 0.5);
//! assert_eq!(layer.bone_weight(Joint::LeftHand), 1.0);
//! assert_eq!(layer.bone_weight(Joint::Head), 0.5);
//! assert_eq!(layer.bone_weight(Joint::LeftUpperLeg), 0.0);
//! ```

use crate::actor::ActorPose;
use crate::rig::MocapRig;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::skeleton::Joint;

/// A set of canonical joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct JointMask(u32);

impl JointMask {
    /// No joint.
    pub const NONE: JointMask = JointMask(0);
    /// Every joint.
    pub const FULL_BODY: JointMask = JointMask((1 << Joint::COUNT) - 1);
    /// Both arms, shoulders to hands.
    pub const ARMS: JointMask = JointMask::of(&[
        Joint::LeftShoulder,
        Joint::LeftUpperArm,
        Joint::LeftLowerArm,
        Joint::LeftHand,
        Joint::RightShoulder,
        Joint::RightUpperArm,
        Joint::RightLowerArm,
        Joint::RightHand,
    ]);
    /// Neck and head.
    pub const HEAD: JointMask = JointMask::of(&[Joint::Neck, Joint::Head]);
    /// Both legs, thighs to toes.
    pub const LEGS: JointMask = JointMask::of(&[
        Joint::LeftUpperLeg,
        Joint::LeftLowerLeg,
        Joint::LeftFoot,
        Joint::LeftToes,
        Joint::RightUpperLeg,
        Joint::RightLowerLeg,
        Joint::RightFoot,
        Joint::RightToes,
    ]);
    /// The spine from its lowest joint up, with the arms and head (not the hips, so the
    /// animation keeps the pelvis and where the body is).
    pub const UPPER_BODY: JointMask =
        JointMask::of(&[Joint::Spine, Joint::Chest, Joint::UpperChest])
            .union(JointMask::ARMS)
            .union(JointMask::HEAD);

    /// The mask of these joints.
    pub const fn of(joints: &[Joint]) -> JointMask {
        let mut bits = 0;
        let mut i = 0;
        while i < joints.len() {
            bits |= 1 << joints[i] as u32;
            i += 1;
        }
        JointMask(bits)
    }

    /// Joints in either mask.
    pub const fn union(self, other: JointMask) -> JointMask {
        JointMask(self.0 | other.0)
    }

    /// Whether `joint` is in the mask.
    pub const fn contains(self, joint: Joint) -> bool {
        self.0 & (1 << joint as u32) != 0
    }
}

impl core::ops::BitOr for JointMask {
    type Output = JointMask;
    fn bitor(self, other: JointMask) -> JointMask {
        self.union(other)
    }
}

/// A weight per canonical joint, in `0..=1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointWeights([f32; Joint::COUNT]);

impl JointWeights {
    /// 1 for the mask's joints, 0 for the others.
    pub fn mask(mask: JointMask) -> Self {
        JointWeights(Joint::ALL.map(|j| if mask.contains(j) { 1.0 } else { 0.0 }))
    }

    /// The weight of `joint`.
    pub fn get(&self, joint: Joint) -> f32 {
        self.0[joint.index()]
    }

    /// Sets the weight of `joint` (clamped to `0..=1`; not a number counts as 0).
    pub fn set(&mut self, joint: Joint, weight: f32) {
        self.0[joint.index()] = clamp_weight(weight);
    }
}

impl Default for JointWeights {
    fn default() -> Self {
        JointWeights::mask(JointMask::FULL_BODY)
    }
}

fn clamp_weight(w: f32) -> f32 {
    if w.is_nan() { 0.0 } else { w.clamp(0.0, 1.0) }
}

/// Blends the actor's mocap over the other animation of its rig (see the
/// [module docs](self)). On the actor entity.
#[derive(Component, Clone, Debug, PartialEq)]
#[require(LayerBase)]
pub struct MocapLayer {
    /// The whole layer's weight, `0..=1` (fade mocap in and out with it).
    pub weight: f32,
    /// Each joint's weight (multiplied by `weight`).
    pub joints: JointWeights,
}

impl MocapLayer {
    /// Every joint at `weight`.
    pub fn full_body(weight: f32) -> Self {
        MocapLayer::masked(weight, JointMask::FULL_BODY)
    }

    /// The mask's joints at `weight`, the others left to the animation.
    pub fn masked(weight: f32, mask: JointMask) -> Self {
        MocapLayer {
            weight,
            joints: JointWeights::mask(mask),
        }
    }

    /// Sets one joint's weight.
    pub fn with_joint(mut self, joint: Joint, weight: f32) -> Self {
        self.joints.set(joint, weight);
        self
    }

    /// The weight applied to the bone playing `joint`.
    pub fn bone_weight(&self, joint: Joint) -> f32 {
        clamp_weight(self.weight) * self.joints.get(joint)
    }
}

/// Per bone of the actor's rig: the animated values the blend starts from and what the
/// blend wrote last. Required by [`MocapLayer`].
#[derive(Component, Clone, Debug, Default)]
pub struct LayerBase {
    bones: Vec<(Entity, BoneBase)>,
    root: Option<(Vec3, Option<Vec3>)>,
    /// Each bone's weight this frame (kept to reuse its allocation).
    weights: Vec<f32>,
}

#[derive(Clone, Copy, Debug)]
struct BoneBase {
    animated: Quat,
    written: Option<Quat>,
}

/// `PostUpdate`, [`crate::MocapSystems::WritePose`], before the rig writes: remembers
/// each layered bone's animated rotation (what it holds unless it is still what the blend
/// wrote).
pub(crate) fn capture_animated(
    mut actors: Query<(&MocapRig, &mut LayerBase), With<MocapLayer>>,
    transforms: Query<&Transform>,
) {
    for (rig, mut base) in &mut actors {
        if !rig.has_bones(base.bones.iter().map(|(e, _)| e)) {
            base.bones = rig
                .bones
                .iter()
                .map(|b| {
                    let animated = transforms
                        .get(b.entity)
                        .map_or(b.rest_local, |t| t.rotation);
                    (
                        b.entity,
                        BoneBase {
                            animated,
                            written: None,
                        },
                    )
                })
                .collect();
            base.root = None;
        }
        for (entity, bone) in &mut base.bones {
            let Ok(t) = transforms.get(*entity) else {
                continue;
            };
            if bone.written != Some(t.rotation) {
                bone.animated = t.rotation;
            }
        }
        if let Some(root) = rig
            .bones
            .first()
            .and_then(|b| transforms.get(b.entity).ok())
        {
            match &mut base.root {
                Some((animated, written)) => {
                    if *written != Some(root.translation) {
                        *animated = root.translation;
                    }
                }
                None => base.root = Some((root.translation, None)),
            }
        }
    }
}

/// `PostUpdate`, [`crate::MocapSystems::WritePose`], after the rig writes: blends each
/// bone of a solved, layered actor from its animated rotation toward the mocap rotation
/// just written.
pub(crate) fn blend_layers(
    mut actors: Query<(&MocapLayer, &MocapRig, &ActorPose, &mut LayerBase)>,
    mut transforms: Query<&mut Transform>,
) {
    for (layer, rig, pose, mut base) in &mut actors {
        if pose.solved.is_none() || base.bones.len() != rig.bones.len() {
            continue;
        }
        let base = &mut *base;
        let weights = &mut base.weights;
        weights.clear();
        for b in &rig.bones {
            let w = match (b.plays, b.parent) {
                (Some((joint, _)), _) => layer.bone_weight(joint),
                (None, Some(p)) => weights[p],
                (None, None) => 0.0,
            };
            weights.push(w);
        }
        for (i, (entity, bone)) in base.bones.iter_mut().enumerate() {
            let Ok(mut t) = transforms.get_mut(*entity) else {
                continue;
            };
            let w = weights[i];
            let blended = if w >= 1.0 {
                t.rotation
            } else if w <= 0.0 {
                bone.animated
            } else {
                bone.animated.slerp(t.rotation, w).normalize()
            };
            t.rotation = blended;
            bone.written = Some(blended);
        }
        let hips = weights.first().copied().unwrap_or(0.0);
        if let (Some((animated, written)), Some(root)) = (&mut base.root, rig.bones.first())
            && let Ok(mut t) = transforms.get_mut(root.entity)
        {
            let blended = animated.lerp(t.translation, hips);
            t.translation = blended;
            *written = Some(blended);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_and_weights() {
        assert!(JointMask::UPPER_BODY.contains(Joint::Head));
        assert!(JointMask::UPPER_BODY.contains(Joint::RightHand));
        assert!(!JointMask::UPPER_BODY.contains(Joint::Hips));
        assert!(!JointMask::UPPER_BODY.contains(Joint::LeftFoot));
        assert_eq!(
            JointMask::ARMS
                | JointMask::HEAD
                | JointMask::LEGS
                | JointMask::of(&[Joint::Hips, Joint::Spine, Joint::Chest, Joint::UpperChest]),
            JointMask::FULL_BODY
        );
        let layer = MocapLayer::full_body(0.25).with_joint(Joint::Head, f32::NAN);
        assert_eq!(layer.bone_weight(Joint::Hips), 0.25);
        assert_eq!(layer.bone_weight(Joint::Head), 0.0);
        let layer = MocapLayer::masked(7.0, JointMask::LEGS);
        assert_eq!(layer.bone_weight(Joint::LeftToes), 1.0);
    }
}
