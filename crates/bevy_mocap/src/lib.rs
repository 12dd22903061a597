//! # bevy_mocap
//!
//! Real-time IMU motion capture for Bevy: body-worn sensors (or the built-in simulated
//! suit) drive a skeleton live.
//!
//! ## Quick reference
//!
//! **Add the plugin** with a source: serial links (`MocapSource::serial("/dev/rfcomm0")`),
//! SlimeVR trackers (`MocapSource::slimevr(6969)`) or the simulated suit playing a BVH
//! clip. This runs headless (no window, no renderer):
//!
//! ```
//! use bevy_app::{App, TaskPoolPlugin};
//! use bevy_mocap::prelude::*;
//! # let clip = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/clips/cmu_131_01.bvh");
//! let suit = SimulatedSuit::new(ClipSource::File(clip.into()));
//! let mut app = App::new();
//! app.add_plugins((
//!     TaskPoolPlugin::default(),
//!     bevy_time::TimePlugin,
//!     bevy_transform::TransformPlugin,
//!     MocapPlugin::new().with_source(MocapSource::Simulated(suit)),
//! ));
//! app.update();
//! assert_eq!(app.world().resource::<MocapLinks>().link_count(), 5); // the suit's five links
//! ```
//!
//! **Spawn an actor with a glTF rig**: a [`MocapActor`](actor::MocapActor) (which sensor is
//! on which bone) and, below it, the character's scene with a [`SceneRig`](rig::SceneRig);
//! once the scene is ready the rig binds itself by joint names and [`RigBound`](rig::RigBound)
//! fires. The built-in body instead: `(MocapActor::ten_sensor_suit(1.75), Mannequin)`.
//!
//! ```
//! # use bevy_ecs::prelude::*;
//! # use bevy_asset::AssetServer;
//! # use bevy_transform::components::Transform;
//! use bevy_mocap::prelude::*;
//! use bevy_world_serialization::WorldAssetRoot;
//!
//! fn spawn_character(mut commands: Commands, assets: Res<AssetServer>) {
//!     commands
//!         .spawn((MocapActor::ten_sensor_suit(1.75), Transform::default()))
//!         .with_child((
//!             WorldAssetRoot(assets.load("character.glb#Scene0")),
//!             SceneRig::detect(),
//!         ));
//! }
//!
//! fn on_bound(bound: On<RigBound>) {
//!     println!("{} bones; no node for {:?}", bound.bones, bound.report.unmapped);
//! }
//! # let _ = (bevy_ecs::system::IntoSystem::into_system(spawn_character), on_bound);
//! ```
//!
//! **Calibrate** (the person holds a T-pose, then the ski pose, as
//! [`CalibrationInProgress`](calibration::CalibrationInProgress) says), **record** a take
//! (BVH, or glTF for a `.glb` path) and **record a clip** for `AnimationPlayer`:
//!
//! ```
//! # use bevy_ecs::prelude::*;
//! use bevy_mocap::prelude::*;
//! use bevy_mocap::take_clip::StartClipRecording;
//!
//! fn calibrate(actor: Single<Entity, With<MocapActor>>, mut commands: Commands) {
//!     commands.write_message(StartCalibration { actor: *actor });
//! }
//!
//! fn record(bound: On<CalibrationFinished>, mut commands: Commands) {
//!     commands.write_message(StartRecording::new(bound.entity, "take.glb"));
//!     commands.write_message(StartClipRecording { actor: bound.entity });
//! }
//!
//! fn failed(failed: On<CalibrationFailed>) {
//!     eprintln!("calibration failed: {}", failed.error);
//! }
//! # let _ = (bevy_ecs::system::IntoSystem::into_system(calibrate), record, failed);
//! ```
//!
//! **Layer over animation**: mocap writes run after Bevy's `AnimationSystems`; a
//! [`MocapLayer`](layer::MocapLayer) blends it over whatever the character's
//! `AnimationPlayer` plays, per joint, and fades with its weight:
//!
//! ```
//! # use bevy_ecs::prelude::*;
//! use bevy_mocap::prelude::*;
//!
//! fn arms_from_mocap(actor: Single<Entity, With<MocapActor>>, mut commands: Commands) {
//!     commands
//!         .entity(*actor)
//!         .insert(MocapLayer::masked(1.0, JointMask::ARMS | JointMask::HEAD));
//! }
//!
//! fn fade_out(mut layers: Query<&mut MocapLayer>, time: Res<bevy_time::Time>) {
//!     for mut layer in &mut layers {
//!         layer.weight = (layer.weight - time.delta_secs()).max(0.0);
//!     }
//! }
//! # let _ = (
//! #     bevy_ecs::system::IntoSystem::into_system(arms_from_mocap),
//! #     bevy_ecs::system::IntoSystem::into_system(fade_out),
//! # );
//! ```
//!
//! ## Data flow and schedule
//! [`MocapSystems`] is one chained set per schedule; its docs give the order:
//! - `PreUpdate`, [`MocapSystems::Ingest`]: sources are drained into [`SensorReadings`]
//!   (latest orientation per sensor plus this frame's samples, status) and
//!   [`SensorSample`] messages; raw sensors are fused on the host per sample.
//! - `PostUpdate`, before `TransformSystems::Propagate`: [`MocapSystems::Calibrate`] runs
//!   calibration procedures, [`MocapSystems::Solve`] turns readings into canonical
//!   segment rotations ([`ActorPose`]), [`MocapSystems::WritePose`] writes the rig's joint
//!   `Transform`s. A sample that arrives before `PreUpdate` of frame N is therefore visible
//!   in `Transform` and `GlobalTransform` in frame N.
//!
//! ## Frames
//! Sensor readings are `sensor → sensor-world` (Z-up); actors' solved rotations are
//! `bone_to_world` in actor space (Bevy convention: right-handed, Y up), with the actor
//! facing +Z at calibration; rigs map that into their own space ([`rig`]). See
//! `mocap_core::frames` and `mocap_core::solve`.

