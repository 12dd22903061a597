//! Binary framed protocol (v2): survives a lossy link. Full specification, byte budget and
//! rationale in `docs/PROTOCOL.md`; this module is its reference implementation.
//!
//! A frame on the wire is `COBS(body) 0x00`. The body is
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 1 | high nibble: payload type; low nibble: type flags (full-scale range codes for raw) |
//! | 1 | 1 | sensor id (ASCII letter by convention) |
//! | 2 | 1 | sequence number, per sensor, wrapping |
//! | 3 | 4 | device time in µs, little-endian, wrapping |
//! | 7 | n | payload (little-endian i16/u16 values) |
//! | 7+n | 2 | CRC-16/CCITT-FALSE of bytes `0..7+n`, little-endian |
//!
//! Payload types: [`TYPE_ORIENTATION`] (quaternion, Q14), [`TYPE_RAW6`] (gyro + accel),
//! [`TYPE_RAW9`] (+ magnetometer), [`TYPE_STATUS`] (battery and flags).

use super::{DecodeError, DecodeErrorKind, ErrorCounts, cobs, crc16, validate_quaternion};
use crate::sample::{
    AccelRange, DecodedSample, GyroRange, MAG_UT_PER_LSB, Payload, RawImu, SensorId, Status,
};
use glam::Vec3;

/// Payload type: orientation quaternion `sensor → sensor-world`, w, x, y, z as i16 in Q14
/// (1.0 = 16384). 8 bytes.
pub const TYPE_ORIENTATION: u8 = 0x1;
/// Payload type: raw gyro x, y, z then accel x, y, z, i16 counts; flags bits 0–1 gyro range
/// code, bits 2–3 accel range code. 12 bytes.
pub const TYPE_RAW6: u8 = 0x2;
/// Payload type: [`TYPE_RAW6`] followed by magnetometer x, y, z as i16 at 0.1 µT/LSB. 18 bytes.
pub const TYPE_RAW9: u8 = 0x3;
/// Payload type: battery mV (u16), status flags (u8). 3 bytes.
pub const TYPE_STATUS: u8 = 0x4;

/// Status flag: the sensor's gyro/accel offsets were loaded from EEPROM.
pub const STATUS_CALIBRATED: u8 = 1 << 0;
/// Status flag: battery below the firmware's threshold.
pub const STATUS_LOW_BATTERY: u8 = 1 << 1;
/// Status flag: a master has heard nothing from its slave for a second.
pub const STATUS_SLAVE_LOST: u8 = 1 << 2;
/// Status flag: the IMU's FIFO overflowed, samples were lost on the sensor.
pub const STATUS_FIFO_OVERFLOW: u8 = 1 << 3;

/// Header bytes before the payload.
pub const HEADER_LEN: usize = 7;
/// CRC bytes after the payload.
pub const CRC_LEN: usize = 2;
/// Longest encoded frame accepted (without delimiter); longer runs are garbage.
pub const MAX_ENCODED_FRAME: usize = 64;

/// Q14 fixed point scale of quaternion components.
pub const QUAT_SCALE: f32 = 16384.0;

/// Payload length for a type, or `None` if unknown.
pub fn payload_len(kind: u8) -> Option<usize> {
    match kind {
        TYPE_ORIENTATION => Some(8),
        TYPE_RAW6 => Some(12),
        TYPE_RAW9 => Some(18),
        TYPE_STATUS => Some(3),
        _ => None,
    }
}

/// Bytes one frame of payload type `kind` takes on the wire, delimiter included.
pub fn wire_len(kind: u8) -> Option<usize> {
    payload_len(kind).map(|n| cobs::max_encoded_len(HEADER_LEN + n + CRC_LEN) + 1)
}

/// Streaming decoder for the binary framed protocol.
#[derive(Debug, Clone)]
pub struct BinaryDecoder {
    buf: [u8; MAX_ENCODED_FRAME],
    len: usize,
    overflowed: bool,
    errors: ErrorCounts,
}

impl Default for BinaryDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl BinaryDecoder {
    /// A decoder waiting for the first delimiter-terminated frame.
    pub fn new() -> Self {
        BinaryDecoder {
            buf: [0; MAX_ENCODED_FRAME],
            len: 0,
            overflowed: false,
            errors: ErrorCounts::default(),
        }
    }

