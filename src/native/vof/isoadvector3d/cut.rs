//! The isosurface cut of one cube (Roenby, Bredmose & Jasak 2016, R. Soc.
//! Open Sci. 3:160405, sections 3.1-3.2 in 3-D): cut volume as a function of
//! the iso-value, its inverse, and the isoface geometry.
//!
//! Corner `b = bx + 2 by + 4 bz` of the unit cube sits at `(bx, by, bz)` and
//! holds the vertex value `v[b]`. A corner is *submerged* at iso-value `f`
//! when `v[b] >= f`. On an edge whose ends differ in that respect the cut
//! point is the linear interpolation `t = (f - v_a) / (v_b - v_a)` (the
//! paper's "linear along edges" rule). On each cube face the submerged part
//! is the polygon of its submerged corners and cut points, walked along the
//! face boundary, which is exact for that rule; walking every face
//! counter-clockwise as seen from outside, each cut where the walk leaves
//! the submerged part (an *exit*) is joined to the next cut (an *entry*),
//! which resolves saddle faces as "submerged connected", consistently on
//! both faces of every edge. The face segments chain into closed loops
//! (each cut is an exit on one of its two faces and an entry on the other):
//! the isoface, one polygon per loop, non-planar in general. Each loop is
//! triangulated as a fan about the mean of its cut points, which closes the
//! surface of the submerged polyhedron.
//!
//! Volume (divergence theorem, `V = (1/3) oint (x - o) . n dA`): with `o`
//! the fan centre of the first loop, that loop contributes nothing and each
//! cube face contributes the pyramid `A_face dist(o, face) / 3`; further
//! loops add `(c_L - o) . S_tri / 3` per fan triangle. All terms are positive
//! for a single convex loop, so small volumes suffer no cancellation. Between
//! two consecutive sorted vertex values the cut points, fan centres and
//! hence every term are polynomials in `f` of degree <= 3 (area quadratic
//! times distance linear), so `V(f)` is piecewise cubic (paper, section
//! 3.2), which [`iso_value`] uses: bracket by bisection over the sorted
//! vertex values, fit the cubic exactly through four samples, solve it by
//! safeguarded Newton, polish against the true volume. At vertex values the
//! volume can jump (saddle faces, fan-centre moves); see [`iso_value`].

#![allow(clippy::needless_range_loop)] // small fixed tables indexed by corner/edge/face

use crate::mesh::vector::{cross, dot, norm, sub};

/// Edges as corner pairs: 4 x-edges, 4 y-edges, 4 z-edges.
pub const EDGES: [[usize; 2]; 12] =
    [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];

/// Faces `x = 0, x = 1, y = 0, y = 1, z = 0, z = 1` (face `f` has axis
/// `f / 2` and coordinate `f % 2`), corners counter-clockwise seen from
/// outside the cube.
pub const FACES: [[usize; 4]; 6] = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];

const fn edge_id(a: usize, b: usize) -> usize {
    let d = a ^ b;
    let (axis, idx) = if d == 1 {
        (0, ((a >> 1) & 1) + 2 * ((a >> 2) & 1))
    } else if d == 2 {
        (1, (a & 1) + 2 * ((a >> 2) & 1))
    } else {
        (2, (a & 1) + 2 * ((a >> 1) & 1))
    };
    4 * axis + idx
}

const fn face_edges() -> [[usize; 4]; 6] {
    let mut t = [[0; 4]; 6];
    let mut f = 0;
    while f < 6 {
        let mut q = 0;
        while q < 4 {
            t[f][q] = edge_id(FACES[f][q], FACES[f][(q + 1) % 4]);
            q += 1;
        }
        f += 1;
    }
    t
}

/// `FACE_EDGES[f][q]`: the edge from corner `FACES[f][q]` to the next one.
pub const FACE_EDGES: [[usize; 4]; 6] = face_edges();

#[inline]
fn corner(b: usize) -> [f64; 3] {
    [(b & 1) as f64, ((b >> 1) & 1) as f64, ((b >> 2) & 1) as f64]
}

/// The submerged polyhedron of the unit cube at one iso-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeCut {
    /// Volume of the submerged part (`v >= f`), in cell volumes.
    pub volume: f64,
    /// Isoface area vector `sum_tri S_tri`, out of the submerged part
    /// (towards lower vertex values), in h^2.
    pub area_vector: [f64; 3],
    /// Sum of the fan triangles' areas, in h^2.
    pub area: f64,
    /// Area-weighted centroid of the fan triangles, unit-cell coordinates
    /// (the cube centre when there is no isoface).
    pub centre: [f64; 3],
}

