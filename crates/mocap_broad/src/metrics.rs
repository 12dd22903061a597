//! BROAD's error definitions (Laidig et al. 2021), in degrees.

use mocap_core::glam::DQuat;

/// RMS errors of one estimate sequence, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Rmse {
    /// Total rotation angle of the error quaternion.
    pub total: f64,
    /// Its rotation about the earth's vertical (heading).
    pub heading: f64,
    /// Its tilt of the vertical axis (inclination).
    pub inclination: f64,
}

impl Rmse {
    /// Component-wise mean over several results (zero for none).
    pub fn mean<'a>(items: impl IntoIterator<Item = &'a Rmse>) -> Rmse {
        let mut sum = Rmse::default();
        let mut n = 0.0;
        for r in items {
            sum.total += r.total;
            sum.heading += r.heading;
            sum.inclination += r.inclination;
            n += 1.0;
        }
        if n > 0.0 {
            sum.total /= n;
            sum.heading /= n;
            sum.inclination /= n;
        }
        sum
    }
}

/// The three error angles (rad) of one estimate against one reference, both sensor → earth.
pub fn error_angles(estimate: DQuat, reference: DQuat) -> [f64; 3] {
    // q_err = q_est ⊗ q_ref⁻¹, normalised "just in case" as the reference code does.
    let e = (estimate.normalize() * reference.normalize().inverse()).normalize();
    let total = 2.0 * e.w.abs().clamp(0.0, 1.0).acos();
    let heading = 2.0 * (e.z / e.w).abs().atan();
    let inclination = 2.0 * (e.w * e.w + e.z * e.z).sqrt().clamp(0.0, 1.0).acos();
    [total, heading, inclination]
}

/// RMS errors (degrees) over the samples where `movement` is set and a reference exists.
/// Zero if there is no such sample.
pub fn rmse(estimates: &[DQuat], reference: &[Option<DQuat>], movement: &[bool]) -> Rmse {
    let mut sq = [0.0f64; 3];
    let mut count = 0usize;
    for ((est, reference), &moving) in estimates.iter().zip(reference).zip(movement) {
        let Some(reference) = reference else { continue };
        if !moving {
            continue;
        }
        let angles = error_angles(*est, *reference);
        if angles.iter().any(|a| a.is_nan()) {
            continue;
        }
        for (s, a) in sq.iter_mut().zip(angles) {
            *s += a * a;
        }
        count += 1;
    }
    if count == 0 {
        return Rmse::default();
    }
    let r = |s: f64| (s / count as f64).sqrt().to_degrees();
    Rmse {
        total: r(sq[0]),
        heading: r(sq[1]),
        inclination: r(sq[2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::glam::DVec3;

    #[test]
    fn heading_and_inclination_separate_a_known_error() {
        let reference = DQuat::from_rotation_x(0.4) * DQuat::from_rotation_z(1.0);
        // Estimate off by 10° about the earth vertical only.
        let est = DQuat::from_rotation_z(10f64.to_radians()) * reference;
        let [t, h, i] = error_angles(est, reference).map(f64::to_degrees);
        assert!((t - 10.0).abs() < 1e-9 && (h - 10.0).abs() < 1e-9 && i.abs() < 1e-6);
        // Off by 5° about the earth x axis only: pure inclination.
        let est = DQuat::from_rotation_x(5f64.to_radians()) * reference;
        let [t, h, i] = error_angles(est, reference).map(f64::to_degrees);
        assert!((t - 5.0).abs() < 1e-9 && h.abs() < 1e-9 && (i - 5.0).abs() < 1e-9);
        // Sign of the quaternion does not matter.
        let [t, ..] = error_angles(-est, reference).map(f64::to_degrees);
        assert!((t - 5.0).abs() < 1e-9);
    }

    #[test]
    fn rmse_skips_rest_and_missing_reference() {
        let q = DQuat::IDENTITY;
        let off = DQuat::from_axis_angle(DVec3::X, 3f64.to_radians());
        let estimates = [off, off, DQuat::from_rotation_x(1.0), off];
        let reference = [Some(q), Some(q), Some(q), None];
        let movement = [true, true, false, true];
        let r = rmse(&estimates, &reference, &movement);
        assert!((r.total - 3.0).abs() < 1e-9 && (r.inclination - 3.0).abs() < 1e-9);
        assert_eq!(rmse(&estimates, &[None; 4], &movement), Rmse::default());
    }
}
