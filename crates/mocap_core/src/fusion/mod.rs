//! Host-side orientation estimation from raw gyroscope, accelerometer and magnetometer samples.
//!
//! Every filter implements [`OrientationFilter`]: it is fed one sample at a time, in timestamp
//! order, together with the time step since the previous sample, and it reports the sensor's
//! orientation. One filter instance belongs to exactly one sensor.
//!
//! ## Frames and units
//! * Inputs are in the **sensor** frame: angular rate in rad/s, specific force in m/s² (reads
//!   about +9.81 m/s² *up* at rest, see [`crate::frames`]), magnetic field in µT (any unit works:
//!   filters only use its direction), time step `dt` in seconds.
//! * [`OrientationFilter::orientation`] is the unit quaternion **sensor → earth**
//!   (`v_earth = q * v_sensor`). The earth frame is right-handed and **Z-up**:
//!   * [`FusionMode::NineAxis`] (9D): **ENU**, x east, y (magnetic) north, z up.
//!   * [`FusionMode::SixAxis`] (6D): z up, heading arbitrary; it starts at the heading the
//!     first sample implies (sensor x axis projected on the horizontal plane points to earth
//!     +x) and then drifts with the gyroscope's vertical bias, since heading is unobservable.
//!
//! ## Robustness
//! A sample with a NaN or infinite component, or a `dt` that is not a positive finite number,
//! is rejected with a [`FusionError`] and leaves the filter state untouched. A zero
//! accelerometer reading (free fall) or a zero magnetometer reading only skips that sensor's
//! correction. In 9D mode a missing magnetometer reading (`None`) makes that sample a 6D update,
//! so a magnetometer sampled more slowly than the gyroscope is fine.
//!
//! ## Filters
//! | name | type | idea |
//! |---|---|---|
//! | `complementary` | [`complementary::Complementary`] | the thesis' baseline: roll/pitch(/yaw) angles, gyro rates blended with accelerometer (and magnetometer) angles |
//! | `kalman` | [`kalman::Kalman`] | the thesis' baseline: one two-state Kalman filter (angle, gyro bias) per Euler angle |
//! | `madgwick` | [`madgwick::Madgwick`] | gradient-descent correction of a quaternion (Madgwick 2010) |
//! | `mahony` | [`mahony::Mahony`] | nonlinear complementary filter with PI feedback on the gyro (Mahony 2008) |
//! | `vqf` | [`vqf::Vqf`] | our implementation of the VQF method (Laidig & Seel 2023): quasi-inertial low-pass inclination correction, rest and motion bias estimation, magnetic disturbance rejection |
//!
//! [`FilterKind`] names them for configuration (`--filter NAME` in the CLI). [`HostFusion`]
//! ([`host`]) keeps one filter per raw sensor of a body and passes fused sensors through.

pub mod complementary;
mod euler;
mod fastmath;
pub mod host;
mod init;
pub mod kalman;
mod lowpass;
pub mod madgwick;
pub mod mahony;
pub mod smoothing;
pub mod vqf;

use core::fmt;
use glam::{DQuat, DVec3, Quat, Vec3};

pub use host::{HostFusion, filter_for, gyro_clipped};
pub use init::{orientation_from_accel, orientation_from_accel_mag};

/// Whether a filter uses the magnetometer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FusionMode {
    /// Gyroscope + accelerometer ("6D"): inclination is absolute, heading is relative.
    SixAxis,
    /// Gyroscope + accelerometer + magnetometer ("9D"): orientation relative to ENU.
    NineAxis,
}

impl FusionMode {
    /// Both modes, 6D first.
    pub const ALL: [FusionMode; 2] = [FusionMode::SixAxis, FusionMode::NineAxis];

    /// Short name: `"6d"` or `"9d"`.
    pub fn name(self) -> &'static str {
        match self {
            FusionMode::SixAxis => "6d",
            FusionMode::NineAxis => "9d",
        }
    }

    /// Whether magnetometer readings are used.
    pub fn uses_mag(self) -> bool {
        self == FusionMode::NineAxis
    }
}

