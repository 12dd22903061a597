//! Recording takes from the app: [`StartRecording`] / [`StopRecording`] messages, the
//! recorder of `mocap_record` behind them (sensor-timed frames, crash-safe journal, no
//! disk I/O on the app's thread), and observer events for the outcome. Journals left by a
//! crash are listed at startup ([`RecoverableTakes`]) so an app can offer recovery.
//!
//! An actor driven by a [`crate::vmc::VmcPerformer`] is recorded from the frames it
//! receives instead of sensor samples (no calibration needed): see [`crate::vmc`].

use crate::actor::MocapActor;
use crate::ingest::MocapLinks;
use crate::readings::{SensorReadings, SensorSample};
use crate::vmc::VmcInput;
use bevy_ecs::prelude::*;
use bevy_log::{info, warn};
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{Calibration, RigSkeleton};
use mocap_ingest::vmc::{
    VmcFrame, stand_in_calibration, stand_in_heading, stand_in_readings, stand_in_root_motion,
};
use mocap_record::files::{Existing, Output};
use mocap_record::recorder::{Recorder, RecorderEvent, RecorderSettings};
use mocap_record::rig_take::{RigTake, RigTakeJob};
use std::path::PathBuf;

/// Starts recording an actor to a BVH file.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct StartRecording {
    /// The actor (must be calibrated, unless a VMC performer drives it).
    pub actor: Entity,
    /// The BVH to write; its journal is this path plus `.journal`.
    pub path: PathBuf,
    /// Frames per second, up to 240 (100 is a good default).
    pub fps: f64,
    /// Also keep the raw sensor stream here (for `mocap resolve`).
    pub raw: Option<PathBuf>,
    /// Also write the take on the skeleton of the actor's driven rig (e.g. a glTF
    /// character) to this file, once the canonical take is finished: BVH, or glTF for a
    /// `.glb` path (the character's own skeleton in its own units, no mesh). Needs the
    /// take itself (`path`) to be a BVH.
    pub rig_bvh: Option<PathBuf>,
    /// Replace existing files at these paths. `false` (the safe choice): an existing file
    /// makes the start fail with [`RecordingFailed`] and stays as it is.
    pub overwrite: bool,
}

impl StartRecording {
    /// Records `actor` to `path` (a `.bvh`, or a `.glb` for glTF) at 100 frames per
    /// second, without a raw take or a rig take, refusing to replace an existing file.
    pub fn new(actor: Entity, path: impl Into<PathBuf>) -> Self {
        StartRecording {
            actor,
            path: path.into(),
            fps: mocap_record::DEFAULT_FPS,
            raw: None,
            rig_bvh: None,
            overwrite: false,
        }
    }
}

/// Stops an actor's recording; [`RecordingFinished`] follows once the BVH is written.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct StopRecording {
    /// The actor.
    pub actor: Entity,
}

/// Triggered on the actor when the journal exists and recording runs.
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RecordingStarted {
    /// The actor.
    pub entity: Entity,
    /// The journal being written.
    pub journal: PathBuf,
}

/// Triggered on the actor when the take's BVH has been written.
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RecordingFinished {
    /// The actor.
    pub entity: Entity,
    /// The BVH.
    pub path: PathBuf,
    /// Frames in it.
    pub frames: u64,
}

/// Triggered on the actor (and written as a message) when recording could not start or
/// stopped with an error; what was already recorded stays in the journal the error names.
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RecordingFailed {
    /// The actor.
    pub entity: Entity,
    /// Why; its message says what to do.
    pub error: RecordingError,
}

