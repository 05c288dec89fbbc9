//! Volumetric enthalpy of a metal/gas cell and its inversion.
//!
//! Eq. 10 of Wang et al. (2018), without flow, is written in conservative
//! enthalpy form so that energy is conserved to round-off:
//!
//! `H(T) = alpha rho_1 (h_1(T) + L f_l(T)) + (1 - alpha) rho_2 C_2 T`,
//!
//! with `h_1(T) = int_0^T C_1 = c0 T + c1 T^2/2 + c2 T^3/3` (Eq. 13) and the
//! liquid fraction of the metal `f_l = alpha_m / alpha_1 = (1 + erf(4 (T -
//! T_mid) / (T_l - T_s))) / 2` (Eq. 18 divided by alpha_1). The latent term
//! uses the metal density rho_1 (the paper's mixture rho would count gas mass
//! in interface cells; the difference is O(rho_2 / rho_1)).
//!
//! f_l is clipped to exactly 0 or 1 where |4 (T - T_mid) / (T_l - T_s)| > 6
//! (erfc(6) / 2 = 1e-17, below f64 resolution of 1), which lets cells far
//! from the freezing range take a closed-form update. Inside, (1 + erf x)/2
//! comes from a cubic Hermite table of exact values and slopes (error below
//! 3e-11), about ten times cheaper than libm's erf; H and dH/dT use the same
//! interpolant, so energy stays conserved to round-off.

use crate::material::Material;

/// Erf argument beyond which the liquid fraction is exactly 0 or 1.
const SATURATION: f64 = 6.0;

/// The thermal law of one material pair, precomputed for the inner loop.
#[derive(Debug, Clone, Copy)]
pub struct ThermalLaw {
    /// rho_1, kg/m3.
    pub metal_density: f64,
    /// c0, c1, c2 of C_1(T), J/(kg K).
    pub specific_heat: [f64; 3],
    /// k0, k1, k2 of k_1(T), W/(m K).
    pub conductivity: [f64; 3],
    /// L, J/kg (0 when latent heat is off).
    pub latent_heat: f64,
    /// (T_s + T_l) / 2, K.
    pub melt_mid: f64,
    /// 4 / (T_l - T_s), 1/K.
    pub melt_scale: f64,
    /// rho_2 C_2 of the gas, J/(m3 K).
    pub gas_capacity: f64,
    /// Temperature above which C_1 and k_1 are held at their values there, K
    /// (2 T_l: the range a scene's polynomials are validated over).
    pub property_cap: f64,
    /// k_2 of the gas, W/(m K).
    pub gas_conductivity: f64,
}

/// The freezing range of Eq. 18 as every model evaluates it: the energy
/// equation, the Darcy term, the surface tension below the liquidus and the
/// melt fraction written out all take `f_l(T) = (1 + erf(4 (T - T_mid) /
/// (T_l - T_s))) / 2` from here, through one table ([`half_erf_table`]),
/// so they see the same liquid fraction to the last bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeltRange {
    /// (T_s + T_l) / 2, K.
    pub mid: f64,
    /// 4 / (T_l - T_s), 1/K.
    pub scale: f64,
}

impl MeltRange {
    pub fn new(solidus: f64, liquidus: f64) -> MeltRange {
        MeltRange { mid: 0.5 * (solidus + liquidus), scale: 4.0 / (liquidus - solidus) }
    }

    /// f_l(T) in [0, 1].
    #[inline]
    pub fn liquid_fraction(&self, t: f64) -> f64 {
        half_erf_table(self.scale * (t - self.mid)).0
    }

    /// f_l and d f_l / dT (1/K), the slope that of the interpolant.
    #[inline]
    pub fn liquid_fraction_and_slope(&self, t: f64) -> (f64, f64) {
        let (f, d) = half_erf_table(self.scale * (t - self.mid));
        (f, self.scale * d)
    }
}

impl ThermalLaw {
    /// From a resolved material; `latent` switches the latent heat term.
    pub fn new(m: &Material, latent: bool) -> ThermalLaw {
        let range = MeltRange::new(m.solidus, m.liquidus);
        ThermalLaw {
            metal_density: m.density,
            specific_heat: m.specific_heat,
            conductivity: m.conductivity,
            latent_heat: if latent { m.latent_heat } else { 0.0 },
            melt_mid: range.mid,
            melt_scale: range.scale,
            gas_capacity: m.gas.density * m.gas.specific_heat,
            gas_conductivity: m.gas.conductivity,
            property_cap: 2.0 * m.liquidus,
        }
    }

