//! Property tests of both wire decoders: valid streams cut anywhere decode exactly, garbage
//! and bit flips never panic, and decoding resumes at the next line or frame.

use glam::{Quat, Vec3};
use mocap_core::frames::angle_between;
use mocap_core::protocol::binary::{BinaryDecoder, encode_frame};
use mocap_core::protocol::text::{TextDecoder, encode_line};
use mocap_core::protocol::{DecodeError, Protocol, StreamDecoder};
use mocap_core::sample::{AccelRange, DecodedSample, GyroRange, Payload, RawImu, SensorId, Status};
use proptest::prelude::*;

fn quat() -> impl Strategy<Value = Quat> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
        .prop_filter("non-degenerate", |(w, x, y, z)| {
            w * w + x * x + y * y + z * z > 0.01
        })
        .prop_map(|(w, x, y, z)| Quat::from_xyzw(x, y, z, w).normalize())
}

fn letter() -> impl Strategy<Value = SensorId> {
    prop_oneof![b'a'..=b'z', b'A'..=b'Z'].prop_map(SensorId)
}

fn vec3(limit: f32) -> impl Strategy<Value = Vec3> {
    (-limit..limit, -limit..limit, -limit..limit).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn payload() -> impl Strategy<Value = Payload> {
    prop_oneof![
        quat().prop_map(Payload::Orientation),
        (
            vec3(30.0),
            vec3(150.0),
            proptest::option::of(vec3(200.0)),
            0u8..4,
            0u8..4
        )
            .prop_map(|(g, a, m, gr, ar)| {
                Payload::Raw(RawImu {
                    gyro: g,
                    accel: a,
                    mag: m,
                    gyro_range: GyroRange::from_code(gr),
                    accel_range: AccelRange::from_code(ar),
                })
            }),
        (any::<u16>(), any::<u8>())
            .prop_map(|(battery_mv, flags)| Payload::Status(Status { battery_mv, flags })),
    ]
}

fn frame_sample() -> impl Strategy<Value = DecodedSample> {
    (any::<u8>(), any::<u8>(), any::<u32>(), payload()).prop_map(|(id, seq, t, payload)| {
        DecodedSample {
            sensor: SensorId(id),
            sequence: Some(seq),
            device_time_us: Some(t),
            payload,
        }
    })
}

/// Cuts `bytes` at the given (sorted, deduplicated) positions.
fn chunks(bytes: &[u8], mut cuts: Vec<usize>) -> Vec<&[u8]> {
    cuts.iter_mut().for_each(|c| *c %= bytes.len() + 1);
    cuts.sort_unstable();
    cuts.dedup();
    let mut out = Vec::new();
    let mut start = 0;
    for c in cuts.into_iter().chain([bytes.len()]) {
        out.push(&bytes[start..c]);
        start = c;
    }
    out
}

fn feed_chunks(
    decoder: &mut StreamDecoder,
    parts: &[&[u8]],
) -> Vec<Result<DecodedSample, DecodeError>> {
    let mut out = Vec::new();
    for part in parts {
        decoder.feed(part, |r| out.push(r));
    }
    out
}

/// Decoded equals sent: header exact, raw values re-quantise to the same counts, a
/// quaternion within Q14 resolution (the decoder renormalises it).
fn same_up_to_quantisation(got: &DecodedSample, sent: &DecodedSample) -> bool {
    let header = |s: &DecodedSample| (s.sensor, s.sequence, s.device_time_us);
    header(got) == header(sent)
        && match (got.payload, sent.payload) {
            (Payload::Orientation(a), Payload::Orientation(b)) => {
                angle_between(a, b) < 4.0 / 16384.0
            }
            (Payload::Orientation(_), _) | (_, Payload::Orientation(_)) => false,
            _ => {
                let encoded = |s: &DecodedSample| {
                    let mut out = Vec::new();
                    encode_frame(s, &mut out);
                    out
                };
                encoded(got) == encoded(sent)
            }
        }
}

/// Independent reference for a text line: Rust's own float parser, then normalisation.
fn reference_text(line: &str) -> (u8, Quat) {
    let id = line.as_bytes()[0];
    let v: Vec<f32> = line[1..]
        .trim_end()
        .split(';')
        .map(|f| f.parse().unwrap())
        .collect();
    (id, Quat::from_xyzw(v[1], v[2], v[3], v[0]).normalize())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn text_streams_cut_anywhere_decode_exactly(
        lines in proptest::collection::vec((letter(), quat(), 2u8..7, any::<bool>()), 1..60),
        cuts in proptest::collection::vec(any::<usize>(), 0..40),
    ) {
        let mut wire = Vec::new();
        let mut expected = Vec::new();
        for (id, q, decimals, lf_only) in &lines {
            let start = wire.len();
            encode_line(*id, *q, *decimals, &mut wire);
            if *lf_only {
                wire.remove(wire.len() - 2); // turn "\r\n" into "\n"
            }
            expected.push(reference_text(std::str::from_utf8(&wire[start..]).unwrap()));
        }
        let out = feed_chunks(&mut StreamDecoder::new(Protocol::Text), &chunks(&wire, cuts));
        prop_assert_eq!(out.len(), expected.len());
        for (got, (id, q)) in out.iter().zip(&expected) {
            let got = got.unwrap();
            prop_assert_eq!(got.sensor.0, *id);
            let Payload::Orientation(g) = got.payload else { panic!("not an orientation") };
            prop_assert!(angle_between(g, *q) < 1e-4, "{g} vs {q}");
        }
    }

    #[test]
    fn binary_streams_cut_anywhere_decode_exactly(
        samples in proptest::collection::vec(frame_sample(), 1..60),
        cuts in proptest::collection::vec(any::<usize>(), 0..40),
    ) {
        let mut wire = Vec::new();
        for s in &samples {
            encode_frame(s, &mut wire);
        }
        let whole = feed_chunks(&mut StreamDecoder::new(Protocol::Binary), &[&wire]);
        let cut = feed_chunks(&mut StreamDecoder::new(Protocol::Binary), &chunks(&wire, cuts));
        prop_assert_eq!(&whole, &cut);
        prop_assert_eq!(whole.len(), samples.len());
        for (got, want) in whole.iter().zip(&samples) {
            let got = got.unwrap();
            prop_assert_eq!((got.sensor, got.sequence, got.device_time_us), (want.sensor, want.sequence, want.device_time_us));
            prop_assert!(same_up_to_quantisation(&got, want), "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn text_garbage_never_panics_and_the_next_line_decodes(
        garbage in proptest::collection::vec(any::<u8>(), 0..300),
        q in quat(),
    ) {
        let mut d = TextDecoder::new();
        let mut out = Vec::new();
        d.feed(&garbage, |r| out.push(r));
        let before = out.len();
        let mut valid = vec![b'\n'];
        encode_line(SensorId(b'm'), q, 2, &mut valid);
        d.feed(&valid, |r| out.push(r));
        // The injected newline ends whatever the garbage left open (at most one more unit).
        prop_assert!(out.len() == before + 1 || out.len() == before + 2);
        let last = out.last().unwrap().unwrap();
        prop_assert_eq!(last.sensor, SensorId(b'm'));
        let Payload::Orientation(got) = last.payload else { panic!("not an orientation") };
        prop_assert!(angle_between(got, q) < 0.03);
        prop_assert_eq!(d.errors().total() as usize, out.iter().filter(|r| r.is_err()).count());
    }

    #[test]
    fn binary_garbage_never_panics_and_the_frame_after_the_next_decodes(
        garbage in proptest::collection::vec(any::<u8>(), 0..300),
        a in frame_sample(),
        b in frame_sample(),
    ) {
        let mut d = BinaryDecoder::new();
        let mut out = Vec::new();
        d.feed(&garbage, |r| out.push(r));
        let mut wire = Vec::new();
        encode_frame(&a, &mut wire);
        encode_frame(&b, &mut wire);
        d.feed(&wire, |r| out.push(r));
        let last = out.last().unwrap().unwrap();
        prop_assert_eq!(last.sequence, b.sequence);
        prop_assert_eq!(last.sensor, b.sensor);
    }

    #[test]
    fn bit_flips_never_panic_and_cost_at_most_two_units_each(
        samples in proptest::collection::vec(frame_sample(), 5..40),
        lines in proptest::collection::vec((letter(), quat()), 5..40),
        flips in proptest::collection::vec((any::<usize>(), 0u8..8), 1..6),
    ) {
        let mut binary = Vec::new();
        samples.iter().for_each(|s| encode_frame(s, &mut binary));
        let mut text = Vec::new();
        lines.iter().for_each(|(id, q)| encode_line(*id, *q, 2, &mut text));
        for (wire, n, protocol) in [(&mut binary, samples.len(), Protocol::Binary), (&mut text, lines.len(), Protocol::Text)] {
            for &(pos, bit) in &flips {
                let i = pos % wire.len();
                wire[i] ^= 1 << bit;
            }
            let out = feed_chunks(&mut StreamDecoder::new(protocol), &[wire]);
            let ok = out.iter().filter(|r| r.is_ok()).count();
            prop_assert!(ok + 2 * flips.len() >= n, "{protocol:?}: {ok} of {n} survived {} flips", flips.len());
            if protocol == Protocol::Binary {
                // The CRC catches corruption: every frame that decodes is one that was sent.
                for s in out.iter().flatten() {
                    let was_sent = samples.iter().any(|w| same_up_to_quantisation(s, w));
                    prop_assert!(was_sent);
                }
            }
        }
    }
}

#[test]
fn lf_and_crlf_mix_in_one_stream() {
    let mut d = TextDecoder::new();
    let mut out = Vec::new();
    d.feed(
        b"m1.00;0.00;0.00;0.00\ns0.00;1.00;0.00;0.00\r\nm0.71;0.00;0.71;0.00\n",
        |r| out.push(r.unwrap().sensor.0),
    );
    assert_eq!(out, b"msm");
}
