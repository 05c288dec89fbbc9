//! Variable-coefficient pressure Poisson solver for the projection step:
//! `div(beta_f grad p) = rhs` on a box of cubic cells, `beta_f = 1 / rho_f` on
//! the faces of the MAC grid, solved by conjugate gradients preconditioned
//! with one geometric multigrid V-cycle (MGPCG; Tatebe 1993, "The multigrid
//! preconditioned conjugate gradient method", Proc. 6th Copper Mountain Conf.
//! on Multigrid Methods, NASA CP 3224, 621-634).
//!
//! Discretisation: the cell-centred 7-point (5-point in 2-D) flux form
//! `(1/h) sum_f beta_f (p_nb - p_c) / h`, the same stencil whose face
//! gradients [`PoissonSolver::grad_face`] returns, so a velocity corrected
//! with `u_f -= dt beta_f (grad p)_f` is discretely divergence-free to the
//! solver tolerance. Box sides are [`Side::Wall`] (zero flux),
//! [`Side::FixedPressure`] (Dirichlet on the box face: ghost mirrored at the
//! face, flux `beta_f (p_b - p_c) / (h/2)`) or [`Side::Periodic`] (face `n` of
//! a row is face 0; its coefficient is taken from face 0). With no Dirichlet
//! side the operator is singular (constants span its null space): the solver
//! removes the mean of the right-hand side (the compatibility condition) and
//! returns the mean-zero solution.
//!
//! Multigrid (Briggs, Henson & McCormick 2000, "A Multigrid Tutorial", 2nd
//! ed., SIAM, ch. 3-4 and 8 for the cell-centred variant):
//! - coarsening by 2 in every direction with at least 3 cells; an odd count
//!   `n` gives `ceil(n / 2)` coarse cells, the last one a one-cell aggregate,
//!   so 33 or 105 coarsen like even counts (no padding, no stall);
//! - transfers: piecewise-constant prolongation `P`, restriction `R = P^T`
//!   (sum over the children), so the V-cycle is a symmetric operator;
//! - coarse operator: rediscretisation by face-coefficient averaging, which
//!   for constant prolongation equals the Galerkin product `P^T A P` with the
//!   coefficients of each coarsened direction halved (the classical factor-2
//!   energy correction of constant interpolation, e.g. Braess 1995, Numer.
//!   Linear Algebra Appl. 2:407), generalised to `2 / (w_lo + w_hi)` for
//!   aggregates of widths `w` (2/3 next to the one-cell aggregate of an odd
//!   count, 1 at the box face of a one-cell aggregate); the averaging of the fine faces that make a
//!   coarse face is [`CoarseAveraging`] (arithmetic by default: parallel
//!   conductances add, as in Alcouffe, Brandt, Dendy & Painter 1981, SIAM J.
//!   Sci. Stat. Comput. 2:430, for the flux across a coarse face);
//! - smoother: red-black Gauss-Seidel, red then black before the coarse
//!   correction and black then red after it (the adjoint), lexicographic
//!   forward / backward where a periodic direction has an odd count;
//! - coarsest level (at most [`COARSEST_CELLS`] cells): dense Cholesky.

mod dense;
mod level;
mod setup;
#[cfg(test)]
mod tests;

use super::FlowError;
use crate::native::cg::{pcg, CgWork, SpdSystem};
use crate::native::reduce::{dot_with, sum_with};
use dense::Dense;
use level::Level;
use rayon::prelude::*;
use setup::{boundary_value, dirichlet_source, fill_fine, side_faces, validate};

/// Largest coarsest level, cells (dense Cholesky: `n^3 / 3` flops per
/// coefficient update, 87 kflop at 64; at 256 it was 5.6 Mflop, which
/// dominated the step of a small grid refactored every time step).
pub const COARSEST_CELLS: usize = 64;

/// What lies beyond one side of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Side {
    /// Zero normal flux (homogeneous Neumann).
    Wall,
    /// Fixed pressure on the box face, Pa.
    FixedPressure(f64),
    /// Wraps to the opposite side (both sides of a pair must say so).
    Periodic,
}

