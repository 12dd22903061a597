//! The heading fit's weighted least squares: normal equations and their sparse solve.

use crate::skeleton::Joint;

/// Unknowns: per joint, the heading error's offset `a` and rate `b`
/// (`error(t) = a + b·t`, `t` seconds since the first frame).
pub(super) const UNKNOWNS: usize = 2 * Joint::COUNT;

/// Normal equations of the weighted least-squares fit, with exponential forgetting.
#[derive(Clone, Debug)]
pub(super) struct Normal {
    pub(super) m: Vec<f64>,
    pub(super) v: Vec<f64>,
    pub(super) solution: Vec<f64>,
    pub(super) scratch: Vec<f64>,
    /// No step taken yet.
    pub(super) fresh: bool,
}

impl Normal {
    pub(super) fn new() -> Self {
        Normal {
            m: vec![0.0; UNKNOWNS * UNKNOWNS],
            v: vec![0.0; UNKNOWNS],
            solution: vec![0.0; UNKNOWNS],
            scratch: vec![0.0; UNKNOWNS * UNKNOWNS],
            fresh: true,
        }
    }

    /// The fitted heading error of joint slot `i` at `age` seconds, `a + b·age` (a number,
    /// which over a long session may be past ±π).
    pub(super) fn error(&self, i: usize, age: f64) -> f64 {
        self.solution[2 * i] + self.solution[2 * i + 1] * age
    }

    /// One observation `Σ h_k · x_k ≈ y` with weight `w`.
    pub(super) fn add(&mut self, row: &[(usize, f64)], y: f64, w: f64) {
        if !(y.is_finite() && w.is_finite() && w > 0.0) {
            return;
        }
        for &(i, hi) in row {
            self.v[i] += w * hi * y;
            for &(j, hj) in row {
                self.m[i * UNKNOWNS + j] += w * hi * hj;
            }
        }
    }

    /// Forgets what was observed of unknown `c` without biasing the others: the system
    /// becomes what it is with `c` free (its Schur complement), then `c`'s row and
    /// column are cleared. Clearing them alone would leave each relative observation
    /// `x_c − x_p ≈ y` on the neighbour as `x_p ≈ −y`.
    pub(super) fn marginalise(&mut self, c: usize) {
        let d = self.m[c * UNKNOWNS + c];
        if d > 0.0 && d.is_finite() {
            let column: [f64; UNKNOWNS] = core::array::from_fn(|i| self.m[i * UNKNOWNS + c]);
            let vc = self.v[c];
            for (i, &mi) in column.iter().enumerate() {
                if mi == 0.0 || i == c {
                    continue;
                }
                self.v[i] -= mi * vc / d;
                for (j, &mj) in column.iter().enumerate() {
                    if mj != 0.0 && j != c {
                        self.m[i * UNKNOWNS + j] -= mi * mj / d;
                    }
                }
            }
        }
        self.v[c] = 0.0;
        for j in 0..UNKNOWNS {
            self.m[c * UNKNOWNS + j] = 0.0;
            self.m[j * UNKNOWNS + c] = 0.0;
        }
    }

    pub(super) fn forget(&mut self, keep: f64) {
        self.m.iter_mut().for_each(|x| *x *= keep);
        self.v.iter_mut().for_each(|x| *x *= keep);
    }

    /// Solves for the unknowns `active` (the others have no observations and stay 0: the
    /// system is block-diagonal between them); keeps the previous solution if the system
    /// is not positive definite.
    ///
    /// Symmetric Gaussian elimination (LDLᵀ) that visits only non-zero entries, in an
    /// order of least fill (each step eliminates the unknown with the fewest remaining
    /// neighbours). The constraints join each segment to one parent, so the system is a
    /// tree: leaves go first, nothing fills in, and a solve costs about as many products
    /// as the matrix has non-zeros (seventeen sensors: a few hundred, where a dense
    /// Cholesky took about 6500). Stale couplings from an earlier sensor layout are
    /// solved exactly all the same, with whatever fill they need. Every pivot is positive
    /// exactly when the system is positive definite, whatever the order.
    pub(super) fn solve(&mut self, active: &[usize]) {
        let n = active.len();
        if n == 0 || n > 64 {
            return;
        }
        let a = &mut self.scratch[..n * n];
        // Which entries are non-zero, per row, as bits over `active`'s positions.
        let mut pattern = [0u64; 64];
        for (r, &i) in active.iter().enumerate() {
            for (c, &j) in active.iter().enumerate() {
                let x = self.m[i * UNKNOWNS + j];
                a[r * n + c] = x;
                if x != 0.0 && r != c {
                    pattern[r] |= 1 << c;
                }
            }
        }
        let mut y: [f64; 64] = [0.0; 64];
        for (r, &i) in active.iter().enumerate() {
            y[r] = self.v[i];
        }
        let mut remaining: u64 = if n == 64 { u64::MAX } else { (1 << n) - 1 };
        let mut order = [0usize; 64];
        for slot in order.iter_mut().take(n) {
            // The remaining unknown with the fewest remaining neighbours (lowest first).
            let mut k = 0;
            let mut fewest = u32::MAX;
            let mut left = remaining;
            while left != 0 {
                let r = left.trailing_zeros() as usize;
                left &= left - 1;
                let degree = (pattern[r] & remaining).count_ones();
                if degree < fewest {
                    (k, fewest) = (r, degree);
                }
            }
            *slot = k;
            remaining &= !(1 << k);
            let d = a[k * n + k];
            if !(d > 0.0 && d.is_finite()) {
                return;
            }
            let neighbours = pattern[k] & remaining;
            let mut rows = neighbours;
            while rows != 0 {
                let i = rows.trailing_zeros() as usize;
                rows &= rows - 1;
                let f = a[i * n + k] / d;
                y[i] -= f * y[k];
                let mut cols = neighbours;
                while cols != 0 {
                    let j = cols.trailing_zeros() as usize;
                    cols &= cols - 1;
                    a[i * n + j] -= f * a[k * n + j];
                }
                // Fill: the neighbours of an eliminated unknown are now each other's.
                pattern[i] |= neighbours & !(1 << i);
            }
        }
        // Back substitution, last eliminated first: each unknown depends only on the
        // neighbours it had when it was eliminated, which were eliminated after it.
        let mut x = [0.0f64; 64];
        let mut done: u64 = 0;
        for &k in order[..n].iter().rev() {
            let mut sum = y[k];
            let mut cols = pattern[k] & done;
            while cols != 0 {
                let j = cols.trailing_zeros() as usize;
                cols &= cols - 1;
                sum -= a[k * n + j] * x[j];
            }
            x[k] = sum / a[k * n + k];
            done |= 1 << k;
        }
        if x[..n].iter().all(|x| x.is_finite()) {
            for (&i, &x) in active.iter().zip(&x[..n]) {
                self.solution[i] = x;
            }
        }
    }
}
