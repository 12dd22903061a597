//! The named joints of the canonical humanoid and their hierarchy.
//!
//! Names follow Unity's `HumanBodyBones` / the VRM humanoid (`LeftUpperArm` is the bone
//! from the shoulder joint to the elbow). A joint *is* the bone that starts at it: its
//! rotation turns everything below it.

use core::fmt;
use core::str::FromStr;

/// Which side of the body a joint is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The character's own left (+X in the rest pose).
    Left,
    /// The character's own right (−X in the rest pose).
    Right,
    /// On the midline (spine, neck, head).
    Center,
}

/// A joint (and the bone starting at it) of the canonical humanoid.
///
/// The declaration order lists every parent before its children, so iterating
/// [`Joint::ALL`] visits a valid forward-kinematics order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Joint {
    /// Pelvis; the root of the hierarchy.
    Hips,
    /// Lower (lumbar) spine.
    Spine,
    /// Lower thorax.
    Chest,
    /// Upper thorax (optional in a [`Skeleton`](super::Skeleton)).
    UpperChest,
    /// Neck, from its base at shoulder height.
    Neck,
    /// Head, from the top of the neck.
    Head,
    /// Left clavicle.
    LeftShoulder,
    /// Left upper arm (shoulder joint to elbow).
    LeftUpperArm,
    /// Left forearm (elbow to wrist).
    LeftLowerArm,
    /// Left hand (wrist to fingertips).
    LeftHand,
    /// Right clavicle.
    RightShoulder,
    /// Right upper arm.
    RightUpperArm,
    /// Right forearm.
    RightLowerArm,
    /// Right hand.
    RightHand,
    /// Left thigh (hip joint to knee).
    LeftUpperLeg,
    /// Left shank (knee to ankle).
    LeftLowerLeg,
    /// Left foot (ankle to the ball of the foot).
    LeftFoot,
    /// Left toes (ball of the foot to the tip).
    LeftToes,
    /// Right thigh.
    RightUpperLeg,
    /// Right shank.
    RightLowerLeg,
    /// Right foot.
    RightFoot,
    /// Right toes.
    RightToes,
}

use Joint::*;

impl Joint {
    /// Number of joints.
    pub const COUNT: usize = 22;

    /// Every joint, parents before children.
    pub const ALL: [Joint; Joint::COUNT] = [
        Hips,
        Spine,
        Chest,
        UpperChest,
        Neck,
        Head,
        LeftShoulder,
        LeftUpperArm,
        LeftLowerArm,
        LeftHand,
        RightShoulder,
        RightUpperArm,
        RightLowerArm,
        RightHand,
        LeftUpperLeg,
        LeftLowerLeg,
        LeftFoot,
        LeftToes,
        RightUpperLeg,
        RightLowerLeg,
        RightFoot,
        RightToes,
    ];

    /// Position in [`Joint::ALL`], usable as an array index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The joint at an index of [`Joint::ALL`].
    pub fn from_index(index: usize) -> Option<Joint> {
        Self::ALL.get(index).copied()
    }

    /// Parent in the full hierarchy (with `UpperChest`); `None` for `Hips`.
    pub fn parent(self) -> Option<Joint> {
        Some(match self {
            Hips => return None,
            Spine | LeftUpperLeg | RightUpperLeg => Hips,
            Chest => Spine,
            UpperChest => Chest,
            Neck | LeftShoulder | RightShoulder => UpperChest,
            Head => Neck,
            LeftUpperArm => LeftShoulder,
            LeftLowerArm => LeftUpperArm,
            LeftHand => LeftLowerArm,
            RightUpperArm => RightShoulder,
            RightLowerArm => RightUpperArm,
            RightHand => RightLowerArm,
            LeftLowerLeg => LeftUpperLeg,
            LeftFoot => LeftLowerLeg,
            LeftToes => LeftFoot,
            RightLowerLeg => RightUpperLeg,
            RightFoot => RightLowerLeg,
            RightToes => RightFoot,
        })
    }

    /// The child the bone points at (its far end), in the full hierarchy; `None` for the
    /// leaves `Head`, `LeftHand`, `RightHand`, `LeftToes`, `RightToes`.
    pub fn primary_child(self) -> Option<Joint> {
        Some(match self {
            Hips => Spine,
            Spine => Chest,
            Chest => UpperChest,
            UpperChest => Neck,
            Neck => Head,
            LeftShoulder => LeftUpperArm,
            LeftUpperArm => LeftLowerArm,
            LeftLowerArm => LeftHand,
            RightShoulder => RightUpperArm,
            RightUpperArm => RightLowerArm,
            RightLowerArm => RightHand,
            LeftUpperLeg => LeftLowerLeg,
            LeftLowerLeg => LeftFoot,
            LeftFoot => LeftToes,
            RightUpperLeg => RightLowerLeg,
            RightLowerLeg => RightFoot,
            RightFoot => RightToes,
            Head | LeftHand | RightHand | LeftToes | RightToes => return None,
        })
    }

