//! A body-worn VQF's gyro bias estimate over an hour of dancing: the motion update reads
//! the limbs' sustained accelerations as bias, and without a limit the bias the filter
//! removes wanders off the true bias (which here does not change); `VqfParams::body_worn`
//! keeps it within `motion_bias_reach` (0.1 °/s) of what the calibration's rest measured
//! (`Vqf::bias`; what motion learned beyond it is kept aside, `Vqf::learned_bias`).
//! Rates in °/s, per axis of the sensor.

use mocap_core::fusion::vqf::{Vqf, VqfParams};
use mocap_core::fusion::{FusionMode, OrientationFilter};
use mocap_core::sample::Payload;
use mocap_core::sim::{ImuErrors, Suit, SuitConfig, SuitMode, load_clip};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

/// The thesis suit's ten raw sensors through the CMU clip looping for `minutes` after
/// the calibration prelude (default errors, the bias walk off so the true bias stays
/// put), each fused by a VQF with each of `params`: per parameter set and sensor, the
/// bias estimate's largest distance from the true bias once the clip has started, °/s.
fn bias_wander<const N: usize>(params: [VqfParams; N], minutes: f64) -> [Vec<f64>; N] {
    let config = SuitConfig {
        mode: SuitMode::Raw {
            magnetometer: false,
        },
        errors: ImuErrors {
            gyro_bias_walk_dps: 0.0,
            ..ImuErrors::default()
        },
        looping: true,
        seed: 1,
        ..SuitConfig::default()
    };
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let (skeleton, clip) = load_clip(&bytes, config.body_height).expect("the CMU clip loads");
    let mut suit = Suit::new(config, skeleton, clip).expect("the suit starts");
    let sensors = suit.sensors().len();
    let mut filters: [Vec<Vqf>; N] = params.map(|p| {
        (0..sensors)
            .map(|_| Vqf::with_params(FusionMode::SixAxis, p))
            .collect()
    });
    let mut worst = [(); N].map(|_| vec![0.0f64; sensors]);
    let (start, dt) = (suit.timeline().clip_start(), suit.period());
    let mut frame = Vec::new();
    while suit.time() < start + 60.0 * minutes {
        frame.clear();
        suit.step(&mut frame);
        for s in &frame {
            let Payload::Raw(raw) = s.sample.payload else {
                panic!("raw mode sends raw samples")
            };
            let truth = suit.sensors()[s.sensor].gyro_bias.as_dvec3();
            for (set, worst) in filters.iter_mut().zip(&mut worst) {
                let f = &mut set[s.sensor];
                f.update(raw.gyro.as_dvec3(), raw.accel.as_dvec3(), None, dt)
                    .expect("the suit's samples are finite");
                if s.time > start {
                    let off = (f.bias() - truth).abs().max_element().to_degrees();
                    worst[s.sensor] = worst[s.sensor].max(off);
                }
            }
        }
    }
    worst
}

#[test]
fn a_dancing_sensors_bias_estimate_stays_near_what_its_rest_measured() {
    let free = VqfParams {
        motion_bias_reach: f64::INFINITY,
        ..VqfParams::body_worn()
    };
    let [held, free] = bias_wander([VqfParams::body_worn(), free], 60.0);
    let report = format!("held {held:.3?}, free {free:.3?}");
    // The reach, and what the rest left of the bias (about 0.02 °/s).
    assert!(held.iter().all(|&w| w < 0.13), "{report}");
    // Free, the motion update takes the dance for bias: 0.16–0.72 °/s off on seed 1,
    // several times the reach.
    assert!(free.iter().filter(|&&w| w > 0.15).count() >= 8, "{report}");
    assert!(free.iter().cloned().fold(0.0, f64::max) > 0.4, "{report}");
}
