//! The SlimeVR tracker protocol's bytes: what a tracker sends (decoded here, without
//! allocating, so a flood costs no memory) and what the server answers (encoded here).
//!
//! Every datagram starts with a 4-byte packet type and an 8-byte packet number, both
//! big-endian; so is every multi-byte field after them (floats are IEEE-754 binary32,
//! big-endian). A bundle (type 100) carries several packets under one number, each as a
//! 2-byte length and the packet without its number. The handshake reply is the one
//! exception to the header: one byte `3` and an ASCII greeting. The format as a table is
//! in `docs/PROTOCOL.md`, "SlimeVR trackers (UDP)"; this module is the reference decoder.
//!
//! The encoders on the tracker side ([`TrackerPacket`]) exist for the simulated trackers
//! of `mocap simulate --slimevr` and for benchmarks; tests check the decoder against their
//! own, independently written encoder.

use core::fmt;

/// The protocol version this implementation follows (SlimeVR tracker firmware's).
pub const PROTOCOL_VERSION: u32 = 22;
/// The UDP port SlimeVR servers listen on.
pub const DEFAULT_PORT: u16 = 6969;
/// The largest datagram accepted: a 1500-byte Ethernet MTU minus IPv4 and UDP headers.
/// Anything longer is counted as `oversized` and dropped unread.
pub const MAX_DATAGRAM: usize = 1472;
/// The greeting that follows the byte `3` in the server's handshake reply.
pub const HANDSHAKE_GREETING: &[u8; 12] = b"Hey OVR =D 5";
/// Length of the handshake reply on the wire (the greeting zero-padded, as servers send it).
pub const HANDSHAKE_REPLY_LEN: usize = 64;
/// Server feature bit: the server reads bundles (type 100).
pub const FEATURE_BUNDLES: u32 = 1 << 0;
/// Rotation data type of an ordinary orientation (type 2 carries magnetometer corrections).
pub const DATA_TYPE_NORMAL: u8 = 1;
/// Sensor id of packets about the whole tracker (signal strength).
pub const GLOBAL_SENSOR: u8 = 255;

/// Packet types a tracker sends.
pub mod from_tracker {
    /// Answer to the server's heartbeat (no payload).
    pub const HEARTBEAT: u32 = 0;
    /// Legacy orientation of sensor 0 (x, y, z, w floats).
    pub const ROTATION: u32 = 1;
    /// Discovery handshake: board, IMU, MCU, protocol version, firmware, MAC, ...
    pub const HANDSHAKE: u32 = 3;
    /// Linear acceleration (x, y, z floats, m/s², gravity removed), then the sensor id.
    pub const ACCEL: u32 = 4;
    /// The server's ping, echoed byte for byte.
    pub const PING: u32 = 10;
    /// Log text from the tracker.
    pub const SERIAL: u32 = 11;
    /// Battery voltage (V) and level (0–1) as floats.
    pub const BATTERY: u32 = 12;
    /// A tap gesture.
    pub const TAP: u32 = 13;
    /// A sensor error code.
    pub const ERROR: u32 = 14;
    /// Sensor info: id, status, IMU type, config, calibration, position, data type.
    pub const SENSOR_INFO: u32 = 15;
    /// Legacy orientation of sensor 1.
    pub const ROTATION_2: u32 = 16;
    /// Orientation of one sensor: id, data type, x, y, z, w floats, accuracy.
    pub const ROTATION_DATA: u32 = 17;
    /// Magnetometer accuracy.
    pub const MAG_ACCURACY: u32 = 18;
    /// Wi-Fi signal strength (sensor 255, RSSI as a signed byte, dBm).
    pub const SIGNAL_STRENGTH: u32 = 19;
    /// Sensor temperature, °C.
    pub const TEMPERATURE: u32 = 20;
    /// A user action (reset buttons).
    pub const USER_ACTION: u32 = 21;
    /// The tracker's feature flags (asks for the server's).
    pub const FEATURE_FLAGS: u32 = 22;
    /// Acknowledgement of a configuration change.
    pub const ACK_CONFIG: u32 = 24;
    /// Flex sensor data.
    pub const FLEX_DATA: u32 = 26;
    /// Several packets under one packet number.
    pub const BUNDLE: u32 = 100;
}

