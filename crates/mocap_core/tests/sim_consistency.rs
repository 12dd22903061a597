//! The simulated suit is self-consistent: its gyro integrates to its orientation, its
//! accelerometer reads gravity at rest, and raw samples survive the wire within one LSB.

use mocap_core::frames::{GRAVITY, angle_between};
use mocap_core::glam::{Quat, Vec3};
use mocap_core::protocol::{Protocol, StreamDecoder};
use mocap_core::sample::Payload;
use mocap_core::sim::{
    ImuErrors, LinkEncoder, LinkFaults, SimSample, Suit, SuitConfig, SuitMode, load_clip,
};
use mocap_core::skeleton::SensorPreset;

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

fn suit(config: SuitConfig) -> Suit {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let (skeleton, clip) = load_clip(&bytes, config.body_height).expect("the CMU clip loads");
    Suit::new(config, skeleton, clip).unwrap()
}

fn raw_noiseless(rate_hz: f64) -> SuitConfig {
    SuitConfig {
        mode: SuitMode::Raw { magnetometer: true },
        errors: ImuErrors::none(),
        rate_hz,
        ..SuitConfig::default()
    }
}

#[test]
fn integrating_the_noiseless_gyro_reproduces_the_orientation_over_10_s() {
    let mut suit = suit(raw_noiseless(200.0));
    // Start inside the clip (after the prelude): 10 s of real motion.
    let start = suit.timeline().clip_start();
    let mut frame = Vec::new();
    while suit.time() < start {
        frame.clear();
        suit.step(&mut frame);
    }
    let dt = suit.period() as f32;
    let mut estimate: Vec<Quat> = frame.iter().map(|s| s.truth.sensor_to_world).collect();
    let mut worst = 0f32;
    let mut total_turn = 0f32;
    while suit.time() < start + 10.0 {
        frame.clear();
        suit.step(&mut frame);
        for (q, s) in estimate.iter_mut().zip(&frame) {
            let Payload::Raw(raw) = s.sample.payload else {
                panic!("raw mode")
            };
            *q = (*q * Quat::from_scaled_axis(raw.gyro * dt)).normalize();
            total_turn += raw.gyro.length() * dt;
            worst = worst.max(angle_between(*q, s.truth.sensor_to_world));
        }
    }
    assert!(
        total_turn.to_degrees() > 100.0 * frame.len() as f32,
        "the clip must move: {total_turn}"
    );
    assert!(
        worst.to_degrees() < 0.1,
        "gyro integration drifted {:.4}°",
        worst.to_degrees()
    );
}

#[test]
fn accelerometer_at_rest_reads_gravity_in_sensor_axes() {
    let mut suit = suit(raw_noiseless(100.0));
    let mut frame = Vec::new();
    // Standing still in T-pose for the first 3 s, and in the ski pose later.
    let (ski_start, ski_end) = suit.timeline().prelude().ski_hold_span();
    let mut checked = 0;
    while suit.time() < ski_end {
        frame.clear();
        let t = suit.time();
        suit.step(&mut frame);
        let at_rest = (0.05..2.9).contains(&t) || (ski_start + 0.05..ski_end - 0.05).contains(&t);
        if !at_rest {
            continue;
        }
        for s in &frame {
            let Payload::Raw(raw) = s.sample.payload else {
                panic!("raw mode")
            };
            let expected = s.truth.sensor_to_world.inverse() * (Vec3::Y * GRAVITY);
            assert!(
                raw.accel.abs_diff_eq(expected, 1e-3),
                "t={t}: {} vs {expected}",
                raw.accel
            );
            assert!(raw.gyro.length() < 1e-4, "t={t}: gyro {} at rest", raw.gyro);
            checked += 1;
        }
    }
    assert!(checked > 4000, "{checked}");
}

