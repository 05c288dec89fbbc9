//! Advection of enthalpy with the flow (the `div(rho C U T)` and latent
//! `div(rho U alpha_m)` terms of Eq. 10, Wang et al. 2018), consistent with
//! the interface step: each face carries the metal volume `F_f` the VOF
//! scheme moved through it at the metal's volumetric enthalpy
//! `rho_1 (h_1(T) + L f_l(T))` and the rest of its volume flux `phi_f - F_f`
//! at the gas's `rho_2 C_2 T`, both at the upwind (donor) cell's
//! temperature. Sensible and latent heat travel with the metal that holds
//! them, so a moving melt pool carries its latent heat, and the cell
//! enthalpies change by face fluxes only: energy is conserved to round-off,
//! apart from what crosses an open box side (booked in
//! [`super::Ledger::advected_in_j`]). After the update the temperature is
//! recovered from the enthalpy with the new metal fraction.
//!
//! Each face's flux is one number in a face array, read by both its cells;
//! the cells sum their faces in parallel, each in the fixed order of a
//! face-by-face sweep ([`Frame::faces_of`]), so the result is the same bits
//! on any thread count (docs/performance.md#what-changed-the-step).

use super::{Energy, ThermalError};
use crate::material::thermal::ThermalLaw;
use crate::mesh::layout::face_index;
use crate::mesh::{CellBox, Grid};
use crate::native::interface::{first_metal_from_top, surface_density_into, ColumnSurfaces};
use crate::native::state::State;
use rayon::prelude::*;

/// Reusable buffers of [`Energy::advect`], on the touched box (the
/// region and one layer of cells around it; [`Frame`]) and on the region's
/// faces.
#[derive(Debug, Clone, Default)]
pub(super) struct AdvectionWork {
    /// Enthalpy per touched cell, J/m3.
    h: Vec<f64>,
    /// Energy flux along +axis per cell volume of each face of the region
    /// (0 where the volume flux is 0).
    flux: [Vec<f64>; 3],
    bounds: BoundsWork,
}

/// Reusable buffers of the local bounds ([`limit_outflow`]), per touched
/// cell.
#[derive(Debug, Clone, Default)]
struct BoundsWork {
    floor: Vec<f64>,
    ceiling: Vec<f64>,
    scale: Vec<f64>,
}

