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
//! quaternions whose norm is further from 1 than their printed precision allows (see
//! [`NORM_SLACK`]), and count every rejection by [`DecodeErrorKind`] in [`ErrorCounts`].
//!
//! A flipped bit that still makes a valid, unit-norm number passes a decoder; the
//! [`gate`] behind it compares each sample with the sensor's own recent motion.
//! [`GatedDecoder`] is the two together, what every live link should use.

pub mod binary;
pub mod cobs;
pub mod crc16;
mod error;
pub mod gate;
pub mod text;

pub use error::{DecodeError, DecodeErrorKind, ErrorCounts};
pub use gate::{GateSettings, GatedDecoder, Judgement, PlausibilityGate, Verdict};

use crate::sample::DecodedSample;
use glam::Quat;

/// Norm slack on top of the printed precision: a quaternion is accepted when some unit
/// quaternion lies within its rounding box (each component ± half a unit of its last
/// printed digit: ±0.005 for two decimals, ±0.5/16384 in Q14) grown by this much, then
/// normalised. It covers the sensor's own float error (firmware normalises before
/// printing); anything more is a corrupted digit.
pub const NORM_SLACK: f32 = 0.003;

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

    /// Like [`StreamDecoder::feed`], with each sample's precision: the half-width of its
    /// rounding (text: half a unit of the fewest decimals on the line; binary Q14:
    /// 0.5/16384; 0 for payloads without a quaternion).
    pub fn feed_with_precision(
        &mut self,
        bytes: &[u8],
        sink: impl FnMut(Result<(DecodedSample, f32), DecodeError>),
    ) {
        match self {
            StreamDecoder::Text(d) => d.feed_with_precision(bytes, sink),
            StreamDecoder::Binary(d) => d.feed_with_precision(bytes, sink),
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

/// Checks a decoded quaternion's components `[w, x, y, z]`, each known to ± its
/// `half_width` (rounding): all finite, and some unit quaternion within the rounding box
/// (grown by [`NORM_SLACK`]). Returns it normalised.
pub(crate) fn validate_quaternion(
    c: [f32; 4],
    half_width: [f32; 4],
) -> Result<Quat, DecodeErrorKind> {
    if !c.iter().all(|v| v.is_finite()) {
        return Err(DecodeErrorKind::NonFinite);
    }
    let (mut lo, mut hi, mut norm) = (0.0f32, 0.0f32, 0.0f32);
    for (v, h) in c.into_iter().zip(half_width) {
        let a = v.abs();
        lo += (a - h).max(0.0).powi(2);
        hi += (a + h).powi(2);
        norm += v * v;
    }
    if lo > (1.0 + NORM_SLACK) * (1.0 + NORM_SLACK) || hi < (1.0 - NORM_SLACK) * (1.0 - NORM_SLACK)
    {
        return Err(DecodeErrorKind::BadNorm);
    }
    let norm = norm.sqrt();
    // Numbers printed without decimals have a rounding box wide enough to hold a unit
    // quaternion around `0;0;0;0`; a (near) zero quaternion has no direction to normalise
    // to, so it is refused here rather than becoming NaN.
    if norm < 0.5 {
        return Err(DecodeErrorKind::BadNorm);
    }
    let [w, x, y, z] = c;
    Ok(Quat::from_xyzw(x / norm, y / norm, z / norm, w / norm))
}
