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

use super::{ThermalError, ThermalSolver};
use crate::mesh::layout::face_index;
use crate::mesh::CellBox;
use crate::native::interface::{first_metal_from_top, surface_density, ColumnSurfaces};

/// A face with a flow: the cell below and above it (`None` beyond the box
/// side), the donor cell, and the energy flux along +axis per cell volume.
type FaceFlux = (Option<usize>, Option<usize>, usize, f64);

/// Reusable buffers of [`ThermalSolver::advect`].
#[derive(Debug, Clone, Default)]
pub(super) struct AdvectionWork {
    cells: Vec<usize>,
    h: Vec<f64>,
    faces: Vec<FaceFlux>,
    bounds: BoundsWork,
}

/// Reusable buffers of the local bounds ([`limit_outflow`]).
#[derive(Debug, Clone, Default)]
struct BoundsWork {
    t_lo: Vec<f64>,
    t_hi: Vec<f64>,
    floor: Vec<f64>,
    ceiling: Vec<f64>,
    out: Vec<f64>,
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

impl ThermalSolver {
    /// Carry the enthalpy along with the flow for one step, then take the
    /// new metal fraction `alpha_new` (the whole grid: the VOF result of the
    /// same fluxes inside the region, the old fraction outside). Only the
    /// region and its neighbour cells are touched. Returns the energy that
    /// entered through the domain's sides, J.
    pub fn advect(&mut self, alpha_new: &[f64], fluxes: &AdvectionFluxes<'_>) -> Result<f64, ThermalError> {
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
        let result = self.advect_with(alpha_new, fluxes, &mut w);
        self.advection = w;
        result
    }

    fn advect_with(
        &mut self,
        alpha_new: &[f64],
        fluxes: &AdvectionFluxes<'_>,
        w: &mut AdvectionWork,
    ) -> Result<f64, ThermalError> {
        let g = self.grid;
        let n = g.cells();
        let dims = if g.nz == 1 { 2 } else { 3 };
        let law = self.law;
        // The cells a face of the region can change: the region and one
        // layer around it.
        let touched = fluxes.region.grown([1, 1, usize::from(dims == 3)], &g);
        w.cells.clear();
        w.cells.extend(touched.cell_indices(&g));
        let cells = w.cells.as_slice();
        let h = &mut w.h;
        h.resize(n, 0.0);
        for &c in cells {
            h[c] = law.enthalpy(self.alpha[c], self.temperature[c]);
        }
        self.upwind_faces(fluxes, dims, &mut w.faces);
        for face in w.faces.iter() {
            apply_flux(h, face, face.3);
        }
        let local = Local { law: &law, temperature: &self.temperature, alpha_new, cells };
        limit_outflow(&local, &mut w.faces, h, &mut w.bounds);
        let mut boundary_in = 0.0;
        for &(a, b, _, flux) in w.faces.iter() {
            match (a, b) {
                (Some(_), None) => boundary_in -= flux,
                (None, Some(_)) => boundary_in += flux,
                _ => {}
            }
        }
        self.temperatures_from_enthalpy(alpha_new, cells, h)?;
        self.alpha.copy_from_slice(alpha_new);
        self.refresh_interface();
        let boundary_j = boundary_in * g.cell_volume();
        self.ledger.advected_in_j += boundary_j;
        Ok(boundary_j)
    }

    /// Every face of the region with a flow, with its donor-cell energy
    /// flux: the metal volume at the metal's enthalpy, the rest at the
    /// gas's, both at the donor's temperature.
    fn upwind_faces(&self, fluxes: &AdvectionFluxes<'_>, dims: usize, faces: &mut Vec<FaceFlux>) {
        let g = self.grid;
        let (nx, ny, nz) = (g.nx, g.ny, g.nz);
        let law = self.law;
        let region = fluxes.region;
        let n3 = [nx, ny, nz];
        // Every face with a flow: (cell below, cell above, donor, energy
        // flux along +axis per cell volume).
        faces.clear();
        for d in 0..dims {
            let mut fd = region.n;
            fd[d] += 1;
            for k in 0..fd[2] {
                for j in 0..fd[1] {
                    for i in 0..fd[0] {
                        let f = face_index(region.n, d, [i, j, k]);
                        let phi = fluxes.volume[d][f];
                        if phi == 0.0 {
                            continue;
                        }
                        let q = [i + region.lo[0], j + region.lo[1], k + region.lo[2]];
                        let pos = q[d];
                        let lower = (pos > 0).then(|| {
                            let mut c = q;
                            c[d] -= 1;
                            c[0] + nx * (c[1] + ny * c[2])
                        });
                        let upper = (pos < n3[d]).then(|| q[0] + nx * (q[1] + ny * q[2]));
                        // The donor; across a box side the inflow comes at the
                        // inner cell's temperature (zero gradient).
                        let donor = if phi > 0.0 { lower.or(upper) } else { upper.or(lower) };
                        let Some(donor) = donor else { continue };
                        let t = self.temperature[donor];
                        let metal = fluxes.metal[d][f];
                        let flux = metal * law.enthalpy(1.0, t) + (phi - metal) * law.enthalpy(0.0, t);
                        faces.push((lower, upper, donor, flux));
                    }
                }
            }
        }
    }

