//! Sensor → bone maps in TOML files (the presets ship in `assets/mocap/`), Bevy-free so
//! the CLI, the plugin and the fuzzers share one parser (`bevy_mocap::sensor_map`
//! re-exports it).
//!
//! ```toml
//! # one [[sensor]] per sensor
//! [[sensor]]
//! link = 0          # index of the link (source order)
//! id = "m"          # the sensor's letter on that link (or a number 0–255)
//! bone = "Head"     # canonical joint name (VRM style names work too)
//! name = "head"     # optional, for people
//!
//! # a SlimeVR tracker's IMU instead of link + id:
//! [[sensor]]
//! slimevr = "aa:bb:cc:dd:ee:ff/0"   # tracker MAC (as `mocap monitor --slimevr` shows it) / IMU id (default 0)
//! bone = "LeftUpperArm"
//! ```
//!
//! **SlimeVR entries** name a sensor by what identifies it, not by a link index: the
//! plugin gives each SlimeVR tracker a link index of its own when it is first named or
//! discovered, so a map with `slimevr` entries is resolved against a running source
//! ([`parse_sensor_map_entries`], then [`resolve_sensor_map`] with the source's key of
//! each named sensor; `bevy_mocap::MocapLinks::resolve_sensor_map` does both).
//! [`parse_sensor_map`] refuses such a map with a message that says so.
//!
//! ## Limits
//! A map file is at most [`MAX_MAP_BYTES`] and holds at most [`MAX_SENSORS`] entries
//! (a body has fewer bones than that, and checking for duplicates is quadratic in the
//! count); names are at most [`MAX_NAME_CHARS`] characters.

use mocap_core::sample::SensorId;
use mocap_core::skeleton::Joint;
use mocap_core::solve::{BodyMap, SensorBinding, SensorKey};
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::Path;

/// Largest sensor-map file read, bytes.
pub const MAX_MAP_BYTES: u64 = 1 << 20;

/// Most `[[sensor]]` entries in one map.
pub const MAX_SENSORS: usize = 256;

/// Longest sensor name, characters.
pub const MAX_NAME_CHARS: usize = 256;

#[derive(Serialize, Deserialize)]
struct MapFile {
    sensor: Vec<Entry>,
}

#[derive(Serialize, Deserialize)]
struct Entry {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    link: Option<u16>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    id: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    slimevr: Option<String>,
    bone: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
}

/// Why a map file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum SensorMapError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// Not valid TOML of the expected shape.
    #[error("{path}: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A sensor entry is wrong.
    #[error("{path}: sensor #{index}: {message}")]
    Entry {
        /// The file.
        path: String,
        /// 1-based index of the `[[sensor]]` entry.
        index: usize,
        /// What is wrong.
        message: String,
    },
}

/// A SlimeVR sensor as a map names it: tracker MAC and IMU id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SlimeSensorName {
    /// The tracker's MAC address.
    pub mac: [u8; 6],
    /// The IMU id on the tracker.
    pub imu: u8,
}

impl std::fmt::Display for SlimeSensorName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self.mac;
        write!(
            f,
            "{:02x}:{:02x}:{:02x}:{:02x}:{:02x}:{:02x}/{}",
            m[0], m[1], m[2], m[3], m[4], m[5], self.imu
        )
    }
}

impl std::str::FromStr for SlimeSensorName {
    type Err = String;

    /// `aa:bb:cc:dd:ee:ff[/imu]`, the form of `mocap_ingest::slimevr::SlimeSensorId`'s
    /// `Display` and parser (this crate does not depend on the ingest crate).
    fn from_str(s: &str) -> Result<Self, String> {
        let (mac_text, imu) = match s.split_once('/') {
            Some((m, i)) => (
                m,
                i.parse::<u8>()
                    .map_err(|_| format!("`{i}` is not an IMU id (0–255)"))?,
            ),
            None => (s, 0),
        };
        let bad = || format!("`{mac_text}` is not a MAC address (aa:bb:cc:dd:ee:ff)");
        let mut mac = [0u8; 6];
        let mut parts = mac_text.split(':');
        for b in &mut mac {
            let part = parts.next().filter(|p| !p.is_empty() && p.len() <= 2);
            *b = part
                .and_then(|p| u8::from_str_radix(p, 16).ok())
                .ok_or_else(bad)?;
        }
        if parts.next().is_some() {
            return Err(bad());
        }
        Ok(SlimeSensorName { mac, imu })
    }
}