/// Why a sample was rejected. The filter state is unchanged after any of these.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum FusionError {
    /// A reading had a NaN or infinite component.
    #[error("{sensor} reading is not finite: {value:?}")]
    NonFinite {
        /// `"gyroscope"`, `"accelerometer"` or `"magnetometer"`.
        sensor: &'static str,
        /// The offending reading.
        value: [f64; 3],
    },
    /// The time step was zero, negative, NaN or infinite.
    #[error("time step must be a positive finite number of seconds, got {0}")]
    BadTimeStep(f64),
}

/// A checked sample, as filters consume it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheckedSample {
    /// Angular rate, rad/s, sensor frame.
    pub gyro: DVec3,
    /// Specific force, m/s², sensor frame; `None` if it was zero (free fall).
    pub accel: Option<DVec3>,
    /// Magnetic field, sensor frame; `None` if absent, zero, or not used in this mode.
    pub mag: Option<DVec3>,
    /// Time since the previous sample, s (> 0).
    pub dt: f64,
}

impl CheckedSample {
    /// Validates a raw sample. `use_mag` drops the magnetometer (and skips checking it) for 6D filters.
    pub fn new(
        gyro: DVec3,
        accel: DVec3,
        mag: Option<DVec3>,
        dt: f64,
        use_mag: bool,
    ) -> Result<Self, FusionError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FusionError::BadTimeStep(dt));
        }
        let finite = |sensor, v: DVec3| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(FusionError::NonFinite {
                    sensor,
                    value: v.to_array(),
                })
            }
        };
        let gyro = finite("gyroscope", gyro)?;
        let accel = finite("accelerometer", accel)?;
        let mag = match mag {
            Some(m) if use_mag => Some(finite("magnetometer", m)?),
            _ => None,
        };
        let nonzero = |v: DVec3| (v.length_squared() > 1e-20).then_some(v);
        Ok(CheckedSample {
            gyro,
            accel: nonzero(accel),
            mag: mag.and_then(nonzero),
            dt,
        })
    }
}

/// An orientation filter for one sensor. Feed it every sample, in timestamp order.
pub trait OrientationFilter: Send {
    /// The filter's name as [`FilterKind::name`] spells it.
    fn name(&self) -> &'static str;

    /// Whether the filter uses the magnetometer.
    fn mode(&self) -> FusionMode;

    /// Processes one sample: `gyro` rad/s, `accel` m/s², optional `mag` (µT), `dt` seconds since
    /// the previous sample (for the very first sample: the nominal sampling interval).
    ///
    /// The first accepted sample initialises the orientation from the accelerometer (and the
    /// magnetometer in 9D mode). Rejected samples leave the state unchanged.
    fn update(
        &mut self,
        gyro: DVec3,
        accel: DVec3,
        mag: Option<DVec3>,
        dt: f64,
    ) -> Result<(), FusionError>;

    /// Current orientation, sensor → earth (Z-up; ENU in 9D mode), double precision.
    fn orientation_f64(&self) -> DQuat;

    /// Forgets everything: the next sample initialises the filter again.
    fn reset(&mut self);

    /// The next sample's gyro reached its full-scale range: the filter's orientation is
    /// off by the turn the gyro did not measure. A filter that can level itself again
    /// faster than it usually corrects does so; the default does nothing.
    fn gyro_clipped(&mut self) {}

    /// Whether a sample has initialised the orientation yet.
    fn is_initialised(&self) -> bool;

    /// Current orientation, sensor → earth (Z-up; ENU in 9D mode), as glam/Bevy's `Quat`.
    fn orientation(&self) -> Quat {
        self.orientation_f64().as_quat()
    }

    /// [`OrientationFilter::update`] with single-precision readings, e.g. from
    /// [`crate::RawImu`].
    fn update_f32(
        &mut self,
        gyro: Vec3,
        accel: Vec3,
        mag: Option<Vec3>,
        dt: f32,
    ) -> Result<(), FusionError> {
        self.update(
            gyro.as_dvec3(),
            accel.as_dvec3(),
            mag.map(Vec3::as_dvec3),
            f64::from(dt),
        )
    }
}

/// The filters this crate provides, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FilterKind {
    /// [`complementary::Complementary`].
    Complementary,
    /// [`kalman::Kalman`].
    Kalman,
    /// [`madgwick::Madgwick`].
    Madgwick,
    /// [`mahony::Mahony`].
    Mahony,
    /// [`vqf::Vqf`], the most accurate.
    #[default]
    Vqf,
}

