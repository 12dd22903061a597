//! Playing a BVH take on an actor's rig (loop, speed, scrub): the demo's playback panel,
//! and a way to compare takes. While an actor has a [`BvhPlayback`], its rig shows the
//! clip instead of the live solve.
//!
//! The clip's world is actor space (Y up, metres; see [`mocap_core::solve`]): the root
//! (`solved.pose.root_position`, which moves the rig's root bone) follows the clip's root
//! horizontally where the clip has it, so a take recorded here plays back where it was
//! recorded. Vertically the clip is shifted once, when it is prepared, so that its floor
//! is the actor's floor `y = 0`: a clip's floor is the 2nd percentile over its frames of
//! the body's lowest contact point ([`mocap_core::solve::lowest_point_height`]), the
//! definition the truth report uses. Takes recorded here already stand on `y = 0`;
//! other clips are put on it (the bundled CMU clip's floor is 8.7 cm above it).

use crate::actor::{ActorPose, MocapActor};
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_time::Time;
use mocap_core::bvh::{Bvh, NamePreset, retarget};
use mocap_core::glam::Quat;
use mocap_core::skeleton::{Joint, PoseClip, Skeleton};
use mocap_core::solve::{SolvedBody, motion_floor};

/// Plays a clip on the actor it is on.
#[derive(Component, Clone, Debug)]
pub struct BvhPlayback {
    /// The clip, on the actor's canonical skeleton.
    pub clip: PoseClip,
    /// Current position, seconds. A time that is not finite plays from 0 (logged).
    pub time: f64,
    /// Playback speed (1 = real time, 0 = paused, negative = backwards). A speed that is
    /// not finite pauses the clip where it is (logged).
    pub speed: f64,
    /// Wrap around at the ends.
    pub looping: bool,
}

/// Why a BVH could not be prepared for playback.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    /// Reading failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Not a valid BVH.
    #[error(transparent)]
    Bvh(#[from] mocap_core::bvh::BvhError),
    /// No joint-name preset fits.
    #[error("no joint-name preset matches this BVH's joint names")]
    UnknownNames,
    /// Retargeting failed.
    #[error(transparent)]
    Retarget(#[from] mocap_core::bvh::RetargetError),
}

impl BvhPlayback {
    /// Loads a BVH file and retargets it onto `skeleton`; playing from 0 at normal speed,
    /// looping, standing on the floor (see [`BvhPlayback::from_clip`]).
    pub fn load(path: &std::path::Path, skeleton: &Skeleton) -> Result<Self, PlaybackError> {
        let bvh = Bvh::parse(std::fs::read(path)?)?;
        let preset = NamePreset::detect(&bvh).ok_or(PlaybackError::UnknownNames)?;
        let clip = retarget(&bvh, preset.map(&bvh), skeleton)?;
        Ok(BvhPlayback::from_clip(clip, skeleton))
    }

    /// Plays `clip` (poses of `skeleton`) with its floor moved onto `y = 0` (see the
    /// [module docs](self)); from 0 at normal speed, looping.
    pub fn from_clip(clip: PoseClip, skeleton: &Skeleton) -> Self {
        let floor = clip_floor(&clip, skeleton);
        let clip = if floor != 0.0 {
            let poses = clip
                .poses()
                .iter()
                .map(|p| {
                    let mut p = *p;
                    p.root_position.y -= floor;
                    p
                })
                .collect();
            PoseClip::new(clip.frame_time(), poses).unwrap_or(clip)
        } else {
            clip
        };
        BvhPlayback {
            clip,
            time: 0.0,
            speed: 1.0,
            looping: true,
        }
    }

    /// The clip's length, seconds.
    pub fn duration(&self) -> f64 {
        self.clip.duration()
    }
}

/// The clip's floor height ([`mocap_core::solve::motion_floor`]: the 2nd percentile over
/// its frames of the lowest contact point); 0 for a skeleton without contact points.
fn clip_floor(clip: &PoseClip, skeleton: &Skeleton) -> f32 {
    let worlds = clip.poses().iter().map(|p| skeleton.forward_kinematics(p));
    motion_floor(skeleton, worlds).unwrap_or(0.0) as f32
}

/// `PostUpdate` ([`crate::MocapSystems::Solve`], after the live solve): advances playbacks
/// and writes their pose as the actor's solved body.
pub(crate) fn play(
    time: Res<Time>,
    mut actors: Query<(Entity, &MocapActor, &mut ActorPose, &mut BvhPlayback)>,
) {
    let dt = time.delta_secs_f64();
    for (entity, actor, mut pose, mut playback) in &mut actors {
        let d = playback.duration();
        if !playback.time.is_finite() {
            warn!(
                "mocap: the playback of {entity} was set to time {}; it plays from 0",
                playback.time
            );
            playback.time = 0.0;
        }
        let speed = if playback.speed.is_finite() {
            playback.speed
        } else {
            warn!(
                "mocap: the playback of {entity} has speed {}; it is paused (speed 0)",
                playback.speed
            );
            playback.speed = 0.0;
            0.0
        };
        let mut t = playback.time + dt * speed;
        if !t.is_finite() {
            // A finite speed too large for the step: the clip cannot say where it is.
            warn!(
                "mocap: the playback of {entity} ran out of range at speed {speed}; it plays from 0"
            );
            t = 0.0;
        }
        if playback.looping && d > 0.0 {
            t = t.rem_euclid(d);
        } else {
            t = t.clamp(0.0, d);
        }
        playback.time = t;
        let local = playback.clip.sample(t);
        let world = actor.skeleton.forward_kinematics(&local);
        let rotations: [Quat; Joint::COUNT] = core::array::from_fn(|i| {
            Joint::from_index(i)
                .and_then(|j| world.rotation(j))
                .unwrap_or(Quat::IDENTITY)
        });
        pose.solved = Some(SolvedBody {
            world: rotations,
            measured: [false; Joint::COUNT],
            pose: local,
        });
    }
}