#[test]
fn raw_samples_survive_the_binary_wire_within_one_lsb() {
    let config = SuitConfig {
        mode: SuitMode::Raw { magnetometer: true },
        rate_hz: 285.0,
        preset: SensorPreset::Full17,
        ..SuitConfig::default()
    };
    let mut suit = suit(config);
    let mut encoder = LinkEncoder::new(Protocol::Binary, 2, LinkFaults::default(), 1);
    let mut decoder = StreamDecoder::new(Protocol::Binary);
    let mut frame: Vec<SimSample> = Vec::new();
    let mut wire = Vec::new();
    let mut compared = 0;
    let mut saturated = 0;
    while suit.time() < 12.0 {
        frame.clear();
        wire.clear();
        suit.step(&mut frame);
        for s in &frame {
            encoder.encode(s, suit.period(), &mut wire).unwrap();
        }
        let mut decoded = Vec::new();
        decoder.feed(&wire, |r| decoded.push(r.unwrap()));
        assert_eq!(decoded.len(), frame.len());
        for (got, sent) in decoded.iter().zip(&frame) {
            let (Payload::Raw(g), Payload::Raw(w)) = (got.payload, sent.sample.payload) else {
                panic!()
            };
            let lsb_g = w.gyro_range.rad_per_s_per_lsb();
            let lsb_a = w.accel_range.m_per_s2_per_lsb();
            // The sensor saturates at its full-scale range, like the real chip.
            let clamp = |v: Vec3, lsb: f32| {
                v.clamp(Vec3::splat(-32768.0 * lsb), Vec3::splat(32767.0 * lsb))
            };
            let (wg, wa) = (clamp(w.gyro, lsb_g), clamp(w.accel, lsb_a));
            assert!(
                g.gyro.abs_diff_eq(wg, 0.5 * lsb_g + 1e-5),
                "{} vs {}",
                g.gyro,
                wg
            );
            assert!(
                g.accel.abs_diff_eq(wa, 0.5 * lsb_a + 1e-5),
                "{} vs {}",
                g.accel,
                wa
            );
            saturated += usize::from(wa != w.accel || wg != w.gyro);
            assert!(g.mag.unwrap().abs_diff_eq(w.mag.unwrap(), 0.05 + 1e-4));
            assert_eq!(
                (got.sensor, got.sequence, got.device_time_us),
                (
                    sent.sample.sensor,
                    sent.sample.sequence,
                    sent.sample.device_time_us
                )
            );
            compared += 1;
        }
    }
    assert!(compared > 17 * 285 * 11);
    assert!(
        saturated * 1000 < compared,
        "{saturated} of {compared} samples saturate: accelerations are implausible"
    );
}

#[test]
fn fused_orientation_is_the_truth_up_to_heading_and_noise() {
    let config = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 30.0,
        ..SuitConfig::default()
    };
    let mut suit = suit(config);
    let mut frame = Vec::new();
    let mut first: Vec<(Quat, Quat)> = Vec::new();
    let mut worst = 0f32;
    while suit.time() < 20.0 {
        frame.clear();
        suit.step(&mut frame);
        for s in &frame {
            let Payload::Orientation(q) = s.sample.payload else {
                panic!("fused mode")
            };
            // reported = H · sensor_to_world with a constant heading H per sensor: recover
            // H from the first sample, then every later one must agree up to noise.
            if first.len() <= s.sensor {
                first.push((q, s.truth.sensor_to_world));
            }
            let (q0, t0) = first[s.sensor];
            let h = q0 * t0.inverse();
            worst = worst.max(angle_between(h * s.truth.sensor_to_world, q));
        }
    }
    // 0.3° white noise on each sample; the two compared samples differ by at most ~2°.
    assert!(worst.to_degrees() < 2.5, "{}", worst.to_degrees());
    assert!(
        worst.to_degrees() > 0.3,
        "noise must be present: {}",
        worst.to_degrees()
    );
}

#[test]
fn same_seed_same_simulation_other_seed_other_mountings() {
    let mut a = suit(SuitConfig::default());
    let mut b = suit(SuitConfig::default());
    let mut c = suit(SuitConfig {
        seed: 2,
        ..SuitConfig::default()
    });
    let (mut fa, mut fb, mut fc) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..50 {
        a.step(&mut fa);
        b.step(&mut fb);
        c.step(&mut fc);
    }
    assert_eq!(fa, fb);
    assert_ne!(a.sensors()[0].sensor_to_bone, c.sensors()[0].sensor_to_bone);
    for s in a.sensors() {
        assert!(
            mocap_core::frames::rotation_angle(s.sensor_to_bone).to_degrees()
                <= 30.0 * 3f32.sqrt() + 0.1
        );
    }
}