/// Packet types the server sends.
pub mod to_tracker {
    /// Keep-alive; the tracker answers with its own heartbeat.
    pub const HEARTBEAT: u32 = 1;
    /// "Vibrate": the firmware names it and (protocol 22) does nothing with it; we send it
    /// when a calibration starts, as the call for the calibration poses (a tracker with a
    /// buzzer could buzz its wearer; the simulated actor takes its T-pose).
    pub const VIBRATE: u32 = 2;
    /// Handshake reply (first byte only; see [`super::HANDSHAKE_GREETING`]).
    pub const HANDSHAKE: u32 = 3;
    /// Ping with a 4-byte id, echoed back by the tracker.
    pub const PING: u32 = 10;
    /// Acknowledges a sensor info packet: sensor id and status.
    pub const SENSOR_INFO: u32 = 15;
    /// The server's feature flags.
    pub const FEATURE_FLAGS: u32 = 22;
}

/// A tracker's MAC address, its identity across reconnects and address changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Mac(pub [u8; 6]);

impl fmt::Display for Mac {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.0;
        write!(
            f,
            "{:02x}:{:02x}:{:02x}:{:02x}:{:02x}:{:02x}",
            m[0], m[1], m[2], m[3], m[4], m[5]
        )
    }
}

/// Why a MAC address or a `MAC/IMU` sensor name did not parse.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParseSensorError {
    /// Not six hexadecimal bytes separated by colons.
    #[error("`{0}` is not a MAC address (aa:bb:cc:dd:ee:ff)")]
    Mac(String),
    /// The part after `/` is not 0–255.
    #[error("`{0}` is not an IMU id (0–255)")]
    Imu(String),
}

impl std::str::FromStr for Mac {
    type Err = ParseSensorError;

    /// Reads `aa:bb:cc:dd:ee:ff` (either case).
    fn from_str(s: &str) -> Result<Mac, ParseSensorError> {
        let bad = || ParseSensorError::Mac(s.to_owned());
        let mut out = [0u8; 6];
        let mut parts = s.split(':');
        for b in &mut out {
            let part = parts.next().ok_or_else(bad)?;
            if part.is_empty() || part.len() > 2 {
                return Err(bad());
            }
            *b = u8::from_str_radix(part, 16).map_err(|_| bad())?;
        }
        if parts.next().is_some() {
            return Err(bad());
        }
        Ok(Mac(out))
    }
}

/// What a tracker says about itself when it looks for a server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Handshake {
    /// Board type code.
    pub board: u32,
    /// IMU type code of the first sensor (kept by firmware for old servers).
    pub imu: u32,
    /// MCU type code.
    pub mcu: u32,
    /// Protocol version (22 for current firmware).
    pub protocol_version: u32,
    /// Firmware version string, up to 32 bytes kept (longer ones are cut).
    pub firmware: ShortText,
    /// The tracker's MAC address.
    pub mac: Mac,
}

/// A short ASCII text kept inline (no allocation while decoding).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ShortText {
    len: u8,
    bytes: [u8; 32],
}

impl ShortText {
    /// Keeps the first 32 bytes of `b`, replacing non-printable bytes with `?`.
    pub fn new(b: &[u8]) -> Self {
        let mut bytes = [0u8; 32];
        let n = b.len().min(32);
        for (d, s) in bytes.iter_mut().zip(&b[..n]) {
            *d = if s.is_ascii_graphic() || *s == b' ' {
                *s
            } else {
                b'?'
            };
        }
        ShortText {
            len: n as u8,
            bytes,
        }
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only printable ASCII is stored.
        core::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("")
    }
}

impl fmt::Debug for ShortText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

/// Sensor info: what one IMU of a tracker is and how it is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SensorInfo {
    /// IMU id on the tracker.
    pub sensor: u8,
    /// 0 offline, 1 ok, 2 error.
    pub status: u8,
    /// IMU type code, when sent.
    pub imu_type: Option<u8>,
}

