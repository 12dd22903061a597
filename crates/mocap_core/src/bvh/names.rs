//! Joint-name presets: which BVH joint plays which canonical [`Joint`].
//!
//! Names compare ignoring ASCII case and any namespace prefix up to the last `:` (so
//! `mixamorig:LeftArm`, `mixamorig1:LeftArm` and `LeftArm` are the same). A canonical
//! joint takes the BVH joint whose rotation turns that segment; source joints without a
//! canonical role (CMU's `LHipJoint`, `lhand`, fingers, …) still move their children
//! through forward kinematics, so nothing is lost by leaving them unmapped.
//!
//! | canonical | [`CmuSegments`](NamePreset::CmuSegments) | [`CmuJoints`](NamePreset::CmuJoints) | [`Mixamo`](NamePreset::Mixamo) | [`Vrm`](NamePreset::Vrm) |
//! |---|---|---|---|---|
//! | Hips | Hips | Hips | Hips | hips |
//! | Spine | LowerBack | lowerback | Spine | spine |
//! | Chest | Spine | Chest | Spine1 | chest |
//! | UpperChest | Spine1 | Chest2 | Spine2 | upperChest |
//! | Neck | Neck | lowerneck | Neck | neck |
//! | Head | Head | Head | Head | head |
//! | LeftShoulder | LeftShoulder | LeftCollar | LeftShoulder | leftShoulder |
//! | LeftUpperArm | LeftArm | LeftShoulder | LeftArm | leftUpperArm |
//! | LeftLowerArm | LeftForeArm | LeftElbow | LeftForeArm | leftLowerArm |
//! | LeftHand | LeftHand | LeftWrist | LeftHand | leftHand |
//! | LeftUpperLeg | LeftUpLeg | LeftHip | LeftUpLeg | leftUpperLeg |
//! | LeftLowerLeg | LeftLeg | LeftKnee | LeftLeg | leftLowerLeg |
//! | LeftFoot | LeftFoot | LeftAnkle | LeftFoot | leftFoot |
//! | LeftToes | LeftToeBase | LeftToe | LeftToeBase | leftToes |
//!
//! Right joints likewise. [`Vrm`](NamePreset::Vrm) also matches Unity `HumanBodyBones`
//! names and the files we write from the canonical skeleton (`LeftUpperArm`). Three more
//! presets name rig hierarchies (glTF characters) more than BVH files:
//! [`Blender`](NamePreset::Blender) (the human metarig: `spine` … `spine.006`,
//! `upper_arm.L`, `forearm.L`, `thigh.L`, `shin.L`, `foot.L`, `toe.L`, with or without
//! Rigify's `DEF-`), [`Unreal`](NamePreset::Unreal) (`pelvis`, `spine_01`, `neck_01`,
//! `clavicle_l`, `upperarm_l`, `lowerarm_l`, `thigh_l`, `calf_l`, `ball_l`) and
//! [`RiggedFigure`](NamePreset::RiggedFigure) (Cesium's sample, `torso_joint_1`,
//! `arm_joint_L_1`, …). A side suffix matches whether it is written `.L`, `_L` or `_l`.

use core::fmt;
use core::str::FromStr;

use super::model::Bvh;
use crate::skeleton::Joint;