/// How the fine face coefficients under one coarse face are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CoarseAveraging {
    /// Arithmetic mean of the coincident fine faces (sum of parallel
    /// conductances).
    #[default]
    Arithmetic,
    /// Harmonic mean of the coincident fine faces (series view across the
    /// face; one small coefficient throttles the whole coarse face).
    Harmonic,
    /// Arithmetic over the coincident faces of the per-column series
    /// (harmonic) conductance of the three fine faces between the two
    /// coarse cell centres along the normal.
    SeriesNormal,
}

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveStats {
    /// CG iterations (each one V-cycle and one operator application).
    pub iterations: usize,
    /// Relative residual `|b - A p|_2 / |b|_2` of the returned pressure,
    /// recomputed from the operator (not the CG recurrence).
    pub residual_rel: f64,
    /// Relative residual of the initial guess.
    pub initial_residual_rel: f64,
    /// Multigrid levels (1 = the fine grid is solved directly).
    pub levels: usize,
}

/// MGPCG solver for `div(beta grad p) = rhs` on a box of `dims` cubic cells.
#[derive(Debug, Clone)]
pub struct PoissonSolver {
    n: [usize; 3],
    h: f64,
    sides: [Side; 6],
    singular: bool,
    averaging: CoarseAveraging,
    smoothing: usize,
    levels: Vec<Level>,
    coarse: Dense,
    /// Dirichlet source `sum_b c_b p_b` per cell, so `div(beta grad p) = -(M p) + source`.
    source: Vec<f64>,
    /// Per-face Dirichlet values overriding the side's constant.
    boundary_values: [Option<Vec<f64>>; 6],
    ready: bool,
    b: Vec<f64>,
    cg: CgWork,
    partial: Vec<f64>,
}

impl PoissonSolver {
    /// A solver for `dims = [nx, ny, nz]` cells of edge `cell_size` (m) with
    /// the box sides `[x-, x+, y-, y+, z-, z+]`. `nz = 1` is a 2-D problem:
    /// there are no z-faces and the z sides are ignored. The dimensions are
    /// the solver's own (a sub-box of the flow grid works the same way).
    pub fn new(dims: [usize; 3], cell_size: f64, sides: [Side; 6]) -> Result<PoissonSolver, FlowError> {
        let (periodic, singular) = validate(dims, cell_size, &sides)?;
        let mut levels = vec![Level::new(dims, periodic, [1, 1, 1])];
        loop {
            let last = &levels[levels.len() - 1];
            if last.cells() <= COARSEST_CELLS || last.n.iter().all(|&m| m < 3) {
                break;
            }
            let next = last.coarse_shape();
            levels.push(next);
        }
        let cells = dims[0] * dims[1] * dims[2];
        let coarse = Dense::new(levels[levels.len() - 1].cells());
        Ok(PoissonSolver {
            n: dims,
            h: cell_size,
            sides,
            singular,
            averaging: CoarseAveraging::default(),
            smoothing: 2,
            levels,
            coarse,
            source: vec![0.0; cells],
            boundary_values: Default::default(),
            ready: false,
            b: vec![0.0; cells],
            cg: CgWork::new(cells),
            partial: vec![0.0; crate::native::reduce::partials(cells)],
        })
    }

    /// Choose the coarse-coefficient averaging (takes effect at the next
    /// [`PoissonSolver::set_coefficients`]).
    pub fn with_averaging(mut self, averaging: CoarseAveraging) -> PoissonSolver {
        self.averaging = averaging;
        self.ready = false;
        self
    }

    /// Gauss-Seidel sweeps before and after each coarse correction (default 2).
    pub fn with_smoothing(mut self, sweeps: usize) -> PoissonSolver {
        self.smoothing = sweeps.max(1);
        self
    }

    /// Cells per direction.
    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// Multigrid levels, finest first, as cell counts per direction.
    pub fn level_dims(&self) -> Vec<[usize; 3]> {
        self.levels.iter().map(|l| l.n).collect()
    }

