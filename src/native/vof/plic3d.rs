//! 3-D geometric PLIC: plane/cube cut volume and its inverse, Youngs normals
//! and operator-split conservative advection (Weymouth & Yue 2010,
//! J. Comput. Phys. 229:2853, the 3-D form of [`super::plic`]).
//!
//! Cut volume: with the plane `m1 x + m2 y + m3 z <= alpha` in the unit cube
//! (`m >= 0` after reflection, as in Scardovelli & Zaleski 2000, J. Comput.
//! Phys. 164:228, section 3), slicing along the axis of the smallest `m1`
//! gives `V = (1 / m1) int_{alpha - m1}^{alpha} F2(beta) d beta`, with `F2`
//! the 2-D cut area of [`super::plic::line_fraction`] for `(m2, m3)`. `F2` is
//! piecewise quadratic with breakpoints `0, m2, m3, m2 + m3`, so 2-point
//! Gauss-Legendre quadrature on each piece is exact (its nodes are interior,
//! so the steps of degenerate `F2` at the breakpoints do no harm): this is a closed form equivalent to
//! Scardovelli & Zaleski's eq. 3.8 that stays well conditioned as `m1 -> 0`
//! (the weights `len / m1` sum to one; no cancellation). The inverse is found
//! by safeguarded regula falsi (Illinois) on the monotone volume to 1e-15.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the grid layout

use super::plic::line_fraction;
use super::velocity::{Boundary, FaceView};
use crate::mesh::vector::norm;
use crate::mesh::Grid;

/// The 2-point Gauss-Legendre abscissa `1 / sqrt(3)` (exact for cubics).
const GAUSS2: f64 = 0.577_350_269_189_625_8;

/// Fraction of the unit cube with `m . x <= alpha`, `m >= 0` (see module docs).
pub fn cube_fraction(m: [f64; 3], alpha: f64) -> f64 {
    let mut s = m;
    s.sort_by(f64::total_cmp);
    let (m1, m2, m3) = (s[0], s[1], s[2]);
    let tot = m1 + m2 + m3;
    if alpha <= 0.0 {
        return 0.0;
    }
    if alpha >= tot {
        return 1.0;
    }
    let (lo, hi) = (alpha - m1, alpha);
    // m1 = 0, or so small that alpha - m1 rounds to alpha (the weights below
    // would be 0 / 0): the 2-D cut, exact to round-off.
    if m1 <= 0.0 || hi - lo <= 0.0 {
        return line_fraction(m2, m3, alpha);
    }
    let mut cuts = [lo, 0.0, 0.0, 0.0, 0.0, hi];
    let mut n = 1;
    for b in [0.0, m2, m3, m2 + m3] {
        if b > lo && b < hi {
            cuts[n] = b;
            n += 1;
        }
    }
    cuts[n] = hi;
    let cuts = &mut cuts[..=n];
    cuts.sort_by(f64::total_cmp);
    let mut v = 0.0;
    for w in cuts.windows(2) {
        let (p, q) = (w[0], w[1]);
        // Normalise by the interval as represented (hi - lo differs from m1
        // by rounding, which would be amplified by 1 / m1).
        let wt = (q - p) / (hi - lo);
        let (mid, half) = (0.5 * (p + q), 0.5 * (q - p) * GAUSS2);
        v += 0.5 * wt * (line_fraction(m2, m3, mid - half) + line_fraction(m2, m3, mid + half));
    }
    v.clamp(0.0, 1.0)
}

