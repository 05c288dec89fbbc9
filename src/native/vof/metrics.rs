//! Advection error metrics (docs/verification.md#interface-advection).

/// Shape error `E = sum |a_end - a_0| V / sum a_0 V` (uniform cells, so V
/// cancels). Returns 0 for an empty start field.
pub fn shape_error(a_end: &[f64], a_0: &[f64]) -> f64 {
    let den: f64 = a_0.iter().sum();
    if den == 0.0 {
        return 0.0;
    }
    a_end.iter().zip(a_0).map(|(a, b)| (a - b).abs()).sum::<f64>() / den
}

/// Unnormalised L1 error `sum |a_end - a_0| dA` over a 2-D grid of cell
/// area `cell_area` (Rider & Kothe 1998's single-vortex measure).
pub fn l1_error(a_end: &[f64], a_0: &[f64], cell_area: f64) -> f64 {
    a_end.iter().zip(a_0).map(|(a, b)| (a - b).abs()).sum::<f64>() * cell_area
}

/// Relative mass change `(sum a_end - sum a_0) / sum a_0` (0 for an empty
/// start field), summed pairwise to keep the round-off of the sum itself
/// well below 1e-14.
pub fn mass_change_rel(a_end: &[f64], a_0: &[f64]) -> f64 {
    let m0 = pairwise_sum(a_0);
    if m0 == 0.0 {
        return 0.0;
    }
    (pairwise_sum(a_end) - m0) / m0
}

/// Pairwise (cascade) summation, error O(log n) ulps (Higham 1993).
pub fn pairwise_sum(x: &[f64]) -> f64 {
    if x.len() <= 64 {
        x.iter().sum()
    } else {
        let (a, b) = x.split_at(x.len() / 2);
        pairwise_sum(a) + pairwise_sum(b)
    }
}

/// (min, max) of alpha; (inf, -inf) for an empty slice.
pub fn bounds(a: &[f64]) -> (f64, f64) {
    a.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}
