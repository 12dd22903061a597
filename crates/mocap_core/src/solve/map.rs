//! Which sensor drives which bone.

use crate::sample::SensorId;
use crate::sim::link_of;
use crate::skeleton::{Joint, SensorPreset};
use core::fmt;

/// A sensor as the host sees it: the index of the link it arrives on (in the order the
/// links were configured) and its id on that link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SensorKey {
    /// Link index.
    pub link: u16,
    /// Sensor id on the link.
    pub id: SensorId,
}

impl fmt::Display for SensorKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "link {} sensor {}", self.link, self.id)
    }
}

/// One sensor strapped on one segment.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SensorBinding {
    /// The sensor.
    pub key: SensorKey,
    /// The segment (bone) it is strapped on.
    pub joint: Joint,
    /// A name for people (`"left_lower_arm"`).
    pub name: String,
}

/// The sensor → bone mapping of one actor.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BodyMap {
    /// The bindings; at most one per bone and one per sensor.
    pub bindings: Vec<SensorBinding>,
}

/// A mapping that cannot work.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BodyMapError {
    /// Two sensors on one bone.
    #[error("two sensors are bound to {0}")]
    DuplicateJoint(Joint),
    /// One sensor on two bones.
    #[error("{0} is bound to two bones")]
    DuplicateSensor(SensorKey),
}

impl BodyMap {
    /// A preset's layout on links in pairs, like the thesis suit and the simulated one:
    /// sensor `i` of the preset is link `i / 2`, id `m` (even `i`) or `s` (odd `i`).
    pub fn from_preset(preset: SensorPreset) -> BodyMap {
        let bindings = preset
            .sites()
            .iter()
            .enumerate()
            .map(|(i, site)| {
                let (link, id) = link_of(i);
                SensorBinding {
                    key: SensorKey {
                        link: link as u16,
                        id,
                    },
                    joint: site.joint,
                    name: site.name.to_owned(),
                }
            })
            .collect();
        BodyMap { bindings }
    }

    /// Checks that no bone and no sensor appears twice.
    pub fn validate(&self) -> Result<(), BodyMapError> {
        for (i, a) in self.bindings.iter().enumerate() {
            for b in &self.bindings[i + 1..] {
                if a.joint == b.joint {
                    return Err(BodyMapError::DuplicateJoint(a.joint));
                }
                if a.key == b.key {
                    return Err(BodyMapError::DuplicateSensor(a.key));
                }
            }
        }
        Ok(())
    }

    /// The binding of a sensor.
    pub fn binding(&self, key: SensorKey) -> Option<&SensorBinding> {
        self.bindings.iter().find(|b| b.key == key)
    }

    /// The binding driving a bone.
    pub fn binding_for(&self, joint: Joint) -> Option<&SensorBinding> {
        self.bindings.iter().find(|b| b.joint == joint)
    }
}
