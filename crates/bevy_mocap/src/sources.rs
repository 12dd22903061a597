//! Where sensor data comes from: serial links (real sensors, or anything on a pseudo-
//! terminal), SlimeVR trackers over UDP, and the built-in simulated suit.
//!
//! Each source contributes links, numbered in configuration order: a serial source is one
//! link, a simulated suit as many links as it has master/slave pairs. A sensor is known by
//! `SensorKey { link, id }`, which is what actor body maps refer to.
//!
//! **SlimeVR trackers** ([`MocapSource::SlimeVr`], see `mocap_ingest::slimevr`) are one
//! link each: the trackers the source lists ([`SlimeVrSource::trackers`]) get the next
//! link indices in configuration order, like serial ports; any other tracker gets a new
//! link index (after every startup source) when it is first named by a sensor map
//! ([`crate::MocapLinks::resolve_sensor_map`], `slimevr = "MAC/IMU"`) or first heard
//! from, whichever comes first. A tracker keeps its index while the app runs, through
//! reconnects and address changes. The sensor id is the IMU id (`SensorId(imu)`: 0 for
//! the main IMU, shown `#0`). Trackers send fused orientations, `sensor → sensor-world`,
//! Z up, exactly our readings' frame, so they go into [`crate::readings::SensorReadings`]
//! unchanged (no host fusion); a tracker that goes quiet turns stale like a serial
//! sensor, and comes back when it sends again.

use mocap_core::fusion::FilterKind;
use mocap_core::fusion::smoothing::SmoothingSettings;
use mocap_core::protocol::Protocol;
use mocap_core::sim::{LinkFaults, SuitConfig};
use std::path::PathBuf;

/// One source of sensor data.
#[derive(Clone, Debug)]
pub enum MocapSource {
    /// A serial port (HC-05 rfcomm device, USB adapter, pseudo-terminal).
    Serial(SerialSource),
    /// The simulated suit, stepped in process with the app's clock (deterministic with
    /// manual time).
    Simulated(SimulatedSuit),
    /// A SlimeVR tracker server on UDP (see the [module docs](self) for its links).
    SlimeVr(SlimeVrSource),
}

/// A serial port: `SerialSource::new("/dev/rfcomm0")` (the thesis' 115200 baud, text
/// protocol), changed with [`SerialSource::with_baud`] and
/// [`SerialSource::with_protocol`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialSource {
    /// Device path.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
    /// Wire protocol.
    pub protocol: Protocol,
}

impl SerialSource {
    /// `port` at 115200 baud, text protocol.
    pub fn new(port: impl Into<String>) -> Self {
        SerialSource {
            port: port.into(),
            baud: 115_200,
            protocol: Protocol::Text,
        }
    }

    /// At another baud rate.
    pub fn with_baud(mut self, baud: u32) -> Self {
        self.baud = baud;
        self
    }

    /// With another wire protocol.
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.protocol = protocol;
        self
    }
}

impl From<SerialSource> for MocapSource {
    fn from(source: SerialSource) -> Self {
        MocapSource::Serial(source)
    }
}

impl From<SimulatedSuit> for MocapSource {
    fn from(suit: SimulatedSuit) -> Self {
        MocapSource::Simulated(suit)
    }
}

impl From<SlimeVrSource> for MocapSource {
    fn from(source: SlimeVrSource) -> Self {
        MocapSource::SlimeVr(source)
    }
}

/// A SlimeVR tracker server.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlimeVrSource {
    /// UDP port to listen on, every IPv4 interface (6969, where trackers look for a
    /// server; 0 for any free port, see [`crate::MocapLinks::slimevr_addr`]).
    pub port: u16,
    /// Trackers given link indices at startup, in this order (sensor maps may then use
    /// plain `link`/`id` entries for them); others are numbered as they appear.
    pub trackers: Vec<mocap_ingest::slimevr::Mac>,
}

impl MocapSource {
    /// A serial port at the thesis' 115200 baud, text protocol: the same as
    /// `SerialSource::new(port).into()`.
    pub fn serial(port: impl Into<String>) -> Self {
        SerialSource::new(port).into()
    }

    /// A SlimeVR tracker server on UDP `port` (default [`SLIMEVR_PORT`], 6969), trackers
    /// numbered as they appear.
    pub fn slimevr(port: u16) -> Self {
        MocapSource::SlimeVr(SlimeVrSource {
            port,
            trackers: Vec::new(),
        })
    }
}

/// The UDP port SlimeVR trackers look for a server on.
pub const SLIMEVR_PORT: u16 = mocap_ingest::slimevr::wire::DEFAULT_PORT;

/// Configuration of the in-process simulated suit.
#[derive(Clone, Debug)]
pub struct SimulatedSuit {
    /// BVH clip the actor performs after the calibration prelude.
    pub clip: ClipSource,
    /// The suit (sensors, errors, prelude, seed).
    pub suit: SuitConfig,
    /// Wire protocol the sensors speak (samples go through encoder and decoder, so
    /// quantisation and faults are real).
    pub protocol: Protocol,
    /// Decimals of text-protocol numbers.
    pub decimals: u8,
    /// Link faults.
    pub faults: LinkFaults,
}

impl SimulatedSuit {
    /// The thesis suit with default errors playing `clip`, text protocol (like the DMP
    /// firmware), looping.
    pub fn new(clip: ClipSource) -> Self {
        SimulatedSuit {
            clip,
            suit: SuitConfig {
                looping: true,
                ..SuitConfig::default()
            },
            protocol: Protocol::Text,
            decimals: 2,
            faults: LinkFaults::default(),
        }
    }
}

/// A BVH clip, from a file or already in memory.
#[derive(Clone, Debug)]
pub enum ClipSource {
    /// Read from this path at startup.
    File(PathBuf),
    /// The file's bytes.
    Bytes(std::sync::Arc<[u8]>),
}

/// Which host filter estimates the orientation of sensors that send raw samples, and how
/// fused sensors' orientations are smoothed (read when the sources open, at `Startup`).
#[derive(Clone, Debug, PartialEq)]
pub struct FusionSettings {
    /// Filter for every raw sensor not listed in `per_sensor`.
    pub default: FilterKind,
    /// Overrides per sensor.
    pub per_sensor: Vec<(mocap_core::solve::SensorKey, FilterKind)>,
    /// Smoothing of fused sensors' orientations (a DMP's quaternions): adaptive by
    /// default, [`SmoothingSettings::OFF`] to take them as they come. See
    /// [`mocap_core::fusion::smoothing`].
    pub smoothing: SmoothingSettings,
}

impl Default for FusionSettings {
    fn default() -> Self {
        FusionSettings {
            default: FilterKind::Vqf,
            per_sensor: Vec::new(),
            smoothing: SmoothingSettings::default(),
        }
    }
}
