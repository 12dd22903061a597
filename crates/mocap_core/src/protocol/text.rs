//! Seed text protocol (v1): what the thesis' sensors print.
//!
//! One line per sample: `<id><w>;<x>;<y>;<z>` then `\n` or `\r\n`. `<id>` is one ASCII
//! letter (`m` for a master, `s` for its slave, any `a–z`/`A–Z` accepted). The numbers are a
//! unit quaternion `sensor → sensor-world (Z-up)` printed by Arduino's `Serial.print(float)`:
//! optional `-`, integer digits, optionally `.` and any number of decimals (two by default),
//! or `nan` / `inf` / `ovf` for values Arduino cannot print. Example, the identity for
//! sensor `m`: `m1.00;0.00;0.00;0.00`.
//!
//! The host starts streaming by sending one byte. A master forwards its slave's lines on
//! the same link, interleaved line by line with its own. The protocol carries no sequence
//! numbers or timestamps: drops are only visible as a lower rate.

use super::{DecodeError, DecodeErrorKind, ErrorCounts, validate_quaternion};
use crate::sample::{DecodedSample, Payload, SensorId};
use glam::Quat;

/// Longest line accepted, in bytes (without the line ending). A valid line with two
/// decimals is at most 22 bytes; the limit leaves room for long decimals.
pub const MAX_LINE: usize = 96;

/// Streaming decoder for the seed text protocol.
#[derive(Debug, Clone)]
pub struct TextDecoder {
    line: [u8; MAX_LINE],
    len: usize,
    overflowed: bool,
    errors: ErrorCounts,
}

impl Default for TextDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl TextDecoder {
    /// A decoder at the start of a line.
    pub fn new() -> Self {
        TextDecoder {
            line: [0; MAX_LINE],
            len: 0,
            overflowed: false,
            errors: ErrorCounts::default(),
        }
    }

    /// Rejections so far, by kind.
    pub fn errors(&self) -> &ErrorCounts {
        &self.errors
    }

    /// Drops a partial line (after a reconnect).
    pub fn reset_partial(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }

    /// Feeds bytes; calls `sink` for every complete line that is not blank.
    pub fn feed(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<DecodedSample, DecodeError>)) {
        self.feed_with_precision(bytes, |r| sink(r.map(|(s, _)| s)));
    }

    /// Like [`TextDecoder::feed`], with each sample's rounding half-width (half a unit of
    /// the fewest decimals on its line).
    pub fn feed_with_precision(
        &mut self,
        bytes: &[u8],
        mut sink: impl FnMut(Result<(DecodedSample, f32), DecodeError>),
    ) {
        for &b in bytes {
            if b == b'\n' {
                let result = if self.overflowed {
                    Some(Err(DecodeError {
                        kind: DecodeErrorKind::LineTooLong,
                        sensor: None,
                    }))
                } else {
                    let mut line = &self.line[..self.len];
                    if let [rest @ .., b'\r'] = line {
                        line = rest;
                    }
                    (!line.is_empty()).then(|| parse_line_with_precision(line))
                };
                self.len = 0;
                self.overflowed = false;
                if let Some(result) = result {
                    if let Err(e) = &result {
                        self.errors.add(e.kind);
                    }
                    sink(result);
                }
            } else if self.len < MAX_LINE {
                self.line[self.len] = b;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
        }
    }
}

/// Parses one line without its line ending.
pub fn parse_line(line: &[u8]) -> Result<DecodedSample, DecodeError> {
    parse_line_with_precision(line).map(|(s, _)| s)
}

/// Half a unit of the last digit of a number printed with `decimals` decimals.
fn half_unit(decimals: usize) -> f32 {
    (0.5 / POW10[decimals.min(POW10.len() - 1)]) as f32
}

