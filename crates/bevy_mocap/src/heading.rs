//! Heading correction in the plugin: each actor's [`ActorHeading`] keeps every sensor's
//! heading consistent with the body over long sessions (see
//! [`mocap_core::solve::heading`] for the method and its limits). Required by
//! [`MocapActor`], on by default; set its settings' `mode` to
//! [`HeadingMode::Off`](mocap_core::solve::HeadingMode::Off) to turn it off.
//!
//! It runs inside [`crate::MocapSystems::Solve`], on the measured segments of every
//! solved step (at sensor rate, like root motion), and starts afresh when the actor is
//! calibrated or its heading is reset ([`CalibrationFinished`](crate::calibration::CalibrationFinished),
//! [`HeadingReset`](crate::calibration::HeadingReset)). Per-sensor corrections, rates and confidences are read with
//! [`ActorHeading::corrections`] (the demo's sensor panel shows them).

use crate::actor::MocapActor;
use crate::readings::SensorReadings;
use bevy_ecs::prelude::*;
use mocap_core::solve::{HeadingCorrection, HeadingCorrector, HeadingSettings};

/// An actor's heading corrector.
#[derive(Component, Clone, Debug)]
pub struct ActorHeading(pub HeadingCorrector);

impl Default for ActorHeading {
    /// A corrector for the default actor's skeleton with default settings; the plugin
    /// replaces it with one for the actor's own skeleton.
    fn default() -> Self {
        ActorHeading(HeadingCorrector::new(
            &MocapActor::default().skeleton,
            HeadingSettings::default(),
        ))
    }
}

impl ActorHeading {
    /// Every sensor's current correction.
    pub fn corrections(&self) -> impl Iterator<Item = HeadingCorrection> + '_ {
        self.0.corrections()
    }

    /// The settings (mode, window, …).
    pub fn settings(&self) -> &HeadingSettings {
        self.0.settings()
    }

    /// Changes the settings, keeping what was learned.
    pub fn set_settings(&mut self, settings: HeadingSettings) {
        self.0.set_settings(settings);
    }
}

impl crate::actor::FitToActor for ActorHeading {
    /// A corrector for the actor's skeleton, with the settings of the one it had.
    fn fit(actor: &MocapActor, existing: Option<&Self>) -> Self {
        let settings = existing.map_or_else(HeadingSettings::default, |h| *h.0.settings());
        ActorHeading(HeadingCorrector::new(&actor.skeleton, settings))
    }
}

/// `PostUpdate` ([`crate::MocapSystems::Solve`], before the actors are solved): a raw
/// sensor whose gyro clipped this frame (the frames of a [`GyroClipped`] burst) lost its
/// heading; the corrector of each actor it drives finds it again from the body over the
/// ten seconds after the burst ([`HeadingCorrector::heading_lost`]).
pub(crate) fn lose_clipped_headings(
    readings: Res<SensorReadings>,
    mut actors: Query<(&MocapActor, &mut ActorHeading)>,
) {
    for &key in readings.clipped_this_frame() {
        for (actor, mut heading) in &mut actors {
            let Some(calibration) = &actor.calibration else {
                continue;
            };
            if let Some(s) = calibration.sensors.iter().find(|s| s.key == key) {
                heading.0.heading_lost(s.joint);
            }
        }
    }
}

/// Observer of [`CalibrationFinished`](crate::calibration::CalibrationFinished): new frame corrections, new start.
pub(crate) fn restart_when_calibrated(
    finished: On<crate::calibration::CalibrationFinished>,
    mut actors: Query<&mut ActorHeading>,
) {
    if let Ok(mut heading) = actors.get_mut(finished.entity) {
        heading.0.reset();
    }
}

/// Observer of [`HeadingReset`](crate::calibration::HeadingReset): the headings were just set again.
pub(crate) fn restart_when_heading_reset(
    reset: On<crate::calibration::HeadingReset>,
    mut actors: Query<&mut ActorHeading>,
) {
    if let Ok(mut heading) = actors.get_mut(reset.entity) {
        heading.0.reset();
    }
}