/// Which sensor a map entry names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapSensor {
    /// A sensor on a numbered link (serial, simulated, injected).
    Key(SensorKey),
    /// A SlimeVR tracker's IMU, resolved to a key by the running source.
    SlimeVr(SlimeSensorName),
}

/// One `[[sensor]]` of a map file, before SlimeVR sensors are resolved to keys.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapEntry {
    /// The sensor.
    pub sensor: MapSensor,
    /// Its bone.
    pub joint: Joint,
    /// Its name for people.
    pub name: String,
}

/// Parses a sensor map from TOML text (`path` only names it in errors). A map that names
/// SlimeVR sensors is refused (their keys depend on the running source): use
/// [`parse_sensor_map_entries`] and [`resolve_sensor_map`].
pub fn parse_sensor_map(text: &str, path: &str) -> Result<BodyMap, SensorMapError> {
    let entries = parse_sensor_map_entries(text, path)?;
    if let Some(i) = entries
        .iter()
        .position(|e| matches!(e.sensor, MapSensor::SlimeVr(_)))
    {
        return Err(SensorMapError::Entry {
            path: path.to_owned(),
            index: i + 1,
            message: "names a SlimeVR sensor, whose link index the running source assigns: \
                      load this map through the plugin (MocapLinks::resolve_sensor_map)"
                .into(),
        });
    }
    resolve_sensor_map(entries, path, |_| None)
}