    /// Rejections so far, by kind.
    pub fn errors(&self) -> &ErrorCounts {
        &self.errors
    }

    /// Drops a partial frame (after a reconnect).
    pub fn reset_partial(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }

    /// Feeds bytes; calls `sink` for every complete frame. Empty frames (two delimiters in
    /// a row, used to flush a link) are skipped silently.
    pub fn feed(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<DecodedSample, DecodeError>)) {
        self.feed_with_precision(bytes, |r| sink(r.map(|(s, _)| s)));
    }

    /// Like [`BinaryDecoder::feed`], with each sample's rounding half-width (0.5/16384 for
    /// a Q14 quaternion, 0 for other payloads).
    pub fn feed_with_precision(
        &mut self,
        bytes: &[u8],
        mut sink: impl FnMut(Result<(DecodedSample, f32), DecodeError>),
    ) {
        let mut rest = bytes;
        while !rest.is_empty() {
            let (part, delimited) = match rest.iter().position(|&b| b == 0) {
                Some(i) => (&rest[..i], Some(i)),
                None => (rest, None),
            };
            let room = MAX_ENCODED_FRAME - self.len;
            if part.len() <= room && !self.overflowed {
                self.buf[self.len..self.len + part.len()].copy_from_slice(part);
                self.len += part.len();
            } else {
                self.overflowed = true;
            }
            let Some(i) = delimited else { break };
            rest = &rest[i + 1..];
            let result = if self.overflowed {
                Some(Err(DecodeError {
                    kind: DecodeErrorKind::FrameTooLong,
                    sensor: None,
                }))
            } else if self.len == 0 {
                None
            } else if self.len == part.len() {
                // The whole frame is in this chunk: decode it in place.
                Some(decode_frame(part))
            } else {
                Some(decode_frame(&self.buf[..self.len]))
            };
            self.len = 0;
            self.overflowed = false;
            if let Some(result) = result {
                if let Err(e) = &result {
                    self.errors.add(e.kind);
                }
                sink(result.map(|s| {
                    let precision = match s.payload {
                        Payload::Orientation(_) => Q14_HALF_WIDTH,
                        _ => 0.0,
                    };
                    (s, precision)
                }));
            }
        }
    }
}

/// Rounding half-width of a Q14 quaternion component.
const Q14_HALF_WIDTH: f32 = 0.5 / QUAT_SCALE;

fn i16_at(b: &[u8], i: usize) -> i16 {
    i16::from_le_bytes([b[i], b[i + 1]])
}

fn vec3_at(b: &[u8], i: usize, scale: f32) -> Vec3 {
    Vec3::new(
        f32::from(i16_at(b, i)) * scale,
        f32::from(i16_at(b, i + 2)) * scale,
        f32::from(i16_at(b, i + 4)) * scale,
    )
}

/// Decodes one COBS-encoded frame (delimiter removed).
pub fn decode_frame(encoded: &[u8]) -> Result<DecodedSample, DecodeError> {
    let err = |kind, sensor| DecodeError { kind, sensor };
    let mut body = [0u8; MAX_ENCODED_FRAME];
    let n = cobs::decode(encoded, &mut body).map_err(|_| err(DecodeErrorKind::Cobs, None))?;
    let body = &body[..n];
    if n < HEADER_LEN + CRC_LEN {
        return Err(err(DecodeErrorKind::BadLength, None));
    }
    let (data, crc) = body.split_at(n - CRC_LEN);
    if crc16::checksum(data) != u16::from_le_bytes([crc[0], crc[1]]) {
        return Err(err(DecodeErrorKind::Crc, None));
    }
    let kind = data[0] >> 4;
    let flags = data[0] & 0x0F;
    let sensor = SensorId(data[1]);
    let sequence = data[2];
    let device_time_us = u32::from_le_bytes([data[3], data[4], data[5], data[6]]);
    let p = &data[HEADER_LEN..];
    let expected = payload_len(kind).ok_or(err(DecodeErrorKind::UnknownPayload, Some(sensor)))?;
    if p.len() != expected {
        return Err(err(DecodeErrorKind::BadLength, Some(sensor)));
    }
    let payload = match kind {
        TYPE_ORIENTATION => {
            let c = |i| f32::from(i16_at(p, i)) / QUAT_SCALE;
            let q = validate_quaternion([c(0), c(2), c(4), c(6)], [Q14_HALF_WIDTH; 4])
                .map_err(|k| err(k, Some(sensor)))?;
            Payload::Orientation(q)
        }
        TYPE_RAW6 | TYPE_RAW9 => {
            let gyro_range = GyroRange::from_code(flags);
            let accel_range = AccelRange::from_code(flags >> 2);
            Payload::Raw(RawImu {
                gyro: vec3_at(p, 0, gyro_range.rad_per_s_per_lsb()),
                accel: vec3_at(p, 6, accel_range.m_per_s2_per_lsb()),
                mag: (kind == TYPE_RAW9).then(|| vec3_at(p, 12, MAG_UT_PER_LSB)),
                gyro_range,
                accel_range,
            })
        }
        _ => Payload::Status(Status {
            battery_mv: u16::from_le_bytes([p[0], p[1]]),
            flags: p[2],
        }),
    };
    Ok(DecodedSample {
        sensor,
        sequence: Some(sequence),
        device_time_us: Some(device_time_us),
        payload,
    })
}

