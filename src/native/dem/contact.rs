//! Contact laws of LIGGGHTS 3.8.0 `pair_style gran model hertz tangential
//! history rolling_friction cdt|epsd` and `fix wall/gran` (same formulas).
//!
//! Sources (LIGGGHTS-PUBLIC, CFDEMproject, `src/`):
//! - `normal_model_hertz.h`: `kn = 4/3 Y* sqrt(R* dn)`, `Sn = 2 Y* sqrt(R* dn)`,
//!   `St = kt = 8 G* sqrt(R* dn)`, `gamman = -2 sqrt(5/6) beta sqrt(Sn m*)`,
//!   `gammat = -2 sqrt(5/6) beta sqrt(St m*)`, `Fn = kn dn - gamman vn` (no
//!   `limitForce`: the default, so Fn may turn slightly attractive at the end
//!   of a damped contact, as in LIGGGHTS).
//! - `surface_model_default.h`: `vn = (v_i - v_j).en`, contact radii
//!   `cr_i = r_i - dn/2`, `vtr = vt - (cr_i w_i + cr_j w_j) x en` (wall:
//!   `cr_i w_i` only); for walls `wr = cr_i w_i / |d|`.
//! - `tangential_model_history.h`: `shear += vtr dt`, then the normal part of
//!   `shear` is removed (rotation into the current tangent plane);
//!   `Ft = -kt shear`; if `kt |shear| > mu |Fn|` it is scaled to `mu |Fn|` and
//!   the spring truncated to `shear = -Ft/kt`, else `Ft -= gammat vtr`. Torque
//!   on i: `-cr_i en x Ft`, on j: `-cr_j en x Ft`.
//! - `rolling_model_cdt.h`: pair `T_r = mu_r kn dn R* (w_i - w_j)/|w_i - w_j|`,
//!   wall `T_r = mu_r kn dn cr_i wr/|wr|`; the normal (torsion) part of `T_r`
//!   is removed afterwards; torque `-T_r` on i, `+T_r` on j. Note it uses the
//!   elastic part `kn dn` of the normal force, not the damped `Fn`.
//! - `rolling_model_epsd.h` (Ai, Chen, Rotter, Ooi, Powder Technol. 206 (2011)
//!   269, model type C): `kr = 2.25 kn mu_r^2 R*^2`, `T = T_old + kr dt wr_t`
//!   (`wr_t` the tangential part of the relative angular velocity), limited to
//!   `|Fn| R* mu_r` (spring then saturated, no dashpot), otherwise a dashpot
//!   `eta 2 sqrt(I_r kr) wr_t` is added, `eta = coefficientRollingViscousDamping`,
//!   `I_r = 1.4 (m_i r_i^2)(m_j r_j^2)/(m_i r_i^2 + m_j r_j^2)` (wall:
//!   `1.4 m_i r_i^2`, `R* = r_i`).
//! - `beta = ln e / sqrt(ln^2 e + pi^2)`; `Y* = 1/((1-nu^2)/E + (1-nu^2)/E)`,
//!   `G* = 1/(2(2-nu)(1+nu)/E + 2(2-nu)(1+nu)/E)` (`mech_param_gran.h`).

use crate::mesh::vector::v3;
use crate::scene::deposit::RollingModel;
use nalgebra::Vector3;

/// sqrt(5/6), as in LIGGGHTS.
const SQRT_FIVE_OVER_SIX: f64 = 0.912_870_929_175_276_9;

/// Material constants of one contact law (equal materials everywhere).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Model {
    /// Effective Young's modulus Y*, Pa.
    pub ystar: f64,
    /// Effective shear modulus G*, Pa.
    pub gstar: f64,
    /// -2 sqrt(5/6) beta (>= 0).
    pub damp: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Rolling friction coefficient.
    pub mur: f64,
    pub rolling: RollingModel,
    /// epsd viscous damping coefficient.
    pub roll_visc: f64,
    /// Time step, s.
    pub dt: f64,
    /// sqrt(St/Sn) = sqrt(4 G*/Y*).
    pub st_over_sn_sqrt: f64,
}

impl Model {
    /// The constants of `p` (LIGGGHTS `mech_param_gran.h` mixing for one material).
    pub(crate) fn new(p: &super::DemParams) -> Self {
        let (young, poisson, restitution) = (p.young_modulus, p.poisson_ratio, p.restitution);
        let (mu, mur, rolling, roll_visc, dt) =
            (p.friction, p.rolling_friction, p.rolling_model, p.rolling_damping, p.dt);
        let ystar = young / (2.0 * (1.0 - poisson * poisson));
        let gstar = young / (4.0 * (2.0 - poisson) * (1.0 + poisson));
        let beta = if restitution >= 1.0 {
            0.0
        } else {
            let l = restitution.ln();
            l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
        };
        Model {
            ystar,
            gstar,
            damp: -2.0 * SQRT_FIVE_OVER_SIX * beta,
            mu,
            mur,
            rolling,
            roll_visc,
            dt,
            st_over_sn_sqrt: (4.0 * gstar / ystar).sqrt(),
        }
    }
}

