//! [`Skeleton`]: which joints a body has, how they hang together and where they sit at
//! rest.
//!
//! Rest pose: every bone's rotation is identity, so a bone's own axes are the world's
//! (+Y up, +Z the character's front, +X its left) and each joint's `offset` from its
//! parent is expressed in those axes. Lengths are metres for [`Skeleton::humanoid`].

use glam::Vec3;

use super::joint::Joint;
use super::pose::{Pose, WorldPose};
use super::proportions;

/// One bone of a [`Skeleton`] in the rest pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bone {
    /// Which joint the bone starts at.
    pub joint: Joint,
    /// Position of the joint relative to its parent joint, in the parent's frame (for
    /// `Hips`: its rest position in the world).
    pub offset: Vec3,
    /// Where the bone ends, relative to the joint, when the joint has no child in the
    /// skeleton (head top, fingertips, toe tips); zero otherwise.
    pub tip: Vec3,
}

/// What [`Skeleton::from_spec`] builds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HumanoidSpec {
    /// Stature in metres (top of the head above the soles).
    pub height: f32,
    /// Whether the spine has the optional `UpperChest` joint.
    pub upper_chest: bool,
}

impl Default for HumanoidSpec {
    /// 1.75 m, with `UpperChest`.
    fn default() -> Self {
        HumanoidSpec {
            height: 1.75,
            upper_chest: true,
        }
    }
}

/// Why a skeleton could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkeletonError {
    /// The height is not a positive finite number of metres.
    #[error("body height must be a positive number of metres, got {0}")]
    BadHeight(f32),
    /// There is no `Hips` joint, the root every skeleton needs.
    #[error("a skeleton needs a Hips joint")]
    MissingHips,
    /// A joint was given twice.
    #[error("joint {0} given twice")]
    DuplicateJoint(Joint),
    /// An offset or tip is NaN or infinite.
    #[error("joint {0} has a non-finite offset or tip")]
    NonFinite(Joint),
}

/// A humanoid hierarchy with rest offsets: a subset of [`Joint::ALL`] that contains `Hips`;
/// a joint whose canonical parent is missing hangs from the nearest present ancestor
/// (e.g. `Neck` from `Chest` without `UpperChest`).
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    bones: Vec<Bone>,
    parents: Vec<Option<usize>>,
    slots: [Option<usize>; Joint::COUNT],
}

impl Skeleton {
    /// The canonical humanoid of the given stature (metres), with `UpperChest`, in its
    /// T-pose rest (see [`super::proportions`]).
    pub fn humanoid(height: f32) -> Result<Skeleton, SkeletonError> {
        Self::from_spec(&HumanoidSpec {
            height,
            upper_chest: true,
        })
    }

    /// The canonical humanoid described by `spec`.
    pub fn from_spec(spec: &HumanoidSpec) -> Result<Skeleton, SkeletonError> {
        let h = spec.height;
        if !(h.is_finite() && h > 0.0) {
            return Err(SkeletonError::BadHeight(h));
        }
        let present = |j: Joint| spec.upper_chest || j != Joint::UpperChest;
        let bones = Joint::ALL.iter().copied().filter(|&j| present(j)).map(|j| {
            let parent_pos = nearest_present_ancestor(j, present)
                .map(proportions::rest_position)
                .unwrap_or(Vec3::ZERO);
            Bone {
                joint: j,
                offset: (proportions::rest_position(j) - parent_pos) * h,
                tip: proportions::leaf_tip(j) * h,
            }
        });
        Self::new(bones)
    }

    /// A skeleton from explicit bones (any order, `Hips` required). Offsets are relative
    /// to the nearest ancestor present in `bones`.
    pub fn new(bones: impl IntoIterator<Item = Bone>) -> Result<Skeleton, SkeletonError> {
        let mut given: [Option<Bone>; Joint::COUNT] = [None; Joint::COUNT];
        for bone in bones {
            if !(bone.offset.is_finite() && bone.tip.is_finite()) {
                return Err(SkeletonError::NonFinite(bone.joint));
            }
            let slot = &mut given[bone.joint.index()];
            if slot.is_some() {
                return Err(SkeletonError::DuplicateJoint(bone.joint));
            }
            *slot = Some(bone);
        }
        if given[Joint::Hips.index()].is_none() {
            return Err(SkeletonError::MissingHips);
        }
        let mut skeleton = Skeleton {
            bones: Vec::new(),
            parents: Vec::new(),
            slots: [None; Joint::COUNT],
        };
        // Joint::ALL lists parents first, so every ancestor already has its slot.
        for bone in given.into_iter().flatten() {
            let parent = nearest_present_ancestor(bone.joint, |j| given[j.index()].is_some())
                .and_then(|p| skeleton.slots[p.index()]);
            skeleton.slots[bone.joint.index()] = Some(skeleton.bones.len());
            skeleton.bones.push(bone);
            skeleton.parents.push(parent);
        }
        Ok(skeleton)
    }

