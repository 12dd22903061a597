//! Every input a fuzzer (`fuzz/`, see docs/FUZZING.md) or the issue #14 review found to
//! crash, abort or blow up, replayed through the same checks as the fuzz targets:
//!
//! - `fuzz_regressions/bvh/`: read; if it reads, the writer's output is at most linear in
//!   the input, reads back with the same joints and frames, and retargeting returns
//!   (poses or an error, never a panic);
//! - `fuzz_regressions/text/`, `fuzz_regressions/binary/`: the streaming decoders, fed
//!   in two chunks (the first byte says where to cut, as in the fuzz targets), never
//!   panic and only ever yield finite, unit-norm orientations.

use std::path::{Path, PathBuf};

use mocap_core::bvh::{self, Bvh, NamePreset, WriteOptions};
use mocap_core::protocol::binary::BinaryDecoder;
use mocap_core::protocol::text::TextDecoder;
use mocap_core::sample::{DecodedSample, Payload};
use mocap_core::skeleton::Skeleton;

fn inputs(kind: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "fuzz_regressions",
        kind,
    ]
    .iter()
    .collect();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut out: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, bytes)
        })
        .collect();
    out.sort();
    out
}

/// The BVH fuzz target's checks (fuzz/fuzz_targets/bvh.rs).
fn check_bvh(path: &Path, bytes: &[u8]) {
    let Ok(clip) = Bvh::parse(bytes) else { return };
    let text = clip.to_bvh_string(&WriteOptions::default());
    // At most six values of ~320 characters each per input value or, without channels, per
    // line break (about 1,000 bytes per input byte at worst), plus the hierarchy: the
    // bound the fuzz target asserts.
    let bound = 2048 * bytes.len() + 4096;
    assert!(
        text.len() <= bound,
        "{}: {} bytes out",
        path.display(),
        text.len()
    );
    let back = Bvh::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        back.joints().len(),
        clip.joints().len(),
        "{}",
        path.display()
    );
    assert_eq!(back.frame_count(), clip.frame_count(), "{}", path.display());
    let body = Skeleton::humanoid(1.7).unwrap();
    let preset = NamePreset::detect(&clip).unwrap_or(NamePreset::Vrm);
    let _ = bvh::retarget(&clip, preset.map(&clip), &body);
}

fn check_sample(path: &Path, s: &DecodedSample) {
    if let Payload::Orientation(q) = s.payload {
        assert!(q.is_finite(), "{}: {q}", path.display());
        assert!((q.length() - 1.0).abs() < 0.1, "{}: {q}", path.display());
    }
}

#[test]
fn bvh_regressions_read_or_fail_cleanly() {
    let files = inputs("bvh");
    assert!(!files.is_empty(), "no BVH regression inputs found");
    for (path, bytes) in files {
        check_bvh(&path, &bytes);
    }
}

/// Feeds a decoder input as the fuzz targets do: the first byte says where to cut the
/// rest into two chunks.
fn feed_in_two(bytes: &[u8], mut feed: impl FnMut(&[u8])) {
    let Some((&cut, rest)) = bytes.split_first() else {
        return;
    };
    let cut = usize::from(cut).min(rest.len());
    feed(&rest[..cut]);
    feed(&rest[cut..]);
}

/// `m0;0;0;0` (a zero quaternion written without decimals, whose rounding box of ±0.5
/// per component contains unit quaternions) passed the text decoder's norm check and was
/// normalised by dividing by its zero norm: a NaN orientation (found by the text_decoder
/// fuzzer). `protocol::validate_quaternion` now refuses a norm below one half.
#[test]
fn text_decoder_regressions_yield_only_unit_orientations() {
    let files = inputs("text");
    assert!(!files.is_empty(), "no text regression inputs found");
    for (path, bytes) in files {
        let mut d = TextDecoder::new();
        feed_in_two(&bytes, |chunk| {
            d.feed(chunk, |r| {
                if let Ok(s) = r {
                    check_sample(&path, &s);
                }
            })
        });
    }
}

#[test]
fn binary_decoder_regressions_yield_only_unit_orientations() {
    for (path, bytes) in inputs("binary") {
        let mut d = BinaryDecoder::new();
        feed_in_two(&bytes, |chunk| {
            d.feed(chunk, |r| {
                if let Ok(s) = r {
                    check_sample(&path, &s);
                }
            })
        });
    }
}
