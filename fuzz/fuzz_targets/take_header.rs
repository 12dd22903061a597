//! The text header journals and raw takes start with: any bytes, read as either kind,
//! fail with an error or give a layout within its documented bounds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_record::header::{MAX_BONE_METRES, TakeLayout};
use mocap_record::{JournalReader, RawReader};

fn check(layout: &TakeLayout) {
    assert!((mocap_record::MIN_FPS..=mocap_record::MAX_FPS).contains(&layout.fps));
    assert!(layout.take_start.is_finite());
    for b in layout.skeleton.bones() {
        assert!(b.offset.abs().max_element() <= MAX_BONE_METRES);
        assert!(b.tip.abs().max_element() <= MAX_BONE_METRES);
    }
}

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = JournalReader::from_reader(std::io::Cursor::new(data.to_vec())) {
        check(r.layout());
    }
    if let Ok(r) = RawReader::from_reader(std::io::Cursor::new(data.to_vec())) {
        check(r.layout());
        for s in r.calibration().map_or(&[][..], |c| &c.sensors[..]) {
            let (w, m) = (s.world_from_sensor_world, s.sensor_to_bone);
            assert!(w.is_finite() && m.is_finite());
            assert!(w.normalize().is_normalized() && m.normalize().is_normalized());
        }
    }
});