/// Inverse of [`cube_fraction`]: the `alpha` holding fraction `f`.
pub fn cube_alpha(m: [f64; 3], f: f64) -> f64 {
    let tot = m[0] + m[1] + m[2];
    if f <= 0.0 {
        return 0.0;
    }
    if f >= 1.0 {
        return tot;
    }
    // Symmetry about the half volume.
    let (g, flip) = if f > 0.5 { (1.0 - f, true) } else { (f, false) };
    let (mut a, mut b) = (0.0, 0.5 * tot);
    let (mut fa, mut fb) = (-g, 0.5 - g);
    let mut x = 0.5 * (a + b);
    let mut side = 0;
    for _ in 0..100 {
        x = if fb != fa { (a * fb - b * fa) / (fb - fa) } else { 0.5 * (a + b) };
        if !(x > a && x < b) {
            x = 0.5 * (a + b);
        }
        let fx = cube_fraction(m, x) - g;
        if fx.abs() <= 1e-15 || (b - a) <= 1e-15 * tot {
            break;
        }
        if fx * fb > 0.0 {
            b = x;
            fb = fx;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = x;
            fa = fx;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    if flip {
        tot - x
    } else {
        x
    }
}

/// Volume of `{n . x <= alpha} ∩ [lo, hi]` (box in unit-cell coordinates)
/// for any signs of `n` (reflection as in [`super::plic::rect_area`]).
pub fn box_volume(n: [f64; 3], alpha: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let mut al = alpha;
    let mut m = [0.0; 3];
    let mut vol = 1.0;
    for d in 0..3 {
        let c = hi[d] - lo[d];
        vol *= c;
        al -= n[d] * lo[d];
        m[d] = n[d] * c;
        if m[d] < 0.0 {
            al -= m[d];
            m[d] = -m[d];
        }
    }
    if m[0] + m[1] + m[2] <= 0.0 {
        return if al >= 0.0 { vol } else { 0.0 };
    }
    vol * cube_fraction(m, al)
}

/// The plane constant of a unit cube holding `f` with normal `n`
/// (`|n|_1 = 1`): the metal is `n . x <= alpha`, x in [0, 1]^3.
pub fn cube_cell_alpha(n: [f64; 3], f: f64) -> f64 {
    cube_alpha([n[0].abs(), n[1].abs(), n[2].abs()], f) + n[0].min(0.0) + n[1].min(0.0) + n[2].min(0.0)
}

/// Alpha with one ghost layer around a 3-D grid (wrap or zero gradient).
#[derive(Debug, Clone, Default)]
pub struct Padded3 {
    /// Values, `(i + 1) + sx ((j + 1) + sy (k + 1))`.
    pub a: Vec<f64>,
    /// Strides (`nx + 2`, `(nx + 2)(ny + 2)`).
    pub s: [usize; 2],
}

impl Padded3 {
    /// Fill from `alpha`.
    pub fn fill(&mut self, grid: &Grid, alpha: &[f64], boundary: Boundary) {
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        let (sx, sy) = (nx + 2, ny + 2);
        self.s = [sx, sx * sy];
        self.a.resize(sx * sy * (nz + 2), 0.0);
        let map = |p: usize, n: usize| -> usize {
            match (p, boundary) {
                (0, Boundary::Periodic) => n - 1,
                (0, Boundary::Closed) => 0,
                (p, Boundary::Periodic) if p == n + 1 => 0,
                (p, Boundary::Closed) if p == n + 1 => n - 1,
                (p, _) => p - 1,
            }
        };
        for k in 0..nz + 2 {
            let kk = map(k, nz);
            for j in 0..ny + 2 {
                let jj = map(j, ny);
                for i in 0..nx + 2 {
                    self.a[i + sx * (j + sy * k)] = alpha[map(i, nx) + nx * (jj + ny * kk)];
                }
            }
        }
    }
}

/// Youngs' 3-D normal (the 27-point 1-2-1 x 1-2-1 weighted gradient, i.e.
/// the mean of the eight corner gradients; Youngs 1982), `|n|_1 = 1`, out of
/// the metal; zero where flat.
pub fn youngs3(pad: &Padded3, p: usize) -> [f64; 3] {
    let st = [1isize, pad.s[0] as isize, pad.s[1] as isize];
    let at = |o: isize| pad.a[(p as isize + o) as usize];
    let w = [1.0, 2.0, 1.0];
    let mut g = [0.0; 3];
    for d in 0..3 {
        let (e1, e2) = (st[(d + 1) % 3], st[(d + 2) % 3]);
        let mut acc = 0.0;
        for (x, wx) in w.iter().enumerate() {
            for (y, wy) in w.iter().enumerate() {
                let o = (x as isize - 1) * e1 + (y as isize - 1) * e2;
                acc += wx * wy * (at(o + st[d]) - at(o - st[d]));
            }
        }
        g[d] = acc;
    }
    let norm = g[0].abs() + g[1].abs() + g[2].abs();
    if norm <= 1e-300 {
        [0.0; 3]
    } else {
        [-g[0] / norm, -g[1] / norm, -g[2] / norm]
    }
}

/// Reusable buffers of the 3-D split step.
#[derive(Debug, Clone, Default)]
pub struct Plic3Work {
    pad: Padded3,
    cc: Vec<f64>,
    /// Metal volume through each face over the step per axis, cell volumes.
    flux: [Vec<f64>; 3],
}

impl Plic3Work {
    /// The metal volume through every face in the last step, in cell
    /// volumes (FaceVelocity layout, positive along the axes); the
    /// dilatation terms cancel over the three sweeps of a divergence-free
    /// field.
    pub fn fluxes(&self) -> [&[f64]; 3] {
        [&self.flux[0], &self.flux[1], &self.flux[2]]
    }
}

fn sweep3(grid: &Grid, alpha: &mut [f64], vel: &FaceView, dt: f64, axis: usize, tol: f64, w: &mut Plic3Work) {
    let n = [grid.nx, grid.ny, grid.nz];
    let k = dt / grid.cell_size;
    let periodic = vel.boundary == Boundary::Periodic;
    w.pad.fill(grid, alpha, vel.boundary);
    let fv = match axis {
        0 => &vel.u,
        1 => &vel.v,
        _ => &vel.w,
    };
    // Face (i, j, k) with the axis coordinate in 0..=n[axis].
    let mut fn_ = n;
    fn_[axis] += 1;
    let fidx = |c: [usize; 3]| c[0] + fn_[0] * (c[1] + fn_[1] * c[2]);
    let cidx = |c: [usize; 3]| c[0] + n[0] * (c[1] + n[1] * c[2]);
    let pidx = |c: [usize; 3]| (c[0] + 1) + w.pad.s[0] * (c[1] + 1) + w.pad.s[1] * (c[2] + 1);
    let flux_store = &mut w.flux[axis];
    flux_store.resize(fv.len(), 0.0);
    for kk in 0..fn_[2] {
        for jj in 0..fn_[1] {
            for ii in 0..fn_[0] {
                let f = [ii, jj, kk];
                let c = fv[fidx(f)] * k;
                let m = f[axis];
                let donor = if c > 0.0 {
                    if m > 0 {
                        Some(m - 1)
                    } else if periodic {
                        Some(n[axis] - 1)
                    } else {
                        None
                    }
                } else if c < 0.0 {
                    if m < n[axis] {
                        Some(m)
                    } else if periodic {
                        Some(0)
                    } else {
                        None
                    }
                } else {
                    None
                };
                let flux = match donor {
                    None => 0.0,
                    Some(dm) => {
                        let mut d = f;
                        d[axis] = dm;
                        let a = alpha[cidx(d)];
                        if a <= tol || a >= 1.0 - tol {
                            a * c
                        } else {
                            let nn = youngs3(&w.pad, pidx(d));
                            if nn == [0.0; 3] {
                                a * c
                            } else {
                                let al = cube_cell_alpha(nn, a);
                                let (mut lo, mut hi) = ([0.0; 3], [1.0; 3]);
                                if c > 0.0 {
                                    lo[axis] = 1.0 - c;
                                } else {
                                    hi[axis] = -c;
                                }
                                // Consistency with the content keeps the W&Y bound.
                                let v =
                                    box_volume(nn, al, lo, hi).clamp((c.abs() - (1.0 - a)).max(0.0), a.min(c.abs()));
                                v.copysign(c)
                            }
                        }
                    }
                };
                flux_store[fidx(f)] = flux;
            }
        }
    }
    for kk in 0..n[2] {
        for jj in 0..n[1] {
            for ii in 0..n[0] {
                let c = [ii, jj, kk];
                let mut up = c;
                up[axis] += 1;
                let (fl, fu) = (fidx(c), fidx(up));
                let ci = cidx(c);
                alpha[ci] += -(flux_store[fu] - flux_store[fl]) + w.cc[ci] * k * (fv[fu] - fv[fl]);
            }
        }
    }
}

/// One split 3-D PLIC step (Weymouth & Yue 2010): sweep order rotates
/// x-y-z, y-z-x, z-x-y with `step`, and `c_c = [alpha > 1/2]` is frozen at
/// the start of the step, so the dilatation terms cancel over the step and
/// mass is conserved to round-off.
pub fn plic3_step(grid: &Grid, alpha: &mut [f64], vel: &FaceView, dt: f64, step: u64, tol: f64, w: &mut Plic3Work) {
    w.cc.clear();
    w.cc.extend(alpha.iter().map(|&a| if a > 0.5 { 1.0 } else { 0.0 }));
    let r = (step % 3) as usize;
    for q in 0..3 {
        sweep3(grid, alpha, vel, dt, (r + q) % 3, tol, w);
    }
}

/// The cut geometry of one 3-D cell, for later surface-tension and laser code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutGeometry3 {
    /// Unit normal out of the metal.
    pub normal: [f64; 3],
    /// Area of the PLIC interface polygon inside the cell, in h^2.
    pub interface_area: f64,
    /// Centroid of the metal part, unit-cell coordinates from the cell's
    /// lower corner (multiply by h and add the corner for metres).
    pub metal_centroid: [f64; 3],
}

/// `int_0^1 t F2(alpha - m t) dt` for the 2-D cut area `F2` of `(p, q)`:
/// piecewise cubic in t, so 2-point Gauss per piece is exact.
fn first_moment(p: f64, q: f64, m: f64, alpha: f64) -> f64 {
    let (a, b) = if p < q { (p, q) } else { (q, p) };
    let mut cuts = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let mut n = 1;
    for beta in [0.0, a, b, a + b] {
        let t = (alpha - beta) / m;
        if t > 0.0 && t < 1.0 {
            cuts[n] = t;
            n += 1;
        }
    }
    cuts[n] = 1.0;
    let cuts = &mut cuts[..=n];
    cuts.sort_by(f64::total_cmp);
    let g = |t: f64| t * line_fraction(p, q, alpha - m * t);
    cuts.windows(2)
        .map(|w| {
            let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]) * GAUSS2);
            0.5 * (w[1] - w[0]) * (g(mid - half) + g(mid + half))
        })
        .sum()
}

