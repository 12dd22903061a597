//! The whole Bevy-free pipeline against ground truth: simulated suit → wire → decoder →
//! (host fusion for raw sensors) → calibration from the prelude → body solver.
//! Prints per-segment RMSE tables (run with `--nocapture` to see them).

use mocap_core::fusion::{FusionMode, OrientationFilter, vqf::Vqf};
use mocap_core::glam::Quat;
use mocap_core::protocol::{Protocol, StreamDecoder};
use mocap_core::sample::Payload;
use mocap_core::sim::{
    ImuErrors, LinkFaults, SimSample, Suit, SuitConfig, SuitMode, SuitStream, load_clip, ski_pose,
};
use mocap_core::skeleton::{Joint, SensorPreset};
use mocap_core::solve::{
    AccuracyReport, BodyMap, BodySolver, Calibration, CalibrationSession, CalibrationSettings,
    SensorKey,
};
use std::collections::HashMap;

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

/// Runs the suit through the wire and the solver; calibrates during the prelude with the
/// same timed procedure the plugin uses.
fn run(config: SuitConfig, protocol: Protocol, two_pose: bool) -> AccuracyReport {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let (skeleton, clip) = load_clip(&bytes, config.body_height).unwrap();
    let preset = config.preset;
    let suit = Suit::new(config, skeleton.clone(), clip).unwrap();
    let clip_start = suit.timeline().clip_start();
    let end = suit.timeline().duration();
    let mut stream = SuitStream::new(suit, protocol, 2, LinkFaults::default()).unwrap();
    let mut decoders: Vec<StreamDecoder> = (0..stream.link_count())
        .map(|_| StreamDecoder::new(protocol))
        .collect();
    let mut filters: HashMap<SensorKey, Vqf> = HashMap::new();
    let mut latest: HashMap<SensorKey, Quat> = HashMap::new();
    let map = BodyMap::from_preset(preset);
    let solver = BodySolver::new(skeleton.clone());
    let mut calibration: Option<Calibration> = None;
    let t_world = skeleton.forward_kinematics(&skeleton.rest_pose());
    let ski_world = skeleton.forward_kinematics(&ski_pose(&skeleton));
    // The procedure the plugin runs, started at power-on; the T-pose capture falls at
    // 1.9–2.9 s, when host filters have had time to learn the gyro bias at rest.
    let settings = CalibrationSettings {
        countdown: 1.9,
        second_pose: two_pose,
        ..CalibrationSettings::default()
    };
    let mut session = CalibrationSession::new(map.clone(), settings, t_world, ski_world, 0.0);
    let mut report = AccuracyReport::new();
    let mut links: Vec<Vec<u8>> = Vec::new();
    let dt = stream.suit().period() as f32;
    while stream.suit().time() < end {
        links.iter_mut().for_each(Vec::clear);
        let t = stream.suit().time();
        let truth: Vec<SimSample> = stream.tick(&mut links).to_vec();
        for (link, bytes) in links.iter().enumerate() {
            decoders[link].feed(bytes, |r| {
                let s = r.expect("clean link");
                let key = SensorKey {
                    link: link as u16,
                    id: s.sensor,
                };
                let q = match s.payload {
                    Payload::Orientation(q) => q,
                    Payload::Raw(raw) => {
                        let f = filters
                            .entry(key)
                            .or_insert_with(|| Vqf::new(FusionMode::SixAxis));
                        f.update_f32(raw.gyro, raw.accel, None, dt).unwrap();
                        f.orientation()
                    }
                    Payload::Status(_) => return,
                };
                latest.insert(key, q);
                session.push(key, q, t);
            });
        }
        if let Some(result) = session.update(t) {
            calibration = Some(result.expect("calibration succeeds on the simulated prelude"));
        }
        if t < clip_start {
            continue;
        }
        let Some(cal) = &calibration else { continue };
        let solved = solver.solve(cal, |k| latest.get(&k).copied());
        let truth_world = |j: Joint| {
            truth
                .iter()
                .find(|s| stream.suit().sensors()[s.sensor].site.joint == j)
                .map(|s| s.truth.segment_to_world)
        };
        report.add(&map, truth_world, &solved.world);
    }
    report
}

fn check(label: &str, report: &AccuracyReport, segment_limit: f32, relative_limit: f32) {
    report
        .print_and_check(label, segment_limit, relative_limit)
        .unwrap();
}

#[test]
fn fused_text_suit_with_random_mountings_two_pose_calibration() {
    let config = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 30.0,
        seed: 11,
        ..SuitConfig::default()
    };
    let o = run(config, Protocol::Text, true);
    check(
        "thesis10 fused, text 2 decimals, ±30° mountings",
        &o,
        2.0,
        3.0,
    );
}

#[test]
fn thesis_style_nearly_aligned_sensors_t_pose_only() {
    let config = SuitConfig {
        errors: ImuErrors::default().without_drift(),
        mounting_error_deg: 1.0,
        seed: 12,
        ..SuitConfig::default()
    };
    let o = run(config, Protocol::Text, false);
    check("thesis10 fused, ±1° mountings, T-pose only", &o, 2.0, 3.0);
}

#[test]
fn full_body_binary_fused() {
    let config = SuitConfig {
        preset: SensorPreset::Full17,
        errors: ImuErrors::default().without_drift(),
        seed: 13,
        ..SuitConfig::default()
    };
    let o = run(config, Protocol::Binary, true);
    check("full17 fused, binary", &o, 2.0, 3.0);
}

#[test]
fn raw_suit_with_gyro_bias_fused_on_the_host() {
    // Gyro bias (±1 °/s), bias random walk, gyro and accel noise, accel bias on; gyro scale
    // error off: a 6-axis sensor cannot observe the heading error a scale error builds up
    // in fast turns (see the next test for its cost).
    let errors = ImuErrors {
        gyro_scale_error: 0.0,
        ..ImuErrors::default()
    };
    let config = SuitConfig {
        mode: SuitMode::Raw {
            magnetometer: false,
        },
        rate_hz: 200.0,
        errors,
        seed: 14,
        ..SuitConfig::default()
    };
    let o = run(config, Protocol::Binary, true);
    check("thesis10 raw 200 Hz, gyro bias on, + VQF 6D", &o, 2.0, 3.0);
}

#[test]
fn raw_suit_with_every_default_error_including_gyro_scale() {
    // With ±1 % gyro scale error as well, fast swings add heading error no 6-axis filter
    // can see; measured with seed 14: worst segment 1.97°, worst relative 2.30° (vs 1.46° /
    // 1.6° without scale error). The looser bound leaves room for other seeds.
    let config = SuitConfig {
        mode: SuitMode::Raw {
            magnetometer: false,
        },
        rate_hz: 200.0,
        seed: 14,
        ..SuitConfig::default()
    };
    let o = run(config, Protocol::Binary, true);
    check(
        "thesis10 raw 200 Hz, all default errors, + VQF 6D",
        &o,
        3.0,
        4.0,
    );
}
