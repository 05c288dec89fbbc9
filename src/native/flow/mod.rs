//! The native flow solver of issue 7: incompressible two-fluid (metal / gas)
//! flow on the staggered MAC grid, projected with a variable-density pressure
//! Poisson equation. This version holds the pressure solver ([`poisson`]); the
//! momentum predictor and the projection step build on it.

pub mod poisson;

pub use poisson::{apply_operator, CoarseAveraging, PoissonSolver, Side, SolveStats};

/// Errors of the native flow solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowError {
    /// An array does not match the dimensions it is used with.
    #[error("{what}: expected length {expected}, got {got}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An input holds a NaN or an infinity (or a negative face coefficient).
    #[error("{what}: invalid value {value} at index {index}")]
    InvalidValue {
        /// Which array.
        what: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The entry.
        value: f64,
    },
    /// The solver set-up is inconsistent (zero dimension, unpaired periodic
    /// side, non-positive cell size).
    #[error("invalid solver set-up: {0}")]
    InvalidSetup(String),
    /// The iteration limit was reached before the relative residual fell to
    /// the requested tolerance; the pressure holds the last iterate.
    #[error("pressure solve not converged: relative residual {residual_rel:e} after {iterations} iterations (tolerance {tol_rel:e})")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached, `|b - A p|_2 / |b|_2`.
        residual_rel: f64,
        /// Requested relative tolerance.
        tol_rel: f64,
    },
}
