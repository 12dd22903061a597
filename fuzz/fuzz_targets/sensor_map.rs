//! The sensor-map TOML parser: any text fails with an error or gives a valid map within
//! the limits (at most MAX_SENSORS bindings, one per bone and per sensor).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_record::sensor_map::{MAX_NAME_CHARS, MAX_SENSORS, parse_sensor_map};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(map) = parse_sensor_map(text, "fuzz.toml") {
        assert!(map.bindings.len() <= MAX_SENSORS);
        assert!(map.validate().is_ok());
        assert!(
            map.bindings
                .iter()
                .all(|b| b.name.chars().count() <= MAX_NAME_CHARS)
        );
    }
});
