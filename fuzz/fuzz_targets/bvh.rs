//! The BVH reader, writer and retargeting: any bytes either fail to read with an error,
//! or read into a clip whose written form is at most linear in the input, reads back
//! with the same joints and frames, and retargets (poses or an error) without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_core::bvh::{self, Bvh, NamePreset, WriteOptions};
use mocap_core::skeleton::Skeleton;

fuzz_target!(|data: &[u8]| {
    let Ok(clip) = Bvh::parse(data) else {
        return;
    };
    let text = clip.to_bvh_string(&WriteOptions::default());
    // Same bound as crates/mocap_core/tests/fuzz_regressions.rs.
    assert!(
        text.len() <= 2048 * data.len() + 4096,
        "{} bytes out",
        text.len()
    );
    let back = match Bvh::parse(&text) {
        Ok(b) => b,
        Err(e) => panic!("the writer's output does not read back: {e}"),
    };
    assert_eq!(back.joints().len(), clip.joints().len());
    assert_eq!(back.frame_count(), clip.frame_count());
    let body = Skeleton::humanoid(1.7).expect("the canonical body");
    let preset = NamePreset::detect(&clip).unwrap_or(NamePreset::Vrm);
    let _ = bvh::retarget(&clip, preset.map(&clip), &body);
});