impl FilterKind {
    /// Every filter, baselines first.
    pub const ALL: [FilterKind; 5] = [
        FilterKind::Complementary,
        FilterKind::Kalman,
        FilterKind::Madgwick,
        FilterKind::Mahony,
        FilterKind::Vqf,
    ];

    /// The name used in configuration and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Complementary => "complementary",
            FilterKind::Kalman => "kalman",
            FilterKind::Madgwick => "madgwick",
            FilterKind::Mahony => "mahony",
            FilterKind::Vqf => "vqf",
        }
    }

    /// The kind for a name (case-insensitive), `None` if unknown.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(name))
    }

    /// A new filter of this kind with its default (BROAD-tuned) parameters.
    pub fn build(self, mode: FusionMode) -> Box<dyn OrientationFilter> {
        match self {
            FilterKind::Complementary => Box::new(complementary::Complementary::new(mode)),
            FilterKind::Kalman => Box::new(kalman::Kalman::new(mode)),
            FilterKind::Madgwick => Box::new(madgwick::Madgwick::new(mode)),
            FilterKind::Mahony => Box::new(mahony::Mahony::new(mode)),
            FilterKind::Vqf => Box::new(vqf::Vqf::new(mode)),
        }
    }
}

impl FilterKind {
    /// The time constant of the accelerometer low-pass whose output the filter takes for
    /// "up", seconds, in its body-worn tuning ([`FilterKind::build_body_worn`]): what
    /// [`crate::solve::AccelerationTilt`] needs to undo the tilt the body's own
    /// acceleration gives it. `None` for filters that do not work that way.
    pub fn accelerometer_time_constant(self) -> Option<f64> {
        match self {
            FilterKind::Vqf => Some(vqf::VqfParams::body_worn().tau_acc),
            _ => None,
        }
    }

    /// A new filter of this kind tuned for sensors worn on the body (host fusion of a
    /// suit): VQF with [`vqf::VqfParams::body_worn`], the others as [`FilterKind::build`].
    pub fn build_body_worn(self, mode: FusionMode) -> Box<dyn OrientationFilter> {
        match self {
            FilterKind::Vqf => Box::new(vqf::Vqf::with_params(mode, vqf::VqfParams::body_worn())),
            other => other.build(mode),
        }
    }
}

impl fmt::Display for FilterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Integrates a body angular rate over `dt`: `q ⊗ exp(ω·dt/2)`, renormalised.
pub(crate) fn integrate_gyro(q: DQuat, omega: DVec3, dt: f64) -> DQuat {
    let angle = omega.length() * dt;
    if angle < 1e-12 {
        return q;
    }
    (q * DQuat::from_axis_angle(omega / omega.length(), angle)).normalize()
}

#[cfg(test)]
pub(crate) mod test_support;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in FilterKind::ALL {
            assert_eq!(FilterKind::from_name(k.name()), Some(k));
            assert_eq!(FilterKind::from_name(&k.name().to_uppercase()), Some(k));
            assert_eq!(k.build(FusionMode::SixAxis).name(), k.name());
        }
        assert_eq!(FilterKind::from_name("ekf"), None);
    }

    #[test]
    fn bad_samples_are_named() {
        let e = CheckedSample::new(DVec3::X, DVec3::Z, None, 0.0, false).unwrap_err();
        assert_eq!(e, FusionError::BadTimeStep(0.0));
        let e = CheckedSample::new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::Z, None, 0.01, false)
            .unwrap_err();
        assert!(e.to_string().contains("gyroscope"));
        // A bad magnetometer only matters when it is used.
        let m = Some(DVec3::splat(f64::INFINITY));
        assert!(CheckedSample::new(DVec3::X, DVec3::Z, m, 0.01, false).is_ok());
        assert!(CheckedSample::new(DVec3::X, DVec3::Z, m, 0.01, true).is_err());
        let s = CheckedSample::new(DVec3::X, DVec3::ZERO, Some(DVec3::ZERO), 0.01, true).unwrap();
        assert_eq!((s.accel, s.mag), (None, None));
    }
}
