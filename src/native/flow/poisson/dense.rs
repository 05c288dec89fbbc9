//! Direct solve on the coarsest level: dense Cholesky factorisation of the
//! (at most a few hundred cells) coarse operator, refactored on every
//! coefficient update. The singular all-Neumann operator is made definite by
//! adding `alpha * 1 1^T` (alpha = mean diagonal / cells): for a right-hand
//! side of zero sum the solution is the mean-zero solution of the original
//! system, since `1^T x = 0` then follows from `1^T b = 0`.

use super::level::Level;

/// Cholesky factor `L` (lower triangle, row-major) of the coarsest operator.
#[derive(Debug, Clone, Default)]
pub(super) struct Dense {
    n: usize,
    l: Vec<f64>,
    y: Vec<f64>,
    e: Vec<f64>,
    col: Vec<f64>,
}

impl Dense {
    /// Buffers for a coarsest level of `n` cells.
    pub fn new(n: usize) -> Dense {
        Dense { n, l: vec![0.0; n * n], y: vec![0.0; n], e: vec![0.0; n], col: vec![0.0; n] }
    }

    /// Factor `M` of `level` (plus the rank-one fix when `singular`), reusing
    /// the buffers.
    pub fn factor(&mut self, level: &Level, singular: bool) {
        let n = self.n;
        debug_assert_eq!(n, level.cells());
        let (a, e, col) = (&mut self.l, &mut self.e, &mut self.col);
        // Column c of M, built by applying M to the unit vector e_c.
        for c in 0..n {
            e[c] = 1.0;
            level.apply(e, col);
            e[c] = 0.0;
            for (r, v) in col.iter().enumerate() {
                a[r * n + c] = *v;
            }
        }
        if singular {
            let mean_diag = (0..n).map(|c| a[c * n + c]).sum::<f64>() / n as f64;
            let alpha = mean_diag / n as f64;
            a.iter_mut().for_each(|v| *v += alpha);
        }
        // A cell without any coupling gets a unit row (its right-hand side is 0).
        for c in 0..n {
            if a[c * n + c] <= 0.0 {
                a[c * n + c] = 1.0;
            }
        }
        for j in 0..n {
            let mut d = a[j * n + j];
            for k in 0..j {
                d -= a[j * n + k] * a[j * n + k];
            }
            // Positive by construction (SPD); guard round-off on a near-singular factor.
            let d = d.max(f64::MIN_POSITIVE).sqrt();
            a[j * n + j] = d;
            for i in j + 1..n {
                let mut s = a[i * n + j];
                for k in 0..j {
                    s -= a[i * n + k] * a[j * n + k];
                }
                a[i * n + j] = s / d;
            }
        }
    }

    /// `x = M^-1 b`.
    pub fn solve(&mut self, b: &[f64], x: &mut [f64]) {
        let n = self.n;
        let l = &self.l;
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i * n + k] * self.y[k];
            }
            self.y[i] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = self.y[i];
            for k in i + 1..n {
                s -= l[k * n + i] * x[k];
            }
            x[i] = s / l[i * n + i];
        }
    }
}