    /// Which side of the body the joint is on.
    pub fn side(self) -> Side {
        match self.index() {
            0..=5 => Side::Center,
            6..=9 | 14..=17 => Side::Left,
            _ => Side::Right,
        }
    }

    /// The same joint on the other side (midline joints map to themselves).
    pub fn mirror(self) -> Joint {
        let i = self.index();
        let j = match i {
            6..=9 | 14..=17 => i + 4,
            10..=13 | 18..=21 => i - 4,
            _ => i,
        };
        Self::ALL[j]
    }

    /// Unity `HumanBodyBones` style name, e.g. `"LeftUpperArm"`; used as the joint name
    /// in BVH files written from the canonical skeleton.
    pub fn name(self) -> &'static str {
        match self {
            Hips => "Hips",
            Spine => "Spine",
            Chest => "Chest",
            UpperChest => "UpperChest",
            Neck => "Neck",
            Head => "Head",
            LeftShoulder => "LeftShoulder",
            LeftUpperArm => "LeftUpperArm",
            LeftLowerArm => "LeftLowerArm",
            LeftHand => "LeftHand",
            RightShoulder => "RightShoulder",
            RightUpperArm => "RightUpperArm",
            RightLowerArm => "RightLowerArm",
            RightHand => "RightHand",
            LeftUpperLeg => "LeftUpperLeg",
            LeftLowerLeg => "LeftLowerLeg",
            LeftFoot => "LeftFoot",
            LeftToes => "LeftToes",
            RightUpperLeg => "RightUpperLeg",
            RightLowerLeg => "RightLowerLeg",
            RightFoot => "RightFoot",
            RightToes => "RightToes",
        }
    }

    /// VRM humanoid bone name (lower camel case), e.g. `"leftUpperArm"`.
    pub fn vrm_name(self) -> String {
        let name = self.name();
        let mut out = String::with_capacity(name.len());
        let mut chars = name.chars();
        if let Some(first) = chars.next() {
            out.push(first.to_ascii_lowercase());
        }
        out.extend(chars);
        out
    }

    /// The joint with this name, ignoring ASCII case (so both `LeftUpperArm` and the VRM
    /// `leftUpperArm` are found).
    pub fn from_name(name: &str) -> Option<Joint> {
        Self::ALL
            .iter()
            .copied()
            .find(|j| j.name().eq_ignore_ascii_case(name))
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`Joint::from_str`]: the name is not a canonical joint name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a humanoid joint name (expected e.g. Hips, LeftUpperArm, rightFoot)")]
pub struct UnknownJoint(pub String);

impl FromStr for Joint {
    type Err = UnknownJoint;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Joint::from_name(s).ok_or_else(|| UnknownJoint(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_is_in_index_order_with_parents_first() {
        for (i, j) in Joint::ALL.iter().enumerate() {
            assert_eq!(j.index(), i);
            assert_eq!(Joint::from_index(i), Some(*j));
            if let Some(p) = j.parent() {
                assert!(p.index() < i, "{j} listed before its parent {p}");
            }
            if let Some(c) = j.primary_child() {
                assert_eq!(c.parent(), Some(*j));
            }
        }
        assert_eq!(Joint::from_index(Joint::COUNT), None);
    }

    #[test]
    fn mirror_swaps_sides_and_names() {
        for j in Joint::ALL {
            let m = j.mirror();
            assert_eq!(m.mirror(), j);
            match j.side() {
                Side::Center => assert_eq!(m, j),
                Side::Left => {
                    assert_eq!(m.side(), Side::Right);
                    assert_eq!(m.name().replacen("Right", "Left", 1), j.name());
                }
                Side::Right => assert_eq!(m.side(), Side::Left),
            }
        }
    }

    #[test]
    fn names_parse_in_both_cases() {
        assert_eq!(Joint::LeftUpperArm.vrm_name(), "leftUpperArm");
        assert_eq!("leftUpperArm".parse::<Joint>(), Ok(Joint::LeftUpperArm));
        assert_eq!("HIPS".parse::<Joint>(), Ok(Joint::Hips));
        assert!("LeftArm".parse::<Joint>().is_err());
        for j in Joint::ALL {
            assert_eq!(Joint::from_name(&j.vrm_name()), Some(j));
        }
    }
}
