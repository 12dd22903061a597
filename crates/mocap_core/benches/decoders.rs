//! Decoder throughput for both wire protocols, per core.
//!
//! Criterion measures MB/s; afterwards the bench prints samples/s (the median round of a
//! second of rounds) and the ratio to what one 115200-baud 8N1 link can carry
//! (11 520 B/s). Target: ≥ 10 000× for both protocols, so
//! decoding is never what limits how many sensors a host can take. `+gates` is the same
//! stream through [`GatedDecoder`], what a live link runs (the plausibility gates judge
//! every orientation); it has the same target.

use criterion::{Criterion, Throughput};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::protocol::{GateSettings, GatedDecoder, Protocol, StreamDecoder, binary, text};
use mocap_core::sample::{AccelRange, DecodedSample, GyroRange, Payload, RawImu, SensorId};
use std::hint::black_box;
use std::time::{Duration, Instant};

const LINK_BYTES_PER_S: f64 = 115_200.0 / 10.0;

/// 10 000 samples of a master+slave pair in each protocol (binary: raw 6-axis, the default
/// firmware output).
fn streams() -> [(Protocol, Vec<u8>, usize); 2] {
    let n = 10_000;
    let mut text_wire = Vec::new();
    let mut binary_wire = Vec::new();
    for i in 0..n {
        let a = i as f32 * 0.01;
        let id = SensorId(if i % 2 == 0 { b'm' } else { b's' });
        text::encode_line(
            id,
            Quat::from_euler(mocap_core::glam::EulerRot::YXZ, a, 0.3 * a.sin(), 0.1),
            2,
            &mut text_wire,
        );
        let raw = RawImu {
            gyro: Vec3::new(a.sin(), a.cos(), 0.2),
            accel: Vec3::new(0.1, 9.8, a.sin()),
            mag: None,
            gyro_range: GyroRange::Dps2000,
            accel_range: AccelRange::G8,
        };
        let sample = DecodedSample {
            sensor: id,
            sequence: Some(i as u8),
            device_time_us: Some(i * 5000),
            payload: Payload::Raw(raw),
        };
        binary::encode_frame(&sample, &mut binary_wire);
    }
    [
        (Protocol::Text, text_wire, n as usize),
        (Protocol::Binary, binary_wire, n as usize),
    ]
}

/// Decodes `wire` in 4 KiB chunks (what a serial read returns at most) and counts samples.
fn decode(protocol: Protocol, wire: &[u8]) -> usize {
    let mut decoder = StreamDecoder::new(protocol);
    let mut ok = 0;
    for chunk in wire.chunks(4096) {
        decoder.feed(chunk, |r| ok += usize::from(r.is_ok()));
    }
    ok
}

/// The same through the decoder and the plausibility gates, one host time per chunk (a
/// 4 KiB read arriving at once: 93 lines per sensor, 0.93 s at 100 Hz).
fn decode_gated(protocol: Protocol, wire: &[u8]) -> usize {
    let mut decoder = GatedDecoder::new(protocol, GateSettings::default());
    let mut ok = 0;
    for (i, chunk) in wire.chunks(4096).enumerate() {
        decoder.feed(chunk, i as f64 * 0.93, |r| ok += usize::from(r.is_ok()));
    }
    ok
}

type Decode = fn(Protocol, &[u8]) -> usize;

fn main() {
    let streams = streams();
    let mut c = Criterion::default()
        .configure_from_args()
        .measurement_time(Duration::from_secs(3));
    let variants: [(&str, Decode); 2] = [("", decode), ("+gates", decode_gated)];
    let mut group = c.benchmark_group("decode");
    for (protocol, wire, _) in &streams {
        for (suffix, f) in variants {
            group.throughput(Throughput::Bytes(wire.len() as u64));
            group.bench_function(format!("{}{suffix}", protocol.name()), |b| {
                b.iter(|| f(*protocol, black_box(wire)))
            });
        }
    }
    group.finish();
    c.final_summary();

    println!("\nratio to one 115200-baud link ({LINK_BYTES_PER_S} B/s), one core:");
    for (protocol, wire, n) in &streams {
        for (suffix, f) in variants {
            // Gated text: the first two samples of each of the two sensors are withheld.
            let expected = if suffix.is_empty() || *protocol == Protocol::Binary {
                *n
            } else {
                *n - 4
            };
            assert_eq!(
                f(*protocol, wire),
                expected,
                "the stream must decode completely"
            );
            // The median of one second of rounds, each timed on its own: a mean over the
            // second let a moment of load elsewhere on the machine move the figure by
            // a third between runs.
            let start = Instant::now();
            let mut rounds = Vec::new();
            while start.elapsed() < Duration::from_secs(1) {
                let round = Instant::now();
                black_box(f(*protocol, black_box(wire)));
                rounds.push(round.elapsed().as_secs_f64());
            }
            rounds.sort_by(f64::total_cmp);
            let secs = rounds[rounds.len() / 2];
            let bytes_per_s = wire.len() as f64 / secs;
            let samples_per_s = *n as f64 / secs;
            let ratio = bytes_per_s / LINK_BYTES_PER_S;
            println!(
                "  {:<13} {:>8.1} MB/s {:>12.0} samples/s {:>9.0}x link capacity (target >= 10000x: {})",
                format!("{}{suffix}", protocol.name()),
                bytes_per_s / 1e6,
                samples_per_s,
                ratio,
                if ratio >= 10_000.0 { "met" } else { "NOT met" }
            );
        }
    }
}
