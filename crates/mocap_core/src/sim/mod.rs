//! The simulated sensor suit: a faithful stand-in for real hardware, so the whole pipeline
//! can be used and tested without sensors.
//!
//! A BVH clip is retargeted onto the canonical [`Skeleton`]; a [`Timeline`] puts a
//! calibration prelude (T-pose, then ski pose) before it; a [`Suit`] straps virtual
//! sensors on the segments of a [`crate::skeleton::SensorPreset`] with random mounting
//! rotations and offsets, and samples them at a fixed rate with MPU-6050-level errors
//! ([`ImuErrors`]), in fused (DMP-like quaternions) or raw (gyro, accel, optional
//! magnetometer) mode. [`LinkEncoder`] turns samples into the bytes of either wire protocol,
//! with dropped samples, flipped bits, garbage bursts and outages; [`SuitStream`] does
//! both per tick for every link. Ground truth (pose,
//! segment and sensor orientations) comes with every sample. Same seed, same simulation.
//!
//! ```
//! use mocap_core::sim::{Suit, SuitConfig, load_clip};
//! # let bvh = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/clips/cmu_131_01.bvh")).unwrap();
//! let config = SuitConfig::default();
//! let (skeleton, clip) = load_clip(&bvh, config.body_height).unwrap();
//! let mut suit = Suit::new(config, skeleton, clip).unwrap();
//! let mut samples = Vec::new();
//! suit.step(&mut samples);
//! assert_eq!(samples.len(), 10); // the thesis' ten sensors
//! ```

mod imu_model;
mod links;
mod received;
mod rng;
mod stream;
mod suit;
pub mod synthetic;
mod timeline;

pub use imu_model::{ImuErrors, MagneticField};
pub use links::{FaultCounts, LateLinks, LinkDelivery, LinkEncoder, LinkFaults};
pub use received::ReceivedSuit;
pub use rng::SimRng;
pub use stream::SuitStream;
pub use suit::{
    SensorTruth, SimError, SimSample, Suit, SuitConfig, SuitMode, VirtualSensor, link_of,
};
pub use timeline::{LOOP_BLEND, Prelude, Timeline, looped_clip_pose, ski_pose};

use crate::bvh::{Bvh, NamePreset, retarget};
use crate::skeleton::{PoseClip, Skeleton};

/// Why a clip could not be loaded for simulation.
#[derive(Debug, thiserror::Error)]
pub enum ClipLoadError {
    /// The BVH did not parse.
    #[error(transparent)]
    Bvh(#[from] crate::bvh::BvhError),
    /// No joint-name preset matches the file's joint names.
    #[error(
        "no joint-name preset matches this BVH's joint names (supported: CMU, Mixamo, VRM, canonical)"
    )]
    UnknownNames,
    /// Retargeting failed.
    #[error(transparent)]
    Retarget(#[from] crate::bvh::RetargetError),
    /// Bad body height.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Parses a BVH file, builds the canonical skeleton for `body_height` and retargets the
/// clip onto it.
pub fn load_clip(
    bvh_bytes: &[u8],
    body_height: f32,
) -> Result<(Skeleton, PoseClip), ClipLoadError> {
    if !(0.5..=2.5).contains(&body_height) {
        return Err(SimError::BadHeight(body_height).into());
    }
    let bvh = Bvh::parse(bvh_bytes)?;
    let preset = NamePreset::detect(&bvh).ok_or(ClipLoadError::UnknownNames)?;
    let skeleton =
        Skeleton::humanoid(body_height).map_err(|e| SimError::Skeleton(e.to_string()))?;
    let clip = retarget(&bvh, preset.map(&bvh), &skeleton)?;
    Ok((skeleton, clip))
}