/// One packet from a tracker (inside a bundle or alone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// Heartbeat answer.
    Heartbeat,
    /// Discovery handshake.
    Handshake(Handshake),
    /// An orientation: `xyzw` exactly as sent (wire order x, y, z, w).
    Rotation {
        /// IMU id.
        sensor: u8,
        /// Quaternion components in wire order: x, y, z, w.
        xyzw: [f32; 4],
        /// [`DATA_TYPE_NORMAL`] or a correction (2).
        data_type: u8,
        /// Calibration accuracy byte (0 for legacy packets).
        accuracy: u8,
    },
    /// Linear acceleration, m/s², sensor frame.
    Accel {
        /// IMU id.
        sensor: u8,
        /// x, y, z.
        xyz: [f32; 3],
    },
    /// Ping echo.
    Ping {
        /// The id the server sent.
        id: u32,
    },
    /// Battery state.
    Battery {
        /// Volts, when sent (older firmware sends only the level).
        voltage: Option<f32>,
        /// Charge level, 0–1.
        level: f32,
    },
    /// Sensor info.
    SensorInfo(SensorInfo),
    /// Wi-Fi signal strength.
    Signal {
        /// Sensor id (255: the tracker).
        sensor: u8,
        /// RSSI, dBm.
        rssi: i8,
    },
    /// Temperature.
    Temperature {
        /// IMU id.
        sensor: u8,
        /// °C.
        celsius: f32,
    },
    /// The tracker's feature flags (the first 4 bytes, little bit first).
    FeatureFlags(u32),
    /// A known packet type this server reads nothing from (serial log, tap, ...).
    Ignored(u32),
}

/// Why a datagram or a packet in it could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Shorter than the 12-byte header.
    #[error("datagram shorter than the 12-byte header")]
    TooShort,
    /// Longer than [`MAX_DATAGRAM`].
    #[error("datagram longer than {MAX_DATAGRAM} bytes")]
    Oversized,
    /// A packet shorter than its type requires.
    #[error("packet type {0} shorter than its fields")]
    Truncated(u32),
    /// A bundle whose inner lengths do not add up.
    #[error("bundle lengths do not add up")]
    BadBundle,
    /// A bundle inside a bundle, or a handshake inside a bundle.
    #[error("packet type {0} not allowed inside a bundle")]
    NotInBundle(u32),
    /// A packet type the protocol does not define.
    #[error("unknown packet type {0}")]
    UnknownType(u32),
    /// A handshake without a usable MAC address.
    #[error("handshake without a MAC address")]
    BadHandshake,
}

/// The header of a datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Packet type.
    pub kind: u32,
    /// Packet number (0 for the handshake and echoed pings, and the very first packet
    /// after a tracker boots).
    pub number: u64,
}

/// Reads big-endian fields off a byte slice; every read checks the length.
struct Reader<'a> {
    b: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.b.len() < n {
            return None;
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Some(h)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_be_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8).map(|b| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            u64::from_be_bytes(a)
        })
    }
    fn f32(&mut self) -> Option<f32> {
        self.u32().map(f32::from_bits)
    }
    fn remaining(&self) -> usize {
        self.b.len()
    }
}

/// Decodes one datagram from a tracker: returns its header and calls `each` once per
/// packet in it (once, or once per bundle entry), in order. A bundle entry that cannot be
/// read is reported through `each` and the next entry is read; lengths that do not add
/// up end the bundle with [`WireError::BadBundle`]. Never panics, never allocates.
pub fn decode_datagram(
    datagram: &[u8],
    mut each: impl FnMut(Result<Message, WireError>),
) -> Result<Header, WireError> {
    if datagram.len() > MAX_DATAGRAM {
        return Err(WireError::Oversized);
    }
    let mut r = Reader { b: datagram };
    let (Some(kind), Some(number)) = (r.u32(), r.u64()) else {
        return Err(WireError::TooShort);
    };
    let header = Header { kind, number };
    if kind != from_tracker::BUNDLE {
        each(decode_payload(kind, r.b, false));
        return Ok(header);
    }
    while r.remaining() > 0 {
        let Some(len) = r.u16() else {
            each(Err(WireError::BadBundle));
            break;
        };
        let Some(inner) = r.take(usize::from(len)) else {
            each(Err(WireError::BadBundle));
            break;
        };
        if inner.is_empty() {
            continue;
        }
        let mut ir = Reader { b: inner };
        match ir.u32() {
            Some(k) => each(decode_payload(k, ir.b, true)),
            None => each(Err(WireError::Truncated(0))),
        }
    }
    Ok(header)
}

