//! isoAdvector in 3-D (Roenby, Bredmose & Jasak 2016, R. Soc. Open Sci.
//! 3:160405), written for uniform Cartesian grids (`nz >= 3`); the 2-D
//! version is [`super::isoadvector`].
//!
//! Per step:
//! 1. Vertex values: alpha interpolated to cell corners (section 3.1; on a
//!    uniform grid the inverse-distance weights are equal, so the mean of the
//!    eight cells around the vertex; ghosts wrap for periodic boxes and copy
//!    the boundary cell for walls).
//! 2. Surface cells (`surface_tol < alpha < 1 - surface_tol`): the iso-value
//!    `f*` whose isosurface, by linear interpolation of the vertex values
//!    along the twelve cube edges, cuts off the fraction alpha of the cell
//!    (section 3.2, eq. 3.1): the cut volume is piecewise cubic in `f`
//!    between sorted vertex values, so after bracketing it is fitted exactly
//!    through four samples and solved by safeguarded Newton, then polished
//!    against the true cut volume (see [`cut`] for the exact polyhedral
//!    volume of the non-planar isoface).
//! 3. The isoface centre `x_S` (area-weighted centroid of its fan
//!    triangles), unit normal `n_S` (its area vector, out of the metal) and
//!    normal speed `U_n = U(x_S) . n_S`, U interpolated linearly in each
//!    direction from the cell's two face velocities (section 3.3, eq. 3.4).
//! 4. Face fluxes (section 3.3, eqs. 3.5-3.9): the isoface is replaced by the
//!    plane through `x_S` with normal `n_S` moving along `n_S` at `U_n`; the
//!    submerged part of an outflow face at time `t` is
//!    `{x in face : n_S . (x - x_S) <= U_n t}`. Its area is piecewise
//!    quadratic in `t` (between the times the plane passes the face's
//!    vertices), and its time integral over the step is exactly the volume of
//!    the unit box `(a, b, s)` (face coordinates, time / dt) under the plane
//!    `n_a a + n_b b - c_n s <= n_S . (x_S - p_0)` (with `c_n = U_n dt / h`),
//!    which [`super::plic3d::box_volume`] computes exactly (piecewise
//!    Gauss-Legendre, exact for the cubic pieces). The flux is
//!    `dV_f = phi_f int_0^dt A(t) / |S_f| dt`. Outflow faces of bulk cells
//!    carry `alpha_donor phi_f dt`.
//! 5. Update `alpha -= sum_f dV_f / V` (unsplit; the field must be
//!    divergence-free).
//! 6. Bounding by flux-form limiting, conservative by construction (written
//!    for this code in place of the paper's redistribution + clipping,
//!    section 3.5; the same as the 2-D code): a cell that would leave [0, 1]
//!    scales its outflow fluxes so that the metal (undershoot) or gas
//!    (overshoot, `|C_f| - F_f` per face) leaving equals its content plus the
//!    inflow; repeated, and after `bound_sweeps / 2` passes the strict form
//!    (inflow ignored: metal out <= alpha, gas out <= 1 - alpha) is used,
//!    which bounds a cell whatever its neighbours do. Both strict sides hold
//!    at once when the cell's total outflow Courant number
//!    `sum_out |u_f| dt / h` is at most 1. In 3-D a divergence-free field at
//!    face Courant number `C` gives a total outflow of at most `3 C` per cell
//!    (at most three of the six faces' worth), so **face Courant <= 1/3
//!    guarantees boundedness**; at the default limit 1/2 the total may reach
//!    1.5, and the guarantee holds only for cells whose own total outflow
//!    Courant number is <= 1 (most cells of the benchmark flows; the rest are
//!    handled by step 7 and any residual is reported in
//!    [`super::StepStats::alpha_min`] / `alpha_max`, never clipped). Every
//!    face flux stays one number shared by its two cells, so mass is
//!    conserved to round-off.
//! 7. Round-off clean-up, also conservative: a cell above 1 (below 0) by more
//!    than `bound_tol` passes its excess to (takes its deficit from) its six
//!    neighbours, first the downwind ones in proportion to their outflow
//!    velocity, then any, never pushing a neighbour out of [0, 1]; each
//!    correction is a transfer between two cells, so the total is unchanged
//!    to round-off.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the grid layout

mod bound;
pub mod cut;

pub use cut::{cube_cut, iso_face3, iso_value, CubeCut, IsoFace3};

use super::isoadvector::upwind_cell;
use super::plic3d::{box_volume, Padded3};
use super::velocity::{Boundary, FaceView};
use super::{Settings, VofError};
use crate::mesh::vector::dot;
use crate::mesh::Grid;
use rayon::prelude::*;

