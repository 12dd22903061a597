//! Second-order Butterworth low-pass filters over a few channels, as the VQF-class filter uses.
//!
//! A filter is described by a time constant `tau` (s): its cutoff is `f_c = √2 / (2π·tau)`,
//! designed with the bilinear transform (frequency pre-warped) for a sampling interval `dt`.
//! Until `tau` seconds of input have been seen, the output is the running mean of the input and
//! the filter then starts in steady state at that mean, so the first samples do not dominate.

/// Coefficients of one second-order section (`a0 = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Coeffs {
    b: [f64; 3],
    a: [f64; 2],
}

impl Coeffs {
    /// Butterworth low-pass for time constant `tau` at sampling interval `dt` (both in s).
    pub(crate) fn butterworth(tau: f64, dt: f64) -> Self {
        let fc = core::f64::consts::SQRT_2 / (core::f64::consts::TAU * tau);
        // Pre-warped analogue frequency; clamp so a cutoff beyond Nyquist stays stable.
        let c = (core::f64::consts::PI * (fc * dt).min(0.49)).tan();
        let c2 = c * c;
        let d = c2 + core::f64::consts::SQRT_2 * c + 1.0;
        let b0 = c2 / d;
        Coeffs {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (c2 - 1.0) / d,
                (1.0 - core::f64::consts::SQRT_2 * c + c2) / d,
            ],
        }
    }
}

/// An `N`-channel low-pass filter (transposed direct form II) with mean-based start-up.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lowpass<const N: usize> {
    coeffs: Coeffs,
    tau: f64,
    state: [[f64; 2]; N],
    /// Start-up: sum of inputs and the time they cover; `None` once running.
    warmup: Option<([f64; N], u32, f64)>,
    out: [f64; N],
}

impl<const N: usize> Lowpass<N> {
    /// A filter with time constant `tau` for sampling interval `dt`.
    pub(crate) fn new(tau: f64, dt: f64) -> Self {
        Lowpass {
            coeffs: Coeffs::butterworth(tau, dt),
            tau,
            state: [[0.0; 2]; N],
            warmup: Some(([0.0; N], 0, 0.0)),
            out: [0.0; N],
        }
    }

    /// Redesigns for a new sampling interval, continuing from the current output.
    pub(crate) fn set_dt(&mut self, dt: f64) {
        self.coeffs = Coeffs::butterworth(self.tau, dt);
        if self.warmup.is_none() {
            self.settle(self.out);
        }
    }

    /// Starts again from the mean of the next inputs, as a new filter does (after its
    /// input jumped: what it holds is no longer what comes in).
    pub(crate) fn restart(&mut self) {
        self.warmup = Some(([0.0; N], 0, 0.0));
    }

    /// The most recent output.
    #[inline]
    pub(crate) fn output(&self) -> [f64; N] {
        self.out
    }

    /// Puts the filter in steady state with output `y`.
    fn settle(&mut self, y: [f64; N]) {
        let Coeffs { b, a } = self.coeffs;
        for (s, &y) in self.state.iter_mut().zip(&y) {
            *s = [y * (1.0 - b[0]), y * (b[2] - a[1])];
        }
        self.out = y;
    }

    /// Filters one input sample taken `dt` after the previous one, returns the output.
    #[inline]
    pub(crate) fn step(&mut self, x: [f64; N], dt: f64) -> [f64; N] {
        if let Some((sum, count, elapsed)) = &mut self.warmup {
            *count += 1;
            *elapsed += dt;
            let mut mean = [0.0; N];
            for ((sum, mean), &x) in sum.iter_mut().zip(&mut mean).zip(&x) {
                *sum += x;
                *mean = *sum / f64::from(*count);
            }
            if *elapsed >= self.tau {
                self.warmup = None;
                self.settle(mean);
            }
            self.out = mean;
            return mean;
        }
        let Coeffs { b, a } = self.coeffs;
        for ((state, out), &x) in self.state.iter_mut().zip(&mut self.out).zip(&x) {
            let [s0, s1] = *state;
            let y = b[0] * x + s0;
            *state = [b[1] * x - a[0] * y + s1, b[2] * x - a[1] * y];
            *out = y;
        }
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_dc_and_starts_from_the_mean() {
        let dt = 0.01;
        let mut lp = Lowpass::<2>::new(0.5, dt);
        // Start-up averages: after 0.5 s of alternating 0/2 the output sits at 1.
        for i in 0..50 {
            lp.step([if i % 2 == 0 { 0.0 } else { 2.0 }, 5.0], dt);
        }
        assert!((lp.output()[0] - 1.0).abs() < 1e-12);
        for _ in 0..500 {
            lp.step([1.0, 5.0], dt);
        }
        assert!((lp.output()[0] - 1.0).abs() < 1e-9 && (lp.output()[1] - 5.0).abs() < 1e-9);
    }

    #[test]
    fn attenuates_above_cutoff() {
        // tau = 1 s → f_c ≈ 0.225 Hz; a 5 Hz sine is attenuated by about (5/0.225)² ≈ 500.
        let dt = 0.002;
        let mut lp = Lowpass::<1>::new(1.0, dt);
        lp.step([0.0], 1.0);
        let mut peak: f64 = 0.0;
        for i in 0..20_000 {
            let t = f64::from(i) * dt;
            let y = lp.step([(core::f64::consts::TAU * 5.0 * t).sin()], dt)[0];
            if i > 10_000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(peak < 0.004, "peak {peak}");
    }
}