/// Face flux arrays (cell volumes per step) of the box `region`, in the
/// layout of [`crate::native::vof::FaceVelocity`] on the box's own grid
/// ([`CellBox::grid`]); the whole grid when the flow is solved everywhere.
pub struct AdvectionFluxes<'a> {
    /// The cells the fluxes cover. Outside it nothing moves.
    pub region: CellBox,
    /// Volume flux `U_f dt / h` through each face, cell volumes.
    pub volume: [&'a [f64]; 3],
    /// Metal volume moved through each face, cell volumes.
    pub metal: [&'a [f64]; 3],
}

/// One face of the region seen from a cell: the axis, the face's index in
/// the region's face layout, whether the cell is the face's upper cell
/// (the face is its low face), and the face's two cells (`None` beyond
/// the box side), as global indices.
#[derive(Clone, Copy)]
struct CellFace {
    d: usize,
    f: usize,
    upper_side: bool,
    lower: Option<usize>,
    upper: Option<usize>,
}

impl CellFace {
    /// The donor cell of a face with volume flux `phi`; across a box side
    /// the inflow comes at the inner cell's temperature (zero gradient).
    #[inline]
    fn donor(&self, phi: f64) -> usize {
        let d = if phi > 0.0 { self.lower.or(self.upper) } else { self.upper.or(self.lower) };
        // A face always has a cell on one side at least.
        d.unwrap_or(usize::MAX)
    }

    /// The face's other cell, seen from this one (`None` beyond the box).
    #[inline]
    fn neighbour(&self) -> Option<usize> {
        if self.upper_side {
            self.lower
        } else {
            self.upper
        }
    }
}

/// The grid, the region and the touched box, with the index maps between
/// them.
#[derive(Clone, Copy)]
struct Frame {
    g: Grid,
    region: CellBox,
    touched: CellBox,
    dims: usize,
}

impl Frame {
    /// Index in the touched box of the touched cell `q` (global coordinates).
    #[inline]
    fn local(&self, q: [usize; 3]) -> usize {
        let (lo, n) = (self.touched.lo, self.touched.n);
        (q[0] - lo[0]) + n[0] * ((q[1] - lo[1]) + n[1] * (q[2] - lo[2]))
    }

    /// Index in the touched box of the global cell `c`.
    #[inline]
    fn local_of(&self, c: usize) -> usize {
        let (nx, ny) = (self.g.nx, self.g.ny);
        self.local([c % nx, (c / nx) % ny, c / (nx * ny)])
    }

    /// The region's faces of the touched cell `q`, in the order the
    /// face-by-face sweep (axis by axis, each axis's faces in index order)
    /// meets them: per axis the low face, then the high face. Every sum
    /// over a cell's faces runs in this order, so it is bit-identical to
    /// that sweep's.
    #[inline]
    fn faces_of(&self, q: [usize; 3], mut visit: impl FnMut(CellFace)) {
        let (lo, n) = (self.region.lo, self.region.n);
        let lim = [self.g.nx, self.g.ny, self.g.nz];
        let stride = [1, self.g.nx, self.g.nx * self.g.ny];
        let c = q[0] + stride[1] * q[1] + stride[2] * q[2];
        for d in 0..self.dims {
            let across = (0..3).all(|e| e == d || (q[e] >= lo[e] && q[e] < lo[e] + n[e]));
            if !across {
                continue;
            }
            let mut fq: [usize; 3] = std::array::from_fn(|e| q[e].wrapping_sub(lo[e]));
            // The low face (this cell above it), at position q[d].
            if q[d] >= lo[d] && q[d] - lo[d] <= n[d] {
                let lower = (q[d] > 0).then(|| c - stride[d]);
                visit(CellFace { d, f: face_index(n, d, fq), upper_side: true, lower, upper: Some(c) });
            }
            // The high face (this cell below it), at position q[d] + 1.
            if q[d] + 1 >= lo[d] && q[d] + 1 - lo[d] <= n[d] {
                fq[d] = q[d] + 1 - lo[d];
                let upper = (q[d] + 1 < lim[d]).then(|| c + stride[d]);
                visit(CellFace { d, f: face_index(n, d, fq), upper_side: false, lower: Some(c), upper });
            }
        }
    }

    /// Face `fq` (region-local face coordinates) of axis `d` as seen from
    /// its lower cell: its index and its two cells (`None` beyond the box
    /// side), as global indices.
    #[inline]
    fn face(&self, d: usize, fq: [usize; 3]) -> CellFace {
        let (lo, n) = (self.region.lo, self.region.n);
        let lim = [self.g.nx, self.g.ny, self.g.nz];
        let stride = [1, self.g.nx, self.g.nx * self.g.ny];
        let q: [usize; 3] = std::array::from_fn(|e| fq[e] + lo[e]);
        let at = q[0] * stride[0] + q[1] * stride[1] + q[2] * stride[2];
        CellFace {
            d,
            f: face_index(n, d, fq),
            upper_side: false,
            lower: (q[d] > 0).then(|| at - stride[d]),
            upper: (q[d] < lim[d]).then_some(at),
        }
    }

    /// Run `per_cell(q, values)` over the touched cells `q` (global
    /// coordinates), in parallel by touched z-plane; `values` are the cell's
    /// entries of each of `arrays` (touched-box layout, sized here), mutable.
    fn for_cells<const K: usize>(
        &self,
        arrays: [&mut Vec<f64>; K],
        per_cell: impl Fn([usize; 3], [&mut f64; K]) + Sync,
    ) {
        let (lo, n) = (self.touched.lo, self.touched.n);
        let plane = n[0] * n[1];
        let mut chunks: Vec<Vec<&mut [f64]>> = (0..n[2]).map(|_| Vec::with_capacity(K)).collect();
        for a in arrays {
            a.resize(plane * n[2], 0.0);
            for (k, ch) in a.chunks_mut(plane).enumerate() {
                chunks[k].push(ch);
            }
        }
        chunks.into_par_iter().enumerate().for_each(|(k, mut planes)| {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let q = [lo[0] + i, lo[1] + j, lo[2] + k];
                    let l = i + n[0] * j;
                    let mut each = planes.iter_mut();
                    let vals: [&mut f64; K] =
                        std::array::from_fn(|_| &mut each.next().expect("one plane per array")[l]);
                    per_cell(q, vals);
                }
            }
        });
    }
}

