//! Takes as Bevy assets: record what an actor's rig does into an `AnimationClip` that
//! Bevy's `AnimationPlayer` plays back on the same character (feature `animation`).
//!
//! [`StartClipRecording`] begins; each frame after the pose writes
//! ([`crate::MocapSystems::Record`]) every bone's local rotation of the actor's rig, and
//! the root bone's translation, is kept with the app's time since the start (only frames
//! in which the actor is solved; what is kept is the pose as written, layering included).
//! [`StopClipRecording`] builds the clip (a linear curve per bone, keys at those times),
//! adds it to `Assets<AnimationClip>` and triggers [`ClipRecorded`] on the actor, or
//! [`ClipRecordingFailed`] with a typed [`ClipRecordError`].
//!
//! Targets are the bones' own `AnimationTargetId`s when they have them (Bevy's glTF loader
//! gives every node of an animated scene one: the names from the scene's top node down to
//! the node), so the clip plays on that character through the `AnimationPlayer` the
//! loader put on its top node. Bones without one (the canonical rig) get the id of their
//! name path from the actor down, and [`ClipRecorded::targets`] lists every bone's id so
//! an app can give its own hierarchy matching `AnimationTargetId`/`AnimatedBy`.

use crate::actor::ActorPose;
use crate::rig::MocapRig;
use bevy_animation::prelude::{AnimatableCurve, AnimatedField, AnimationClip};
use bevy_animation::{AnimationTargetId, animated_field};
use bevy_asset::{Assets, Handle};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::curve::UnevenSampleAutoCurve;
use bevy_time::Time;
use bevy_transform::components::Transform;
use mocap_core::glam::{Quat, Vec3};

/// Starts recording the actor's rig into an `AnimationClip`.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct StartClipRecording {
    /// The actor (it needs a [`MocapRig`]).
    pub actor: Entity,
}

/// Finishes the actor's clip recording.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct StopClipRecording {
    /// The actor.
    pub actor: Entity,
}

/// Triggered on the actor when its clip is built (and written as a message).
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct ClipRecorded {
    /// The actor.
    pub entity: Entity,
    /// The clip, in `Assets<AnimationClip>`.
    pub clip: Handle<AnimationClip>,
    /// Each bone of the rig and the target id its curve animates.
    pub targets: Vec<(Entity, AnimationTargetId)>,
    /// Key frames per bone.
    pub frames: usize,
    /// The clip's length, seconds.
    pub duration: f32,
}

/// Triggered on the actor when a clip recording could not start or produced nothing (and
/// written as a message).
#[derive(EntityEvent, Message, Clone, Debug)]
pub struct ClipRecordingFailed {
    /// The actor.
    pub entity: Entity,
    /// Why.
    pub error: ClipRecordError,
}

/// Why a clip recording failed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ClipRecordError {
    /// The entity has no rig to record.
    #[error("{0} has no MocapRig to record")]
    NoRig(Entity),
    /// The entity is already recording a clip.
    #[error("{0} is already recording a clip")]
    AlreadyRecording(Entity),
    /// The entity is not recording a clip.
    #[error("{0} is not recording a clip")]
    NotRecording(Entity),
    /// Fewer than two solved frames were recorded.
    #[error("only {0} solved frame(s) recorded; a clip needs two")]
    TooShort(usize),
    /// The app has no `Assets<AnimationClip>` (add Bevy's `AnimationPlugin`).
    #[error("no Assets<AnimationClip> in the app: add Bevy's AnimationPlugin")]
    NoAnimationAssets,
    /// The rig changed while recording (it was bound again).
    #[error("the rig of {0} changed during the recording")]
    RigChanged(Entity),
}

/// A clip being recorded (on the actor, between start and stop).
#[derive(Component, Clone, Debug)]
pub struct ClipRecording {
    start: f64,
    bones: Vec<Entity>,
    times: Vec<f32>,
    /// Per frame, every bone's local rotation.
    rotations: Vec<Vec<Quat>>,
    root: Vec<Vec3>,
}

impl ClipRecording {
    /// Key frames so far.
    pub fn frames(&self) -> usize {
        self.times.len()
    }
}

/// Starts clip recordings.
pub(crate) fn start_clip_recordings(
    mut commands: Commands,
    mut starts: MessageReader<StartClipRecording>,
    actors: Query<(Option<&MocapRig>, Has<ClipRecording>)>,
    time: Res<Time>,
) {
    for start in starts.read() {
        let entity = start.actor;
        let error = match actors.get(entity) {
            Ok((Some(rig), false)) => {
                commands.entity(entity).insert(ClipRecording {
                    start: time.elapsed_secs_f64(),
                    bones: rig.bones.iter().map(|b| b.entity).collect(),
                    times: Vec::new(),
                    rotations: Vec::new(),
                    root: Vec::new(),
                });
                continue;
            }
            Ok((_, true)) => ClipRecordError::AlreadyRecording(entity),
            _ => ClipRecordError::NoRig(entity),
        };
        warn!("bevy_mocap: clip recording of {entity}: {error}");
        crate::announce(&mut commands, ClipRecordingFailed { entity, error });
    }
}

