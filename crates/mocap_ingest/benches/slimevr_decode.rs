//! SlimeVR datagrams decoded per second, per core. Goal: ≥ 100 000 packets/s.
//!
//! `wire` decodes datagrams only ([`decode_datagram`]); `server` runs each through the
//! server's whole per-datagram path ([`ServerCore::handle`]: tracker lookup, packet-number
//! window, per-sensor cadence, validation, statistics, event into the channel), what the
//! server thread does besides the socket call. The stream is what trackers send: single
//! rotation datagrams of an unbundled tracker, bundles of one and two IMUs with their
//! accelerations, and now and then battery and signal strength, from four trackers.
//! Throughput is counted in datagrams; after criterion's runs the bench prints the rate
//! measured over a fixed number of rounds too.

use criterion::{Criterion, Throughput};
use mocap_ingest::slimevr::wire::{Mac, TrackerPacket, decode_datagram, encode_bundle};
use mocap_ingest::slimevr::{Reply, ServerCore, SlimeConfig};
use std::hint::black_box;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fn addr(i: u16) -> SocketAddr {
    SocketAddr::from(([192, 168, 1, 10 + i as u8], 40_000 + i))
}

/// (from, datagram) for four trackers over 10 000 ticks.
fn stream() -> Vec<(SocketAddr, Vec<u8>)> {
    let mut out = Vec::new();
    let mut numbers = [1u64; 4];
    for tick in 0..10_000u32 {
        let a = tick as f32 * 0.01;
        let (s, c) = (a.sin() * 0.5, (1.0 - 0.25 * a.sin() * a.sin()).sqrt());
        let q = [s * 0.6, s * 0.8, 0.0, c];
        for tr in 0..4u16 {
            let n = &mut numbers[usize::from(tr)];
            let mut d = Vec::with_capacity(96);
            match tr {
                0 => TrackerPacket::Rotation { sensor: 0, xyzw: q }.encode(*n, &mut d),
                1 => encode_bundle(
                    *n,
                    &[TrackerPacket::Rotation { sensor: 0, xyzw: q }],
                    &mut d,
                ),
                _ => encode_bundle(
                    *n,
                    &[
                        TrackerPacket::Rotation { sensor: 0, xyzw: q },
                        TrackerPacket::Accel {
                            sensor: 0,
                            xyz: [0.1, 0.2, a.sin()],
                        },
                        TrackerPacket::Rotation { sensor: 1, xyzw: q },
                        TrackerPacket::Accel {
                            sensor: 1,
                            xyz: [0.3, 0.1, a.cos()],
                        },
                    ],
                    &mut d,
                ),
            }
            *n += 1;
            out.push((addr(tr), d));
            if tick % 200 == 0 {
                let mut b = Vec::new();
                TrackerPacket::Battery {
                    voltage: 3.9,
                    level: 0.7,
                }
                .encode(*n, &mut b);
                *n += 1;
                out.push((addr(tr), b));
                let mut b = Vec::new();
                TrackerPacket::Signal(-55).encode(*n, &mut b);
                *n += 1;
                out.push((addr(tr), b));
            }
        }
    }
    out
}

/// A server core that knows the four trackers; its channel holds a whole round of events
/// (60 000 samples and 40 000 accelerations).
fn core() -> (
    ServerCore,
    crossbeam_channel::Receiver<mocap_ingest::SlimeEvent>,
) {
    let (tx, rx) = crossbeam_channel::bounded(1 << 18);
    let mut core = ServerCore::new(SlimeConfig::default(), addr(99), tx);
    let now = Instant::now();
    let mut replies: Vec<Reply> = Vec::new();
    for tr in 0..4u16 {
        let mut h = Vec::new();
        TrackerPacket::Handshake {
            board: 1,
            imu: 1,
            mcu: 1,
            firmware: "bench",
            mac: Mac([2, 0, 0, 0, 0, tr as u8 + 1]),
        }
        .encode(0, &mut h);
        core.handle(addr(tr), &h, now, &mut replies);
    }
    (core, rx)
}

/// One pass over the stream as new datagrams: every packet number is moved on by a
/// round's worth (as a tracker's keep growing), so the window sees fresh numbers, not
/// duplicates. The renumbering is measured too.
fn server_round(
    server: &mut ServerCore,
    stream: &mut [(SocketAddr, Vec<u8>)],
    round: u64,
    replies: &mut Vec<Reply>,
) {
    let now = Instant::now();
    for (from, d) in stream.iter_mut() {
        let mut n = [0u8; 8];
        n.copy_from_slice(&d[4..12]);
        let n = u64::from_be_bytes(n) % ROUND_NUMBERS + round * ROUND_NUMBERS;
        d[4..12].copy_from_slice(&n.to_be_bytes());
        server.handle(*from, black_box(d), now, replies);
    }
    replies.clear();
}

/// More packet numbers than one tracker uses in one pass over the stream.
const ROUND_NUMBERS: u64 = 100_000;

fn main() {
    let stream = stream();
    let n = stream.len() as u64;
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(5));
    let mut g = c.benchmark_group("slimevr");
    g.throughput(Throughput::Elements(n));
    g.bench_function("wire", |b| {
        b.iter(|| {
            let mut packets = 0u64;
            for (_, d) in &stream {
                let _ = decode_datagram(black_box(d), |m| {
                    packets += u64::from(m.is_ok());
                });
            }
            black_box(packets)
        })
    });
    let (mut server, rx) = core();
    let mut replies = Vec::new();
    let mut live = stream.clone();
    let mut round = 0u64;
    g.bench_function("server", |b| {
        b.iter(|| {
            round += 1;
            server_round(&mut server, &mut live, round, &mut replies);
            rx.try_iter().count()
        })
    });
    g.finish();
    c.final_summary();

    // The same, as plain rates over fixed rounds (one core: this thread).
    let rounds = 20;
    let t = Instant::now();
    for _ in 0..rounds {
        for (_, d) in &stream {
            let _ = decode_datagram(black_box(d), |m| {
                black_box(m.is_ok());
            });
        }
    }
    let wire = (rounds * n) as f64 / t.elapsed().as_secs_f64();
    let (mut server, rx) = core();
    let mut live = stream.clone();
    let t = Instant::now();
    let mut samples = 0u64;
    for round in 1..=rounds {
        server_round(&mut server, &mut live, round, &mut replies);
        samples += rx
            .try_iter()
            .filter(|e| matches!(e, mocap_ingest::SlimeEvent::Sample(_)))
            .count() as u64;
    }
    let full = (rounds * n) as f64 / t.elapsed().as_secs_f64();
    // Four trackers with 1 + 1 + 2 + 2 IMUs, 10 000 ticks: every sample was delivered.
    assert_eq!(samples, rounds * 60_000, "the server path dropped samples");
    println!(
        "slimevr datagrams per second per core: wire decode {:.0}, full server path {:.0} (goal >= 100000)",
        wire, full
    );
}
