//! The self-describing text header that opens journals and raw takes.
//!
//! The header is ASCII lines ending in LF: a magic line (`MOCAP-JOURNAL 1`,
//! `MOCAP-RAW 1`), then `key value…` lines, then `end`. Binary records follow right
//! after `end\n`. Numbers are written as the shortest decimal that reads back to the same
//! value, so nothing is lost. Shared items:
//!
//! | line | meaning |
//! |---|---|
//! | `fps 100` | output frame rate, frames per second |
//! | `order ZXY` | BVH rotation channel order |
//! | `take_start 9` | sensor-clock time of frame 0, seconds |
//! | `joint NAME ox oy oz tx ty tz` | one skeleton bone, parents first: [`Bone::offset`] and [`Bone::tip`], metres |
//! | `calibration two_pose` | method of the calibration lines that follow |
//! | `sensor LINK ID JOINT wx wy wz ww mx my mz mw` | one sensor's calibration: link index, id byte, bone, `W` and `M` quaternions (x y z w) |
//!
//! Unknown keys are skipped, so later versions can add lines.

use crate::error::FormatError;
use mocap_core::bvh::EulerOrder;
use mocap_core::fusion::FilterKind;
use mocap_core::glam::{Quat, Vec3};
use mocap_core::sample::SensorId;
use mocap_core::skeleton::{Bone, Joint, Skeleton};
use mocap_core::solve::{Calibration, CalibrationMethod, SensorCalibration, SensorKey};
use std::fmt::Write as _;
use std::io::BufRead;

/// Longest header accepted, bytes (a header is a few kilobytes).
const MAX_HEADER: usize = 1 << 20;

/// Largest bone offset or tip component accepted, metres: a body is not kilometres tall,
/// and keeping lengths sane keeps forward kinematics finite in f32.
pub const MAX_BONE_METRES: f32 = 100.0;

/// What journals and raw takes both describe: the skeleton, the frame rate and channel
/// order of the BVH to make, and when frame 0 is.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeLayout {
    /// The skeleton the take is recorded on (the canonical humanoid scaled to the actor).
    pub skeleton: Skeleton,
    /// Output frame rate, frames per second.
    pub fps: f64,
    /// Rotation channel order of every joint.
    pub order: EulerOrder,
    /// Time of frame 0 on the sensor clock, seconds.
    pub take_start: f64,
}

/// Builds a header.
pub(crate) struct HeaderWriter {
    text: String,
}

impl HeaderWriter {
    pub fn new(magic: &str, version: u32) -> Self {
        HeaderWriter {
            text: format!("{magic} {version}\n"),
        }
    }

    pub fn line(&mut self, key: &str, value: impl std::fmt::Display) {
        let _ = writeln!(self.text, "{key} {value}");
    }

    pub fn layout(&mut self, layout: &TakeLayout) {
        self.line("fps", layout.fps);
        self.line("order", layout.order.name());
        self.line("take_start", layout.take_start);
        for b in layout.skeleton.bones() {
            let (o, t) = (b.offset, b.tip);
            self.line(
                "joint",
                format_args!(
                    "{} {} {} {} {} {} {}",
                    b.joint.name(),
                    o.x,
                    o.y,
                    o.z,
                    t.x,
                    t.y,
                    t.z
                ),
            );
        }
    }

    pub fn calibration(&mut self, calibration: &Calibration) {
        self.line("calibration", method_name(calibration.method));
        for s in &calibration.sensors {
            let (w, m) = (s.world_from_sensor_world, s.sensor_to_bone);
            self.line(
                "sensor",
                format_args!(
                    "{} {} {} {} {} {} {} {} {} {} {}",
                    s.key.link,
                    s.key.id.0,
                    s.joint.name(),
                    w.x,
                    w.y,
                    w.z,
                    w.w,
                    m.x,
                    m.y,
                    m.z,
                    m.w
                ),
            );
        }
    }

    /// The host filter that fused raw sensors live (`host_filter NAME`), and each
    /// sensor fused by another one (`host_filter_for LINK ID NAME`).
    pub fn host_filters(&mut self, default: FilterKind, overrides: &[(SensorKey, FilterKind)]) {
        self.line("host_filter", default.name());
        for (key, kind) in overrides {
            self.line(
                "host_filter_for",
                format_args!("{} {} {}", key.link, key.id.0, kind.name()),
            );
        }
    }

    pub fn finish(mut self) -> Vec<u8> {
        self.text.push_str("end\n");
        self.text.into_bytes()
    }
}

fn method_name(m: CalibrationMethod) -> &'static str {
    match m {
        CalibrationMethod::TwoPose => "two_pose",
        CalibrationMethod::TPoseOnly => "t_pose_only",
    }
}

