//! From sensor readings to a skeleton pose: sensor → bone mapping, pose capture,
//! calibration (frame corrections solved from held poses instead of hand-tuned), and
//! the body solver that fills unmeasured bones and applies the parent-inverse step.
//!
//! Bevy-free, so the plugin, the CLI recorder and tests share one implementation.
//!
//! ## Frames
//! Readings `Q` are `sensor → sensor-world` (Z-up, heading arbitrary per sensor).
//! Everything solved is in the Bevy world (Y up), with the actor facing +Z at calibration
//! (the canonical skeleton's facing, see [`crate::skeleton`]). Segment orientations are
//! `bone_to_world`; local rotations `bone_to_parent`.
//!
//! ## What the user does (two-pose calibration)
//! 1. Stand in a T-pose (arms straight out to the sides, palms down, feet together,
//!    looking ahead) and hold still through the countdown and one second of capture.
//! 2. Move into the **ski pose**: arms straight down at the sides, knees bent forward,
//!    torso and head leaning forward, heels slightly raised; hold still for one second.
//!    Exact angles do not matter: only the direction each segment turned.
//!
//! See [`calibrate`] for the method, [`session`] for the timed procedure and [`body`]
//! for how missing bones are filled; [`yaw_hold`] holds resting sensors' headings.

pub mod accuracy;
pub mod body;
pub mod calibrate;
mod capture;
pub mod contact;
pub mod flight;
pub mod heading;
mod map;
pub mod rig;
pub mod root;
pub mod session;
pub mod tilt;
pub mod yaw_hold;

pub use accuracy::AccuracyReport;
pub use body::{BodySolver, SolvedBody, fill_body, measure_segments, solve_body};
pub use calibrate::{
    Calibration, CalibrationMethod, SensorCalibration, calibrate_t_pose_only, calibrate_two_pose,
    reset_heading,
};
pub use capture::{PoseCapture, RobustPose, mean_rotation, median_rotation};
pub use contact::{
    ContactPoint, ContactPoints, FLOOR_PERCENTILE, lowest_point_height, motion_floor, percentile,
};
pub use flight::{BodyAcceleration, FreeFallDetector, Support};
pub use heading::{
    HeadingCorrection, HeadingCorrector, HeadingMode, HeadingSettings, UnknownHeadingMode,
};
pub use map::{BodyMap, BodyMapError, SensorBinding, SensorKey};
pub use rig::{RigBoneSpec, RigSkeleton, canonical_poses, drive_rig};
pub use root::{
    DEEP_KNEE_FROM_DEG, DEEP_KNEE_FULL_DEG, RootMotion, RootMotionMode, RootMotionSettings,
    UnknownRootMotion,
};
pub use session::{CalibrationPhase, CalibrationSession, CalibrationSettings, model_poses};
pub use tilt::AccelerationTilt;
pub use yaw_hold::YawHold;

use crate::skeleton::Joint;

fn missing_sensor(name: &str, key: &SensorKey, samples: usize, needed: usize) -> String {
    if samples == 0 {
        format!("sensor {name} ({key}) sent nothing during the capture: is it connected?")
    } else {
        format!(
            "sensor {name} ({key}) sent only {samples} samples during the capture, of the {needed} it needs: is its link slow or losing lines?"
        )
    }
}

/// Why a calibration failed; the message says what the user should do.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// A mapped sensor sent nothing (or too little) during a capture.
    #[error("{}", missing_sensor(name, key, *samples, *needed))]
    MissingSensor {
        /// The sensor's name.
        name: String,
        /// The sensor.
        key: SensorKey,
        /// Samples it did send.
        samples: usize,
        /// Samples a capture needs.
        needed: usize,
    },
    /// A sensor moved during a capture.
    #[error("sensor {name} moved {degrees:.1}° during the capture: hold still and try again")]
    Moved {
        /// The sensor's name.
        name: String,
        /// How far it strayed from its mean, degrees.
        degrees: f32,
    },
    /// A sensor hardly turned between the two poses.
    #[error(
        "sensor {name} turned only {degrees:.1}° between the poses: move fully into the second pose"
    )]
    NoTurn {
        /// The sensor's name.
        name: String,
        /// Its turn, degrees.
        degrees: f32,
    },
    /// A sensor turned about the vertical between the poses, which cannot resolve it.
    #[error(
        "sensor {name} turned about the vertical between the poses: do not twist; bend forward or lower the arms sideways"
    )]
    TurnedAboutVertical {
        /// The sensor's name.
        name: String,
    },
    /// The model's second pose does not turn this bone about a horizontal axis.
    #[error(
        "the second pose does not turn {joint} about a horizontal axis; it cannot calibrate a sensor there"
    )]
    PoseCannotResolve {
        /// The bone.
        joint: Joint,
    },
    /// A mapped bone is not part of the skeleton.
    #[error("{0} is not part of the skeleton")]
    NotInSkeleton(Joint),
    /// The person did not move into the second pose in time.
    #[error("no move into the second pose within {seconds:.0} s")]
    SecondPoseTimeout {
        /// How long was waited.
        seconds: f32,
    },
}