impl Energy {
    /// Carry the enthalpy along with the flow for one step, then take the
    /// new metal fraction `alpha_new` (the whole grid: the VOF result of the
    /// same fluxes inside the region, the old fraction outside). Only the
    /// region and its neighbour cells are touched. Returns the energy that
    /// entered through the domain's sides, J.
    pub fn advect(
        &mut self,
        s: &mut State,
        alpha_new: &[f64],
        fluxes: &AdvectionFluxes<'_>,
    ) -> Result<f64, ThermalError> {
        let g = self.grid;
        let n = g.cells();
        let nz = g.nz;
        let dims = if nz == 1 { 2 } else { 3 };
        let r = fluxes.region;
        if !r.fits(&g) {
            return Err(ThermalError::Setup(format!("the advection region {r:?} is not inside the grid")));
        }
        let face_len = [(r.n[0] + 1) * r.n[1] * r.n[2], r.n[0] * (r.n[1] + 1) * r.n[2], r.n[0] * r.n[1] * (r.n[2] + 1)];
        if alpha_new.len() != n {
            return Err(ThermalError::Setup(format!("alpha_new has {} values for {n} cells", alpha_new.len())));
        }
        for (d, &len) in face_len.iter().enumerate().take(dims) {
            if fluxes.volume[d].len() != len || fluxes.metal[d].len() != len {
                return Err(ThermalError::Setup(format!("advection fluxes along axis {d} do not match the region")));
            }
        }
        let mut w = std::mem::take(&mut self.advection);
        let result = self.advect_with(s, alpha_new, fluxes, &mut w);
        self.advection = w;
        result
    }

    fn advect_with(
        &mut self,
        s: &mut State,
        alpha_new: &[f64],
        fluxes: &AdvectionFluxes<'_>,
        w: &mut AdvectionWork,
    ) -> Result<f64, ThermalError> {
        let g = self.grid;
        let dims = if g.nz == 1 { 2 } else { 3 };
        let law = self.law;
        // The cells a face of the region can change: the region and one
        // layer around it.
        let touched = fluxes.region.grown([1, 1, usize::from(dims == 3)], &g);
        let frame = Frame { g, region: fluxes.region, touched, dims };
        let (alpha, temperature) = (s.alpha(), &s.temperature);
        frame.for_cells([&mut w.h], |q, [h]| {
            let c = g.index(q[0], q[1], q[2]);
            *h = law.enthalpy(alpha[c], temperature[c]);
        });
        upwind_faces(&law, &s.temperature, &frame, fluxes, &mut w.flux);
        // The enthalpy change of every touched cell: the sum of its faces'
        // fluxes, in the sweep's order.
        let flux = &w.flux;
        frame.for_cells([&mut w.h], |q, [h]| {
            frame.faces_of(q, |cf| {
                if fluxes.volume[cf.d][cf.f] != 0.0 {
                    let e = flux[cf.d][cf.f];
                    if cf.upper_side {
                        *h += e;
                    } else {
                        *h -= e;
                    }
                }
            });
        });
        let local = Local { law: &law, temperature: &s.temperature, alpha_new };
        limit_outflow(&local, &frame, fluxes, &mut w.flux, &mut w.h, &mut w.bounds);
        let boundary_in = boundary_inflow(&frame, fluxes, &w.flux);
        temperatures_from_enthalpy(&law, s, alpha_new, &frame, &w.h)?;
        s.alpha_mut().copy_from_slice(alpha_new);
        self.refresh_interface(s);
        let boundary_j = boundary_in * g.cell_volume();
        s.ledger.advected_in_j += boundary_j;
        Ok(boundary_j)
    }

    /// Rebuild everything derived from alpha: the surface density, the
    /// beam's first-hit cells and column interfaces, conductances and
    /// capacities.
    pub(super) fn refresh_interface(&mut self, s: &State) {
        self.interface_of = s.alpha_generation();
        let g = self.grid;
        self.surface.resize(g.cells(), 0.0);
        surface_density_into(&g, s.alpha(), &mut self.surface);
        self.columns = ColumnSurfaces::new(&g, &self.surface);
        self.first_hit = first_metal_from_top(&g, s.alpha());
        self.update_conductivity(s);
        if let Some(inverse) = self.inverse_capacity.as_mut() {
            let law = self.law;
            inverse.par_iter_mut().zip(s.alpha().par_iter()).for_each(|(v, &a)| {
                *v = 1.0 / (a * law.metal_density * law.specific_heat[0] + (1.0 - a) * law.gas_capacity);
            });
        }
    }
}