/// Why a recording failed.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RecordingError {
    /// The actor is recording already.
    #[error("already recording")]
    AlreadyRecording,
    /// A VMC performer's actor has no frame yet.
    #[error("no VMC frame has arrived for this actor")]
    NoVmcFrame,
    /// The actor has no calibration.
    #[error("calibrate the actor before recording")]
    NotCalibrated,
    /// None of the actor's sensors has reported.
    #[error("no sensor of this actor has sent data")]
    NoData,
    /// A take on the rig's skeleton is made from the canonical BVH take.
    #[error("a take on the rig's skeleton needs the take itself as BVH, not glTF ({})", .0.display())]
    RigTakeNeedsBvh(PathBuf),
    /// The recorder refused or failed (paths, disk, the journal).
    #[error(transparent)]
    Record(std::sync::Arc<mocap_record::RecordError>),
    /// The take on the rig's skeleton was not written.
    #[error("the take on the rig's skeleton: {0}")]
    RigTake(std::sync::Arc<mocap_record::rig_take::RigTakeError>),
}

/// Triggered on the actor when the take on its rig's skeleton has been written
/// (requested with [`StartRecording::rig_bvh`]).
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct RigTakeWritten {
    /// The actor.
    pub entity: Entity,
    /// The BVH on the rig's skeleton.
    pub path: PathBuf,
    /// Frames in it.
    pub frames: u64,
}

/// A conversion of a finished canonical take to the rig's skeleton, running on its own
/// thread (`mocap_record::rig_take`: no disk I/O on the app's thread, written atomically).
/// A thread that panics or vanishes is reported as a [`RecordingFailed`], like one that
/// returns an error.
#[derive(Component)]
pub struct RigConversion(RigTakeJob);

/// On an actor while it records. An actor despawned while it records still has its
/// take written (the despawn waits for it, at most the recorder's stop timeout) and
/// announced with [`RecordingFinished`] or [`RecordingFailed`], as a message and to
/// global observers (the actor's own observers are gone with it); a take on the rig's
/// skeleton it asked for is converted too, by an entity of its own that its
/// [`RigTakeWritten`] (or failure) names.
#[derive(Component)]
#[component(on_despawn = finish_on_despawn)]
pub struct ActiveRecording {
    /// Whether the take's end was announced ([`report_recordings`]).
    announced: bool,
    /// A [`StopRecording`] came in the frame the recording started: it stops next frame.
    stop_requested: bool,
    recorder: Recorder,
    path: PathBuf,
    calibration: Option<Calibration>,
    stopping: bool,
    take_start: f64,
    rig: Option<(RigSkeleton, Skeleton, PathBuf)>,
    existing: Existing,
    /// Whether a raw take is written (the decoded samples are pushed, not only the
    /// orientations).
    raw: bool,
    /// For an actor driven by a [`crate::vmc::VmcPerformer`]: the time of the newest
    /// frame pushed (its stand-in sensors are recorded instead of sensor samples).
    vmc_last: Option<f64>,
}

/// [`ActiveRecording`]'s despawn hook: writes the take and announces how it ended.
fn finish_on_despawn(
    mut world: bevy_ecs::world::DeferredWorld,
    context: bevy_ecs::lifecycle::HookContext,
) {
    let entity = context.entity;
    let Some(mut active) = world.get_mut::<ActiveRecording>(entity) else {
        return;
    };
    if active.announced {
        return;
    }
    active.announced = true;
    let outcome = active.recorder.finish_in_place();
    let rig = active.rig.take();
    let existing = active.existing;
    let mut commands = world.commands();
    match outcome {
        Ok(summary) => {
            info!(
                "mocap: actor {entity} despawned while recording: wrote {} ({} frames)",
                summary.bvh.display(),
                summary.frames
            );
            // The take on the rig's skeleton is converted still; an entity of its own
            // holds the conversion (its outcome names that entity).
            announce_take(&mut commands, entity, None, summary, rig, existing);
        }
        Err(e) => {
            warn!("mocap: actor {entity} despawned while recording; the take failed: {e}");
            crate::announce(
                &mut commands,
                RecordingFailed {
                    entity,
                    error: RecordingError::Record(e.into()),
                },
            );
        }
    }
}

