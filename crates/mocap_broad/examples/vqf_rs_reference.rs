//! Accuracy of the `vqf-rs` crate (a port of the authors' VQF) through our own BROAD evaluation,
//! for the reference row of the table in docs/FUSION.md.
//!
//! `cargo run --release -p mocap_broad --example vqf_rs_reference -- ../shared/data/broad`

use mocap_broad::{ModeErrors, Trial, evaluate_trial, trial_files};
use mocap_core::fusion::{FusionError, FusionMode, OrientationFilter};
use mocap_core::glam::{DQuat, DVec3};

/// `vqf_rs::VQF` behind our trait, with its default parameters.
struct VqfRs {
    mode: FusionMode,
    dt: f64,
    inner: Option<vqf_rs::VQF>,
}

impl OrientationFilter for VqfRs {
    fn name(&self) -> &'static str {
        "vqf-rs"
    }
    fn mode(&self) -> FusionMode {
        self.mode
    }
    fn update(
        &mut self,
        gyro: DVec3,
        accel: DVec3,
        mag: Option<DVec3>,
        dt: f64,
    ) -> Result<(), FusionError> {
        self.dt = dt;
        let f = self
            .inner
            .get_or_insert_with(|| vqf_rs::VQF::new(dt, None, None, None));
        let mag = mag.filter(|_| self.mode.uses_mag()).map(|m| m.to_array());
        f.update(gyro.to_array(), accel.to_array(), mag);
        Ok(())
    }
    fn orientation_f64(&self) -> DQuat {
        let Some(f) = &self.inner else {
            return DQuat::IDENTITY;
        };
        let q = match self.mode {
            FusionMode::SixAxis => f.quat_6d(),
            FusionMode::NineAxis => f.quat_9d(),
        };
        DQuat::from_xyzw(q.1, q.2, q.3, q.0)
    }
    fn reset(&mut self) {
        self.inner = None;
    }
    fn is_initialised(&self) -> bool {
        self.inner.is_some()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "../shared/data/broad".into());
    let mut all = Vec::new();
    for path in trial_files(dir.as_ref())? {
        let trial = Trial::load(&path)?;
        let e = evaluate_trial(&trial, &|mode| {
            Box::new(VqfRs {
                mode,
                dt: 0.0,
                inner: None,
            })
        });
        println!(
            "{:<44} 6D incl {:6.3}  9D total {:6.3} heading {:6.3} incl {:6.3}",
            trial.name, e.six.inclination, e.nine.total, e.nine.heading, e.nine.inclination
        );
        all.push(e);
    }
    let m = ModeErrors::mean(&all);
    println!(
        "vqf-rs mean over {} trials: 6D incl {:.3}  9D total {:.3} heading {:.3} incl {:.3}",
        all.len(),
        m.six.inclination,
        m.nine.total,
        m.nine.heading,
        m.nine.inclination
    );
    Ok(())
}
