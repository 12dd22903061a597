//! The SlimeVR tracker server's state machine (`mocap_ingest::slimevr::ServerCore`): any
//! bytes, cut into datagrams from up to four senders (each datagram: a byte for its sender
//! and length, then that many bytes), never panic, never keep more trackers than
//! configured, and every sample delivered is a finite orientation.
#![no_main]

use crossbeam_channel::bounded;
use libfuzzer_sys::fuzz_target;
use mocap_core::sample::Payload;
use mocap_ingest::slimevr::{ServerCore, SlimeConfig, SlimeEvent};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fuzz_target!(|data: &[u8]| {
    let config = SlimeConfig {
        max_trackers: 3,
        ..SlimeConfig::default()
    };
    let (tx, rx) = bounded(64);
    let local: SocketAddr = "127.0.0.1:6969".parse().unwrap();
    let mut core = ServerCore::new(config, local, tx);
    let start = Instant::now();
    let mut replies = Vec::new();
    let mut rest = data;
    let mut k = 0u64;
    while let Some((&head, tail)) = rest.split_first() {
        let len = usize::from(head >> 2).min(tail.len()) * 4;
        let len = len.min(tail.len());
        let from: SocketAddr = format!("10.0.0.{}:{}", head & 3, 6000 + u16::from(head & 3))
            .parse()
            .unwrap();
        k += 1;
        core.handle(from, &tail[..len], start + Duration::from_millis(7 * k), &mut replies);
        replies.clear();
        rest = &tail[len..];
        while let Ok(event) = rx.try_recv() {
            if let SlimeEvent::Sample(s) = event
                && let Payload::Orientation(q) = s.sample.payload
            {
                assert!(q.is_finite(), "{q}");
            }
        }
    }
    let stats = core.stats(start + Duration::from_millis(7 * k));
    assert!(stats.trackers.len() <= 3);
});
