//! The raw-take reader (`mocap resolve`'s input): any bytes either fail with an error or
//! yield records whose orientations are finite near-unit quaternions, whose times lie
//! within the take's bounds, and whose end record claims no more frames than its time
//! spans.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_core::sample::Payload;
use mocap_record::raw::MAX_TAKE_SECONDS;
use mocap_record::{RawEvent, RawReader};

fn usable(q: mocap_core::glam::Quat) -> bool {
    q.is_finite() && (q.normalize().length() - 1.0).abs() < 1e-3
}

fuzz_target!(|data: &[u8]| {
    let Ok(mut r) = RawReader::from_reader(std::io::Cursor::new(data.to_vec())) else {
        return;
    };
    let (start, fps) = (r.layout().take_start, r.layout().fps);
    while let Ok(Some(e)) = r.next_event() {
        match e {
            RawEvent::Sample(s) => {
                assert!((s.time - start).abs() <= MAX_TAKE_SECONDS);
                if let Payload::Orientation(q) = s.sample.payload {
                    assert!(usable(q), "{q}");
                }
                if let Some(q) = s.orientation {
                    assert!(usable(q), "{q}");
                }
            }
            RawEvent::Calibration { calibration, .. } => {
                for c in &calibration.sensors {
                    assert!(usable(c.world_from_sensor_world) && usable(c.sensor_to_bone));
                }
            }
            RawEvent::End { time, frames } => {
                assert!(frames as f64 <= ((time - start) * fps).max(0.0) + 2.0);
            }
        }
    }
});