/// Cut the unit cube with corner values `v` at iso-value `f` (module docs):
/// corners with `v >= f` are submerged.
pub fn cube_cut(v: &[f64; 8], f: f64) -> CubeCut {
    let mut wet = [false; 8];
    for b in 0..8 {
        wet[b] = v[b] >= f;
    }
    cut_with::<true>(v, f, &wet)
}

/// The submerged volume of [`cut_with`] alone (the searches of
/// [`iso_value`] need no area or centre): the same arithmetic, so the same
/// bits.
fn volume_with(v: &[f64; 8], f: f64, wet: &[bool; 8]) -> f64 {
    cut_with::<false>(v, f, wet).volume
}

/// [`cube_cut`] with the submerged corners given: the continuous extension
/// of one bracket's cut to its end points (cut points clamped to the edges).
/// With `FULL = false` only the volume is computed (area and centre zero).
fn cut_with<const FULL: bool>(v: &[f64; 8], f: f64, wet: &[bool; 8]) -> CubeCut {
    // Cut points.
    let mut pt = [[0.0; 3]; 12];
    let mut cut = [false; 12];
    let mut any = false;
    for (e, &[a, b]) in EDGES.iter().enumerate() {
        if wet[a] != wet[b] {
            let t = ((f - v[a]) / (v[b] - v[a])).clamp(0.0, 1.0);
            let (pa, pb) = (corner(a), corner(b));
            pt[e] = [pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1]), pa[2] + t * (pb[2] - pa[2])];
            cut[e] = true;
            any = true;
        }
    }
    if !any {
        let full = wet[0];
        return CubeCut { volume: if full { 1.0 } else { 0.0 }, area_vector: [0.0; 3], area: 0.0, centre: [0.5; 3] };
    }
    // Face walks: submerged face areas and the exit -> entry links.
    let mut next = [usize::MAX; 12];
    let mut face_area = [0.0; 6];
    for fc in 0..6 {
        let cs = FACES[fc];
        let es = FACE_EDGES[fc];
        let (a1, a2) = ((fc / 2 + 1) % 3, (fc / 2 + 2) % 3);
        let mut poly = [[0.0; 2]; 8];
        let mut m = 0;
        let mut xs = [0usize; 4];
        let mut nxs = 0;
        for q in 0..4 {
            if wet[cs[q]] {
                let p = corner(cs[q]);
                poly[m] = [p[a1], p[a2]];
                m += 1;
            }
            if cut[es[q]] {
                let p = pt[es[q]];
                poly[m] = [p[a1], p[a2]];
                m += 1;
                xs[nxs] = q;
                nxs += 1;
            }
        }
        if m == 0 {
            continue;
        }
        let mut sh = 0.0;
        for r in 0..m {
            let (p, q) = (poly[r], poly[(r + 1) % m]);
            sh += p[0] * q[1] - q[0] * p[1];
        }
        face_area[fc] = 0.5 * sh.abs();
        for r in 0..nxs {
            let q = xs[r];
            if wet[cs[q]] {
                // Exit: link to the next crossing (an entry).
                next[es[q]] = es[xs[(r + 1) % nxs]];
            }
        }
    }
    // Loops and fans.
    let mut seen = [false; 12];
    let mut o = [0.5; 3];
    let mut first = true;
    let mut vol_iso = 0.0;
    let (mut sv, mut area, mut cen) = ([0.0; 3], 0.0, [0.0; 3]);
    for e0 in 0..12 {
        if !cut[e0] || seen[e0] {
            continue;
        }
        let mut lp = [0usize; 12];
        let mut n = 0;
        let mut e = e0;
        while e != usize::MAX && !seen[e] && n < 12 {
            seen[e] = true;
            lp[n] = e;
            n += 1;
            e = next[e];
        }
        let mut c = [0.0; 3];
        for r in 0..n {
            for d in 0..3 {
                c[d] += pt[lp[r]][d];
            }
        }
        for d in 0..3 {
            c[d] /= n as f64;
        }
        if first {
            o = c;
            first = false;
        }
        let co = sub(c, o);
        for r in 0..n {
            // Reversed chain order: the normal points out of the submerged part.
            let (p, q) = (pt[lp[r]], pt[lp[(r + 1) % n]]);
            let s = cross(sub(q, c), sub(p, c));
            let s = [0.5 * s[0], 0.5 * s[1], 0.5 * s[2]];
            vol_iso += dot(co, s);
            if FULL {
                let a = norm(s);
                for d in 0..3 {
                    sv[d] += s[d];
                    cen[d] += a * (c[d] + p[d] + q[d]) / 3.0;
                }
                area += a;
            }
        }
    }
    let mut volume = vol_iso;
    for fc in 0..6 {
        let (ax, side) = (fc / 2, fc % 2);
        let dist = if side == 0 { o[ax] } else { 1.0 - o[ax] };
        volume += face_area[fc] * dist;
    }
    volume /= 3.0;
    let centre = if area > 0.0 { [cen[0] / area, cen[1] / area, cen[2] / area] } else { o };
    CubeCut { volume, area_vector: sv, area, centre }
}

