//! The shared wire test vectors in `tests/vectors/` (repository root): the firmware's host
//! tests check the same bytes, so host and sensors stay byte-compatible.
//!
//! Format, one vector per line (`#` comments): `protocol | fields | hex bytes`.
//! - text: fields `id w x y z decimals`, bytes are the line including `\r\n`.
//! - binary: fields `id seq time_us kind ...`, kind `quat w x y z` | `raw6 gyro_code accel_code gx gy gz ax ay az`
//!   (raw i16 counts) | `raw9 ... mx my mz` | `status battery_mv flags`; bytes are the COBS frame with its `00`.

use mocap_core::glam::{Quat, Vec3};
use mocap_core::protocol::{Protocol, StreamDecoder, binary, text};
use mocap_core::sample::{
    AccelRange, DecodedSample, GyroRange, MAG_UT_PER_LSB, Payload, RawImu, SensorId, Status,
};

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn parse_hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex byte"))
        .collect()
}

struct Vector {
    protocol: Protocol,
    sample: DecodedSample,
    decimals: u8,
    bytes: Vec<u8>,
    line: usize,
}

fn load() -> Vec<Vector> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/vectors/wire.txt");
    let text = std::fs::read_to_string(path).expect("tests/vectors/wire.txt");
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(parts.len(), 3, "line {}: {line}", i + 1);
        let f: Vec<&str> = parts[1].split_whitespace().collect();
        let id = SensorId(f[0].as_bytes()[0]);
        let num = |k: usize| f[k].parse::<f32>().unwrap();
        let int = |k: usize| f[k].parse::<i64>().unwrap();
        let (protocol, sample, decimals) = match parts[0] {
            "text" => (
                Protocol::Text,
                DecodedSample {
                    sensor: id,
                    sequence: None,
                    device_time_us: None,
                    payload: Payload::Orientation(Quat::from_xyzw(num(2), num(3), num(4), num(1))),
                },
                int(5) as u8,
            ),
            "binary" => {
                let counts = |k: usize, scale: f32| {
                    Vec3::new(
                        int(k) as f32 * scale,
                        int(k + 1) as f32 * scale,
                        int(k + 2) as f32 * scale,
                    )
                };
                let payload = match f[3] {
                    "quat" => Payload::Orientation(Quat::from_xyzw(num(5), num(6), num(7), num(4))),
                    "raw6" | "raw9" => {
                        let g = GyroRange::from_code(int(4) as u8);
                        let a = AccelRange::from_code(int(5) as u8);
                        Payload::Raw(RawImu {
                            gyro: counts(6, g.rad_per_s_per_lsb()),
                            accel: counts(9, a.m_per_s2_per_lsb()),
                            mag: (f[3] == "raw9").then(|| counts(12, MAG_UT_PER_LSB)),
                            gyro_range: g,
                            accel_range: a,
                        })
                    }
                    "status" => Payload::Status(Status {
                        battery_mv: int(4) as u16,
                        flags: int(5) as u8,
                    }),
                    other => panic!("line {}: unknown kind {other}", i + 1),
                };
                (
                    Protocol::Binary,
                    DecodedSample {
                        sensor: id,
                        sequence: Some(int(1) as u8),
                        device_time_us: Some(int(2) as u32),
                        payload,
                    },
                    0,
                )
            }
            other => panic!("line {}: unknown protocol {other}", i + 1),
        };
        out.push(Vector {
            protocol,
            sample,
            decimals,
            bytes: parse_hex(parts[2]),
            line: i + 1,
        });
    }
    out
}

#[test]
fn encoders_produce_the_shared_vectors() {
    let vectors = load();
    assert!(vectors.len() >= 8);
    for v in &vectors {
        let mut wire = Vec::new();
        match v.protocol {
            Protocol::Text => {
                let Payload::Orientation(q) = v.sample.payload else {
                    unreachable!()
                };
                text::encode_line(v.sample.sensor, q, v.decimals, &mut wire);
            }
            Protocol::Binary => binary::encode_frame(&v.sample, &mut wire),
        }
        assert_eq!(hex(&wire), hex(&v.bytes), "vector on line {}", v.line);
    }
}

#[test]
fn decoders_read_the_shared_vectors_back() {
    for v in load() {
        let mut decoder = StreamDecoder::new(v.protocol);
        let mut out = Vec::new();
        decoder.feed(&v.bytes, |r| out.push(r));
        assert_eq!(out.len(), 1, "vector on line {}", v.line);
        let got = out[0].unwrap_or_else(|e| panic!("vector on line {}: {e}", v.line));
        assert_eq!(
            (got.sensor, got.sequence, got.device_time_us),
            (v.sample.sensor, v.sample.sequence, v.sample.device_time_us)
        );
        let mut reencoded = Vec::new();
        if v.protocol == Protocol::Binary {
            binary::encode_frame(&got, &mut reencoded);
            assert_eq!(hex(&reencoded), hex(&v.bytes), "vector on line {}", v.line);
        }
    }
}
