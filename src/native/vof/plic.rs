//! Geometric PLIC: line/cell cut geometry and operator-split conservative
//! advection (Weymouth & Yue 2010, J. Comput. Phys. 229:2853).
//!
//! Cut geometry, in unit-cell coordinates with the metal on
//! `n1 x + n2 y <= alpha_l`: Scardovelli & Zaleski (2000, J. Comput. Phys.
//! 164:228, eqs. 2.7-2.10 for the 2-D area and its inverse), reflected so
//! both normal components are non-negative and folded about the half-volume.
//!
//! Split step (Weymouth & Yue 2010, eq. 11): per sweep in direction d,
//! `a <- a - (F_{d+} - F_{d-}) + c_c (C_{d+} - C_{d-})`, where `F` are the
//! geometric fluxes of the reconstruction of the current `a` (volume per cell
//! volume leaving through each face in the step), `C = u dt / h` the face
//! Courant numbers and `c_c = 1` if alpha at the start of the step exceeds
//! 1/2, else 0. Because `c_c` is frozen over the sweeps and the field is
//! discretely divergence-free, the `c_c` terms cancel cell by cell over a full
//! step, so mass is conserved to round-off; for `|C| <= 1/2` the update stays
//! in [0, 1] (their section 3). The sweep order alternates every step
//! (Strang-like).

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the grid layout

use super::normals::{elvira, youngs, NormalMethod, Padded};
use super::velocity::{Boundary, FaceView};
use crate::mesh::Grid;

/// Fraction of the unit square with `m1 x + m2 y <= alpha` for `m1, m2 >= 0`
/// (Scardovelli & Zaleski 2000, eq. 2.7, folded about the half-volume).
#[inline]
pub fn line_fraction(m1: f64, m2: f64, alpha: f64) -> f64 {
    let s = m1 + m2;
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= s {
        return 1.0;
    }
    let (a, b) = if m1 < m2 { (m1, m2) } else { (m2, m1) };
    let (al, flip) = if alpha > 0.5 * s { (s - alpha, true) } else { (alpha, false) };
    let f = if al <= a { al * al / (2.0 * a * b) } else { (al - 0.5 * a) / b };
    if flip {
        1.0 - f
    } else {
        f
    }
}

/// Inverse of [`line_fraction`]: the `alpha` at which the unit square holds
/// `f` (Scardovelli & Zaleski 2000, eq. 2.10). Requires `m1 + m2 > 0`.
#[inline]
pub fn line_alpha(m1: f64, m2: f64, f: f64) -> f64 {
    let s = m1 + m2;
    let (a, b) = if m1 < m2 { (m1, m2) } else { (m2, m1) };
    let (g, flip) = if f > 0.5 { (1.0 - f, true) } else { (f, false) };
    let g = g.max(0.0);
    let al = if 2.0 * g * b <= a { (2.0 * g * a * b).sqrt() } else { g * b + 0.5 * a };
    if flip {
        s - al
    } else {
        al
    }
}

/// Area of `{n1 x + n2 y <= alpha} ∩ [x0, x1] x [y0, y1]` for any signs of
/// the normal (reflection of Scardovelli & Zaleski 2000, section 2).
#[inline]
pub fn rect_area(n: [f64; 2], alpha: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let (c1, c2) = (x1 - x0, y1 - y0);
    let mut al = alpha - n[0] * x0 - n[1] * y0;
    let (mut m1, mut m2) = (n[0] * c1, n[1] * c2);
    if m1 < 0.0 {
        al -= m1;
        m1 = -m1;
    }
    if m2 < 0.0 {
        al -= m2;
        m2 = -m2;
    }
    if m1 + m2 <= 0.0 {
        return if al >= 0.0 { c1 * c2 } else { 0.0 };
    }
    c1 * c2 * line_fraction(m1, m2, al)
}

/// The line constant of a unit cell holding `f` with normal `n`
/// (`|n1| + |n2| = 1`): the metal is `n1 x + n2 y <= alpha_l`, x, y in [0, 1].
#[inline]
pub fn cell_alpha(n: [f64; 2], f: f64) -> f64 {
    line_alpha(n[0].abs(), n[1].abs(), f) + n[0].min(0.0) + n[1].min(0.0)
}

