//! A small deterministic random source (SplitMix64) so a simulation with a seed is
//! reproducible bit for bit on every machine, without a dependency.

use glam::{Quat, Vec3};

/// SplitMix64 generator with uniform and Gaussian draws.
#[derive(Clone, Debug)]
pub struct SimRng {
    state: u64,
    spare_normal: Option<f64>,
}

impl SimRng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SimRng {
            state: seed ^ 0x6A09_E667_F3BC_C909,
            spare_normal: None,
        }
    }

    /// A generator derived from this one's seed and a stream number, independent of how
    /// many draws this one made (so adding a sensor does not change the others).
    pub fn fork(seed: u64, stream: u64) -> Self {
        let mut r = SimRng::new(seed.wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15)));
        r.next_u64();
        r
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[-limit, limit)`.
    pub fn symmetric(&mut self, limit: f64) -> f64 {
        (2.0 * self.unit() - 1.0) * limit
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.unit() < p
    }

    /// Standard normal (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = self.unit().max(f64::MIN_POSITIVE);
        let u2 = self.unit();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }

    /// A vector of three independent normals scaled by `sigma`.
    pub fn normal_vec3(&mut self, sigma: f32) -> Vec3 {
        Vec3::new(
            self.normal() as f32,
            self.normal() as f32,
            self.normal() as f32,
        ) * sigma
    }

    /// A rotation by independent uniform angles in `±limit` (radians) about X, Y and Z.
    pub fn rotation_within(&mut self, limit: f32) -> Quat {
        let l = f64::from(limit);
        Quat::from_euler(
            glam::EulerRot::XYZ,
            self.symmetric(l) as f32,
            self.symmetric(l) as f32,
            self.symmetric(l) as f32,
        )
    }

    /// A small random rotation whose rotation vector has independent N(0, sigma²) parts.
    pub fn small_rotation(&mut self, sigma: f32) -> Quat {
        Quat::from_scaled_axis(self.normal_vec3(sigma))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_roughly_normal() {
        let mut a = SimRng::new(7);
        let mut b = SimRng::new(7);
        assert_eq!(a.next_u64(), b.next_u64());
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| a.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        assert_ne!(SimRng::fork(1, 0).next_u64(), SimRng::fork(1, 1).next_u64());
    }
}