/// A take of `entity` is written: its take on the rig's skeleton, if asked for, is
/// converted by a [`RigConversion`] on `holder` (a new entity for `None`), and
/// [`RecordingFinished`] is announced.
fn announce_take(
    commands: &mut Commands,
    entity: Entity,
    holder: Option<Entity>,
    summary: mocap_record::recorder::TakeSummary,
    rig: Option<(RigSkeleton, Skeleton, PathBuf)>,
    existing: Existing,
) {
    if let Some((rig, skeleton, out)) = rig {
        let job = RigConversion(RigTakeJob::spawn(
            summary.bvh.clone(),
            skeleton,
            rig,
            out,
            existing,
        ));
        match holder {
            Some(e) => {
                commands.entity(e).insert(job);
            }
            None => {
                commands.spawn(job);
            }
        }
    }
    crate::announce(
        commands,
        RecordingFinished {
            entity,
            path: summary.bvh,
            frames: summary.frames,
        },
    );
}

impl ActiveRecording {
    /// Frames made so far.
    pub fn frames(&self) -> u64 {
        self.recorder.progress().frames
    }

    /// The BVH being recorded.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// Time of frame 0 on the sensors' clock, seconds (frame `k` is at
    /// `take_start + k / fps`).
    pub fn take_start(&self) -> f64 {
        self.take_start
    }
}

/// Journals of takes that were never finished (found at startup in
/// [`crate::MocapConfig::recordings_dir`]); `mocap_record::recover::recover` turns one
/// into its BVH.
#[derive(Resource, Default, Debug, Clone)]
pub struct RecoverableTakes(pub Vec<PathBuf>);

/// `Startup`: lists unfinished journals.
pub(crate) fn find_recoverable(mut commands: Commands, config: Res<crate::MocapConfig>) {
    let mut found = Vec::new();
    if let Some(dir) = &config.recordings_dir
        && let Ok(entries) = std::fs::read_dir(dir)
    {
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "journal") {
                warn!(
                    "mocap: unfinished take {} (recover it with `mocap recover`)",
                    p.display()
                );
                found.push(p);
            }
        }
    }
    found.sort();
    commands.insert_resource(RecoverableTakes(found));
}

/// `PostUpdate` ([`crate::MocapSystems::Record`]): reports finished conversions of takes
/// to the rig's skeleton.
pub(crate) fn poll_rig_conversions(
    mut commands: Commands,
    conversions: Query<(Entity, &RigConversion)>,
) {
    for (entity, conversion) in &conversions {
        let Some(result) = conversion.0.poll() else {
            continue;
        };
        commands.entity(entity).remove::<RigConversion>();
        match result {
            Ok(RigTake { path, frames }) => crate::announce(
                &mut commands,
                RigTakeWritten {
                    entity,
                    path,
                    frames,
                },
            ),
            Err(e) => crate::announce(
                &mut commands,
                RecordingFailed {
                    entity,
                    error: RecordingError::RigTake(e.into()),
                },
            ),
        }
    }
}

/// This frame's requests to [`start_recordings`].
#[derive(bevy_ecs::system::SystemParam)]
pub(crate) struct RecordingRequests<'w, 's> {
    starts: MessageReader<'w, 's, StartRecording>,
    stops: MessageReader<'w, 's, StopRecording>,
}

/// What [`start_recordings`] reads of an actor: a VMC performer's receiver too, if it has
/// one.
type StartingActor = (
    Entity,
    &'static MocapActor,
    Has<ActiveRecording>,
    Option<&'static crate::rig::MocapRig>,
    Option<&'static VmcInput>,
    Option<&'static crate::tilt::ActorAccelerationTilt>,
);

