//! The thesis' Kalman filter: for each Euler angle an independent two-state Kalman filter with
//! state (angle, gyro bias), the classic design for hobby IMUs.
//!
//! Prediction: `angle ← angle + dt·(rate − bias)` where `rate` is the Euler-angle rate computed
//! from the body rate; the covariance grows by `q_angle·dt` and `q_bias·dt`. Measurement: the
//! angle from the accelerometer (roll, pitch) or the tilt-compensated magnetometer (yaw, 9D),
//! with variance `r_measure` (rad²) per sample. The bias state lets it remove a constant rate
//! offset on observed angles; the 6D yaw has no measurement, so its bias is not estimated.
//! Like every Euler-angle filter it degrades near ±90° pitch.
//!
//! Frames and units: see [`crate::fusion`]; output sensor → earth (Z-up, ENU in 9D).

use super::euler::{euler_rates, quat, tilt_from_accel, wrap, yaw_from_mag};
use super::{CheckedSample, FusionError, FusionMode, OrientationFilter};
use glam::{DQuat, DVec3};

/// Noise model of [`Kalman`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanParams {
    /// Process noise of the angle, rad²/s.
    pub q_angle: f64,
    /// Process noise of the bias, (rad/s)²/s.
    pub q_bias: f64,
    /// Variance of one accelerometer angle measurement, rad².
    pub r_tilt: f64,
    /// Variance of one magnetometer yaw measurement, rad².
    pub r_heading: f64,
    /// Initial standard deviation of each bias state, rad/s.
    pub bias_sigma_init: f64,
}

impl KalmanParams {
    /// The classic hobby-IMU values (`Q_angle` 0.001, `Q_bias` 0.003, `R_measure` 0.03).
    pub const CLASSIC: KalmanParams = KalmanParams {
        q_angle: 0.001,
        q_bias: 0.003,
        r_tilt: 0.03,
        r_heading: 0.03,
        bias_sigma_init: 0.0,
    };

    /// Values tuned on the 20 BROAD trials (see docs/FUSION.md); the same for 6D and 9D.
    pub fn tuned(_mode: FusionMode) -> Self {
        KalmanParams {
            q_angle: 0.001,
            q_bias: 1e-7,
            r_tilt: 30.0,
            r_heading: 30.0,
            bias_sigma_init: 0.002,
        }
    }
}

/// One angle's Kalman filter: state (angle, bias), 2×2 covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AngleKalman {
    angle: f64,
    bias: f64,
    p: [[f64; 2]; 2],
}

impl AngleKalman {
    fn new(angle: f64, bias_sigma: f64) -> Self {
        AngleKalman {
            angle,
            bias: 0.0,
            p: [[0.0, 0.0], [0.0, bias_sigma * bias_sigma]],
        }
    }

    fn predict(&mut self, rate: f64, dt: f64, q_angle: f64, q_bias: f64) {
        self.angle += dt * (rate - self.bias);
        let p = &mut self.p;
        p[0][0] += dt * (dt * p[1][1] - p[0][1] - p[1][0] + q_angle);
        p[0][1] -= dt * p[1][1];
        p[1][0] -= dt * p[1][1];
        p[1][1] += q_bias * dt;
    }

    /// Measurement update; `innovation` is measured − predicted angle (already wrapped).
    fn correct(&mut self, innovation: f64, r: f64) {
        let p = self.p;
        let s = p[0][0] + r;
        let k = [p[0][0] / s, p[1][0] / s];
        self.angle += k[0] * innovation;
        self.bias += k[1] * innovation;
        self.p = [
            [p[0][0] - k[0] * p[0][0], p[0][1] - k[0] * p[0][1]],
            [p[1][0] - k[1] * p[0][0], p[1][1] - k[1] * p[0][1]],
        ];
    }
}

/// Per-angle Kalman filter with gyro-bias states (thesis baseline).
#[derive(Clone, Debug)]
pub struct Kalman {
    mode: FusionMode,
    params: KalmanParams,
    /// Roll, pitch, yaw filters once initialised.
    axes: Option<[AngleKalman; 3]>,
}

impl Kalman {
    /// A filter with the BROAD-tuned parameters ([`KalmanParams::tuned`]).
    pub fn new(mode: FusionMode) -> Self {
        Self::with_params(mode, KalmanParams::tuned(mode))
    }

    /// A filter with the given parameters.
    pub fn with_params(mode: FusionMode, params: KalmanParams) -> Self {
        Kalman {
            mode,
            params,
            axes: None,
        }
    }

    /// Estimated bias of the roll, pitch and yaw rates, rad/s (zero before the first sample).
    pub fn bias(&self) -> DVec3 {
        self.axes
            .map_or(DVec3::ZERO, |[r, p, y]| DVec3::new(r.bias, p.bias, y.bias))
    }
}

impl OrientationFilter for Kalman {
    fn name(&self) -> &'static str {
        "kalman"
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
        let KalmanParams {
            q_angle,
            q_bias,
            r_tilt,
            r_heading,
            bias_sigma_init,
        } = self.params;
        let Some([mut roll, mut pitch, mut yaw]) = self.axes else {
            if let Some(a) = s.accel {
                let (r, p) = tilt_from_accel(a);
                let y = s.mag.map_or(0.0, |m| yaw_from_mag(m, r, p));
                self.axes = Some([r, p, y].map(|a| AngleKalman::new(a, bias_sigma_init)));
            }
            return Ok(());
        };
        let rates = euler_rates(s.gyro, roll.angle, pitch.angle);
        roll.predict(rates.x, s.dt, q_angle, q_bias);
        pitch.predict(rates.y, s.dt, q_angle, q_bias);
        yaw.predict(rates.z, s.dt, q_angle, q_bias);
        if let Some(a) = s.accel {
            let (r, p) = tilt_from_accel(a);
            roll.correct(wrap(r - roll.angle), r_tilt);
            pitch.correct(p - pitch.angle, r_tilt);
            if let Some(m) = s.mag {
                let y = yaw_from_mag(m, roll.angle, pitch.angle);
                yaw.correct(wrap(y - yaw.angle), r_heading);
            }
        }
        roll.angle = wrap(roll.angle);
        pitch.angle = pitch
            .angle
            .clamp(-core::f64::consts::FRAC_PI_2, core::f64::consts::FRAC_PI_2);
        yaw.angle = wrap(yaw.angle);
        self.axes = Some([roll, pitch, yaw]);
        Ok(())
    }

    fn orientation_f64(&self) -> DQuat {
        self.axes
            .map_or(DQuat::IDENTITY, |[r, p, y]| quat(r.angle, p.angle, y.angle))
    }

    fn reset(&mut self) {
        self.axes = None;
    }

    fn is_initialised(&self) -> bool {
        self.axes.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support as ts;
    use super::*;

    fn make(mode: FusionMode) -> Box<dyn OrientationFilter> {
        Box::new(Kalman::new(mode))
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

    #[test]
    fn roll_bias_is_learned_from_a_biased_gyro_at_rest() {
        let mut f = Kalman::with_params(FusionMode::SixAxis, KalmanParams::CLASSIC);
        let q = DQuat::from_rotation_y(0.2);
        let bias = DVec3::new(0.02, 0.0, 0.0);
        for _ in 0..20_000 {
            f.update(bias, q.inverse() * ts::UP, None, 0.01).unwrap();
        }
        assert!((f.bias().x - bias.x).abs() < 0.002, "bias {}", f.bias());
    }
}
