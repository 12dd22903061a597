//! Statistics of the SlimeVR server, per sensor and per tracker, as of a snapshot
//! ([`super::SlimeServer::stats`]).
//!
//! Rates come from the host times of a sensor's last [`RATE_SAMPLES`] samples within
//! the rate window that ends at its newest sample, so a snapshot taken while a tracker is
//! quiet still shows the rate it was sending at (its age and `stale` say it is quiet), and
//! memory per sensor is fixed.

use super::error::SlimeErrorCounts;
use super::events::SlimeSensorId;
use super::wire::Mac;
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// How many recent sample times a sensor keeps for its rate.
pub const RATE_SAMPLES: usize = 256;

/// Host times of a sensor's recent samples (a fixed-size ring).
#[derive(Clone, Debug, Default)]
pub(crate) struct RateRing {
    times: VecDeque<Instant>,
}

impl RateRing {
    pub(crate) fn push(&mut self, t: Instant) {
        if self.times.len() == RATE_SAMPLES {
            self.times.pop_front();
        }
        self.times.push_back(t);
    }

    /// Samples per second over the window ending at the newest sample.
    pub(crate) fn rate(&self, window: Duration) -> f64 {
        let Some(&last) = self.times.back() else {
            return 0.0;
        };
        let mut first = last;
        let mut n = 0usize;
        for &t in self.times.iter().rev() {
            if last.duration_since(t) > window {
                break;
            }
            first = t;
            n += 1;
        }
        let span = last.duration_since(first).as_secs_f64();
        if n < 2 || span < 1e-3 {
            0.0
        } else {
            (n - 1) as f64 / span
        }
    }
}

/// One IMU of a tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct SlimeSensorStats {
    /// Tracker MAC and IMU id.
    pub id: SlimeSensorId,
    /// Orientations delivered.
    pub samples: u64,
    /// Sample rate over the rate window ending at its newest sample, Hz.
    pub rate_hz: f64,
    /// Samples lost on the way (estimated from packet-number gaps; see
    /// [`super::sequence`]).
    pub missed: u64,
    /// Datagrams carrying its samples that arrived twice (not delivered again).
    pub duplicates: u64,
    /// Samples that arrived after a newer one (not delivered).
    pub reordered: u64,
    /// Its samples that were dropped (non-finite or non-unit quaternions).
    pub errors: SlimeErrorCounts,
    /// Time since its newest sample.
    pub last_seen_age: Duration,
    /// The newest orientation exactly as sent, `[w, x, y, z]`.
    pub last_wxyz: Option<[f32; 4]>,
    /// The newest linear acceleration, m/s², sensor frame.
    pub last_accel: Option<[f32; 3]>,
    /// IMU status from its sensor info (0 offline, 1 ok, 2 error).
    pub status: Option<u8>,
    /// IMU type code from its sensor info.
    pub imu_type: Option<u8>,
    /// Temperature, °C, when the tracker sends it.
    pub temperature: Option<f32>,
}

/// One tracker (one MAC address).
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerStats {
    /// Its MAC address.
    pub mac: Mac,
    /// Where it sends from.
    pub addr: SocketAddr,
    /// Firmware version string from its handshake.
    pub firmware: String,
    /// Protocol version from its handshake.
    pub protocol_version: u32,
    /// Board type code.
    pub board: u32,
    /// `true` when nothing arrived for the stale timeout.
    pub stale: bool,
    /// Handshakes after the first (reboots, server timeouts, address changes).
    pub reconnects: u64,
    /// How often it went stale.
    pub stale_count: u64,
    /// Datagrams received from it.
    pub datagrams: u64,
    /// Bytes received from it.
    pub bytes: u64,
    /// Datagrams lost on the way (packet numbers skipped and never filled).
    pub lost: u64,
    /// Datagrams received twice.
    pub duplicates: u64,
    /// Datagrams received after a newer one.
    pub reordered: u64,
    /// Dropped datagrams and packets from it, by kind.
    pub errors: SlimeErrorCounts,
    /// Time since its last datagram.
    pub last_seen_age: Duration,
    /// Battery voltage, V.
    pub battery_voltage: Option<f32>,
    /// Battery level, 0–1.
    pub battery_level: Option<f32>,
    /// Wi-Fi signal strength, dBm.
    pub rssi_dbm: Option<i8>,
    /// Round-trip time of the last answered ping.
    pub ping: Option<Duration>,
    /// Calls for the calibration poses sent to it
    /// ([`super::SlimeServer::call_for_calibration`]).
    pub calibration_calls: u64,
    /// Its IMUs, sorted by id.
    pub sensors: Vec<SlimeSensorStats>,
}

/// The whole server.
#[derive(Clone, Debug, PartialEq)]
pub struct SlimeStats {
    /// The address it listens on.
    pub local_addr: SocketAddr,
    /// Datagrams received.
    pub datagrams: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Dropped datagrams not attributable to a tracker (garbage, unknown senders), by kind.
    pub errors: SlimeErrorCounts,
    /// Events dropped because the channel was full (nobody drained it).
    pub queue_dropped: u64,
    /// Trackers, in the order they first connected.
    pub trackers: Vec<TrackerStats>,
}