    /// Recover each touched cell's temperature from its new enthalpy and
    /// metal fraction, and update the peak temperature.
    fn temperatures_from_enthalpy(
        &mut self,
        alpha_new: &[f64],
        cells: &[usize],
        h: &[f64],
    ) -> Result<(), ThermalError> {
        let g = self.grid;
        let (nx, ny) = (g.nx, g.ny);
        let law = self.law;
        for &c in cells {
            let a = alpha_new[c];
            let t_old = self.temperature[c];
            let delta = h[c] - law.enthalpy(a, t_old);
            match law.solve(a, t_old, delta, 0.0) {
                Some(t) => self.temperature[c] = t,
                None => {
                    return Err(ThermalError::Unstable {
                        step: self.clock.steps() + 1,
                        time_s: self.clock.time(),
                        i: c % nx,
                        j: (c / nx) % ny,
                        k: c / (nx * ny),
                        temperature_k: t_old,
                    })
                }
            }
            self.peak[c] = self.peak[c].max(self.temperature[c]);
        }
        Ok(())
    }

    /// Rebuild everything derived from alpha: the surface density, the
    /// beam's first-hit cells and column interfaces, conductances and
    /// capacities.
    pub(super) fn refresh_interface(&mut self) {
        let g = self.grid;
        self.surface = surface_density(&g, &self.alpha);
        self.columns = ColumnSurfaces::new(&g, &self.surface);
        self.first_hit = first_metal_from_top(&g, &self.alpha);
        self.update_conductivity();
        if self.inverse_capacity.is_some() {
            let law = self.law;
            self.inverse_capacity = Some(
                self.alpha
                    .iter()
                    .map(|&a| 1.0 / (a * law.metal_density * law.specific_heat[0] + (1.0 - a) * law.gas_capacity))
                    .collect(),
            );
        }
    }
}

impl ThermalSolver {
    /// Replace the metal fraction (resume of a run whose interface moved).
    pub fn set_alpha(&mut self, alpha: &[f64]) -> Result<(), ThermalError> {
        if alpha.len() != self.grid.cells() {
            return Err(ThermalError::Setup(format!(
                "alpha has {} values for {} cells",
                alpha.len(),
                self.grid.cells()
            )));
        }
        self.alpha.copy_from_slice(alpha);
        self.refresh_interface();
        Ok(())
    }
}

/// Adds `flux` leaving the face's lower cell and entering its upper one.
fn apply_flux(h: &mut [f64], face: &FaceFlux, flux: f64) {
    if let Some(a) = face.0 {
        h[a] -= flux;
    }
    if let Some(b) = face.1 {
        h[b] += flux;
    }
}

/// What the local bounds read: the law, the old temperatures, the new
/// metal fraction and the touched cells.
struct Local<'a> {
    law: &'a crate::material::thermal::ThermalLaw,
    temperature: &'a [f64],
    alpha_new: &'a [f64],
    cells: &'a [usize],
}

/// Local bounds: the donor-cell flux assumes the metal leaving a cell
/// is at the cell's temperature, which fails where more metal passes
/// through a cell in the step than it held (a nearly empty cell on a
/// splash's path), and could drive its enthalpy below zero. Such a cell
/// scales its outflow (flux form: every change is a face flux, shared,
/// so energy stays exact) until it ends within the temperatures of its
/// neighbourhood; repeated since the neighbours' inflow changes.
fn limit_outflow(local: &Local<'_>, faces: &mut [FaceFlux], h: &mut [f64], w: &mut BoundsWork) {
    let n = h.len();
    let (t_lo, t_hi) = (&mut w.t_lo, &mut w.t_hi);
    t_lo.resize(n, 0.0);
    t_hi.resize(n, 0.0);
    for &c in local.cells {
        t_lo[c] = local.temperature[c];
        t_hi[c] = local.temperature[c];
    }
    for &(a, b, _, _) in faces.iter() {
        if let (Some(a), Some(b)) = (a, b) {
            let (ta, tb) = (local.temperature[a], local.temperature[b]);
            t_lo[a] = t_lo[a].min(tb);
            t_lo[b] = t_lo[b].min(ta);
            t_hi[a] = t_hi[a].max(tb);
            t_hi[b] = t_hi[b].max(ta);
        }
    }
    let (floor, ceiling) = (&mut w.floor, &mut w.ceiling);
    floor.resize(n, 0.0);
    ceiling.resize(n, 0.0);
    for &c in local.cells {
        floor[c] = local.law.enthalpy(local.alpha_new[c], t_lo[c]);
        ceiling[c] = local.law.enthalpy(local.alpha_new[c], t_hi[c]);
    }
    let (out, scale) = (&mut w.out, &mut w.scale);
    out.resize(n, 0.0);
    scale.resize(n, 1.0);
    for _ in 0..20 {
        for &c in local.cells {
            out[c] = 0.0;
        }
        for &(a, _, donor, flux) in faces.iter() {
            // Energy leaving the donor through this face.
            out[donor] += if Some(donor) == a { flux } else { -flux };
        }
        let mut any = false;
        for &c in local.cells {
            scale[c] = 1.0;
            let tol = 1e-12 * (floor[c].abs() + ceiling[c].abs());
            if out[c] > 0.0 && h[c] < floor[c] - tol {
                scale[c] = (1.0 - (floor[c] - h[c]) / out[c]).max(0.0);
                any = true;
            } else if out[c] > 0.0 && h[c] > ceiling[c] + tol {
                scale[c] = 1.0 + (h[c] - ceiling[c]) / out[c];
                any = true;
            }
        }
        if !any {
            break;
        }
        for face in faces.iter_mut() {
            let s = scale[face.2];
            if s != 1.0 {
                let change = face.3 * (s - 1.0);
                apply_flux(h, face, change);
                face.3 *= s;
            }
        }
    }
}
