//! Actors: a person wearing sensors, with a sensor → bone map, a calibration, and a rig
//! whose joint entities the plugin drives.

use bevy_ecs::prelude::*;
use mocap_core::skeleton::{SensorPreset, Skeleton, WorldPose};
use mocap_core::solve::{BodyMap, Calibration, CalibrationSettings, SolvedBody};

/// A person wearing sensors. Add it to an entity (with a rig declared on it or below it,
/// see [`crate::rig`]) and the plugin solves and drives its rig every frame once it is
/// calibrated. It brings what it needs: its latest pose, the rest hold, root motion,
/// heading correction and its raw sensors' tilt compensation.
#[derive(Component, Clone, Debug)]
#[require(
    ActorPose,
    crate::YawHold,
    crate::root::ActorRootMotion,
    crate::root::ActorFreeFall,
    crate::heading::ActorHeading,
    crate::tilt::ActorAccelerationTilt
)]
pub struct MocapActor {
    /// Which sensor is on which bone.
    pub map: BodyMap,
    /// The actor's canonical skeleton (proportions from stature).
    pub skeleton: Skeleton,
    /// Frame corrections; `None` until calibrated (or loaded).
    pub calibration: Option<Calibration>,
    /// The calibration procedure's timings and thresholds.
    pub calibration_settings: CalibrationSettings,
    /// Hold each sensor's heading while it is at rest: cancels the yaw drift of 6-axis
    /// fused sensors during still periods (measured in `tests/drift.rs`: a still actor with
    /// 12 °/min drift: mean error grows 0.01° over 46 s instead of 7.4°). Off by default: each rest period leaves
    /// its reading noise in the heading and slow real turns at rest are taken for drift,
    /// which costs about 0.3–0.5° RMSE on motion-rich takes with non-drifting sensors.
    pub yaw_hold: bool,
}

impl MocapActor {
    /// A person `height_m` metres tall (1.75, with a warning, outside
    /// [`mocap_core::skeleton::STATURE_RANGE_M`], 0.5–2.5 m) wearing ten sensors: head,
    /// chest, both upper and lower arms, both thighs and shanks (the original suit of the
    /// thesis this project starts from). Sensor ids are `m`/`s` on links 0–4 in that
    /// order (`assets/mocap/thesis10.toml`).
    pub fn ten_sensor_suit(height_m: f32) -> Self {
        Self::with_preset(SensorPreset::Thesis10, height_m)
    }

    /// The same as [`MocapActor::ten_sensor_suit`] (the name it had before).
    #[doc(hidden)]
    pub fn thesis(height_m: f32) -> Self {
        Self::ten_sensor_suit(height_m)
    }

    /// Seventeen sensors, one on every major segment including pelvis, shoulders, hands
    /// and feet (`assets/mocap/full17.toml`).
    pub fn full_body_suit(height_m: f32) -> Self {
        Self::with_preset(SensorPreset::Full17, height_m)
    }

    /// Six sensors: head, pelvis, both wrists and ankles (`assets/mocap/sparse6.toml`).
    pub fn six_sensor_suit(height_m: f32) -> Self {
        Self::with_preset(SensorPreset::Sparse6, height_m)
    }

    /// A preset layout (sensor `i` on link `i / 2`, id `m`/`s`) on a skeleton of `height`.
    pub fn with_preset(preset: SensorPreset, height: f32) -> Self {
        let height = if mocap_core::skeleton::STATURE_RANGE_M.contains(&height) {
            height
        } else {
            bevy_log::warn!(
                "mocap: an actor {height} m tall is no person (statures {:?} m): made 1.75 m tall",
                mocap_core::skeleton::STATURE_RANGE_M
            );
            1.75
        };
        let skeleton = Skeleton::humanoid(height)
            .or_else(|_| Skeleton::humanoid(1.75))
            .expect("1.75 m is a valid height");
        MocapActor {
            map: BodyMap::from_preset(preset),
            skeleton,
            calibration: None,
            calibration_settings: CalibrationSettings::default(),
            yaw_hold: false,
        }
    }

    /// Replaces the sensor map.
    pub fn with_map(mut self, map: BodyMap) -> Self {
        self.map = map;
        self
    }

    /// The actor's clock: the newest sample time among its sensors (seconds on their
    /// source's clock), `None` before any of them has reported.
    pub fn clock(&self, readings: &crate::readings::SensorReadings) -> Option<f64> {
        self.map
            .bindings
            .iter()
            .filter_map(|b| readings.get(b.key).and_then(|s| s.latest))
            .map(|s| s.time)
            .reduce(f64::max)
    }

    /// The model's segment orientations in the T-pose and the second (ski) pose.
    pub fn model_poses(&self) -> (WorldPose, WorldPose) {
        mocap_core::solve::model_poses(&self.skeleton)
    }
}

impl Default for MocapActor {
    fn default() -> Self {
        MocapActor::ten_sensor_suit(1.75)
    }
}

/// The actor's latest solved frame (world rotations of every canonical joint and the local
/// pose), written in [`crate::MocapSystems::Solve`].
#[derive(Component, Clone, Debug, Default)]
pub struct ActorPose {
    /// `None` until the actor is calibrated and sensors report.
    pub solved: Option<SolvedBody>,
    /// Source time of the newest sample that went into it, seconds.
    pub time: f64,
}

/// A per-actor component built for its actor's skeleton ([`ActorHeading`](crate::heading::ActorHeading),
/// [`ActorRootMotion`](crate::root::ActorRootMotion),
/// [`ActorAccelerationTilt`](crate::tilt::ActorAccelerationTilt)): built again whenever a
/// [`MocapActor`] is inserted ([`fit_to_actor`]), keeping what the user set on the old one.
pub(crate) trait FitToActor:
    Component<Mutability = bevy_ecs::component::Mutable> + Sized
{
    /// Built for `actor`'s skeleton, keeping the settings of `existing`.
    fn fit(actor: &MocapActor, existing: Option<&Self>) -> Self;
}

/// Observer of `Insert<MocapActor>`: the actor's `C`, fitted to its skeleton
/// ([`FitToActor::fit`]), replaces the one it had or is added.
pub(crate) fn fit_to_actor<C: FitToActor>(
    insert: On<Insert, MocapActor>,
    mut actors: Query<(&MocapActor, Option<&mut C>)>,
    mut commands: Commands,
) {
    let Ok((actor, existing)) = actors.get_mut(insert.entity) else {
        return;
    };
    let fitted = C::fit(actor, existing.as_deref());
    match existing {
        Some(mut component) => *component = fitted,
        None => {
            commands.entity(insert.entity).insert(fitted);
        }
    }
}