/// `PostUpdate` ([`crate::MocapSystems::Record`], on [`StartRecording`]): starts
/// recorders. Runs after the recorders of this frame were fed, and its commands are
/// applied after the schedule's, so a new recorder gets the samples of the next frame
/// on.
pub(crate) fn start_recordings(
    mut commands: Commands,
    requests: RecordingRequests,
    actors: Query<StartingActor>,
    readings: Res<SensorReadings>,
    mut links: Option<ResMut<MocapLinks>>,
    nodes: Query<(
        Option<&bevy_ecs::name::Name>,
        &bevy_transform::components::Transform,
    )>,
    config: Option<Res<crate::MocapConfig>>,
) {
    // Actors whose recorder starts in this run: their `ActiveRecording` is inserted only
    // when the commands are applied, and a second start must not replace it.
    let mut starting: Vec<Entity> = Vec::new();
    let RecordingRequests {
        mut starts,
        mut stops,
    } = requests;
    let stops_now: Vec<Entity> = stops.read().map(|s| s.actor).collect();
    for start in starts.read() {
        let Ok((entity, actor, recording, rig, vmc, tilt)) = actors.get(start.actor) else {
            warn!(
                "mocap: StartRecording for {}, which is not a MocapActor: nothing is recorded",
                start.actor
            );
            continue;
        };
        let fail = |commands: &mut Commands, error: RecordingError| {
            crate::announce(commands, RecordingFailed { entity, error })
        };
        if recording || starting.contains(&entity) {
            fail(&mut commands, RecordingError::AlreadyRecording);
            continue;
        }
        // A VMC performer's take: its joints as stand-in sensors, from its newest frame.
        let vmc_start = vmc.map(|input| input.newest().copied());
        let (calibration, clock) = match vmc_start {
            Some(None) => {
                fail(&mut commands, RecordingError::NoVmcFrame);
                continue;
            }
            Some(Some((t, _))) => (stand_in_calibration(&actor.skeleton), t),
            None => {
                let Some(calibration) = actor.calibration.clone() else {
                    fail(&mut commands, RecordingError::NotCalibrated);
                    continue;
                };
                let Some(clock) = actor.clock(&readings) else {
                    fail(&mut commands, RecordingError::NoData);
                    continue;
                };
                (calibration, clock)
            }
        };
        let existing = if start.overwrite {
            Existing::Replace
        } else {
            Existing::Refuse
        };
        let mut settings = RecorderSettings::new(start.path.clone(), actor.skeleton.clone(), clock);
        settings.fps = start.fps;
        settings.raw = start.raw.clone();
        settings.calibration = Some(calibration.clone());
        settings.existing = existing;
        // The take solves raw sensors as the live actor does.
        settings.acceleration_tilt = tilt.is_some_and(|t| t.enabled);
        if let Some(c) = &config {
            settings.host_filter = c.fusion.default;
            settings.host_filter_overrides = c.fusion.per_sensor.clone();
        }
        if vmc_start.is_some() {
            settings.heading = stand_in_heading();
            settings.root_motion = stand_in_root_motion(settings.root_motion);
        }
        // The rig take is one more output: it must not be any other file, nor exist.
        if let Some(rig_out) = &start.rig_bvh {
            if mocap_record::gltf_out::is_glb_path(&start.path) {
                fail(
                    &mut commands,
                    RecordingError::RigTakeNeedsBvh(start.path.clone()),
                );
                continue;
            }
            let rig_take = Output {
                role: "the rig take",
                path: rig_out,
                existing: Some(existing),
            };
            if let Err(e) = settings.check_paths(&[], &[rig_take]) {
                fail(&mut commands, RecordingError::Record(e.into()));
                continue;
            }
        }
        let mut recorder = match Recorder::start(settings) {
            Ok(recorder) => recorder,
            Err(e) => {
                fail(&mut commands, RecordingError::Record(e.into()));
                continue;
            }
        };
        let vmc_last = vmc_start.flatten().map(|(t, frame)| {
            push_stand_ins(&mut recorder, &actor.skeleton, &frame, t);
            t
        });
        // A sensor take's raw stream needs the samples as decoded, which the drain keeps
        // only while a raw take is written.
        let raw = start.raw.is_some() && vmc_last.is_none();
        if raw && let Some(links) = links.as_mut() {
            links.keep_decoded(true);
        }
        info!(
            "mocap: recording {} at {} fps",
            start.path.display(),
            start.fps
        );
        let rig = start.rig_bvh.clone().zip(rig).map(|(out, rig)| {
            let skeleton = rig.skeleton(
                |e| {
                    nodes
                        .get(e)
                        .ok()
                        .and_then(|(n, _)| n)
                        .map_or_else(|| format!("bone{}", e.index()), |n| n.as_str().to_owned())
                },
                |e| {
                    nodes
                        .get(e)
                        .map_or(mocap_core::glam::Vec3::ZERO, |(_, t)| t.translation)
                },
            );
            (skeleton, actor.skeleton.clone(), out)
        });
        starting.push(entity);
        commands.entity(entity).insert(ActiveRecording {
            announced: false,
            stop_requested: stops_now.contains(&entity),
            recorder,
            path: start.path.clone(),
            calibration: Some(calibration),
            stopping: false,
            take_start: clock,
            rig,
            existing,
            raw,
            vmc_last,
        });
    }
    for e in stops_now {
        let records = actors.get(e).is_ok_and(|(_, _, recording, ..)| recording);
        if !records && !starting.contains(&e) {
            warn!("mocap: StopRecording for {e}, which is not recording");
        }
    }
}