/// A family of joint names (of BVH files and of glTF or other rig hierarchies).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NamePreset {
    /// CMU conversion naming limb segments: `LowerBack`, `Spine`, `Spine1`, `LeftArm`,
    /// `LeftForeArm`, `LeftUpLeg`, `LeftLeg`, `LeftToeBase` (the MotionBuilder-friendly
    /// release).
    CmuSegments,
    /// CMU conversion naming joints: `lowerback`, `Chest`, `Chest2`, `lowerneck`,
    /// `LeftCollar`, `LeftShoulder`, `LeftElbow`, `LeftWrist`, `LHipJoint`, `LeftHip`,
    /// `LeftKnee`, `LeftAnkle`, `LeftToe` (as in `cmu_131_01.bvh`).
    CmuJoints,
    /// Mixamo: `mixamorig:Hips`, `Spine`, `Spine1`, `Spine2`, `LeftArm`, … (any
    /// `prefix:` namespace).
    Mixamo,
    /// VRM humanoid bone names (`hips`, `leftUpperArm`), Unity `HumanBodyBones`, and our
    /// own output (the canonical names, `LeftUpperArm`).
    Vrm,
    /// Blender's human metarig (and Rigify's `DEF-` deform bones): `spine` (the pelvis),
    /// `spine.001` … `spine.006` (head), `upper_arm.L`, `forearm.L`, `thigh.L`, `shin.L`.
    /// Sides may be written `.L`/`.R` or `_L`/`_R` (any case).
    Blender,
    /// The game-engine style with `_l`/`_r` sides (Unreal's mannequin and many Blender
    /// exports): `pelvis`, `spine_01`, `neck_01`, `clavicle_l`, `upperarm_l`, `calf_l`.
    Unreal,
    /// Cesium's RiggedFigure sample (`torso_joint_1`, `arm_joint_L_1`, `leg_joint_R_5`);
    /// it has no upper chest and no shoulder joints.
    RiggedFigure,
}

impl NamePreset {
    /// Every preset, in detection tie-break order.
    pub const ALL: [NamePreset; 7] = [
        NamePreset::CmuJoints,
        NamePreset::CmuSegments,
        NamePreset::Mixamo,
        NamePreset::Vrm,
        NamePreset::Blender,
        NamePreset::Unreal,
        NamePreset::RiggedFigure,
    ];

