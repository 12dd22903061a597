//! # SlimeVR trackers over UDP
//!
//! A server for trackers that speak SlimeVR's tracker protocol (version
//! [`wire::PROTOCOL_VERSION`], as SlimeVR's tracker firmware implements it): the official
//! trackers and the many DIY and commercial boards running that firmware. They connect to
//! this server exactly as they connect to the SlimeVR server: they broadcast a handshake on
//! port 6969, we answer it, they send their sensors' info and feature flags (we answer
//! both; we read bundles), then orientations, accelerations, battery and signal strength;
//! we send heartbeats and pings so they keep us (a tracker looks for a server again after
//! 3 s without hearing from it).
//!
//! ```no_run
//! use mocap_ingest::slimevr::{SlimeConfig, SlimeEvent, SlimeServer};
//! let server = SlimeServer::start(SlimeConfig::on_port(6969))?;
//! for event in server.receiver().iter() {
//!     if let SlimeEvent::Sample(s) = event {
//!         println!("{} {:?}", s.sensor, s.sample.payload);
//!     }
//! }
//! # Ok::<(), mocap_ingest::slimevr::SlimeError>(())
//! ```
//!
//! One **sensor** is one IMU of one tracker: ([`Mac`], IMU id), [`SlimeSensorId`].
//! Samples arrive as [`SlimeSample`]s carrying the same [`mocap_core::sample::DecodedSample`]
//! serial links deliver (`sensor` = the IMU id, payload an orientation), stamped with the
//! host receive time, over one bounded channel: a consumer of serial samples needs only
//! the sensor key changed.
//!
//! **Frames.** A tracker sends its fused orientation as a unit quaternion rotating vectors
//! from the tracker's sensor frame (the IMU's axes turned by the board's mounting
//! rotation about Z) into its fusion frame: right-handed, **Z up**, heading arbitrary for
//! 6-axis fusion (magnetic for 9-axis). That is exactly our `sensor → sensor-world (Z-up)`
//! convention (`mocap_core::frames`), so the quaternion becomes a
//! [`mocap_core::sample::Payload::Orientation`] unchanged (renormalised; the bits as sent
//! stay in [`SlimeSample::wxyz`]); `mocap_core::frames::ZUP_TO_YUP` takes it to Bevy's
//! Y-up world, the same −90° about X the SlimeVR server applies for its own Y-up world.
//! Accelerations are linear (gravity removed), m/s², in the sensor frame.
//!
//! **Counting.** Packet numbers give lost, duplicated and reordered datagrams per tracker
//! and missed samples per sensor ([`sequence`]); duplicates and late samples are not
//! delivered. A tracker silent for [`SlimeConfig::stale_after`] is reported
//! [`TrackerEvent::Stale`] and [`TrackerEvent::Returned`] when it sends again. Malformed,
//! oversized and unattributable datagrams are counted by kind ([`SlimeErrorKind`]).
//! Memory is bounded: at most [`SlimeConfig::max_trackers`] trackers of at most
//! [`SlimeConfig::max_sensors_per_tracker`] sensors, fixed-size state each, and a bounded
//! channel whose overflow is counted.
//!
//! The wire format is documented in `docs/PROTOCOL.md` ("SlimeVR trackers (UDP)").

mod config;
mod core;
pub mod emulator;
mod error;
mod events;
pub mod sequence;
mod server;
mod stats;
pub mod wire;

pub use config::SlimeConfig;
pub use core::{NORM_TOLERANCE, Reply, ServerCore};
pub use error::{SlimeError, SlimeErrorCounts, SlimeErrorKind};
pub use events::{SlimeEvent, SlimeSample, SlimeSensorId, TrackerEvent};
pub use server::SlimeServer;
pub use stats::{RATE_SAMPLES, SlimeSensorStats, SlimeStats, TrackerStats};
pub use wire::{Mac, ParseSensorError};