    /// Whether no side is Dirichlet (solutions are returned with zero mean).
    pub fn is_singular(&self) -> bool {
        self.singular
    }

    fn is_2d(&self) -> bool {
        self.n[2] == 1
    }

    /// Install the face coefficients `beta = 1 / rho_f` (m3/kg) and rebuild
    /// the hierarchy (linear in the cell count plus a dense factorisation of
    /// at most [`COARSEST_CELLS`] cells). Layouts as
    /// [`crate::native::vof::FaceVelocity`]; in 2-D `beta_z` may be empty.
    /// Values on wall faces are ignored; on periodic sides face 0 is used.
    pub fn set_coefficients(&mut self, beta_x: &[f64], beta_y: &[f64], beta_z: &[f64]) -> Result<(), FlowError> {
        self.ready = false;
        let sides = self.sides;
        let (n, h) = (self.n, self.h);
        let fine = &mut self.levels[0];
        fill_fine(fine, n, h, &sides, beta_x, beta_y, beta_z)?;
        dirichlet_source(fine, &sides, &self.boundary_values, &mut self.source);
        for l in 1..self.levels.len() {
            let (head, tail) = self.levels.split_at_mut(l);
            head[l - 1].coarsen_into(&mut tail[0], self.averaging);
        }
        let last = self.levels.len() - 1;
        self.coarse.factor(&self.levels[last], self.singular);
        self.ready = true;
        Ok(())
    }

    /// Per-face pressures (Pa) on the [`Side::FixedPressure`] side `side`
    /// (0..6 as `[x-, x+, y-, y+, z-, z+]`), e.g. the surrounding pressure on
    /// the boundary of an active sub-box; `None` restores the side's
    /// constant. Face order: x sides `j + ny k`, y sides `i + nx k`, z sides
    /// `i + nx j`. Takes effect at once (no hierarchy rebuild).
    pub fn set_boundary_pressure(&mut self, side: usize, values: Option<&[f64]>) -> Result<(), FlowError> {
        if side >= 6 || !matches!(self.sides[side], Side::FixedPressure(_)) || (side >= 4 && self.is_2d()) {
            return Err(FlowError::InvalidSetup(format!("side {side} is not a fixed-pressure side")));
        }
        match values {
            Some(v) => {
                check_len("boundary pressure", v.len(), side_faces(self.n, side))?;
                check_finite("boundary pressure", v)?;
                match &mut self.boundary_values[side] {
                    Some(old) => old.copy_from_slice(v),
                    slot => *slot = Some(v.to_vec()),
                }
            }
            None => self.boundary_values[side] = None,
        }
        if self.ready {
            dirichlet_source(&self.levels[0], &self.sides, &self.boundary_values, &mut self.source);
        }
        Ok(())
    }

    /// `out = div(beta grad p)` (1/m2 times Pa m3/kg), Dirichlet values
    /// included, with the installed coefficients: `rhs - out` is the residual
    /// of the equation the solver solves.
    pub fn apply(&self, p: &[f64], out: &mut [f64]) -> Result<(), FlowError> {
        self.check_ready()?;
        let cells = self.source.len();
        check_len("pressure", p.len(), cells)?;
        check_len("output", out.len(), cells)?;
        self.levels[0].apply(p, out);
        out.par_iter_mut().zip(&self.source).for_each(|(o, s)| *o = s - *o);
        Ok(())
    }

    fn check_ready(&self) -> Result<(), FlowError> {
        if self.ready {
            Ok(())
        } else {
            Err(FlowError::InvalidSetup("set_coefficients has not been called".into()))
        }
    }