/// Parses one line without its line ending; also returns the rounding half-width of its
/// coarsest number (0.005 for two decimals). The norm check allows exactly what each
/// number's own decimals can carry (see [`crate::protocol::NORM_SLACK`]).
pub fn parse_line_with_precision(line: &[u8]) -> Result<(DecodedSample, f32), DecodeError> {
    let (&first, rest) = line.split_first().ok_or(DecodeError {
        kind: DecodeErrorKind::WrongFieldCount,
        sensor: None,
    })?;
    if !first.is_ascii_alphabetic() {
        return Err(DecodeError {
            kind: DecodeErrorKind::BadSensorId,
            sensor: None,
        });
    }
    let sensor = SensorId(first);
    let fail = |kind| DecodeError {
        kind,
        sensor: Some(sensor),
    };
    let mut values = [0f32; 4];
    let mut half_widths = [0f32; 4];
    let mut count = 0;
    let mut worst: Option<DecodeErrorKind> = None;
    for field in rest.split(|&b| b == b';') {
        if count == 4 {
            return Err(fail(DecodeErrorKind::WrongFieldCount));
        }
        match parse_with_decimals(field) {
            Ok((v, decimals)) => {
                values[count] = v;
                half_widths[count] = half_unit(decimals);
            }
            // Malformed text outranks a well-printed `nan`: it says the line is corrupt.
            Err(kind) => {
                if worst != Some(DecodeErrorKind::BadNumber) {
                    worst = Some(kind);
                }
            }
        }
        count += 1;
    }
    if count != 4 {
        return Err(fail(DecodeErrorKind::WrongFieldCount));
    }
    if let Some(kind) = worst {
        return Err(fail(kind));
    }
    let q = validate_quaternion(values, half_widths).map_err(fail)?;
    let coarsest = half_widths.into_iter().fold(0.0, f32::max);
    Ok((
        DecodedSample {
            sensor,
            sequence: None,
            device_time_us: None,
            payload: Payload::Orientation(q),
        },
        coarsest,
    ))
}

const POW10: [f64; 20] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19,
];

/// Parses a number as Arduino's `Serial.print(float)` prints it: `-?[0-9]+(\.[0-9]*)?`,
/// or `nan`/`inf`/`ovf` (→ [`DecodeErrorKind::NonFinite`]).
pub fn parse_arduino_float(field: &[u8]) -> Result<f32, DecodeErrorKind> {
    parse_with_decimals(field).map(|(v, _)| v)
}

/// [`parse_arduino_float`], also returning how many decimals the number has.
fn parse_with_decimals(field: &[u8]) -> Result<(f32, usize), DecodeErrorKind> {
    let (negative, digits) = match field {
        [b'-', rest @ ..] => (true, rest),
        _ => (false, field),
    };
    if matches!(digits, b"nan" | b"inf" | b"ovf") {
        return Err(DecodeErrorKind::NonFinite);
    }
    let mut mantissa: u64 = 0;
    let mut total_digits = 0usize;
    let mut int_digits = 0usize;
    let mut frac_digits = 0usize;
    let mut seen_point = false;
    for &b in digits {
        match b {
            b'0'..=b'9' => {
                if total_digits == 19 {
                    return Err(DecodeErrorKind::BadNumber);
                }
                mantissa = mantissa * 10 + u64::from(b - b'0');
                total_digits += 1;
                if seen_point {
                    frac_digits += 1;
                } else {
                    int_digits += 1;
                }
            }
            b'.' if !seen_point => seen_point = true,
            _ => return Err(DecodeErrorKind::BadNumber),
        }
    }
    if int_digits == 0 {
        return Err(DecodeErrorKind::BadNumber);
    }
    let value = (mantissa as f64 / POW10[frac_digits]) as f32;
    Ok((if negative { -value } else { value }, frac_digits))
}

/// Appends `value` printed exactly as Arduino's `Serial.print(value, decimals)` prints it
/// on an AVR (single-precision arithmetic, round half up, `nan`/`inf`/`ovf`).
pub fn write_arduino_float(value: f32, decimals: u8, out: &mut Vec<u8>) {
    if value.is_nan() {
        out.extend_from_slice(b"nan");
        return;
    }
    if value.is_infinite() {
        out.extend_from_slice(b"inf");
        return;
    }
    if !(-4_294_967_040.0..=4_294_967_040.0).contains(&value) {
        out.extend_from_slice(b"ovf");
        return;
    }
    let mut number = value;
    if number < 0.0 {
        out.push(b'-');
        number = -number;
    }
    let mut rounding = 0.5f32;
    for _ in 0..decimals {
        rounding /= 10.0;
    }
    number += rounding;
    let int_part = number as u32;
    let mut remainder = number - int_part as f32;
    let mut digits = [0u8; 10];
    let mut n = 0;
    let mut i = int_part;
    loop {
        digits[n] = b'0' + (i % 10) as u8;
        n += 1;
        i /= 10;
        if i == 0 {
            break;
        }
    }
    out.extend(digits[..n].iter().rev());
    if decimals > 0 {
        out.push(b'.');
    }
    for _ in 0..decimals {
        remainder *= 10.0;
        let digit = remainder as u32;
        out.push(b'0' + digit.min(9) as u8);
        remainder -= digit as f32;
    }
}

