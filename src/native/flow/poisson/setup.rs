//! Set-up of the fine level: validation of the sides, face coefficients from
//! `beta = 1 / rho_f`, and the Dirichlet source of the fixed-pressure faces.

use super::level::Level;
use super::{check_len, Side};
use crate::native::flow::FlowError;

/// Check the set-up; the periodic directions and whether no side is Dirichlet.
pub(super) fn validate(dims: [usize; 3], cell_size: f64, sides: &[Side; 6]) -> Result<([bool; 3], bool), FlowError> {
    if dims.contains(&0) {
        return Err(FlowError::InvalidSetup(format!("zero dimension in {dims:?}")));
    }
    if !(cell_size.is_finite() && cell_size > 0.0) {
        return Err(FlowError::InvalidSetup(format!("cell size {cell_size} m")));
    }
    let dims_active = if dims[2] == 1 { 2 } else { 3 };
    let mut periodic = [false; 3];
    for d in 0..dims_active {
        let (lo, hi) = (sides[2 * d], sides[2 * d + 1]);
        match (lo, hi) {
            (Side::Periodic, Side::Periodic) => periodic[d] = true,
            (Side::Periodic, _) | (_, Side::Periodic) => {
                return Err(FlowError::InvalidSetup(format!("direction {d}: periodic side without its pair")))
            }
            _ => {}
        }
        for s in [lo, hi] {
            if let Side::FixedPressure(v) = s {
                if !v.is_finite() {
                    return Err(FlowError::InvalidSetup(format!("fixed pressure {v} Pa")));
                }
            }
        }
    }
    let singular = !sides[..2 * dims_active].iter().any(|s| matches!(s, Side::FixedPressure(_)));
    Ok((periodic, singular))
}

/// Fine-level face coefficients `beta / h^2` (Dirichlet faces `2 beta / h^2`,
/// walls 0).
pub(super) fn fill_fine(
    level: &mut Level,
    n: [usize; 3],
    h: f64,
    sides: &[Side; 6],
    bx: &[f64],
    by: &[f64],
    bz: &[f64],
) -> Result<(), FlowError> {
    let [nx, ny, nz] = n;
    let two_d = nz == 1;
    check_len("beta_x", bx.len(), (nx + 1) * ny * nz)?;
    check_len("beta_y", by.len(), nx * (ny + 1) * nz)?;
    let zlen = nx * ny * (nz + 1);
    if !(bz.len() == zlen || (two_d && bz.is_empty())) {
        return Err(FlowError::SizeMismatch { what: "beta_z", expected: zlen, got: bz.len() });
    }
    for (what, a) in [("beta_x", bx), ("beta_y", by), ("beta_z", bz)] {
        if let Some((index, &value)) = a.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
            return Err(FlowError::InvalidValue { what, index, value });
        }
    }
    let s = 1.0 / (h * h);
    // Boundary face coefficient for `side`.
    let boundary = |side: Side, beta: f64| match side {
        Side::Wall => 0.0,
        Side::FixedPressure(_) => 2.0 * beta * s,
        Side::Periodic => beta * s,
    };
    for k in 0..nz {
        for j in 0..ny {
            let row = (nx + 1) * (j + ny * k);
            for i in 1..nx {
                level.cx[row + i] = bx[row + i] * s;
            }
            level.cx[row] = boundary(sides[0], bx[row]);
            level.cx[row + nx] = boundary(sides[1], bx[row + nx]);
        }
        for i in 0..nx {
            let col = i + nx * (ny + 1) * k;
            for j in 1..ny {
                level.cy[col + nx * j] = by[col + nx * j] * s;
            }
            level.cy[col] = boundary(sides[2], by[col]);
            level.cy[col + nx * ny] = boundary(sides[3], by[col + nx * ny]);
        }
    }
    if two_d {
        level.cz.fill(0.0);
    } else {
        let plane = nx * ny;
        for k in 1..nz {
            for q in 0..plane {
                level.cz[q + plane * k] = bz[q + plane * k] * s;
            }
        }
        for q in 0..plane {
            level.cz[q] = boundary(sides[4], bz[q]);
            level.cz[q + plane * nz] = boundary(sides[5], bz[q + plane * nz]);
        }
    }
    level.finish();
    Ok(())
}

/// Number of faces on box side `side` (0..6 as `[x-, x+, y-, y+, z-, z+]`)
/// and the index of the face of cell (i, j, k) on it: x sides `j + ny k`,
/// y sides `i + nx k`, z sides `i + nx j`.
pub(super) fn side_faces(n: [usize; 3], side: usize) -> usize {
    match side / 2 {
        0 => n[1] * n[2],
        1 => n[0] * n[2],
        _ => n[0] * n[1],
    }
}

/// Dirichlet value of face `t` on side `side`.
#[inline]
pub(super) fn boundary_value(sides: &[Side; 6], values: &[Option<Vec<f64>>; 6], side: usize, t: usize) -> f64 {
    match (&values[side], sides[side]) {
        (Some(v), _) => v[t],
        (None, Side::FixedPressure(pb)) => pb,
        _ => 0.0,
    }
}

/// `source = sum_b c_b p_b` over the Dirichlet faces of each cell, from the
/// fine-level boundary coefficients (`2 beta / h^2` there, 0 on walls).
pub(super) fn dirichlet_source(level: &Level, sides: &[Side; 6], values: &[Option<Vec<f64>>; 6], source: &mut [f64]) {
    let [nx, ny, nz] = level.n;
    source.fill(0.0);
    let fixed = |s: usize| matches!(sides[s], Side::FixedPressure(_)) && (s < 4 || nz > 1);
    for k in 0..nz {
        for j in 0..ny {
            let row = (nx + 1) * (j + ny * k);
            let c0 = nx * (j + ny * k);
            if fixed(0) {
                source[c0] += level.cx[row] * boundary_value(sides, values, 0, j + ny * k);
            }
            if fixed(1) {
                source[c0 + nx - 1] += level.cx[row + nx] * boundary_value(sides, values, 1, j + ny * k);
            }
        }
        for i in 0..nx {
            let col = i + nx * (ny + 1) * k;
            let c0 = i + nx * ny * k;
            if fixed(2) {
                source[c0] += level.cy[col] * boundary_value(sides, values, 2, i + nx * k);
            }
            if fixed(3) {
                source[c0 + nx * (ny - 1)] += level.cy[col + nx * ny] * boundary_value(sides, values, 3, i + nx * k);
            }
        }
    }
    let plane = nx * ny;
    for q in 0..plane {
        if fixed(4) {
            source[q] += level.cz[q] * boundary_value(sides, values, 4, q);
        }
        if fixed(5) {
            source[q + plane * (nz - 1)] += level.cz[q + plane * nz] * boundary_value(sides, values, 5, q);
        }
    }
}
