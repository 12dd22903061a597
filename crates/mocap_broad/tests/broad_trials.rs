//! End-to-end accuracy on two real BROAD trials, trimmed to a minute each and shipped in
//! `tests/data/broad/` (see its README) so the test runs on a fresh clone.

use mocap_broad::{Trial, evaluate_trial};
use mocap_core::fusion::FilterKind;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/broad")
}

#[test]
fn best_filter_meets_the_inclination_target_on_two_trials() {
    let dir = data_dir();
    let names = ["01_undisturbed_slow_rotation_A", "24_disturbed_tapping_A"];
    let paths: Vec<PathBuf> = names.iter().map(|n| dir.join(format!("{n}.mat"))).collect();
    let mut incl = Vec::new();
    for path in &paths {
        let trial = Trial::load(path).expect("trial loads");
        assert!(
            trial.len() > 10_000,
            "{}: only {} samples",
            trial.name,
            trial.len()
        );
        assert!(
            (trial.rate_hz - 2000.0 / 7.0).abs() < 0.01,
            "rate {}",
            trial.rate_hz
        );
        let errors = evaluate_trial(&trial, &|mode| FilterKind::Vqf.build(mode));
        eprintln!("{}: {errors:?}", trial.name);
        incl.push(errors.six.inclination);
        // The reference frame really is ENU: a 9D estimate agrees in heading too.
        assert!(
            errors.nine.total < 5.0,
            "{}: 9D total {}°",
            trial.name,
            errors.nine.total
        );
    }
    let mean = incl.iter().sum::<f64>() / incl.len() as f64;
    assert!(mean <= 1.0, "6D inclination RMSE {mean}° > 1°");
}
