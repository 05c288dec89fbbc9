//! isoAdvector in 2-D (Roenby, Bredmose & Jasak 2016, R. Soc. Open Sci.
//! 3:160405), written for uniform Cartesian grids.
//!
//! Per step:
//! 1. Vertex values: alpha interpolated to cell corners (section 3.1; on a
//!    uniform grid the inverse-distance weights are equal, so the mean of the
//!    four cells around the vertex; ghosts wrap or copy for walls).
//! 2. Surface cells (`surface_tol < alpha < 1 - surface_tol`): the iso-value
//!    `f*` whose isoline, by linear interpolation of the vertex values along
//!    the cell edges, cuts off the fraction alpha of the cell (section 3.2,
//!    eq. 3.1). The cut area as a function of `f` is piecewise quadratic in
//!    2-D (the cut points move linearly in `f` between vertex values, and the
//!    shoelace area is bilinear in them), so after bracketing `f*` between
//!    two sorted vertex values it is found exactly from a quadratic through
//!    three samples (the 2-D counterpart of the paper's cubic fit +
//!    Newton polish, section 3.2).
//! 3. The isoface centre `x_S`, unit normal `n_S` (out of the metal) and
//!    normal speed `U_n = U(x_S) . n_S`, U interpolated linearly from the
//!    cell's face velocities (section 3.3, eq. 3.4).
//! 4. Face fluxes (section 3.3, eqs. 3.5-3.9): the isoline is moved along
//!    `n_S` at `U_n` over the step; on each outflow face of a surface cell the
//!    submerged face length is then a clamped linear function of time, whose
//!    time integral is taken exactly; the flux is
//!    `dV_f = phi_f int_0^dt L(t)/|S_f| dt`. Outflow faces of bulk cells carry
//!    `alpha_donor phi_f dt`.
//! 5. Update `alpha -= sum_f dV_f / V` (unsplit; the field is divergence-free).
//! 6. Bounding, conservative by construction (flux form, written for this
//!    code; it replaces the paper's redistribution + clipping, section 3.5).
//!    Only cells that would leave [0, 1] are touched: such a cell scales its
//!    outflow fluxes so that the metal leaving equals its content plus its
//!    inflow (undershoot) or the gas leaving (`|C_f| - F_f` per face) equals
//!    its gas content plus gas inflow (overshoot), so it ends at exactly 0
//!    or 1. That changes its neighbours' inflow, so this is repeated; after
//!    `bound_sweeps / 2` passes the remaining offenders use the strict form
//!    (inflow ignored: metal out <= alpha, gas out <= 1 - alpha), which bounds
//!    a cell whatever its neighbours do; both can hold because a
//!    divergence-free field at face Courant <= 1/2 has total outflow Courant
//!    <= 1 per 2-D cell. Every face flux stays one number shared by its two
//!    cells and in [0, |C_f|], so mass is conserved to round-off.
//! 7. Round-off clean-up, also conservative: a cell above 1 (below 0) by
//!    more than `bound_tol` passes its excess to (takes its deficit from) its
//!    neighbours, first the downwind ones in proportion to their outflow
//!    Courant numbers (which is equivalent to raising/lowering its outflow
//!    fluxes, in the spirit of the paper's section 3.5), then any neighbour,
//!    never pushing a neighbour out of [0, 1]. Every correction is a transfer
//!    between two cells, i.e. a change of one face flux, so the total is
//!    unchanged to round-off; this replaces the paper's final clipping,
//!    which loses mass. Repeated up to `bound_sweeps` times.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the grid layout

use super::normals::Padded;
use super::velocity::{Boundary, FaceView};
use super::Settings;
use crate::mesh::Grid;

/// Reusable buffers of the isoAdvector step.
#[derive(Debug, Clone, Default)]
pub struct IsoWork {
    pad: Padded,
    vert: Vec<f64>,
    /// Per cell: `[x_S, y_S, n_x, n_y, c_n]` (unit-cell coordinates, unit
    /// normal, normal displacement over the step in cell widths), valid
    /// where `surf` is true.
    iso: Vec<[f64; 5]>,
    surf: Vec<bool>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    anew: Vec<f64>,
}

