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
//! names and the files we write from the canonical skeleton (`LeftUpperArm`).

use core::fmt;
use core::str::FromStr;

use super::model::Bvh;
use crate::skeleton::Joint;

/// A family of BVH joint names.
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
    /// Mixamo: `mixamorig:Hips`, `Spine`, `Spine1`, `Spine2`, `LeftArm`, …
    Mixamo,
    /// VRM humanoid bone names (`hips`, `leftUpperArm`), Unity `HumanBodyBones`, and our
    /// own output.
    Vrm,
}

impl NamePreset {
    /// Every preset, in detection tie-break order.
    pub const ALL: [NamePreset; 4] = [
        NamePreset::CmuJoints,
        NamePreset::CmuSegments,
        NamePreset::Mixamo,
        NamePreset::Vrm,
    ];

    /// Name used on the command line: `cmu-segments`, `cmu-joints`, `mixamo`, `vrm`.
    pub fn name(self) -> &'static str {
        match self {
            NamePreset::CmuSegments => "cmu-segments",
            NamePreset::CmuJoints => "cmu-joints",
            NamePreset::Mixamo => "mixamo",
            NamePreset::Vrm => "vrm",
        }
    }

    /// The source joint name for a canonical joint (compared as described in the module
    /// docs).
    pub fn source_name(self, joint: Joint) -> &'static str {
        use Joint::*;
        use NamePreset::*;
        match (self, joint) {
            (Vrm, j) => j.name(),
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
        }
    }

    /// Maps the clip's joints onto the canonical skeleton with this preset.
    pub fn map(self, bvh: &Bvh) -> JointMap {
        let mut map = JointMap::default();
        for joint in Joint::ALL {
            let want = self.source_name(joint);
            map.sources[joint.index()] =
                bvh.joints().iter().position(|j| names_match(&j.name, want));
        }
        map
    }

    /// The preset that maps the most joints of the clip (at least `Hips` and eight
    /// others); ties go to the earlier preset in [`NamePreset::ALL`], except that
    /// `mixamorig` prefixes decide for Mixamo.
    pub fn detect(bvh: &Bvh) -> Option<NamePreset> {
        let mixamo_prefix = bvh
            .joints()
            .iter()
            .any(|j| j.name.to_ascii_lowercase().starts_with("mixamorig"));
        let mut best: Option<(usize, NamePreset)> = None;
        for preset in Self::ALL {
            let map = preset.map(bvh);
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
}

/// Equal ignoring ASCII case and any namespace prefix up to the last `:`.
pub fn names_match(source: &str, wanted: &str) -> bool {
    let strip = |s: &str| -> String {
        let s = s.rsplit(':').next().unwrap_or(s);
        s.trim().to_string()
    };
    strip(source).eq_ignore_ascii_case(&strip(wanted))
}

impl fmt::Display for NamePreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`NamePreset::from_str`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown name preset `{0}` (expected cmu-segments, cmu-joints, mixamo or vrm)")]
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
            .map(|&j| preset.source_name(j).to_string())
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
}
