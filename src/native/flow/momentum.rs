//! The momentum predictor on the MAC grid: the advective and viscous terms
//! of Eq. 9 (Wang et al. 2018),
//! `d(rho U)/dt + div(rho U U) = div(mu (grad U + grad U^T)) + ...`.
//!
//! **Advection, consistent with the VOF mass fluxes** (Rudman 1998, Int. J.
//! Numer. Meth. Fluids 28:357; on staggered grids, Bussmann, Kothe & Sicilian
//! 2002, ASME FEDSM2002-31125). The mass that crosses each cell face in the
//! step is `M_f = rho_2 phi_f + (rho_1 - rho_2) F_f`, with `phi_f = U_f dt /
//! h` the face volume flux and `F_f` the metal volume the interface scheme
//! moved through it (both in cell volumes). The control volume of a
//! velocity face is the two half cells beside it; its faces carry half the
//! sum of the two neighbouring cell-face fluxes. Its mass therefore changes
//! exactly as the mean of the two cells' masses, i.e. its density stays the
//! arithmetic mean of the cell densities before and after the step, and the
//! momentum crosses with the same mass flux times the upwind velocity. A
//! uniform velocity stays uniform to round-off at any density ratio, which is
//! what keeps metal/gas ratios of 4500 stable: momentum never meets a mass
//! it was not advected with.
//!
//! **Viscosity**: the stress divergence of a variable-viscosity Newtonian
//! fluid, normal stresses with cell viscosities, shear stresses with edge
//! viscosities (harmonic mean of the four cells), explicit. No-slip walls mirror the
//! tangential velocity; an open side has zero normal gradient of the
//! tangential velocity. The metal viscosity is capped so the explicit step
//! stays stable ([`crate::material::flow::FlowLaw::metal_viscosity`]).

use crate::mesh::layout::{Layout, Side};
use rayon::prelude::*;

/// Fill `out`, an array over the positions of `dims` (x fastest; a face
/// array of [`Layout::face`] or a cell array of [`Layout::cell`]), with
/// `f(q, &mut out[q])`, rows of x in parallel. Every entry is computed as in
/// a serial loop, so the result does not depend on the thread count.
pub(crate) fn par_fill<F>(dims: [usize; 3], out: &mut [f64], f: F)
where
    F: Fn([usize; 3], &mut f64) + Sync,
{
    debug_assert_eq!(out.len(), dims[0] * dims[1] * dims[2]);
    if dims[0] == 0 {
        return;
    }
    out.par_chunks_mut(dims[0]).with_min_len(8).enumerate().for_each(|(r, row)| {
        let (j, k) = (r % dims[1], r / dims[1]);
        for (i, v) in row.iter_mut().enumerate() {
            f([i, j, k], v);
        }
    });
}

/// [`par_fill`] of two arrays of the same `dims` in one pass.
pub(crate) fn par_fill2<F>(dims: [usize; 3], a: &mut [f64], b: &mut [f64], f: F)
where
    F: Fn([usize; 3], &mut f64, &mut f64) + Sync,
{
    debug_assert_eq!(a.len(), dims[0] * dims[1] * dims[2]);
    debug_assert_eq!(b.len(), a.len());
    if dims[0] == 0 {
        return;
    }
    a.par_chunks_mut(dims[0]).zip(b.par_chunks_mut(dims[0])).with_min_len(8).enumerate().for_each(|(r, (ra, rb))| {
        let (j, k) = (r % dims[1], r / dims[1]);
        for (i, (va, vb)) in ra.iter_mut().zip(rb.iter_mut()).enumerate() {
            f([i, j, k], va, vb);
        }
    });
}