pub mod actor;
pub mod calibration;
pub mod heading;
mod ingest;
pub mod layer;
#[cfg(feature = "mannequin")]
pub mod mannequin;
pub mod playback;
pub mod readings;
pub mod recording;
pub mod rig;
pub mod root;
pub mod sensor_map;
mod solve;
pub mod sources;
#[cfg(feature = "animation")]
pub mod take_clip;
pub mod tilt;
pub mod vmc;

pub use ingest::MocapLinks;
pub use solve::YawHold;

use bevy_app::{
    AnimationSystems, App, Plugin, PluginGroup, PluginGroupBuilder, PostUpdate, PreUpdate, Startup,
};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::common_conditions::{any_with_component, on_message};
use bevy_transform::TransformSystems;

/// Sends an outcome both ways: triggered on its entity (observers) and written as a
/// message of the same type (systems reading a stream with `MessageReader`).
pub(crate) fn announce<'a, E>(commands: &mut Commands, event: E)
where
    E: Message + Clone + bevy_ecs::event::Event<Trigger<'a>: Default>,
{
    commands.write_message(event.clone());
    commands.trigger(event);
}

/// Everything most apps need.
pub mod prelude {
    pub use crate::actor::{ActorPose, MocapActor};
    pub use crate::calibration::{
        CalibrationFailed, CalibrationFailure, CalibrationFinished, CalibrationInProgress,
        CalibrationStarted, HeadingReset, ResetHeading, StartCalibration,
    };
    pub use crate::heading::ActorHeading;
    pub use crate::layer::{JointMask, JointWeights, MocapLayer};
    pub use crate::playback::BvhPlayback;
    pub use crate::readings::{GyroClipped, SensorReadings, SensorSample, UnknownSensor};
    pub use crate::recording::{
        RecordingError, RecordingFailed, RecordingFinished, RecordingStarted, RigTakeWritten,
        StartRecording, StopRecording,
    };
    pub use crate::rig::{
        BindSceneRig, CanonicalRig, MocapJoint, MocapRig, NamePreset, RigBindFailed, RigBound,
        RigNaming, SceneRig, spawn_canonical_rig,
    };
    #[cfg(feature = "mannequin")]
    pub use crate::rig::{Mannequin, MannequinBody};
    pub use crate::root::{ActorFreeFall, ActorRootMotion, ResetActorPosition};
    pub use crate::sources::{ClipSource, MocapSource, SerialSource, SimulatedSuit, SlimeVrSource};
    pub use crate::tilt::ActorAccelerationTilt;
    pub use crate::vmc::{ResetVmcHeading, VmcFailed, VmcOut, VmcPerformer};
    pub use crate::{MocapConfig, MocapLinks, MocapPlugin, MocapSettings, MocapSystems};
}

