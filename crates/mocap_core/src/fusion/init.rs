//! Orientation from a single accelerometer (and magnetometer) sample, used to start filters.
//!
//! Both return sensor → earth (Z-up). The earth axes are built as vectors in the sensor frame:
//! *up* is the accelerometer direction (it reads +g upwards at rest); in 9D, *north* is the
//! horizontal part of the magnetic field and *east* = north × up (ENU); in 6D, earth +x is the
//! sensor's x axis projected onto the horizontal plane (its y axis if x points straight up).

use glam::{DMat3, DQuat, DVec3};

/// Sensor → earth from the accelerometer alone: gravity-aligned, heading chosen so the sensor
/// x axis (projected on the horizontal plane) points to earth +x. Identity for a zero reading.
pub fn orientation_from_accel(accel: DVec3) -> DQuat {
    let Some(up) = accel.try_normalize() else {
        return DQuat::IDENTITY;
    };
    let east = (DVec3::X - up * up.x)
        .try_normalize()
        .or_else(|| (DVec3::Y - up * up.y).try_normalize())
        .unwrap_or(DVec3::X);
    from_earth_axes(east, up.cross(east), up)
}

/// Sensor → ENU from one accelerometer and magnetometer sample. Falls back to
/// [`orientation_from_accel`] if the field is zero or parallel to gravity.
pub fn orientation_from_accel_mag(accel: DVec3, mag: DVec3) -> DQuat {
    let Some(up) = accel.try_normalize() else {
        return DQuat::IDENTITY;
    };
    match (mag - up * mag.dot(up)).try_normalize() {
        Some(north) if mag.length() > 1e-9 && north.is_finite() => {
            from_earth_axes(north.cross(up), north, up)
        }
        _ => orientation_from_accel(accel),
    }
}

/// Sensor → earth rotation whose earth x, y, z axes are the given orthonormal sensor-frame vectors.
fn from_earth_axes(x: DVec3, y: DVec3, z: DVec3) -> DQuat {
    // Rows of the sensor→earth matrix are the earth axes written in sensor coordinates.
    DQuat::from_mat3(&DMat3::from_cols(x, y, z).transpose()).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accel_alone_aligns_up_and_keeps_x_in_front() {
        let truth = DQuat::from_rotation_x(0.4) * DQuat::from_rotation_y(-0.7);
        let accel = truth.inverse() * DVec3::new(0.0, 0.0, 9.81);
        let q = orientation_from_accel(accel);
        assert!((q * accel.normalize()).abs_diff_eq(DVec3::Z, 1e-12));
        let x_earth = q * DVec3::X;
        assert!(x_earth.y.abs() < 1e-12 && x_earth.x > 0.0);
        // Sensor x straight up: heading from sensor y instead, still a valid rotation.
        let q = orientation_from_accel(DVec3::X * 9.81);
        assert!((q * DVec3::X).abs_diff_eq(DVec3::Z, 1e-12));
    }

    #[test]
    fn accel_and_mag_recover_a_full_enu_orientation() {
        let truth = DQuat::from_euler(glam::EulerRot::ZYX, 2.0, 0.3, -0.5);
        // Field pointing north and 60° down, as in central Europe.
        let field = DVec3::new(0.0, 0.5, -0.866) * 48.0;
        let q =
            orientation_from_accel_mag(truth.inverse() * DVec3::Z * 9.81, truth.inverse() * field);
        assert!(crate::frames::angle_between(q.as_quat(), truth.as_quat()) < 1e-5);
        // Degenerate field: falls back to inclination only.
        let q = orientation_from_accel_mag(DVec3::Z, DVec3::Z);
        assert!((q * DVec3::Z).abs_diff_eq(DVec3::Z, 1e-12));
    }
}
