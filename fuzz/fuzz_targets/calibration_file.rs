//! The calibration-file parser: any text fails with an error or gives a calibration of
//! at most MAX_SENSORS sensors whose rotations are finite unit quaternions.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_record::calibration_file::parse_calibration;
use mocap_record::sensor_map::MAX_SENSORS;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(cal) = parse_calibration(text, "fuzz.toml") {
        assert!(cal.sensors.len() <= MAX_SENSORS);
        for s in &cal.sensors {
            for q in [s.world_from_sensor_world, s.sensor_to_bone] {
                assert!(q.is_finite() && (q.length() - 1.0).abs() < 2e-3, "{q}");
            }
        }
    }
});