/// What [`feed_recordings`] reads of a recording actor.
type FedActor = (
    Entity,
    &'static MocapActor,
    &'static mut ActiveRecording,
    Option<&'static VmcInput>,
);

/// `PostUpdate` ([`crate::MocapSystems::Record`], while recording): hands each recorder
/// this frame's samples of its actor's sensors (as decoded, for a raw take) or its VMC
/// performer's new frames, a new calibration if the actor got one, and stops the
/// recorders [`StopRecording`] asks to.
pub(crate) fn feed_recordings(
    mut stops: MessageReader<StopRecording>,
    mut samples: MessageReader<SensorSample>,
    mut actors: Query<FedActor>,
    links: Option<Res<MocapLinks>>,
) {
    let stop_requests: Vec<Entity> = stops.read().map(|s| s.actor).collect();
    let frame: Vec<SensorSample> = samples.read().copied().collect();
    let decoded = links.as_ref().map_or(&[][..], |l| l.decoded());
    for (entity, actor, mut active, vmc) in &mut actors {
        let active = &mut *active;
        if active.stopping {
            continue;
        }
        if let Some(last) = &mut active.vmc_last {
            for (t, f) in vmc.map_or(&[][..], |input| input.received()) {
                if *t > *last {
                    push_stand_ins(&mut active.recorder, &actor.skeleton, f, *t);
                    *last = *t;
                }
            }
        } else {
            if actor.calibration != active.calibration
                && let Some(cal) = actor.calibration.clone()
            {
                let from = frame.last().map_or(0.0, |s| s.sample.time);
                active.recorder.set_calibration(cal.clone(), from);
                active.calibration = Some(cal);
            }
            let mapped = |key| actor.map.binding(key).is_some();
            if active.raw {
                for d in decoded.iter().filter(|d| mapped(d.key)) {
                    active
                        .recorder
                        .push_sample(d.key, d.time, d.orientation, &d.sample);
                }
            } else {
                for s in frame.iter().filter(|s| mapped(s.key)) {
                    active
                        .recorder
                        .push(s.key, s.sample.time, s.sample.orientation);
                }
            }
        }
        active.recorder.end_frame();
        if stop_requests.contains(&entity) || active.stop_requested {
            active.recorder.stop(None);
            active.stopping = true;
        }
    }
}

