//! Solving each sensor's frame corrections from held poses.
//!
//! Per sensor we want `segment_to_world = W · Q · M⁻¹`, with `Q` the sensor's reported
//! orientation (`sensor → sensor-world`, Z-up, heading arbitrary), `M` its mounting
//! (`sensor → bone`) and `W` its sensor-world → Bevy-world rotation. Because the
//! sensor-world frame is Z-up, `W = Ry(ψ) · ZUP_TO_YUP`: one unknown angle ψ, the
//! sensor's heading reference. `M` has three unknowns.
//!
//! **T-pose** (segment orientations `S_T` known: identity for every bone of the canonical
//! T-pose facing +Z): `M = S_T⁻¹ · W · Q_T`. That fixes `M` once ψ is known, but any ψ fits
//! — a T-pose alone cannot tell a sensor's mounting yaw from its heading reference.
//!
//! **Second pose** (the ski pose): between the poses the segment turns by
//! `R_world = S_2 · S_T⁻¹` and the sensor reports a turn `R_sensor = Q_2 · Q_T⁻¹`. The two are
//! the same rotation seen in two frames, so `R_world = W · R_sensor · W⁻¹`: the rotation
//! *axes* satisfy `axis_world = W · axis_sensor`. When the segment turned about a
//! horizontal axis, the heading of that axis gives ψ. Only the axis direction is used,
//! not the angle, so a person who bends their knees 30° instead of the model's 40° still
//! calibrates correctly; the axis must just be the right one (arms lowered sideways,
//! everything else bent forward). Then `M` follows from the T-pose.
//!
//! **T-pose only** (the thesis' method, for sensors strapped nearly aligned with their
//! segment): ψ is chosen so that `M` has no twist about the vertical, i.e. the sensor's
//! mounting yaw is assumed zero; the error equals the actual mounting yaw.
//!
//! **Heading reset**: with `M` known, a person standing upright facing forward (T-pose,
//! arms down, or anything without turned segments) has no segment turned about the
//! vertical, so each sensor's ψ is re-solved to remove the vertical twist of its segment.
//! That cancels heading drift of 6-axis sensors without a full calibration.

use super::CalibrationError;
use super::map::{BodyMap, SensorKey};
use crate::frames::ZUP_TO_YUP;
use crate::skeleton::{Joint, WorldPose};
use glam::{Quat, Vec3};

/// The frame corrections of one sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SensorCalibration {
    /// The sensor.
    pub key: SensorKey,
    /// The bone it drives.
    pub joint: Joint,
    /// `W`: sensor-world (Z-up) → Bevy world (Y-up), a heading turn after `ZUP_TO_YUP`.
    pub world_from_sensor_world: Quat,
    /// `M`: the mounting, `sensor → bone`.
    pub sensor_to_bone: Quat,
}

impl SensorCalibration {
    /// The segment's world orientation (`bone_to_world`) from a reading `q`
    /// (`sensor → sensor-world`).
    pub fn segment_to_world(&self, q: Quat) -> Quat {
        (self.world_from_sensor_world * q * self.sensor_to_bone.inverse()).normalize()
    }
}

/// How a calibration was made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum CalibrationMethod {
    /// T-pose plus a second pose: mounting yaw solved.
    TwoPose,
    /// T-pose only: mounting yaw assumed zero.
    TPoseOnly,
}

/// One actor's calibration.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Calibration {
    /// How it was made.
    pub method: CalibrationMethod,
    /// Per-sensor corrections.
    pub sensors: Vec<SensorCalibration>,
}

impl Calibration {
    /// The correction of a sensor.
    pub fn sensor(&self, key: SensorKey) -> Option<&SensorCalibration> {
        self.sensors.iter().find(|s| s.key == key)
    }
}

/// The rotation part of `q` about +Y (the vertical), as an angle in radians.
pub fn vertical_twist(q: Quat) -> f32 {
    let q = if q.w < 0.0 { -q } else { q };
    2.0 * q.y.atan2(q.w)
}

fn lookup(samples: &[(SensorKey, Quat)], key: SensorKey) -> Option<Quat> {
    samples.iter().find(|(k, _)| *k == key).map(|&(_, q)| q)
}

/// Smallest segment rotation between the poses that calibrates reliably, radians.
pub const MIN_SECOND_POSE_TURN: f32 = 0.17; // ~10°