/// Appends one protocol line for `sensor` with orientation `q` (`sensor → sensor-world`),
/// `decimals` digits after the point (the thesis firmware uses 2), ending in `\r\n` like
/// Arduino's `Serial.println`.
pub fn encode_line(sensor: SensorId, q: Quat, decimals: u8, out: &mut Vec<u8>) {
    out.push(sensor.0);
    for (i, v) in [q.w, q.x, q.y, q.z].into_iter().enumerate() {
        if i > 0 {
            out.push(b';');
        }
        write_arduino_float(v, decimals, out);
    }
    out.extend_from_slice(b"\r\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode_all(bytes: &[u8]) -> Vec<Result<DecodedSample, DecodeError>> {
        let mut d = TextDecoder::new();
        let mut out = Vec::new();
        d.feed(bytes, |r| out.push(r));
        out
    }

    #[test]
    fn the_thesis_line_is_the_identity_for_m() {
        let out = decode_all(b"m1.00;0.00;0.00;0.00\n");
        let s = out[0].unwrap();
        assert_eq!(s.sensor, SensorId(b'm'));
        assert_eq!(s.payload, Payload::Orientation(Quat::IDENTITY));
    }

    #[test]
    fn arduino_printing_matches_known_outputs() {
        let p = |v: f32, d: u8| {
            let mut out = Vec::new();
            write_arduino_float(v, d, &mut out);
            String::from_utf8(out).unwrap()
        };
        assert_eq!(p(1.0, 2), "1.00");
        assert_eq!(p(-0.707, 2), "-0.71");
        assert_eq!(p(0.126, 2), "0.13");
        // Single-precision rounding, as on the AVR: 0.125 + 0.005f32 lands just below 0.13.
        assert_eq!(p(0.125, 2), "0.12");
        assert_eq!(p(-0.001, 2), "-0.00");
        assert_eq!(p(0.5, 0), "1");
        assert_eq!(p(f32::NAN, 2), "nan");
        assert_eq!(p(f32::INFINITY, 2), "inf");
        assert_eq!(p(5e9, 2), "ovf");
        assert_eq!(p(0.12345, 4), "0.1235");
    }

    #[test]
    fn numbers_follow_the_arduino_grammar() {
        assert_eq!(parse_arduino_float(b"-0.25"), Ok(-0.25));
        assert_eq!(parse_arduino_float(b"1"), Ok(1.0));
        assert_eq!(parse_arduino_float(b"0.123456"), Ok(0.123456));
        for bad in [
            &b""[..],
            b"-",
            b".5",
            b"1.2.3",
            b"1e3",
            b"+1",
            b" 1",
            b"0x1",
        ] {
            assert_eq!(
                parse_arduino_float(bad),
                Err(DecodeErrorKind::BadNumber),
                "{bad:?}"
            );
        }
        for special in [&b"nan"[..], b"inf", b"-inf", b"ovf"] {
            assert_eq!(
                parse_arduino_float(special),
                Err(DecodeErrorKind::NonFinite)
            );
        }
    }

    #[test]
    fn every_rejection_has_its_kind_and_is_counted() {
        let cases: [(&[u8], DecodeErrorKind); 7] = [
            (b"1.00;0.00;0.00;0.00\n", DecodeErrorKind::BadSensorId),
            (b"m1.00;0.00;0.00\n", DecodeErrorKind::WrongFieldCount),
            (
                b"m1.00;0.00;0.00;0.00;0.00\n",
                DecodeErrorKind::WrongFieldCount,
            ),
            (b"m1.00;0.0x;0.00;0.00\n", DecodeErrorKind::BadNumber),
            (b"mnan;0.00;0.00;0.00\n", DecodeErrorKind::NonFinite),
            (b"m0.90;0.00;0.00;0.00\n", DecodeErrorKind::BadNorm),
            (&[b'm'; 200], DecodeErrorKind::LineTooLong),
        ];
        for (input, kind) in cases {
            let mut d = TextDecoder::new();
            let mut out = Vec::new();
            d.feed(input, |r| out.push(r));
            d.feed(b"\ns1.00;0.00;0.00;0.00\r\n", |r| out.push(r));
            assert_eq!(
                out[0].unwrap_err().kind,
                kind,
                "{:?}",
                String::from_utf8_lossy(input)
            );
            assert_eq!(d.errors().get(kind), 1);
            assert_eq!(d.errors().total(), 1);
            assert_eq!(
                out.last().unwrap().unwrap().sensor,
                SensorId(b's'),
                "resynchronised"
            );
        }
    }

    #[test]
    fn blank_lines_and_crlf_are_fine() {
        let out = decode_all(b"\r\n\nm0.71;0.71;0.00;0.00\r\n\n");
        assert_eq!(out.len(), 1);
        let Payload::Orientation(q) = out[0].unwrap().payload else {
            panic!()
        };
        assert!(q.is_normalized());
        assert!((q.x - core::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6);
    }
}