/// Quantises a physical value to i16 counts (round to nearest, saturating at the range).
pub fn quantise(value: f32, unit_per_lsb: f32) -> i16 {
    let counts = (value / unit_per_lsb).round();
    if counts.is_nan() {
        0
    } else {
        counts.clamp(-32768.0, 32767.0) as i16
    }
}

fn push_vec3(v: Vec3, unit_per_lsb: f32, out: &mut Vec<u8>) {
    for c in v.to_array() {
        out.extend_from_slice(&quantise(c, unit_per_lsb).to_le_bytes());
    }
}

/// Appends one frame, COBS-stuffed and delimited, for `sample` (missing sequence/time are
/// sent as 0). Raw values are quantised at the sample's full-scale ranges; a quaternion is
/// sent as given (normalise it first).
pub fn encode_frame(sample: &DecodedSample, out: &mut Vec<u8>) {
    let mut body: Vec<u8> = Vec::with_capacity(HEADER_LEN + 18 + CRC_LEN);
    let (kind, flags) = match &sample.payload {
        Payload::Orientation(_) => (TYPE_ORIENTATION, 0),
        Payload::Raw(raw) => (
            if raw.mag.is_some() {
                TYPE_RAW9
            } else {
                TYPE_RAW6
            },
            raw.gyro_range.code() | raw.accel_range.code() << 2,
        ),
        Payload::Status(_) => (TYPE_STATUS, 0),
    };
    body.push(kind << 4 | flags);
    body.push(sample.sensor.0);
    body.push(sample.sequence.unwrap_or(0));
    body.extend_from_slice(&sample.device_time_us.unwrap_or(0).to_le_bytes());
    match &sample.payload {
        Payload::Orientation(q) => {
            for c in [q.w, q.x, q.y, q.z] {
                body.extend_from_slice(&quantise(c, 1.0 / QUAT_SCALE).to_le_bytes());
            }
        }
        Payload::Raw(raw) => {
            push_vec3(raw.gyro, raw.gyro_range.rad_per_s_per_lsb(), &mut body);
            push_vec3(raw.accel, raw.accel_range.m_per_s2_per_lsb(), &mut body);
            if let Some(mag) = raw.mag {
                push_vec3(mag, MAG_UT_PER_LSB, &mut body);
            }
        }
        Payload::Status(s) => {
            body.extend_from_slice(&s.battery_mv.to_le_bytes());
            body.push(s.flags);
        }
    }
    let crc = crc16::checksum(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    cobs::encode(&body, out);
    out.push(0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn decode_all(bytes: &[u8]) -> (Vec<Result<DecodedSample, DecodeError>>, ErrorCounts) {
        let mut d = BinaryDecoder::new();
        let mut out = Vec::new();
        d.feed(bytes, |r| out.push(r));
        (out, *d.errors())
    }

    fn orientation(id: u8, seq: u8) -> DecodedSample {
        DecodedSample {
            sensor: SensorId(id),
            sequence: Some(seq),
            device_time_us: Some(123_456_789),
            payload: Payload::Orientation(Quat::from_rotation_y(0.5)),
        }
    }

    #[test]
    fn byte_budget_fits_two_raw_sensors_at_200_hz_on_115200_baud() {
        assert_eq!(wire_len(TYPE_RAW6), Some(23));
        assert_eq!(wire_len(TYPE_ORIENTATION), Some(19));
        let bytes_per_s = 2 * 200 * wire_len(TYPE_RAW6).unwrap();
        let link_capacity = 115_200 / 10; // 8N1: ten bits per byte
        assert!(
            bytes_per_s * 100 <= link_capacity * 80,
            "{bytes_per_s} B/s of {link_capacity}"
        );
    }

    #[test]
    fn every_payload_roundtrips() {
        let raw = RawImu {
            gyro: Vec3::new(0.1, -2.0, 30.0),
            accel: Vec3::new(0.0, 9.80665, -3.0),
            mag: Some(Vec3::new(20.0, -5.5, 40.1)),
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G4,
        };
        let samples = [
            orientation(b'm', 7),
            DecodedSample {
                payload: Payload::Raw(raw),
                ..orientation(b's', 255)
            },
            DecodedSample {
                payload: Payload::Raw(RawImu { mag: None, ..raw }),
                ..orientation(b's', 0)
            },
            DecodedSample {
                payload: Payload::Status(Status {
                    battery_mv: 3712,
                    flags: STATUS_CALIBRATED,
                }),
                ..orientation(b'm', 9)
            },
        ];
        let mut wire = Vec::new();
        for s in &samples {
            encode_frame(s, &mut wire);
        }
        let (out, errors) = decode_all(&wire);
        assert_eq!(errors.total(), 0);
        assert_eq!(out.len(), samples.len());
        for (got, want) in out.iter().zip(&samples) {
            let got = got.unwrap();
            assert_eq!(
                (got.sensor, got.sequence, got.device_time_us),
                (want.sensor, want.sequence, want.device_time_us)
            );
            match (got.payload, want.payload) {
                (Payload::Orientation(a), Payload::Orientation(b)) => {
                    assert!(a.angle_between(b) < 1e-3)
                }
                (Payload::Raw(a), Payload::Raw(b)) => {
                    assert!(a.gyro.abs_diff_eq(b.gyro, b.gyro_range.rad_per_s_per_lsb()));
                    assert!(
                        a.accel
                            .abs_diff_eq(b.accel, b.accel_range.m_per_s2_per_lsb())
                    );
                    assert_eq!(a.mag.is_some(), b.mag.is_some());
                    if let (Some(x), Some(y)) = (a.mag, b.mag) {
                        assert!(x.abs_diff_eq(y, MAG_UT_PER_LSB));
                    }
                }
                (a, b) => assert_eq!(a, b),
            }
        }
    }

    #[test]
    fn corrupt_frames_are_rejected_by_kind_and_the_next_one_decodes() {
        let mut good = Vec::new();
        encode_frame(&orientation(b'm', 1), &mut good);
        let mut flipped = good.clone();
        flipped[5] ^= 0x10;
        let mut bad_type = vec![0x70, b'm', 0, 0, 0, 0, 0];
        let crc = crc16::checksum(&bad_type);
        bad_type.extend_from_slice(&crc.to_le_bytes());
        let mut unknown = Vec::new();
        cobs::encode(&bad_type, &mut unknown);
        unknown.push(0);
        let cases: [(Vec<u8>, DecodeErrorKind); 4] = [
            (flipped, DecodeErrorKind::Crc),
            (
                vec![1u8; 200].into_iter().chain([0]).collect(),
                DecodeErrorKind::FrameTooLong,
            ),
            (vec![5, 1, 0], DecodeErrorKind::Cobs),
            (unknown, DecodeErrorKind::UnknownPayload),
        ];
        for (bad, kind) in cases {
            let (out, errors) = decode_all(&[bad.as_slice(), &good].concat());
            assert_eq!(out[0].unwrap_err().kind, kind);
            assert_eq!(errors.get(kind), 1);
            assert_eq!(out.last().unwrap().unwrap().sequence, Some(1));
        }
    }
}