    /// Solve `div(beta grad p) = rhs` (rhs per cell, e.g. `div(u*) / dt`, 1/s2),
    /// starting from the `p` passed in (Pa), to `|b - A p|_2 <= tol_rel |b|_2`
    /// (with `b` the right-hand side including the Dirichlet terms; if `b = 0`
    /// the initial residual is the reference). On `NotConverged`, `p` holds
    /// the last iterate. No allocation.
    pub fn solve(
        &mut self,
        rhs: &[f64],
        p: &mut [f64],
        tol_rel: f64,
        max_iter: usize,
    ) -> Result<SolveStats, FlowError> {
        self.check_ready()?;
        let cells = self.source.len();
        check_len("right-hand side", rhs.len(), cells)?;
        check_len("pressure", p.len(), cells)?;
        check_finite("right-hand side", rhs)?;
        check_finite("pressure", p)?;
        if !(tol_rel.is_finite() && tol_rel > 0.0) {
            return Err(FlowError::InvalidSetup(format!("tolerance {tol_rel}")));
        }
        let nlev = self.levels.len();
        // b = -rhs + source: the right-hand side of M p = b.
        self.b.par_iter_mut().zip(rhs.par_iter().zip(&self.source)).for_each(|(b, (f, s))| *b = s - f);
        if self.singular {
            let mean = sum_with(&self.b, &mut self.partial) / cells as f64;
            self.b.par_iter_mut().for_each(|b| *b -= mean);
            let mean = sum_with(p, &mut self.partial) / cells as f64;
            p.par_iter_mut().for_each(|v| *v -= mean);
        }
        let bnorm = dot_with(&self.b, &self.b, &mut self.partial).sqrt();
        self.levels[0].residual(p, &self.b, &mut self.cg.r);
        let r0 = self.cg.residual_norm();
        let reference = if bnorm > 0.0 { bnorm } else { r0 };
        if reference == 0.0 {
            return Ok(SolveStats { iterations: 0, residual_rel: 0.0, initial_residual_rel: 0.0, levels: nlev });
        }
        let initial = r0 / reference;
        let target = tol_rel * reference;
        let mut rnorm = r0;
        let mut iterations = 0;
        // Outer loop: restart from the true residual if the recurrence drifted.
        while rnorm > target && iterations < max_iter {
            let mut system = Multigrid {
                levels: &mut self.levels,
                coarse: &mut self.coarse,
                smoothing: self.smoothing,
                singular: self.singular,
                partial: &mut self.partial,
            };
            iterations += pcg(&mut system, p, &mut self.cg, target, max_iter - iterations).iterations;
            self.levels[0].residual(p, &self.b, &mut self.cg.r);
            rnorm = self.cg.residual_norm();
            if !rnorm.is_finite() {
                break;
            }
        }
        if self.singular {
            let mean = sum_with(p, &mut self.partial) / cells as f64;
            p.par_iter_mut().for_each(|v| *v -= mean);
        }
        let residual_rel = rnorm / reference;
        if rnorm <= target {
            Ok(SolveStats { iterations, residual_rel, initial_residual_rel: initial, levels: nlev })
        } else {
            Err(FlowError::NotConverged { iterations, residual_rel, tol_rel })
        }
    }

    /// Estimated memory traffic of one [`PoissonSolver::set_coefficients`]
    /// and one [`PoissonSolver::solve`] of `iterations` CG iterations, bytes:
    /// every pass over a whole array of a level counted once at 8 B a value
    /// (a stencil's neighbours assumed in cache; the dense coarsest level and
    /// the Dirichlet faces left out). The model is derived pass by pass in
    /// docs/performance.md#pressure.
    pub fn traffic_bytes(&self, iterations: usize) -> f64 {
        let cells: Vec<f64> = self.levels.iter().map(|l| l.cells() as f64).collect();
        let fine = cells[0];
        let nu = self.smoothing as f64;
        // One V-cycle: on every level above the coarsest, x zeroed (1), 2 nu
        // sweeps (x read and written, b, three face coefficients, 1 / D: 7
        // each), the residual (7), the restriction (r, and the coarse b
        // written) and the prolongation (x read and written, the coarse x).
        let vcycle: f64 = (0..cells.len().saturating_sub(1))
            .map(|l| cells[l] * (1.0 + 14.0 * nu + 7.0 + 1.0 + 2.0) + 2.0 * cells[l + 1])
            .sum();
        // Set-up: the fine coefficients from beta (3 read, 3 written), the
        // Dirichlet source (1), 1 / D (3 read, 1 written) on every level, and
        // each coarse level's faces from the finer one's (3 read, 3 written).
        let setup = fine * 7.0
            + cells.iter().map(|c| 4.0 * c).sum::<f64>()
            + (1..cells.len()).map(|l| 3.0 * cells[l - 1] + 3.0 * cells[l]).sum::<f64>();
        // Solve: b (3), |b| (1), the initial and final residuals and norms (8
        // each), the first preconditioning with r.z and d = z (4); per CG
        // iteration the operator (6), five vector updates and dots (14) and a
        // V-cycle.
        let solve = fine * (3.0 + 1.0 + 8.0 + 8.0 + 4.0) + vcycle + iterations as f64 * (20.0 * fine + vcycle);
        8.0 * (setup + solve)
    }