/// The cut geometry of one 2-D cell for later surface-tension and laser code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutGeometry {
    /// Unit normal out of the metal.
    pub normal: [f64; 2],
    /// Interface length inside the cell, in cell edges (multiply by h; in 3-D
    /// terms, the interface area per unit depth).
    pub interface_length: f64,
    /// Centroid of the metal part, in unit-cell coordinates from the cell's
    /// lower-left corner (multiply by h and add the corner for metres).
    pub metal_centroid: [f64; 2],
    /// Centroid (midpoint) of the interface segment, unit-cell coordinates.
    pub interface_centroid: [f64; 2],
}

/// The PLIC polygon `{n . x <= alpha_l} ∩ [0, 1]^2` by clipping the unit
/// square (Sutherland-Hodgman), at most 5 vertices; returns the count.
fn clip_unit_square(n: [f64; 2], al: f64, out: &mut [[f64; 2]; 6]) -> usize {
    let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let phi = |p: [f64; 2]| n[0] * p[0] + n[1] * p[1] - al;
    let mut k = 0;
    for e in 0..4 {
        let (p, q) = (sq[e], sq[(e + 1) % 4]);
        let (fp, fq) = (phi(p), phi(q));
        if fp <= 0.0 {
            out[k] = p;
            k += 1;
        }
        if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
            let t = fp / (fp - fq);
            out[k] = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            k += 1;
        }
    }
    k
}