/// Reusable buffers of the 3-D isoAdvector step.
#[derive(Debug, Clone, Default)]
pub struct IsoWork3 {
    pad: Padded3,
    vert: Vec<f64>,
    /// Per cell: `[x_S, y_S, z_S, n_x, n_y, n_z, c_n]` (unit-cell
    /// coordinates, unit normal, normal displacement over the step in cell
    /// widths), valid where `surf` is true.
    iso: Vec<[f64; 7]>,
    surf: Vec<bool>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    fz: Vec<f64>,
    anew: Vec<f64>,
}

impl IsoWork3 {
    /// The metal volume through every face in the last step, in cell
    /// volumes (FaceVelocity layout, positive along the axes).
    pub fn fluxes(&self) -> [&[f64]; 3] {
        [&self.fx, &self.fy, &self.fz]
    }
}

/// Vertex values of a padded field: vertex (i, j, k), `i in 0..=nx`, at
/// `i + (nx + 1) (j + (ny + 1) k)`.
fn vertex_values(grid: &Grid, pad: &Padded3, vert: &mut Vec<f64>) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let (sx, sxy) = (pad.s[0], pad.s[1]);
    let (vx, vxy) = (nx + 1, (nx + 1) * (ny + 1));
    vert.resize(vxy * (nz + 1), 0.0);
    let p = &pad.a;
    vert.par_chunks_mut(vxy).enumerate().for_each(|(k, plane)| {
        for j in 0..=ny {
            for i in 0..=nx {
                let q = i + sx * j + sxy * k;
                let s = p[q] + p[q + 1] + p[q + sx] + p[q + sx + 1];
                let t = p[q + sxy] + p[q + sxy + 1] + p[q + sxy + sx] + p[q + sxy + sx + 1];
                plane[i + vx * j] = 0.125 * (s + t);
            }
        }
    });
}

/// The eight corner values of cell (i, j, k), corner `b = bx + 2 by + 4 bz`.
#[inline]
fn corners(grid: &Grid, vert: &[f64], i: usize, j: usize, k: usize) -> [f64; 8] {
    let (vx, vxy) = (grid.nx + 1, (grid.nx + 1) * (grid.ny + 1));
    let q = i + vx * j + vxy * k;
    [
        vert[q],
        vert[q + 1],
        vert[q + vx],
        vert[q + vx + 1],
        vert[q + vxy],
        vert[q + vxy + 1],
        vert[q + vxy + vx],
        vert[q + vxy + vx + 1],
    ]
}

/// The isoface of cell `[i, j, k]` of a 3-D field (vertex values from the
/// eight cells around each corner, as in the step), for surface-tension and
/// laser code. `Ok(None)` for a cell that is not a surface cell
/// (`surface_tol` of [`Settings`]) or whose vertex values are flat.
pub fn cell_iso_face(
    grid: &Grid,
    alpha: &[f64],
    boundary: Boundary,
    cell: [usize; 3],
    surface_tol: f64,
) -> Result<Option<IsoFace3>, VofError> {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    if alpha.len() != grid.cells() {
        return Err(VofError::SizeMismatch { what: "alpha", expected: grid.cells(), got: alpha.len() });
    }
    if cell[0] >= nx || cell[1] >= ny || cell[2] >= nz || nz < 2 {
        return Err(VofError::BadSetup(format!("cell {cell:?} outside the grid {nx} x {ny} x {nz}")));
    }
    let a = alpha[grid.index(cell[0], cell[1], cell[2])];
    if !(a > surface_tol && a < 1.0 - surface_tol) {
        return Ok(None);
    }
    let wrap = |p: isize, n: usize| -> usize {
        if p < 0 {
            if boundary == Boundary::Periodic {
                n - 1
            } else {
                0
            }
        } else if p as usize >= n {
            if boundary == Boundary::Periodic {
                0
            } else {
                n - 1
            }
        } else {
            p as usize
        }
    };
    let mut v = [0.0; 8];
    for (b, vb) in v.iter_mut().enumerate() {
        let o = [(b & 1) as isize, ((b >> 1) & 1) as isize, ((b >> 2) & 1) as isize];
        let mut s = 0.0;
        for c in 0..8usize {
            let d = [(c & 1) as isize, ((c >> 1) & 1) as isize, ((c >> 2) & 1) as isize];
            let ii = wrap(cell[0] as isize + o[0] + d[0] - 1, nx);
            let jj = wrap(cell[1] as isize + o[1] + d[1] - 1, ny);
            let kk = wrap(cell[2] as isize + o[2] + d[2] - 1, nz);
            s += alpha[grid.index(ii, jj, kk)];
        }
        *vb = 0.125 * s;
    }
    Ok(iso_face3(&v, a))
}

