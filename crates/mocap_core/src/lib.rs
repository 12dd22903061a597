//! # mocap_core
//!
//! The Bevy-free heart of bevy_mocap: everything that is pure data, math or file and
//! wire formats, so it can be tested quickly and reused by the CLI, the ingest threads,
//! the firmware tests and the Bevy plugin alike. Its only math dependency is `glam`, at the
//! version `bevy_math` uses, so quaternions flow into Bevy unchanged.
//!
//! | module | what it holds |
//! |---|---|
//! | [`sample`] | what a sensor sends: ids, payloads (quaternion, raw IMU, status), units |
//! | [`protocol`] | the seed text protocol (v1) and the binary framed protocol (v2): streaming decoders and encoders |
//! | [`frames`] | the coordinate frames and units used everywhere, written down once |
//! | [`skeleton`] | the canonical humanoid: joints, rest offsets from body height, poses, forward kinematics, sensor placements |
//! | [`bvh`] | BVH motion files: reader, writer, Euler conventions, joint-name presets, retargeting onto the canonical skeleton |
//! | [`sim`] | the simulated sensor suit: calibration prelude, virtual sensors with MPU-6050 errors, link faults, ground truth |
//! | [`solve`] | sensor → bone mapping, pose capture, two-pose and T-pose calibration, heading reset, filling unmeasured bones |
//! | [`fusion`] | orientation filters turning raw gyro/accel/mag samples into sensor → earth quaternions |
//! | [`mannequin`] | the procedural mannequin's geometry (positions, normals, skin) for a canonical skeleton |
//! | [`panic_message`](mod@panic_message) | the text of a caught panic, for worker threads that report one |
//!
//! ## Frames and units, in one sentence
//! Sensors report orientation as a unit quaternion rotating vectors from the *sensor* frame
//! to that sensor's own *sensor-world* frame (gravity along its −Z for the MPU-6050 DMP, an
//! arbitrary yaw); angular rates are rad/s, accelerations m/s², magnetic field µT, device
//! time µs. The Bevy world is right-handed, Y up, −Z forward. See [`frames`].

pub mod frames;
pub mod fusion;
pub mod mannequin;
pub mod panic_message;
pub mod protocol;

pub mod bvh;
pub mod sample;
pub mod sim;
pub mod skeleton;
pub mod solve;

pub use glam;
pub use sample::{DecodedSample, Payload, RawImu, SensorId, Status};