/// One header line, split at whitespace, with its 1-based line number.
#[derive(Clone, Debug)]
pub(crate) struct Line {
    pub number: usize,
    pub words: Vec<String>,
}

impl Line {
    pub fn key(&self) -> &str {
        &self.words[0]
    }

    pub fn error(&self, message: impl Into<String>) -> FormatError {
        FormatError::Header {
            line: self.number,
            message: message.into(),
        }
    }

    fn args(&self, count: usize) -> Result<&[String], FormatError> {
        if self.words.len() != count + 1 {
            return Err(self.error(format!(
                "`{}` takes {count} values, found {}",
                self.key(),
                self.words.len() - 1
            )));
        }
        Ok(&self.words[1..])
    }

    pub fn number<T: std::str::FromStr>(&self, word: &str, what: &str) -> Result<T, FormatError> {
        word.parse()
            .map_err(|_| self.error(format!("{what}: `{word}` is not a valid number")))
    }
}

/// Reads the header: checks the magic line, returns the version and the `key value` lines
/// (without the final `end`). Leaves `r` positioned at the first record.
pub(crate) fn read(
    r: &mut impl BufRead,
    magic: &str,
    what: &'static str,
) -> Result<(u32, Vec<Line>), FormatError> {
    let mut lines = Vec::new();
    let mut total = 0usize;
    let mut buf = Vec::new();
    let mut version = None;
    for number in 1.. {
        buf.clear();
        let n = std::io::Read::take(&mut *r, 4096).read_until(b'\n', &mut buf)?;
        total += n;
        if n == 0 || total > MAX_HEADER || buf.last() != Some(&b'\n') {
            return Err(if version.is_none() {
                FormatError::NotThisKind { what }
            } else {
                FormatError::Header {
                    line: number,
                    message: "the header ends before its `end` line".into(),
                }
            });
        }
        let Ok(text) = std::str::from_utf8(&buf[..n - 1]) else {
            return Err(match version {
                None => FormatError::NotThisKind { what },
                Some(_) => FormatError::Header {
                    line: number,
                    message: "not text".into(),
                },
            });
        };
        let words: Vec<String> = text.split_whitespace().map(str::to_owned).collect();
        if version.is_none() {
            match words.as_slice() {
                [m, v] if m == magic => {
                    let v: u32 = v.parse().map_err(|_| FormatError::Header {
                        line: 1,
                        message: format!("bad version `{v}`"),
                    })?;
                    if v != 1 {
                        return Err(FormatError::Version {
                            what,
                            found: v,
                            supported: 1,
                        });
                    }
                    version = Some(v);
                    continue;
                }
                _ => return Err(FormatError::NotThisKind { what }),
            }
        }
        match words.first().map(String::as_str) {
            None => continue,
            Some("end") => break,
            Some(_) => lines.push(Line { number, words }),
        }
    }
    Ok((version.unwrap_or(1), lines))
}

/// The value of a required single-valued key.
pub(crate) fn single<'a>(lines: &'a [Line], key: &str) -> Result<&'a Line, FormatError> {
    let mut found = lines.iter().filter(|l| l.key() == key);
    let first = found.next().ok_or_else(|| FormatError::MissingKey {
        key: key.to_owned(),
    })?;
    if let Some(second) = found.next() {
        return Err(second.error(format!("`{key}` is given twice")));
    }
    first.args(1)?;
    Ok(first)
}

/// Parses the shared layout lines.
pub(crate) fn parse_layout(lines: &[Line]) -> Result<TakeLayout, FormatError> {
    let fps_line = single(lines, "fps")?;
    let fps: f64 = fps_line.number(&fps_line.words[1], "fps")?;
    if !(fps.is_finite() && (crate::MIN_FPS..=crate::MAX_FPS).contains(&fps)) {
        return Err(fps_line.error(format!(
            "fps must be in [{}, {}], got {fps}",
            crate::MIN_FPS,
            crate::MAX_FPS
        )));
    }
    let order_line = single(lines, "order")?;
    let order: EulerOrder = order_line.words[1]
        .parse()
        .map_err(|e| order_line.error(format!("{e}")))?;
    let start_line = single(lines, "take_start")?;
    let take_start: f64 = start_line.number(&start_line.words[1], "take_start")?;
    if !take_start.is_finite() {
        return Err(start_line.error("take_start must be finite"));
    }
    let mut bones = Vec::new();
    let mut first_joint_line = None;
    for l in lines.iter().filter(|l| l.key() == "joint") {
        first_joint_line.get_or_insert(l.number);
        let a = l.args(7)?;
        let joint: Joint = a[0].parse().map_err(|e| l.error(format!("{e}")))?;
        let mut v = [0f32; 6];
        for (slot, word) in v.iter_mut().zip(&a[1..]) {
            *slot = l.number(word, "joint offset")?;
            if !slot.is_finite() || slot.abs() > MAX_BONE_METRES {
                return Err(l.error(format!(
                    "joint offset: `{word}` is not a length within ±{MAX_BONE_METRES} m"
                )));
            }
        }
        bones.push(Bone {
            joint,
            offset: Vec3::new(v[0], v[1], v[2]),
            tip: Vec3::new(v[3], v[4], v[5]),
        });
    }
    let skeleton = Skeleton::new(bones).map_err(|e| FormatError::Header {
        line: first_joint_line.unwrap_or(1),
        message: format!("skeleton: {e}"),
    })?;
    Ok(TakeLayout {
        skeleton,
        fps,
        order,
        take_start,
    })
}

