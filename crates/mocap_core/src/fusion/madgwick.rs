//! Madgwick's gradient-descent filter (S. Madgwick, 2010), written in the sensor → ENU convention.
//!
//! The gyroscope is integrated as a quaternion. Each accelerometer (and, in 9D, magnetometer)
//! reading defines an objective: the squared distance between the measured direction and the
//! direction the current estimate predicts in the sensor frame. Its gradient with respect to a
//! small rotation of the sensor is `Σ predicted × measured`; the filter takes one normalised
//! descent step per sample, i.e. it adds the angular rate `−2β·ĝ` to the gyro reading, where `ĝ`
//! is the unit gradient. (Madgwick's quaternion-space step `β·∇f/|∇f|` is exactly this.)
//! The magnetic reference is re-derived from the estimate each sample (horizontal part to north,
//! vertical part kept), so the field's dip angle never fights the accelerometer.
//!
//! Frames and units: see [`crate::fusion`]; output sensor → earth (Z-up, ENU in 9D).

use super::{
    CheckedSample, FusionError, FusionMode, OrientationFilter, integrate_gyro,
    orientation_from_accel, orientation_from_accel_mag,
};
use glam::{DQuat, DVec3};

/// Tuning of [`Madgwick`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MadgwickParams {
    /// Gain β in rad/s: how fast the estimate is pulled towards the measurements.
    pub beta: f64,
}

impl MadgwickParams {
    /// β tuned on the 20 BROAD trials (see docs/FUSION.md): 6D prefers a smaller gain, since
    /// 9D's magnetometer term also has to hold the heading.
    pub fn tuned(mode: FusionMode) -> Self {
        match mode {
            FusionMode::SixAxis => MadgwickParams { beta: 0.02 },
            FusionMode::NineAxis => MadgwickParams { beta: 0.07 },
        }
    }
}

/// Madgwick's gradient-descent orientation filter.
#[derive(Clone, Debug)]
pub struct Madgwick {
    mode: FusionMode,
    params: MadgwickParams,
    q: Option<DQuat>,
}

impl Madgwick {
    /// A filter with the BROAD-tuned parameters ([`MadgwickParams::tuned`]).
    pub fn new(mode: FusionMode) -> Self {
        Self::with_params(mode, MadgwickParams::tuned(mode))
    }

    /// A filter with the given parameters.
    pub fn with_params(mode: FusionMode, params: MadgwickParams) -> Self {
        Madgwick {
            mode,
            params,
            q: None,
        }
    }
}

/// Gradient of the direction objectives with respect to a small sensor-frame rotation, for a
/// sensor → earth estimate `q`. Shared with [`super::mahony`], which feeds back its negative.
pub(crate) fn direction_gradient(q: DQuat, accel: DVec3, mag: Option<DVec3>) -> DVec3 {
    let inv = q.inverse();
    let up = accel.normalize();
    let mut g = (inv * DVec3::Z).cross(up);
    if let Some(m) = mag.and_then(DVec3::try_normalize) {
        let h = q * m;
        let reference = DVec3::new(0.0, h.x.hypot(h.y), h.z);
        g += (inv * reference).cross(m);
    }
    g
}

impl OrientationFilter for Madgwick {
    fn name(&self) -> &'static str {
        "madgwick"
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
        let mut omega = s.gyro;
        if let Some(dir) = s
            .accel
            .and_then(|a| direction_gradient(q, a, s.mag).try_normalize())
        {
            omega -= 2.0 * self.params.beta * dir;
        }
        self.q = Some(integrate_gyro(q, omega, s.dt));
        Ok(())
    }

    fn orientation_f64(&self) -> DQuat {
        self.q.unwrap_or(DQuat::IDENTITY)
    }

    fn reset(&mut self) {
        self.q = None;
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
        Box::new(Madgwick::new(mode))
    }

    #[test]
    fn static_sensor_converges() {
        ts::static_sensor_converges(make, 120.0);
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
    fn gradient_points_from_estimate_to_measurement() {
        // Estimate tilted +ε about x, sensor actually level: descent (−gradient) turns back about −x.
        let q = DQuat::from_rotation_x(0.1);
        let g = direction_gradient(q, DVec3::Z, None);
        assert!(g.x > 0.09 && g.y.abs() < 1e-12 && g.z.abs() < 1e-12, "{g}");
    }
}