/// The iso-value `f*` at which the submerged part of the unit cube with
/// corner values `v` holds the volume fraction `alpha` (Roenby et al. 2016,
/// section 3.2), with the cut there and whether `alpha` was attainable.
/// `None` when `alpha` is not in (0, 1), or the corner values are all equal
/// or not finite.
///
/// Between consecutive sorted vertex values `w_k < w_{k+1}` the submerged
/// corners are fixed (`v > w_k`) and the volume is a cubic `p_k(f)`, which is
/// continuous up to both ends. Across a vertex value the paper's polyhedron
/// can jump, for two reasons:
/// - a face becomes a saddle (two diagonal corners submerged, two dry): the
///   "submerged connected" face polygon gains a band of finite area at once.
///   No rule with straight face chords avoids this (the area between the two
///   resolutions of a saddle face is the quadrilateral of its four cut
///   points, which does not vanish at the switching value in general);
/// - a loop gains or loses a cut point at the corner that changes side (one
///   point becomes two coincident ones, or the reverse), which moves the fan
///   centre (the mean of the cut points) and so the fan surface of a
///   non-planar loop. Planar loops (linear fields) do not jump.
///
/// Alpha in such a gap has no exact iso-value: `f* = w_{k+1}` with the
/// nearer one-sided cut is returned and the flag is false. Mass is
/// unaffected (the step's fluxes use only the isoface plane). Measured
/// (`tests/vof_iso3d.rs`): for fields monotone along each axis 9 in 20000
/// random alphas fall in a gap, missing by at most 3.3e-4; for fully random
/// corner values (many saddles) 13 %, missing by up to 0.2.
pub fn iso_value(v: &[f64; 8], alpha: f64) -> Option<(f64, CubeCut, bool)> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return None;
    }
    let mut w = *v;
    w.sort_by(f64::total_cmp);
    if w[7] <= w[0] || !w[0].is_finite() || !w[7].is_finite() {
        return None;
    }
    let wet_above = |x: f64| {
        let mut m = [false; 8];
        for b in 0..8 {
            m[b] = v[b] > x;
        }
        m
    };
    // L_m = p_m(w_m), the volume just above w_m: 1 at m = 0, 0 at m = 7.
    // Bisect for L_lo >= alpha > L_hi.
    let (mut lo, mut hi) = (0usize, 7usize);
    let mut vlo = 1.0;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        let lm = volume_with(v, w[mid], &wet_above(w[mid]));
        if lm >= alpha {
            lo = mid;
            vlo = lm;
        } else {
            hi = mid;
        }
    }
    let (fa, fb) = (w[lo], w[hi]);
    let wet = wet_above(fa);
    let rb = cut_with::<true>(v, fb, &wet);
    if alpha >= rb.volume {
        return Some(solve_bracket(v, fa, fb, &wet, vlo, rb.volume, alpha));
    }
    // In the gap at w_hi. The volume need not be monotone across brackets
    // (non-planar fans), so look for any bracket that straddles alpha.
    for k in 0..7 {
        if w[k + 1] <= w[k] {
            continue;
        }
        let wk = wet_above(w[k]);
        let (l, r) = (volume_with(v, w[k], &wk), volume_with(v, w[k + 1], &wk));
        // (Brackets where the volume rises with f are skipped.)
        if l >= alpha && alpha >= r {
            return Some(solve_bracket(v, w[k], w[k + 1], &wk, l, r, alpha));
        }
    }
    // Not attainable: the nearer one-sided cut.
    let below = cut_with::<true>(v, fb, &wet_above(fb));
    let best = if (rb.volume - alpha).abs() <= (below.volume - alpha).abs() { rb } else { below };
    let exact = (best.volume - alpha).abs() <= 1e-12;
    Some((fb, best, exact))
}

