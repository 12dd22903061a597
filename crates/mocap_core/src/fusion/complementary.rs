//! The thesis' complementary filter: three Euler angles, each predicted from the gyroscope and
//! pulled towards the angle the accelerometer (roll, pitch) or the tilt-compensated magnetometer
//! (yaw, 9D only) reports.
//!
//! Per sample and angle: `angle ← angle + rate·dt + k·(measured − (angle + rate·dt))` with
//! `k = dt / (tau + dt)`, the time-constant form of the classic `0.98·gyro + 0.02·accel` blend, so
//! the behaviour does not depend on the sampling rate. Rates are proper Euler-angle rates
//! computed from the body rate (not the raw gyro axes), which keeps the filter usable when the
//! sensor is tilted. It has no bias estimation, so in 6D the heading drifts with the gyro bias,
//! and it degrades near ±90° pitch (gimbal lock) like every Euler-angle filter.
//!
//! Frames and units: see [`crate::fusion`]; output sensor → earth (Z-up, ENU in 9D).

use super::euler::{euler_rates, quat, tilt_from_accel, wrap, yaw_from_mag};
use super::{CheckedSample, FusionError, FusionMode, OrientationFilter};
use glam::{DQuat, DVec3};

/// Tuning of [`Complementary`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComplementaryParams {
    /// Time constant (s) of the accelerometer's pull on roll and pitch.
    pub tau_tilt: f64,
    /// Time constant (s) of the magnetometer's pull on yaw (9D).
    pub tau_heading: f64,
}

impl ComplementaryParams {
    /// Values tuned on the 20 BROAD trials (see docs/FUSION.md); the same for 6D and 9D.
    pub fn tuned(_mode: FusionMode) -> Self {
        ComplementaryParams {
            tau_tilt: 8.0,
            tau_heading: 10.0,
        }
    }
}

/// Euler-angle complementary filter (thesis baseline).
#[derive(Clone, Debug)]
pub struct Complementary {
    mode: FusionMode,
    params: ComplementaryParams,
    /// Roll, pitch, yaw (rad) once initialised.
    angles: Option<DVec3>,
}

impl Complementary {
    /// A filter with the BROAD-tuned parameters ([`ComplementaryParams::tuned`]).
    pub fn new(mode: FusionMode) -> Self {
        Self::with_params(mode, ComplementaryParams::tuned(mode))
    }

    /// A filter with the given parameters.
    pub fn with_params(mode: FusionMode, params: ComplementaryParams) -> Self {
        Complementary {
            mode,
            params,
            angles: None,
        }
    }

    /// Current roll, pitch, yaw in radians (Z-Y-X), `None` before the first sample.
    pub fn angles(&self) -> Option<DVec3> {
        self.angles
    }
}

impl OrientationFilter for Complementary {
    fn name(&self) -> &'static str {
        "complementary"
    }

    fn mode(&self) -> FusionMode {
        self.mode
    }

    fn update(
        &mut self,
        gyro: DVec3,
        accel: DVec3,
        mag: Option<DVec3>,
        dt: f64,
    ) -> Result<(), FusionError> {
        let s = CheckedSample::new(gyro, accel, mag, dt, self.mode.uses_mag())?;
        let Some(DVec3 {
            x: roll,
            y: pitch,
            z: yaw,
        }) = self.angles
        else {
            // Initialise from the first sample; without gravity there is nothing to start from.
            if let Some(a) = s.accel {
                let (r, p) = tilt_from_accel(a);
                let y = s.mag.map_or(0.0, |m| yaw_from_mag(m, r, p));
                self.angles = Some(DVec3::new(r, p, y));
            }
            return Ok(());
        };
        let rates = euler_rates(s.gyro, roll, pitch);
        let mut next = DVec3::new(roll, pitch, yaw) + rates * s.dt;
        if let Some(a) = s.accel {
            let k = s.dt / (self.params.tau_tilt + s.dt);
            let (r, p) = tilt_from_accel(a);
            next.x += k * wrap(r - next.x);
            next.y += k * (p - next.y);
            if let Some(m) = s.mag {
                let k = s.dt / (self.params.tau_heading + s.dt);
                next.z += k * wrap(yaw_from_mag(m, next.x, next.y) - next.z);
            }
        }
        self.angles = Some(DVec3::new(
            wrap(next.x),
            next.y
                .clamp(-core::f64::consts::FRAC_PI_2, core::f64::consts::FRAC_PI_2),
            wrap(next.z),
        ));
        Ok(())
    }

    fn orientation_f64(&self) -> DQuat {
        self.angles.map_or(DQuat::IDENTITY, |a| quat(a.x, a.y, a.z))
    }

    fn reset(&mut self) {
        self.angles = None;
    }

    fn is_initialised(&self) -> bool {
        self.angles.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support as ts;
    use super::*;

    fn make(mode: FusionMode) -> Box<dyn OrientationFilter> {
        Box::new(Complementary::new(mode))
    }

    #[test]
    fn static_sensor_converges() {
        ts::static_sensor_converges(make, 300.0);
    }

    #[test]
    fn constant_rotation_is_tracked() {
        ts::constant_rotation_is_tracked(make, 1.5);
    }

    #[test]
    fn heading_integrates_gyro() {
        ts::heading_integrates_gyro(make);
    }

    #[test]
    fn bad_samples_do_not_poison() {
        ts::bad_samples_do_not_poison(make);
    }
}
