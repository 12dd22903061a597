//! Running a filter over a trial and scoring it.

use crate::metrics::{Rmse, rmse};
use crate::trial::Trial;
use mocap_core::fusion::{FusionMode, OrientationFilter};
use mocap_core::glam::DQuat;

/// A filter's errors on one trial in both modes.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ModeErrors {
    /// Gyroscope + accelerometer (only `inclination` is meaningful).
    pub six: Rmse,
    /// Gyroscope + accelerometer + magnetometer.
    pub nine: Rmse,
}

impl ModeErrors {
    /// The errors for one mode.
    pub fn get(&self, mode: FusionMode) -> Rmse {
        match mode {
            FusionMode::SixAxis => self.six,
            FusionMode::NineAxis => self.nine,
        }
    }

    /// Mean over several trials' results.
    pub fn mean<'a>(items: impl IntoIterator<Item = &'a ModeErrors> + Clone) -> ModeErrors {
        ModeErrors {
            six: Rmse::mean(items.clone().into_iter().map(|m| &m.six)),
            nine: Rmse::mean(items.into_iter().map(|m| &m.nine)),
        }
    }
}

/// Feeds a whole trial to a fresh filter, from the first sample, and returns its orientation
/// after each sample (identity where it has not initialised yet). The magnetometer is passed
/// only to 9D filters. Samples the filter rejects keep the previous estimate.
pub fn run_filter(trial: &Trial, filter: &mut dyn OrientationFilter) -> Vec<DQuat> {
    let dt = trial.dt();
    let use_mag = filter.mode().uses_mag();
    (0..trial.len())
        .map(|i| {
            let mag = use_mag.then_some(trial.mag[i]);
            // A rejected sample (NaN in the recording) keeps the previous estimate.
            let _ = filter.update(trial.gyro[i], trial.accel[i], mag, dt);
            filter.orientation_f64()
        })
        .collect()
}

/// Runs the filter `make` builds in 6D and in 9D over a trial and scores both.
pub fn evaluate_trial(
    trial: &Trial,
    make: &dyn Fn(FusionMode) -> Box<dyn OrientationFilter>,
) -> ModeErrors {
    let score = |mode| {
        let mut filter = make(mode);
        let est = run_filter(trial, filter.as_mut());
        rmse(&est, &trial.reference, &trial.movement)
    };
    ModeErrors {
        six: score(FusionMode::SixAxis),
        nine: score(FusionMode::NineAxis),
    }
}
