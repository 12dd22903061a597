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
//! ```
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
    link: u16,
    id: String,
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

/// Parses a sensor map from TOML text (`path` only names it in errors).
pub fn parse_sensor_map(text: &str, path: &str) -> Result<BodyMap, SensorMapError> {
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
    let mut bindings = Vec::new();
    for (i, e) in file.sensor.into_iter().enumerate() {
        let err = |message: String| SensorMapError::Entry {
            path: path.to_owned(),
            index: i + 1,
            message,
        };
        let id = match (e.id.len(), e.id.parse::<u8>()) {
            (_, Ok(n)) => SensorId(n),
            (1, _) => SensorId::from_char(e.id.chars().next().unwrap_or('?'))
                .ok_or_else(|| err(format!("id `{}` is not a letter or a number 0–255", e.id)))?,
            _ => {
                return Err(err(format!(
                    "id `{}` is not a letter or a number 0–255",
                    e.id
                )));
            }
        };
        let joint =
            Joint::from_name(&e.bone).ok_or_else(|| err(format!("unknown bone `{}`", e.bone)))?;
        let name = e.name.unwrap_or_else(|| joint.name().to_owned());
        if name.chars().count() > MAX_NAME_CHARS {
            return Err(err(format!("name longer than {MAX_NAME_CHARS} characters")));
        }
        bindings.push(SensorBinding {
            key: SensorKey { link: e.link, id },
            joint,
            name,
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
                link: b.key.link,
                id: b.key.id.to_string().trim_start_matches('#').to_owned(),
                bone: b.joint.name().to_owned(),
                name: Some(b.name.clone()),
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
}
