//! Error models of the simulated sensors, with MPU-6050-level defaults.
//!
//! Figures (InvenSense MPU-6000/6050 product specification rev. 3.4, typical values),
//! and what we use:
//!
//! | quantity | datasheet | default here |
//! |---|---|---|
//! | gyro rate noise density | 0.005 °/s/√Hz | white noise σ = 0.005 °/s/√Hz · √(rate/2) (≈ 0.035 °/s at 100 Hz) |
//! | gyro zero-rate offset | ±20 °/s uncalibrated | ±1 °/s per axis left after the offset calibration sketch |
//! | gyro bias drift | (not specified) | random walk 0.002 °/s/√s |
//! | gyro sensitivity tolerance | ±3 % | scale error uniform ±1 % per axis after calibration |
//! | accel noise density | 400 µg/√Hz | σ = 400 µg/√Hz · √(rate/2) (≈ 0.028 m/s² at 100 Hz) |
//! | accel zero-g offset | ±80 mg (x, y), ±150 mg (z) uncalibrated | ±20 mg per axis after calibration |
//! | quantisation | 16 bit at the full-scale range | ±2000 °/s (0.061 °/s/LSB), ±16 g (4.9 mg/LSB): kicks in dance clips exceed 8 g at the feet |
//! | DMP (fused) orientation | – | white noise 0.3° (rotation vector σ), heading offset uniform in ±180°, yaw drift 2 °/min (per sensor 0.5–1× that, random sign) |
//! | magnetometer (optional, e.g. an added HMC5883L/AK8963) | – | 50 µT field, 65° dip (central Europe), noise 0.3 µT |
//!
//! [`ImuErrors::none`] turns every error off, for consistency tests.

use crate::sample::{AccelRange, GyroRange};

/// Error parameters of the simulated sensors. Angles in degrees (as datasheets give
/// them), everything else in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuErrors {
    /// Gyro white-noise density, °/s/√Hz.
    pub gyro_noise_density_dps: f32,
    /// Half-width of the uniform initial gyro bias per axis, °/s.
    pub gyro_bias_dps: f32,
    /// Gyro bias random walk, °/s/√s.
    pub gyro_bias_walk_dps: f32,
    /// Half-width of the uniform gyro scale error per axis (0.01 = 1 %).
    pub gyro_scale_error: f32,
    /// Accelerometer white-noise density, m/s²/√Hz.
    pub accel_noise_density: f32,
    /// Half-width of the uniform accelerometer bias per axis, m/s².
    pub accel_bias: f32,
    /// Fused-mode orientation white noise, degrees (σ of each rotation-vector component).
    pub fused_noise_deg: f32,
    /// Fused-mode heading drift, °/min (each sensor gets 0.5–1× this with a random sign).
    pub yaw_drift_deg_per_min: f32,
    /// Fused-mode heading offsets are uniform in ± this, degrees (180 = fully arbitrary).
    pub heading_offset_deg: f32,
    /// Magnetometer noise σ, µT.
    pub mag_noise_ut: f32,
    /// Gyro full-scale range used for quantisation.
    pub gyro_range: GyroRange,
    /// Accelerometer full-scale range used for quantisation.
    pub accel_range: AccelRange,
}

impl Default for ImuErrors {
    fn default() -> Self {
        ImuErrors {
            gyro_noise_density_dps: 0.005,
            gyro_bias_dps: 1.0,
            gyro_bias_walk_dps: 0.002,
            gyro_scale_error: 0.01,
            accel_noise_density: 400e-6 * crate::frames::GRAVITY,
            accel_bias: 0.020 * crate::frames::GRAVITY,
            fused_noise_deg: 0.3,
            yaw_drift_deg_per_min: 2.0,
            heading_offset_deg: 180.0,
            mag_noise_ut: 0.3,
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G16,
        }
    }
}

impl ImuErrors {
    /// No noise, bias, scale error, drift or heading offset (quantisation still applies
    /// when samples go through a wire protocol).
    pub fn none() -> Self {
        ImuErrors {
            gyro_noise_density_dps: 0.0,
            gyro_bias_dps: 0.0,
            gyro_bias_walk_dps: 0.0,
            gyro_scale_error: 0.0,
            accel_noise_density: 0.0,
            accel_bias: 0.0,
            fused_noise_deg: 0.0,
            yaw_drift_deg_per_min: 0.0,
            heading_offset_deg: 0.0,
            mag_noise_ut: 0.0,
            ..ImuErrors::default()
        }
    }

    /// The defaults without yaw drift (what the plugin's accuracy tests use).
    pub fn without_drift(self) -> Self {
        ImuErrors {
            yaw_drift_deg_per_min: 0.0,
            ..self
        }
    }
}

/// Earth's magnetic field for the optional magnetometer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagneticField {
    /// Total intensity, µT.
    pub intensity_ut: f32,
    /// Dip (inclination) below the horizon, degrees.
    pub dip_deg: f32,
}

impl Default for MagneticField {
    fn default() -> Self {
        MagneticField {
            intensity_ut: 50.0,
            dip_deg: 65.0,
        }
    }
}

impl MagneticField {
    /// The field in the Bevy world (Y up, north = −Z), µT.
    pub fn world_vector(&self) -> glam::Vec3 {
        let (s, c) = self.dip_deg.to_radians().sin_cos();
        glam::Vec3::new(0.0, -s, -c) * self.intensity_ut
    }
}
