//! Backward-Euler option of the conduction step: the same conservative
//! enthalpy equation as the explicit step, with the fluxes, the boundary
//! fluxes and the linearised surface losses taken at T^{n+1}:
//!
//! `R(T) = H(T) - H(T^n) - dt [ div(k^n grad T) + S + q_bc(T) - loss(T) ] = 0`,
//!
//! solved by Newton's method (the Jacobian is symmetric positive definite:
//! H' + dt (sum_f k_f / h^2 + ...) on the diagonal, -dt k_f / h^2 off it)
//! with Jacobi-preconditioned conjugate gradients inside. Face
//! conductivities are frozen at T^n; fluxes stay antisymmetric, so the
//! energy error of a step is the sum of the residuals, driven below the
//! Newton tolerance. Unconditionally stable: dt is set by accuracy (the
//! laser travel per step), not by the diffusion limit.

use super::{Energy, Ledger, LossConstants, ThermalError};
use crate::mesh::BoxFace;
use crate::native::cg::{pcg, CgWork, SpdSystem};
use crate::native::reduce::sum3_indexed;
use crate::native::state::State;
use crate::scene::scan::BeamState;
use rayon::prelude::*;

/// Tolerances of the implicit step, with their defaults.
#[derive(Debug, Clone, Copy)]
pub struct ImplicitSettings {
    /// Newton stops when every cell's residual over its diagonal is below
    /// this temperature (plus 1e-12 T for round-off), K (default 1e-9).
    pub newton_tolerance_k: f64,
    /// Newton iterations before giving up (default 30).
    pub max_newton: usize,
    /// Relative residual at which CG stops in each Newton iteration (default 1e-8).
    pub cg_tolerance: f64,
    /// CG iterations per Newton iteration before giving up (default 5000).
    pub max_cg: usize,
}

impl Default for ImplicitSettings {
    fn default() -> Self {
        ImplicitSettings { newton_tolerance_k: 1e-9, max_newton: 30, cg_tolerance: 1e-8, max_cg: 5000 }
    }
}

/// Work done by one implicit step.
#[derive(Debug, Clone, Copy, Default)]
pub struct ImplicitStats {
    pub newton_iterations: usize,
    pub cg_iterations: usize,
}

/// The surface losses of a step linearised about `T^n`, per cell.
struct LinearLosses {
    /// `(q_e(T^n), dq_e/dT)` per cell (empty without evaporation).
    evaporation: Vec<(f64, f64)>,
    /// Slope of the loss, W/(m3 K).
    beta: Vec<f64>,
    /// Intercept of the loss, W/m3.
    loss0: Vec<f64>,
}

/// `(q_e(T^n), dq_e/dT)` of cell `c`: zero without evaporation (an empty
/// list).
fn evaporation_at(evaporation: &[(f64, f64)], c: usize) -> (f64, f64) {
    evaporation.get(c).copied().unwrap_or((0.0, 0.0))
}

/// The Newton step's Jacobian `J x = d0 x - dt / h^2 face_sum(x)` with the
/// Jacobi preconditioner (its diagonal `d0 + dt sum_f k_f / h^2`), for
/// [`pcg`].
struct Jacobian<'a> {
    solver: &'a Energy,
    d0: &'a [f64],
    face_total: &'a [f64],
    dt: f64,
    inv_h2: f64,
}

impl SpdSystem for Jacobian<'_> {
    fn apply(&mut self, x: &[f64], out: &mut [f64]) {
        self.solver.face_sum_into(x, out);
        let (d0, dt, inv_h2) = (self.d0, self.dt, self.inv_h2);
        out.par_iter_mut().enumerate().for_each(|(c, qc)| *qc = d0[c] * x[c] - dt * inv_h2 * *qc);
    }

    fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        let (d0, face_total, dt, inv_h2) = (self.d0, self.face_total, self.dt, self.inv_h2);
        z.par_iter_mut().enumerate().for_each(|(c, zc)| *zc = r[c] / (d0[c] + dt * face_total[c] * inv_h2));
    }
}

impl Energy {
    /// `out_c = sum_f k_f (x_nb - x_c)` over interior faces, W/m.
    fn face_sum_into(&self, x: &[f64], out: &mut [f64]) {
        let g = self.grid;
        let (nx, ny, plane) = (g.nx, g.ny, g.plane());
        out.par_chunks_mut(plane).enumerate().for_each(|(k, o)| {
            for j in 0..ny {
                self.face_sum_row(x, j, k, &mut o[j * nx..(j + 1) * nx]);
            }
        });
    }