/// Decodes the fields of one packet of type `kind` (after its header).
pub fn decode_payload(kind: u32, payload: &[u8], in_bundle: bool) -> Result<Message, WireError> {
    use from_tracker as t;
    let mut r = Reader { b: payload };
    let short = WireError::Truncated(kind);
    let quat =
        |r: &mut Reader| -> Option<[f32; 4]> { Some([r.f32()?, r.f32()?, r.f32()?, r.f32()?]) };
    match kind {
        t::HEARTBEAT => Ok(Message::Heartbeat),
        t::ROTATION | t::ROTATION_2 => Ok(Message::Rotation {
            sensor: u8::from(kind == t::ROTATION_2),
            xyzw: quat(&mut r).ok_or(short)?,
            data_type: DATA_TYPE_NORMAL,
            accuracy: 0,
        }),
        t::HANDSHAKE if in_bundle => Err(WireError::NotInBundle(kind)),
        t::HANDSHAKE => decode_handshake(&mut r),
        t::ACCEL => {
            let xyz = [
                r.f32().ok_or(short)?,
                r.f32().ok_or(short)?,
                r.f32().ok_or(short)?,
            ];
            // owoTrack-era trackers send no sensor id: sensor 0.
            Ok(Message::Accel {
                sensor: r.u8().unwrap_or(0),
                xyz,
            })
        }
        t::PING => Ok(Message::Ping {
            id: r.u32().ok_or(short)?,
        }),
        t::BATTERY => {
            if r.remaining() >= 8 {
                let voltage = r.f32().ok_or(short)?;
                Ok(Message::Battery {
                    voltage: Some(voltage),
                    level: r.f32().ok_or(short)?,
                })
            } else {
                Ok(Message::Battery {
                    voltage: None,
                    level: r.f32().ok_or(short)?,
                })
            }
        }
        t::SENSOR_INFO => Ok(Message::SensorInfo(SensorInfo {
            sensor: r.u8().ok_or(short)?,
            status: r.u8().ok_or(short)?,
            imu_type: r.u8(),
        })),
        t::ROTATION_DATA => {
            let sensor = r.u8().ok_or(short)?;
            let data_type = r.u8().ok_or(short)?;
            let xyzw = quat(&mut r).ok_or(short)?;
            Ok(Message::Rotation {
                sensor,
                xyzw,
                data_type,
                accuracy: r.u8().unwrap_or(0),
            })
        }
        t::SIGNAL_STRENGTH => Ok(Message::Signal {
            sensor: r.u8().ok_or(short)?,
            rssi: r.u8().ok_or(short)? as i8,
        }),
        t::TEMPERATURE => Ok(Message::Temperature {
            sensor: r.u8().ok_or(short)?,
            celsius: r.f32().ok_or(short)?,
        }),
        t::FEATURE_FLAGS => {
            let mut bits = 0u32;
            for (i, b) in payload.iter().take(4).enumerate() {
                bits |= u32::from(*b) << (8 * i);
            }
            Ok(Message::FeatureFlags(bits))
        }
        t::BUNDLE => Err(WireError::NotInBundle(kind)),
        t::SERIAL
        | t::TAP
        | t::ERROR
        | t::MAG_ACCURACY
        | t::USER_ACTION
        | t::ACK_CONFIG
        | t::FLEX_DATA => Ok(Message::Ignored(kind)),
        _ => Err(WireError::UnknownType(kind)),
    }
}

fn decode_handshake(r: &mut Reader) -> Result<Message, WireError> {
    let short = WireError::Truncated(from_tracker::HANDSHAKE);
    let board = r.u32().ok_or(short)?;
    let imu = r.u32().ok_or(short)?;
    let mcu = r.u32().ok_or(short)?;
    // Three words of IMU info nobody uses any more.
    r.take(12).ok_or(short)?;
    let protocol_version = r.u32().ok_or(short)?;
    let len = r.u8().ok_or(short)?;
    let firmware = ShortText::new(r.take(usize::from(len)).ok_or(short)?);
    let mac = r.take(6).ok_or(WireError::BadHandshake)?;
    let mut m = [0u8; 6];
    m.copy_from_slice(mac);
    if m == [0; 6] {
        return Err(WireError::BadHandshake);
    }
    // Tracker type, vendor and update strings follow; nothing here needs them.
    Ok(Message::Handshake(Handshake {
        board,
        imu,
        mcu,
        protocol_version,
        firmware,
        mac: Mac(m),
    }))
}

fn header(out: &mut Vec<u8>, kind: u32, number: u64) {
    out.extend_from_slice(&kind.to_be_bytes());
    out.extend_from_slice(&number.to_be_bytes());
}

/// Server → tracker: the handshake reply (byte `3`, the greeting, zero padding).
pub fn encode_handshake_reply(out: &mut Vec<u8>) {
    let start = out.len();
    out.push(to_tracker::HANDSHAKE as u8);
    out.extend_from_slice(HANDSHAKE_GREETING);
    out.resize(start + HANDSHAKE_REPLY_LEN, 0);
}

/// Server → tracker: heartbeat.
pub fn encode_heartbeat(out: &mut Vec<u8>) {
    header(out, to_tracker::HEARTBEAT, 0);
}

