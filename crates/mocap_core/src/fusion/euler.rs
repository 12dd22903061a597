//! Roll/pitch/yaw helpers for the thesis' angle-based baselines.
//!
//! Angles are Z-Y-X (yaw ψ about earth z, then pitch θ, then roll φ): sensor → earth is
//! `Rz(ψ)·Ry(θ)·Rx(φ)`, earth Z-up (ENU when ψ comes from the magnetometer).

use glam::{DQuat, DVec3, EulerRot};

/// Roll and pitch (rad) that make a gravity reading `accel` point up.
pub(crate) fn tilt_from_accel(accel: DVec3) -> (f64, f64) {
    let roll = accel.y.atan2(accel.z);
    let pitch = (-accel.x).atan2((accel.y * accel.y + accel.z * accel.z).sqrt());
    (roll, pitch)
}

/// Yaw (rad) that turns the horizontal part of `mag` to earth north (+y), given roll and pitch.
pub(crate) fn yaw_from_mag(mag: DVec3, roll: f64, pitch: f64) -> f64 {
    let level = DQuat::from_rotation_y(pitch) * (DQuat::from_rotation_x(roll) * mag);
    core::f64::consts::FRAC_PI_2 - level.y.atan2(level.x)
}

/// Euler-angle rates (φ̇, θ̇, ψ̇) for body rate `gyro` at roll φ and pitch θ. Near ±90° pitch the
/// singular 1/cos θ is limited, so the rates stay finite.
pub(crate) fn euler_rates(gyro: DVec3, roll: f64, pitch: f64) -> DVec3 {
    let (sr, cr) = roll.sin_cos();
    let cp = pitch.cos();
    let cp = if cp.abs() < 1e-3 {
        1e-3f64.copysign(cp)
    } else {
        cp
    };
    let tp = pitch.sin() / cp;
    let yz = gyro.y * sr + gyro.z * cr;
    DVec3::new(gyro.x + yz * tp, gyro.y * cr - gyro.z * sr, yz / cp)
}

/// Wraps an angle to (−π, π].
pub(crate) fn wrap(angle: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let a = (angle + PI).rem_euclid(TAU) - PI;
    if a <= -PI { a + TAU } else { a }
}

/// Sensor → earth quaternion for roll, pitch, yaw.
pub(crate) fn quat(roll: f64, pitch: f64, yaw: f64) -> DQuat {
    DQuat::from_euler(EulerRot::ZYX, yaw, pitch, roll)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_invert_the_readings() {
        let (r, p, y) = (0.3, -0.6, 2.5);
        let q = quat(r, p, y);
        let inv = q.inverse();
        let (r2, p2) = tilt_from_accel(inv * DVec3::Z * 9.81);
        assert!((r2 - r).abs() < 1e-12 && (p2 - p).abs() < 1e-12);
        let y2 = yaw_from_mag(inv * DVec3::new(0.0, 20.0, -40.0), r, p);
        assert!(wrap(y2 - y).abs() < 1e-12);
        assert!((wrap(3.0 * core::f64::consts::PI) - core::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn euler_rates_match_a_numeric_derivative() {
        let (r, p, y) = (0.4, 0.5, -1.0);
        let w = DVec3::new(0.3, -0.2, 0.7);
        let dt = 1e-6;
        let q1 = quat(r, p, y) * DQuat::from_scaled_axis(w * dt);
        let (y1, p1, r1) = q1.to_euler(EulerRot::ZYX);
        let rates = euler_rates(w, r, p);
        let numeric = DVec3::new(r1 - r, p1 - p, y1 - y) / dt;
        assert!(rates.abs_diff_eq(numeric, 1e-5), "{rates} vs {numeric}");
    }
}