/// The plugin's systems, in order. Each variant runs in the schedule named in its docs;
/// `Calibrate`, `Solve`, `WritePose` and `Record` are chained and run before
/// `TransformSystems::Propagate`.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MocapSystems {
    /// `PreUpdate`: drain sources into [`SensorReadings`] and [`SensorSample`] messages.
    Ingest,
    /// `PostUpdate`: run calibration procedures.
    Calibrate,
    /// `PostUpdate`: solve actors ([`ActorPose`]).
    Solve,
    /// `PostUpdate`, after Bevy's `AnimationSystems`: write rig joint transforms (over
    /// or blended with the animation's, see [`layer`]).
    WritePose,
    /// `PostUpdate`: feed recorders (see [`recording`]).
    Record,
}

/// What the plugin sets up at `Startup` (sources, host fusion, the recordings folder):
/// chosen on [`MocapPlugin`]'s builder, read once. Changing it later has no effect; the
/// tunables of a running app are in [`MocapSettings`].
#[derive(Resource, Clone, Debug, Default)]
pub struct MocapConfig {
    /// Sources in link order.
    pub sources: Vec<sources::MocapSource>,
    /// Host fusion for raw sensors and smoothing of fused ones (made when the sources
    /// open).
    pub fusion: sources::FusionSettings,
    /// Where takes are recorded; unfinished journals found here at startup are listed in
    /// [`recording::RecoverableTakes`].
    pub recordings_dir: Option<std::path::PathBuf>,
}

/// Tunables of the running plugin (read every frame; change them at any time).
#[derive(Resource, Clone, Debug)]
pub struct MocapSettings {
    /// A sensor is stale after this many seconds without a sample (`f64::INFINITY`:
    /// never). A value that is not a number of seconds (NaN, negative) counts as the
    /// default, 0.5.
    pub stale_after: f64,
}

impl Default for MocapSettings {
    fn default() -> Self {
        MocapSettings { stale_after: 0.5 }
    }
}

impl MocapSettings {
    /// [`MocapSettings::stale_after`] as used: the default for a value that is not a
    /// non-negative number of seconds.
    pub fn stale_after(&self) -> f64 {
        if self.stale_after >= 0.0 {
            self.stale_after
        } else {
            MocapSettings::default().stale_after
        }
    }
}

/// The plugin group: [`MocapCorePlugin`] (config, sets, messages), [`MocapIngestPlugin`]
/// (sources), [`MocapActorPlugin`] (calibration, solve, rig writes), [`MocapRecordingPlugin`]
/// (takes). Each can be replaced
/// or disabled through the group builder.
#[derive(Default)]
pub struct MocapPlugin {
    config: MocapConfig,
    settings: MocapSettings,
}

impl MocapPlugin {
    /// No sources yet.
    pub fn new() -> Self {
        MocapPlugin::default()
    }

    /// Adds a source (links are numbered in the order sources are added): a
    /// [`sources::SerialSource`], a [`sources::SimulatedSuit`], a
    /// [`sources::SlimeVrSource`] or a [`sources::MocapSource`].
    pub fn with_source(mut self, source: impl Into<sources::MocapSource>) -> Self {
        self.config.sources.push(source.into());
        self
    }

    /// Host fusion for raw sensors (default: the VQF-class filter for every sensor) and
    /// smoothing of fused ones (default: adaptive).
    pub fn with_fusion(mut self, fusion: sources::FusionSettings) -> Self {
        self.config.fusion = fusion;
        self
    }