/// Parses a map file's entries; SlimeVR sensors stay names ([`MapSensor::SlimeVr`]).
/// Each entry has either `link` and `id`, or `slimevr`.
pub fn parse_sensor_map_entries(text: &str, path: &str) -> Result<Vec<MapEntry>, SensorMapError> {
    let file: MapFile = toml::from_str(text).map_err(|e| SensorMapError::Syntax {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    if file.sensor.len() > MAX_SENSORS {
        return Err(SensorMapError::Entry {
            path: path.to_owned(),
            index: MAX_SENSORS + 1,
            message: format!("more than {MAX_SENSORS} sensors"),
        });
    }
    let mut entries = Vec::new();
    for (i, e) in file.sensor.into_iter().enumerate() {
        let err = |message: String| SensorMapError::Entry {
            path: path.to_owned(),
            index: i + 1,
            message,
        };
        let sensor = match (e.link, e.id, e.slimevr) {
            (None, None, Some(slime)) => MapSensor::SlimeVr(
                slime
                    .parse::<SlimeSensorName>()
                    .map_err(|m| err(format!("slimevr = \"{slime}\": {m}")))?,
            ),
            (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => {
                return Err(err(
                    "has both `slimevr` and `link`/`id`: a sensor is one or the other".into(),
                ));
            }
            (Some(link), Some(id_text), None) => {
                let id = match (id_text.len(), id_text.parse::<u8>()) {
                    (_, Ok(n)) => SensorId(n),
                    (1, _) => SensorId::from_char(id_text.chars().next().unwrap_or('?'))
                        .ok_or_else(|| {
                            err(format!("id `{id_text}` is not a letter or a number 0–255"))
                        })?,
                    _ => {
                        return Err(err(format!(
                            "id `{id_text}` is not a letter or a number 0–255"
                        )));
                    }
                };
                MapSensor::Key(SensorKey { link, id })
            }
            (None, _, None) => {
                return Err(err(
                    "missing `link` (or `slimevr = \"MAC/IMU\"` for a SlimeVR sensor)".into(),
                ));
            }
            (Some(_), None, None) => return Err(err("missing `id`".into())),
        };
        let joint =
            Joint::from_name(&e.bone).ok_or_else(|| err(format!("unknown bone `{}`", e.bone)))?;
        let name = match (e.name, sensor) {
            (Some(n), _) => n,
            (None, MapSensor::SlimeVr(s)) => format!("{} ({s})", joint.name()),
            (None, MapSensor::Key(_)) => joint.name().to_owned(),
        };
        if name.chars().count() > MAX_NAME_CHARS {
            return Err(err(format!("name longer than {MAX_NAME_CHARS} characters")));
        }
        entries.push(MapEntry {
            sensor,
            joint,
            name,
        });
    }
    Ok(entries)
}

/// Makes a body map of parsed entries, each SlimeVR sensor given the key `slime_key`
/// returns for it (`None`: the source cannot take it, an error naming the entry), and
/// checks it (no bone twice, no sensor twice).
pub fn resolve_sensor_map(
    entries: Vec<MapEntry>,
    path: &str,
    mut slime_key: impl FnMut(SlimeSensorName) -> Option<SensorKey>,
) -> Result<BodyMap, SensorMapError> {
    let mut bindings = Vec::with_capacity(entries.len());
    for (i, e) in entries.into_iter().enumerate() {
        let key = match e.sensor {
            MapSensor::Key(k) => k,
            MapSensor::SlimeVr(s) => slime_key(s).ok_or_else(|| SensorMapError::Entry {
                path: path.to_owned(),
                index: i + 1,
                message: format!("no SlimeVR source can take {s} (is one configured?)"),
            })?,
        };
        bindings.push(SensorBinding {
            key,
            joint: e.joint,
            name: e.name,
        });
    }
    let map = BodyMap { bindings };
    map.validate().map_err(|e| SensorMapError::Entry {
        path: path.to_owned(),
        index: 0,
        message: e.to_string(),
    })?;
    Ok(map)
}

/// Loads a sensor map file's entries (at most [`MAX_MAP_BYTES`]), SlimeVR sensors
/// unresolved (see [`parse_sensor_map_entries`]).
pub fn load_sensor_map_entries(path: &Path) -> Result<Vec<MapEntry>, SensorMapError> {
    let name = path.display().to_string();
    let text = read_limited(path, MAX_MAP_BYTES).map_err(|source| SensorMapError::Io {
        path: name.clone(),
        source,
    })?;
    parse_sensor_map_entries(&text, &name)
}

/// Loads a sensor map file (at most [`MAX_MAP_BYTES`]).
pub fn load_sensor_map(path: &Path) -> Result<BodyMap, SensorMapError> {
    let name = path.display().to_string();
    let text = read_limited(path, MAX_MAP_BYTES).map_err(|source| SensorMapError::Io {
        path: name.clone(),
        source,
    })?;
    parse_sensor_map(&text, &name)
}

/// A text file of at most `limit` bytes.
pub(crate) fn read_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {limit} bytes"),
        ));
    }
    Ok(text)
}

/// The TOML text of a map (what the shipped preset files contain).
pub fn sensor_map_to_toml(map: &BodyMap) -> String {
    let file = MapFile {
        sensor: map
            .bindings
            .iter()
            .map(|b| Entry {
                link: Some(b.key.link),
                id: Some(b.key.id.to_string().trim_start_matches('#').to_owned()),
                slimevr: None,
                bone: b.joint.name().to_owned(),
                name: Some(b.name.clone()),
            })
            .collect(),
    };
    toml::to_string(&file).unwrap_or_default()
}