/// Parses the calibration lines, if there are any.
pub(crate) fn parse_calibration(lines: &[Line]) -> Result<Option<Calibration>, FormatError> {
    let Some(method_line) = lines.iter().find(|l| l.key() == "calibration") else {
        return Ok(None);
    };
    let method = match single(lines, "calibration")?.words[1].as_str() {
        "two_pose" => CalibrationMethod::TwoPose,
        "t_pose_only" => CalibrationMethod::TPoseOnly,
        other => return Err(method_line.error(format!("unknown calibration method `{other}`"))),
    };
    let mut sensors = Vec::new();
    for l in lines.iter().filter(|l| l.key() == "sensor") {
        let a = l.args(11)?;
        let link: u16 = l.number(&a[0], "link")?;
        let id: u8 = l.number(&a[1], "sensor id")?;
        let joint: Joint = a[2].parse().map_err(|e| l.error(format!("{e}")))?;
        let mut v = [0f32; 8];
        for (slot, word) in v.iter_mut().zip(&a[3..]) {
            *slot = l.number(word, "quaternion")?;
        }
        let w = Quat::from_xyzw(v[0], v[1], v[2], v[3]);
        let m = Quat::from_xyzw(v[4], v[5], v[6], v[7]);
        if !(crate::record::usable_rotation(w) && crate::record::usable_rotation(m)) {
            return Err(l.error("calibration quaternions must be finite unit quaternions"));
        }
        sensors.push(SensorCalibration {
            key: SensorKey {
                link,
                id: SensorId(id),
            },
            joint,
            world_from_sensor_world: w,
            sensor_to_bone: m,
        });
    }
    Ok(Some(Calibration { method, sensors }))
}

