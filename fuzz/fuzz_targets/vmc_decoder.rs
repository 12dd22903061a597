//! The VMC (OSC over UDP) receiver's decoder (`mocap_ingest::vmc::VmcDecoder`): any bytes,
//! cut into datagrams by a length byte, never panic, and every frame it yields holds only
//! finite positions and finite unit rotations.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_ingest::vmc::VmcDecoder;
use std::net::SocketAddr;
use std::time::Instant;

fuzz_target!(|data: &[u8]| {
    let mut decoder = VmcDecoder::new();
    let from: SocketAddr = "127.0.0.1:39539".parse().unwrap();
    let now = Instant::now();
    let mut rest = data;
    while let Some((&len, tail)) = rest.split_first() {
        let len = usize::from(len).min(tail.len());
        if let Some(frame) = decoder.datagram(&tail[..len], from, now) {
            for b in std::iter::once(frame.root).chain(frame.bones.iter().flatten().copied()) {
                assert!(b.position.is_finite(), "{:?}", b.position);
                assert!(
                    b.rotation.is_finite() && (b.rotation.length() - 1.0).abs() < 1e-3,
                    "{:?}",
                    b.rotation
                );
            }
        }
        rest = &tail[len..];
    }
});