    /// Name used on the command line: `cmu-segments`, `cmu-joints`, `mixamo`, `vrm`,
    /// `blender`, `unreal`, `rigged-figure`.
    pub fn name(self) -> &'static str {
        match self {
            NamePreset::CmuSegments => "cmu-segments",
            NamePreset::CmuJoints => "cmu-joints",
            NamePreset::Mixamo => "mixamo",
            NamePreset::Vrm => "vrm",
            NamePreset::Blender => "blender",
            NamePreset::Unreal => "unreal",
            NamePreset::RiggedFigure => "rigged-figure",
        }
    }

    /// The joint name this preset gives a canonical joint, if it has one (compared as
    /// described in the module docs).
    pub fn source_name(self, joint: Joint) -> Option<&'static str> {
        use Joint::*;
        use NamePreset::*;
        Some(match (self, joint) {
            (Vrm, j) => j.name(),
            (Blender, j) => return blender_name(j),
            (Unreal, j) => return unreal_name(j),
            (RiggedFigure, j) => return rigged_figure_name(j),
            (_, Hips) => "Hips",
            (_, Head) => "Head",
            (CmuSegments, Spine) => "LowerBack",
            (CmuSegments, Chest) => "Spine",
            (CmuSegments, UpperChest) => "Spine1",
            (CmuSegments | Mixamo, Neck) => "Neck",
            (CmuJoints, Spine) => "lowerback",
            (CmuJoints, Chest) => "Chest",
            (CmuJoints, UpperChest) => "Chest2",
            (CmuJoints, Neck) => "lowerneck",
            (Mixamo, Spine) => "Spine",
            (Mixamo, Chest) => "Spine1",
            (Mixamo, UpperChest) => "Spine2",
            (CmuJoints, LeftShoulder) => "LeftCollar",
            (CmuJoints, RightShoulder) => "RightCollar",
            (CmuJoints, LeftUpperArm) => "LeftShoulder",
            (CmuJoints, RightUpperArm) => "RightShoulder",
            (CmuJoints, LeftLowerArm) => "LeftElbow",
            (CmuJoints, RightLowerArm) => "RightElbow",
            (CmuJoints, LeftHand) => "LeftWrist",
            (CmuJoints, RightHand) => "RightWrist",
            (CmuJoints, LeftUpperLeg) => "LeftHip",
            (CmuJoints, RightUpperLeg) => "RightHip",
            (CmuJoints, LeftLowerLeg) => "LeftKnee",
            (CmuJoints, RightLowerLeg) => "RightKnee",
            (CmuJoints, LeftFoot) => "LeftAnkle",
            (CmuJoints, RightFoot) => "RightAnkle",
            (CmuJoints, LeftToes) => "LeftToe",
            (CmuJoints, RightToes) => "RightToe",
            // CMU segment names and Mixamo agree on the limbs.
            (_, LeftShoulder) => "LeftShoulder",
            (_, RightShoulder) => "RightShoulder",
            (_, LeftUpperArm) => "LeftArm",
            (_, RightUpperArm) => "RightArm",
            (_, LeftLowerArm) => "LeftForeArm",
            (_, RightLowerArm) => "RightForeArm",
            (_, LeftHand) => "LeftHand",
            (_, RightHand) => "RightHand",
            (_, LeftUpperLeg) => "LeftUpLeg",
            (_, RightUpperLeg) => "RightUpLeg",
            (_, LeftLowerLeg) => "LeftLeg",
            (_, RightLowerLeg) => "RightLeg",
            (_, LeftFoot) => "LeftFoot",
            (_, RightFoot) => "RightFoot",
            (_, LeftToes) => "LeftToeBase",
            (_, RightToes) => "RightToeBase",
        })
    }

    /// Whether the joint name `name` plays `joint` in this preset.
    pub fn matches(self, joint: Joint, name: &str) -> bool {
        let Some(want) = self.source_name(joint) else {
            return false;
        };
        if self == NamePreset::Blender {
            let bare = strip_namespace(name);
            let bare = bare
                .strip_prefix("DEF-")
                .or_else(|| bare.strip_prefix("def-"))
                .unwrap_or(bare);
            return names_match(bare, want);
        }
        names_match(name, want)
    }

    /// Maps joint names (a clip's or a rig's, in order) onto the canonical skeleton: each
    /// canonical joint takes the first name that plays it.
    pub fn map_names<'a>(self, names: impl IntoIterator<Item = &'a str> + Clone) -> JointMap {
        let mut map = JointMap::default();
        for joint in Joint::ALL {
            map.sources[joint.index()] = names
                .clone()
                .into_iter()
                .position(|n| self.matches(joint, n));
        }
        map
    }

    /// Maps the clip's joints onto the canonical skeleton with this preset.
    pub fn map(self, bvh: &Bvh) -> JointMap {
        self.map_names(bvh.joints().iter().map(|j| j.name.as_str()))
    }

    /// The preset that maps the most of the names (at least `Hips` and eight others);
    /// ties go to the earlier preset in [`NamePreset::ALL`], except that `mixamorig`
    /// prefixes decide for Mixamo.
    pub fn detect_names<'a>(
        names: impl IntoIterator<Item = &'a str> + Clone,
    ) -> Option<NamePreset> {
        let mixamo_prefix = names
            .clone()
            .into_iter()
            .any(|n| n.to_ascii_lowercase().starts_with("mixamorig"));
        let mut best: Option<(usize, NamePreset)> = None;
        for preset in Self::ALL {
            let map = preset.map_names(names.clone());
            if map.get(Joint::Hips).is_none() {
                continue;
            }
            let score =
                2 * map.mapped_count() + usize::from(mixamo_prefix && preset == NamePreset::Mixamo);
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, preset));
            }
        }
        best.filter(|(score, _)| *score >= 2 * 9).map(|(_, p)| p)
    }

    /// [`NamePreset::detect_names`] for a clip's joints.
    pub fn detect(bvh: &Bvh) -> Option<NamePreset> {
        Self::detect_names(bvh.joints().iter().map(|j| j.name.as_str()))
    }
}

fn blender_name(joint: Joint) -> Option<&'static str> {
    use Joint::*;
    Some(match joint {
        Hips => "spine",
        Spine => "spine.001",
        Chest => "spine.002",
        UpperChest => "spine.003",
        Neck => "spine.004",
        Head => "spine.006",
        LeftShoulder => "shoulder.L",
        LeftUpperArm => "upper_arm.L",
        LeftLowerArm => "forearm.L",
        LeftHand => "hand.L",
        RightShoulder => "shoulder.R",
        RightUpperArm => "upper_arm.R",
        RightLowerArm => "forearm.R",
        RightHand => "hand.R",
        LeftUpperLeg => "thigh.L",
        LeftLowerLeg => "shin.L",
        LeftFoot => "foot.L",
        LeftToes => "toe.L",
        RightUpperLeg => "thigh.R",
        RightLowerLeg => "shin.R",
        RightFoot => "foot.R",
        RightToes => "toe.R",
    })
}