    /// Where takes go: unfinished journals found there at startup are listed in
    /// [`recording::RecoverableTakes`].
    pub fn with_recordings_dir(mut self, dir: impl Into<std::path::PathBuf>) -> Self {
        self.config.recordings_dir = Some(dir.into());
        self
    }

    /// The running plugin's initial tunables ([`MocapSettings`]).
    pub fn with_settings(mut self, settings: MocapSettings) -> Self {
        self.settings = settings;
        self
    }
}

impl PluginGroup for MocapPlugin {
    fn build(self) -> PluginGroupBuilder {
        let group = PluginGroupBuilder::start::<Self>()
            .add(MocapCorePlugin {
                config: self.config,
                settings: self.settings,
            })
            .add(MocapIngestPlugin)
            .add(MocapActorPlugin)
            .add(MocapRecordingPlugin)
            .add(MocapVmcPlugin);
        #[cfg(feature = "animation")]
        let group = group.add(MocapClipPlugin);
        group
    }
}

/// Takes recorded into Bevy `AnimationClip`s ([`take_clip`]; feature `animation`).
#[cfg(feature = "animation")]
pub struct MocapClipPlugin;

#[cfg(feature = "animation")]
impl Plugin for MocapClipPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<take_clip::StartClipRecording>()
            .add_message::<take_clip::StopClipRecording>()
            .add_message::<take_clip::ClipRecorded>()
            .add_message::<take_clip::ClipRecordingFailed>()
            .add_systems(
                PostUpdate,
                (
                    take_clip::start_clip_recordings
                        .run_if(on_message::<take_clip::StartClipRecording>),
                    take_clip::record_clip_frames
                        .run_if(any_with_component::<take_clip::ClipRecording>),
                    take_clip::stop_clip_recordings
                        .run_if(on_message::<take_clip::StopClipRecording>),
                )
                    .chain()
                    .in_set(MocapSystems::Record),
            );
    }
}

/// VMC in and out for actors ([`vmc`]: [`vmc::VmcPerformer`], [`vmc::VmcOut`]).
pub struct MocapVmcPlugin;

impl Plugin for MocapVmcPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<vmc::ResetVmcHeading>()
            .add_message::<vmc::VmcFailed>()
            .add_observer(vmc::start_performer)
            .add_observer(vmc::stop_performer)
            .add_observer(vmc::start_output)
            .add_observer(vmc::stop_output)
            .add_systems(
                PostUpdate,
                (
                    vmc::drive_performers
                        .run_if(any_with_component::<vmc::VmcInput>)
                        .in_set(MocapSystems::Solve)
                        .after(solve::solve_actors)
                        .before(playback::play),
                    vmc::send_outputs
                        .run_if(any_with_component::<vmc::VmcOutput>)
                        .after(MocapSystems::Solve)
                        .before(MocapSystems::Record),
                ),
            );
    }
}

/// Resources, messages and system-set order.
pub struct MocapCorePlugin {
    /// Sources.
    pub config: MocapConfig,
    /// Settings.
    pub settings: MocapSettings,
}

impl Plugin for MocapCorePlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.config.clone())
            .insert_resource(self.settings.clone())
            .init_resource::<readings::SensorReadings>()
            .add_message::<readings::SensorSample>()
            .add_message::<readings::UnknownSensor>()
            .add_message::<readings::GyroClipped>()
            .add_message::<calibration::StartCalibration>()
            .add_message::<calibration::ResetHeading>()
            .add_message::<calibration::CalibrationStarted>()
            .add_message::<calibration::CalibrationFinished>()
            .add_message::<calibration::CalibrationFailed>()
            .add_message::<calibration::HeadingReset>()
            .add_message::<recording::RecordingStarted>()
            .add_message::<recording::RecordingFinished>()
            .add_message::<recording::RecordingFailed>()
            .add_message::<recording::RigTakeWritten>()
            .add_message::<rig::RigBound>()
            .add_message::<rig::RigBindFailed>()
            .add_message::<root::ResetActorPosition>()
            .add_message::<recording::StartRecording>()
            .add_message::<recording::StopRecording>()
            .configure_sets(PreUpdate, MocapSystems::Ingest)
            .configure_sets(
                PostUpdate,
                (
                    MocapSystems::Calibrate,
                    MocapSystems::Solve,
                    MocapSystems::WritePose,
                    MocapSystems::Record,
                )
                    .chain()
                    .before(TransformSystems::Propagate),
            )
            // Mocap writes win over (or blend with, see `layer`) Bevy's animation.
            .configure_sets(PostUpdate, MocapSystems::WritePose.after(AnimationSystems));
    }
}

