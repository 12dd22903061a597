//! How the SlimeVR server listens, keeps trackers alive and bounds its memory.

use super::wire::DEFAULT_PORT;
use std::net::{Ipv4Addr, SocketAddr};
use std::time::Duration;

/// Settings of a [`super::SlimeServer`].
#[derive(Clone, Debug, PartialEq)]
pub struct SlimeConfig {
    /// Address to listen on (default `0.0.0.0:6969`, every interface).
    pub bind: SocketAddr,
    /// Capacity of the event channel; when full, new events are dropped and counted.
    pub queue_capacity: usize,
    /// A tracker that sends nothing for this long is reported stale.
    pub stale_after: Duration,
    /// How often every known tracker gets a heartbeat (trackers give up on a server they
    /// have not heard from for 3 s).
    pub heartbeat_interval: Duration,
    /// How often every known tracker gets a ping (its echo measures the round trip).
    pub ping_interval: Duration,
    /// Most trackers remembered. When full, a new tracker replaces the one stale longest;
    /// with none stale it is refused (`too_many_trackers`).
    pub max_trackers: usize,
    /// Most IMUs per tracker; samples of further ids are dropped (`too_many_sensors`).
    pub max_sensors_per_tracker: usize,
    /// Window behind the sample rates.
    pub rate_window: Duration,
    /// Tell trackers this server reads bundles (firmware then sends each tick's packets
    /// of all its IMUs in one datagram).
    pub bundles: bool,
    /// How long one blocking receive waits before the thread does its periodic work.
    pub read_timeout: Duration,
}

impl SlimeConfig {
    /// Listens on every interface on `port`, other settings default.
    pub fn on_port(port: u16) -> Self {
        SlimeConfig {
            bind: SocketAddr::from((Ipv4Addr::UNSPECIFIED, port)),
            ..SlimeConfig::default()
        }
    }
}

impl Default for SlimeConfig {
    fn default() -> Self {
        SlimeConfig {
            bind: SocketAddr::from((Ipv4Addr::UNSPECIFIED, DEFAULT_PORT)),
            queue_capacity: 8192,
            stale_after: Duration::from_secs(1),
            heartbeat_interval: Duration::from_millis(500),
            ping_interval: Duration::from_secs(1),
            max_trackers: 64,
            max_sensors_per_tracker: 16,
            rate_window: Duration::from_secs(2),
            bundles: true,
            read_timeout: Duration::from_millis(50),
        }
    }
}