    /// The bones, parents before children; `bones()[0]` is `Hips`.
    pub fn bones(&self) -> &[Bone] {
        &self.bones
    }

    /// Index of a joint's bone in [`Skeleton::bones`], if the skeleton has it.
    pub fn index_of(&self, joint: Joint) -> Option<usize> {
        self.slots[joint.index()]
    }

    /// Whether the skeleton has this joint.
    pub fn contains(&self, joint: Joint) -> bool {
        self.index_of(joint).is_some()
    }

    /// The bone of a joint.
    pub fn bone(&self, joint: Joint) -> Option<&Bone> {
        self.index_of(joint).map(|i| &self.bones[i])
    }

    /// The joint's parent in *this* skeleton (skipping absent joints); `None` for `Hips`
    /// and for joints the skeleton does not have.
    pub fn parent(&self, joint: Joint) -> Option<Joint> {
        let i = self.index_of(joint)?;
        self.parents[i].map(|p| self.bones[p].joint)
    }

    /// Index of the parent bone of bone `index`.
    pub fn parent_index(&self, index: usize) -> Option<usize> {
        self.parents.get(index).copied().flatten()
    }

    /// Rest position of a joint in the world (T-pose, feet on `y = 0` for the humanoid).
    pub fn rest_position(&self, joint: Joint) -> Option<Vec3> {
        let mut i = self.index_of(joint)?;
        let mut p = self.bones[i].offset;
        while let Some(parent) = self.parents[i] {
            p += self.bones[parent].offset;
            i = parent;
        }
        Some(p)
    }

    /// The bone as a vector from its joint to its far end, in the bone's own frame: the
    /// offset of its child along the limb (the nearest present one on the
    /// [`Joint::primary_child`] chain) or, for a leaf, its tip. A sensor strapped half-way
    /// along the segment sits at `0.5 * segment(joint)`.
    pub fn segment(&self, joint: Joint) -> Option<Vec3> {
        let bone = self.bone(joint)?;
        let mut child = joint.primary_child();
        while let Some(c) = child {
            match self.bone(c) {
                // Offsets are relative to the nearest present ancestor, so an absent
                // joint in between needs no correction.
                Some(b) => return Some(b.offset),
                None => child = c.primary_child(),
            }
        }
        Some(bone.tip)
    }

    /// Stature: vertical extent of the rest pose, joints and tips included.
    pub fn height(&self) -> f32 {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for b in &self.bones {
            if let Some(p) = self.rest_position(b.joint) {
                for q in [p, p + b.tip] {
                    lo = lo.min(q.y);
                    hi = hi.max(q.y);
                }
            }
        }
        hi - lo
    }

    /// The rest pose: identity rotations, `Hips` at its rest position.
    pub fn rest_pose(&self) -> Pose {
        Pose::identity(self.bones[0].offset)
    }

    /// Forward kinematics: world rotation (`bone_to_world`) and world position of every
    /// joint for a pose. Rotations of joints the skeleton lacks are ignored.
    pub fn forward_kinematics(&self, pose: &Pose) -> WorldPose {
        let mut world = WorldPose::empty();
        for (i, bone) in self.bones.iter().enumerate() {
            let local = pose.rotation(bone.joint);
            let (position, rotation) = match self.parents[i] {
                None => (pose.root_position, local),
                Some(p) => {
                    let pj = self.bones[p].joint;
                    let (pp, pr) = (world.positions[pj.index()], world.rotations[pj.index()]);
                    (pp + pr * bone.offset, (pr * local).normalize())
                }
            };
            world.set(bone.joint, position, rotation);
        }
        world
    }
}