/// History of one contact: tangential spring (m) and epsd rolling torque (N m).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct History {
    pub shear: [f64; 3],
    pub roll: [f64; 3],
}

/// Geometry and kinematics of one contact, seen from particle i.
pub(crate) struct Contact {
    /// Unit normal from j (or the wall point) to i.
    pub en: [f64; 3],
    /// Centre (or centre-to-wall-point) distance, m.
    pub dist: f64,
    /// Overlap, m.
    pub deltan: f64,
    /// Effective radius R*, m.
    pub reff: f64,
    /// Effective mass m*, kg.
    pub meff: f64,
    /// v_i - v_j, m/s.
    pub vr: [f64; 3],
    pub wi: [f64; 3],
    pub wj: [f64; 3],
    pub radi: f64,
    pub radj: f64,
    pub mi: f64,
    pub mj: f64,
    pub is_wall: bool,
}

/// Force on i (N), torque on i and on j (N m); the force on j is minus that on i.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ContactOut {
    pub f: [f64; 3],
    pub ti: [f64; 3],
    pub tj: [f64; 3],
}

/// One Hertz/history/rolling contact, updating its history.
#[inline(always)]
pub(crate) fn contact_force(m: &Model, c: &Contact, h: &mut History) -> ContactOut {
    let (en, vr, wi, wj) = (v3(c.en), v3(c.vr), v3(c.wi), v3(c.wj));
    let vn = vr.dot(&en);
    let vt = vr - en * vn;
    let (cri, crj) = (c.radi - 0.5 * c.deltan, c.radj - 0.5 * c.deltan);
    // surface_model_default.h: wr = (cri wi + crj wj)/r, vtr = vt - wr x delta
    let wsum = if c.is_wall { wi * cri } else { wi * cri + wj * crj };
    let vtr = vt - wsum.cross(&en);

    let sqrtval = (c.reff * c.deltan).sqrt();
    let sn = 2.0 * m.ystar * sqrtval;
    let kt = 8.0 * m.gstar * sqrtval;
    let kn = 4.0 / 3.0 * m.ystar * sqrtval;
    // gamman = -2 sqrt(5/6) beta sqrt(Sn m*), gammat likewise with St
    // (St/Sn = 4 G*/Y*, so one square root serves both)
    let gamman = m.damp * (sn * c.meff).sqrt();
    let gammat = gamman * m.st_over_sn_sqrt;
    let fn_ = kn * c.deltan - gamman * vn;
    let mut f = en * fn_;

    // tangential history
    let sh = v3(h.shear) + vtr * m.dt;
    let rsht = sh.dot(&en);
    let sh = sh - en * rsht;
    let shrmag = sh.norm();
    let mut ft = sh * -kt;
    let ft_shear = kt * shrmag;
    let ft_friction = m.mu * fn_.abs();
    if ft_shear > ft_friction {
        if shrmag != 0.0 {
            let ratio = ft_friction / ft_shear;
            ft *= ratio;
            h.shear = (ft * (-1.0 / kt)).into();
        } else {
            ft = Vector3::zeros();
            h.shear = sh.into();
        }
    } else {
        h.shear = sh.into();
        ft -= vtr * gammat;
    }
    f += ft;
    let tor = en.cross(&ft);
    let mut ti = tor * -cri;
    let mut tj = tor * -crj;

    // rolling resistance
    let wr = if c.is_wall { wi * (cri / c.dist) } else { wi - wj };
    match m.rolling {
        RollingModel::Off => {}
        RollingModel::Cdt => {
            let wmag = wr.norm();
            if wmag > 0.0 {
                let arm = if c.is_wall { cri } else { c.reff };
                let rt = wr * (m.mur * kn * c.deltan * arm / wmag);
                let rt = rt - en * rt.dot(&en);
                ti -= rt;
                tj += rt;
            }
        }
        RollingModel::Epsd => {
            let r_inertia = if c.is_wall {
                1.4 * c.mi * c.radi * c.radi
            } else {
                let (a, b) = (c.mi * c.radi * c.radi, c.mj * c.radj * c.radj);
                1.4 * a * b / (a + b)
            };
            let wr_t = wr - en * wr.dot(&en);
            let kr = 2.25 * kn * m.mur * m.mur * c.reff * c.reff;
            let mut rt = v3(h.roll) + wr_t * (m.dt * kr);
            let mag = rt.norm();
            let max = fn_.abs() * c.reff * m.mur;
            if mag > max {
                rt *= max / mag;
                h.roll = rt.into();
            } else {
                h.roll = rt.into();
                let r_coef = m.roll_visc * 2.0 * (r_inertia * kr).sqrt();
                rt += wr_t * r_coef;
            }
            ti -= rt;
            tj += rt;
        }
    }
    ContactOut { f: f.into(), ti: ti.into(), tj: tj.into() }
}
