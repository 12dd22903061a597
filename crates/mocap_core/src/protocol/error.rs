//! Decode errors and their counters.
//!
//! Two families share one counter array: the line or frame could not be read (grammar,
//! COBS, CRC, length), or it was read but is not plausible as a body-worn sensor's output
//! (norm, rate of turn, jump off its path, not yet confirmed): see
//! [`DecodeErrorKind::is_implausible`] and [`crate::protocol::gate`].

use crate::sample::SensorId;
use core::fmt;

/// Why a line or frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DecodeErrorKind {
    /// Text: a line longer than [`crate::protocol::text::MAX_LINE`] bytes (usually two lines
    /// run together after a lost newline).
    LineTooLong,
    /// Text: the line does not start with an ASCII letter.
    BadSensorId,
    /// Text: not exactly four `;`-separated numbers.
    WrongFieldCount,
    /// Text: a field is not a number as Arduino prints them (`-0.25`, `1`, `0.1234`).
    BadNumber,
    /// A value is NaN or infinite (Arduino prints `nan`, `inf`, `ovf`).
    NonFinite,
    /// The quaternion's norm is further from 1 than its printed precision allows (text:
    /// the decimals on the line; binary: Q14), plus [`crate::protocol::NORM_SLACK`].
    BadNorm,
    /// Binary: more bytes than any frame before a delimiter.
    FrameTooLong,
    /// Binary: the COBS stuffing is inconsistent.
    Cobs,
    /// Binary: the CRC does not match.
    Crc,
    /// Binary: a frame too short for its header, or whose payload length does not match its type.
    BadLength,
    /// Binary: a payload type this decoder does not know.
    UnknownPayload,
    /// Gate: turned further since the sensor's last accepted sample than any human segment
    /// can in the time between them ([`crate::protocol::gate::GateSettings::max_rate_dps`]).
    TooFast,
    /// Gate: jumped off the path of the sensor's recent motion by more than any human
    /// segment's angular acceleration allows
    /// ([`crate::protocol::gate::GateSettings::max_accel_dps2`]).
    OffPath,
    /// Gate: the first sample of a sensor id (or the first after a restart of its gate),
    /// held until a second sample agrees with it; also where a flipped sensor-id letter
    /// ends up.
    Unconfirmed,
}

impl DecodeErrorKind {
    /// Every kind, in a fixed order (the order of [`ErrorCounts`]).
    pub const ALL: [DecodeErrorKind; 14] = [
        Self::LineTooLong,
        Self::BadSensorId,
        Self::WrongFieldCount,
        Self::BadNumber,
        Self::NonFinite,
        Self::BadNorm,
        Self::FrameTooLong,
        Self::Cobs,
        Self::Crc,
        Self::BadLength,
        Self::UnknownPayload,
        Self::TooFast,
        Self::OffPath,
        Self::Unconfirmed,
    ];

    /// `true` for rejections of samples that were read correctly but are not plausible
    /// (norm, gates); `false` for lines or frames that could not be read at all.
    pub fn is_implausible(self) -> bool {
        matches!(
            self,
            Self::BadNorm | Self::TooFast | Self::OffPath | Self::Unconfirmed
        )
    }

    /// Stable snake_case name, used in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::LineTooLong => "line_too_long",
            Self::BadSensorId => "bad_sensor_id",
            Self::WrongFieldCount => "wrong_field_count",
            Self::BadNumber => "bad_number",
            Self::NonFinite => "non_finite",
            Self::BadNorm => "bad_norm",
            Self::FrameTooLong => "frame_too_long",
            Self::Cobs => "cobs",
            Self::Crc => "crc",
            Self::BadLength => "bad_length",
            Self::UnknownPayload => "unknown_payload",
            Self::TooFast => "too_fast",
            Self::OffPath => "off_path",
            Self::Unconfirmed => "unconfirmed",
        }
    }

    /// One sentence for people.
    pub fn describe(self) -> &'static str {
        match self {
            Self::LineTooLong => "line too long (lost newline?)",
            Self::BadSensorId => "line does not start with a sensor letter",
            Self::WrongFieldCount => "not four ';'-separated numbers",
            Self::BadNumber => "malformed number",
            Self::NonFinite => "NaN or infinite value",
            Self::BadNorm => "quaternion norm off by more than its printed precision allows",
            Self::FrameTooLong => "frame too long (lost delimiter?)",
            Self::Cobs => "broken COBS stuffing",
            Self::Crc => "CRC mismatch",
            Self::BadLength => "frame length does not match its type",
            Self::UnknownPayload => "unknown payload type",
            Self::TooFast => "turned faster than a human segment can",
            Self::OffPath => "jumped off the sensor's path of motion",
            Self::Unconfirmed => "not yet confirmed by a second agreeing sample",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for DecodeErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// One rejected line or frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{kind}{}", sensor.map(|s| format!(" (sensor {s})")).unwrap_or_default())]
pub struct DecodeError {
    /// Why it was rejected.
    pub kind: DecodeErrorKind,
    /// The sensor it came from, when that part was still readable.
    pub sensor: Option<SensorId>,
}

/// Rejection counters, one per [`DecodeErrorKind`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ErrorCounts([u64; DecodeErrorKind::ALL.len()]);

impl ErrorCounts {
    /// Counts one rejection.
    pub fn add(&mut self, kind: DecodeErrorKind) {
        self.0[kind.index()] += 1;
    }

    /// How many rejections of `kind`.
    pub fn get(&self, kind: DecodeErrorKind) -> u64 {
        self.0[kind.index()]
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }

    /// The kinds seen at least once, with their counts.
    pub fn nonzero(&self) -> impl Iterator<Item = (DecodeErrorKind, u64)> + '_ {
        DecodeErrorKind::ALL
            .into_iter()
            .map(|k| (k, self.get(k)))
            .filter(|&(_, n)| n > 0)
    }

    /// Rejections of samples that were read but not plausible
    /// ([`DecodeErrorKind::is_implausible`]).
    pub fn implausible(&self) -> u64 {
        DecodeErrorKind::ALL
            .into_iter()
            .filter(|k| k.is_implausible())
            .map(|k| self.get(k))
            .sum()
    }

    /// Lines or frames that could not be read (everything but the implausible).
    pub fn unreadable(&self) -> u64 {
        self.total() - self.implausible()
    }

    /// Adds another set of counters to this one.
    pub fn merge(&mut self, other: &ErrorCounts) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a += b;
        }
    }
}