    /// Face gradients of `p` (Pa/m) consistent with the operator:
    /// `div(beta grad p)` of [`PoissonSolver::apply`] is
    /// `sum_d (beta g_{d,+} - beta g_{d,-}) / h`. Interior faces
    /// `(p_c - p_{c-1}) / h`; wall faces 0; Dirichlet faces
    /// `(p_c - p_b) / (h/2)` (sign along +axis); periodic faces across the
    /// wrap (face n equal to face 0). Layouts as
    /// [`crate::native::vof::FaceVelocity`]; in 2-D `gz` may be empty.
    pub fn grad_face(&self, p: &[f64], gx: &mut [f64], gy: &mut [f64], gz: &mut [f64]) -> Result<(), FlowError> {
        let [nx, ny, nz] = self.n;
        check_len("pressure", p.len(), nx * ny * nz)?;
        check_len("x-face gradient", gx.len(), (nx + 1) * ny * nz)?;
        check_len("y-face gradient", gy.len(), nx * (ny + 1) * nz)?;
        let zlen = nx * ny * (nz + 1);
        if !(gz.len() == zlen || (self.is_2d() && gz.is_empty())) {
            return Err(FlowError::SizeMismatch { what: "z-face gradient", expected: zlen, got: gz.len() });
        }
        let h = self.h;
        let (sides, values) = (&self.sides, &self.boundary_values);
        // Gradient on the low / high face of side `sd`, face `t` on that side.
        let lo = |sd: usize, t: usize, pc: f64, wrap: f64| match sides[sd] {
            Side::Wall => 0.0,
            Side::FixedPressure(_) => (pc - boundary_value(sides, values, sd, t)) / (0.5 * h),
            Side::Periodic => (pc - wrap) / h,
        };
        let hi = |sd: usize, t: usize, pc: f64, wrap: f64| match sides[sd] {
            Side::Wall => 0.0,
            Side::FixedPressure(_) => (boundary_value(sides, values, sd, t) - pc) / (0.5 * h),
            Side::Periodic => (wrap - pc) / h,
        };
        let cell = |i: usize, j: usize, k: usize| p[i + nx * (j + ny * k)];
        gx.par_chunks_mut(nx + 1).enumerate().for_each(|(q, g)| {
            let (j, k) = (q % ny, q / ny);
            for (i, v) in g.iter_mut().enumerate().take(nx).skip(1) {
                *v = (cell(i, j, k) - cell(i - 1, j, k)) / h;
            }
            g[0] = lo(0, q, cell(0, j, k), cell(nx - 1, j, k));
            g[nx] = hi(1, q, cell(nx - 1, j, k), cell(0, j, k));
        });
        gy.par_chunks_mut(nx * (ny + 1)).enumerate().for_each(|(k, g)| {
            for i in 0..nx {
                for j in 1..ny {
                    g[i + nx * j] = (cell(i, j, k) - cell(i, j - 1, k)) / h;
                }
                g[i] = lo(2, i + nx * k, cell(i, 0, k), cell(i, ny - 1, k));
                g[i + nx * ny] = hi(3, i + nx * k, cell(i, ny - 1, k), cell(i, 0, k));
            }
        });
        if gz.is_empty() {
            return Ok(());
        }
        if self.is_2d() {
            gz.fill(0.0);
            return Ok(());
        }
        let plane = nx * ny;
        gz.par_chunks_mut(plane).enumerate().for_each(|(k, g)| {
            for (c, v) in g.iter_mut().enumerate() {
                *v = if k == 0 {
                    lo(4, c, p[c], p[c + plane * (nz - 1)])
                } else if k == nz {
                    hi(5, c, p[c + plane * (nz - 1)], p[c])
                } else {
                    (p[c + plane * k] - p[c + plane * (k - 1)]) / h
                };
            }
        });
        Ok(())
    }
}

