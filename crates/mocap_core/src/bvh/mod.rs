//! BVH (Biovision Hierarchy) motion files: reading, writing, and retargeting onto the
//! canonical [`skeleton`](crate::skeleton).
//!
//! ## Frames and units
//! BVH is Y-up and right-handed. A joint's rotation channels are Euler angles in
//! **degrees**, composed as *intrinsic* rotations in the listed order —
//! `R = R(first) · R(second) · R(third)` acting on column vectors — exactly as Blender and
//! three.js read them ([`euler`]). The rotation is `bone_to_parent`. Position channels
//! replace the OFFSET (component by component). Lengths are in the file's units (CMU:
//! about 0.0564 m; ours: metres). [`Bvh`] keeps the numbers exactly as read, in f64.
//!
//! | item | what it does |
//! |---|---|
//! | [`Bvh::parse`] | reads any channel order/count, End Sites, tabs/spaces, LF/CR/CRLF, exponents; errors with line numbers ([`BvhError`]); bounded work ([`MAX_DEPTH`], frames backed by lines) |
//! | [`write::to_string`], [`write::write`] | conventional output: tabs, LF, fixed decimals, position + 3 rotations on the root, 3 rotations elsewhere |
//! | [`Bvh::to_conventional`], [`Bvh::resample`] | re-encode into another rotation order; change frame rate by slerp |
//! | [`NamePreset`], [`JointMap`] | which BVH joint plays which canonical joint (CMU ×2, Mixamo, VRM) |
//! | [`retarget`], [`Retargeter`] | BVH clip → canonical [`PoseClip`](crate::skeleton::PoseClip), T-pose-relative |
//! | [`from_pose_clip`] | canonical poses → BVH |
//!
//! ```
//! use mocap_core::bvh::{self, Bvh, NamePreset, WriteOptions};
//! use mocap_core::skeleton::Skeleton;
//!
//! let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n0 90 0 0 0 0 0 30 0\n";
//! let clip = Bvh::parse(text).unwrap();
//! assert_eq!(clip.joints()[1].name, "Spine");
//! let out = bvh::write::to_string(&clip, &WriteOptions::default());
//! assert!(out.contains("\tCHANNELS 3 Zrotation Xrotation Yrotation\n"));
//!
//! // Onto the canonical body (names matched by the VRM/Unity preset: Hips, Spine).
//! let body = Skeleton::humanoid(1.75).unwrap();
//! let poses = bvh::retarget(&clip, NamePreset::Vrm.map(&clip), &body).unwrap();
//! assert_eq!(poses.poses().len(), 1);
//! ```

mod canonical;
mod error;
pub mod euler;
pub(crate) mod layout;
mod lexer;
mod model;
mod names;
mod parse;
mod resample;
mod retarget;
pub mod write;

pub use canonical::{from_pose_clip, skeleton_joints};
pub use error::BvhError;
pub use euler::{Axis, EulerOrder, UnknownOrder};
pub use layout::own_order;
pub use model::{
    Bvh, BvhJoint, Channel, FRAME_TIME_RANGE, InvalidBvh, WorldTransform, frame_time_is_usable,
};
pub use names::{JointMap, NamePreset, UnknownNamePreset, names_match};
pub use parse::MAX_DEPTH;
pub use retarget::{RetargetError, Retargeter, retarget};
pub use write::WriteOptions;

impl Bvh {
    /// Reads a BVH file from its text or bytes (see [`BvhError`] for what can go wrong).
    pub fn parse(input: impl AsRef<[u8]>) -> Result<Bvh, BvhError> {
        parse::parse(input.as_ref())
    }

    /// The clip as BVH text (see [`write`]).
    pub fn to_bvh_string(&self, options: &WriteOptions) -> String {
        write::to_string(self, options)
    }
}
