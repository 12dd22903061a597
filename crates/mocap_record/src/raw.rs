//! The raw take: every sensor sample of a take as it arrived (before fusion for raw IMU
//! sensors), with its timestamp and the calibrations in force, so the take can be solved
//! again later with another calibration, filter or frame rate ([`crate::resolve()`]).
//! See docs/RECORDING.md for the byte layout.
//!
//! A raw take is a [text header](crate::header) (`MOCAP-RAW 1`, the skeleton, fps, channel
//! order, `take_start` and, when known at the start, the calibration) followed by
//! [records](crate::record):
//!
//! - `S` — one sample: sensor key, time (f64 seconds), sequence number and device time
//!   when the wire carried them, and the payload (orientation, with the smoothed one the
//!   application used when they differ; raw gyro/accel/mag with ranges and the
//!   orientation the application fused from it; or a status report);
//! - `C` — a calibration taking effect at a time (calibration during the take, a heading
//!   reset);
//! - `E` — the normal end of the take: its end time and frame count (absent after a crash).

use crate::error::FormatError;
use crate::header::{self, HeaderWriter, TakeLayout};
use crate::record::{self, Fields, RecordReader, Tail, usable_rotation};
use mocap_core::fusion::FilterKind;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sample::{AccelRange, DecodedSample, GyroRange, Payload, RawImu, SensorId, Status};
use mocap_core::skeleton::Joint;
use mocap_core::solve::{Calibration, CalibrationMethod, SensorCalibration, SensorKey};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// First word of a raw take.
pub const RAW_MAGIC: &str = "MOCAP-RAW";

/// How far from `take_start` a sample or the end may lie, seconds (a week). Times are
/// what the reader trusts to size the BVH it makes, so a crafted time cannot ask for
/// billions of frames.
pub const MAX_TAKE_SECONDS: f64 = 7.0 * 24.0 * 3600.0;

/// Bytes of one sensor in a `C` record.
const CALIBRATION_SENSOR_LEN: usize = 2 + 1 + 1 + 16 + 16;
const SAMPLE: u8 = b'S';
const CALIBRATION: u8 = b'C';
const END: u8 = b'E';

/// One sample as stored: what arrived, when, and the orientation the application used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawSample {
    /// The sensor.
    pub key: SensorKey,
    /// Timestamp on the take's clock, seconds.
    pub time: f64,
    /// The sample as decoded from the wire.
    pub sample: DecodedSample,
    /// `sensor → sensor-world` the application solved with: the payload itself or its
    /// smoothed orientation for fused sensors, the host filter's output for raw ones;
    /// `None` for status reports.
    pub orientation: Option<Quat>,
}

/// One record of a raw take.
#[derive(Clone, Debug, PartialEq)]
pub enum RawEvent {
    /// A sample.
    Sample(RawSample),
    /// A calibration used for frames from `from` seconds on.
    Calibration {
        /// When it takes effect, seconds.
        from: f64,
        /// The calibration.
        calibration: Calibration,
    },
    /// The take ended normally.
    End {
        /// Time of the last frame, seconds.
        time: f64,
        /// Frames recorded.
        frames: u64,
    },
}

/// The host filters a raw take records: every raw sensor's, and overrides per sensor.
pub(crate) type HostFilters<'a> = (FilterKind, &'a [(SensorKey, FilterKind)]);

pub(crate) fn header_bytes(
    layout: &TakeLayout,
    calibration: Option<&Calibration>,
    host_filters: HostFilters<'_>,
) -> Vec<u8> {
    let mut h = HeaderWriter::new(RAW_MAGIC, 1);
    h.line(
        "writer",
        concat!("mocap_record ", env!("CARGO_PKG_VERSION")),
    );
    h.layout(layout);
    h.host_filters(host_filters.0, host_filters.1);
    if let Some(c) = calibration {
        h.calibration(c);
    }
    h.finish()
}

fn put_quat(q: Quat, b: &mut Vec<u8>) {
    for v in q.to_array() {
        b.extend_from_slice(&v.to_le_bytes());
    }
}