    /// Fixed-temperature faces as (cell, sum of 2 k_c, sum of 2 k_c T_b): the
    /// inflow is `(b - a T_c) / h^2` per volume.
    fn boundary_terms(&self) -> Vec<(usize, f64, f64)> {
        let g = self.grid;
        let (nx, ny, nz) = (g.nx, g.ny, g.nz);
        let mut terms: Vec<(usize, f64, f64)> = Vec::new();
        let mut add = |c: usize, f: BoxFace, n: usize| {
            if let Some(tb) = self.boundaries[f as usize].value(n) {
                let kc = self.conductivity[c];
                terms.push((c, 2.0 * kc, 2.0 * kc * tb));
            }
        };
        for k in 0..nz {
            for j in 0..ny {
                add(g.index(0, j, k), BoxFace::XMin, j + ny * k);
                add(g.index(nx - 1, j, k), BoxFace::XMax, j + ny * k);
            }
            for i in 0..nx {
                add(g.index(i, 0, k), BoxFace::YMin, i + nx * k);
                add(g.index(i, ny - 1, k), BoxFace::YMax, i + nx * k);
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                add(g.index(i, j, 0), BoxFace::ZMin, i + nx * j);
                add(g.index(i, j, nz - 1), BoxFace::ZMax, i + nx * j);
            }
        }
        terms
    }

    /// The surface losses linearised about `t_old`, per volume:
    /// `loss(T) = beta T + loss0` (radiation, convection and, when on,
    /// evaporation with its exact slope).
    fn linearised_losses(&self, t_old: &[f64]) -> LinearLosses {
        let LossConstants { eps_sigma, hc, t_ref, t_ref4 } = self.losses.constants();
        // Evaporation q_e(T^n) and dq_e/dT per cell, once (empty when off).
        let evaporation: Vec<(f64, f64)> = match &self.losses.evaporation {
            Some(vap) => self
                .surface
                .par_iter()
                .zip(t_old)
                .map(|(&a, &to)| if a > 0.0 { vap.heat_flux_and_slope(to) } else { (0.0, 0.0) })
                .collect(),
            None => Vec::new(),
        };
        let evap = |c: usize| evaporation_at(&evaporation, c);
        let beta: Vec<f64> = self
            .surface
            .par_iter()
            .zip(t_old)
            .enumerate()
            .map(|(c, (&a, &to))| a * (4.0 * eps_sigma * to.powi(3) + hc + evap(c).1))
            .collect();
        let loss0: Vec<f64> = self
            .surface
            .par_iter()
            .zip(t_old)
            .enumerate()
            .map(|(c, (&a, &to))| {
                let (q, slope) = evap(c);
                a * (eps_sigma * (-3.0 * to.powi(4) - t_ref4) - hc * t_ref + q - slope * to)
            })
            .collect();
        LinearLosses { evaporation, beta, loss0 }
    }

    /// `sum_f k_f` over the interior faces of every cell, W/(m K).
    fn face_totals(&self) -> Vec<f64> {
        let g = self.grid;
        let [fx, fy, fz] = &self.face_k;
        let (nx, plane) = (g.nx, g.plane());
        let mut face_total = vec![0.0; g.cells()];
        face_total.par_iter_mut().enumerate().for_each(|(c, s)| {
            let mut sum = fx[c] + fy[c] + fz[c];
            if c % nx > 0 {
                sum += fx[c - 1];
            }
            if (c / nx) % g.ny > 0 {
                sum += fy[c - nx];
            }
            if c >= plane {
                sum += fz[c - plane];
            }
            *s = sum;
        });
        face_total
    }

    /// Advance by `dt` s with the backward-Euler step.
    pub fn step_implicit(
        &mut self,
        s: &mut State,
        dt: f64,
        beam: &BeamState,
        settings: &ImplicitSettings,
    ) -> Result<(Ledger, ImplicitStats), ThermalError> {
        self.refresh_if_stale(s);
        let (absorbed_w, escaped_w) = self.deposit(s, beam)?;
        if !self.constant_k {
            self.update_conductivity(s);
        }
        let t_old = s.temperature.clone();
        let losses = self.linearised_losses(&t_old);
        let bnd = self.boundary_terms();
        let (t, stats) = self.newton(s, dt, &t_old, &losses, &bnd, settings)?;
        let mut ledger = self.implicit_ledger(dt, &t_old, &t, &losses, &bnd);
        ledger.absorbed_j = absorbed_w * dt;
        ledger.escaped_j = escaped_w * dt;
        s.peak.par_iter_mut().zip(&t).for_each(|(pk, tc)| *pk = pk.max(*tc));
        s.temperature = t;
        ledger = ledger.add(self.remove_evaporated(s, dt, &t_old));
        s.ledger = s.ledger.add(ledger);
        s.clock = s.clock.after(dt);
        Ok((ledger, stats))
    }

