//! Shared by mocap_record's tests.

#![allow(dead_code)]

use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::glam::Quat;
use mocap_core::skeleton::SensorPreset;
use mocap_core::solve::{BodyMap, Calibration, CalibrationMethod, SensorCalibration};

/// A calibration of the thesis' ten sensors, each mounted along its bone, its sensor
/// world the Z-up frame turned `heading` radians about the vertical.
pub fn thesis_calibration(heading: f32) -> Calibration {
    Calibration {
        method: CalibrationMethod::TwoPose,
        sensors: BodyMap::from_preset(SensorPreset::Thesis10)
            .bindings
            .iter()
            .map(|b| SensorCalibration {
                key: b.key,
                joint: b.joint,
                world_from_sensor_world: Quat::from_rotation_y(heading) * ZUP_TO_YUP,
                sensor_to_bone: Quat::IDENTITY,
            })
            .collect(),
    }
}
