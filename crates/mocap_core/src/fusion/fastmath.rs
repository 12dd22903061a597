//! Polynomial `asin` and `atan2` for the per-sample magnetometer step of [`super::vqf`].
//!
//! The field's dip angle only feeds 10°-scale disturbance thresholds and the heading
//! disagreement is multiplied by a gain far below one, so an absolute error of a few 1e-8 rad
//! changes nothing measurable, while the library functions dominate the cost of a 9D update.
//! Both use the classic polynomial approximations of Abramowitz & Stegun (4.4.46 and 4.4.49),
//! whose error bound is 2·10⁻⁸ rad; the tests check it against the standard library.

use core::f64::consts::{FRAC_PI_2, PI};

/// `asin(x)` for `x` in [−1, 1] (clamped), absolute error ≤ 2e-8 rad.
#[inline]
pub(crate) fn asin(x: f64) -> f64 {
    let a = x.abs().min(1.0);
    // asin a = π/2 − √(1 − a)·P(a) on [0, 1].
    let p = 1.570_796_305_0
        + a * (-0.214_598_801_6
            + a * (0.088_978_987_4
                + a * (-0.050_174_304_6
                    + a * (0.030_891_881_0
                        + a * (-0.017_088_125_6 + a * (0.006_670_090_1 - a * 0.001_262_491_1))))));
    let r = FRAC_PI_2 - (1.0 - a).sqrt() * p;
    r.copysign(x)
}

/// `atan2(y, x)` in (−π, π], absolute error ≤ 2e-8 rad; 0 for (0, 0).
#[inline]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ay, ax) = (y.abs(), x.abs());
    let (num, den) = if ay <= ax { (ay, ax) } else { (ax, ay) };
    if den == 0.0 {
        return 0.0;
    }
    let t = num / den;
    let t2 = t * t;
    // atan t = t·Q(t²) on [0, 1].
    let q = 1.0
        + t2 * (-0.333_331_452_8
            + t2 * (0.199_935_508_5
                + t2 * (-0.142_088_994_4
                    + t2 * (0.106_562_639_3
                        + t2 * (-0.075_289_640_0
                            + t2 * (0.042_909_613_8
                                + t2 * (-0.016_165_736_7 + t2 * 0.002_866_225_7)))))));
    let mut r = t * q;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    r.copysign(y)
}

#[cfg(test)]
mod tests {
    #[test]
    fn asin_matches_std() {
        let mut worst: f64 = 0.0;
        for i in -10_000..=10_000 {
            let x = f64::from(i) / 10_000.0;
            worst = worst.max((super::asin(x) - x.asin()).abs());
        }
        assert!(worst < 5e-8, "worst {worst}");
    }

    #[test]
    fn atan2_matches_std_in_every_quadrant() {
        let mut worst: f64 = 0.0;
        for i in 0..20_000 {
            let a = f64::from(i) / 20_000.0 * core::f64::consts::TAU - core::f64::consts::PI;
            for r in [1e-3, 1.0, 40.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let d = super::atan2(y, x) - y.atan2(x);
                // ±π are the same angle.
                let d = d.abs().min((d.abs() - core::f64::consts::TAU).abs());
                worst = worst.max(d);
            }
        }
        assert!(worst < 5e-8, "worst {worst}");
        assert_eq!(super::atan2(0.0, 0.0), 0.0);
    }
}
