//! The binary protocol's streaming decoder: any bytes, cut into two chunks at a point the
//! first byte picks, never panic, and every sample it yields is a finite, unit-norm
//! orientation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_core::protocol::binary::BinaryDecoder;
use mocap_core::sample::Payload;

fuzz_target!(|data: &[u8]| {
    let Some((&cut, rest)) = data.split_first() else {
        return;
    };
    let cut = usize::from(cut).min(rest.len());
    let mut decoder = BinaryDecoder::new();
    for chunk in [&rest[..cut], &rest[cut..]] {
        decoder.feed(chunk, |r| {
            if let Ok(s) = r
                && let Payload::Orientation(q) = s.payload
            {
                assert!(q.is_finite() && (q.length() - 1.0).abs() < 0.1, "{q}");
            }
        });
    }
});
