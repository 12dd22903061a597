//! Coordinate frames and units, written down once.
//!
//! Every quaternion in bevy_mocap is a unit quaternion `q` that rotates a vector given in
//! one frame into another: `v_to = q * v_from`. Names say which: `sensor_to_world`,
//! `bone_to_parent`, and so on. Orientation "of a sensor" always means `sensor → its world`.
//!
//! | frame | axes | where it appears |
//! |---|---|---|
//! | **sensor** | the IMU chip's own x, y, z (printed on the MPU-6050 board) | raw gyro/accel/mag samples; left side of every reported quaternion |
//! | **sensor-world** (Z-up) | right-handed, +Z up (against gravity), x/y heading arbitrary per sensor for 6-axis fusion, x east / y north (ENU) for 9-axis fusion | right side of fused quaternions from the DMP, firmware filters and our filters |
//! | **Bevy world** (Y-up) | right-handed, +Y up, −Z forward, +X right | skeleton, rigs, BVH export |
//!
//! [`ZUP_TO_YUP`] turns a Z-up frame into Bevy's Y-up frame: +Z (up) → +Y,
//! +Y (north) → −Z (forward), +X (east) → +X.
//!
//! Units: angles in radians in code (degrees only in BVH files, CLI output and docs),
//! angular rate rad/s, acceleration m/s² (gravity [`GRAVITY`] included in accelerometer
//! readings, pointing *up* in the sensor frame at rest, as accelerometers measure it),
//! magnetic field µT, device time µs, host time [`std::time::Instant`] / seconds.

use glam::{Quat, Vec3};

/// Standard gravity, m/s².
pub const GRAVITY: f32 = 9.806_65;

/// Rotation from a right-handed Z-up frame (ENU, sensor-world) to Bevy's Y-up frame:
/// −90° about +X.
pub const ZUP_TO_YUP: Quat = Quat::from_xyzw(
    -core::f32::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    core::f32::consts::FRAC_1_SQRT_2,
);

/// Expresses a `sensor → Z-up world` orientation as `sensor → Bevy world`.
pub fn zup_orientation_to_yup(sensor_to_zup: Quat) -> Quat {
    ZUP_TO_YUP * sensor_to_zup
}

/// Maps a vector given in a Z-up frame into Bevy's Y-up frame.
pub fn zup_vector_to_yup(v: Vec3) -> Vec3 {
    ZUP_TO_YUP * v
}

/// Angle of a rotation in radians, in `[0, π]`, robust near identity and for `q ≡ −q`.
pub fn rotation_angle(q: Quat) -> f32 {
    let v = Vec3::new(q.x, q.y, q.z).length();
    2.0 * v.atan2(q.w.abs())
}

/// Angle in radians between two orientations, in `[0, π]`.
pub fn angle_between(a: Quat, b: Quat) -> f32 {
    rotation_angle(a.inverse() * b)
}

/// `q` or `−q` (the same orientation), whichever is nearer `to` as a 4-vector: what
/// averages and blends of quaternions need.
pub(crate) fn same_hemisphere(q: Quat, to: Quat) -> Quat {
    if q.dot(to) < 0.0 { -q } else { q }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zup_to_yup_maps_the_named_axes() {
        assert!(zup_vector_to_yup(Vec3::Z).abs_diff_eq(Vec3::Y, 1e-6));
        assert!(zup_vector_to_yup(Vec3::Y).abs_diff_eq(Vec3::NEG_Z, 1e-6));
        assert!(zup_vector_to_yup(Vec3::X).abs_diff_eq(Vec3::X, 1e-6));
        assert!(ZUP_TO_YUP.is_normalized());
    }

    #[test]
    fn angles_are_sign_invariant_and_small_angle_accurate() {
        let q = Quat::from_rotation_y(0.3);
        assert!((rotation_angle(q) - 0.3).abs() < 1e-6);
        assert!((rotation_angle(-q) - 0.3).abs() < 1e-6);
        let tiny = Quat::from_rotation_x(1e-4);
        assert!((rotation_angle(tiny) - 1e-4).abs() < 1e-7);
        assert!((angle_between(q, Quat::from_rotation_y(-0.2)) - 0.5).abs() < 1e-5);
    }
}
