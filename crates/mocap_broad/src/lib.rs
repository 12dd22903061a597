//! # mocap_broad
//!
//! Measures bevy_mocap's orientation filters ([`mocap_core::fusion`]) against the optical ground
//! truth of BROAD, the Berlin Robust Orientation Estimation Assessment Dataset (Laidig, Caruso,
//! Cereatti, Seel, *Data* 2021), with the dataset's own error definitions:
//!
//! * error quaternion `q_err = q_est ⊗ q_ref⁻¹` (expressed in the earth frame), both sensor → ENU;
//! * total error `2·acos|w|`, heading error `2·atan(|z|/|w|)`, inclination error
//!   `2·acos(√(w² + z²))`;
//! * each an RMS in degrees over the trial's movement phase, skipping samples whose reference
//!   is NaN; trial results are then averaged over trials.
//!
//! As in the dataset's reference evaluation code, no heading offset is removed: a 9D estimate is
//! compared directly, and for a 6D estimate (arbitrary heading) only the inclination error is
//! meaningful, although total and heading are reported too.
//!
//! Every filter is started from the trial's first sample and fed every sample with
//! `dt = 1 / sampling_rate`.

pub mod evaluate;
pub mod mat_limits;
pub mod metrics;
pub mod trial;

pub use evaluate::{ModeErrors, evaluate_trial, run_filter};
pub use metrics::{Rmse, rmse};
pub use trial::{Trial, TrialError, trial_files};
