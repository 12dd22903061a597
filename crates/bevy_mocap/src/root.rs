//! Where an actor stands in the room: its root-motion solver ([`ActorRootMotion`]) and the
//! message that puts it back at a chosen spot ([`ResetActorPosition`]).
//!
//! Frames and units: actor space (the Bevy convention, right-handed, Y up; the floor is
//! `y = 0`; the actor faced +Z at calibration), metres. The solver itself is
//! [`mocap_core::solve::RootMotion`]; the plugin's solve step applies it to each frame's
//! solved body, which sets `ActorPose`'s `solved.pose.root_position`, and rigs move their
//! root bone with that (see [`crate::rig`]). The room's centre is `x = z = 0` when the
//! actor entity sits at the world origin.
//!
//! Every [`crate::actor::MocapActor`] gets an [`ActorRootMotion`] built for its own
//! skeleton; inserting a new `MocapActor` (another height) rebuilds it for that skeleton
//! and keeps where the actor stands and the solver's settings.

use crate::actor::MocapActor;
use bevy_ecs::prelude::*;
use mocap_core::solve::{FreeFallDetector, RootMotion, RootMotionSettings};

/// The actor's root-motion solver state (on the actor entity; required by
/// [`MocapActor`] in the plugin, built for the actor's skeleton when the actor is
/// inserted).
#[derive(Component, Clone, Debug)]
pub struct ActorRootMotion(pub RootMotion);

impl Default for ActorRootMotion {
    /// A solver for the default actor's skeleton ([`MocapActor::default`], 1.75 m) with
    /// default settings; the plugin replaces it with one for the actor's own skeleton.
    fn default() -> Self {
        ActorRootMotion(RootMotion::new(
            &MocapActor::default().skeleton,
            RootMotionSettings::default(),
        ))
    }
}

/// The actor's free-fall detector (on the actor entity; required by [`MocapActor`]): the
/// solve step feeds it the accelerometer samples of the actor's raw sensors
/// ([`crate::readings::SensorState::specific_forces`]), and the root-motion solver flies
/// the body while it reports free fall (a jump rises and lands under gravity). Without
/// raw sensors it reports nothing and the body keeps to the floor.
#[derive(Component, Clone, Debug, Default)]
pub struct ActorFreeFall(pub FreeFallDetector);

/// Puts an actor's hips above `(x, z)` of actor space (metres), keeping its height and
/// pose: "reset position" (the demo sends it with the room's centre, `0, 0`). Handled in
/// [`crate::MocapSystems::Solve`] before the frame is solved, so the frame it is sent in
/// already shows the actor there. A non-finite coordinate or an entity that is not an
/// actor is ignored (with a warning).
#[derive(Message, Clone, Copy, Debug, PartialEq)]
pub struct ResetActorPosition {
    /// The actor entity.
    pub actor: Entity,
    /// Actor-space x of the hips, metres.
    pub x: f32,
    /// Actor-space z of the hips, metres.
    pub z: f32,
}

/// `PostUpdate` ([`crate::MocapSystems::Solve`], before the solve): handles
/// [`ResetActorPosition`].
pub(crate) fn reset_actor_positions(
    mut resets: MessageReader<ResetActorPosition>,
    mut actors: Query<(
        &mut ActorRootMotion,
        Option<&mut crate::tilt::ActorAccelerationTilt>,
    )>,
) {
    for reset in resets.read() {
        if !(reset.x.is_finite() && reset.z.is_finite()) {
            bevy_log::warn!(
                "mocap: ignored a position reset of {} to a non-finite spot ({}, {})",
                reset.actor,
                reset.x,
                reset.z
            );
            continue;
        }
        match actors.get_mut(reset.actor) {
            Ok((mut root, tilt)) => {
                root.0.reset(reset.x, reset.z);
                // The sensors' spots jump with the body: not an acceleration.
                if let Some(mut tilt) = tilt {
                    tilt.tilt.reset();
                }
            }
            Err(_) => bevy_log::warn!(
                "mocap: ignored a position reset of {}: not an actor",
                reset.actor
            ),
        }
    }
}

impl crate::actor::FitToActor for ActorRootMotion {
    /// A solver for the actor's skeleton, with the settings and the horizontal position
    /// of the one it had.
    fn fit(actor: &MocapActor, existing: Option<&Self>) -> Self {
        let settings = existing.map_or_else(RootMotionSettings::default, |r| *r.0.settings());
        let mut fitted = RootMotion::new(&actor.skeleton, settings);
        if let Some(root) = existing {
            let at = root.0.root();
            fitted.reset(at.x, at.z);
        }
        ActorRootMotion(fitted)
    }
}

/// Observer of [`crate::CalibrationFinished`]: the calibration defines where the actor
/// stands: its hips are put above the origin of actor space (the floor is always
/// `y = 0`, the lowest point of the body).
pub(crate) fn stand_at_origin_when_calibrated(
    finished: On<crate::calibration::CalibrationFinished>,
    mut actors: Query<&mut ActorRootMotion>,
) {
    if let Ok(mut root) = actors.get_mut(finished.entity) {
        root.0.reset(0.0, 0.0);
    }
}
