//! Recording takes from the app: [`StartRecording`] / [`StopRecording`] messages, the
//! recorder of `mocap_record` behind them (sensor-timed frames, crash-safe journal, no
//! disk I/O on the app's thread), and observer events for the outcome. Journals left by a
//! crash are listed at startup ([`RecoverableTakes`]) so an app can offer recovery.
//!
//! An actor driven by a [`crate::vmc::VmcPerformer`] is recorded from the frames it
//! receives instead of sensor samples (no calibration needed): see [`crate::vmc`].

use crate::actor::MocapActor;
use crate::readings::{SensorReadings, SensorSample};
use crate::vmc::VmcInput;
use bevy_ecs::prelude::*;
use bevy_log::{info, warn};
use mocap_core::bvh::{Bvh, EulerOrder, WriteOptions};
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::{Calibration, RigSkeleton, canonical_poses};
use mocap_ingest::vmc::{VmcFrame, stand_in_calibration, stand_in_heading, stand_in_readings};
use mocap_record::files::{Existing, Output};
use mocap_record::recorder::{Recorder, RecorderEvent, RecorderSettings};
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
    /// character) to this BVH, once the canonical take is finished.
    pub rig_bvh: Option<PathBuf>,
    /// Replace existing files at these paths. `false` (the safe choice): an existing file
    /// makes the start fail with [`RecordingFailed`] and stays as it is.
    pub overwrite: bool,
}

/// Stops an actor's recording; [`RecordingFinished`] follows once the BVH is written.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct StopRecording {
    /// The actor.
    pub actor: Entity,
}

/// Triggered on the actor when the journal exists and recording runs.
#[derive(EntityEvent, Clone, Debug)]
pub struct RecordingStarted {
    /// The actor.
    pub entity: Entity,
    /// The journal being written.
    pub journal: PathBuf,
}

/// Triggered on the actor when the take's BVH has been written.
#[derive(EntityEvent, Clone, Debug)]
pub struct RecordingFinished {
    /// The actor.
    pub entity: Entity,
    /// The BVH.
    pub path: PathBuf,
    /// Frames in it.
    pub frames: u64,
}

/// Triggered on the actor when recording could not start or stopped with an error;
/// what was already recorded stays in the journal the reason names.
#[derive(EntityEvent, Clone, Debug)]
pub struct RecordingFailed {
    /// The actor.
    pub entity: Entity,
    /// For people.
    pub reason: String,
}

/// Triggered on the actor when the take on its rig's skeleton has been written
/// (requested with [`StartRecording::rig_bvh`]).
#[derive(EntityEvent, Clone, Debug)]
pub struct RigTakeWritten {
    /// The actor.
    pub entity: Entity,
    /// The BVH on the rig's skeleton.
    pub path: PathBuf,
    /// Frames in it.
    pub frames: u64,
}

/// A conversion of a finished canonical take to the rig's skeleton, running on its own
/// thread (no disk I/O on the app's thread). A thread that panics is reported as a
/// [`RecordingFailed`], like one that returns an error.
#[derive(Component)]
pub struct RigConversion(crossbeam_channel::Receiver<Result<(PathBuf, u64), String>>);

/// Converts the canonical take at `canonical` to `rig`'s skeleton, written to `out`
/// atomically (`mocap_record::files`); an existing `out` is replaced only with
/// [`Existing::Replace`].
pub fn write_rig_take(
    canonical: &std::path::Path,
    skeleton: &Skeleton,
    rig: &RigSkeleton,
    out: &std::path::Path,
    existing: Existing,
) -> Result<u64, String> {
    let text = std::fs::read(canonical).map_err(|e| format!("{}: {e}", canonical.display()))?;
    let bvh = Bvh::parse(text).map_err(|e| format!("{}: {e}", canonical.display()))?;
    let poses = canonical_poses(&bvh, skeleton);
    let rig_bvh = rig.bvh_from_poses(skeleton, &poses, bvh.frame_time(), EulerOrder::ZXY);
    mocap_record::files::write_atomically(
        out,
        existing,
        rig_bvh.to_bvh_string(&WriteOptions::default()).as_bytes(),
    )
    .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(poses.len() as u64)
}

