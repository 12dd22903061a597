//! What the SlimeVR server hands to the application: samples, stamped like serial ones,
//! and tracker state changes, over one bounded channel.

use super::wire::Mac;
use mocap_core::glam::Vec3;
use mocap_core::sample::DecodedSample;
use std::fmt;
use std::net::SocketAddr;
use std::time::Instant;

/// One IMU of one tracker: the unit a sensor map names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SlimeSensorId {
    /// The tracker's MAC address.
    pub mac: Mac,
    /// The IMU id on that tracker (0 for the main IMU, 1 for an extension, ...).
    pub imu: u8,
}

impl fmt::Display for SlimeSensorId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.mac, self.imu)
    }
}

impl std::str::FromStr for SlimeSensorId {
    type Err = super::wire::ParseSensorError;

    /// Reads `aa:bb:cc:dd:ee:ff[/imu]` (the [`fmt::Display`] form; the IMU id defaults
    /// to 0), as `--assign` and sensor maps write it.
    fn from_str(s: &str) -> Result<SlimeSensorId, Self::Err> {
        let (mac, imu) = match s.split_once('/') {
            Some((m, i)) => (
                m,
                i.parse::<u8>()
                    .map_err(|_| super::wire::ParseSensorError::Imu(i.to_owned()))?,
            ),
            None => (s, 0),
        };
        Ok(SlimeSensorId {
            mac: mac.parse()?,
            imu,
        })
    }
}

/// An orientation from a tracker, stamped with the host's receive time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlimeSample {
    /// Which IMU.
    pub sensor: SlimeSensorId,
    /// When the datagram was received.
    pub host_time: Instant,
    /// The tracker's packet number of the datagram that carried it.
    pub packet: u64,
    /// The sample as every other source delivers it: `sensor` is the IMU id,
    /// no `sequence` (packet numbers are per tracker, not per sensor: losses are
    /// counted by the server, see [`super::sequence`]), no device time, payload
    /// `Orientation(sensor → sensor-world, Z up)`, renormalised.
    pub sample: DecodedSample,
    /// The quaternion exactly as sent, `[w, x, y, z]` (bit for bit, not renormalised).
    pub wxyz: [f32; 4],
}

/// Something the server reports besides orientations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackerEvent {
    /// A tracker handshook (first time, after a reboot or a server timeout, or from a new
    /// address).
    Connected {
        /// The tracker.
        mac: Mac,
        /// Where it sends from.
        addr: SocketAddr,
        /// `false` the first time this server hears of it.
        again: bool,
    },
    /// A tracker sent nothing for the stale timeout.
    Stale {
        /// The tracker.
        mac: Mac,
    },
    /// A stale tracker is sending again.
    Returned {
        /// The tracker.
        mac: Mac,
    },
    /// Linear acceleration of an IMU, m/s², gravity removed, in the sensor frame.
    Acceleration {
        /// Which IMU.
        sensor: SlimeSensorId,
        /// When it arrived.
        host_time: Instant,
        /// The acceleration.
        accel: Vec3,
    },
}

/// What the server's channel carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlimeEvent {
    /// An orientation.
    Sample(SlimeSample),
    /// A tracker changed state or sent other data.
    Tracker(TrackerEvent),
}