/// The TOML text of map entries, SlimeVR sensors as `slimevr = "MAC/IMU"` (what the
/// demo's sensor panel saves).
pub fn sensor_map_entries_to_toml(entries: &[MapEntry]) -> String {
    let file = MapFile {
        sensor: entries
            .iter()
            .map(|e| {
                let (link, id, slimevr) = match e.sensor {
                    MapSensor::Key(k) => (
                        Some(k.link),
                        Some(k.id.to_string().trim_start_matches('#').to_owned()),
                        None,
                    ),
                    MapSensor::SlimeVr(s) => (None, None, Some(s.to_string())),
                };
                Entry {
                    link,
                    id,
                    slimevr,
                    bone: e.joint.name().to_owned(),
                    name: Some(e.name.clone()),
                }
            })
            .collect(),
    };
    toml::to_string(&file).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::skeleton::SensorPreset;

    #[test]
    fn shipped_preset_files_match_the_presets() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/mocap");
        for preset in SensorPreset::ALL {
            let path = format!("{dir}/{}.toml", preset.name());
            let map = load_sensor_map(Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(map, BodyMap::from_preset(preset), "{path}");
        }
    }

    #[test]
    fn bad_entries_are_named() {
        let many = "[[sensor]]\nlink = 0\nid = \"m\"\nbone = \"Head\"\n".repeat(MAX_SENSORS + 1);
        let cases = [
            (
                "[[sensor]]\nlink = 0\nid = \"m\"\nbone = \"Tail\"\n",
                "sensor #1: unknown bone `Tail`",
            ),
            (
                "[[sensor]]\nlink = 0\nid = \"mm\"\nbone = \"Head\"\n",
                "is not a letter",
            ),
            (
                "[[sensor]]\nlink = 0\nid = \"m\"\nbone = \"Head\"\n[[sensor]]\nlink = 1\nid = \"m\"\nbone = \"Head\"\n",
                "two sensors are bound to Head",
            ),
            ("[[sensor]]\nlink = -1\n", "x.toml"),
            (many.as_str(), "more than 256 sensors"),
        ];
        for (text, want) in cases {
            let err = parse_sensor_map(text, "x.toml").unwrap_err().to_string();
            assert!(err.contains(want), "{err}");
        }
        let ok = parse_sensor_map(
            "[[sensor]]\nlink = 2\nid = \"7\"\nbone = \"leftLowerArm\"\n",
            "x",
        )
        .unwrap();
        assert_eq!(
            ok.bindings[0].key,
            SensorKey {
                link: 2,
                id: SensorId(7)
            }
        );
        assert_eq!(ok.bindings[0].joint, Joint::LeftLowerArm);
    }

    #[test]
    fn slimevr_entries_parse_resolve_and_round_trip() {
        let text = "[[sensor]]\nslimevr = \"02:6D:6f:63:00:0a/1\"\nbone = \"Head\"\n\
                    [[sensor]]\nslimevr = \"02:6d:6f:63:00:0b\"\nbone = \"Chest\"\n\
                    [[sensor]]\nlink = 3\nid = \"m\"\nbone = \"Hips\"\n";
        let entries = parse_sensor_map_entries(text, "x").unwrap();
        let head = SlimeSensorName {
            mac: [2, 0x6d, 0x6f, 0x63, 0, 0x0a],
            imu: 1,
        };
        assert_eq!(entries[0].sensor, MapSensor::SlimeVr(head));
        assert_eq!(entries[0].name, "Head (02:6d:6f:63:00:0a/1)");
        let chest = MapSensor::SlimeVr(SlimeSensorName {
            mac: [2, 0x6d, 0x6f, 0x63, 0, 0x0b],
            imu: 0,
        });
        assert_eq!(entries[1].sensor, chest);
        let again = parse_sensor_map_entries(&sensor_map_entries_to_toml(&entries), "y").unwrap();
        assert_eq!(again, entries);
        let map = resolve_sensor_map(entries, "x", |s| {
            Some(SensorKey {
                link: 10 + u16::from(s.mac[5]),
                id: SensorId(s.imu),
            })
        })
        .unwrap();
        assert_eq!(
            map.bindings[0].key,
            SensorKey {
                link: 20,
                id: SensorId(1)
            }
        );
        let err = parse_sensor_map(text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("sensor #1: names a SlimeVR sensor"), "{err}");
        for (bad, want) in [
            ("slimevr = \"02:6d:6f:63:00\"", "is not a MAC address"),
            ("slimevr = \"02:6d:6f:63:00:0a/300\"", "is not an IMU id"),
            ("slimevr = \"02:6d:6f:63:00:0a\"\nlink = 1", "has both"),
            ("id = \"m\"", "missing `link`"),
            ("link = 1", "missing `id`"),
        ] {
            let text = format!("[[sensor]]\n{bad}\nbone = \"Head\"\n");
            let err = parse_sensor_map_entries(&text, "x.toml")
                .unwrap_err()
                .to_string();
            assert!(err.contains(want), "{bad}: {err}");
        }
    }
}