/// Keeps this frame's rig pose of every recording, solved actor.
pub(crate) fn record_clip_frames(
    mut actors: Query<(&mut ClipRecording, &ActorPose)>,
    transforms: Query<&Transform>,
    time: Res<Time>,
) {
    for (mut rec, pose) in &mut actors {
        if pose.solved.is_none() {
            continue;
        }
        let t = (time.elapsed_secs_f64() - rec.start) as f32;
        if rec.times.last().is_some_and(|&last| t <= last) {
            continue;
        }
        let rotations: Vec<Quat> = rec
            .bones
            .iter()
            .map(|&e| transforms.get(e).map_or(Quat::IDENTITY, |t| t.rotation))
            .collect();
        let root = rec
            .bones
            .first()
            .and_then(|&e| transforms.get(e).ok())
            .map_or(Vec3::ZERO, |t| t.translation);
        rec.times.push(t);
        rec.rotations.push(rotations);
        rec.root.push(root);
    }
}

/// Builds the clips of stopped recordings.
#[allow(clippy::too_many_arguments)]
pub(crate) fn stop_clip_recordings(
    mut commands: Commands,
    mut stops: MessageReader<StopClipRecording>,
    actors: Query<(&ClipRecording, Option<&MocapRig>)>,
    targets: Query<Option<&AnimationTargetId>>,
    names: Query<&Name>,
    parents: Query<&ChildOf>,
    mut clips: Option<ResMut<Assets<AnimationClip>>>,
) {
    for stop in stops.read() {
        let entity = stop.actor;
        let Ok((rec, rig)) = actors.get(entity) else {
            let error = ClipRecordError::NotRecording(entity);
            warn!("bevy_mocap: {error}");
            crate::announce(&mut commands, ClipRecordingFailed { entity, error });
            continue;
        };
        commands.entity(entity).remove::<ClipRecording>();
        let same_rig = rig.is_some_and(|r| r.has_bones(rec.bones.iter()));
        let error = if clips.is_none() {
            Some(ClipRecordError::NoAnimationAssets)
        } else if !same_rig {
            Some(ClipRecordError::RigChanged(entity))
        } else if rec.times.len() < 2 {
            Some(ClipRecordError::TooShort(rec.times.len()))
        } else {
            None
        };
        if let Some(error) = error {
            warn!("bevy_mocap: clip recording of {entity}: {error}");
            crate::announce(&mut commands, ClipRecordingFailed { entity, error });
            continue;
        }
        let ids: Vec<(Entity, AnimationTargetId)> = rec
            .bones
            .iter()
            .map(|&bone| {
                let id = targets
                    .get(bone)
                    .ok()
                    .flatten()
                    .copied()
                    .unwrap_or_else(|| name_path_id(bone, entity, &names, &parents));
                (bone, id)
            })
            .collect();
        let mut clip = AnimationClip::default();
        for (i, &(_, id)) in ids.iter().enumerate() {
            let keys = rec
                .times
                .iter()
                .copied()
                .zip(continuous(rec.rotations.iter().map(|frame| frame[i])));
            if let Ok(curve) = UnevenSampleAutoCurve::new(keys) {
                clip.add_curve_to_target(
                    id,
                    AnimatableCurve::new(animated_field!(Transform::rotation), curve),
                );
            }
            if i == 0
                && let Ok(curve) =
                    UnevenSampleAutoCurve::new(rec.times.iter().copied().zip(rec.root.clone()))
            {
                clip.add_curve_to_target(
                    id,
                    AnimatableCurve::new(animated_field!(Transform::translation), curve),
                );
            }
        }
        let duration = rec.times.last().copied().unwrap_or(0.0);
        clip.set_duration(duration);
        let frames = rec.times.len();
        let Some(clips) = clips.as_mut() else {
            continue;
        };
        let clip = clips.add(clip);
        crate::announce(
            &mut commands,
            ClipRecorded {
                entity,
                clip,
                targets: ids,
                frames,
                duration,
            },
        );
    }
}

/// Rotations with each one's sign chosen nearest the previous one's, so that
/// interpolating between keys takes the short way.
fn continuous(rotations: impl Iterator<Item = Quat>) -> Vec<Quat> {
    let mut out: Vec<Quat> = Vec::new();
    for q in rotations {
        let q = match out.last() {
            Some(prev) if prev.dot(q) < 0.0 => -q,
            _ => q,
        };
        out.push(q);
    }
    out
}

/// The id of the bone's name path from below `top` down to the bone.
fn name_path_id(
    bone: Entity,
    top: Entity,
    names: &Query<&Name>,
    parents: &Query<&ChildOf>,
) -> AnimationTargetId {
    let mut path: Vec<&Name> = Vec::new();
    let mut at = bone;
    while at != top {
        let Ok(name) = names.get(at) else { break };
        path.push(name);
        let Ok(&ChildOf(parent)) = parents.get(at) else {
            break;
        };
        at = parent;
    }
    path.reverse();
    AnimationTargetId::from_names(path.into_iter())
}