    /// Whether C_1 is constant (c1 = c2 = 0).
    pub fn constant_capacity(&self) -> bool {
        self.specific_heat[1] == 0.0 && self.specific_heat[2] == 0.0
    }

    /// Whether k_1 is constant.
    pub fn constant_conductivity(&self) -> bool {
        self.conductivity[1] == 0.0 && self.conductivity[2] == 0.0
    }

    /// The freezing range.
    #[inline]
    pub fn melt_range(&self) -> MeltRange {
        MeltRange { mid: self.melt_mid, scale: self.melt_scale }
    }

    /// Liquid fraction of the metal f_l(T) in [0, 1] (Eq. 18 / alpha_1).
    #[inline]
    pub fn liquid_fraction(&self, t: f64) -> f64 {
        self.melt_range().liquid_fraction(t)
    }

    /// d f_l / dT, 1/K: the exact derivative of [`Self::liquid_fraction`]
    /// as tabulated, so Newton sees a consistent slope.
    #[inline]
    fn liquid_fraction_slope(&self, t: f64) -> f64 {
        self.melt_range().liquid_fraction_and_slope(t).1
    }

    /// f_l and its slope together (one table lookup).
    #[inline]
    fn liquid_fraction_and_slope(&self, t: f64) -> (f64, f64) {
        self.melt_range().liquid_fraction_and_slope(t)
    }

    /// -1 below the freezing range (f_l = 0 exactly), +1 above it, 0 inside.
    #[inline]
    pub fn phase_side(&self, t: f64) -> i8 {
        let x = self.melt_scale * (t - self.melt_mid);
        if x <= -SATURATION {
            -1
        } else if x >= SATURATION {
            1
        } else {
            0
        }
    }

    /// k of a cell with metal fraction `alpha` at `t`, W/(m K) (Eq. 7).
    #[inline]
    pub fn cell_conductivity(&self, alpha: f64, t: f64) -> f64 {
        let k = &self.conductivity;
        let t = t.min(self.property_cap);
        alpha * (k[0] + t * (k[1] + t * k[2])) + (1.0 - alpha) * self.gas_conductivity
    }

    /// Sensible metal enthalpy per mass h_1(T), J/kg.
    #[inline]
    fn metal_sensible(&self, t: f64) -> f64 {
        let c = &self.specific_heat;
        let poly = |t: f64| t * (c[0] + t * (0.5 * c[1] + t * (c[2] / 3.0)));
        if t <= self.property_cap {
            poly(t)
        } else {
            let tc = self.property_cap;
            poly(tc) + (c[0] + tc * (c[1] + tc * c[2])) * (t - tc)
        }
    }

    /// C_1(T) with the cap, J/(kg K).
    #[inline]
    fn metal_specific_heat(&self, t: f64) -> f64 {
        let c = &self.specific_heat;
        let t = t.min(self.property_cap);
        c[0] + t * (c[1] + t * c[2])
    }

    /// Volumetric enthalpy H(T) of a cell with metal fraction `alpha`, J/m3.
    #[inline]
    pub fn enthalpy(&self, alpha: f64, t: f64) -> f64 {
        alpha * self.metal_density * (self.metal_sensible(t) + self.latent_heat * self.liquid_fraction(t))
            + (1.0 - alpha) * self.gas_capacity * t
    }

    /// Latent part of H, J/m3.
    #[inline]
    pub fn latent_enthalpy(&self, alpha: f64, t: f64) -> f64 {
        alpha * self.metal_density * self.latent_heat * self.liquid_fraction(t)
    }

    /// dH/dT, J/(m3 K).
    #[inline]
    pub fn capacity(&self, alpha: f64, t: f64) -> f64 {
        alpha * self.metal_density * (self.metal_specific_heat(t) + self.latent_heat * self.liquid_fraction_slope(t))
            + (1.0 - alpha) * self.gas_capacity
    }

    /// Whether f_l is the same constant (0 or 1) at both temperatures (always
    /// true without latent heat).
    #[inline(always)]
    pub fn same_phase_side(&self, t0: f64, t1: f64) -> bool {
        let x0 = self.melt_scale * (t0 - self.melt_mid);
        let x1 = self.melt_scale * (t1 - self.melt_mid);
        (self.latent_heat == 0.0)
            | ((x0 <= -SATURATION) & (x1 <= -SATURATION))
            | ((x0 >= SATURATION) & (x1 >= SATURATION))
    }