/// Server → tracker: vibrate (no payload), our call for the calibration poses.
pub fn encode_vibrate(out: &mut Vec<u8>) {
    header(out, to_tracker::VIBRATE, 0);
}

/// Server → tracker: ping with `id` (the tracker echoes the datagram).
pub fn encode_ping(out: &mut Vec<u8>, id: u32) {
    header(out, to_tracker::PING, 0);
    out.extend_from_slice(&id.to_be_bytes());
}

/// Server → tracker: the server's feature flags (`bits`, one byte per 8 flags).
pub fn encode_feature_flags(out: &mut Vec<u8>, bits: u32) {
    header(out, to_tracker::FEATURE_FLAGS, 0);
    out.push(bits as u8);
}

/// Server → tracker: acknowledges sensor info (type, then sensor id and status; no number).
pub fn encode_sensor_info_ack(out: &mut Vec<u8>, sensor: u8, status: u8) {
    out.extend_from_slice(&to_tracker::SENSOR_INFO.to_be_bytes());
    out.push(sensor);
    out.push(status);
}

/// Tracker → server packets, for simulated trackers and benchmarks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackerPacket<'a> {
    /// Discovery handshake.
    Handshake {
        /// Board type code.
        board: u32,
        /// IMU type code.
        imu: u32,
        /// MCU type code.
        mcu: u32,
        /// Firmware version string (up to 255 bytes).
        firmware: &'a str,
        /// MAC address.
        mac: Mac,
    },
    /// Heartbeat answer.
    Heartbeat,
    /// Sensor info.
    SensorInfo {
        /// IMU id.
        sensor: u8,
        /// 1: ok.
        status: u8,
        /// IMU type code.
        imu_type: u8,
    },
    /// Feature flags request.
    FeatureFlags,
    /// Orientation, wire order x, y, z, w.
    Rotation {
        /// IMU id.
        sensor: u8,
        /// x, y, z, w.
        xyzw: [f32; 4],
    },
    /// Linear acceleration, m/s².
    Accel {
        /// IMU id.
        sensor: u8,
        /// x, y, z.
        xyz: [f32; 3],
    },
    /// Battery voltage and level.
    Battery {
        /// Volts.
        voltage: f32,
        /// 0–1.
        level: f32,
    },
    /// Signal strength, dBm.
    Signal(i8),
}

impl TrackerPacket<'_> {
    fn kind(&self) -> u32 {
        use from_tracker as t;
        match self {
            TrackerPacket::Handshake { .. } => t::HANDSHAKE,
            TrackerPacket::Heartbeat => t::HEARTBEAT,
            TrackerPacket::SensorInfo { .. } => t::SENSOR_INFO,
            TrackerPacket::FeatureFlags => t::FEATURE_FLAGS,
            TrackerPacket::Rotation { .. } => t::ROTATION_DATA,
            TrackerPacket::Accel { .. } => t::ACCEL,
            TrackerPacket::Battery { .. } => t::BATTERY,
            TrackerPacket::Signal(_) => t::SIGNAL_STRENGTH,
        }
    }

    fn fields(&self, out: &mut Vec<u8>) {
        let f = |out: &mut Vec<u8>, v: f32| out.extend_from_slice(&v.to_be_bytes());
        match *self {
            TrackerPacket::Handshake {
                board,
                imu,
                mcu,
                firmware,
                mac,
            } => {
                for w in [board, imu, mcu, 0, 0, 0, PROTOCOL_VERSION] {
                    out.extend_from_slice(&w.to_be_bytes());
                }
                let fw = &firmware.as_bytes()[..firmware.len().min(255)];
                out.push(fw.len() as u8);
                out.extend_from_slice(fw);
                out.extend_from_slice(&mac.0);
                out.push(0); // tracker type: ordinary
                for s in ["bevy_mocap", "", "simulated", "", ""] {
                    out.push(s.len() as u8);
                    out.extend_from_slice(s.as_bytes());
                }
            }
            TrackerPacket::Heartbeat => {}
            TrackerPacket::SensorInfo {
                sensor,
                status,
                imu_type,
            } => {
                out.extend_from_slice(&[sensor, status, imu_type, 0, 0, 1, 0, 1]);
                f(out, 0.0);
                f(out, 0.0);
            }
            TrackerPacket::FeatureFlags => out.push(0),
            TrackerPacket::Rotation { sensor, xyzw } => {
                out.extend_from_slice(&[sensor, DATA_TYPE_NORMAL]);
                xyzw.iter().for_each(|v| f(out, *v));
                out.push(0);
            }
            TrackerPacket::Accel { sensor, xyz } => {
                xyz.iter().for_each(|v| f(out, *v));
                out.push(sensor);
            }
            TrackerPacket::Battery { voltage, level } => {
                f(out, voltage);
                f(out, level);
            }
            TrackerPacket::Signal(rssi) => out.extend_from_slice(&[GLOBAL_SENSOR, rssi as u8]),
        }
    }

    /// Appends the packet as its own datagram with packet number `number`.
    pub fn encode(&self, number: u64, out: &mut Vec<u8>) {
        header(out, self.kind(), number);
        self.fields(out);
    }
}

