//! Sensor → bone maps in TOML files: the Bevy-free parser lives in
//! [`mocap_record::sensor_map`] (shared with the CLI and the fuzzers); this module keeps
//! its public paths.

pub use mocap_record::sensor_map::*;