/// Solve `p(f) = alpha` on the bracket `[fa, fb]` with submerged corners
/// `wet`, where `p(fa) = p0 >= alpha >= p3 = p(fb)` (see [`iso_value`]).
fn solve_bracket(
    v: &[f64; 8],
    fa: f64,
    fb: f64,
    wet: &[bool; 8],
    p0: f64,
    p3: f64,
    alpha: f64,
) -> (f64, CubeCut, bool) {
    let at = |s: f64| fa + (fb - fa) * (s / 3.0);
    // Exact cubic through s = 0, 1, 2, 3 (f = fa .. fb), Newton form.
    let p1 = volume_with(v, at(1.0), wet);
    let p2 = volume_with(v, at(2.0), wet);
    let d1 = p1 - p0;
    let d2 = p2 - 2.0 * p1 + p0;
    let d3 = p3 - 3.0 * p2 + 3.0 * p1 - p0;
    let poly = |s: f64| p0 + s * (d1 + (s - 1.0) * (0.5 * d2 + (s - 2.0) * d3 / 6.0));
    let dpoly = |s: f64| {
        // d/ds of s (d1 + (s - 1)(d2/2 + (s - 2) d3/6)).
        d1 + (s - 1.0) * (0.5 * d2 + (s - 2.0) * d3 / 6.0)
            + s * ((0.5 * d2 + (s - 2.0) * d3 / 6.0) + (s - 1.0) * d3 / 6.0)
    };
    // Safeguarded Newton on the cubic in [0, 3], keeping p(a) > alpha >=
    // p(b) (bisection converges to a root even where p is not monotone).
    let (mut a, mut b) = (0.0, 3.0);
    let mut s = if p0 > p3 { (3.0 * (p0 - alpha) / (p0 - p3)).clamp(0.0, 3.0) } else { 1.5 };
    for _ in 0..100 {
        let g = poly(s) - alpha;
        if g > 0.0 {
            a = s;
        } else {
            b = s;
        }
        if g.abs() <= 1e-17 || b - a <= 1e-15 {
            break;
        }
        let dp = dpoly(s);
        let sn = if dp < 0.0 { s - g / dp } else { f64::NAN };
        s = if sn > a && sn < b { sn } else { 0.5 * (a + b) };
    }
    // Polish against the true volume (the cubic carries the samples'
    // round-off): a few safeguarded Newton steps, keeping the best.
    let mut best = (s, cut_with::<true>(v, at(s), wet));
    for _ in 0..4 {
        let err = best.1.volume - alpha;
        if err.abs() <= 1e-15 {
            break;
        }
        let dp = dpoly(best.0);
        if dp >= 0.0 || dp.is_nan() {
            break;
        }
        let sn = (best.0 - err / dp).clamp(0.0, 3.0);
        let cand = cut_with::<true>(v, at(sn), wet);
        if (cand.volume - alpha).abs() < err.abs() {
            best = (sn, cand);
        } else {
            break;
        }
    }
    let exact = (best.1.volume - alpha).abs() <= 1e-12;
    (at(best.0), best.1, exact)
}

/// The isoface of a cell: iso-value and plane data for advection and for
/// surface-tension / laser-absorption code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoFace3 {
    /// The iso-value `f*`.
    pub value: f64,
    /// Isoface centre (area-weighted centroid of its fan triangles),
    /// unit-cell coordinates from the cell's lower corner (multiply by h and
    /// add the corner for metres).
    pub centre: [f64; 3],
    /// Unit normal out of the metal (the normalised area vector).
    pub normal: [f64; 3],
    /// Isoface area (sum of the fan triangles), in h^2 (multiply by h^2 for
    /// m^2).
    pub area: f64,
    /// Whether the cut holds alpha to 1e-12 (false where alpha falls in a
    /// jump of the cut volume; see [`iso_value`]).
    pub exact: bool,
}

/// The isoface of a unit cube with corner values `v` (corner `b` at
/// `(b & 1, (b >> 1) & 1, b >> 2)`) holding the fraction `alpha`: the 3-D
/// counterpart of [`super::super::isoadvector::iso_face`]. `None` where
/// [`iso_value`] is `None` or the isoface has no area.
pub fn iso_face3(v: &[f64; 8], alpha: f64) -> Option<IsoFace3> {
    let (value, cut, exact) = iso_value(v, alpha)?;
    let s = cut.area_vector;
    let nn = norm(s);
    if nn <= 0.0 || !nn.is_finite() {
        return None;
    }
    Some(IsoFace3 { value, centre: cut.centre, normal: [s[0] / nn, s[1] / nn, s[2] / nn], area: cut.area, exact })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_volume_alone_has_the_bits_of_the_full_cut() {
        // Corner values from a fixed linear congruential sequence, cut at
        // every bracket end and inside, with every corner pattern.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let v: [f64; 8] = std::array::from_fn(|_| next());
            let f = next();
            let wet: [bool; 8] = std::array::from_fn(|b| v[b] >= f);
            let full = cut_with::<true>(&v, f, &wet).volume;
            assert_eq!(volume_with(&v, f, &wet).to_bits(), full.to_bits(), "{v:?} at {f}");
        }
    }
}