/// The nearest ancestor of `joint` (in the full hierarchy) for which `present` holds.
fn nearest_present_ancestor(joint: Joint, present: impl Fn(Joint) -> bool) -> Option<Joint> {
    let mut p = joint.parent();
    while let Some(j) = p {
        if present(j) {
            return Some(j);
        }
        p = j.parent();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn human() -> Skeleton {
        Skeleton::humanoid(1.75).unwrap()
    }

    #[test]
    fn rest_pose_is_a_t_pose_facing_plus_z() {
        let s = human();
        let p = |j| s.rest_position(j).unwrap();
        // Arms straight along ±X at one height: the character's left is +X.
        for j in [Joint::LeftUpperArm, Joint::LeftLowerArm, Joint::LeftHand] {
            assert!((p(j).y - p(Joint::LeftUpperArm).y).abs() < 1e-6);
            assert!(p(j).x > 0.0 && p(j.mirror()).x < 0.0);
            assert!((p(j).x + p(j.mirror()).x).abs() < 1e-6);
        }
        assert!(p(Joint::LeftHand).x > p(Joint::LeftLowerArm).x);
        // Toes point forward (+Z), and left × up = forward.
        assert!(p(Joint::LeftToes).z > p(Joint::LeftFoot).z + 0.1);
        let left = (p(Joint::LeftUpperLeg) - p(Joint::RightUpperLeg)).normalize();
        let up = (p(Joint::Head) - p(Joint::Hips)).normalize();
        assert!(left.cross(up).abs_diff_eq(Vec3::Z, 1e-6));
        // Stature and ground.
        assert!((s.height() - 1.75).abs() < 1e-5);
        assert!(p(Joint::LeftToes).y.abs() < 1e-6);
    }

    #[test]
    fn upper_chest_is_optional() {
        let spec = HumanoidSpec {
            height: 1.6,
            upper_chest: false,
        };
        let s = Skeleton::from_spec(&spec).unwrap();
        assert!(!s.contains(Joint::UpperChest));
        assert_eq!(s.bones().len(), Joint::COUNT - 1);
        assert_eq!(s.parent(Joint::Neck), Some(Joint::Chest));
        assert_eq!(s.parent(Joint::LeftShoulder), Some(Joint::Chest));
        let full = Skeleton::humanoid(1.6).unwrap();
        for j in Joint::ALL.into_iter().filter(|&j| j != Joint::UpperChest) {
            let (a, b) = (s.rest_position(j).unwrap(), full.rest_position(j).unwrap());
            assert!(a.abs_diff_eq(b, 1e-6), "{j}: {a} vs {b}");
        }
        assert!(s.segment(Joint::Chest).unwrap().abs_diff_eq(
            full.rest_position(Joint::Neck).unwrap() - full.rest_position(Joint::Chest).unwrap(),
            1e-6
        ));
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            Skeleton::humanoid(f32::NAN).unwrap_err().to_string(),
            "body height must be a positive number of metres, got NaN"
        );
        assert!(Skeleton::humanoid(0.0).is_err());
        let bone = |joint| Bone {
            joint,
            offset: Vec3::ZERO,
            tip: Vec3::ZERO,
        };
        assert_eq!(
            Skeleton::new([bone(Joint::Spine)]),
            Err(SkeletonError::MissingHips)
        );
        assert_eq!(
            Skeleton::new([bone(Joint::Hips), bone(Joint::Hips)]),
            Err(SkeletonError::DuplicateJoint(Joint::Hips))
        );
    }

    #[test]
    fn forward_kinematics_bends_an_elbow() {
        let s = human();
        let mut pose = s.rest_pose();
        // Elbow flexion of the left arm: forearm turns from +X towards +Z (in front).
        pose.set_rotation(
            Joint::LeftLowerArm,
            Quat::from_rotation_y(-90f32.to_radians()),
        );
        let w = s.forward_kinematics(&pose);
        let elbow = w.position(Joint::LeftLowerArm).unwrap();
        let wrist = w.position(Joint::LeftHand).unwrap();
        let forearm = s.segment(Joint::LeftLowerArm).unwrap().length();
        assert!((wrist - elbow).abs_diff_eq(Vec3::Z * forearm, 1e-5));
        // Rest pose: positions equal rest positions, rotations identity.
        let rest = s.forward_kinematics(&s.rest_pose());
        for b in s.bones() {
            let p = rest.position(b.joint).unwrap();
            assert!(p.abs_diff_eq(s.rest_position(b.joint).unwrap(), 1e-5));
            assert_eq!(rest.rotation(b.joint), Some(Quat::IDENTITY));
        }
    }
}
