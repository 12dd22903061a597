//! Mahony's nonlinear complementary filter (R. Mahony, T. Hamel, J.-M. Pflimlin, 2008).
//!
//! The gyroscope is integrated as a quaternion, with a feedback angular rate added to it:
//! `ω + kp·e + ∫ki·e dt`, where the error `e = Σ measured × predicted` is the cross product of each
//! measured direction (accelerometer, and in 9D the magnetometer) with the direction the current
//! estimate predicts in the sensor frame. The proportional term corrects the orientation, the
//! integral term learns a constant gyro bias. The magnetic reference is re-derived from the
//! estimate each sample (horizontal part to north), as in [`super::madgwick`].
//!
//! Frames and units: see [`crate::fusion`]; output sensor → earth (Z-up, ENU in 9D).

use super::madgwick::direction_gradient;
use super::{
    CheckedSample, FusionError, FusionMode, OrientationFilter, integrate_gyro,
    orientation_from_accel, orientation_from_accel_mag,
};
use glam::{DQuat, DVec3};

/// Tuning of [`Mahony`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MahonyParams {
    /// Proportional gain, rad/s per unit error.
    pub kp: f64,
    /// Integral gain, rad/s² per unit error.
    pub ki: f64,
}

impl MahonyParams {
    /// Gains tuned on the 20 BROAD trials (see docs/FUSION.md).
    pub fn tuned(mode: FusionMode) -> Self {
        match mode {
            FusionMode::SixAxis => MahonyParams { kp: 0.2, ki: 0.001 },
            FusionMode::NineAxis => MahonyParams { kp: 0.7, ki: 0.001 },
        }
    }
}

/// Mahony's PI-feedback orientation filter.
#[derive(Clone, Debug)]
pub struct Mahony {
    mode: FusionMode,
    params: MahonyParams,
    q: Option<DQuat>,
    /// Integral feedback, rad/s (the negative of the learned gyro bias).
    integral: DVec3,
}

impl Mahony {
    /// A filter with the BROAD-tuned parameters ([`MahonyParams::tuned`]).
    pub fn new(mode: FusionMode) -> Self {
        Self::with_params(mode, MahonyParams::tuned(mode))
    }

    /// A filter with the given parameters.
    pub fn with_params(mode: FusionMode, params: MahonyParams) -> Self {
        Mahony {
            mode,
            params,
            q: None,
            integral: DVec3::ZERO,
        }
    }

    /// Gyro bias learned by the integral term, rad/s.
    pub fn bias(&self) -> DVec3 {
        -self.integral
    }
}

impl OrientationFilter for Mahony {
    fn name(&self) -> &'static str {
        "mahony"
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
        let Some(q) = self.q else {
            self.q = s.accel.map(|a| match s.mag {
                Some(m) => orientation_from_accel_mag(a, m),
                None => orientation_from_accel(a),
            });
            return Ok(());
        };
        let mut omega = s.gyro + self.integral;
        if let Some(a) = s.accel {
            let e = -direction_gradient(q, a, s.mag);
            self.integral += self.params.ki * e * s.dt;
            omega += self.params.kp * e;
        }
        self.q = Some(integrate_gyro(q, omega, s.dt));
        Ok(())
    }

    fn orientation_f64(&self) -> DQuat {
        self.q.unwrap_or(DQuat::IDENTITY)
    }

    fn reset(&mut self) {
        self.q = None;
        self.integral = DVec3::ZERO;
    }

    fn is_initialised(&self) -> bool {
        self.q.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support as ts;
    use super::*;

    fn make(mode: FusionMode) -> Box<dyn OrientationFilter> {
        Box::new(Mahony::new(mode))
    }

    #[test]
    fn static_sensor_converges() {
        ts::static_sensor_converges(make, 300.0);
    }

    #[test]
    fn constant_rotation_is_tracked() {
        ts::constant_rotation_is_tracked(make, 0.5);
    }

    #[test]
    fn heading_integrates_gyro() {
        ts::heading_integrates_gyro(make);
    }

    #[test]
    fn bad_samples_do_not_poison() {
        ts::bad_samples_do_not_poison(make);
    }

    #[test]
    fn integral_term_learns_a_bias_at_rest() {
        let mut f = Mahony::with_params(FusionMode::NineAxis, MahonyParams { kp: 1.0, ki: 0.1 });
        let bias = DVec3::new(0.01, -0.02, 0.015);
        let q = DQuat::from_rotation_x(0.3);
        let (_, a, m) = ts::readings(q, DVec3::ZERO);
        for _ in 0..30_000 {
            f.update(bias, a, m, 0.01).unwrap();
        }
        assert!(f.bias().abs_diff_eq(bias, 1e-3), "bias {}", f.bias());
    }
}
