//! How to open and read one link.

use mocap_core::protocol::{GateSettings, Protocol};
use std::time::Duration;

/// The byte the host sends after opening a link to start streaming (the thesis firmware
/// starts on any byte; ours too).
pub const DEFAULT_START_BYTE: u8 = b's';

/// The byte the host sends when a calibration starts ([`crate::Ingest::call_for_calibration`]):
/// a sensor still waiting to start takes it as its start byte, one that streams leaves
/// it unread (the firmware reads the host only before it streams), and the simulated
/// suit (`mocap simulate --pty`) takes it as the call to do the calibration poses.
pub const CALIBRATION_CALL_BYTE: u8 = b'c';

/// How long an open link may stay silent before it is reported lost and reopened.
pub const DEFAULT_SILENCE_TIMEOUT: Duration = Duration::from_secs(2);

/// One sensor link: a serial device carrying one or more sensors (a master and its slave).
#[derive(Clone, Debug, PartialEq)]
pub struct LinkConfig {
    /// Device path, e.g. `/dev/rfcomm0`, `/dev/ttyUSB0`, or a pseudo-terminal.
    pub port: String,
    /// Baud rate (the HC-05 links run at 115200).
    pub baud: u32,
    /// Wire protocol spoken on the link.
    pub protocol: Protocol,
    /// Byte sent after every (re)open to start streaming; `None` sends nothing.
    pub start_byte: Option<u8>,
    /// Byte sent when a calibration starts ([`CALIBRATION_CALL_BYTE`]); `None` sends
    /// nothing.
    pub call_byte: Option<u8>,
    /// How long one blocking read waits before the thread checks whether it should stop.
    pub read_timeout: Duration,
    /// First wait before reopening a lost link; doubles up to `max_backoff`.
    pub min_backoff: Duration,
    /// Longest wait between reopen attempts.
    pub max_backoff: Duration,
    /// An open link that delivers no byte for this long is reported lost and reopened
    /// (a Bluetooth peer gone without hanging up, a sensor that reset and waits for its
    /// start byte). `None` waits forever.
    pub silence_timeout: Option<Duration>,
    /// Plausibility gates applied to every decoded sample (see
    /// [`mocap_core::protocol::gate`]).
    pub gate: GateSettings,
}

impl LinkConfig {
    /// A link on `port` with the thesis' settings: 115200 baud, text protocol, start byte
    /// [`DEFAULT_START_BYTE`], calibration call [`CALIBRATION_CALL_BYTE`], 100 ms read timeout, reconnect backoff 100 ms → 2 s,
    /// reopened after [`DEFAULT_SILENCE_TIMEOUT`] without a byte, default gates.
    pub fn new(port: impl Into<String>) -> Self {
        LinkConfig {
            port: port.into(),
            baud: 115_200,
            protocol: Protocol::Text,
            start_byte: Some(DEFAULT_START_BYTE),
            call_byte: Some(CALIBRATION_CALL_BYTE),
            read_timeout: Duration::from_millis(100),
            min_backoff: Duration::from_millis(100),
            max_backoff: Duration::from_secs(2),
            silence_timeout: Some(DEFAULT_SILENCE_TIMEOUT),
            gate: GateSettings::default(),
        }
    }

    /// Sets the silence timeout (`None`: never reopen a link for being silent).
    pub fn with_silence_timeout(mut self, timeout: Option<Duration>) -> Self {
        self.silence_timeout = timeout;
        self
    }

    /// Sets the plausibility gates.
    pub fn with_gate(mut self, gate: GateSettings) -> Self {
        self.gate = gate;
        self
    }

    /// Sets the protocol.
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.protocol = protocol;
        self
    }

    /// Sets the baud rate.
    pub fn with_baud(mut self, baud: u32) -> Self {
        self.baud = baud;
        self
    }
}

/// Settings shared by all links of an [`crate::Ingest`].
#[derive(Clone, Debug, PartialEq)]
pub struct IngestConfig {
    /// Capacity of the sample channel. When nobody drains it, newer samples are dropped and
    /// counted ([`crate::LinkStats::queue_dropped`]) instead of growing memory. The default,
    /// 8192, holds about 4 s of 10 sensors at 200 Hz.
    pub queue_capacity: usize,
    /// Length of the sliding window behind rates (samples/s, bytes/s).
    pub rate_window: Duration,
}

impl Default for IngestConfig {
    fn default() -> Self {
        IngestConfig {
            queue_capacity: 8192,
            rate_window: Duration::from_secs(2),
        }
    }
}
