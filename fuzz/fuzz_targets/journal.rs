//! The recording journal reader (`mocap recover`'s input): any bytes either fail with an
//! error or yield frames whose rotations are finite unit quaternions, which make a BVH
//! without NaN; reading stops at the end of the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_core::bvh::{self, EulerOrder, WriteOptions};
use mocap_core::skeleton::{Joint, PoseClip};
use mocap_record::JournalReader;

fuzz_target!(|data: &[u8]| {
    let Ok(mut r) = JournalReader::from_reader(std::io::Cursor::new(data.to_vec())) else {
        return;
    };
    let mut poses = Vec::new();
    while let Ok(Some(p)) = r.next_frame() {
        for j in Joint::ALL {
            let q = p.rotation(j);
            assert!(q.is_finite() && (q.length() - 1.0).abs() < 1e-3, "{j}: {q}");
        }
        poses.push(p);
    }
    assert!(poses.len() <= data.len() / 7);
    if let Ok(clip) = PoseClip::new(1.0 / r.layout().fps, poses) {
        let b = bvh::from_pose_clip(&r.layout().skeleton, &clip, EulerOrder::ZXY);
        let text = b.to_bvh_string(&WriteOptions::default());
        assert!(!text.contains("NaN") && !text.contains("inf"));
    }
});