fn put_vec3(v: Vec3, b: &mut Vec<u8>) {
    for x in v.to_array() {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

/// Appends an `S` record.
pub(crate) fn encode_sample(s: &RawSample, body: &mut Vec<u8>, out: &mut Vec<u8>) {
    body.clear();
    body.extend_from_slice(&s.key.link.to_le_bytes());
    body.push(s.key.id.0);
    body.extend_from_slice(&s.time.to_le_bytes());
    let d = &s.sample;
    let flags = u8::from(d.sequence.is_some()) | (u8::from(d.device_time_us.is_some()) << 1);
    body.push(flags);
    body.push(d.sequence.unwrap_or(0));
    body.extend_from_slice(&d.device_time_us.unwrap_or(0).to_le_bytes());
    match d.payload {
        Payload::Orientation(q) => match s.orientation.filter(|&used| used != q) {
            // The reading as the application used it (unsmoothed).
            None => {
                body.push(0);
                put_quat(q, body);
            }
            // Smoothed: the reading, then the orientation the application used.
            Some(used) => {
                body.push(3);
                put_quat(q, body);
                put_quat(used, body);
            }
        },
        Payload::Raw(r) => {
            body.push(1);
            put_vec3(r.gyro, body);
            put_vec3(r.accel, body);
            body.push(
                r.gyro_range.code()
                    | (r.accel_range.code() << 2)
                    | (u8::from(r.mag.is_some()) << 4),
            );
            if let Some(m) = r.mag {
                put_vec3(m, body);
            }
            put_quat(s.orientation.unwrap_or(Quat::NAN), body);
        }
        Payload::Status(st) => {
            body.push(2);
            body.extend_from_slice(&st.battery_mv.to_le_bytes());
            body.push(st.flags);
        }
    }
    record::encode(SAMPLE, body, out);
}

/// Appends a `C` record.
pub(crate) fn encode_calibration(from: f64, c: &Calibration, out: &mut Vec<u8>) {
    let mut body = Vec::with_capacity(11 + 36 * c.sensors.len());
    body.extend_from_slice(&from.to_le_bytes());
    body.push(match c.method {
        CalibrationMethod::TwoPose => 0,
        CalibrationMethod::TPoseOnly => 1,
    });
    let sensors = &c.sensors[..c.sensors.len().min(1800)];
    body.extend_from_slice(&(sensors.len() as u16).to_le_bytes());
    for s in sensors {
        body.extend_from_slice(&s.key.link.to_le_bytes());
        body.push(s.key.id.0);
        body.push(s.joint.index() as u8);
        put_quat(s.world_from_sensor_world, &mut body);
        put_quat(s.sensor_to_bone, &mut body);
    }
    record::encode(CALIBRATION, &body, out);
}

/// Appends an `E` record.
pub(crate) fn encode_end(time: f64, frames: u64, out: &mut Vec<u8>) {
    let mut body = Vec::with_capacity(16);
    body.extend_from_slice(&time.to_le_bytes());
    body.extend_from_slice(&frames.to_le_bytes());
    record::encode(END, &body, out);
}

fn quat(f: &mut Fields) -> Option<Quat> {
    Some(Quat::from_xyzw(f.f32()?, f.f32()?, f.f32()?, f.f32()?))
}

fn vec3(f: &mut Fields) -> Option<Vec3> {
    Some(Vec3::new(f.f32()?, f.f32()?, f.f32()?))
}

fn decode_sample(body: &[u8]) -> Option<RawSample> {
    let mut f = Fields::new(body);
    let key = SensorKey {
        link: f.u16()?,
        id: SensorId(f.u8()?),
    };
    let time = f.f64()?;
    let flags = f.u8()?;
    let seq = f.u8()?;
    let device_time = f.u32()?;
    let kind = f.u8()?;
    let (payload, orientation) = match kind {
        0 => {
            let q = quat(&mut f)?;
            if !usable_rotation(q) {
                return None;
            }
            (Payload::Orientation(q), Some(q))
        }
        3 => {
            let q = quat(&mut f)?;
            let used = quat(&mut f)?;
            if !(usable_rotation(q) && usable_rotation(used)) {
                return None;
            }
            (Payload::Orientation(q), Some(used))
        }
        1 => {
            let gyro = vec3(&mut f)?;
            let accel = vec3(&mut f)?;
            let ranges = f.u8()?;
            let mag = if ranges & 0x10 != 0 {
                Some(vec3(&mut f)?)
            } else {
                None
            };
            let used = quat(&mut f)?;
            // NaN marks "not fused"; any other unusable value is damage.
            if used.is_finite() && !usable_rotation(used) {
                return None;
            }
            if !(gyro.is_finite() && accel.is_finite() && mag.is_none_or(Vec3::is_finite)) {
                return None;
            }
            let raw = RawImu {
                gyro,
                accel,
                mag,
                gyro_range: GyroRange::from_code(ranges),
                accel_range: AccelRange::from_code(ranges >> 2),
            };
            (Payload::Raw(raw), used.is_finite().then_some(used))
        }
        2 => {
            let battery_mv = f.u16()?;
            let flags = f.u8()?;
            (Payload::Status(Status { battery_mv, flags }), None)
        }
        _ => return None,
    };
    if !f.is_empty() || !time.is_finite() {
        return None;
    }
    Some(RawSample {
        key,
        time,
        sample: DecodedSample {
            sensor: key.id,
            sequence: (flags & 1 != 0).then_some(seq),
            device_time_us: (flags & 2 != 0).then_some(device_time),
            payload,
        },
        orientation,
    })
}

fn decode_calibration(body: &[u8]) -> Option<(f64, Calibration)> {
    let mut f = Fields::new(body);
    let from = f.f64()?;
    let method = match f.u8()? {
        0 => CalibrationMethod::TwoPose,
        1 => CalibrationMethod::TPoseOnly,
        _ => return None,
    };
    let n = f.u16()?;
    // The count must be what the record holds: never reserve from it otherwise.
    if usize::from(n) * CALIBRATION_SENSOR_LEN != f.remaining() {
        return None;
    }
    let mut sensors = Vec::with_capacity(usize::from(n));
    for _ in 0..n {
        let key = SensorKey {
            link: f.u16()?,
            id: SensorId(f.u8()?),
        };
        let joint = Joint::from_index(usize::from(f.u8()?))?;
        let w = quat(&mut f)?;
        let m = quat(&mut f)?;
        if !(usable_rotation(w) && usable_rotation(m)) {
            return None;
        }
        sensors.push(SensorCalibration {
            key,
            joint,
            world_from_sensor_world: w,
            sensor_to_bone: m,
        });
    }
    (f.is_empty() && !from.is_nan()).then_some((from, Calibration { method, sensors }))
}

/// Reads a raw take.
pub struct RawReader {
    layout: TakeLayout,
    calibration: Option<Calibration>,
    host_filters: (FilterKind, Vec<(SensorKey, FilterKind)>),
    records: RecordReader<Box<dyn BufRead + Send>>,
    index: u64,
}

impl RawReader {
    /// Opens a raw take and reads its header.
    pub fn open(path: &Path) -> Result<RawReader, FormatError> {
        Self::from_reader(File::open(path)?)
    }

    /// Reads a raw take's header from any byte stream (a file, a buffer); records follow
    /// with [`RawReader::next_event`].
    pub fn from_reader(reader: impl Read + Send + 'static) -> Result<RawReader, FormatError> {
        let mut r: Box<dyn BufRead + Send> = Box::new(BufReader::with_capacity(1 << 16, reader));
        let (_, lines) = header::read(&mut r, RAW_MAGIC, "raw take")?;
        let layout = header::parse_layout(&lines)?;
        let calibration = header::parse_calibration(&lines)?;
        let host_filters = header::parse_host_filters(&lines)?;
        Ok(RawReader {
            layout,
            calibration,
            host_filters,
            records: RecordReader::new(r),
            index: 0,
        })
    }

    /// The host filter that fused the take's raw sensors live, and the sensors fused by
    /// another one (a take that does not say was fused by the default filter, VQF).
    pub fn host_filters(&self) -> (FilterKind, &[(SensorKey, FilterKind)]) {
        (self.host_filters.0, &self.host_filters.1)
    }

    /// Skeleton, frame rate, channel order and start time of the take.
    pub fn layout(&self) -> &TakeLayout {
        &self.layout
    }

    /// The calibration in force when the take started, if it was known then.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// Why reading stopped before the end of the file, after `next_event` returned `None`.
    pub fn tail(&self) -> Option<Tail> {
        self.records.tail()
    }

    /// The next record; `None` at the end. A record that passed its checksum but cannot be
    /// decoded is an error naming its index: unknown kinds, wrong lengths, rotations that
    /// are not finite near-unit quaternions, non-finite sensor values, times further than
    /// [`MAX_TAKE_SECONDS`] from `take_start`, and an end record claiming more frames
    /// than its time spans at the take's frame rate.
    pub fn next_event(&mut self) -> Result<Option<RawEvent>, FormatError> {
        let Some(rec) = self.records.next_record()? else {
            return Ok(None);
        };
        let index = self.index;
        self.index += 1;
        let bad = |what: &str| FormatError::BadRecord {
            index,
            message: format!("malformed {what} record"),
        };
        let start = self.layout.take_start;
        let in_take = |t: f64| (t - start).abs() <= MAX_TAKE_SECONDS;
        let event = match rec.tag {
            SAMPLE => {
                let s = decode_sample(&rec.body).ok_or_else(|| bad("sample"))?;
                if !in_take(s.time) {
                    return Err(FormatError::BadRecord {
                        index,
                        message: format!(
                            "sample time {} s is more than {MAX_TAKE_SECONDS} s from take_start {start} s",
                            s.time
                        ),
                    });
                }
                RawEvent::Sample(s)
            }
            CALIBRATION => {
                let (from, calibration) =
                    decode_calibration(&rec.body).ok_or_else(|| bad("calibration"))?;
                RawEvent::Calibration { from, calibration }
            }
            END => {
                let mut f = Fields::new(&rec.body);
                let (time, frames) = match (f.f64(), f.u64(), f.is_empty()) {
                    (Some(time), Some(frames), true) if time.is_finite() && in_take(time) => {
                        (time, frames)
                    }
                    _ => return Err(bad("end")),
                };
                // Frame k is at take_start + k / fps: the last one at or before `time`.
                let spanned = ((time - start) * self.layout.fps + 1e-6).floor().max(-1.0) + 1.0;
                if frames as f64 > spanned {
                    return Err(FormatError::BadRecord {
                        index,
                        message: format!(
                            "end record claims {frames} frames but {time} s spans {spanned} at {} fps",
                            self.layout.fps
                        ),
                    });
                }
                RawEvent::End { time, frames }
            }
            other => {
                return Err(FormatError::BadRecord {
                    index,
                    message: format!("unknown record type {other:#04x}"),
                });
            }
        };
        Ok(Some(event))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::bvh::EulerOrder;
    use mocap_core::skeleton::Skeleton;

    #[test]
    fn every_record_kind_round_trips() {
        let layout = TakeLayout {
            skeleton: Skeleton::humanoid(1.9).unwrap(),
            fps: 100.0,
            order: EulerOrder::XYZ,
            take_start: 1.5,
        };
        let key = SensorKey {
            link: 2,
            id: SensorId(b's'),
        };
        let cal = Calibration {
            method: CalibrationMethod::TwoPose,
            sensors: vec![SensorCalibration {
                key,
                joint: Joint::Head,
                world_from_sensor_world: Quat::from_rotation_y(1.0),
                sensor_to_bone: Quat::from_rotation_x(0.2),
            }],
        };
        let fused = RawSample {
            key,
            time: 0.25,
            sample: DecodedSample {
                sensor: key.id,
                sequence: None,
                device_time_us: None,
                payload: Payload::Orientation(Quat::from_rotation_z(0.5)),
            },
            orientation: Some(Quat::from_rotation_z(0.5)),
        };
        let raw = RawSample {
            key,
            time: 0.26,
            sample: DecodedSample {
                sensor: key.id,
                sequence: Some(250),
                device_time_us: Some(4_000_000_000),
                payload: Payload::Raw(RawImu {
                    gyro: Vec3::new(0.1, -2.0, 3.0),
                    accel: Vec3::new(0.0, 0.2, 9.8),
                    mag: Some(Vec3::new(20.0, 0.0, -40.0)),
                    gyro_range: GyroRange::Dps500,
                    accel_range: AccelRange::G8,
                }),
            },
            orientation: Some(Quat::from_rotation_y(-0.3)),
        };
        let status = RawSample {
            sample: DecodedSample {
                payload: Payload::Status(Status {
                    battery_mv: 3900,
                    flags: 5,
                }),
                ..fused.sample
            },
            orientation: None,
            ..fused
        };
        // A fused reading the application smoothed keeps both.
        let smoothed = RawSample {
            time: 0.27,
            orientation: Some(Quat::from_rotation_z(0.45)),
            ..fused
        };
        let mut bytes = header_bytes(&layout, Some(&cal), (FilterKind::default(), &[]));
        let mut body = Vec::new();
        for s in [&fused, &raw, &status, &smoothed] {
            encode_sample(s, &mut body, &mut bytes);
        }
        encode_calibration(7.5, &cal, &mut bytes);
        encode_end(9.0, 751, &mut bytes);
        let dir = std::env::temp_dir().join(format!("mocap_raw_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.raw");
        std::fs::write(&path, &bytes).unwrap();
        let mut r = RawReader::open(&path).unwrap();
        assert_eq!(r.layout(), &layout);
        assert_eq!(r.calibration(), Some(&cal));
        let mut events = Vec::new();
        while let Some(e) = r.next_event().unwrap() {
            events.push(e);
        }
        assert_eq!(
            events,
            vec![
                RawEvent::Sample(fused),
                RawEvent::Sample(raw),
                RawEvent::Sample(status),
                RawEvent::Sample(smoothed),
                RawEvent::Calibration {
                    from: 7.5,
                    calibration: cal
                },
                RawEvent::End {
                    time: 9.0,
                    frames: 751
                },
            ]
        );
        assert_eq!(r.tail(), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_damaged_smoothed_sample_is_an_error_naming_its_record() {
        let layout = TakeLayout {
            skeleton: Skeleton::humanoid(1.75).unwrap(),
            fps: 100.0,
            order: EulerOrder::ZXY,
            take_start: 0.0,
        };
        let key = SensorKey {
            link: 0,
            id: SensorId(b'm'),
        };
        let smoothed = |used: Quat| RawSample {
            key,
            time: 0.5,
            sample: DecodedSample {
                sensor: key.id,
                sequence: None,
                device_time_us: None,
                payload: Payload::Orientation(Quat::IDENTITY),
            },
            orientation: Some(used),
        };
        // A kind-3 record whose smoothed orientation is not a rotation, and one cut short
        // of it (its checksum still right): each the second record, refused by name; the
        // first one reads.
        let good = smoothed(Quat::from_rotation_x(0.1));
        let dir = std::env::temp_dir().join(format!("mocap_raw_bad3_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, damage) in [("nan", 0usize), ("short", 16)] {
            let mut bytes = header_bytes(&layout, None, (FilterKind::default(), &[]));
            let mut body = Vec::new();
            encode_sample(&good, &mut body, &mut bytes);
            let bad = smoothed(if damage == 0 {
                Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)
            } else {
                Quat::from_rotation_y(0.2)
            });
            let mut scratch = Vec::new();
            encode_sample(&bad, &mut body, &mut scratch);
            record::encode(SAMPLE, &body[..body.len() - damage], &mut bytes);
            let path = dir.join(format!("{name}.raw"));
            std::fs::write(&path, &bytes).unwrap();
            let mut r = RawReader::open(&path).unwrap();
            assert_eq!(r.next_event().unwrap(), Some(RawEvent::Sample(good)));
            match r.next_event() {
                Err(FormatError::BadRecord { index, message }) => {
                    assert_eq!(index, 1, "{name}");
                    assert_eq!(message, "malformed sample record", "{name}");
                }
                other => panic!("{name}: {other:?}"),
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