/// The donor-cell energy flux of every face of the region with a flow:
/// the metal volume at the metal's enthalpy, the rest at the gas's,
/// both at the donor's temperature (in parallel by face plane).
fn upwind_faces(
    law: &ThermalLaw,
    temperature: &[f64],
    frame: &Frame,
    fluxes: &AdvectionFluxes<'_>,
    flux: &mut [Vec<f64>; 3],
) {
    let region = fluxes.region;
    for (d, flux_d) in flux.iter_mut().enumerate().take(frame.dims) {
        let mut fd = region.n;
        fd[d] += 1;
        flux_d.resize(fd[0] * fd[1] * fd[2], 0.0);
        flux_d.par_chunks_mut(fd[0] * fd[1]).enumerate().for_each(|(k, plane)| {
            for j in 0..fd[1] {
                for i in 0..fd[0] {
                    let cf = frame.face(d, [i, j, k]);
                    let phi = fluxes.volume[d][cf.f];
                    plane[i + fd[0] * j] = if phi == 0.0 {
                        0.0
                    } else {
                        let t = temperature[cf.donor(phi)];
                        let metal = fluxes.metal[d][cf.f];
                        metal * law.enthalpy(1.0, t) + (phi - metal) * law.enthalpy(0.0, t)
                    };
                }
            }
        });
    }
}

/// Recover each touched cell's temperature from its new enthalpy and
/// metal fraction, and update the peak temperature (in parallel by
/// plane; a failure names the first failing cell in index order).
fn temperatures_from_enthalpy(
    law: &ThermalLaw,
    s: &mut State,
    alpha_new: &[f64],
    frame: &Frame,
    h: &[f64],
) -> Result<(), ThermalError> {
    let g = frame.g;
    let (nx, ny) = (g.nx, g.ny);
    let (lo, n) = (frame.touched.lo, frame.touched.n);
    let plane = nx * ny;
    let clock = s.clock;
    let failed = s
        .temperature
        .par_chunks_mut(plane)
        .zip(s.peak.par_chunks_mut(plane))
        .enumerate()
        .skip(lo[2])
        .take(n[2])
        .filter_map(|(k, (t_plane, peak_plane))| {
            for j in lo[1]..lo[1] + n[1] {
                for i in lo[0]..lo[0] + n[0] {
                    let (p, c) = (i + nx * j, i + nx * (j + ny * k));
                    let a = alpha_new[c];
                    let t_old = t_plane[p];
                    let delta = h[frame.local([i, j, k])] - law.enthalpy(a, t_old);
                    match law.solve(a, t_old, delta, 0.0) {
                        Some(t) => t_plane[p] = t,
                        None => return Some((c, t_old)),
                    }
                    peak_plane[p] = peak_plane[p].max(t_plane[p]);
                }
            }
            None
        })
        .min_by_key(|&(c, _)| c);
    match failed {
        None => Ok(()),
        Some((c, temperature_k)) => Err(ThermalError::Unstable {
            step: clock.steps() + 1,
            time_s: clock.time(),
            i: c % nx,
            j: (c / nx) % ny,
            k: c / (nx * ny),
            temperature_k,
        }),
    }
}

/// The energy that entered through the domain's sides over the region's
/// faces on them, per cell volume, summed face by face in the sweep's order
/// (axis by axis, each axis's faces in index order).
fn boundary_inflow(frame: &Frame, fluxes: &AdvectionFluxes<'_>, flux: &[Vec<f64>; 3]) -> f64 {
    let region = frame.region;
    let lim = [frame.g.nx, frame.g.ny, frame.g.nz];
    let mut total = 0.0;
    for (d, flux_d) in flux.iter().enumerate().take(frame.dims) {
        let mut fd = region.n;
        fd[d] += 1;
        // Along d only the face positions on a domain side (low before
        // high, as in the sweep); across it every face.
        let ranges: [Vec<usize>; 3] = std::array::from_fn(|e| {
            if e == d {
                [0, region.n[d]].into_iter().filter(|&p| region.lo[d] + p == 0 || region.lo[d] + p == lim[d]).collect()
            } else {
                (0..fd[e]).collect()
            }
        });
        for &k in &ranges[2] {
            for &j in &ranges[1] {
                for &i in &ranges[0] {
                    let q = [i, j, k];
                    let f = face_index(region.n, d, q);
                    if fluxes.volume[d][f] == 0.0 {
                        continue;
                    }
                    // In through a low side, out through a high one.
                    if region.lo[d] + q[d] == 0 {
                        total += flux_d[f];
                    } else {
                        total -= flux_d[f];
                    }
                }
            }
        }
    }
    total
}

/// What the local bounds read: the law, the old temperatures and the new
/// metal fraction.
struct Local<'a> {
    law: &'a crate::material::thermal::ThermalLaw,
    temperature: &'a [f64],
    alpha_new: &'a [f64],
}