/// `out = div(beta grad p)` on a box of `dims` cells of edge `cell_size` with
/// `sides` and face coefficients `beta_*` (layouts as
/// [`crate::native::vof::FaceVelocity`]), Dirichlet values included: the
/// operator [`PoissonSolver`] inverts, without building a hierarchy.
pub fn apply_operator(
    dims: [usize; 3],
    cell_size: f64,
    sides: [Side; 6],
    beta: [&[f64]; 3],
    p: &[f64],
    out: &mut [f64],
) -> Result<(), FlowError> {
    let (periodic, _) = validate(dims, cell_size, &sides)?;
    let cells = dims[0] * dims[1] * dims[2];
    check_len("pressure", p.len(), cells)?;
    check_len("output", out.len(), cells)?;
    let mut level = Level::new(dims, periodic, [1, 1, 1]);
    let mut source = vec![0.0; cells];
    fill_fine(&mut level, dims, cell_size, &sides, beta[0], beta[1], beta[2])?;
    dirichlet_source(&level, &sides, &Default::default(), &mut source);
    level.apply(p, out);
    out.iter_mut().zip(&source).for_each(|(o, s)| *o = s - *o);
    Ok(())
}

/// The fine-level operator with one V-cycle as its preconditioner (mean
/// removed when the system is singular), for [`pcg`].
struct Multigrid<'a> {
    levels: &'a mut [Level],
    coarse: &'a mut Dense,
    smoothing: usize,
    singular: bool,
    partial: &'a mut [f64],
}

impl SpdSystem for Multigrid<'_> {
    fn apply(&mut self, x: &[f64], out: &mut [f64]) {
        self.levels[0].apply(x, out);
    }

    fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        vcycle(self.levels, self.coarse, self.smoothing, r, z);
        if self.singular {
            let mean = sum_with(z, self.partial) / z.len() as f64;
            z.par_iter_mut().for_each(|v| *v -= mean);
        }
    }
}

/// One V-cycle for `M x = b` from `x = 0` on `levels[0]`.
fn vcycle(levels: &mut [Level], coarse: &mut Dense, nu: usize, b: &[f64], x: &mut [f64]) {
    let Some((lev, rest)) = levels.split_first_mut() else {
        return;
    };
    if rest.is_empty() {
        coarse.solve(b, x);
        return;
    }
    x.fill(0.0);
    for _ in 0..nu {
        lev.sweep(x, b, true);
    }
    let mut r = std::mem::take(&mut lev.r);
    lev.residual(x, b, &mut r);
    let (cn, ratio) = (rest[0].n, rest[0].ratio);
    let mut cb = std::mem::take(&mut rest[0].b);
    let mut cx = std::mem::take(&mut rest[0].x);
    lev.restrict(&r, cn, ratio, &mut cb);
    vcycle(rest, coarse, nu, &cb, &mut cx);
    lev.prolong_add(&cx, cn, ratio, x);
    rest[0].b = cb;
    rest[0].x = cx;
    lev.r = r;
    for _ in 0..nu {
        lev.sweep(x, b, false);
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), FlowError> {
    if got == expected {
        Ok(())
    } else {
        Err(FlowError::SizeMismatch { what, expected, got })
    }
}

fn check_finite(what: &'static str, a: &[f64]) -> Result<(), FlowError> {
    match a.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(FlowError::InvalidValue { what, index, value }),
        None => Ok(()),
    }
}