    /// Newton's method on `R(T) = 0` from `t_old`, the linear step of each
    /// iteration by PCG ([`pcg`]) with the Jacobi preconditioner; the
    /// temperature at which every cell's residual is within the tolerance.
    fn newton(
        &self,
        s: &State,
        dt: f64,
        t_old: &[f64],
        losses: &LinearLosses,
        bnd: &[(usize, f64, f64)],
        settings: &ImplicitSettings,
    ) -> Result<(Vec<f64>, ImplicitStats), ThermalError> {
        let g = self.grid;
        let n = g.cells();
        let inv_h2 = 1.0 / (g.cell_size * g.cell_size);
        let law = self.law;
        let (beta, loss0) = (&losses.beta, &losses.loss0);
        let alpha = s.alpha();
        let h_old: Vec<f64> = alpha.par_iter().zip(t_old).map(|(&a, &t)| law.enthalpy(a, t)).collect();
        let face_total = self.face_totals();
        let mut t = t_old.to_vec();
        let mut r = vec![0.0; n];
        let mut d0 = vec![0.0; n];
        let mut lap = vec![0.0; n];
        let mut dx = vec![0.0; n];
        let mut work = CgWork::new(n);
        let mut stats = ImplicitStats::default();
        for _ in 0..settings.max_newton {
            self.face_sum_into(&t, &mut lap);
            let source = &self.source;
            r.par_iter_mut().zip(d0.par_iter_mut()).enumerate().for_each(|(c, (rc, dc))| {
                let (a, tc) = (alpha[c], t[c]);
                *rc = law.enthalpy(a, tc) - h_old[c] - dt * (lap[c] * inv_h2 + source[c] - (beta[c] * tc + loss0[c]));
                *dc = law.capacity(a, tc) + dt * beta[c];
            });
            for &(c, a, b) in bnd {
                r[c] -= dt * (b - a * t[c]) * inv_h2;
                d0[c] += dt * a * inv_h2;
            }
            // Residual as a temperature error, over the tolerance plus a
            // round-off floor of 1e-12 T (H ~ 1e10 J/m3 carries ~1e-6 of noise).
            let worst = r
                .par_iter()
                .zip(d0.par_iter().zip(face_total.par_iter()))
                .zip(t.par_iter())
                .map(|((rc, (dc, fc)), tc)| {
                    rc.abs() / (dc + dt * fc * inv_h2) / (settings.newton_tolerance_k + 1e-12 * tc)
                })
                .reduce(|| 0.0, f64::max);
            if !worst.is_finite() {
                break;
            }
            if worst < 1.0 {
                return Ok((t, stats));
            }
            stats.newton_iterations += 1;
            // PCG on J dx = -r from dx = 0: the residual starts at -r.
            dx.par_iter_mut().for_each(|x| *x = 0.0);
            work.r.par_iter_mut().zip(&r).for_each(|(w, x)| *w = -x);
            let norm0 = work.residual_norm();
            let mut jacobian = Jacobian { solver: self, d0: &d0, face_total: &face_total, dt, inv_h2 };
            stats.cg_iterations +=
                pcg(&mut jacobian, &mut dx, &mut work, settings.cg_tolerance * norm0, settings.max_cg).iterations;
            if !self.update_in_enthalpy(alpha, &mut t, &dx) {
                break;
            }
        }
        Err(ThermalError::NotConverged {
            step: s.clock.steps() + 1,
            time_s: s.clock.time() + dt,
            iterations: stats.newton_iterations,
        })
    }

    /// The Newton update in enthalpy, not temperature (Nedjar 2002,
    /// Comput. Struct. 80:9-21): `H_c += H'(T_c) dx_c`, then `T_c = H^-1`.
    /// Plain `T += dx` cycles across a narrow freezing range, where H'
    /// jumps. False when a cell's inversion failed.
    fn update_in_enthalpy(&self, alpha: &[f64], t: &mut [f64], dx: &[f64]) -> bool {
        let law = self.law;
        let failed = t
            .par_iter_mut()
            .zip(dx.par_iter())
            .enumerate()
            .map(|(c, (tc, d))| {
                let a = alpha[c];
                match law.solve(a, *tc, law.capacity(a, *tc) * d, 0.0) {
                    Some(x) => {
                        *tc = x;
                        false
                    }
                    None => true,
                }
            })
            .reduce(|| false, |x, y| x || y);
        !failed
    }

    /// The energy the step booked, at `T^{n+1}` exactly as the equations
    /// used it (absorbed power not included).
    fn implicit_ledger(
        &self,
        dt: f64,
        t_old: &[f64],
        t: &[f64],
        losses: &LinearLosses,
        bnd: &[(usize, f64, f64)],
    ) -> Ledger {
        let g = self.grid;
        let v = g.cell_volume();
        let inv_h2 = 1.0 / (g.cell_size * g.cell_size);
        let LossConstants { eps_sigma, hc, t_ref, t_ref4 } = self.losses.constants();
        let evap = |c: usize| evaporation_at(&losses.evaporation, c);
        let surface = &self.surface;
        let [rad, conv, evaporated] = sum3_indexed(g.cells(), |c| {
            let (a, to, tn) = (surface[c], t_old[c], t[c]);
            let to3 = to * to * to;
            let (q, slope) = evap(c);
            [
                dt * v * a * eps_sigma * (4.0 * to3 * tn - 3.0 * to3 * to - t_ref4),
                dt * v * a * hc * (tn - t_ref),
                dt * v * a * (q + slope * (tn - to)),
            ]
        });
        Ledger {
            radiated_j: rad,
            convected_j: conv,
            evaporated_j: evaporated,
            boundary_in_j: bnd.iter().map(|&(c, a, b)| dt * v * (b - a * t[c]) * inv_h2).sum(),
            ..Ledger::default()
        }
    }
}
