//! Calibration in the app: messages to start it or reset heading, observer events for
//! its outcome, and saving/loading an actor's calibration.
//!
//! Send [`StartCalibration`] (what the demo's UI and keyboard shortcut do); the actor gets
//! a [`CalibrationInProgress`] component showing the current phase (countdown, hold the
//! T-pose, move into the ski pose, hold it) and, at the end, [`CalibrationFinished`] or
//! [`CalibrationFailed`] (with a typed [`CalibrationFailure`] whose message says what to
//! do) is triggered on it. Every outcome is both an entity event on the actor (for
//! observers) and a message of the same type (for systems reading a stream). The procedure and
//! its math are in [`mocap_core::solve`]. Calibration files are read by
//! [`mocap_record::calibration_file`] (re-exported here, with its limits).

use crate::actor::MocapActor;
use crate::readings::{SensorReadings, SensorSample};
use bevy_ecs::prelude::*;
use bevy_log::{info, warn};
use mocap_core::solve::{
    Calibration, CalibrationMethod, CalibrationPhase, CalibrationSession, reset_heading,
};
use std::path::Path;

/// Starts the calibration procedure of an actor (restarts it if one is running).
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct StartCalibration {
    /// The actor.
    pub actor: Entity,
}

/// Re-aligns every sensor's heading without a full calibration: the person stands
/// upright facing forward (T-pose or arms down) when this is sent.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct ResetHeading {
    /// The actor.
    pub actor: Entity,
}

/// Triggered on an actor when its calibration starts.
#[derive(EntityEvent, Message, Clone, Copy, Debug)]
pub struct CalibrationStarted {
    /// The actor.
    pub entity: Entity,
}

/// Triggered on an actor when its calibration succeeded.
#[derive(EntityEvent, Message, Clone, Copy, Debug)]
pub struct CalibrationFinished {
    /// The actor.
    pub entity: Entity,
    /// How it was made.
    pub method: CalibrationMethod,
}

/// Triggered on an actor when its calibration failed; the previous calibration is kept.
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct CalibrationFailed {
    /// The actor.
    pub entity: Entity,
    /// What went wrong; its message says what to do.
    pub error: CalibrationFailure,
}

/// Why a calibration or heading reset failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CalibrationFailure {
    /// None of the actor's sensors has reported.
    #[error("no sensor of this actor has sent data yet: check the connections")]
    NoData,
    /// A heading reset was asked of an actor without a calibration.
    #[error("heading reset needs a calibration first")]
    NotCalibrated,
    /// The actor's sensor map names a bone or a sensor twice ([`mocap_core::solve::BodyMap::validate`]).
    #[error("the actor's sensor map cannot work: {0}")]
    InvalidMap(#[from] mocap_core::solve::BodyMapError),
    /// The procedure's captures did not make a calibration.
    #[error(transparent)]
    Procedure(#[from] mocap_core::solve::CalibrationError),
}

/// Triggered on an actor after a heading reset.
#[derive(EntityEvent, Message, Clone, Copy, Debug)]
pub struct HeadingReset {
    /// The actor.
    pub entity: Entity,
    /// How many sensors were re-aligned.
    pub sensors: usize,
}

/// Present on an actor while its calibration runs.
#[derive(Component, Debug)]
pub struct CalibrationInProgress {
    session: CalibrationSession,
    clock: f64,
}

impl CalibrationInProgress {
    /// The current phase, for a UI.
    pub fn phase(&self) -> CalibrationPhase {
        self.session.phase(self.clock)
    }
}

/// Handles [`StartCalibration`] and [`ResetHeading`], then advances running calibrations
/// (one system: the plugin's per-frame cost is mostly per-system overhead).
pub(crate) fn calibrate(
    mut commands: Commands,
    mut starts: MessageReader<StartCalibration>,
    mut resets: MessageReader<ResetHeading>,
    mut actors: ActorQuery,
    samples: MessageReader<SensorSample>,
    readings: Res<SensorReadings>,
    links: Option<ResMut<crate::ingest::MocapLinks>>,
) {
    let started = handle_requests(
        &mut commands,
        &mut starts,
        &mut resets,
        &mut actors,
        &readings,
    );
    if started && let Some(mut links) = links {
        links.call_for_calibration();
    }
    run_calibrations(&mut commands, samples, &mut actors, &readings);
}

type ActorQuery<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static mut MocapActor,
        Option<&'static mut CalibrationInProgress>,
    ),