impl IsoWork {
    /// The metal volume through every x- and y-face in the last step, in
    /// cell volumes (FaceVelocity layout, positive along +x and +y); the
    /// round-off clean-up of step 7 moves at most `bound_tol` per cell
    /// besides.
    pub fn fluxes(&self) -> [&[f64]; 2] {
        [&self.fx, &self.fy]
    }
}

/// The isoline of a cell: its cut points and derived plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoFace {
    /// The iso-value.
    pub value: f64,
    /// Centre of the isoface, unit-cell coordinates.
    pub centre: [f64; 2],
    /// Unit normal out of the metal (towards lower vertex values).
    pub normal: [f64; 2],
    /// Total isoface length, in cell widths.
    pub length: f64,
}

const CORNERS: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

/// Area of the part of the unit cell where the edge-linear interpolation
/// of the corner values `v` (counter-clockwise from (0, 0)) is `>= f`.
pub fn submerged_area(v: &[f64; 4], f: f64) -> f64 {
    let mut poly = [[0.0; 2]; 8];
    let mut k = 0;
    for e in 0..4 {
        let (a, b) = (v[e], v[(e + 1) % 4]);
        let (p, q) = (CORNERS[e], CORNERS[(e + 1) % 4]);
        if a >= f {
            poly[k] = p;
            k += 1;
        }
        if (a >= f) != (b >= f) {
            let t = (f - a) / (b - a);
            poly[k] = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            k += 1;
        }
    }
    let mut area = 0.0;
    for e in 0..k {
        let (p, q) = (poly[e], poly[(e + 1) % k]);
        area += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * area
}

/// The iso-value whose isoline cuts the unit cell with corner values `v` at
/// fraction `alpha` (Roenby et al. 2016, section 3.2), and its isoface.
/// `None` when the corner values are all equal.
pub fn iso_face(v: &[f64; 4], alpha: f64) -> Option<IsoFace> {
    let mut w = *v;
    w.sort_by(f64::total_cmp);
    if w[3] <= w[0] || w[3].is_nan() {
        return None;
    }
    let s = [1.0, submerged_area(v, w[1]), submerged_area(v, w[2]), 0.0];
    // s is non-increasing in f: find the bracket s[k] >= alpha >= s[k + 1].
    let mut k = 0;
    while k < 2 && !(s[k + 1] <= alpha && w[k + 1] > w[k]) {
        k += 1;
    }
    while k > 0 && w[k + 1] <= w[k] {
        k -= 1;
    }
    let (fa, fb) = (w[k], w[k + 1]);
    let (s0, s1) = (s[k], s[k + 1]);
    let sm = submerged_area(v, 0.5 * (fa + fb));
    let a = 2.0 * s1 + 2.0 * s0 - 4.0 * sm;
    let b = 4.0 * sm - 3.0 * s0 - s1;
    let c = s0 - alpha;
    let in01 = |t: f64| t.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&t);
    let t = if a.abs() <= 1e-13 * (b.abs() + 1e-300) {
        -c / b
    } else {
        let disc = (b * b - 4.0 * a * c).max(0.0);
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        let (r1, r2) = (q / a, c / q);
        if in01(r1) {
            r1
        } else {
            r2
        }
    };
    let t = if in01(t) {
        t.clamp(0.0, 1.0)
    } else {
        // Safeguard: bisection on the monotone cut area.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if submerged_area(v, fa + mid * (fb - fa)) > alpha {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let f = fa + t * (fb - fa);
    // Isoface: segments from each "exit" cut (submerged -> dry, walking
    // counter-clockwise) to the next "entry" cut; outward normal of a
    // counter-clockwise polygon edge d is (d_y, -d_x).
    let mut cuts = [([0.0; 2], false); 4];
    let mut m = 0;
    for e in 0..4 {
        let (va, vb) = (v[e], v[(e + 1) % 4]);
        if (va >= f) != (vb >= f) {
            let tt = (f - va) / (vb - va);
            let (p, q) = (CORNERS[e], CORNERS[(e + 1) % 4]);
            cuts[m] = ([p[0] + tt * (q[0] - p[0]), p[1] + tt * (q[1] - p[1])], va >= f);
            m += 1;
        }
    }
    let (mut nx, mut ny, mut cx, mut cy, mut len) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for e in 0..m {
        let (p, exit) = cuts[e];
        if !exit {
            continue;
        }
        let q = cuts[(e + 1) % m].0;
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let l = dx.hypot(dy);
        nx += dy;
        ny -= dx;
        cx += l * 0.5 * (p[0] + q[0]);
        cy += l * 0.5 * (p[1] + q[1]);
        len += l;
    }
    let nn = nx.hypot(ny);
    if nn.is_nan() || len.is_nan() || nn <= 0.0 || len <= 0.0 {
        return None;
    }
    Some(IsoFace { value: f, centre: [cx / len, cy / len], normal: [nx / nn, ny / nn], length: len })
}

/// `int_0^1 clamp(a + b t, 0, 1) dt`, exactly.
#[inline]
fn mean_clamp(a: f64, b: f64) -> f64 {
    if b.abs() < 1e-12 {
        return (a + 0.5 * b).clamp(0.0, 1.0);
    }
    let g = |z: f64| {
        if z <= 0.0 {
            0.0
        } else if z < 1.0 {
            0.5 * z * z
        } else {
            z - 0.5
        }
    };
    ((g(a + b) - g(a)) / b).clamp(0.0, 1.0)
}

/// Time-averaged submerged fraction over the step of the face
/// `p0 + s e, s in [0, 1]` of a cell whose isoline (centre `xs`, unit normal
/// `n`) moves `cn` cell widths along `n` (Roenby et al. 2016, eqs. 3.6-3.9).
#[inline]
fn face_fraction(iso: &[f64; 5], p0: [f64; 2], e: [f64; 2]) -> f64 {
    let (xs, ys, nx, ny, cn) = (iso[0], iso[1], iso[2], iso[3], iso[4]);
    let g = nx * e[0] + ny * e[1];
    let d0 = nx * (xs - p0[0]) + ny * (ys - p0[1]);
    if g > 1e-12 {
        mean_clamp(d0 / g, cn / g)
    } else if g < -1e-12 {
        1.0 - mean_clamp(d0 / g, cn / g)
    } else if cn == 0.0 {
        if d0 >= 0.0 {
            1.0
        } else {
            0.0
        }
    } else {
        let ts = -d0 / cn;
        if cn > 0.0 {
            (1.0 - ts).clamp(0.0, 1.0)
        } else {
            ts.clamp(0.0, 1.0)
        }
    }
}

/// One isoAdvector step of a 2-D field; returns (cell limitings of the
/// flux-form bounding, volume moved by the round-off clean-up in cell
/// volumes).
pub fn iso_step(
    grid: &Grid,
    alpha: &mut [f64],
    vel: &FaceView,
    dt: f64,
    st: &Settings,
    w: &mut IsoWork,
) -> (usize, f64) {
    let (nx, ny) = (grid.nx, grid.ny);
    let k = dt / grid.cell_size;
    let periodic = vel.boundary == Boundary::Periodic;
    let tol = st.surface_tol;
    w.pad.fill(grid, alpha, vel.boundary);
    let s = w.pad.stride;
    // 1. Vertex values.
    let sv = nx + 1;
    w.vert.resize(sv * (ny + 1), 0.0);
    {
        let p = &w.pad.a;
        for j in 0..=ny {
            for i in 0..=nx {
                let q = i + s * j;
                w.vert[i + sv * j] = 0.25 * (p[q] + p[q + 1] + p[q + s] + p[q + s + 1]);
            }
        }
    }
    // 2-3. Isofaces of the surface cells.
    w.iso.resize(nx * ny, [0.0; 5]);
    w.surf.clear();
    w.surf.resize(nx * ny, false);
    for j in 0..ny {
        for i in 0..nx {
            let c = i + nx * j;
            let a = alpha[c];
            if !(a > tol && a < 1.0 - tol) {
                continue;
            }
            let q = i + sv * j;
            let v = [w.vert[q], w.vert[q + 1], w.vert[q + sv + 1], w.vert[q + sv]];
            if let Some(face) = iso_face(&v, a) {
                let [xs, ys] = face.centre;
                let ul = vel.u[i + (nx + 1) * j];
                let ur = vel.u[i + 1 + (nx + 1) * j];
                let vb = vel.v[c];
                let vt = vel.v[c + nx];
                let us = (ul + (ur - ul) * xs) * k;
                let vs = (vb + (vt - vb) * ys) * k;
                let [n0, n1] = face.normal;
                w.iso[c] = [xs, ys, n0, n1, us * n0 + vs * n1];
                w.surf[c] = true;
            }
        }
    }
    // 4. Face fluxes (alpha units, + along the axis).
    w.fx.resize((nx + 1) * ny, 0.0);
    w.fy.resize(nx * (ny + 1), 0.0);
    for j in 0..ny {
        for i in 0..=nx {
            let f = i + (nx + 1) * j;
            let c = vel.u[f] * k;
            let donor = upwind_cell(c, i, nx, periodic);
            w.fx[f] = match donor {
                None => 0.0,
                Some(di) => {
                    let d = di + nx * j;
                    if w.surf[d] {
                        let p0 = if c > 0.0 { [1.0, 0.0] } else { [0.0, 0.0] };
                        c * face_fraction(&w.iso[d], p0, [0.0, 1.0])
                    } else {
                        c * alpha[d]
                    }
                }
            };
        }
    }
    for j in 0..=ny {
        for i in 0..nx {
            let f = i + nx * j;
            let c = vel.v[f] * k;
            let donor = upwind_cell(c, j, ny, periodic);
            w.fy[f] = match donor {
                None => 0.0,
                Some(dj) => {
                    let d = i + nx * dj;
                    if w.surf[d] {
                        let p0 = if c > 0.0 { [0.0, 1.0] } else { [0.0, 0.0] };
                        c * face_fraction(&w.iso[d], p0, [1.0, 0.0])
                    } else {
                        c * alpha[d]
                    }
                }
            };
        }
    }
    // 5a. Periodic twins of the boundary faces hold the donor's value.
    if periodic {
        // The last face of a row is the first: keep the donor's copy.
        for j in 0..ny {
            let (a, b) = ((nx + 1) * j, (nx + 1) * j + nx);
            if vel.u[a] > 0.0 {
                w.fx[a] = w.fx[b];
            } else {
                w.fx[b] = w.fx[a];
            }
        }
        for i in 0..nx {
            let (a, b) = (i, i + nx * ny);
            if vel.v[a] > 0.0 {
                w.fy[a] = w.fy[b];
            } else {
                w.fy[b] = w.fy[a];
            }
        }
    }
    // 5-6a. Update with flux-form bounding.
    let limited = limit_fluxes(grid, alpha, vel, k, periodic, st, w);
    alpha.copy_from_slice(&w.anew);
    // 6. Bounding.
    (limited, bound(grid, alpha, vel, periodic, st))
}

/// The four faces of cell (i, j): (array 0 = x / 1 = y, face index, sign
/// of the outward direction along the axis).
#[inline]
fn cell_faces(nx: usize, i: usize, j: usize) -> [(usize, usize, f64); 4] {
    let c = i + nx * j;
    let xl = i + (nx + 1) * j;
    [(0, xl + 1, 1.0), (0, xl, -1.0), (1, c + nx, 1.0), (1, c, -1.0)]
}

/// Write a face flux, and its periodic twin (the first and last face of a
/// row or column are one face).
#[inline]
fn set_flux(w: &mut IsoWork, grid: &Grid, periodic: bool, arr: usize, f: usize, val: f64) {
    let (nx, ny) = (grid.nx, grid.ny);
    if arr == 0 {
        w.fx[f] = val;
        if periodic {
            let i = f % (nx + 1);
            if i == 0 {
                w.fx[f + nx] = val;
            } else if i == nx {
                w.fx[f - nx] = val;
            }
        }
    } else {
        w.fy[f] = val;
        if periodic {
            if f < nx {
                w.fy[f + nx * ny] = val;
            } else if f >= nx * ny {
                w.fy[f - nx * ny] = val;
            }
        }
    }
}

/// Limit the outflow fluxes of cell `c` = (i, j) so that it ends the step in
/// [0, 1] (module docs, step 6). `strict`: ignore the inflow (a guarantee
/// whatever the neighbours do); otherwise count the current inflow.
#[allow(clippy::too_many_arguments)]
fn limit_cell(
    grid: &Grid,
    alpha: f64,
    anew: f64,
    vel: &FaceView,
    k: f64,
    periodic: bool,
    i: usize,
    j: usize,
    strict: bool,
    w: &mut IsoWork,
) {
    let faces = cell_faces(grid.nx, i, j);
    let (mut out, mut cap, mut inn, mut cap_in) = (0.0, 0.0, 0.0, 0.0);
    let mut fl = [0.0; 4];
    let mut co = [0.0; 4];
    for (q, &(arr, f, sg)) in faces.iter().enumerate() {
        co[q] = sg * k * if arr == 0 { vel.u[f] } else { vel.v[f] };
        fl[q] = sg * if arr == 0 { w.fx[f] } else { w.fy[f] };
        if co[q] > 0.0 {
            out += fl[q];
            cap += co[q];
        } else if co[q] < 0.0 {
            inn -= fl[q];
            cap_in -= co[q];
        }
    }
    let a = alpha.clamp(0.0, 1.0);
    let (inn, gas_in) = if strict { (0.0, 0.0) } else { (inn, cap_in - inn) };
    let metal_target = a + inn;
    let gas_target = (1.0 - a) + gas_in;
    let gas_out = cap - out;
    let (metal, ratio) = if anew < 0.0 || out > metal_target {
        (true, if out > 0.0 { (metal_target / out).clamp(0.0, 1.0) } else { 0.0 })
    } else if gas_out > gas_target {
        (false, if gas_out > 0.0 { (gas_target / gas_out).clamp(0.0, 1.0) } else { 0.0 })
    } else {
        return;
    };
    for (q, &(arr, f, sg)) in faces.iter().enumerate() {
        if co[q] > 0.0 {
            let v = if metal { fl[q] * ratio } else { co[q] - (co[q] - fl[q]) * ratio };
            set_flux(w, grid, periodic, arr, f, sg * v);
        }
    }
}

/// Flux-form bounding (module docs, step 6): returns the number of cell
/// limitings done; leaves the updated field in `w.anew`.
fn limit_fluxes(
    grid: &Grid,
    alpha: &[f64],
    vel: &FaceView,
    k: f64,
    periodic: bool,
    st: &Settings,
    w: &mut IsoWork,
) -> usize {
    let (nx, ny) = (grid.nx, grid.ny);
    let passes = st.bound_sweeps.max(2);
    let mut limited = 0;
    let tol = st.bound_tol;
    w.anew.resize(nx * ny, 0.0);
    for pass in 0..=passes {
        for j in 0..ny {
            for i in 0..nx {
                let c = i + nx * j;
                let fxr = (nx + 1) * j + i;
                w.anew[c] = alpha[c] - ((w.fx[fxr + 1] - w.fx[fxr]) + (w.fy[c + nx] - w.fy[c]));
            }
        }
        if pass == passes {
            break;
        }
        let mut any = false;
        for c in 0..nx * ny {
            let an = w.anew[c];
            if an < -tol || an > 1.0 + tol {
                any = true;
                limited += 1;
                limit_cell(grid, alpha[c], an, vel, k, periodic, c % nx, c / nx, pass >= passes / 2, w);
            }
        }
        if !any {
            break;
        }
    }
    limited
}

/// The conservative bounding redistribution (module docs, step 7).
fn bound(grid: &Grid, alpha: &mut [f64], vel: &FaceView, periodic: bool, st: &Settings) -> f64 {
    let (nx, ny) = (grid.nx, grid.ny);
    let tol = st.bound_tol;
    let mut moved = 0.0;
    for _ in 0..st.bound_sweeps {
        let mut any = false;
        for c in 0..nx * ny {
            let a = alpha[c];
            if a <= 1.0 + tol && a >= -tol {
                continue;
            }
            any = true;
            let (i, j) = (c % nx, c / nx);
            // Neighbours with their outflow velocity from c (> 0: downwind).
            let mut nb = [(usize::MAX, 0.0f64); 4];
            let right = if i + 1 < nx {
                Some(c + 1)
            } else if periodic {
                Some(c + 1 - nx)
            } else {
                None
            };
            let left = if i > 0 {
                Some(c - 1)
            } else if periodic {
                Some(c + nx - 1)
            } else {
                None
            };
            let up = if j + 1 < ny {
                Some(c + nx)
            } else if periodic {
                Some(i)
            } else {
                None
            };
            let down = if j > 0 {
                Some(c - nx)
            } else if periodic {
                Some(i + nx * (ny - 1))
            } else {
                None
            };
            let ur = vel.u[i + 1 + (nx + 1) * j];
            let ul = vel.u[i + (nx + 1) * j];
            let vt = vel.v[c + nx];
            let vb = vel.v[c];
            for (slot, (n, out)) in nb.iter_mut().zip([(right, ur), (left, -ul), (up, vt), (down, -vb)]) {
                if let Some(n) = n {
                    *slot = (n, out);
                }
            }
            let over = a > 1.0;
            let mut need = if over { a - 1.0 } else { -a };
            // Capacity of a neighbour: room to 1 (excess) or its content (deficit).
            let cap = |x: f64| if over { (1.0 - x).max(0.0) } else { x.max(0.0) };
            for phase in 0..2 {
                if need <= 0.0 {
                    break;
                }
                let weight = |out: f64| if phase == 0 { out.max(0.0) } else { 1.0 };
                let total: f64 = nb.iter().filter(|(n, _)| *n != usize::MAX).map(|&(_, o)| weight(o)).sum();
                if total <= 0.0 {
                    continue;
                }
                let want = need;
                for &(n, o) in &nb {
                    if n == usize::MAX || weight(o) <= 0.0 {
                        continue;
                    }
                    let t = (want * weight(o) / total).min(cap(alpha[n]));
                    if t <= 0.0 {
                        continue;
                    }
                    if over {
                        alpha[n] += t;
                        alpha[c] -= t;
                    } else {
                        alpha[n] -= t;
                        alpha[c] += t;
                    }
                    need -= t;
                    moved += t;
                }
            }
        }
        if !any {
            break;
        }
    }
    moved
}

/// The upwind (donor) cell index along one axis of face `face` (0..=n) for
/// a flux `c`: the cell below for c > 0, above for c < 0, wrapping when
/// periodic; none for no flux or a closed box face (also the 3-D scheme's).
pub(super) fn upwind_cell(c: f64, face: usize, n: usize, periodic: bool) -> Option<usize> {
    if c > 0.0 {
        if face > 0 {
            Some(face - 1)
        } else if periodic {
            Some(n - 1)
        } else {
            None
        }
    } else if c < 0.0 {
        if face < n {
            Some(face)
        } else if periodic {
            Some(0)
        } else {
            None
        }
    } else {
        None
    }
}
