//! Last-resort curvature: a least-squares parabola (2-D) or paraboloid (3-D)
//! through the PLIC interface centroids of the 3 x 3 (x 3) block, in the
//! frame of the centre cell's normal (Popinet 2009, J. Comput. Phys.
//! 228:5838, section 3.3, "parabolic fitting"; Renardy & Renardy 2002,
//! J. Comput. Phys. 183:400 for the idea).

use super::column::{youngs_gradient, Ghosted};
use crate::mesh::vector::{cross, dot, norm, sub, v3};
use crate::native::vof::plic::cut_geometry;
use crate::native::vof::plic3d::cube_cell_alpha;
use nalgebra::Vector3;

/// Centroid of the PLIC facet `{n . x = alpha_l} ∩ [0, 1]^3` (`n` out of
/// the metal, `|n|_1 = 1`) in unit-cell coordinates, and its area; `None`
/// when the plane misses the cube. The facet's vertices are the plane's
/// crossings of the 12 edges, ordered by angle about their mean; the
/// centroid is the area-weighted mean of the fan triangles'.
pub(crate) fn facet_centroid3(n: [f64; 3], f: f64) -> Option<([f64; 3], f64)> {
    let al = cube_cell_alpha(n, f);
    let phi = |p: [f64; 3]| dot(n, p) - al;
    // At most one crossing per edge; a fixed array (no allocation in the
    // per-cell fallback).
    let mut pts = [[0.0; 3]; 12];
    let mut len = 0;
    for d in 0..3 {
        let (e1, e2) = ((d + 1) % 3, (d + 2) % 3);
        for c in 0..4 {
            let mut p = [0.0; 3];
            p[e1] = (c & 1) as f64;
            p[e2] = (c >> 1) as f64;
            let mut q = p;
            q[d] = 1.0;
            let (fp, fq) = (phi(p), phi(q));
            if (fp <= 0.0 && fq >= 0.0) || (fp >= 0.0 && fq <= 0.0) {
                let t = if fp == fq { 0.0 } else { fp / (fp - fq) };
                let mut x = p;
                x[d] = t;
                if !pts[..len].iter().any(|y| (y[0] - x[0]).abs() + (y[1] - x[1]).abs() + (y[2] - x[2]).abs() < 1e-12) {
                    pts[len] = x;
                    len += 1;
                }
            }
        }
    }
    if len < 3 {
        return None;
    }
    let k = len as f64;
    let m = pts[..len].iter().fold([0.0; 3], |s, p| [s[0] + p[0] / k, s[1] + p[1] / k, s[2] + p[2] / k]);
    let (u, v) = frame(n);
    // Each vertex's angle about the mean, computed once (the stable sort
    // meets the same comparisons as one that recomputes them).
    let mut by_angle = [(0.0, [0.0; 3]); 12];
    for (slot, p) in by_angle.iter_mut().zip(&pts[..len]) {
        let r = sub(*p, m);
        *slot = (dot(r, v).atan2(dot(r, u)), *p);
    }
    let ring = &mut by_angle[..len];
    ring.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut area, mut c) = (0.0, [0.0; 3]);
    for e in 0..len {
        let (a, b) = (ring[e].1, ring[(e + 1) % len].1);
        let ta = 0.5 * norm(cross(sub(a, m), sub(b, m)));
        area += ta;
        for d in 0..3 {
            c[d] += ta * (m[d] + a[d] + b[d]) / 3.0;
        }
    }
    if area <= 1e-14 {
        return Some((m, 0.0));
    }
    Some(([c[0] / area, c[1] / area, c[2] / area], area))
}

/// An orthonormal pair perpendicular to the unit-ish vector `n`.
fn frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let n = v3(n) / norm(n);
    // The axis least aligned with n.
    let a = (0..3).fold(0, |b, d| if n[d].abs() < n[b].abs() { d } else { b });
    let mut e = Vector3::zeros();
    e[a] = 1.0;
    let u = e - n * e.dot(&n);
    let u = u / u.norm();
    (u.into(), n.cross(&u).into())
}