>;

fn handle_requests(
    commands: &mut Commands,
    starts: &mut MessageReader<StartCalibration>,
    resets: &mut MessageReader<ResetHeading>,
    actors: &mut ActorQuery,
    readings: &SensorReadings,
) -> bool {
    let fail = |commands: &mut Commands, entity, error| {
        crate::announce(commands, CalibrationFailed { entity, error });
    };
    let mut started = false;
    for StartCalibration { actor: entity } in starts.read().copied() {
        let Ok((_, actor, _)) = actors.get(entity) else {
            warn!("mocap: StartCalibration for {entity}, which is not a MocapActor");
            continue;
        };
        if let Err(e) = actor.map.validate() {
            warn!("mocap: calibration of {entity} not started: its sensor map cannot work: {e}");
            fail(commands, entity, e.into());
            continue;
        }
        let Some(clock) = actor.clock(readings) else {
            fail(commands, entity, CalibrationFailure::NoData);
            continue;
        };
        let (t, ski) = actor.model_poses();
        let session =
            CalibrationSession::new(actor.map.clone(), actor.calibration_settings, t, ski, clock);
        commands
            .entity(entity)
            .insert(CalibrationInProgress { session, clock });
        crate::announce(commands, CalibrationStarted { entity });
        info!("mocap: calibration started for {entity}: stand in a T-pose");
        started = true;
    }
    for ResetHeading { actor: entity } in resets.read().copied() {
        let Ok((_, mut actor, _)) = actors.get_mut(entity) else {
            warn!("mocap: ResetHeading for {entity}, which is not a MocapActor");
            continue;
        };
        let current: Vec<_> = actor
            .map
            .bindings
            .iter()
            .filter_map(|b| readings.latest(b.key).map(|q| (b.key, q)))
            .collect();
        let Some(cal) = actor.calibration.as_mut() else {
            fail(commands, entity, CalibrationFailure::NotCalibrated);
            continue;
        };
        if current.is_empty() {
            // Nothing to align to: the learned heading corrections stay as they are.
            fail(commands, entity, CalibrationFailure::NoData);
            continue;
        }
        let sensors = reset_heading(cal, &current);
        crate::announce(commands, HeadingReset { entity, sensors });
    }
    started
}

/// Feeds this frame's samples to running calibrations and finishes them.
fn run_calibrations(
    commands: &mut Commands,
    mut samples: MessageReader<SensorSample>,
    actors: &mut ActorQuery,
    readings: &SensorReadings,
) {
    if actors.iter().all(|(_, _, run)| run.is_none()) {
        samples.clear();
        return;
    }
    let frame: Vec<SensorSample> = samples.read().copied().collect();
    for (entity, mut actor, run) in actors.iter_mut() {
        let Some(mut run) = run else { continue };
        for s in &frame {
            run.session.push(s.key, s.sample.orientation, s.sample.time);
        }
        if let Some(clock) = actor.clock(readings) {
            run.clock = run.clock.max(clock);
        }
        let clock = run.clock;
        let Some(outcome) = run.session.update(clock) else {
            continue;
        };
        commands.entity(entity).remove::<CalibrationInProgress>();
        match outcome {
            Ok(calibration) => {
                let method = calibration.method;
                actor.calibration = Some(calibration);
                info!("mocap: calibration finished for {entity}");
                crate::announce(commands, CalibrationFinished { entity, method });
            }
            Err(e) => {
                warn!("mocap: calibration failed for {entity}: {e}");
                crate::announce(
                    commands,
                    CalibrationFailed {
                        entity,
                        error: e.into(),
                    },
                );
            }
        }
    }
}

pub use mocap_record::calibration_file::{
    CalibrationFileError, load_calibration, parse_calibration,
};

/// Saves a calibration as TOML, replacing the file at `path` atomically (the user chose
/// the path to save to).
pub fn save_calibration(
    calibration: &Calibration,
    path: &Path,
) -> Result<(), CalibrationFileError> {
    let io = |source| CalibrationFileError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = toml::to_string_pretty(calibration).map_err(|e| CalibrationFileError::Format {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    // Atomic (temporary file created exclusively, synced, renamed, directory synced): a
    // crash leaves the old calibration or the new one, never half of one.
    mocap_record::files::write_atomically(path, mocap_record::Existing::Replace, text.as_bytes())
        .map_err(io)
}
