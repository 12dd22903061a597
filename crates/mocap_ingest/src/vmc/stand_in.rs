//! Recording a VMC performer with the sensor recorder: stand-in sensors.
//!
//! The recorder (`mocap_record`) makes a take from sensor readings and a calibration. A
//! VMC sender delivers an already solved skeleton instead, so each of our joints becomes
//! a *stand-in sensor* ([`stand_in_key`]) whose reading is the joint's world rotation
//! (`bone_to_world` in our axes, composed over the sender's hierarchy with the root
//! applied: [`VmcFrame::world_rotations`]), and the take is solved with
//! [`stand_in_calibration`], which maps every stand-in to its joint unchanged
//! (`segment = reading`). Heading correction must be off for such a take
//! ([`stand_in_heading`]): the sender's heading is its own, not drift to remove.
//!
//! What the recorder cannot take from the frames: the hips' position. It makes poses
//! from orientations, so the hips are placed by its root motion (from the feet, or at
//! their rest position), not where the sender put them. The bones stay as sent: root
//! motion places the body but must not turn a leg onto its planted foot
//! ([`stand_in_root_motion`]), which it does for measured segments whose noise shakes
//! the legs.
//!
//! One mapping, used by `mocap record --vmc` and by the Bevy plugin's recording of a
//! `VmcPerformer` actor.

use super::VmcFrame;
use mocap_core::glam::Quat;
use mocap_core::sample::{DecodedSample, Payload, SensorId};
use mocap_core::skeleton::{Joint, Skeleton};
use mocap_core::solve::{
    Calibration, CalibrationMethod, HeadingMode, HeadingSettings, RootMotionSettings,
    SensorCalibration, SensorKey,
};

/// The link of every stand-in sensor.
pub const STAND_IN_LINK: u16 = 0;

/// The stand-in sensor of `joint`: link [`STAND_IN_LINK`], id `b'a' + joint index`.
pub fn stand_in_key(joint: Joint) -> SensorKey {
    SensorKey {
        link: STAND_IN_LINK,
        id: SensorId(b'a' + joint.index() as u8),
    }
}

/// The joint whose stand-in `key` is (`None` for any other key).
pub fn stand_in_joint(key: SensorKey) -> Option<Joint> {
    if key.link != STAND_IN_LINK {
        return None;
    }
    key.id
        .0
        .checked_sub(b'a')
        .and_then(|i| Joint::from_index(usize::from(i)))
}

/// Every joint of `skeleton` driven by its stand-in, unchanged (`segment = reading`).
pub fn stand_in_calibration(skeleton: &Skeleton) -> Calibration {
    Calibration {
        method: CalibrationMethod::TPoseOnly,
        sensors: skeleton
            .bones()
            .iter()
            .map(|b| SensorCalibration {
                key: stand_in_key(b.joint),
                joint: b.joint,
                world_from_sensor_world: Quat::IDENTITY,
                sensor_to_bone: Quat::IDENTITY,
            })
            .collect(),
    }
}

/// Heading settings for a take of stand-ins: correction off.
pub fn stand_in_heading() -> HeadingSettings {
    HeadingSettings {
        mode: HeadingMode::Off,
        ..HeadingSettings::default()
    }
}

/// Root motion for a take of stand-ins: `chosen` (contact or off, its thresholds), but
/// held feet do not turn the legs, so every bone is recorded as the sender sent it.
pub fn stand_in_root_motion(chosen: RootMotionSettings) -> RootMotionSettings {
    RootMotionSettings {
        hold_feet: false,
        ..chosen
    }
}

/// One stand-in's reading of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StandInReading {
    /// The stand-in sensor ([`stand_in_key`]).
    pub key: SensorKey,
    /// The joint's world rotation (`bone_to_world`, our axes): the reading.
    pub orientation: Quat,
    /// The same as an orientation sample, for a raw take (so `mocap resolve
    /// --heading-correction off` can solve it again).
    pub sample: DecodedSample,
}

/// The readings of every joint of `skeleton` in `frame`, in the skeleton's bone order.
pub fn stand_in_readings(skeleton: &Skeleton, frame: &VmcFrame) -> Vec<StandInReading> {
    let world = frame.world_rotations();
    skeleton
        .bones()
        .iter()
        .map(|b| {
            let key = stand_in_key(b.joint);
            let q = world[b.joint.index()];
            StandInReading {
                key,
                orientation: q,
                sample: DecodedSample {
                    sensor: key.id,
                    sequence: None,
                    device_time_us: None,
                    payload: Payload::Orientation(q),
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_joints_map_both_ways() {
        for j in Joint::ALL {
            assert_eq!(stand_in_joint(stand_in_key(j)), Some(j));
        }
        let other = SensorKey {
            link: 1,
            id: SensorId(b'a'),
        };
        assert_eq!(stand_in_joint(other), None);
        let below = SensorKey {
            link: STAND_IN_LINK,
            id: SensorId(b'A'),
        };
        assert_eq!(stand_in_joint(below), None);
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let cal = stand_in_calibration(&skeleton);
        assert_eq!(cal.sensors.len(), skeleton.bones().len());
        assert!(
            cal.sensors
                .iter()
                .all(|s| stand_in_joint(s.key) == Some(s.joint))
        );
    }
}