/// Two-pose calibration. `t_pose` and `second` are each sensor's mean orientation in the
/// two held poses; `t_pose_world` and `second_world` the model's segment orientations in
/// them (forward kinematics of the canonical T-pose and of the second pose).
pub fn calibrate_two_pose(
    map: &BodyMap,
    t_pose: &[(SensorKey, Quat)],
    second: &[(SensorKey, Quat)],
    t_pose_world: &WorldPose,
    second_world: &WorldPose,
) -> Result<Calibration, CalibrationError> {
    let mut sensors = Vec::with_capacity(map.bindings.len());
    for b in &map.bindings {
        let missing = || CalibrationError::MissingSensor {
            name: b.name.clone(),
            key: b.key,
            samples: 0,
            needed: 1,
        };
        let (qt, q2) = (
            lookup(t_pose, b.key).ok_or_else(missing)?,
            lookup(second, b.key).ok_or_else(missing)?,
        );
        let (st, s2) = (
            t_pose_world
                .rotation(b.joint)
                .ok_or(CalibrationError::NotInSkeleton(b.joint))?,
            second_world
                .rotation(b.joint)
                .ok_or(CalibrationError::NotInSkeleton(b.joint))?,
        );
        let (axis_world, model_angle) = positive_axis_angle(s2 * st.inverse());
        let (axis_sensor, sensor_angle) = positive_axis_angle(q2 * qt.inverse());
        if sensor_angle < MIN_SECOND_POSE_TURN {
            return Err(CalibrationError::NoTurn {
                name: b.name.clone(),
                degrees: sensor_angle.to_degrees(),
            });
        }
        if model_angle < MIN_SECOND_POSE_TURN || axis_world.y.abs() > 0.8 {
            return Err(CalibrationError::PoseCannotResolve { joint: b.joint });
        }
        // Heading of each axis in the horizontal plane (Bevy world: x, z).
        let a = ZUP_TO_YUP * axis_sensor;
        if Vec3::new(a.x, 0.0, a.z).length() < 0.5 {
            return Err(CalibrationError::TurnedAboutVertical {
                name: b.name.clone(),
            });
        }
        let psi = axis_world.x.atan2(axis_world.z) - a.x.atan2(a.z);
        let w = Quat::from_rotation_y(psi) * ZUP_TO_YUP;
        let m = (st.inverse() * w * qt).normalize();
        sensors.push(SensorCalibration {
            key: b.key,
            joint: b.joint,
            world_from_sensor_world: w,
            sensor_to_bone: m,
        });
    }
    Ok(Calibration {
        method: CalibrationMethod::TwoPose,
        sensors,
    })
}

/// T-pose-only calibration: assumes every sensor is strapped with no yaw relative to its
/// segment (the thesis' hand-aligned mounting).
pub fn calibrate_t_pose_only(
    map: &BodyMap,
    t_pose: &[(SensorKey, Quat)],
    t_pose_world: &WorldPose,
) -> Result<Calibration, CalibrationError> {
    let mut sensors = Vec::with_capacity(map.bindings.len());
    for b in &map.bindings {
        let qt = lookup(t_pose, b.key).ok_or_else(|| CalibrationError::MissingSensor {
            name: b.name.clone(),
            key: b.key,
            samples: 0,
            needed: 1,
        })?;
        let st = t_pose_world
            .rotation(b.joint)
            .ok_or(CalibrationError::NotInSkeleton(b.joint))?;
        // M(ψ) = St⁻¹ · Ry(ψ) · C · Qt; pick ψ that leaves no vertical twist in St · M.
        let x = ZUP_TO_YUP * qt;
        let w = Quat::from_rotation_y(vertical_twist(st) - vertical_twist(x)) * ZUP_TO_YUP;
        let m = (st.inverse() * w * qt).normalize();
        sensors.push(SensorCalibration {
            key: b.key,
            joint: b.joint,
            world_from_sensor_world: w,
            sensor_to_bone: m,
        });
    }
    Ok(Calibration {
        method: CalibrationMethod::TPoseOnly,
        sensors,
    })
}

/// Heading reset: re-solves every sensor's heading reference so that its segment has no
/// vertical twist now. `current` holds the sensors' latest readings; sensors without one
/// keep their heading. Returns how many sensors were reset.
pub fn reset_heading(calibration: &mut Calibration, current: &[(SensorKey, Quat)]) -> usize {
    let mut n = 0;
    for s in &mut calibration.sensors {
        if let Some(q) = lookup(current, s.key) {
            let twist = vertical_twist(s.segment_to_world(q));
            s.world_from_sensor_world =
                (Quat::from_rotation_y(-twist) * s.world_from_sensor_world).normalize();
            n += 1;
        }
    }
    n
}

/// Axis and angle in `[0, π]` of a rotation.
fn positive_axis_angle(q: Quat) -> (Vec3, f32) {
    let q = if q.w < 0.0 { -q } else { q };
    let (axis, angle) = q.normalize().to_axis_angle();
    (axis, angle)
}
