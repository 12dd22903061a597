//! # VMC: poses over OSC/UDP
//!
//! The [Virtual Motion Capture protocol](https://protocol.vmc.info/) is how tracking apps
//! and avatar apps exchange a humanoid's pose (VSeeFace, VNyan, Warudo,
//! VirtualMotionCapture, SlimeVR, mocopi's PC app): OSC messages over UDP, usually one
//! OSC bundle per frame. This module is both sides of it, Bevy-free, with OSC encoded and
//! decoded by the [`rosc`] crate:
//!
//! - **VMC out** ([`VmcSender`], [`performer_bundle`]): a solved [`Pose`] of a
//!   [`Skeleton`] as a *performer*: `/VMC/Ext/Root/Pos`, one `/VMC/Ext/Bone/Pos` per bone
//!   the skeleton has, `/VMC/Ext/OK` and `/VMC/Ext/T`, in one bundle, to any number of
//!   `host:port` targets (default port [`DEFAULT_PORT`], 39539, where marionettes listen).
//! - **VMC in** ([`VmcReceiver`]): a *marionette*: one thread, one UDP socket, every bone
//!   and root message turned into our axes and kept as the current state; each datagram
//!   that changed it is delivered as a [`VmcFrame`] (a snapshot) over a bounded channel.
//!   [`VmcFrame::pose`] makes a pose of any of our skeletons from it: a bone-level source,
//!   no sensor calibration needed; [`VmcFrame::heading`] and [`VmcFrame::turned`] make
//!   a heading reset. Malformed datagrams and messages are counted by kind
//!   ([`VmcErrorKind`]), never panic, and memory stays bounded (fixed-size state, bounded
//!   channel whose overflow is counted).
//! - **Recording a performer** ([`stand_in_readings`], [`stand_in_calibration`]): each
//!   joint as a stand-in sensor reading its world rotation, so the sensor recorder takes
//!   it as it is (used by `mocap record --vmc` and the Bevy plugin).
//!
//! ## Messages
//!
//! | address | arguments | here |
//! |---|---|---|
//! | `/VMC/Ext/Root/Pos` | name (s), px py pz (f), qx qy qz qw (f) [, scale, offset: ignored] | the avatar root's transform |
//! | `/VMC/Ext/Bone/Pos` | name (s), px py pz (f), qx qy qz qw (f) | one bone, **local** to its Unity humanoid parent |
//! | `/VMC/Ext/OK` | loaded (i) [, calibration state (i), calibration mode (i) [, tracking status (i)]] | sent: `1 3 0 1` once calibrated (`1 2 0 0` while calibrating); read: kept in the stats |
//! | `/VMC/Ext/T` | time (f, seconds) | sent: the frame's time on the sensor clock; read: the frame's sender time |
//!
//! Bone names are Unity's `HumanBodyBones` names, which are [`Joint::name`]'s. Bones we do
//! not model (fingers, eyes, jaw) are counted as ignored, as are other addresses
//! (blend shapes, cameras, trackers).
//!
//! ## Frames
//!
//! VMC positions and rotations are Unity's: **left-handed, Y up, +Z forward, +X right**.
//! Our skeleton ([`mocap_core::skeleton`]) lives in the right-handed Bevy world, Y up,
//! and faces **+Z** at calibration with its left at +X. A Unity humanoid also faces +Z,
//! with its left at −X. So the two frames differ by a mirror of the X axis and nothing
//! else ([`axes`]): a position `(x, y, z)` is `(−x, y, z)` in the other frame, and a
//! rotation quaternion `(x, y, z, w)` is `(x, −y, −z, w)` (the mirror `M` turns a rotation
//! `R` into `M R M`: the axis is mirrored *and*, the mirror flipping handedness, the angle
//! changes sign). Both maps are their own inverse and keep products (`M A M · M B M =
//! M AB M`), so local rotations can be converted bone by bone and composed in either
//! frame. A Bevy scene that wants the actor to look along Bevy's forward (−Z) turns it
//! 180° about Y, as for BVH clips.
//!
//! **Bone rotations are local** (`bone_to_parent`) relative to a T-pose in which every
//! bone rotation is identity: the rest pose of our skeleton and of VRM's normalised
//! humanoid, which is what VMC apps exchange. Positions are local offsets in the parent's
//! frame, metres; for `Hips` its position under the root.
//!
//! **What we send**: the root at the origin with identity rotation, `Hips` at the pose's
//! root position with its world rotation, every other bone with its rest offset and local
//! rotation. **What we read**: the root transform (identity until one arrives) is applied
//! on top of `Hips`, so senders that put the avatar's position in the root and those that
//! put it in `Hips` both work. A bone the sender never sent keeps the T-pose (identity
//! local rotation); a sender without `UpperChest` (whose `Neck` and shoulders hang from
//! `Chest`) and a skeleton of ours without it both come out right, because world
//! rotations are composed over the full hierarchy ([`Joint::parent`]) and made local
//! again on the target skeleton's own parents.
//!
//! ```no_run
//! use mocap_ingest::vmc::{VmcReceiver, VmcReceiverConfig};
//! use mocap_core::skeleton::Skeleton;
//! let receiver = VmcReceiver::start(VmcReceiverConfig::on_port(39539))?;
//! let body = Skeleton::humanoid(1.75).unwrap();
//! for frame in receiver.receiver().iter() {
//!     let pose = frame.pose(&body);
//!     println!("hips at {:?}", pose.root_position);
//! }
//! # Ok::<(), mocap_ingest::vmc::VmcError>(())
//! ```
//!
//! The wire format is documented in `docs/PROTOCOL.md` ("VMC (OSC over UDP)").
//!
//! [`Pose`]: mocap_core::skeleton::Pose
//! [`Skeleton`]: mocap_core::skeleton::Skeleton
//! [`Joint::name`]: mocap_core::skeleton::Joint::name
//! [`Joint::parent`]: mocap_core::skeleton::Joint::parent

pub mod axes;
mod error;
mod frame;
mod message;
mod receiver;
mod sender;
mod stand_in;
mod timeline;

pub use error::{VmcError, VmcErrorCounts, VmcErrorKind};
pub use frame::{BoneTransform, VmcFrame};
pub use message::{
    CalibrationState, ParsedMessage, VmcStatus, parse_message, performer_bundle, status_bundle,
};
pub use receiver::{VmcDecoder, VmcReceiver, VmcReceiverConfig, VmcStats};
pub use sender::{VmcSender, parse_target};
pub use stand_in::{
    STAND_IN_LINK, StandInReading, stand_in_calibration, stand_in_heading, stand_in_joint,
    stand_in_key, stand_in_readings, stand_in_root_motion,
};
pub use timeline::Timeline;

/// The port VMC marionettes (receivers) listen on by default.
pub const DEFAULT_PORT: u16 = 39539;

/// Address of the root transform message.
pub const ROOT_POS: &str = "/VMC/Ext/Root/Pos";
/// Address of a bone's local transform message.
pub const BONE_POS: &str = "/VMC/Ext/Bone/Pos";
/// Address of the availability / calibration state message.
pub const OK: &str = "/VMC/Ext/OK";
/// Address of the sender's time message.
pub const TIME: &str = "/VMC/Ext/T";