/// Local bounds: the donor-cell flux assumes the metal leaving a cell
/// is at the cell's temperature, which fails where more metal passes
/// through a cell in the step than it held (a nearly empty cell on a
/// splash's path), and could drive its enthalpy below zero. Such a cell
/// scales its outflow (flux form: every change is a face flux, shared,
/// so energy stays exact) until it ends within the temperatures of its
/// neighbourhood; repeated since the neighbours' inflow changes. Each
/// cell's sums run over its faces in the sweep's order ([`Frame::faces_of`]).
fn limit_outflow(
    local: &Local<'_>,
    frame: &Frame,
    fluxes: &AdvectionFluxes<'_>,
    flux: &mut [Vec<f64>; 3],
    h: &mut Vec<f64>,
    w: &mut BoundsWork,
) {
    let g = frame.g;
    let t = local.temperature;
    // The enthalpies of the coldest and hottest neighbour across a face
    // with a flow (the cell's own temperature included).
    frame.for_cells([&mut w.floor, &mut w.ceiling], |q, [floor, ceiling]| {
        let c = g.index(q[0], q[1], q[2]);
        let (mut lo, mut hi) = (t[c], t[c]);
        frame.faces_of(q, |cf| {
            if let (Some(_), Some(_), Some(nb)) = (cf.lower, cf.upper, cf.neighbour()) {
                if fluxes.volume[cf.d][cf.f] != 0.0 {
                    lo = lo.min(t[nb]);
                    hi = hi.max(t[nb]);
                }
            }
        });
        *floor = local.law.enthalpy(local.alpha_new[c], lo);
        *ceiling = local.law.enthalpy(local.alpha_new[c], hi);
    });
    for _ in 0..20 {
        let (floor, ceiling, hh, fl) = (&w.floor, &w.ceiling, &*h, &*flux);
        let any = std::sync::atomic::AtomicBool::new(false);
        frame.for_cells([&mut w.scale], |q, [scale]| {
            let c = g.index(q[0], q[1], q[2]);
            let l = frame.local(q);
            // Energy leaving the cell through the faces it is the donor of.
            let mut out = 0.0;
            frame.faces_of(q, |cf| {
                let phi = fluxes.volume[cf.d][cf.f];
                if phi != 0.0 && cf.donor(phi) == c {
                    let e = fl[cf.d][cf.f];
                    out += if cf.upper_side { -e } else { e };
                }
            });
            *scale = 1.0;
            let tol = 1e-12 * (floor[l].abs() + ceiling[l].abs());
            if out > 0.0 && hh[l] < floor[l] - tol {
                *scale = (1.0 - (floor[l] - hh[l]) / out).max(0.0);
                any.store(true, std::sync::atomic::Ordering::Relaxed);
            } else if out > 0.0 && hh[l] > ceiling[l] + tol {
                *scale = 1.0 + (hh[l] - ceiling[l]) / out;
                any.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        });
        if !any.into_inner() {
            break;
        }
        let (scale, fl) = (&w.scale, &*flux);
        let scale_of = |cf: &CellFace, phi: f64| scale[frame.local_of(cf.donor(phi))];
        // The enthalpy change of the scaled faces, then the faces' new fluxes.
        frame.for_cells([h], |q, [h]| {
            frame.faces_of(q, |cf| {
                let phi = fluxes.volume[cf.d][cf.f];
                if phi == 0.0 {
                    return;
                }
                let s = scale_of(&cf, phi);
                if s != 1.0 {
                    let change = fl[cf.d][cf.f] * (s - 1.0);
                    if cf.upper_side {
                        *h += change;
                    } else {
                        *h -= change;
                    }
                }
            });
        });
        scale_faces(frame, fluxes, flux, scale);
    }
}

/// Every face of the region with a flow takes its donor's outflow scale.
fn scale_faces(frame: &Frame, fluxes: &AdvectionFluxes<'_>, flux: &mut [Vec<f64>; 3], scale: &[f64]) {
    let region = frame.region;
    for (d, flux_d) in flux.iter_mut().enumerate().take(frame.dims) {
        let mut fd = region.n;
        fd[d] += 1;
        flux_d.par_chunks_mut(fd[0] * fd[1]).enumerate().for_each(|(k, plane)| {
            for j in 0..fd[1] {
                for i in 0..fd[0] {
                    let cf = frame.face(d, [i, j, k]);
                    let phi = fluxes.volume[d][cf.f];
                    if phi == 0.0 {
                        continue;
                    }
                    let s = scale[frame.local_of(cf.donor(phi))];
                    if s != 1.0 {
                        plane[i + fd[0] * j] *= s;
                    }
                }
            }
        });
    }
}