/// The inputs of [`predict`], face arrays in the layout of [`Layout::face`].
pub struct PredictorInput<'a> {
    /// Face velocities at the start of the step, m/s.
    pub velocity: [&'a [f64]; 3],
    /// Mass fluxes over the step, kg/m3 (mass per cell volume).
    pub mass_flux: [&'a [f64]; 3],
    /// Cell densities before the step, kg/m3.
    pub rho_old: &'a [f64],
    /// Cell densities after the interface moved, kg/m3.
    pub rho_new: &'a [f64],
    /// Cell viscosities, Pa s (empty: no viscous term).
    pub viscosity: &'a [f64],
    /// Their reciprocals, 1/(Pa s) (empty with `viscosity`).
    pub inverse_viscosity: &'a [f64],
    /// The six box sides (x-, x+, y-, y+, z-, z+).
    pub sides: [Side; 6],
    /// Time step, s.
    pub dt: f64,
}

/// Index strides of the layout: `face[d][e]` is the step of the face array
/// of component `d` along `e`, `cell[e]` that of the cell arrays.
#[derive(Clone, Copy)]
struct Strides {
    face: [[usize; 3]; 3],
    cell: [usize; 3],
}

impl Strides {
    fn new(l: &Layout) -> Strides {
        let face = std::array::from_fn(|d| {
            let f = l.face_dims(d);
            [1, f[0], f[0] * f[1]]
        });
        Strides { face, cell: [1, l.n[0], l.n[0] * l.n[1]] }
    }
}

/// Net momentum leaving the control volume of face `q` (component `d`,
/// index `f0`) over the step, kg/(m2 s) (per unit cell volume): first-order
/// upwind with the VOF-consistent mass fluxes.
#[inline]
fn momentum_outflow(l: &Layout, st: &Strides, inp: &PredictorInput<'_>, d: usize, q: [usize; 3], f0: usize) -> f64 {
    let u = inp.velocity[d];
    let md = inp.mass_flux[d];
    let sd = st.face[d];
    let (fp, fm) = (f0 + sd[d], f0 - sd[d]);
    let m_plus = 0.5 * (md[f0] + md[fp]);
    let m_minus = 0.5 * (md[fm] + md[f0]);
    let mut out =
        m_plus * if m_plus > 0.0 { u[f0] } else { u[fp] } - m_minus * if m_minus > 0.0 { u[fm] } else { u[f0] };
    // The two cells of the control volume, cp = q and cm = q - e_d; their
    // faces normal to e are g (of cp) and g - se[d] (of cm), the upper ones
    // one se[e] further.
    for e in 0..l.dims {
        if e == d {
            continue;
        }
        let me = inp.mass_flux[e];
        let se = st.face[e];
        let g = l.face(e, q);
        let m_top = 0.5 * (me[g - se[d] + se[e]] + me[g + se[e]]);
        let above = if q[e] + 1 < l.n[e] { u[f0 + sd[e]] } else { u[f0] };
        out += m_top * if m_top > 0.0 { u[f0] } else { above };
        let m_bot = 0.5 * (me[g - se[d]] + me[g]);
        let below = if q[e] > 0 { u[f0 - sd[e]] } else { u[f0] };
        out -= m_bot * if m_bot > 0.0 { below } else { u[f0] };
    }
    out
}

/// Harmonic mean of four edge-adjacent cell viscosities: the shear stress
/// across a layered interface is continuous, so the layers act in series
/// (Patankar 1980, section 4.2-4). It also keeps a gas face beside the metal
/// at the gas's momentum diffusivity, which the explicit step's limit
/// `rho h^2 / (2 d mu)` is computed with; an arithmetic mean would put a
/// quarter of the metal viscosity on a face of gas density.
///
/// Takes the four reciprocals `1 / mu` (computed once per cell, the same
/// bits as dividing here).
#[inline]
fn harmonic4(inv_a: f64, inv_b: f64, inv_c: f64, inv_d: f64) -> f64 {
    4.0 / (inv_a + inv_b + inv_c + inv_d)
}

/// Viscous force density on face `q` (component `d`, index `f0`, cells
/// `b = q` and `a = q - e_d`), N/m3.
#[inline]
fn viscous_force(
    l: &Layout,
    st: &Strides,
    inp: &PredictorInput<'_>,
    d: usize,
    q: [usize; 3],
    f0: usize,
    (a, b): (usize, usize),
) -> f64 {
    let h = l.h;
    let (mu, inv) = (inp.viscosity, inp.inverse_viscosity);
    let u = inp.velocity[d];
    let sd = st.face[d];
    let sc = st.cell;
    let (fp, fm) = (f0 + sd[d], f0 - sd[d]);
    let (mup, mum) = (mu[b], mu[a]);
    let mut force = 2.0 * (mup * (u[fp] - u[f0]) - mum * (u[f0] - u[fm])) / (h * h);
    for e in 0..l.dims {
        if e == d {
            continue;
        }
        let ue = inp.velocity[e];
        let se = st.face[e];
        // Faces normal to e of cp = q (g) and of cm = q - e_d (g - se[d]).
        let g = l.face(e, q);
        let (gp, gm) = (g, g - se[d]);
        // Upper edge (between faces q and q + e_e).
        let tau_top = if q[e] + 1 < l.n[e] {
            let mu_e = harmonic4(inv[b], inv[a], inv[b + sc[e]], inv[a + sc[e]]);
            mu_e * ((u[f0 + sd[e]] - u[f0]) / h + (ue[gp + se[e]] - ue[gm + se[e]]) / h)
        } else {
            let mu_e = 2.0 * mup * mum / (mup + mum);
            match inp.sides[2 * e + 1] {
                Side::Wall => mu_e * (-2.0 * u[f0] / h),
                Side::Open => mu_e * (ue[gp + se[e]] - ue[gm + se[e]]) / h,
            }
        };
        // Lower edge (between faces q - e_e and q).
        let tau_bot = if q[e] > 0 {
            let mu_e = harmonic4(inv[b], inv[a], inv[b - sc[e]], inv[a - sc[e]]);
            mu_e * ((u[f0] - u[f0 - sd[e]]) / h + (ue[gp] - ue[gm]) / h)
        } else {
            let mu_e = 2.0 * mup * mum / (mup + mum);
            match inp.sides[2 * e] {
                Side::Wall => mu_e * (2.0 * u[f0] / h),
                Side::Open => mu_e * (ue[gp] - ue[gm]) / h,
            }
        };
        force += (tau_top - tau_bot) / h;
    }
    force
}

/// The predicted velocity `U*` on every interior face (box faces are left
/// to the caller): `rho_new_f U* = rho_old_f U^n - (momentum outflow) + dt
/// (viscous force)`, face densities the means of the two cells.
///
/// Rows of faces are computed in parallel (rayon), each face as in a serial
/// loop.
pub fn predict(l: &Layout, inp: &PredictorInput<'_>, out: [&mut [f64]; 3]) {
    let st = Strides::new(l);
    for (d, out_d) in out.into_iter().enumerate().take(l.dims) {
        let fdim = l.face_dims(d);
        par_fill(fdim, out_d, |q, out_f| {
            if q[d] == 0 || q[d] == l.n[d] {
                return;
            }
            let f = l.face(d, q);
            let b = l.cell(q);
            let a = b - st.cell[d];
            let rho_old = 0.5 * (inp.rho_old[a] + inp.rho_old[b]);
            let rho_new = 0.5 * (inp.rho_new[a] + inp.rho_new[b]);
            let mut momentum = rho_old * inp.velocity[d][f] - momentum_outflow(l, &st, inp, d, q, f);
            if !inp.viscosity.is_empty() {
                momentum += inp.dt * viscous_force(l, &st, inp, d, q, f, (a, b));
            }
            *out_f = momentum / rho_new;
        });
    }
}