/// Runs [`write_rig_take`] on its own thread; a panic there arrives as an error.
fn spawn_rig_conversion(
    canonical: PathBuf,
    skeleton: Skeleton,
    rig: RigSkeleton,
    out: PathBuf,
    existing: Existing,
) -> RigConversion {
    let (tx, rx) = crossbeam_channel::bounded(1);
    let spawned = std::thread::Builder::new()
        .name("mocap-rig-take".into())
        .spawn(move || {
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                write_rig_take(&canonical, &skeleton, &rig, &out, existing)
            }))
            .unwrap_or_else(|panic| {
                Err(format!(
                    "the conversion thread failed: {}",
                    mocap_core::panic_message::panic_message(&*panic)
                ))
            });
            let _ = tx.send(result.map(|n| (out, n)));
        });
    if let Err(e) = spawned {
        let (tx, rx) = crossbeam_channel::bounded(1);
        let _ = tx.send(Err(format!("cannot start the conversion thread: {e}")));
        return RigConversion(rx);
    }
    RigConversion(rx)
}

/// On an actor while it records.
#[derive(Component)]
pub struct ActiveRecording {
    recorder: Recorder,
    path: PathBuf,
    calibration: Option<Calibration>,
    stopping: bool,
    take_start: f64,
    rig: Option<(RigSkeleton, Skeleton, PathBuf)>,
    existing: Existing,
    /// For an actor driven by a [`crate::vmc::VmcPerformer`]: the time of the newest
    /// frame pushed (its stand-in sensors are recorded instead of sensor samples).
    vmc_last: Option<f64>,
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
/// [`crate::MocapSettings::recordings_dir`]); `mocap_record::recover::recover` turns one
/// into its BVH.
#[derive(Resource, Default, Debug, Clone)]
pub struct RecoverableTakes(pub Vec<PathBuf>);

/// `Startup`: lists unfinished journals.
pub(crate) fn find_recoverable(mut commands: Commands, settings: Res<crate::MocapSettings>) {
    let mut found = Vec::new();
    if let Some(dir) = &settings.recordings_dir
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
        let result = match conversion.0.try_recv() {
            Ok(result) => result,
            Err(crossbeam_channel::TryRecvError::Empty) => continue,
            Err(crossbeam_channel::TryRecvError::Disconnected) => {
                Err("the conversion thread ended without a result".into())
            }
        };
        commands.entity(entity).remove::<RigConversion>();
        match result {
            Ok((path, frames)) => commands.trigger(RigTakeWritten {
                entity,
                path,
                frames,
            }),
            Err(reason) => commands.trigger(RecordingFailed {
                entity,
                reason: format!("the take on the rig's skeleton: {reason}"),
            }),
        }
    }
}

/// What [`record`] reads of an actor: a VMC performer's receiver too, if it has one.
type RecordedActor = (
    Entity,
    &'static MocapActor,
    Option<&'static mut ActiveRecording>,
    Option<&'static crate::rig::MocapRig>,
    Option<&'static VmcInput>,
);

