//! Parameter sweeps on the BROAD trials: how the defaults in `mocap_core::fusion` were chosen.
//! All tuning used only the 20 trials in ../shared/data/broad (there is no held-out set).
//!
//! `cargo run --release -p mocap_broad --example tune -- FILTER [DIR]` with FILTER one of
//! complementary, kalman, madgwick, mahony, vqf. Prints the mean 6D inclination and 9D total
//! RMSE (degrees) of each variant.

use mocap_broad::{ModeErrors, Trial, evaluate_trial, trial_files};
use mocap_core::fusion::complementary::{Complementary, ComplementaryParams};
use mocap_core::fusion::kalman::{Kalman, KalmanParams};
use mocap_core::fusion::madgwick::{Madgwick, MadgwickParams};
use mocap_core::fusion::mahony::{Mahony, MahonyParams};
use mocap_core::fusion::vqf::{Vqf, VqfParams};
use mocap_core::fusion::{FusionMode, OrientationFilter};

type Make = Box<dyn Fn(FusionMode) -> Box<dyn OrientationFilter>>;

fn variants(filter: &str) -> Vec<(String, Make)> {
    let mut v: Vec<(String, Make)> = Vec::new();
    match filter {
        "complementary" => {
            for tau_tilt in [1.0, 4.0, 8.0, 16.0] {
                for tau_heading in [5.0, 10.0, 20.0] {
                    let p = ComplementaryParams {
                        tau_tilt,
                        tau_heading,
                    };
                    v.push((
                        format!("{p:?}"),
                        Box::new(move |m| Box::new(Complementary::with_params(m, p))),
                    ));
                }
            }
        }
        "kalman" => {
            let base = KalmanParams::tuned(FusionMode::NineAxis);
            for bias_sigma_init in [0.0, 0.002, 0.005, 0.02] {
                for q_bias in [0.0, 1e-7] {
                    let p = KalmanParams {
                        bias_sigma_init,
                        q_bias,
                        ..base
                    };
                    v.push((
                        format!("{p:?}"),
                        Box::new(move |m| Box::new(Kalman::with_params(m, p))),
                    ));
                }
            }
        }
        "madgwick" => {
            for beta in [0.005, 0.01, 0.02, 0.05, 0.06, 0.07, 0.12] {
                let p = MadgwickParams { beta };
                v.push((
                    format!("{p:?}"),
                    Box::new(move |m| Box::new(Madgwick::with_params(m, p))),
                ));
            }
        }
        "mahony" => {
            for kp in [0.2, 0.3, 0.5, 0.7] {
                for ki in [0.0005, 0.001, 0.002] {
                    let p = MahonyParams { kp, ki };
                    v.push((
                        format!("{p:?}"),
                        Box::new(move |m| Box::new(Mahony::with_params(m, p))),
                    ));
                }
            }
        }
        "vqf" => {
            let base = VqfParams::default();
            let mut add = |name: String, p: VqfParams| {
                v.push((name, Box::new(move |m| Box::new(Vqf::with_params(m, p)))));
            };
            add("default".into(), base);
            for bias_update_interval in [0.0, 0.01, 0.02, 0.04] {
                let p = VqfParams {
                    bias_update_interval,
                    ..base
                };
                add(format!("bias_update_interval {bias_update_interval}"), p);
            }
            for tau_mag in [12.0, 15.0] {
                for bias_sigma_motion in [0.05, 0.07] {
                    let p = VqfParams {
                        tau_mag,
                        bias_sigma_motion,
                        ..base
                    };
                    add(
                        format!("tau_mag {tau_mag} bias_sigma_motion {bias_sigma_motion}"),
                        p,
                    );
                }
            }
            // What a suit's host fusion uses, and its motion bias reach (docs/DRIFT.md).
            let worn = VqfParams::body_worn();
            add("body_worn".into(), worn);
            for motion_bias_reach in [f64::INFINITY, 0.0, 0.05, 0.2] {
                let p = VqfParams {
                    motion_bias_reach,
                    ..worn
                };
                add(
                    format!("body_worn motion_bias_reach {motion_bias_reach}"),
                    p,
                );
            }
        }
        other => panic!("unknown filter {other}"),
    }
    v
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let filter = args.next().unwrap_or_else(|| "vqf".into());
    let dir = args.next().unwrap_or_else(|| "../shared/data/broad".into());
    let trials: Vec<Trial> = trial_files(dir.as_ref())?
        .iter()
        .map(|p| Trial::load(p))
        .collect::<Result<_, _>>()?;
    for (name, make) in variants(&filter) {
        let errors: Vec<ModeErrors> = trials.iter().map(|t| evaluate_trial(t, &*make)).collect();
        let m = ModeErrors::mean(&errors);
        println!(
            "{filter} {name}: 6D incl {:.3}  9D total {:.3} (heading {:.3}, incl {:.3})",
            m.six.inclination, m.nine.total, m.nine.heading, m.nine.inclination
        );
    }
    Ok(())
}
