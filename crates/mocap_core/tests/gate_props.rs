//! Property test of the plausibility gates: a single flipped bit anywhere in a valid
//! two-decimal text line, on a sensor turning steadily at up to 2000 °/s at 100 Hz, never
//! yields an accepted sample more than [`LIMIT_DEG`] from the sensor's true orientation;
//! and the stream goes on (the samples after the flip are accepted again).

use glam::{Quat, Vec3};
use mocap_core::frames::angle_between;
use mocap_core::protocol::text::encode_line;
use mocap_core::protocol::{GateSettings, GatedDecoder, Protocol};
use mocap_core::sample::{Payload, SensorId};
use proptest::prelude::*;

/// Largest error of an accepted sample: the two-decimal rounding (≤ 1.15°) plus what the
/// path gate must allow for noise and human angular acceleration at 100 Hz.
const LIMIT_DEG: f32 = 6.0;

fn quat() -> impl Strategy<Value = Quat> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
        .prop_filter("non-degenerate", |(w, x, y, z)| {
            w * w + x * x + y * y + z * z > 0.01
        })
        .prop_map(|(w, x, y, z)| Quat::from_xyzw(x, y, z, w).normalize())
}

fn axis() -> impl Strategy<Value = Vec3> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
        .prop_filter("non-degenerate", |(x, y, z)| x * x + y * y + z * z > 0.01)
        .prop_map(|(x, y, z)| Vec3::new(x, y, z).normalize())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn a_flipped_bit_never_yields_a_sample_far_from_the_truth(
        start in quat(),
        axis in axis(),
        rate_dps in prop_oneof![Just(0.0f32), 0.0f32..2000.0],
        before in 6usize..40,
        byte in any::<prop::sample::Index>(),
        bit in 0u32..8,
    ) {
        let id = SensorId(b'm');
        let rate = rate_dps.to_radians();
        let truth = |k: usize| Quat::from_axis_angle(axis, rate * k as f32 * 0.01) * start;
        let mut decoder = GatedDecoder::new(Protocol::Text, GateSettings::default());
        let mut accepted_after = 0;
        let total = before + 1 + 10;
        for k in 0..total {
            let mut line = Vec::new();
            encode_line(id, truth(k), 2, &mut line);
            if k == before {
                let i = byte.index(line.len());
                line[i] ^= 1 << bit;
            }
            let mut bad = None;
            decoder.feed(&line, k as f64 * 0.01, |r| {
                let Ok(s) = r else { return };
                let Payload::Orientation(q) = s.payload else { return };
                if s.sensor != id {
                    bad = Some(format!("phantom sensor {} accepted", s.sensor));
                    return;
                }
                let e = angle_between(q, truth(k)).to_degrees();
                if e > LIMIT_DEG {
                    bad = Some(format!(
                        "line {k} ({:?}) accepted {e:.2}° from the truth",
                        String::from_utf8_lossy(&line)
                    ));
                }
                if k > before {
                    accepted_after += 1;
                }
            });
            prop_assert!(bad.is_none(), "{}", bad.unwrap());
        }
        // The stream goes on: at most two of the ten samples after the flip are lost (a
        // flipped sample that passed spoils the velocity for the next one or two).
        prop_assert!(accepted_after >= 8, "only {accepted_after} of 10 after the flip");
    }
}
