//! What a sensor sends, independent of the wire format that carried it.
//!
//! Both protocols decode into [`DecodedSample`]: a [`SensorId`], optional sequence number
//! and device timestamp (binary protocol only), and a [`Payload`] in physical units (see
//! [`crate::frames`]): a fused orientation, raw inertial data, or a status report.

use core::fmt;
use glam::{Quat, Vec3};

/// Identifies one sensor on a link. On the wire it is one byte; by convention it is an
/// ASCII letter (`m` master, `s` slave, ...) in both protocols, so a sensor keeps its name
/// when switched between text and binary output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SensorId(pub u8);

impl SensorId {
    /// The id from an ASCII letter, e.g. `SensorId::from_char('m')`. `None` for anything else.
    pub fn from_char(c: char) -> Option<Self> {
        c.is_ascii_alphabetic().then_some(SensorId(c as u8))
    }
}

impl fmt::Display for SensorId {
    /// Letters print as themselves (`m`), other ids as `#<number>` (`#200`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_ascii_alphabetic() {
            write!(f, "{}", self.0 as char)
        } else {
            write!(f, "#{}", self.0)
        }
    }
}

/// Full-scale range of the MPU-6050 gyroscope (register `GYRO_CONFIG`, bits FS_SEL).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GyroRange {
    /// ±250 °/s, 131 LSB per °/s.
    Dps250,
    /// ±500 °/s, 65.5 LSB per °/s.
    Dps500,
    /// ±1000 °/s, 32.8 LSB per °/s.
    Dps1000,
    /// ±2000 °/s, 16.4 LSB per °/s (the firmware default: fast limbs exceed 1000 °/s).
    #[default]
    Dps2000,
}

impl GyroRange {
    /// All ranges, indexed by their 2-bit register code.
    pub const ALL: [GyroRange; 4] = [Self::Dps250, Self::Dps500, Self::Dps1000, Self::Dps2000];

    /// The 2-bit code (FS_SEL) used on the wire.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The range for a 2-bit code (higher bits ignored).
    pub fn from_code(code: u8) -> Self {
        Self::ALL[(code & 3) as usize]
    }

    /// Sensitivity in LSB per °/s, as in the MPU-6050 datasheet.
    pub fn lsb_per_dps(self) -> f32 {
        [131.0, 65.5, 32.8, 16.4][self as usize]
    }

    /// rad/s represented by one LSB.
    pub fn rad_per_s_per_lsb(self) -> f32 {
        (1.0 / self.lsb_per_dps()).to_radians()
    }

    /// Full-scale value in °/s.
    pub fn full_scale_dps(self) -> f32 {
        [250.0, 500.0, 1000.0, 2000.0][self as usize]
    }
}

/// Full-scale range of the MPU-6050 accelerometer (register `ACCEL_CONFIG`, bits AFS_SEL).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AccelRange {
    /// ±2 g, 16384 LSB per g.
    G2,
    /// ±4 g, 8192 LSB per g.
    G4,
    /// ±8 g, 4096 LSB per g.
    G8,
    /// ±16 g, 2048 LSB per g (the recommended setting: feet exceed 8 g in kicks).
    #[default]
    G16,
}

impl AccelRange {
    /// All ranges, indexed by their 2-bit register code.
    pub const ALL: [AccelRange; 4] = [Self::G2, Self::G4, Self::G8, Self::G16];

    /// The 2-bit code (AFS_SEL) used on the wire.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The range for a 2-bit code (higher bits ignored).
    pub fn from_code(code: u8) -> Self {
        Self::ALL[(code & 3) as usize]
    }

    /// Sensitivity in LSB per g.
    pub fn lsb_per_g(self) -> f32 {
        [16384.0, 8192.0, 4096.0, 2048.0][self as usize]
    }

    /// m/s² represented by one LSB.
    pub fn m_per_s2_per_lsb(self) -> f32 {
        crate::frames::GRAVITY / self.lsb_per_g()
    }
}

/// Magnetometer resolution on the wire: 0.1 µT per LSB (±3276.7 µT), whatever the chip.
pub const MAG_UT_PER_LSB: f32 = 0.1;

/// Raw inertial data in physical units, in the *sensor* frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RawImu {
    /// Angular rate, rad/s.
    pub gyro: Vec3,
    /// Specific force, m/s² (≈ +9.81 along the sensor's up axis at rest).
    pub accel: Vec3,
    /// Magnetic field, µT, for 9-axis sensors.
    pub mag: Option<Vec3>,
    /// Gyroscope full-scale range the values were quantised with.
    pub gyro_range: GyroRange,
    /// Accelerometer full-scale range the values were quantised with.
    pub accel_range: AccelRange,
}

/// A sensor's health report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Status {
    /// Battery voltage, mV (0 when not measured).
    pub battery_mv: u16,
    /// Bit flags (see docs/PROTOCOL.md).
    pub flags: u8,
}

/// The content of one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Payload {
    /// Fused orientation, unit quaternion `sensor → sensor-world (Z-up)`.
    Orientation(Quat),
    /// Raw gyro + accel (+ mag) for host-side fusion.
    Raw(RawImu),
    /// Battery and status.
    Status(Status),
}

/// One decoded sample, before the host stamps its receive time on it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DecodedSample {
    /// Which sensor sent it.
    pub sensor: SensorId,
    /// Per-sensor sequence number, wrapping at 256 (binary protocol).
    pub sequence: Option<u8>,
    /// Device clock at sampling time, µs, wrapping at 2³² (binary protocol).
    pub device_time_us: Option<u32>,
    /// The data.
    pub payload: Payload,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_ids_display_as_letters_or_numbers() {
        assert_eq!(SensorId::from_char('m').unwrap().to_string(), "m");
        assert_eq!(SensorId(200).to_string(), "#200");
        assert!(SensorId::from_char('1').is_none());
    }

    #[test]
    fn ranges_follow_the_datasheet() {
        assert_eq!(GyroRange::from_code(3), GyroRange::Dps2000);
        assert!((GyroRange::Dps250.rad_per_s_per_lsb() * 131.0 - 1f32.to_radians()).abs() < 1e-9);
        assert!((AccelRange::G8.m_per_s2_per_lsb() * 4096.0 - 9.80665).abs() < 1e-5);
        for r in AccelRange::ALL {
            assert_eq!(AccelRange::from_code(r.code()), r);
        }
    }
}