fn unreal_name(joint: Joint) -> Option<&'static str> {
    use Joint::*;
    Some(match joint {
        Hips => "pelvis",
        Spine => "spine_01",
        Chest => "spine_02",
        UpperChest => "spine_03",
        Neck => "neck_01",
        Head => "head",
        LeftShoulder => "clavicle_l",
        LeftUpperArm => "upperarm_l",
        LeftLowerArm => "lowerarm_l",
        LeftHand => "hand_l",
        RightShoulder => "clavicle_r",
        RightUpperArm => "upperarm_r",
        RightLowerArm => "lowerarm_r",
        RightHand => "hand_r",
        LeftUpperLeg => "thigh_l",
        LeftLowerLeg => "calf_l",
        LeftFoot => "foot_l",
        LeftToes => "ball_l",
        RightUpperLeg => "thigh_r",
        RightLowerLeg => "calf_r",
        RightFoot => "foot_r",
        RightToes => "ball_r",
    })
}

fn rigged_figure_name(joint: Joint) -> Option<&'static str> {
    use Joint::*;
    match joint {
        Hips => Some("torso_joint_1"),
        Spine => Some("torso_joint_2"),
        Chest => Some("torso_joint_3"),
        Neck => Some("neck_joint_1"),
        Head => Some("neck_joint_2"),
        LeftUpperArm => Some("arm_joint_L_1"),
        LeftLowerArm => Some("arm_joint_L_2"),
        LeftHand => Some("arm_joint_L_3"),
        RightUpperArm => Some("arm_joint_R_1"),
        RightLowerArm => Some("arm_joint_R_2"),
        RightHand => Some("arm_joint_R_3"),
        LeftUpperLeg => Some("leg_joint_L_1"),
        LeftLowerLeg => Some("leg_joint_L_2"),
        LeftFoot => Some("leg_joint_L_3"),
        LeftToes => Some("leg_joint_L_5"),
        RightUpperLeg => Some("leg_joint_R_1"),
        RightLowerLeg => Some("leg_joint_R_2"),
        RightFoot => Some("leg_joint_R_3"),
        RightToes => Some("leg_joint_R_5"),
        UpperChest | LeftShoulder | RightShoulder => None,
    }
}

/// The name after any namespace prefix up to the last `:`, trimmed.
fn strip_namespace(s: &str) -> &str {
    s.rsplit(':').next().unwrap_or(s).trim()
}

/// Equal ignoring ASCII case, any namespace prefix up to the last `:`, and how a side
/// suffix is separated (`upper_arm.L` = `upper_arm_l`).
pub fn names_match(source: &str, wanted: &str) -> bool {
    let (a, b) = (strip_namespace(source), strip_namespace(wanted));
    if a.len() != b.len() {
        return false;
    }
    let n = a.len();
    let side_dot = |s: &[u8], i: usize| i + 2 == n && (s[i] == b'.' || s[i] == b'_');
    let (a, b) = (a.as_bytes(), b.as_bytes());
    (0..n).all(|i| {
        a[i].eq_ignore_ascii_case(&b[i])
            || (side_dot(a, i) && side_dot(b, i) && b"lrLR".contains(&a[n - 1]))
    })
}

impl fmt::Display for NamePreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`NamePreset::from_str`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown name preset `{0}` (expected cmu-segments, cmu-joints, mixamo, vrm, blender, unreal or rigged-figure)"
)]
pub struct UnknownNamePreset(pub String);

impl FromStr for NamePreset {
    type Err = UnknownNamePreset;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownNamePreset(s.to_string()))
    }
}

/// Which BVH joint (index into [`Bvh::joints`]) plays each canonical joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct JointMap {
    sources: [Option<usize>; Joint::COUNT],
}

