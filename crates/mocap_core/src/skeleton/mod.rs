//! The canonical humanoid skeleton, its poses and forward kinematics, and where sensors
//! are strapped on it.
//!
//! ## Frames and units
//! The skeleton lives in the Bevy-style world: right-handed, **+Y up**. In its own rest
//! frame the character **faces +Z** (its left is +X, its right −X), as glTF and VRM 1.0
//! humanoids and BVH clips (CMU, Mixamo) do, so those assets and clips need no extra turn.
//! A Bevy scene that wants the character to look along Bevy's forward (−Z) rotates the
//! root by 180° about Y. The rest pose is a T-pose: arms straight along ±X, legs straight
//! down, feet on `y = 0`, every bone rotation identity. Lengths are metres, angles radians.
//!
//! A [`Pose`] holds one local rotation per [`Joint`], `bone_to_parent`, plus the world
//! position of `Hips`. [`Skeleton::forward_kinematics`] turns it into a [`WorldPose`]:
//! each bone's `bone_to_world` rotation and each joint's world position:
//!
//! ```text
//! world_rot[j] = world_rot[parent] * local_rot[j]
//! world_pos[j] = world_pos[parent] + world_rot[parent] * offset[j]
//! ```
//!
//! | item | what it is |
//! |---|---|
//! | [`Joint`] | the 22 named joints (Unity `HumanBodyBones` / VRM names) and their hierarchy |
//! | [`Skeleton`] | which joints a body has and their rest offsets; [`Skeleton::humanoid`] scales [`proportions`] by stature |
//! | [`Pose`], [`WorldPose`] | local rotations in, world rotations and positions out |
//! | [`PoseClip`] | poses at a frame rate, sampled at any time by slerp |
//! | [`SensorPreset`] | the 10-, 6- and 17-sensor layouts: sensor index → segment |
//!
//! ```
//! use mocap_core::skeleton::{Joint, Skeleton};
//! use glam::Quat;
//!
//! let body = Skeleton::humanoid(1.75).unwrap();
//! let mut pose = body.rest_pose();
//! // Lower the left arm 90° to the side: turn the upper arm about +Z (the facing axis).
//! pose.set_rotation(Joint::LeftUpperArm, Quat::from_rotation_z(-90f32.to_radians()));
//! let world = body.forward_kinematics(&pose);
//! let shoulder = world.position(Joint::LeftUpperArm).unwrap();
//! let elbow = world.position(Joint::LeftLowerArm).unwrap();
//! assert!((elbow - shoulder).normalize().abs_diff_eq(-glam::Vec3::Y, 1e-5));
//! ```

mod clip;
mod hierarchy;
mod joint;
mod pose;
pub mod proportions;
mod sensors;

pub(crate) use clip::resampled_frame_count;
/// The statures, metres, an actor is taken to have: a person, child to tall adult.
/// Anything outside is a mistake (centimetres given as metres, a unit slip), not a body.
pub const STATURE_RANGE_M: std::ops::RangeInclusive<f32> = 0.5..=2.5;

pub use clip::{ClipError, MAX_FRAMES, PoseClip};
pub use hierarchy::{Bone, HumanoidSpec, Skeleton, SkeletonError};
pub use joint::{Joint, Side, UnknownJoint};
pub use pose::{Pose, WorldPose};
pub use sensors::{SensorPreset, SensorSite, UnknownPreset};
