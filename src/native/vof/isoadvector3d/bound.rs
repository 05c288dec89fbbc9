//! Mass-exact bounding of the 3-D isoAdvector step (module docs of
//! [`super`], steps 6-7): flux-form limiting of outflow faces, then a
//! conservative round-off clean-up; the 3-D form of the 2-D code in
//! [`crate::native::vof::isoadvector`].

use super::IsoWork3;
use crate::mesh::Grid;
use crate::native::vof::velocity::FaceView;
use crate::native::vof::Settings;
use rayon::prelude::*;

/// Which face array.
#[derive(Clone, Copy)]
pub(super) enum Axis {
    X,
    Y,
    Z,
}

/// The six faces of cell (i, j, k): (array, face index, sign of the outward
/// direction along the axis).
#[inline]
pub(super) fn cell_faces(grid: &Grid, i: usize, j: usize, k: usize) -> [(Axis, usize, f64); 6] {
    let (nx, ny) = (grid.nx, grid.ny);
    let xl = i + (nx + 1) * (j + ny * k);
    let yl = i + nx * (j + (ny + 1) * k);
    let c = i + nx * (j + ny * k);
    [
        (Axis::X, xl + 1, 1.0),
        (Axis::X, xl, -1.0),
        (Axis::Y, yl + nx, 1.0),
        (Axis::Y, yl, -1.0),
        (Axis::Z, c + nx * ny, 1.0),
        (Axis::Z, c, -1.0),
    ]
}

#[inline]
fn face_vel(vel: &FaceView, a: Axis, f: usize) -> f64 {
    match a {
        Axis::X => vel.u[f],
        Axis::Y => vel.v[f],
        Axis::Z => vel.w[f],
    }
}

#[inline]
fn face_flux(w: &IsoWork3, a: Axis, f: usize) -> f64 {
    match a {
        Axis::X => w.fx[f],
        Axis::Y => w.fy[f],
        Axis::Z => w.fz[f],
    }
}

/// Write a face flux and its periodic twin (the first and last face of a
/// row, column or pillar are one face).
#[inline]
fn set_flux(w: &mut IsoWork3, grid: &Grid, periodic: bool, a: Axis, f: usize, val: f64) {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    match a {
        Axis::X => {
            w.fx[f] = val;
            if periodic {
                let i = f % (nx + 1);
                if i == 0 {
                    w.fx[f + nx] = val;
                } else if i == nx {
                    w.fx[f - nx] = val;
                }
            }
        }
        Axis::Y => {
            w.fy[f] = val;
            if periodic {
                let j = (f / nx) % (ny + 1);
                if j == 0 {
                    w.fy[f + nx * ny] = val;
                } else if j == ny {
                    w.fy[f - nx * ny] = val;
                }
            }
        }
        Axis::Z => {
            w.fz[f] = val;
            if periodic {
                let k = f / (nx * ny);
                if k == 0 {
                    w.fz[f + nx * ny * nz] = val;
                } else if k == nz {
                    w.fz[f - nx * ny * nz] = val;
                }
            }
        }
    }
}

/// Limit the outflow fluxes of cell (i, j, k) so that it ends the step in
/// [0, 1]. `strict`: ignore the inflow (metal out <= alpha, gas out <=
/// 1 - alpha: a guarantee whatever the neighbours do, feasible for both
/// sides at once when the cell's total outflow Courant number is <= 1);
/// otherwise count the current inflow.
#[allow(clippy::too_many_arguments)]
fn limit_cell(
    grid: &Grid,
    alpha: f64,
    anew: f64,
    vel: &FaceView,
    kdt: f64,
    periodic: bool,
    ijk: [usize; 3],
    strict: bool,
    w: &mut IsoWork3,
) {
    let faces = cell_faces(grid, ijk[0], ijk[1], ijk[2]);
    let (mut out, mut cap, mut inn, mut cap_in) = (0.0, 0.0, 0.0, 0.0);
    let mut fl = [0.0; 6];
    let mut co = [0.0; 6];
    for (q, &(a, f, sg)) in faces.iter().enumerate() {
        co[q] = sg * kdt * face_vel(vel, a, f);
        fl[q] = sg * face_flux(w, a, f);
        if co[q] > 0.0 {
            out += fl[q];
            cap += co[q];
        } else if co[q] < 0.0 {
            inn -= fl[q];
            cap_in -= co[q];
        }
    }
    let al = alpha.clamp(0.0, 1.0);
    let (inn, gas_in) = if strict { (0.0, 0.0) } else { (inn, cap_in - inn) };
    let metal_target = al + inn;
    let gas_target = (1.0 - al) + gas_in;
    let gas_out = cap - out;
    let (metal, ratio) = if anew < 0.0 || out > metal_target {
        (true, if out > 0.0 { (metal_target / out).clamp(0.0, 1.0) } else { 0.0 })
    } else if gas_out > gas_target {
        (false, if gas_out > 0.0 { (gas_target / gas_out).clamp(0.0, 1.0) } else { 0.0 })
    } else {
        return;
    };
    for (q, &(a, f, sg)) in faces.iter().enumerate() {
        if co[q] > 0.0 {
            let val = if metal { fl[q] * ratio } else { co[q] - (co[q] - fl[q]) * ratio };
            set_flux(w, grid, periodic, a, f, sg * val);
        }
    }
}

