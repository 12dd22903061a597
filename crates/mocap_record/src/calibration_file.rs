//! Calibration files: an actor's [`Calibration`] as TOML, read back with its rotations
//! checked. Bevy-free so the plugin, the CLI and the fuzzers share one reader
//! (`bevy_mocap::calibration` re-exports it; saving stays there).
//!
//! ## Limits
//! A calibration file is at most [`MAX_CALIBRATION_BYTES`] and holds at most
//! [`MAX_SENSORS`](crate::sensor_map::MAX_SENSORS) sensors; every rotation must be a
//! finite unit quaternion (norm within 10⁻³ of 1).

use crate::sensor_map::{MAX_SENSORS, read_limited};
use mocap_core::glam::Quat;
use mocap_core::solve::Calibration;
use std::path::Path;

/// Largest calibration file read, bytes.
pub const MAX_CALIBRATION_BYTES: u64 = 1 << 20;

/// Why a calibration file could not be saved or loaded.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not a calibration.
    #[error("{path}: not a calibration file: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Nothing to save.
    #[error("the actor is not calibrated")]
    NotCalibrated,
}

/// Parses a calibration from TOML text (`path` only names it in errors); rejects more
/// than [`MAX_SENSORS`] sensors and rotations that are not finite unit quaternions.
pub fn parse_calibration(text: &str, path: &str) -> Result<Calibration, CalibrationFileError> {
    let format = |message: String| CalibrationFileError::Format {
        path: path.to_owned(),
        message,
    };
    let cal: Calibration = toml::from_str(text).map_err(|e| format(e.to_string()))?;
    if cal.sensors.len() > MAX_SENSORS {
        return Err(format(format!("more than {MAX_SENSORS} sensors")));
    }
    let unit = |q: Quat| q.is_finite() && (q.as_dquat().length() - 1.0).abs() < 1e-3;
    for s in &cal.sensors {
        if !unit(s.world_from_sensor_world) || !unit(s.sensor_to_bone) {
            return Err(format(format!("sensor {} has an invalid rotation", s.key)));
        }
    }
    Ok(cal)
}

/// Loads a calibration file (at most [`MAX_CALIBRATION_BYTES`]), as written by
/// `bevy_mocap::calibration::save_calibration`.
pub fn load_calibration(path: &Path) -> Result<Calibration, CalibrationFileError> {
    let name = path.display().to_string();
    let text =
        read_limited(path, MAX_CALIBRATION_BYTES).map_err(|source| CalibrationFileError::Io {
            path: name.clone(),
            source,
        })?;
    parse_calibration(&text, &name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::sample::SensorId;
    use mocap_core::skeleton::Joint;
    use mocap_core::solve::{CalibrationMethod, SensorCalibration, SensorKey};

    fn one(w: Quat) -> Calibration {
        Calibration {
            method: CalibrationMethod::TwoPose,
            sensors: vec![SensorCalibration {
                key: SensorKey {
                    link: 1,
                    id: SensorId(b'm'),
                },
                joint: Joint::Head,
                world_from_sensor_world: w,
                sensor_to_bone: Quat::from_rotation_x(0.3),
            }],
        }
    }

    #[test]
    fn written_calibrations_read_back_and_bad_ones_are_named() {
        let cal = one(Quat::from_rotation_y(1.0));
        let text = toml::to_string_pretty(&cal).unwrap();
        assert_eq!(parse_calibration(&text, "c.toml").unwrap(), cal);
        // A huge but finite quaternion: its f32 norm overflowed and compared as NaN.
        let huge = toml::to_string_pretty(&one(Quat::from_xyzw(1e20, 0.0, 0.0, 1e20))).unwrap();
        let e = parse_calibration(&huge, "c.toml").unwrap_err().to_string();
        assert!(e.contains("invalid rotation"), "{e}");
        let e = parse_calibration("method = 3", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.toml: not a calibration file"), "{e}");
    }

    #[test]
    fn the_fixture_reads() {
        // tests/fixtures/calibration.toml seeds the calibration fuzzer (fuzz/seed.sh).
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/calibration.toml"
        );
        let cal = load_calibration(Path::new(path)).unwrap();
        assert_eq!(cal.sensors.len(), 1);
        assert_eq!(cal.sensors[0].joint, Joint::Head);
        assert_eq!(cal.sensors[0].key.id, SensorId(b'm'));
    }

    #[test]
    fn files_over_the_limit_are_refused() {
        let dir = std::env::temp_dir().join(format!("mocap_cal_limit_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("big.toml");
        let mut text = toml::to_string_pretty(&one(Quat::IDENTITY)).unwrap();
        text.push_str(&"#".repeat(MAX_CALIBRATION_BYTES as usize));
        std::fs::write(&path, &text).unwrap();
        let e = load_calibration(&path).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.to_string().contains("larger than 1048576 bytes"), "{e}");
    }
}
