//! Grid convergence arithmetic: the observed order of accuracy from three
//! grids, Richardson extrapolation and Roache's grid convergence index.
//!
//! Sources: P. J. Roache, "Perspective: a method for uniform reporting of
//! grid refinement studies", J. Fluids Eng. 116 (1994) 405-413, and
//! *Verification and Validation in Computational Science and Engineering*
//! (Hermosa, 1998); I. B. Celik, U. Ghia, P. J. Roache, C. J. Freitas,
//! H. Coleman, P. E. Raad, "Procedure for estimation and reporting of
//! uncertainty due to discretization in CFD applications", J. Fluids Eng.
//! 130 (2008) 078001 (the five-step procedure used here, with its fixed-point
//! iteration for a non-constant refinement ratio).
//!
//! With cell sizes `h1 < h2 < h3` (fine to coarse), values `phi1, phi2,
//! phi3`, ratios `r21 = h2 / h1`, `r32 = h3 / h2`, differences
//! `e21 = phi2 - phi1`, `e32 = phi3 - phi2` and `s = sign(e32 / e21)`:
//!
//! ```text
//! p      = | ln|e32 / e21| + q(p) | / ln r21,   q(p) = ln((r21^p - s) / (r32^p - s))
//! phi_ext = (r21^p phi1 - phi2) / (r21^p - 1)
//! e_a21   = |(phi1 - phi2) / phi1|,   e_ext21 = |(phi_ext - phi1) / phi_ext|
//! GCI_fine21 = 1.25 e_a21 / (r21^p - 1)   (Roache's safety factor 1.25 for three grids)
//! ```
//! For a constant ratio `q = 0` and `p = ln|e32/e21| / ln r`
//! (docs/verification.md#grid-convergence-gci). `s < 0` is oscillatory convergence: the formulas still
//! give a number, but Celik et al. warn it is not an asymptotic-range estimate,
//! so the result says so.

use serde::Serialize;

/// Roache's safety factor for a study of three or more grids.
pub const SAFETY_FACTOR: f64 = 1.25;

/// Iterations of the fixed point for `p` before it is called not converged.
const MAX_ITERATIONS: usize = 200;

/// Why three grid values could not be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GciError {
    #[error("cell sizes must be finite, positive and strictly increasing fine to coarse; got {0:?}")]
    NotRefined([f64; 3]),
    #[error("values must be finite; got {0:?}")]
    NotFinite([f64; 3]),
}

/// How the three values behave as the grid is refined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// Both differences have the same sign: the usual case, the estimate holds.
    Monotone,
    /// The differences change sign (`s < 0`); order and GCI are indicative only.
    Oscillatory,
    /// The two finer values are equal (to round-off) but the coarse one is
    /// not: no order can be observed; the fine pair is taken as converged.
    FinePairEqual,
    /// All three values are equal: converged to the resolution of the metric.
    Constant,
    /// The fixed-point iteration for `p` did not settle or gave `p <= 0`
    /// (the differences grow as the grid is refined).
    NoOrder,
}

/// The analysis of one triplet of grids (fine, medium, coarse).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThreeGrid {
    /// Cell sizes fine to coarse, m (or any unit: only ratios enter).
    pub h: [f64; 3],
    /// Values fine to coarse.
    pub values: [f64; 3],
    pub r21: f64,
    pub r32: f64,
    pub behaviour: Behaviour,
    /// Observed order `p`; `None` when it cannot be observed.
    pub observed_order: Option<f64>,
    /// Richardson-extrapolated value `phi_ext21`.
    pub extrapolated: Option<f64>,
    /// Approximate relative error of the fine grid `e_a21`.
    pub approximate_relative_error: f64,
    /// Extrapolated relative error `e_ext21`.
    pub extrapolated_relative_error: Option<f64>,
    /// Fine-grid convergence index `GCI_fine21` (a fraction: 0.022 is 2.2 %).
    pub gci: Option<f64>,
    /// `GCI_fine32` of the medium grid.
    pub gci_medium: Option<f64>,
    /// Roache's asymptotic-range check `GCI32 / (r21^p GCI21)`; near 1 when
    /// the grids are in the asymptotic range.
    pub asymptotic_ratio: Option<f64>,
    /// Iterations the fixed point for `p` took.
    pub iterations: usize,
}

