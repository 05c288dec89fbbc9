//! Interface normals from the volume fraction.
//!
//! Youngs (1982, "Time-dependent multi-material flow with large fluid
//! distortion", in Numerical Methods for Fluid Dynamics, Academic Press,
//! pp. 273-285): the gradient of alpha at the four corners of a cell by
//! 2 x 2 differences, averaged, which is the 1-2-1 weighted 3 x 3 stencil
//! below. The normal points out of the metal (`n = -grad alpha`) and is
//! scaled to `|n_x| + |n_y| = 1`, the form the cut-area formulas of
//! Scardovelli & Zaleski (2000, J. Comput. Phys. 164:228) take.

use super::velocity::Boundary;
use crate::mesh::Grid;

/// Alpha with one ghost layer around a 2-D grid: stride `nx + 2`, cell
/// (i, j) at `(i + 1) + (nx + 2) (j + 1)`. Ghosts wrap for periodic boxes and
/// copy the nearest cell (zero gradient) for walls.
#[derive(Debug, Clone, Default)]
pub struct Padded {
    /// The padded values.
    pub a: Vec<f64>,
    /// Row stride, `nx + 2`.
    pub stride: usize,
}

impl Padded {
    /// Fill from `alpha` (2-D, `nz = 1`).
    pub fn fill(&mut self, grid: &Grid, alpha: &[f64], boundary: Boundary) {
        let (nx, ny) = (grid.nx, grid.ny);
        let s = nx + 2;
        self.stride = s;
        self.a.resize(s * (ny + 2), 0.0);
        for j in 0..ny {
            let row = &alpha[nx * j..nx * (j + 1)];
            self.a[s * (j + 1) + 1..s * (j + 1) + 1 + nx].copy_from_slice(row);
            let (lo, hi) = match boundary {
                Boundary::Periodic => (row[nx - 1], row[0]),
                Boundary::Closed => (row[0], row[nx - 1]),
            };
            self.a[s * (j + 1)] = lo;
            self.a[s * (j + 1) + nx + 1] = hi;
        }
        let (src_lo, src_hi) = match boundary {
            Boundary::Periodic => (ny, 1),
            Boundary::Closed => (1, ny),
        };
        self.a.copy_within(s * src_lo..s * (src_lo + 1), 0);
        self.a.copy_within(s * src_hi..s * (src_hi + 1), s * (ny + 1));
    }

    /// Value at padded position `p`.
    #[inline(always)]
    pub fn at(&self, p: usize) -> f64 {
        self.a[p]
    }
}

/// Youngs normal at padded position `p` (cell centre), scaled to
/// `|n_x| + |n_y| = 1`, pointing out of the metal; `[0, 0]` where the
/// stencil is flat.
#[inline]
pub fn youngs(pad: &Padded, p: usize) -> [f64; 2] {
    let s = pad.stride;
    let a = &pad.a;
    let (sw, so, se) = (a[p - s - 1], a[p - s], a[p - s + 1]);
    let (w, e) = (a[p - 1], a[p + 1]);
    let (nw, no, ne) = (a[p + s - 1], a[p + s], a[p + s + 1]);
    let gx = (ne + 2.0 * e + se) - (nw + 2.0 * w + sw);
    let gy = (nw + 2.0 * no + ne) - (sw + 2.0 * so + se);
    let norm = gx.abs() + gy.abs();
    if norm <= 1e-300 {
        [0.0, 0.0]
    } else {
        [-gx / norm, -gy / norm]
    }
}