/// The host filters of a raw take ([`HeaderWriter::host_filters`]); a take written
/// before they were recorded was fused by the default filter (VQF) throughout.
pub(crate) fn parse_host_filters(
    lines: &[Line],
) -> Result<(FilterKind, Vec<(SensorKey, FilterKind)>), FormatError> {
    let kind = |l: &Line, word: &str| {
        FilterKind::from_name(word).ok_or_else(|| l.error(format!("unknown host filter `{word}`")))
    };
    let default = match lines.iter().any(|l| l.key() == "host_filter") {
        false => FilterKind::default(),
        true => {
            let l = single(lines, "host_filter")?;
            kind(l, &l.words[1])?
        }
    };
    let mut overrides = Vec::new();
    for l in lines.iter().filter(|l| l.key() == "host_filter_for") {
        let a = l.args(3)?;
        let link: u16 = l.number(&a[0], "link")?;
        let id: u8 = l.number(&a[1], "sensor id")?;
        overrides.push((
            SensorKey {
                link,
                id: SensorId(id),
            },
            kind(l, &a[2])?,
        ));
    }
    Ok((default, overrides))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> TakeLayout {
        TakeLayout {
            skeleton: Skeleton::humanoid(1.63).unwrap(),
            fps: 240.0,
            order: EulerOrder::YXZ,
            take_start: 9.000000000000002,
        }
    }

    #[test]
    fn layout_and_calibration_survive_exactly() {
        let cal = Calibration {
            method: CalibrationMethod::TPoseOnly,
            sensors: vec![SensorCalibration {
                key: SensorKey {
                    link: 3,
                    id: SensorId(b's'),
                },
                joint: Joint::RightLowerLeg,
                world_from_sensor_world: Quat::from_rotation_y(0.123_456_78),
                sensor_to_bone: Quat::from_euler(mocap_core::glam::EulerRot::XYZ, 0.1, 0.2, 0.3),
            }],
        };
        let mut w = HeaderWriter::new("MOCAP-TEST", 1);
        w.layout(&layout());
        w.calibration(&cal);
        w.line("future_key", "is ignored");
        let mut bytes = w.finish();
        bytes.extend_from_slice(b"\x01\x02binary");
        let mut r = &bytes[..];
        let (v, lines) = read(&mut r, "MOCAP-TEST", "test file").unwrap();
        assert_eq!(v, 1);
        assert_eq!(r, b"\x01\x02binary");
        assert_eq!(parse_layout(&lines).unwrap(), layout());
        assert_eq!(parse_calibration(&lines).unwrap(), Some(cal));
    }

    /// The host filters read back as written; a header without them is the VQF's
    /// throughout; an unknown filter or a short line is an error naming its line.
    #[test]
    fn host_filters_survive_and_bad_ones_are_named() {
        let key = SensorKey {
            link: 2,
            id: SensorId(b'm'),
        };
        let lines = |text: &str| {
            let mut r = text.as_bytes();
            read(&mut r, "MOCAP-TEST", "test file").unwrap().1
        };
        let mut w = HeaderWriter::new("MOCAP-TEST", 1);
        w.host_filters(FilterKind::Madgwick, &[(key, FilterKind::Vqf)]);
        let bytes = w.finish();
        let mut r = &bytes[..];
        let (_, l) = read(&mut r, "MOCAP-TEST", "test file").unwrap();
        assert_eq!(
            parse_host_filters(&l).unwrap(),
            (FilterKind::Madgwick, vec![(key, FilterKind::Vqf)])
        );
        assert_eq!(
            parse_host_filters(&lines("MOCAP-TEST 1\nend\n")).unwrap(),
            (FilterKind::Vqf, Vec::new())
        );
        let e = parse_host_filters(&lines("MOCAP-TEST 1\nhost_filter dmp\nend\n")).unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("dmp"),
            "{e}"
        );
        let e =
            parse_host_filters(&lines("MOCAP-TEST 1\nhost_filter_for 2 109\nend\n")).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = parse_host_filters(&lines(
            "MOCAP-TEST 1\nhost_filter vqf\nhost_filter kalman\nend\n",
        ))
        .unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
    }

    #[test]
    fn bad_headers_say_what_and_where() {
        let err = |text: &str| {
            let mut r = text.as_bytes();
            read(&mut r, "MOCAP-TEST", "test file").and_then(|(_, l)| parse_layout(&l))
        };
        assert!(matches!(
            err("HIERARCHY\n"),
            Err(FormatError::NotThisKind { .. })
        ));
        assert!(matches!(
            err("MOCAP-TEST 7\nend\n"),
            Err(FormatError::Version { found: 7, .. })
        ));
        let e =
            err("MOCAP-TEST 1\nfps 100\norder ZXY\ntake_start 0\njoint Hips 0 1 x 0 0 0\nend\n")
                .unwrap_err();
        assert_eq!(
            e.to_string(),
            "header line 5: joint offset: `x` is not a valid number"
        );
        let e = err("MOCAP-TEST 1\nfps 100\nfps 120\nend\n").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        let e = err("MOCAP-TEST 1\nfps 100\norder ZXY\nend\n").unwrap_err();
        assert!(e.to_string().contains("take_start"), "{e}");
        let e = err("MOCAP-TEST 1\nfps 100\n").unwrap_err();
        assert!(e.to_string().contains("before its `end`"), "{e}");
        let e = err("MOCAP-TEST 1\nfps 1000\norder ZXY\ntake_start 0\nend\n").unwrap_err();
        assert!(e.to_string().contains("fps must be"), "{e}");
        // 1/fps must stay a sane frame time: 1e-320 fps used to pass.
        let e = err("MOCAP-TEST 1\nfps 1e-320\norder ZXY\ntake_start 0\nend\n").unwrap_err();
        assert!(e.to_string().contains("fps must be"), "{e}");
        let e =
            err("MOCAP-TEST 1\nfps 100\norder ZXY\ntake_start 0\njoint Hips 0 1e38 0 0 0 0\nend\n")
                .unwrap_err();
        assert_eq!(
            e.to_string(),
            "header line 5: joint offset: `1e38` is not a length within ±100 m"
        );
        // A huge but finite calibration quaternion: its f32 norm overflowed and passed.
        let cal = |q: &str| {
            let text =
                format!("MOCAP-TEST 1\ncalibration two_pose\nsensor 0 109 Hips {q} 0 0 0 1\nend\n");
            let mut r = text.as_bytes();
            read(&mut r, "MOCAP-TEST", "test file").and_then(|(_, l)| parse_calibration(&l))
        };
        assert!(cal("0 0 0 1").is_ok());
        let e = cal("1e20 0 0 1e20").unwrap_err();
        assert!(e.to_string().contains("unit quaternions"), "{e}");
    }
}