/// Observed order, extrapolated value and GCI from three grids, fine to
/// coarse (Celik et al. 2008, steps 1-5).
pub fn three_grid(h: [f64; 3], phi: [f64; 3]) -> Result<ThreeGrid, GciError> {
    if !(h.iter().all(|x| x.is_finite() && *x > 0.0) && h[0] < h[1] && h[1] < h[2]) {
        return Err(GciError::NotRefined(h));
    }
    if !phi.iter().all(|x| x.is_finite()) {
        return Err(GciError::NotFinite(phi));
    }
    let (r21, r32) = (h[1] / h[0], h[2] / h[1]);
    let e21 = phi[1] - phi[0];
    let e32 = phi[2] - phi[1];
    let scale = phi.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(f64::MIN_POSITIVE);
    let tiny = 1e-13 * scale;
    let e_a21 = if phi[0] != 0.0 { (e21 / phi[0]).abs() } else { e21.abs() };
    let mut out = ThreeGrid {
        h,
        values: phi,
        r21,
        r32,
        behaviour: Behaviour::NoOrder,
        observed_order: None,
        extrapolated: None,
        approximate_relative_error: e_a21,
        extrapolated_relative_error: None,
        gci: None,
        gci_medium: None,
        asymptotic_ratio: None,
        iterations: 0,
    };
    if e21.abs() <= tiny {
        out.behaviour = if e32.abs() <= tiny { Behaviour::Constant } else { Behaviour::FinePairEqual };
        out.extrapolated = Some(phi[0]);
        out.extrapolated_relative_error = Some(0.0);
        out.gci = Some(0.0);
        return Ok(out);
    }
    if e32.abs() <= tiny {
        // The coarse pair agrees but the fine one moved: no order.
        return Ok(out);
    }
    let s = (e32 / e21).signum();
    let ln_ratio = (e32 / e21).abs().ln();
    let ln_r21 = r21.ln();
    let q = |p: f64| ((r21.powf(p) - s) / (r32.powf(p) - s)).ln();
    let mut p = (ln_ratio / ln_r21).abs();
    let mut settled = false;
    for it in 1..=MAX_ITERATIONS {
        out.iterations = it;
        let next = ((ln_ratio + q(p)) / ln_r21).abs();
        if !next.is_finite() {
            break;
        }
        if (next - p).abs() <= 1e-12 * next.max(1.0) {
            p = next;
            settled = true;
            break;
        }
        p = next;
    }
    // The iteration gives |.|, so p >= 0; a negative order shows as
    // differences growing on refinement (|e21| > |e32| at equal ratios).
    let growing = ln_ratio + q(p) < 0.0;
    if !settled || p.is_nan() || p <= 1e-9 || growing {
        return Ok(out);
    }
    out.behaviour = if s > 0.0 { Behaviour::Monotone } else { Behaviour::Oscillatory };
    out.observed_order = Some(p);
    let rp21 = r21.powf(p);
    let rp32 = r32.powf(p);
    let ext = (rp21 * phi[0] - phi[1]) / (rp21 - 1.0);
    out.extrapolated = Some(ext);
    out.extrapolated_relative_error =
        Some(if ext != 0.0 { ((ext - phi[0]) / ext).abs() } else { (ext - phi[0]).abs() });
    let gci21 = SAFETY_FACTOR * e_a21 / (rp21 - 1.0);
    out.gci = Some(gci21);
    let e_a32 = if phi[1] != 0.0 { (e32 / phi[1]).abs() } else { e32.abs() };
    let gci32 = SAFETY_FACTOR * e_a32 / (rp32 - 1.0);
    out.gci_medium = Some(gci32);
    if gci21 > 0.0 {
        out.asymptotic_ratio = Some(gci32 / (rp21 * gci21));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f(h) = 1 + h^2 on h = 1, 2, 4 (constant ratio 2). By hand:
    /// e21 = 5 - 2 = 3, e32 = 17 - 5 = 12, p = ln(12/3)/ln 2 = 2,
    /// phi_ext = (4 * 2 - 5) / 3 = 1, e_a21 = 3/2, GCI = 1.25 * 1.5 / 3 = 0.625,
    /// GCI32 = 1.25 * (12/5) / 3 = 1.0, asymptotic ratio = 1.0 / (4 * 0.625) = 0.4.
    #[test]
    fn constant_ratio_by_hand() {
        let r = three_grid([1.0, 2.0, 4.0], [2.0, 5.0, 17.0]).expect("valid");
        assert_eq!(r.behaviour, Behaviour::Monotone);
        assert!((r.observed_order.expect("p") - 2.0).abs() < 1e-12);
        assert!((r.extrapolated.expect("ext") - 1.0).abs() < 1e-12);
        assert!((r.gci.expect("gci") - 0.625).abs() < 1e-12);
        assert!((r.gci_medium.expect("gci32") - 1.0).abs() < 1e-12);
        assert!((r.asymptotic_ratio.expect("ratio") - 0.4).abs() < 1e-12);
    }

    #[test]
    fn refuses_unordered_grids_and_nan() {
        assert!(matches!(three_grid([2.0, 1.0, 4.0], [1.0, 2.0, 3.0]), Err(GciError::NotRefined(_))));
        assert!(matches!(three_grid([1.0, 2.0, 4.0], [1.0, f64::NAN, 3.0]), Err(GciError::NotFinite(_))));
    }

    #[test]
    fn equal_values_are_converged_and_diverging_values_have_no_order() {
        let c = three_grid([1.0, 2.0, 4.0], [3.0, 3.0, 3.0]).expect("valid");
        assert_eq!(c.behaviour, Behaviour::Constant);
        assert_eq!(c.gci, Some(0.0));
        // Differences growing as h falls: 1, then 4.
        let d = three_grid([1.0, 2.0, 4.0], [10.0, 6.0, 5.0]).expect("valid");
        assert_eq!(d.behaviour, Behaviour::NoOrder);
        assert_eq!(d.observed_order, None);
    }

    #[test]
    fn oscillatory_is_flagged() {
        let o = three_grid([1.0, 2.0, 4.0], [1.0, 1.1, 0.7]).expect("valid");
        assert_eq!(o.behaviour, Behaviour::Oscillatory);
        assert!((o.observed_order.expect("p") - 2.0).abs() < 1e-12);
    }
}
