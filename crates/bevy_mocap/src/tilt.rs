//! Raw sensors' tilt from the body's own acceleration, taken back out in the plugin: each
//! actor's [`ActorAccelerationTilt`] follows the sites of its host-fused sensors through
//! the solved steps and turns their next readings back by the tilt that acceleration
//! gives the filter (see [`mocap_core::solve::tilt`] for the method). Required by
//! [`MocapActor`], on by default; set [`ActorAccelerationTilt::enabled`] to `false` to
//! turn it off.
//!
//! It runs inside [`crate::MocapSystems::Solve`] at sensor rate, like root motion and
//! heading correction, for the actor's raw sensors whose host filter it knows (the VQF,
//! [`mocap_core::fusion::FilterKind::accelerometer_time_constant`]; fused sensors send a
//! DMP's quaternions and are left as they are), and starts afresh when the actor is
//! calibrated, its position or its heading reset. An actor's recordings take it out the
//! same way (or not, with it off).

use crate::actor::MocapActor;
use bevy_ecs::prelude::*;
use mocap_core::fusion::FilterKind;
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::AccelerationTilt;

/// An actor's tilt compensation of its host-fused sensors.
#[derive(Component, Clone, Debug)]
pub struct ActorAccelerationTilt {
    /// Whether the tilt is taken out (default `true`).
    pub enabled: bool,
    pub(crate) tilt: AccelerationTilt,
}

impl ActorAccelerationTilt {
    /// For `skeleton`, on.
    pub fn for_skeleton(skeleton: &Skeleton) -> Self {
        let tau = FilterKind::Vqf
            .accelerometer_time_constant()
            .expect("the VQF low-passes its accelerometer");
        ActorAccelerationTilt {
            enabled: true,
            tilt: AccelerationTilt::new(skeleton, tau),
        }
    }

    /// The tilt the compensation takes out of `joint`'s sensor now (identity for a segment
    /// it does not follow).
    pub fn tilt(&self, joint: mocap_core::skeleton::Joint) -> mocap_core::glam::Quat {
        self.tilt.tilt(joint)
    }
}

impl Default for ActorAccelerationTilt {
    /// For the default actor's skeleton; the plugin replaces it with one for the actor's
    /// own skeleton.
    fn default() -> Self {
        Self::for_skeleton(&MocapActor::default().skeleton)
    }
}

impl crate::actor::FitToActor for ActorAccelerationTilt {
    /// Fitted to the actor's skeleton, keeping whether it is enabled.
    fn fit(actor: &MocapActor, existing: Option<&Self>) -> Self {
        ActorAccelerationTilt {
            enabled: existing.is_none_or(|t| t.enabled),
            ..ActorAccelerationTilt::for_skeleton(&actor.skeleton)
        }
    }
}

/// Observer of [`CalibrationFinished`](crate::calibration::CalibrationFinished): the
/// sensors' sites start over (so they do on a position reset,
/// [`crate::root::ResetActorPosition`], and on a heading reset, which turns the body and
/// with it what the low-pass holds).
pub(crate) fn restart_when_calibrated(
    finished: On<crate::calibration::CalibrationFinished>,
    mut actors: Query<&mut ActorAccelerationTilt>,
) {
    if let Ok(mut tilt) = actors.get_mut(finished.entity) {
        tilt.tilt.reset();
    }
}

/// Observer of [`HeadingReset`](crate::calibration::HeadingReset): the body was turned
/// about the vertical, and what the low-passes hold with it.
pub(crate) fn restart_when_heading_reset(
    reset: On<crate::calibration::HeadingReset>,
    mut actors: Query<&mut ActorAccelerationTilt>,
) {
    if let Ok(mut tilt) = actors.get_mut(reset.entity) {
        tilt.tilt.reset();
    }
}