/// Unsplit update with flux-form bounding: returns the number of cell
/// limitings done and leaves the updated field in `w.anew`.
pub(super) fn limit_fluxes(
    grid: &Grid,
    alpha: &[f64],
    vel: &FaceView,
    kdt: f64,
    periodic: bool,
    st: &Settings,
    w: &mut IsoWork3,
) -> usize {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let passes = st.bound_sweeps.max(2);
    let tol = st.bound_tol;
    let mut limited = 0;
    w.anew.resize(nx * ny * nz, 0.0);
    let mut flagged = Vec::new();
    for pass in 0..=passes {
        let (fx, fy, fz) = (&w.fx, &w.fy, &w.fz);
        w.anew.par_chunks_mut(nx).enumerate().for_each(|(q, row)| {
            let (j, k) = (q % ny, q / ny);
            let xr = (nx + 1) * (j + ny * k);
            let yr = nx * (j + (ny + 1) * k);
            let cr = nx * q;
            for (i, v) in row.iter_mut().enumerate() {
                let c = cr + i;
                let div = (fx[xr + i + 1] - fx[xr + i]) + (fy[yr + i + nx] - fy[yr + i]) + (fz[c + nx * ny] - fz[c]);
                *v = alpha[c] - div;
            }
        });
        if pass == passes {
            break;
        }
        // The cells out of range, in order (found in parallel; `anew` does
        // not change while they are limited one after the other).
        flagged.clear();
        flagged.par_extend(
            w.anew.par_iter().enumerate().filter(|&(_, &an)| an < -tol || an > 1.0 + tol).map(|(c, &an)| (c, an)),
        );
        if flagged.is_empty() {
            break;
        }
        for &(c, an) in &flagged {
            limited += 1;
            let ijk = [c % nx, (c / nx) % ny, c / (nx * ny)];
            limit_cell(grid, alpha[c], an, vel, kdt, periodic, ijk, pass >= passes / 2, w);
        }
    }
    limited
}

/// The conservative round-off clean-up: returns the volume moved (cell
/// volumes).
pub(super) fn clean_up(grid: &Grid, alpha: &mut [f64], vel: &FaceView, periodic: bool, st: &Settings) -> f64 {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let tol = st.bound_tol;
    let mut moved = 0.0;
    // Nothing to clean (the common case), found in parallel.
    if alpha.par_iter().all(|&a| a <= 1.0 + tol && a >= -tol) {
        return moved;
    }
    for _ in 0..st.bound_sweeps {
        let mut any = false;
        for c in 0..nx * ny * nz {
            let a = alpha[c];
            if a <= 1.0 + tol && a >= -tol {
                continue;
            }
            any = true;
            let (i, j, k) = (c % nx, (c / nx) % ny, c / (nx * ny));
            let step = |p: usize, n: usize, up: bool, stride: usize| -> Option<usize> {
                if up {
                    if p + 1 < n {
                        Some(c + stride)
                    } else if periodic {
                        Some(c + stride - n * stride)
                    } else {
                        None
                    }
                } else if p > 0 {
                    Some(c - stride)
                } else if periodic {
                    Some(c + (n - 1) * stride)
                } else {
                    None
                }
            };
            let faces = cell_faces(grid, i, j, k);
            let nbrs = [
                step(i, nx, true, 1),
                step(i, nx, false, 1),
                step(j, ny, true, nx),
                step(j, ny, false, nx),
                step(k, nz, true, nx * ny),
                step(k, nz, false, nx * ny),
            ];
            let mut nb = [(usize::MAX, 0.0f64); 6];
            for q in 0..6 {
                if let Some(n) = nbrs[q] {
                    let (ax, f, sg) = faces[q];
                    nb[q] = (n, sg * face_vel(vel, ax, f));
                }
            }
            let over = a > 1.0;
            let mut need = if over { a - 1.0 } else { -a };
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