/// Opens sources at `Startup`, drains them in `PreUpdate`.
pub struct MocapIngestPlugin;

impl Plugin for MocapIngestPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, ingest::open_sources).add_systems(
            PreUpdate,
            ingest::drain_sources.in_set(MocapSystems::Ingest),
        );
    }
}

/// Recording takes ([`recording`]).
pub struct MocapRecordingPlugin;

impl Plugin for MocapRecordingPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, recording::find_recoverable)
            .add_systems(
                PostUpdate,
                (
                    // No sync point between them: a recorder started this frame is fed
                    // from the next one, and a start sees the recordings as they were
                    // when the frame began.
                    (
                        recording::feed_recordings
                            .run_if(any_with_component::<recording::ActiveRecording>),
                        recording::report_recordings
                            .run_if(any_with_component::<recording::ActiveRecording>),
                        recording::start_recordings.run_if(
                            on_message::<recording::StartRecording>
                                .or_eager(on_message::<recording::StopRecording>),
                        ),
                    )
                        .chain_ignore_deferred(),
                    recording::poll_rig_conversions
                        .run_if(any_with_component::<recording::RigConversion>),
                )
                    .in_set(MocapSystems::Record),
            );
    }
}

/// Calibration, solving and rig writes for every [`actor::MocapActor`].
pub struct MocapActorPlugin;

impl Plugin for MocapActorPlugin {
    fn build(&self, app: &mut App) {
        app.add_observer(actor::fit_to_actor::<root::ActorRootMotion>)
            .add_observer(actor::fit_to_actor::<heading::ActorHeading>)
            .add_observer(heading::restart_when_calibrated)
            .add_observer(heading::restart_when_heading_reset)
            .add_observer(actor::fit_to_actor::<tilt::ActorAccelerationTilt>)
            .add_observer(tilt::restart_when_calibrated)
            .add_observer(tilt::restart_when_heading_reset)
            .add_observer(root::stand_at_origin_when_calibrated)
            .add_systems(
                PostUpdate,
                (
                    calibration::calibrate
                        .run_if(
                            on_message::<calibration::StartCalibration>
                                .or_eager(on_message::<calibration::ResetHeading>)
                                .or_eager(any_with_component::<calibration::CalibrationInProgress>),
                        )
                        .in_set(MocapSystems::Calibrate),
                    (
                        root::reset_actor_positions.run_if(on_message::<root::ResetActorPosition>),
                        heading::lose_clipped_headings.run_if(
                            |r: Option<Res<readings::SensorReadings>>| {
                                r.is_some_and(|r| !r.clipped_this_frame().is_empty())
                            },
                        ),
                        solve::solve_actors,
                        playback::play.run_if(any_with_component::<playback::BvhPlayback>),
                    )
                        .chain()
                        .in_set(MocapSystems::Solve),
                    (
                        layer::capture_animated.run_if(any_with_component::<layer::MocapLayer>),
                        (solve::write_rigs, rig::write_rig_roots),
                        layer::blend_layers.run_if(any_with_component::<layer::MocapLayer>),
                    )
                        .chain()
                        .in_set(MocapSystems::WritePose),
                ),
            );
        app.add_observer(rig::constructor::bind_scene_rig)
            .add_observer(rig::constructor::build_canonical_rig);
        #[cfg(feature = "scene")]
        app.add_observer(rig::constructor::scene_ready);
        #[cfg(feature = "mannequin")]
        app.add_observer(rig::constructor::dress_mannequin);
    }
}
