//! Shared checks every filter's unit tests run: synthetic sensors with known truth.

use super::{FusionMode, OrientationFilter};
use glam::{DQuat, DVec3};

/// Local field: 48 µT, pointing north and 64° down (Berlin), ENU.
pub(crate) const FIELD: DVec3 = DVec3::new(0.0, 21.0, -43.2);
/// Gravity as an accelerometer at rest reads it, in ENU.
pub(crate) const UP: DVec3 = DVec3::new(0.0, 0.0, 9.81);

/// Inclination error (BROAD definition) between two sensor → earth orientations, degrees.
pub(crate) fn inclination_deg(est: DQuat, truth: DQuat) -> f64 {
    let e = est * truth.inverse();
    2.0 * (e.w * e.w + e.z * e.z).sqrt().min(1.0).acos().to_degrees()
}

/// Total angle between two orientations, degrees.
pub(crate) fn total_deg(est: DQuat, truth: DQuat) -> f64 {
    let e = est * truth.inverse();
    2.0 * e.w.abs().min(1.0).acos().to_degrees()
}

/// Readings of a sensor at orientation `q` (sensor → ENU) turning at body rate `gyro`.
pub(crate) fn readings(q: DQuat, gyro: DVec3) -> (DVec3, DVec3, Option<DVec3>) {
    let inv = q.inverse();
    (gyro, inv * UP, Some(inv * FIELD))
}

/// A sensor initialised level, then found at rest at a 40° tilt (no gyro reading of the turn):
/// within `settle_s` seconds the filter must settle to the gravity-aligned inclination (and, in
/// 9D, to the magnetometer's heading). Slowly tuned filters get more time.
pub(crate) fn static_sensor_converges(
    make: impl Fn(FusionMode) -> Box<dyn OrientationFilter>,
    settle_s: f64,
) {
    for mode in FusionMode::ALL {
        let mut f = make(mode);
        let dt = 0.01;
        // First sample level, then the sensor is suddenly (no gyro) at 40° tilt.
        let (g, a, m) = readings(DQuat::IDENTITY, DVec3::ZERO);
        f.update(g, a, m, dt).unwrap();
        let truth = DQuat::from_rotation_x(40f64.to_radians()) * DQuat::from_rotation_z(0.3);
        let (g, a, m) = readings(truth, DVec3::ZERO);
        for _ in 0..(settle_s / dt) as usize {
            f.update(g, a, m, dt).unwrap();
        }
        let est = f.orientation_f64();
        let incl = inclination_deg(est, truth);
        assert!(
            incl < 0.5,
            "{} {mode:?}: inclination error {incl}°",
            f.name()
        );
        if mode == FusionMode::NineAxis {
            let tot = total_deg(est, truth);
            assert!(tot < 1.0, "{} 9D: total error {tot}°", f.name());
        }
    }
}

/// A sensor spinning at a constant body rate with consistent accelerometer and magnetometer
/// readings: the estimate must follow the truth within `max_deg`.
pub(crate) fn constant_rotation_is_tracked(
    make: impl Fn(FusionMode) -> Box<dyn OrientationFilter>,
    max_deg: f64,
) {
    let rate = DVec3::new(0.4, -0.25, 0.9); // rad/s, body frame
    let dt = 1.0 / 200.0;
    for mode in FusionMode::ALL {
        let mut f = make(mode);
        let mut truth = DQuat::from_rotation_y(0.2);
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            let (g, a, m) = readings(truth, rate);
            f.update(g, a, m, dt).unwrap();
            truth = (truth * DQuat::from_scaled_axis(rate * dt)).normalize();
            // Compare with the truth at the time of the sample just processed.
            let prev = truth * DQuat::from_scaled_axis(-rate * dt);
            let err = match mode {
                FusionMode::SixAxis => inclination_deg(f.orientation_f64(), prev),
                FusionMode::NineAxis => total_deg(f.orientation_f64(), prev),
            };
            if i > 10 {
                worst = worst.max(err);
            }
        }
        assert!(
            worst < max_deg,
            "{} {mode:?}: worst error {worst}°",
            f.name()
        );
    }
}

/// Pure gyroscope integration: a 6D filter turning about the vertical must report the heading
/// change the gyroscope implies (accelerometer cannot see it).
pub(crate) fn heading_integrates_gyro(make: impl Fn(FusionMode) -> Box<dyn OrientationFilter>) {
    let mut f = make(FusionMode::SixAxis);
    let dt = 0.005;
    let q0 = DQuat::from_rotation_x(0.3);
    f.update(DVec3::ZERO, q0.inverse() * UP, None, dt).unwrap();
    let start = f.orientation_f64();
    // 90° about earth vertical in 2 s: body rate is the earth z axis seen from the sensor.
    let w = q0.inverse() * DVec3::Z * (core::f64::consts::FRAC_PI_2 / 2.0);
    for _ in 0..400 {
        f.update(w, q0.inverse() * UP, None, dt).unwrap();
    }
    let turned = f.orientation_f64() * start.inverse();
    let angle = total_deg(turned, DQuat::IDENTITY);
    assert!((angle - 90.0).abs() < 0.5, "{}: turned {angle}°", f.name());
}

/// Bad samples are rejected and do not change what the filter does afterwards.
pub(crate) fn bad_samples_do_not_poison(make: impl Fn(FusionMode) -> Box<dyn OrientationFilter>) {
    for mode in FusionMode::ALL {
        let mut clean = make(mode);
        let mut dirty = make(mode);
        let rate = DVec3::new(0.2, 0.1, -0.3);
        let mut truth = DQuat::from_rotation_x(0.5);
        let dt = 0.01;
        let nan = DVec3::new(f64::NAN, 0.0, 0.0);
        let inf = DVec3::new(0.0, f64::INFINITY, 0.0);
        // Bad input before the first good sample must not initialise anything.
        assert!(dirty.update(nan, UP, None, dt).is_err());
        assert!(!dirty.is_initialised());
        for i in 0..600 {
            let (g, a, m) = readings(truth, rate);
            clean.update(g, a, m, dt).unwrap();
            dirty.update(g, a, m, dt).unwrap();
            if i % 50 == 7 {
                assert!(dirty.update(nan, a, m, dt).is_err());
                assert!(dirty.update(g, inf, m, dt).is_err());
                assert!(dirty.update(g, a, m, 0.0).is_err());
                assert!(dirty.update(g, a, m, -dt).is_err());
                assert!(dirty.update(g, a, m, f64::NAN).is_err());
                let bad_mag = dirty.update(g, a, Some(nan), dt);
                assert_eq!(bad_mag.is_err(), mode.uses_mag(), "{}", dirty.name());
                if bad_mag.is_ok() {
                    // 6D ignores the magnetometer: this was a good sample, feed the twin too.
                    clean.update(g, a, None, dt).unwrap();
                }
            }
            truth = (truth * DQuat::from_scaled_axis(rate * dt)).normalize();
        }
        let (c, d) = (clean.orientation_f64(), dirty.orientation_f64());
        assert!(d.is_finite(), "{} {mode:?} went non-finite", dirty.name());
        assert_eq!(
            c,
            d,
            "{} {mode:?}: rejected samples changed the state",
            dirty.name()
        );
        dirty.reset();
        assert!(!dirty.is_initialised());
    }
}
