//! Sensor wire protocols: streaming decoders and encoders.
//!
//! Two formats arrive on a link:
//! - [`text`], the **seed text protocol (v1)**: exactly what the thesis' sensors print,
//!   one line per sample, `<id><w>;<x>;<y>;<z>\n`, e.g. `m1.00;0.00;0.00;0.00`.
//! - [`binary`], the **binary framed protocol (v2)**: COBS-stuffed frames ending in `0x00`,
//!   with sensor id, sequence number, device timestamp, typed payloads and a CRC-16.
//!   Specified in `docs/PROTOCOL.md`.
//!
//! Both decoders are *streaming*: feed them byte chunks cut anywhere, get every complete
//! sample or error through a callback. They never panic, never allocate per sample,
//! resynchronise at the next line / frame after garbage, reject non-finite values and
//! quaternions whose norm is off by more than [`NORM_TOLERANCE`], and count every rejection
//! by [`DecodeErrorKind`] in [`ErrorCounts`].

pub mod binary;
pub mod cobs;
pub mod crc16;
mod error;
pub mod text;

pub use error::{DecodeError, DecodeErrorKind, ErrorCounts};

use crate::sample::DecodedSample;
use glam::Quat;

/// A quaternion is accepted when its norm is within `1 ± NORM_TOLERANCE`, then normalised.
pub const NORM_TOLERANCE: f32 = 0.05;

/// Which wire protocol a link speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Protocol {
    /// Seed text protocol (v1), one line per sample.
    #[default]
    Text,
    /// Binary framed protocol (v2).
    Binary,
}

impl Protocol {
    /// Name used on the command line: `text` or `binary`.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Text => "text",
            Protocol::Binary => "binary",
        }
    }
}

impl core::str::FromStr for Protocol {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "text" | "v1" => Ok(Protocol::Text),
            "binary" | "v2" => Ok(Protocol::Binary),
            other => Err(format!(
                "unknown protocol `{other}` (expected `text` or `binary`)"
            )),
        }
    }
}

/// A decoder for either protocol, chosen at run time.
#[derive(Debug)]
pub enum StreamDecoder {
    /// Seed text protocol decoder.
    Text(text::TextDecoder),
    /// Binary framed protocol decoder.
    Binary(binary::BinaryDecoder),
}

impl StreamDecoder {
    /// A fresh decoder for `protocol`.
    pub fn new(protocol: Protocol) -> Self {
        match protocol {
            Protocol::Text => StreamDecoder::Text(text::TextDecoder::new()),
            Protocol::Binary => StreamDecoder::Binary(binary::BinaryDecoder::new()),
        }
    }

    /// Feeds a chunk of bytes; `sink` is called once per decoded sample or rejected unit.
    pub fn feed(&mut self, bytes: &[u8], sink: impl FnMut(Result<DecodedSample, DecodeError>)) {
        match self {
            StreamDecoder::Text(d) => d.feed(bytes, sink),
            StreamDecoder::Binary(d) => d.feed(bytes, sink),
        }
    }

    /// Every rejection so far, by kind.
    pub fn errors(&self) -> &ErrorCounts {
        match self {
            StreamDecoder::Text(d) => d.errors(),
            StreamDecoder::Binary(d) => d.errors(),
        }
    }

    /// Forgets any partial line/frame (call after a reconnect). Counters are kept.
    pub fn reset_partial(&mut self) {
        match self {
            StreamDecoder::Text(d) => d.reset_partial(),
            StreamDecoder::Binary(d) => d.reset_partial(),
        }
    }
}

/// Checks a decoded quaternion's components: all finite and norm within tolerance.
/// Returns it normalised.
pub(crate) fn validate_quaternion(w: f32, x: f32, y: f32, z: f32) -> Result<Quat, DecodeErrorKind> {
    if !(w.is_finite() && x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(DecodeErrorKind::NonFinite);
    }
    let norm = (w * w + x * x + y * y + z * z).sqrt();
    if (norm - 1.0).abs() > NORM_TOLERANCE {
        return Err(DecodeErrorKind::BadNorm);
    }
    Ok(Quat::from_xyzw(x / norm, y / norm, z / norm, w / norm))
}