/// The interface normal of cell (i, j) of a 2-D field (Youngs), as a unit
/// vector pointing out of the metal; `[0, 0]` where alpha is locally flat.
/// For the surface-tension and laser code.
pub fn interface_normal(grid: &Grid, alpha: &[f64], boundary: Boundary, i: usize, j: usize) -> [f64; 2] {
    let (nx, ny) = (grid.nx, grid.ny);
    let get = |ii: isize, jj: isize| -> f64 {
        let (ii, jj) = match boundary {
            Boundary::Periodic => (ii.rem_euclid(nx as isize) as usize, jj.rem_euclid(ny as isize) as usize),
            Boundary::Closed => (ii.clamp(0, nx as isize - 1) as usize, jj.clamp(0, ny as isize - 1) as usize),
        };
        alpha[ii + nx * jj]
    };
    let (i, j) = (i as isize, j as isize);
    let gx = (get(i + 1, j + 1) + 2.0 * get(i + 1, j) + get(i + 1, j - 1))
        - (get(i - 1, j + 1) + 2.0 * get(i - 1, j) + get(i - 1, j - 1));
    let gy = (get(i - 1, j + 1) + 2.0 * get(i, j + 1) + get(i + 1, j + 1))
        - (get(i - 1, j - 1) + 2.0 * get(i, j - 1) + get(i + 1, j - 1));
    let norm = gx.hypot(gy);
    if norm <= 1e-300 {
        [0.0, 0.0]
    } else {
        [-gx / norm, -gy / norm]
    }
}

/// How PLIC computes its interface normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NormalMethod {
    /// Youngs' 3 x 3 gradient (first order for curved and straight lines).
    Youngs,
    /// ELVIRA (Pilliod & Puckett 2004, J. Comput. Phys. 199:465): of the six
    /// slopes from backward/central/forward differences of the 3 x 3 block's
    /// column and row sums, plus Youngs', the one whose line (through the
    /// centre cell's fraction) best reproduces the block's fractions in the
    /// least-squares sense. Reproduces straight lines exactly (second order).
    #[default]
    Elvira,
}

/// ELVIRA normal at padded position `p` with centre fraction `f`, scaled to
/// `|n_x| + |n_y| = 1`, out of the metal (Pilliod & Puckett 2004, section 3).
pub fn elvira(pad: &Padded, p: usize, f: f64) -> [f64; 2] {
    let ny = youngs(pad, p);
    if ny[0] == 0.0 && ny[1] == 0.0 {
        return ny;
    }
    let s = pad.stride;
    let a = &pad.a;
    let v = |di: isize, dj: isize| a[(p as isize + di + dj * s as isize) as usize];
    // Column sums (heights along y) at di = -1, 0, 1 and row sums (along x).
    let col = |di: isize| v(di, -1) + v(di, 0) + v(di, 1);
    let row = |dj: isize| v(-1, dj) + v(0, dj) + v(1, dj);
    let (c_m, c_0, c_p) = (col(-1), col(0), col(1));
    let (r_m, r_0, r_p) = (row(-1), row(0), row(1));
    let mut cands = [[0.0f64; 2]; 7];
    cands[0] = ny;
    // y = m x + b: normal +-(-m, 1); x = m y + b: normal +-(1, -m).
    let slopes_y = [0.5 * (c_p - c_m), c_p - c_0, c_0 - c_m];
    let slopes_x = [0.5 * (r_p - r_m), r_p - r_0, r_0 - r_m];
    for (k, m) in slopes_y.iter().enumerate() {
        cands[1 + k] = [-m, 1.0];
    }
    for (k, m) in slopes_x.iter().enumerate() {
        cands[4 + k] = [1.0, -m];
    }
    // Try the likeliest winner first (central heights across the interface)
    // so the early exit below prunes the others sooner.
    if ny[1].abs() >= ny[0].abs() {
        cands.swap(0, 1);
    } else {
        cands.swap(0, 4);
    }
    let mut best = ny;
    let mut best_err = f64::INFINITY;
    for c in cands.iter_mut() {
        let norm = c[0].abs() + c[1].abs();
        let mut n = [c[0] / norm, c[1] / norm];
        if n[0] * ny[0] + n[1] * ny[1] < 0.0 {
            n = [-n[0], -n[1]];
        }
        let al = super::plic::cell_alpha(n, f);
        let mut err = 0.0;
        // The eight neighbours; stop as soon as this candidate is worse.
        for (di, dj) in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)] {
            let (x0, y0) = (di as f64, dj as f64);
            let pred = super::plic::rect_area(n, al, x0, x0 + 1.0, y0, y0 + 1.0);
            let d = pred - v(di, dj);
            err += d * d;
            if err >= best_err {
                break;
            }
        }
        if err < best_err {
            best_err = err;
            best = n;
        }
    }
    best
}
