//! Sensor placement presets: which segment each body-worn sensor is strapped to.
//!
//! A preset is an ordered list of [`SensorSite`]s; a sensor's index in it is its index in
//! the suit. A sensor turns with the bone of its [`Joint`] (the segment from that joint to
//! the next), so a strap "on the wrist" sits on the distal forearm and turns with
//! `LowerArm`, and one "on the ankle" sits above the malleoli and turns with `LowerLeg`.
//!
//! - [`SensorPreset::Thesis10`]: the thesis suit: head, chest (sternum), both upper and
//!   lower arms, both upper and lower legs. Listed in link pairs (head + chest, then each
//!   limb's upper + lower segment): five master/slave links carry two sensors each.
//! - [`SensorPreset::Sparse6`]: head, pelvis (sacrum), both wrists, both ankles, the
//!   usual sparse-inertial layout.
//! - [`SensorPreset::Full17`]: every major segment: the thesis ten plus pelvis, both
//!   clavicles (shoulders), hands and feet.

use core::fmt;
use core::str::FromStr;

use super::joint::Joint;

/// One sensor of a preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SensorSite {
    /// Short snake_case name, e.g. `"left_lower_arm"`.
    pub name: &'static str,
    /// The bone the sensor is strapped to.
    pub joint: Joint,
}

/// A named sensor layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum SensorPreset {
    /// The thesis' ten sensors.
    #[default]
    Thesis10,
    /// Six sensors: head, hips, wrists, ankles.
    Sparse6,
    /// Seventeen sensors on every major segment.
    Full17,
}

const fn site(name: &'static str, joint: Joint) -> SensorSite {
    SensorSite { name, joint }
}

const THESIS_10: [SensorSite; 10] = [
    site("head", Joint::Head),
    site("chest", Joint::Chest),
    site("left_upper_arm", Joint::LeftUpperArm),
    site("left_lower_arm", Joint::LeftLowerArm),
    site("right_upper_arm", Joint::RightUpperArm),
    site("right_lower_arm", Joint::RightLowerArm),
    site("left_upper_leg", Joint::LeftUpperLeg),
    site("left_lower_leg", Joint::LeftLowerLeg),
    site("right_upper_leg", Joint::RightUpperLeg),
    site("right_lower_leg", Joint::RightLowerLeg),
];

const SPARSE_6: [SensorSite; 6] = [
    site("head", Joint::Head),
    site("hips", Joint::Hips),
    site("left_wrist", Joint::LeftLowerArm),
    site("right_wrist", Joint::RightLowerArm),
    site("left_ankle", Joint::LeftLowerLeg),
    site("right_ankle", Joint::RightLowerLeg),
];

const FULL_17: [SensorSite; 17] = [
    site("head", Joint::Head),
    site("chest", Joint::Chest),
    site("hips", Joint::Hips),
    site("left_shoulder", Joint::LeftShoulder),
    site("left_upper_arm", Joint::LeftUpperArm),
    site("left_lower_arm", Joint::LeftLowerArm),
    site("left_hand", Joint::LeftHand),
    site("right_shoulder", Joint::RightShoulder),
    site("right_upper_arm", Joint::RightUpperArm),
    site("right_lower_arm", Joint::RightLowerArm),
    site("right_hand", Joint::RightHand),
    site("left_upper_leg", Joint::LeftUpperLeg),
    site("left_lower_leg", Joint::LeftLowerLeg),
    site("left_foot", Joint::LeftFoot),
    site("right_upper_leg", Joint::RightUpperLeg),
    site("right_lower_leg", Joint::RightLowerLeg),
    site("right_foot", Joint::RightFoot),
];

impl SensorPreset {
    /// Every preset.
    pub const ALL: [SensorPreset; 3] = [Self::Thesis10, Self::Sparse6, Self::Full17];

    /// The sensors, in suit order.
    pub fn sites(self) -> &'static [SensorSite] {
        match self {
            SensorPreset::Thesis10 => &THESIS_10,
            SensorPreset::Sparse6 => &SPARSE_6,
            SensorPreset::Full17 => &FULL_17,
        }
    }

    /// Name used on the command line: `thesis10`, `sparse6`, `full17`.
    pub fn name(self) -> &'static str {
        match self {
            SensorPreset::Thesis10 => "thesis10",
            SensorPreset::Sparse6 => "sparse6",
            SensorPreset::Full17 => "full17",
        }
    }

    /// The site with this name.
    pub fn site(self, name: &str) -> Option<(usize, SensorSite)> {
        self.sites()
            .iter()
            .enumerate()
            .find(|(_, s)| s.name == name)
            .map(|(i, s)| (i, *s))
    }
}

impl fmt::Display for SensorPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`SensorPreset::from_str`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown sensor preset `{0}` (expected thesis10, sparse6 or full17)")]
pub struct UnknownPreset(pub String);

impl FromStr for SensorPreset {
    type Err = UnknownPreset;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownPreset(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{HumanoidSpec, Skeleton};
    use std::collections::HashSet;

    #[test]
    fn presets_have_the_documented_sensors() {
        assert_eq!(SensorPreset::Thesis10.sites().len(), 10);
        assert_eq!(SensorPreset::Sparse6.sites().len(), 6);
        assert_eq!(SensorPreset::Full17.sites().len(), 17);
        // The full suit contains the thesis suit.
        let full: HashSet<_> = SensorPreset::Full17.sites().iter().collect();
        assert!(
            SensorPreset::Thesis10
                .sites()
                .iter()
                .all(|s| full.contains(s))
        );
        assert_eq!(
            SensorPreset::Sparse6.site("left_wrist"),
            Some((2, site("left_wrist", Joint::LeftLowerArm)))
        );
        // Thesis link pairs: upper then lower segment of the same limb.
        let t = SensorPreset::Thesis10.sites();
        for pair in t[2..].chunks(2) {
            assert_eq!(pair[1].joint.parent(), Some(pair[0].joint));
        }
    }

    #[test]
    fn every_site_exists_and_is_unique_on_both_skeletons() {
        for upper_chest in [true, false] {
            let s = Skeleton::from_spec(&HumanoidSpec {
                upper_chest,
                ..Default::default()
            })
            .unwrap();
            for p in SensorPreset::ALL {
                let names: HashSet<_> = p.sites().iter().map(|s| s.name).collect();
                let joints: HashSet<_> = p.sites().iter().map(|s| s.joint).collect();
                assert_eq!(names.len(), p.sites().len());
                assert_eq!(joints.len(), p.sites().len());
                assert!(p.sites().iter().all(|site| s.contains(site.joint)));
                assert_eq!(p.name().parse::<SensorPreset>(), Ok(p));
            }
        }
        assert!("ten".parse::<SensorPreset>().is_err());
    }
}