    /// Branch-free update for the common case, written so a row of cells
    /// vectorises: second-order Taylor inversion of H about `t_old` plus one
    /// chord correction, valid while both temperatures lie on one side of
    /// the freezing range and below the property cap. Returns the new T
    /// and whether it is valid; callers use [`Self::solve`] where it is not.
    #[inline(always)]
    pub fn fast_update(&self, alpha: f64, t_old: f64, delta: f64, beta: f64) -> (f64, bool) {
        let c = &self.specific_heat;
        let rm = alpha * self.metal_density;
        let g0 = (1.0 - alpha) * self.gas_capacity + beta;
        let inv = 1.0 / (rm * (c[0] + t_old * (c[1] + t_old * c[2])) + g0);
        let x = delta * inv;
        let slope = rm * (c[1] + 2.0 * c[2] * t_old);
        let t1 = t_old + x - 0.5 * slope * inv * x * x;
        let dt1 = t1 - t_old;
        let dh = dt1 * (c[0] + 0.5 * c[1] * (t1 + t_old) + (c[2] / 3.0) * (t1 * t1 + t1 * t_old + t_old * t_old));
        let step = (rm * dh + g0 * dt1 - delta) * inv;
        let t = t1 - step;
        let x0 = self.melt_scale * (t_old - self.melt_mid);
        let x1 = self.melt_scale * (t - self.melt_mid);
        let same_side = (self.latent_heat == 0.0)
            | ((x0 <= -SATURATION) & (x1 <= -SATURATION))
            | ((x0 >= SATURATION) & (x1 >= SATURATION));
        let below_cap = (t_old <= self.property_cap) & (t <= self.property_cap);
        let converged = step.abs() <= 1e-9 * t;
        (t, same_side & below_cap & converged & (t > 0.0))
    }

    /// Solve `H(T) + beta T = H(t_old) + beta t_old + delta` for T, where
    /// `beta >= 0` is the implicit part of the surface losses (J/(m3 K)) and
    /// `delta` the energy added this step (J/m3). Returns `None` when no
    /// positive finite temperature satisfies it (an unstable step).
    #[inline]
    pub fn solve(&self, alpha: f64, t_old: f64, delta: f64, beta: f64) -> Option<f64> {
        let side = if self.latent_heat == 0.0 { -1 } else { self.phase_side(t_old) };
        if side != 0 {
            let t = if self.constant_capacity() {
                // H is linear on this side: closed form.
                let a = alpha * self.metal_density * self.specific_heat[0] + (1.0 - alpha) * self.gas_capacity;
                Some(t_old + delta / (a + beta))
            } else {
                self.newton_polynomial(alpha, t_old, delta, beta)
            };
            if let Some(t) = t {
                if (self.latent_heat == 0.0 || self.phase_side(t) == side) && t.is_finite() && t > 0.0 {
                    return Some(t);
                }
            }
        }
        self.newton_bracketed(alpha, t_old, delta, beta)
    }

    /// Newton on the polynomial part only (f_l constant on this side),
    /// written in differences from `t_old` so that small steps keep their
    /// digits.
    fn newton_polynomial(&self, alpha: f64, t_old: f64, delta: f64, beta: f64) -> Option<f64> {
        let rm = alpha * self.metal_density;
        let g0 = (1.0 - alpha) * self.gas_capacity + beta;
        if rm == 0.0 {
            return Some(t_old + delta / g0);
        }
        if delta == 0.0 {
            return Some(t_old);
        }
        let c = &self.specific_heat;
        let cap = self.property_cap;
        // h_1(t) - h_1(t_old), exact for the polynomial below the cap.
        let dh = |t: f64| {
            if t <= cap && t_old <= cap {
                (t - t_old) * (c[0] + 0.5 * c[1] * (t + t_old) + (c[2] / 3.0) * (t * t + t * t_old + t_old * t_old))
            } else {
                self.metal_sensible(t) - self.metal_sensible(t_old)
            }
        };
        // Second-order Taylor inversion about t_old, then one chord
        // correction with the same 1 / H'(t_old): one division per cell.
        // The chord step's own error is |step| |1 - H'(t) / H'(t_old)|; a
        // step below 1e-9 t therefore leaves under 1e-12 relative for the
        // steps a stable explicit update takes.
        let inv = 1.0 / (rm * self.metal_specific_heat(t_old) + g0);
        let x = delta * inv;
        let slope = if t_old <= cap { rm * (c[1] + 2.0 * c[2] * t_old) } else { 0.0 };
        let correction = 0.5 * slope * inv * x * x;
        let t1 = if correction.abs() < 0.5 * x.abs() { t_old + x - correction } else { t_old + x };
        let step = (rm * dh(t1) + g0 * (t1 - t_old) - delta) * inv;
        let mut t = t1 - step;
        if step.abs() <= 1e-9 * t.abs() {
            return t.is_finite().then_some(t);
        }
        for _ in 0..50 {
            let g = rm * dh(t) + g0 * (t - t_old) - delta;
            let step = g / (rm * self.metal_specific_heat(t) + g0);
            t -= step;
            if !(t.is_finite() && t > 0.0) {
                return None;
            }
            // Newton converges quadratically: after a correction of
            // relative size 1e-7 the remaining error is about
            // (C'/2C) step^2, below 1e-14 relative for any validated C(T).
            if step.abs() <= 1e-7 * t.abs() {
                return Some(t);
            }
        }
        Some(t)
    }