/// Solve the `k x k` system `m x = r` (row-major in `m`) by Gaussian
/// elimination with partial pivoting; `None` when a pivot falls below
/// `1e-10` of the largest diagonal entry (points too few or collinear).
fn solve(m: &mut [f64], r: &mut [f64], k: usize) -> Option<()> {
    let scale = (0..k).map(|i| m[i * k + i].abs()).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 || scale.is_infinite() {
        return None;
    }
    for c in 0..k {
        let piv = (c..k).fold(c, |b, i| if m[i * k + c].abs() > m[b * k + c].abs() { i } else { b });
        if m[piv * k + c].abs() <= 1e-10 * scale {
            return None;
        }
        if piv != c {
            for j in 0..k {
                m.swap(c * k + j, piv * k + j);
            }
            r.swap(c, piv);
        }
        for i in c + 1..k {
            let q = m[i * k + c] / m[c * k + c];
            for j in c..k {
                m[i * k + j] -= q * m[c * k + j];
            }
            r[i] -= q * r[c];
        }
    }
    for c in (0..k).rev() {
        let mut s = r[c];
        for j in c + 1..k {
            s -= m[c * k + j] * r[j];
        }
        r[c] = s / m[c * k + c];
    }
    Some(())
}

/// `kappa h` at the cell at `p` by the centroid fit, or `None` when fewer
/// than 3 (2-D) or 6 (3-D) centroids are found or they do not determine the
/// fit. Each interface cell of the block (`tol < alpha < 1 - tol`, nonzero
/// Youngs gradient) gives its PLIC facet centroid, weighted by its facet
/// length (area); the fit `z = c0 + c1 x + c2 x^2` (3-D: all six quadratic
/// terms) is in the frame of the centre's Youngs normal `z` (out of the
/// metal), so the curvature has the sign of [`super::column::kappa_from_heights`].
pub(crate) fn fit_curvature(f: &Ghosted, p: usize, tol: f64) -> Option<f64> {
    let g0 = youngs_gradient(f, p);
    let l0 = norm(g0);
    if l0.is_nan() || l0 <= 0.0 {
        return None;
    }
    let n0: [f64; 3] = (-v3(g0) / l0).into();
    let dim = f.dim;
    let (u, v) = if dim == 2 { ([-n0[1], n0[0], 0.0], [0.0; 3]) } else { frame(n0) };
    let nk = if dim == 2 { 3 } else { 6 };
    let mut m = [0.0; 36];
    let mut r = [0.0; 6];
    let mut count = 0;
    let ks: &[isize] = if dim == 2 { &[0] } else { &[-1, 0, 1] };
    for &dk in ks {
        for dj in -1isize..=1 {
            for di in -1isize..=1 {
                let q = (p as isize + f.off([di, dj, dk])) as usize;
                let a = f.a[q];
                if !(a > tol && a < 1.0 - tol) {
                    continue;
                }
                let g = youngs_gradient(f, q);
                let n = [-g[0], -g[1], -g[2]];
                let (c, w) = if dim == 2 {
                    match cut_geometry(a, [n[0], n[1]]) {
                        Some(cg) => ([cg.interface_centroid[0], cg.interface_centroid[1], 0.5], cg.interface_length),
                        None => continue,
                    }
                } else {
                    let s = n[0].abs() + n[1].abs() + n[2].abs();
                    if s.is_nan() || s <= 0.0 {
                        continue;
                    }
                    match facet_centroid3([n[0] / s, n[1] / s, n[2] / s], a) {
                        Some(cw) => cw,
                        None => continue,
                    }
                };
                if w.is_nan() || w <= 0.0 {
                    continue;
                }
                // Position relative to the centre cell's centre, in cells.
                let x = [di as f64 + c[0] - 0.5, dj as f64 + c[1] - 0.5, dk as f64 + c[2] - 0.5];
                let (s, t, z) = (dot(x, u), dot(x, v), dot(x, n0));
                let basis = [1.0, s, s * s, t, s * t, t * t];
                let b = &basis[..nk];
                for i in 0..nk {
                    for j in 0..nk {
                        m[i * nk + j] += w * b[i] * b[j];
                    }
                    r[i] += w * b[i] * z;
                }
                count += 1;
            }
        }
    }
    if count < nk {
        return None;
    }
    solve(&mut m[..nk * nk], &mut r[..nk], nk)?;
    let k = if dim == 2 {
        let (c1, c2) = (r[1], r[2]);
        -2.0 * c2 / (1.0 + c1 * c1).powf(1.5)
    } else {
        let (hx, hxx, hy, hxy, hyy) = (r[1], 2.0 * r[2], r[3], r[4], 2.0 * r[5]);
        -((1.0 + hy * hy) * hxx + (1.0 + hx * hx) * hyy - 2.0 * hx * hy * hxy) / (1.0 + hx * hx + hy * hy).powf(1.5)
    };
    k.is_finite().then_some(k)
}