/// `PostUpdate` ([`crate::MocapSystems::Record`]): starts and stops recorders, feeds them
/// this frame's samples, reports their events.
pub(crate) fn record(
    mut commands: Commands,
    mut starts: MessageReader<StartRecording>,
    mut stops: MessageReader<StopRecording>,
    mut samples: MessageReader<SensorSample>,
    mut actors: Query<RecordedActor>,
    readings: Res<SensorReadings>,
    nodes: Query<(
        Option<&bevy_ecs::name::Name>,
        &bevy_transform::components::Transform,
    )>,
) {
    for start in starts.read() {
        let Ok((entity, actor, active, rig, vmc)) = actors.get(start.actor) else {
            continue;
        };
        let fail = |commands: &mut Commands, reason: String| {
            commands.trigger(RecordingFailed { entity, reason })
        };
        if active.is_some() {
            fail(&mut commands, "already recording".into());
            continue;
        }
        // A VMC performer's take: its joints as stand-in sensors, from its newest frame.
        let vmc_start = vmc.map(|input| input.newest().copied());
        let (calibration, clock) = match vmc_start {
            Some(None) => {
                fail(
                    &mut commands,
                    "no VMC frame has arrived for this actor".into(),
                );
                continue;
            }
            Some(Some((t, _))) => (stand_in_calibration(&actor.skeleton), t),
            None => {
                let Some(calibration) = actor.calibration.clone() else {
                    fail(&mut commands, "calibrate the actor before recording".into());
                    continue;
                };
                let Some(clock) = actor.clock(&readings) else {
                    fail(
                        &mut commands,
                        "no sensor of this actor has sent data".into(),
                    );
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
        if vmc_start.is_some() {
            settings.heading = stand_in_heading();
        }
        // The rig take is one more output: it must not be any other file, nor exist.
        if let Some(rig_out) = &start.rig_bvh {
            let rig_take = Output {
                role: "the rig take",
                path: rig_out,
                existing: Some(existing),
            };
            if let Err(e) = settings.check_paths(&[], &[rig_take]) {
                fail(&mut commands, e.to_string());
                continue;
            }
        }
        match Recorder::start(settings) {
            Ok(mut recorder) => {
                let vmc_last = vmc_start.flatten().map(|(t, frame)| {
                    push_stand_ins(&mut recorder, &actor.skeleton, &frame, t);
                    t
                });
                info!(
                    "mocap: recording {} at {} fps",
                    start.path.display(),
                    start.fps
                );
                commands.entity(entity).insert(ActiveRecording {
                    recorder,
                    path: start.path.clone(),
                    calibration: Some(calibration),
                    stopping: false,
                    take_start: clock,
                    rig: start.rig_bvh.clone().zip(rig).map(|(out, rig)| {
                        let skeleton = rig.skeleton(
                            |e| {
                                nodes.get(e).ok().and_then(|(n, _)| n).map_or_else(
                                    || format!("bone{}", e.index()),
                                    |n| n.as_str().to_owned(),
                                )
                            },
                            |e| {
                                nodes
                                    .get(e)
                                    .map_or(mocap_core::glam::Vec3::ZERO, |(_, t)| t.translation)
                            },
                        );
                        (skeleton, actor.skeleton.clone(), out)
                    }),
                    existing,
                    vmc_last,
                });
            }
            Err(e) => fail(&mut commands, e.to_string()),
        }
    }
    let stop_requests: Vec<Entity> = stops.read().map(|s| s.actor).collect();
    let frame: Vec<SensorSample> = samples.read().copied().collect();
    for (entity, actor, active, _, vmc) in &mut actors {
        let Some(mut active) = active else { continue };
        let active = &mut *active;
        if !active.stopping {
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
                for s in frame.iter().filter(|s| actor.map.binding(s.key).is_some()) {
                    active
                        .recorder
                        .push(s.key, s.sample.time, s.sample.orientation);
                }
            }
            active.recorder.end_frame();
            if stop_requests.contains(&entity) {
                active.recorder.stop(None);
                active.stopping = true;
            }
        }
        while let Some(event) = active.recorder.poll_event() {
            match event {
                RecorderEvent::Started { journal } => {
                    commands.trigger(RecordingStarted { entity, journal })
                }
                RecorderEvent::Failed(e) => {
                    warn!("mocap: recording failed: {e}");
                    commands.trigger(RecordingFailed {
                        entity,
                        reason: e.to_string(),
                    });
                    commands.entity(entity).remove::<ActiveRecording>();
                }
                RecorderEvent::Finished(summary) => {
                    info!(
                        "mocap: wrote {} ({} frames)",
                        summary.bvh.display(),
                        summary.frames
                    );
                    if let Some((rig, skeleton, out)) = active.rig.take() {
                        commands.entity(entity).insert(spawn_rig_conversion(
                            summary.bvh.clone(),
                            skeleton,
                            rig,
                            out,
                            active.existing,
                        ));
                    }
                    commands.trigger(RecordingFinished {
                        entity,
                        path: summary.bvh,
                        frames: summary.frames,
                    });
                    commands.entity(entity).remove::<ActiveRecording>();
                }
            }
        }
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

    /// A conversion thread that ended without sending (it panicked before the fix, or
    /// was killed) must not leave the actor waiting forever.
    #[test]
    fn a_conversion_thread_that_vanishes_is_a_recording_failure() {
        let mut world = World::new();
        world.init_resource::<Failures>();
        world.add_observer(|e: On<RecordingFailed>, mut f: ResMut<Failures>| {
            f.0.push(e.reason.clone())
        });
        let (tx, rx) = crossbeam_channel::bounded(1);
        drop(tx);
        let actor = world.spawn(RigConversion(rx)).id();
        world.run_system_once(poll_rig_conversions).unwrap();
        world.flush();
        let failures = &world.resource::<Failures>().0;
        assert_eq!(failures.len(), 1, "{failures:?}");
        assert!(failures[0].contains("without a result"), "{failures:?}");
        assert!(world.get::<RigConversion>(actor).is_none());
    }
}