    /// Safeguarded Newton (bisection fallback) on the full H(T).
    fn newton_bracketed(&self, alpha: f64, t_old: f64, delta: f64, beta: f64) -> Option<f64> {
        let rm = alpha * self.metal_density;
        let gas = (1.0 - alpha) * self.gas_capacity + beta;
        // g(T) = H(T) + beta T - target and g'(T), one table lookup each.
        let eval = |t: f64| {
            let (f, df) = self.liquid_fraction_and_slope(t);
            let h = rm * (self.metal_sensible(t) + self.latent_heat * f) + gas * t;
            let dh = rm * (self.metal_specific_heat(t) + self.latent_heat * df) + gas;
            (h, dh)
        };
        let (h0, dh0) = eval(t_old);
        let target = h0 + delta;
        if !target.is_finite() || target <= 0.0 {
            return None;
        }
        // H is increasing: keep a bracket [lo, hi] (hi unknown at first).
        // Newton alone can cycle across the steep mushy range (seen: a cell
        // with alpha 1e-3 between 1867 and 1916 K, the bracket shrinking by
        // 0.4 K per cycle, 200 iterations ending 15 % of the latent heat
        // off), so a step that did not halve the bracket within two
        // iterations is replaced by bisection (as rtsafe, Press et al.,
        // Numerical Recipes 9.4), which bounds the iterations by the bits
        // of the bracket.
        let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
        let mut width = [f64::INFINITY; 2];
        let mut t = t_old + delta / dh0;
        if !(t > 0.0 && t.is_finite()) {
            t = 0.5 * t_old;
        }
        for _ in 0..300 {
            let (h, dh) = eval(t);
            let g = h - target;
            if g == 0.0 {
                return Some(t);
            }
            if g > 0.0 {
                hi = t;
            } else {
                lo = t;
            }
            let slow = hi.is_finite() && hi - lo > 0.5 * width[0];
            width = [width[1], hi - lo];
            let mut next = t - g / dh;
            if slow || !(next > lo && next < hi) {
                next = if hi.is_finite() { 0.5 * (lo + hi) } else { 2.0 * t.max(1.0) };
            }
            let moved = (next - t).abs();
            t = next;
            if moved <= 1e-12 * t || hi - lo <= 1e-12 * t {
                return (t.is_finite() && t < 1.0e9).then_some(t);
            }
        }
        // No convergence: an unstable step, not a silently wrong temperature.
        None
    }
}

/// Nodes per unit of x in the table of (1 + erf x) / 2.
const TABLE_DENSITY: f64 = 128.0;
/// Intervals in [-SATURATION, SATURATION].
const TABLE_INTERVALS: usize = (2.0 * SATURATION * TABLE_DENSITY) as usize;

/// (1 + erf x) / 2 and its derivative at the nodes x_i = -6 + i / 128.
static HALF_ERF: std::sync::LazyLock<Vec<[f64; 2]>> = std::sync::LazyLock::new(|| {
    (0..=TABLE_INTERVALS)
        .map(|i| {
            let x = -SATURATION + i as f64 / TABLE_DENSITY;
            [0.5 * (1.0 + libm::erf(x)), (-x * x).exp() / std::f64::consts::PI.sqrt()]
        })
        .collect()
});