/// Cut geometry of a cell with fraction `f` and interface normal `normal`
/// (any scale, pointing out of the metal), from the PLIC line that holds `f`.
/// `None` for empty/full cells or a zero normal.
pub fn cut_geometry(f: f64, normal: [f64; 2]) -> Option<CutGeometry> {
    let s = normal[0].abs() + normal[1].abs();
    if !(f > 0.0 && f < 1.0) || s <= 0.0 || !s.is_finite() {
        return None;
    }
    let n = [normal[0] / s, normal[1] / s];
    let al = cell_alpha(n, f);
    let mut poly = [[0.0; 2]; 6];
    let k = clip_unit_square(n, al, &mut poly);
    let (mut area, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for e in 0..k {
        let (p, q) = (poly[e], poly[(e + 1) % k]);
        let cr = p[0] * q[1] - q[0] * p[1];
        area += cr;
        cx += (p[0] + q[0]) * cr;
        cy += (p[1] + q[1]) * cr;
    }
    area *= 0.5;
    let centroid = if area > 0.0 { [cx / (6.0 * area), cy / (6.0 * area)] } else { [0.5, 0.5] };
    // The interface: the points of the polygon on the line.
    let on: Vec<[f64; 2]> =
        poly[..k].iter().copied().filter(|p| (n[0] * p[0] + n[1] * p[1] - al).abs() < 1e-12).collect();
    let (len, mid) = match on.as_slice() {
        [a, .., b] => ((b[0] - a[0]).hypot(b[1] - a[1]), [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]),
        _ => (0.0, centroid),
    };
    let nn = normal[0].hypot(normal[1]);
    Some(CutGeometry {
        normal: [normal[0] / nn, normal[1] / nn],
        interface_length: len,
        metal_centroid: centroid,
        interface_centroid: mid,
    })
}

/// Reusable buffers for the split PLIC step.
#[derive(Debug, Clone, Default)]
pub struct PlicWork {
    pad: Padded,
    cc: Vec<f64>,
    flux: Vec<f64>,
    courant: Vec<f64>,
    /// Metal volume through each x- and y-face over the step, cell volumes.
    total: [Vec<f64>; 2],
}

impl PlicWork {
    /// The metal volume through every x- and y-face in the last step, in
    /// cell volumes (FaceVelocity layout, positive along +x and +y). The
    /// split scheme's dilatation terms cancel over the two sweeps for a
    /// divergence-free field, so these fluxes account for the whole change.
    pub fn fluxes(&self) -> [&[f64]; 2] {
        [&self.total[0], &self.total[1]]
    }
}

/// Geometric flux (signed, + along the axis) through a face with Courant
/// number `c` from donor fraction `f` at padded position `p`; `axis` 0 = x.
#[inline]
fn donor_flux(pad: &Padded, p: usize, f: f64, c: f64, axis: usize, tol: f64, method: NormalMethod) -> f64 {
    if f <= tol || f >= 1.0 - tol {
        return f * c;
    }
    let n = match method {
        NormalMethod::Youngs => youngs(pad, p),
        NormalMethod::Elvira => elvira(pad, p, f),
    };
    if n[0] == 0.0 && n[1] == 0.0 {
        return f * c;
    }
    let al = cell_alpha(n, f);
    let (lo, hi) = if c > 0.0 { (1.0 - c, 1.0) } else { (0.0, -c) };
    let area = if axis == 0 { rect_area(n, al, lo, hi, 0.0, 1.0) } else { rect_area(n, al, 0.0, 1.0, lo, hi) };
    if c > 0.0 {
        area
    } else {
        -area
    }
}

/// One split sweep along `axis` (0 = x, 1 = y) of a 2-D field.
#[allow(clippy::too_many_arguments)]
fn sweep(
    grid: &Grid,
    alpha: &mut [f64],
    vel: &FaceView,
    dt: f64,
    axis: usize,
    tol: f64,
    method: NormalMethod,
    w: &mut PlicWork,
) {
    let (nx, ny) = (grid.nx, grid.ny);
    let h = grid.cell_size;
    let k = dt / h;
    let periodic = vel.boundary == Boundary::Periodic;
    w.pad.fill(grid, alpha, vel.boundary);
    let s = w.pad.stride;
    if axis == 0 {
        w.flux.resize(nx + 1, 0.0);
        w.courant.resize(nx + 1, 0.0);
        for j in 0..ny {
            let urow = &vel.u[(nx + 1) * j..(nx + 1) * (j + 1)];
            let arow = &mut alpha[nx * j..nx * (j + 1)];
            let prow = s * (j + 1) + 1;
            for i in 0..=nx {
                let c = urow[i] * k;
                w.courant[i] = c;
                let di = if c > 0.0 {
                    if i == 0 {
                        if periodic {
                            nx - 1
                        } else {
                            w.flux[i] = 0.0;
                            continue;
                        }
                    } else {
                        i - 1
                    }
                } else if c < 0.0 {
                    if i == nx {
                        if periodic {
                            0
                        } else {
                            w.flux[i] = 0.0;
                            continue;
                        }
                    } else {
                        i
                    }
                } else {
                    w.flux[i] = 0.0;
                    continue;
                };
                w.flux[i] = donor_flux(&w.pad, prow + di, arow[di], c, 0, tol, method);
            }
            for i in 0..nx {
                arow[i] += -(w.flux[i + 1] - w.flux[i]) + w.cc[nx * j + i] * (w.courant[i + 1] - w.courant[i]);
            }
            w.total[0][(nx + 1) * j..(nx + 1) * (j + 1)].copy_from_slice(&w.flux[..nx + 1]);
        }
    } else {
        let nf = nx * (ny + 1);
        w.flux.resize(nf, 0.0);
        w.courant.resize(nf, 0.0);
        for j in 0..=ny {
            for i in 0..nx {
                let f = i + nx * j;
                let c = vel.v[f] * k;
                w.courant[f] = c;
                let dj = if c > 0.0 {
                    if j == 0 {
                        if periodic {
                            ny - 1
                        } else {
                            w.flux[f] = 0.0;
                            continue;
                        }
                    } else {
                        j - 1
                    }
                } else if c < 0.0 {
                    if j == ny {
                        if periodic {
                            0
                        } else {
                            w.flux[f] = 0.0;
                            continue;
                        }
                    } else {
                        j
                    }
                } else {
                    w.flux[f] = 0.0;
                    continue;
                };
                w.flux[f] = donor_flux(&w.pad, s * (dj + 1) + i + 1, alpha[i + nx * dj], c, 1, tol, method);
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                let c = i + nx * j;
                let (lo, hi) = (c, c + nx);
                alpha[c] += -(w.flux[hi] - w.flux[lo]) + w.cc[c] * (w.courant[hi] - w.courant[lo]);
            }
        }
        w.total[1].copy_from_slice(&w.flux[..nf]);
    }
}

/// One full split PLIC step of a 2-D field (`nz = 1`): x then y for even
/// `step`, y then x for odd (Weymouth & Yue 2010, section 3; Strang-type
/// alternation). `tol`: cells within `tol` of 0 or 1 are fluxed as uniform.
#[allow(clippy::too_many_arguments)]
pub fn plic_step(
    grid: &Grid,
    alpha: &mut [f64],
    vel: &FaceView,
    dt: f64,
    step: u64,
    tol: f64,
    method: NormalMethod,
    w: &mut PlicWork,
) {
    w.cc.clear();
    w.cc.extend(alpha.iter().map(|&a| if a > 0.5 { 1.0 } else { 0.0 }));
    w.total[0].resize((grid.nx + 1) * grid.ny, 0.0);
    w.total[1].resize(grid.nx * (grid.ny + 1), 0.0);
    let order = if step.is_multiple_of(2) { [0, 1] } else { [1, 0] };
    for axis in order {
        sweep(grid, alpha, vel, dt, axis, tol, method, w);
    }
}