impl JointMap {
    /// The source joint playing `joint`.
    pub fn get(&self, joint: Joint) -> Option<usize> {
        self.sources[joint.index()]
    }

    /// Sets (or clears) the source joint playing `joint`.
    pub fn set(&mut self, joint: Joint, source: Option<usize>) {
        self.sources[joint.index()] = source;
    }

    /// How many canonical joints have a source.
    pub fn mapped_count(&self) -> usize {
        self.sources.iter().flatten().count()
    }

    /// The canonical joint a source joint plays, if any.
    pub fn canonical_of(&self, source: usize) -> Option<Joint> {
        Joint::ALL
            .into_iter()
            .find(|j| self.sources[j.index()] == Some(source))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::BvhJoint;
    use glam::DVec3;

    fn clip(names: &[&str]) -> Bvh {
        let joints = names
            .iter()
            .enumerate()
            .map(|(i, n)| BvhJoint {
                name: n.to_string(),
                parent: i.checked_sub(1),
                offset: DVec3::ZERO,
                channels: vec![],
                end_site: None,
            })
            .collect();
        Bvh::new(joints, 0.1, 0, vec![]).unwrap()
    }

    fn names(preset: NamePreset) -> Vec<String> {
        Joint::ALL
            .iter()
            .map(|&j| {
                preset
                    .source_name(j)
                    .map_or_else(|| format!("unused{}", j.index()), str::to_string)
            })
            .collect()
    }

    #[test]
    fn every_preset_maps_its_own_names_and_is_detected() {
        for preset in NamePreset::ALL {
            let mut n = names(preset);
            if preset == NamePreset::Mixamo {
                n = n.iter().map(|s| format!("mixamorig:{s}")).collect();
            }
            let refs: Vec<&str> = n.iter().map(String::as_str).collect();
            let bvh = clip(&refs);
            let map = preset.map(&bvh);
            for (i, j) in Joint::ALL.iter().enumerate() {
                if preset.source_name(*j).is_none() {
                    assert_eq!(map.get(*j), None, "{preset} {j}");
                    continue;
                }
                assert_eq!(map.get(*j), Some(i), "{preset} {j}");
                assert_eq!(map.canonical_of(i), Some(*j));
            }
            assert_eq!(NamePreset::detect(&bvh), Some(preset));
            assert_eq!(preset.name().parse::<NamePreset>(), Ok(preset));
        }
    }

    #[test]
    fn matching_ignores_case_and_prefixes() {
        assert!(names_match("mixamorig1:LeftArm", "LeftArm"));
        assert!(names_match("leftUpperArm", "LeftUpperArm"));
        assert!(!names_match("LeftArm", "LeftForeArm"));
        assert_eq!(NamePreset::detect(&clip(&["Root", "Thing"])), None);
        assert!("cmu".parse::<NamePreset>().is_err());
    }

    #[test]
    fn side_suffixes_and_deform_prefixes() {
        assert!(names_match("upper_arm.L", "upper_arm_l"));
        assert!(names_match("UPPERARM_L", "upperarm.l"));
        assert!(!names_match("upperarm_l", "upperarm_r"));
        assert!(!names_match("spine.001", "spine_001"));
        assert!(NamePreset::Blender.matches(Joint::LeftUpperArm, "DEF-upper_arm.L"));
        assert!(NamePreset::Blender.matches(Joint::LeftUpperArm, "Armature:upper_arm_L"));
        assert!(!NamePreset::Blender.matches(Joint::RightUpperArm, "upper_arm.L"));
        assert!(NamePreset::Unreal.matches(Joint::RightLowerLeg, "calf_r"));
        assert!(NamePreset::Unreal.matches(Joint::RightLowerLeg, "calf.R"));
        // Rigify's deform bones are detected as Blender.
        let rigify: Vec<String> = Joint::ALL
            .iter()
            .filter_map(|&j| NamePreset::Blender.source_name(j))
            .map(|n| format!("DEF-{n}"))
            .collect();
        assert_eq!(
            NamePreset::detect_names(rigify.iter().map(String::as_str)),
            Some(NamePreset::Blender)
        );
    }
}
