//! Evaporation at the metal surface: the saturation pressure, the
//! evaporative heat loss and the recoil pressure. Both are off in the
//! paper (Wang et al. 2018, section 2.3: "recoil pressure is not taken into
//! consideration"); docs/physics.md#evaporation has them as options.
//! Without them nothing caps the surface temperature near boiling: at 300 W
//! on powder the paper's scene passes 2e4 K in the first 17 us.
//!
//! - Saturation pressure by Clausius-Clapeyron with a constant heat of
//!   vaporisation, `p_sat(T) = p_a exp(L_v M / R (1/T_b - 1/T))`.
//! - Recoil pressure on the liquid surface, `p_r = 0.54 p_sat(T)`, for
//!   evaporation into a gas at rest with the Knudsen layer's jump conditions
//!   (Anisimov 1968, Sov. Phys. JETP 27:182; Knight 1979, AIAA J. 17:519).
//! - Net evaporated mass flux by Hertz-Knudsen-Langmuir with the 18 %
//!   back-condensation of the same jump conditions, `m = (1 - beta_r)
//!   sqrt(M / (2 pi R T)) p_sat(T)`, `beta_r = 0.18`, and the heat it takes,
//!   `q_e = L_v m` (as in Khairallah et al. 2016, Acta Mater. 108:36,
//!   Eq. 3-4).
//!
//! The evaporated mass (`q_e / L_v` per area) leaves the metal fraction at
//! the end of each energy step (`native::thermal`,
//! docs/physics.md#evaporated-mass-leaves-the-metal). No I/O happens here.

use serde::Serialize;

/// Universal gas constant, J/(mol K).
pub const GAS_CONSTANT: f64 = 8.314_462_618;

/// Recoil pressure over saturation pressure for evaporation into vacuum or
/// a gas at rest (Anisimov 1968).
pub const RECOIL_FRACTION: f64 = 0.54;

/// Share of the evaporated flux that recondenses on the surface, beta_r
/// (Anisimov 1968; Knight 1979).
pub const BACK_CONDENSATION: f64 = 0.18;

/// The vapour properties of a metal, everything evaporation and recoil need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vapour {
    /// T_b at the ambient pressure, K.
    pub boiling_temperature: f64,
    /// L_v, J/kg.
    pub vaporization_heat: f64,
    /// M, kg/mol.
    pub molar_mass: f64,
    /// p_a, the pressure at which the metal boils at T_b, Pa.
    pub ambient_pressure: f64,
}

impl Vapour {
    /// `L_v M / R`, K: the Clausius-Clapeyron exponent's scale.
    #[inline]
    fn clausius_temperature(&self) -> f64 {
        self.vaporization_heat * self.molar_mass / GAS_CONSTANT
    }

    /// Saturation pressure `p_sat(T)`, Pa (Clausius-Clapeyron; equal to the
    /// ambient pressure at T_b).
    #[inline]
    pub fn saturation_pressure(&self, t: f64) -> f64 {
        let a = self.clausius_temperature();
        self.ambient_pressure * (a * (1.0 / self.boiling_temperature - 1.0 / t)).exp()
    }

    /// Recoil pressure `0.54 p_sat(T)` on the liquid surface, Pa.
    #[inline]
    pub fn recoil_pressure(&self, t: f64) -> f64 {
        RECOIL_FRACTION * self.saturation_pressure(t)
    }

    /// Net evaporated mass flux `(1 - beta_r) sqrt(M / (2 pi R T)) p_sat(T)`,
    /// kg/(m2 s).
    #[inline]
    pub fn mass_flux(&self, t: f64) -> f64 {
        let kinetic = (self.molar_mass / (2.0 * std::f64::consts::PI * GAS_CONSTANT * t)).sqrt();
        (1.0 - BACK_CONDENSATION) * kinetic * self.saturation_pressure(t)
    }

    /// Evaporative heat flux `q_e = L_v m(T)` and its slope `dq_e/dT =
    /// q_e (L_v M / (R T^2) - 1 / (2 T))`, W/m2 and W/(m2 K), for the
    /// semi-implicit linearisation about the old temperature. Zero at and
    /// below 0 K.
    #[inline]
    pub fn heat_flux_and_slope(&self, t: f64) -> (f64, f64) {
        if t <= 0.0 {
            return (0.0, 0.0);
        }
        let q = self.vaporization_heat * self.mass_flux(t);
        let slope = q * (self.clausius_temperature() / (t * t) - 0.5 / t);
        (q, slope)
    }

    /// The temperature at which the evaporative heat flux alone carries
    /// `flux` W/m2 away (bisection on the monotone `q_e`), K: an upper bound
    /// of a surface's steady temperature under that absorbed flux.
    pub fn temperature_for_heat_flux(&self, flux: f64) -> f64 {
        let (mut lo, mut hi) = (1.0, 1.0e5);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.heat_flux_and_slope(mid).0 < flux {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ti64() -> Vapour {
        Vapour {
            boiling_temperature: 3315.0,
            vaporization_heat: 9.83e6,
            molar_mass: 0.0446,
            ambient_pressure: 101_325.0,
        }
    }

    #[test]
    fn boils_at_the_ambient_pressure() {
        let v = ti64();
        assert!((v.saturation_pressure(3315.0) / 101_325.0 - 1.0).abs() < 1e-14);
        assert!((v.recoil_pressure(3315.0) - 0.54 * 101_325.0).abs() < 1e-9);
        // Clausius-Clapeyron: d ln p / d(1/T) = -L_v M / R.
        let (t1, t2) = (3000.0, 4000.0);
        let slope = (v.saturation_pressure(t2) / v.saturation_pressure(t1)).ln() / (1.0 / t2 - 1.0 / t1);
        assert!((slope + 9.83e6 * 0.0446 / GAS_CONSTANT).abs() < 1e-8 * slope.abs());
    }

    #[test]
    fn heat_flux_slope_is_the_derivative() {
        let v = ti64();
        for t in [1500.0, 2500.0, 3315.0, 5000.0, 9000.0] {
            let (_, s) = v.heat_flux_and_slope(t);
            let dt = 1e-5 * t;
            let fd = (v.heat_flux_and_slope(t + dt).0 - v.heat_flux_and_slope(t - dt).0) / (2.0 * dt);
            assert!((s / fd - 1.0).abs() < 1e-5, "T {t}: slope {s:e}, difference {fd:e}");
        }
    }

    #[test]
    fn kinetic_flux_at_boiling() {
        // At T_b: m = 0.82 * 101325 * sqrt(0.0446 / (2 pi 8.314 3315)).
        let v = ti64();
        let expect = 0.82 * 101_325.0 * (0.0446 / (2.0 * std::f64::consts::PI * GAS_CONSTANT * 3315.0)).sqrt();
        assert!((v.mass_flux(3315.0) / expect - 1.0).abs() < 1e-12);
        let t = v.temperature_for_heat_flux(1.0e10);
        assert!((v.heat_flux_and_slope(t).0 / 1.0e10 - 1.0).abs() < 1e-9);
    }
}