/// `PostUpdate` ([`crate::MocapSystems::Record`], while recording, after
/// [`feed_recordings`]): turns recorder events into [`RecordingStarted`],
/// [`RecordingFinished`] and [`RecordingFailed`], starts the take on the rig's skeleton
/// once the canonical one is written, and stops keeping decoded samples when no raw take
/// needs them any more.
pub(crate) fn report_recordings(
    mut commands: Commands,
    mut actors: Query<(Entity, &mut ActiveRecording)>,
    links: Option<ResMut<MocapLinks>>,
) {
    let mut raw_needed = false;
    for (entity, mut active) in &mut actors {
        let active = &mut *active;
        let mut ended = false;
        while let Some(event) = active.recorder.poll_event() {
            match event {
                RecorderEvent::Started { journal } => {
                    crate::announce(&mut commands, RecordingStarted { entity, journal })
                }
                RecorderEvent::Failed(e) => {
                    active.announced = true;
                    warn!("mocap: recording failed: {e}");
                    crate::announce(
                        &mut commands,
                        RecordingFailed {
                            entity,
                            error: RecordingError::Record(e.into()),
                        },
                    );
                    commands.entity(entity).remove::<ActiveRecording>();
                    ended = true;
                }
                RecorderEvent::Finished(summary) => {
                    active.announced = true;
                    info!(
                        "mocap: wrote {} ({} frames)",
                        summary.bvh.display(),
                        summary.frames
                    );
                    let rig = active.rig.take();
                    announce_take(
                        &mut commands,
                        entity,
                        Some(entity),
                        summary,
                        rig,
                        active.existing,
                    );
                    commands.entity(entity).remove::<ActiveRecording>();
                    ended = true;
                }
            }
        }
        raw_needed |= active.raw && !active.stopping && !ended;
    }
    if let Some(mut links) = links
        && links.keeps_decoded() != raw_needed
    {
        links.keep_decoded(raw_needed);
    }
}

/// A VMC frame's stand-in readings (also kept for a raw take).
fn push_stand_ins(recorder: &mut Recorder, skeleton: &Skeleton, frame: &VmcFrame, time: f64) {
    for r in stand_in_readings(skeleton, frame) {
        recorder.push_sample(r.key, time, r.orientation, &r.sample);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy_ecs::system::RunSystemOnce;

    #[derive(Resource, Default)]
    struct Failures(Vec<String>);

    /// A conversion that fails (here: its canonical take is gone) must be reported as
    /// a recording failure naming what went wrong, and leave the actor.
    #[test]
    fn a_failed_conversion_is_a_recording_failure() {
        let mut world = World::new();
        world.init_resource::<Failures>();
        // Outcomes are triggered and written as messages too.
        world.init_resource::<Messages<RecordingFailed>>();
        world.init_resource::<Messages<RigTakeWritten>>();
        world.add_observer(|e: On<RecordingFailed>, mut f: ResMut<Failures>| {
            f.0.push(e.error.to_string())
        });
        let dir = std::env::temp_dir().join(format!("bevy-mocap-conv-{}", std::process::id()));
        let skeleton = Skeleton::humanoid(1.75).unwrap();
        let rig = RigSkeleton {
            bones: Vec::new(),
            actor_to_rig: mocap_core::glam::Quat::IDENTITY,
            rest_root: mocap_core::glam::Vec3::ZERO,
            root_scale: 1.0,
        };
        let job = RigTakeJob::spawn(
            dir.join("gone.bvh"),
            skeleton,
            rig,
            dir.join("rig.bvh"),
            Existing::Refuse,
        );
        let actor = world.spawn(RigConversion(job)).id();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while world.get::<RigConversion>(actor).is_some() && std::time::Instant::now() < deadline {
            world.run_system_once(poll_rig_conversions).unwrap();
            world.flush();
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let failures = &world.resource::<Failures>().0;
        assert_eq!(failures.len(), 1, "{failures:?}");
        assert!(failures[0].contains("gone.bvh"), "{failures:?}");
        assert!(world.get::<RigConversion>(actor).is_none());
    }
}
