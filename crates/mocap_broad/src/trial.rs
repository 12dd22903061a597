//! Loading one BROAD trial from its MATLAB v5 `.mat` file.
//!
//! Variables (see the dataset's README): `imu_gyr` (rad/s), `imu_acc` (m/s²), `imu_mag` (µT),
//! all N×3 in the IMU's sensor frame; `opt_quat` N×4 `[w, x, y, z]`, the optical reference
//! orientation sensor → ENU, NaN where markers were lost; `movement` N×1, 1 during the movement
//! phase; `sampling_rate` (Hz). Matrices are column-major, as MATLAB stores them.

use crate::mat_limits::{MAX_FILE_BYTES, normalise};
use glam::{DQuat, DVec3};
use matfile::{MatFile, NumericData};
use mocap_core::glam;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Why a trial could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The file could not be opened or read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The file is not a readable MATLAB v5 file.
    #[error("{path}: not a readable MATLAB v5 file ({reason})")]
    Mat {
        /// The file.
        path: PathBuf,
        /// The reader's message.
        reason: String,
    },
    /// A variable is missing, has the wrong type or shape.
    #[error("{path}: variable `{name}`: {problem}")]
    Variable {
        /// The file.
        path: PathBuf,
        /// The variable.
        name: &'static str,
        /// What is wrong with it.
        problem: String,
    },
}

/// One recorded trial.
#[derive(Clone, Debug)]
pub struct Trial {
    /// File stem, e.g. `01_undisturbed_slow_rotation_A`.
    pub name: String,
    /// Sampling rate, Hz.
    pub rate_hz: f64,
    /// Gyroscope, rad/s, sensor frame.
    pub gyro: Vec<DVec3>,
    /// Accelerometer, m/s², sensor frame.
    pub accel: Vec<DVec3>,
    /// Magnetometer, µT, sensor frame.
    pub mag: Vec<DVec3>,
    /// Reference orientation sensor → ENU; `None` where the optical system lost the markers.
    pub reference: Vec<Option<DQuat>>,
    /// Whether each sample belongs to the movement phase (where errors are evaluated).
    pub movement: Vec<bool>,
}

impl Trial {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.gyro.len()
    }

    /// Whether the trial has no samples.
    pub fn is_empty(&self) -> bool {
        self.gyro.is_empty()
    }

    /// Sampling interval, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Reads a trial file (at most [`MAX_FILE_BYTES`] bytes, see [`crate::mat_limits`]).
    pub fn load(path: &Path) -> Result<Trial, TrialError> {
        let io = |source| TrialError::Io {
            path: path.to_owned(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut bytes = Vec::new();
        file.take(MAX_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        Self::parse(path, &bytes)
    }

    /// Reads a trial from the bytes of its `.mat` file; `path` names it in errors and
    /// gives [`Trial::name`]. The file's sizes are checked before it is parsed
    /// ([`crate::mat_limits`]).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Trial, TrialError> {
        let mat_error = |reason: String| TrialError::Mat {
            path: path.to_owned(),
            reason,
        };
        let checked = normalise(bytes).map_err(mat_error)?;
        let mat = MatFile::parse(&checked[..]).map_err(|e| mat_error(e.to_string()))?;
        let var = |name: &'static str, problem: String| TrialError::Variable {
            path: path.to_owned(),
            name,
            problem,
        };
        // Reads a numeric variable as (rows, cols, column-major f64 values).
        let read = |name: &'static str| -> Result<(usize, usize, Vec<f64>), TrialError> {
            let array = mat
                .find_by_name(name)
                .ok_or_else(|| var(name, "missing".into()))?;
            let size = array.size();
            if size.len() != 2 {
                return Err(var(name, format!("expected a matrix, got size {size:?}")));
            }
            let values: Vec<f64> = match array.data() {
                NumericData::Double { real, .. } => real.clone(),
                NumericData::Single { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
                NumericData::UInt8 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
                NumericData::Int32 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
                other => {
                    return Err(var(name, format!("unsupported element type {other:?}")));
                }
            };
            // matfile checks the element count against the dimensions; check anyway, so
            // indexing below can never go out of bounds.
            if size[0].checked_mul(size[1]) != Some(values.len()) {
                return Err(var(
                    name,
                    format!(
                        "{}×{} matrix holds {} values",
                        size[0],
                        size[1],
                        values.len()
                    ),
                ));
            }
            Ok((size[0], size[1], values))
        };
        let (_, _, rate) = read("sampling_rate")?;
        let rate_hz = match rate.as_slice() {
            [r] if r.is_finite() && *r > 0.0 => *r,
            _ => {
                return Err(var(
                    "sampling_rate",
                    format!("expected one positive number, got {rate:?}"),
                ));
            }
        };
        let vectors = |name: &'static str| -> Result<Vec<DVec3>, TrialError> {
            let (rows, cols, v) = read(name)?;
            if cols != 3 {
                return Err(var(name, format!("expected N×3, got {rows}×{cols}")));
            }
            Ok((0..rows)
                .map(|i| DVec3::new(v[i], v[i + rows], v[i + 2 * rows]))
                .collect())
        };
        let gyro = vectors("imu_gyr")?;
        let accel = vectors("imu_acc")?;
        let mag = vectors("imu_mag")?;
        let n = gyro.len();
        let (rows, cols, q) = read("opt_quat")?;
        if cols != 4 || rows != n {
            return Err(var(
                "opt_quat",
                format!("expected {n}×4, got {rows}×{cols}"),
            ));
        }
        let reference = (0..n)
            .map(|i| {
                let (w, x, y, z) = (q[i], q[i + n], q[i + 2 * n], q[i + 3 * n]);
                let q = DQuat::from_xyzw(x, y, z, w);
                (q.is_finite() && q.length() > 0.5).then(|| q.normalize())
            })
            .collect();
        let (rows, cols, m) = read("movement")?;
        if rows.checked_mul(cols) != Some(n) {
            return Err(var(
                "movement",
                format!("expected {n} values, got {rows}×{cols}"),
            ));
        }
        let movement = m.iter().map(|&v| v != 0.0).collect();
        if accel.len() != n || mag.len() != n {
            return Err(var(
                "imu_acc",
                format!(
                    "lengths differ: gyro {n}, acc {}, mag {}",
                    accel.len(),
                    mag.len()
                ),
            ));
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Trial {
            name,
            rate_hz,
            gyro,
            accel,
            mag,
            reference,
            movement,
        })
    }
}

/// The `.mat` files in a directory, sorted by name (BROAD's trial numbering).
pub fn trial_files(dir: &Path) -> Result<Vec<PathBuf>, TrialError> {
    let io = |source| TrialError::Io {
        path: dir.to_owned(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("mat")))
        .collect();
    files.sort();
    Ok(files)
}