/// (1 + erf x) / 2 and its derivative by cubic Hermite interpolation of
/// exact node values and slopes (error below 3e-11; exactly 0 / 1 beyond
/// |x| = 6). The derivative returned is that of the interpolant.
#[inline]
pub fn half_erf_table(x: f64) -> (f64, f64) {
    if x <= -SATURATION {
        return (0.0, 0.0);
    }
    if x >= SATURATION {
        return (1.0, 0.0);
    }
    let table = &*HALF_ERF;
    let u = (x + SATURATION) * TABLE_DENSITY;
    let i = (u as usize).min(TABLE_INTERVALS - 1);
    let s = u - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    let w = 1.0 / TABLE_DENSITY;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let f = h00 * a[0] + h10 * w * a[1] + h01 * b[0] + h11 * w * b[1];
    let d00 = 6.0 * s2 - 6.0 * s;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = -6.0 * s2 + 6.0 * s;
    let d11 = 3.0 * s2 - 2.0 * s;
    let df = (d00 * a[0] + d01 * b[0]) * TABLE_DENSITY + d10 * a[1] + d11 * b[1];
    (f, df)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{TI64_LITERATURE, TI64_PAPER};

    #[test]
    fn a_nearly_empty_cell_heated_into_the_mushy_range_gets_its_enthalpy() {
        // From a flow run: a cell with alpha 1e-3 heated from below the
        // freezing range into it. Plain safeguarded Newton cycled between
        // 1867 and 1916 K and stopped 1.2e6 J/m3 (15 %) off after 200
        // iterations.
        let law = ThermalLaw::new(&TI64_LITERATURE, true);
        let (alpha, t_old, delta) = (1.0570657609069727e-3, 1.5168127495416754e3, 1.8322210204583984e6);
        let target = law.enthalpy(alpha, t_old) + delta;
        let t = law.solve(alpha, t_old, delta, 0.0).expect("a temperature");
        let miss = (law.enthalpy(alpha, t) - target) / target;
        assert!(miss.abs() < 1e-12, "T = {t} K misses the enthalpy by {miss:e} relative");
        assert!(t > 1867.0 && t < 1900.0, "T = {t} K");
        // And across the whole range of fractions and steps.
        for &alpha in &[1e-8, 1e-5, 1e-3, 0.05, 0.5, 1.0] {
            for &t_old in &[300.0f64, 1500.0, 1850.0, 1903.0, 1950.0, 2500.0] {
                for &dt in &[-400.0f64, -50.0, -1.0, 1.0, 50.0, 400.0, 3000.0] {
                    let target = law.enthalpy(alpha, (t_old + dt).max(1.0));
                    let delta = target - law.enthalpy(alpha, t_old);
                    let t = law.solve(alpha, t_old, delta, 0.0).expect("a temperature");
                    let miss = (law.enthalpy(alpha, t) - target) / target;
                    assert!(miss.abs() < 1e-11, "alpha {alpha} T {t_old} + {dt}: miss {miss:e}");
                }
            }
        }
    }

    #[test]
    fn inversion_recovers_enthalpy_everywhere() {
        for m in [TI64_PAPER, TI64_LITERATURE] {
            let law = ThermalLaw::new(&m, true);
            for &alpha in &[0.0, 0.3, 1.0] {
                for i in 0..400 {
                    let t0 = 300.0 + 10.0 * i as f64;
                    for &dt in &[-50.0, -1.0, 0.5, 20.0, 300.0] {
                        let t1 = t0 + dt;
                        let delta = law.enthalpy(alpha, t1) - law.enthalpy(alpha, t0);
                        let beta = 1.0e3 * alpha;
                        let got = law
                            .solve(alpha, t0, delta + beta * (t1 - t0), beta)
                            .unwrap_or_else(|| panic!("alpha {alpha} t0 {t0} t1 {t1} {}", m.preset));
                        assert!((got - t1).abs() < 1e-7 * t1, "alpha {alpha} t0 {t0} want {t1} got {got}");
                    }
                }
            }
        }
    }

    #[test]
    fn erf_table_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..=120_000 {
            let x = -6.0 + i as f64 * 1e-4;
            let (f, d) = half_erf_table(x);
            worst = worst.max((f - 0.5 * (1.0 + libm::erf(x))).abs());
            assert!((d - (-x * x).exp() / std::f64::consts::PI.sqrt()).abs() < 1e-6);
        }
        assert!(worst < 3e-11, "worst table error {worst:e}");
    }

    #[test]
    fn liquid_fraction_is_half_at_mid_and_saturates() {
        let law = ThermalLaw::new(&TI64_PAPER, true);
        assert!((law.liquid_fraction(law.melt_mid) - 0.5).abs() < 1e-15);
        assert_eq!(law.liquid_fraction(300.0), 0.0);
        assert_eq!(law.liquid_fraction(3000.0), 1.0);
    }
}