/// Appends one bundle datagram holding `packets` under `number`.
pub fn encode_bundle(number: u64, packets: &[TrackerPacket], out: &mut Vec<u8>) {
    header(out, from_tracker::BUNDLE, number);
    for p in packets {
        let len_at = out.len();
        out.extend_from_slice(&[0, 0]);
        out.extend_from_slice(&p.kind().to_be_bytes());
        p.fields(out);
        let len = (out.len() - len_at - 2) as u16;
        out[len_at..len_at + 2].copy_from_slice(&len.to_be_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode_all(d: &[u8]) -> (Result<Header, WireError>, Vec<Result<Message, WireError>>) {
        let mut v = Vec::new();
        let h = decode_datagram(d, |m| v.push(m));
        (h, v)
    }

    #[test]
    fn rotation_round_trips_bit_exact() {
        let q = [0.1f32, -0.2, 0.3, 0.927_362];
        let mut b = Vec::new();
        TrackerPacket::Rotation { sensor: 2, xyzw: q }.encode(77, &mut b);
        assert_eq!(b.len(), 12 + 19);
        let (h, m) = decode_all(&b);
        assert_eq!(
            h,
            Ok(Header {
                kind: 17,
                number: 77
            })
        );
        let Ok(Message::Rotation {
            sensor: 2, xyzw, ..
        }) = m[0]
        else {
            panic!("{m:?}")
        };
        assert_eq!(xyzw.map(f32::to_bits), q.map(f32::to_bits));
    }

    #[test]
    fn bundles_yield_each_packet_and_survive_bad_lengths() {
        let mut b = Vec::new();
        let packets = [
            TrackerPacket::Rotation {
                sensor: 0,
                xyzw: [0.0, 0.0, 0.0, 1.0],
            },
            TrackerPacket::Accel {
                sensor: 0,
                xyz: [1.0, 2.0, 3.0],
            },
        ];
        encode_bundle(5, &packets, &mut b);
        let (h, m) = decode_all(&b);
        assert_eq!(h.map(|h| h.number), Ok(5));
        assert_eq!(m.len(), 2);
        assert!(m.iter().all(Result::is_ok));
        // Claim more bytes than there are: the entry is reported, nothing panics.
        let mut bad = b.clone();
        bad[12] = 0xff;
        let (_, m) = decode_all(&bad);
        assert_eq!(m, vec![Err(WireError::BadBundle)]);
        // Every truncation of a valid bundle decodes without panicking.
        for n in 0..b.len() {
            let _ = decode_all(&b[..n]);
        }
    }

    #[test]
    fn handshake_needs_a_mac() {
        let mut b = Vec::new();
        TrackerPacket::Handshake {
            board: 1,
            imu: 2,
            mcu: 3,
            firmware: "0.6.0",
            mac: Mac([0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0x01]),
        }
        .encode(0, &mut b);
        let (_, m) = decode_all(&b);
        let Ok(Message::Handshake(h)) = m[0] else {
            panic!("{m:?}")
        };
        assert_eq!(h.mac.to_string(), "aa:bb:cc:dd:ee:01");
        assert_eq!(h.protocol_version, PROTOCOL_VERSION);
        assert_eq!(h.firmware.as_str(), "0.6.0");
        let (_, m) = decode_all(&b[..40]);
        assert!(m[0].is_err());
    }

    #[test]
    fn replies_have_the_documented_shape() {
        let mut b = Vec::new();
        encode_handshake_reply(&mut b);
        assert_eq!(b.len(), HANDSHAKE_REPLY_LEN);
        assert_eq!(&b[..13], b"\x03Hey OVR =D 5");
        b.clear();
        encode_ping(&mut b, 0x01020304);
        assert_eq!(b, [0, 0, 0, 10, 0, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4]);
    }
}