/// Time-averaged submerged fraction over the step of the face of axis
/// `axis` at coordinate `side` (0 or 1) of a cell with plane data `iso`
/// (module docs, step 4).
#[inline]
fn face_fraction(iso: &[f64; 7], axis: usize, side: f64) -> f64 {
    let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
    let n = [iso[3], iso[4], iso[5]];
    let d0 = dot(n, [iso[0], iso[1], iso[2]]) - n[axis] * side;
    box_volume([n[a1], n[a2], -iso[6]], d0, [0.0; 3], [1.0; 3])
}

/// One isoAdvector step of a 3-D field (`nz >= 3`); returns (cell
/// limitings of the flux-form bounding, volume moved by the round-off
/// clean-up in cell volumes). The caller checks sizes and the Courant
/// number ([`super::Advector::advect`]).
pub fn iso_step3(
    grid: &Grid,
    alpha: &mut [f64],
    vel: &FaceView,
    dt: f64,
    st: &Settings,
    w: &mut IsoWork3,
) -> (usize, f64) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let ncell = nx * ny * nz;
    let kdt = dt / grid.cell_size;
    let periodic = vel.boundary == Boundary::Periodic;
    let tol = st.surface_tol;
    // 1. Vertex values.
    w.pad.fill(grid, alpha, vel.boundary);
    vertex_values(grid, &w.pad, &mut w.vert);
    // 2-3. Isofaces of the surface cells (each cell on its own: in
    // parallel by plane).
    w.iso.resize(ncell, [0.0; 7]);
    w.surf.clear();
    w.surf.resize(ncell, false);
    let vert = &w.vert;
    w.iso.par_chunks_mut(nx * ny).zip(w.surf.par_chunks_mut(nx * ny)).enumerate().for_each(|(k, (iso, surf))| {
        for j in 0..ny {
            for i in 0..nx {
                let (q, c) = (i + nx * j, i + nx * (j + ny * k));
                let a = alpha[c];
                if !(a > tol && a < 1.0 - tol) {
                    continue;
                }
                let v = corners(grid, vert, i, j, k);
                if let Some(face) = iso_face3(&v, a) {
                    let [xs, ys, zs] = face.centre;
                    let xl = i + (nx + 1) * (j + ny * k);
                    let yl = i + nx * (j + (ny + 1) * k);
                    let us = vel.u[xl] + (vel.u[xl + 1] - vel.u[xl]) * xs;
                    let vs = vel.v[yl] + (vel.v[yl + nx] - vel.v[yl]) * ys;
                    let ws = vel.w[c] + (vel.w[c + nx * ny] - vel.w[c]) * zs;
                    let [n0, n1, n2] = face.normal;
                    iso[q] = [xs, ys, zs, n0, n1, n2, (us * n0 + vs * n1 + ws * n2) * kdt];
                    surf[q] = true;
                }
            }
        }
    });
    // 4. Face fluxes (alpha units, + along the axis), each face on its own.
    w.fx.resize((nx + 1) * ny * nz, 0.0);
    w.fy.resize(nx * (ny + 1) * nz, 0.0);
    w.fz.resize(nx * ny * (nz + 1), 0.0);
    let (iso, surf) = (&w.iso, &w.surf);
    let flux = |c: f64, d: usize, axis: usize| -> f64 {
        if surf[d] {
            c * face_fraction(&iso[d], axis, if c > 0.0 { 1.0 } else { 0.0 })
        } else {
            c * alpha[d]
        }
    };
    w.fx.par_chunks_mut((nx + 1) * ny).zip(w.fy.par_chunks_mut(nx * (ny + 1))).enumerate().for_each(|(k, (fx, fy))| {
        for j in 0..ny {
            for i in 0..=nx {
                let q = i + (nx + 1) * j;
                let c = vel.u[q + (nx + 1) * ny * k] * kdt;
                fx[q] = match upwind_cell(c, i, nx, periodic) {
                    None => 0.0,
                    Some(di) => flux(c, di + nx * (j + ny * k), 0),
                };
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let q = i + nx * j;
                let c = vel.v[q + nx * (ny + 1) * k] * kdt;
                fy[q] = match upwind_cell(c, j, ny, periodic) {
                    None => 0.0,
                    Some(dj) => flux(c, i + nx * (dj + ny * k), 1),
                };
            }
        }
    });
    w.fz.par_chunks_mut(nx * ny).enumerate().for_each(|(k, fz)| {
        for j in 0..ny {
            for i in 0..nx {
                let q = i + nx * j;
                let c = vel.w[q + nx * ny * k] * kdt;
                fz[q] = match upwind_cell(c, k, nz, periodic) {
                    None => 0.0,
                    Some(dk) => flux(c, i + nx * (j + ny * dk), 2),
                };
            }
        }
    });
    // 5-6. Update with flux-form bounding, 7. clean-up.
    let limited = bound::limit_fluxes(grid, alpha, vel, kdt, periodic, st, w);
    alpha.copy_from_slice(&w.anew);
    (limited, bound::clean_up(grid, alpha, vel, periodic, st))
}