/// Cut geometry of a 3-D cell with fraction `f` and interface normal
/// `normal` (any scale, out of the metal), from the PLIC plane holding `f`.
/// Area: `|n|_2 dV/d alpha` with `dV/d alpha = (F2(alpha) - F2(alpha - m3)) / m3`
/// sliced along the largest component (well conditioned, `m3 >= 1/3`);
/// centroid: first moments by exact piecewise Gauss quadrature, as in
/// [`cube_fraction`]. `None` for empty/full cells or a zero normal.
pub fn cut_geometry3(f: f64, normal: [f64; 3]) -> Option<CutGeometry3> {
    let s = normal[0].abs() + normal[1].abs() + normal[2].abs();
    if !(f > 0.0 && f < 1.0) || s <= 0.0 || !s.is_finite() {
        return None;
    }
    let n = [normal[0] / s, normal[1] / s, normal[2] / s];
    let m = [n[0].abs(), n[1].abs(), n[2].abs()];
    let al = cube_alpha(m, f);
    let v = cube_fraction(m, al);
    // Largest component for the area.
    let d3 = (0..3).fold(0, |b, d| if m[d] > m[b] { d } else { b });
    let (o1, o2) = (m[(d3 + 1) % 3], m[(d3 + 2) % 3]);
    let dvda = (line_fraction(o1, o2, al) - line_fraction(o1, o2, al - m[d3])) / m[d3];
    let l2 = norm(m);
    let mut c = [0.5; 3];
    for d in 0..3 {
        if m[d] > 0.0 && v > 0.0 {
            let mom = first_moment(m[(d + 1) % 3], m[(d + 2) % 3], m[d], al) / v;
            c[d] = if n[d] < 0.0 { 1.0 - mom } else { mom };
        }
    }
    let nn = (normal[0].powi(2) + normal[1].powi(2) + normal[2].powi(2)).sqrt();
    Some(CutGeometry3 {
        normal: [normal[0] / nn, normal[1] / nn, normal[2] / nn],
        interface_area: l2 * dvda,
        metal_centroid: c,
    })
}
