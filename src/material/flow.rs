//! Material laws of the melt flow (Wang et al. 2018, Eq. 7, 15, 17, 18 and
//! the Darcy term of Eq. 9, with the corrections of docs/physics.md#corrections-to-the-paper).

use crate::material::thermal::MeltRange;
use crate::material::vapour::Vapour;
use crate::material::Material;

/// Default Darcy regularisation `Dcs` (docs/physics.md#darcy-damping).
pub const DARCY_EPSILON: f64 = 1e-3;

/// Standard gravity, m/s2 (acts along -z).
pub const GRAVITY: f64 = 9.81;

/// Everything the momentum equation needs from the material pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowLaw {
    /// rho_1, kg/m3.
    pub metal_density: f64,
    /// rho_2, kg/m3.
    pub gas_density: f64,
    /// mu_l, Pa s.
    pub liquid_viscosity: f64,
    /// mu_s, Pa s (Eq. 17).
    pub solid_viscosity: f64,
    /// mu_2, Pa s.
    pub gas_viscosity: f64,
    /// sigma_l at the liquidus, N/m (Eq. 15).
    pub surface_tension: f64,
    /// dsigma/dT above the liquidus, N/(m K).
    pub surface_tension_gradient: f64,
    /// T_s, K.
    pub solidus: f64,
    /// T_l, K.
    pub liquidus: f64,
    /// Dc, kg/(m3 s).
    pub darcy_constant: f64,
    /// Dcs, 1 ([`DARCY_EPSILON`]).
    pub darcy_epsilon: f64,
    /// Gravity vector, m/s2.
    pub gravity: [f64; 3],
    /// Metal viscosity is held at or below this, Pa s (see
    /// [`FlowLaw::metal_viscosity`]); `f64::INFINITY` applies Eq. 17 as is.
    pub viscosity_cap: f64,
    /// The metal's vapour (recoil pressure).
    pub vapour: Vapour,
}

impl FlowLaw {
    /// From a resolved material; gravity along -z, no viscosity cap.
    pub fn new(m: &Material) -> FlowLaw {
        FlowLaw {
            metal_density: m.density,
            gas_density: m.gas.density,
            liquid_viscosity: m.liquid_viscosity,
            solid_viscosity: m.solid_viscosity,
            gas_viscosity: m.gas.viscosity,
            surface_tension: m.surface_tension,
            surface_tension_gradient: m.surface_tension_gradient,
            solidus: m.solidus,
            liquidus: m.liquidus,
            darcy_constant: m.darcy_constant,
            darcy_epsilon: DARCY_EPSILON,
            gravity: [0.0, 0.0, -GRAVITY],
            viscosity_cap: f64::INFINITY,
            vapour: m.vapour(),
        }
    }

    /// Mixture density `alpha rho_1 + (1 - alpha) rho_2` (Eq. 7), kg/m3.
    #[inline]
    pub fn density(&self, alpha: f64) -> f64 {
        alpha * self.metal_density + (1.0 - alpha) * self.gas_density
    }

    /// The freezing range (Eq. 18), the one the energy equation uses.
    #[inline]
    pub fn melt_range(&self) -> MeltRange {
        MeltRange::new(self.solidus, self.liquidus)
    }

    /// Liquid fraction of the metal `f_l = alpha_m / alpha_1 = (1 + erf(4 (T -
    /// T_mid) / (T_l - T_s))) / 2` (Eq. 18 divided by alpha_1), bit for bit
    /// the energy equation's ([`MeltRange`]).
    #[inline]
    pub fn liquid_fraction(&self, t: f64) -> f64 {
        self.melt_range().liquid_fraction(t)
    }

    /// Metal viscosity (Eq. 17): `ln mu_1 = erfc(4 (ln T - (ln T_s + ln T_l)/2)
    /// / (ln T_l - ln T_s)) / 2 (ln mu_s - ln mu_l) + ln mu_l`, held at or
    /// below [`FlowLaw::viscosity_cap`]: the explicit viscous step is stable
    /// only up to a viscosity set by dt, and above it the Darcy term, not
    /// viscosity, holds the solid still (docs/physics.md#viscosity-cap: "cap it and rely on the
    /// Darcy term").
    pub fn metal_viscosity(&self, t: f64) -> f64 {
        let (ls, ll) = (self.solidus.ln(), self.liquidus.ln());
        let x = 4.0 * (t.max(1.0).ln() - 0.5 * (ls + ll)) / (ll - ls);
        let ln_mu =
            0.5 * libm::erfc(x) * (self.solid_viscosity.ln() - self.liquid_viscosity.ln()) + self.liquid_viscosity.ln();
        ln_mu.exp().min(self.viscosity_cap)
    }

    /// Mixture viscosity `alpha mu_1(T) + (1 - alpha) mu_2` (Eq. 7), Pa s.
    #[inline]
    pub fn viscosity(&self, alpha: f64, t: f64) -> f64 {
        alpha * self.metal_viscosity(t) + (1.0 - alpha) * self.gas_viscosity
    }

    /// Surface tension (Eq. 15 as corrected, docs/physics.md#surface-tension-coefficient), N/m: below the
    /// liquidus `sigma_l (1 + erf(4 (T - T_mid) / (T_l - T_s))) / (1 + erf 2)`,
    /// that is `sigma_l f_l(T) / f_l(T_l)` with the liquid fraction of
    /// [`FlowLaw::liquid_fraction`]; above it `sigma_l + dsigma/dT (T -
    /// T_l)`; continuous at T_l to the last bit.
    pub fn surface_tension(&self, t: f64) -> f64 {
        if t > self.liquidus {
            self.surface_tension + self.surface_tension_gradient * (t - self.liquidus)
        } else {
            let range = self.melt_range();
            self.surface_tension * range.liquid_fraction(t) / range.liquid_fraction(self.liquidus)
        }
    }

    /// d sigma / dT of [`FlowLaw::surface_tension`], N/(m K).
    pub fn surface_tension_slope(&self, t: f64) -> f64 {
        if t > self.liquidus {
            self.surface_tension_gradient
        } else {
            let range = self.melt_range();
            self.surface_tension * range.liquid_fraction_and_slope(t).1 / range.liquid_fraction(self.liquidus)
        }
    }

    /// Darcy coefficient `D = Dc alpha_1 (1 - f_l)^2 / (f_l^3 + Dcs)`, kg/(m3
    /// s): the form of the Eq. 9 sink in docs/physics.md#darcy-damping, acting on the metal only (a
    /// literal alpha_m would also freeze the gas).
    #[inline]
    pub fn darcy(&self, alpha: f64, t: f64) -> f64 {
        let fl = self.liquid_fraction(t);
        self.darcy_constant * alpha * (1.0 - fl) * (1.0 - fl) / (fl * fl * fl + self.darcy_epsilon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::TI64_PAPER;

    #[test]
    fn surface_tension_is_continuous_at_the_liquidus_and_its_slope_matches() {
        let law = FlowLaw::new(&TI64_PAPER);
        let tl = law.liquidus;
        assert!((law.surface_tension(tl) - law.surface_tension(tl + 1e-9)).abs() < 1e-9);
        for t in [1300.0, 1500.0, 1700.0, 1900.0, 2500.0] {
            let d = 1e-4;
            let fd = (law.surface_tension(t + d) - law.surface_tension(t - d)) / (2.0 * d);
            assert!((fd - law.surface_tension_slope(t)).abs() < 1e-8 * (1.0 + fd.abs()), "T {t}");
        }
    }

    #[test]
    fn darcy_and_surface_tension_see_the_energy_equations_liquid_fraction_bit_for_bit() {
        use crate::material::{ThermalLaw, TI64_LITERATURE};
        for m in [&TI64_PAPER, &TI64_LITERATURE] {
            let (flow, thermal) = (FlowLaw::new(m), ThermalLaw::new(m, true));
            for i in 0..=4000 {
                let t = 1700.0 + 0.1 * f64::from(i);
                assert_eq!(flow.liquid_fraction(t).to_bits(), thermal.liquid_fraction(t).to_bits(), "T {t}");
                // Against Eq. 15 with libm's erf: the table's absolute error
                // in f_l is below 3e-11, twice that through the ratio
                // f_l(T) / f_l(T_l), so sigma is within 1e-10 sigma_l.
                let mid = 0.5 * (m.solidus + m.liquidus);
                let erf = |x: f64| libm::erf(x);
                let sigma = if t > m.liquidus {
                    m.surface_tension + m.surface_tension_gradient * (t - m.liquidus)
                } else {
                    m.surface_tension / (1.0 + erf(2.0)) * (1.0 + erf(4.0 * (t - mid) / (m.liquidus - m.solidus)))
                };
                assert!((flow.surface_tension(t) - sigma).abs() <= 1e-10 * m.surface_tension, "T {t}");
            }
        }
    }

    #[test]
    fn viscosity_runs_from_solid_to_liquid() {
        let law = FlowLaw::new(&TI64_PAPER);
        assert!((law.metal_viscosity(3000.0) / law.liquid_viscosity - 1.0).abs() < 1e-3);
        assert!((law.metal_viscosity(300.0) / law.solid_viscosity - 1.0).abs() < 1e-3);
        let capped = FlowLaw { viscosity_cap: 0.1, ..law };
        assert_eq!(capped.metal_viscosity(300.0), 0.1);
    }

    #[test]
    fn darcy_vanishes_in_liquid_and_gas() {
        let law = FlowLaw::new(&TI64_PAPER);
        assert!(law.darcy(1.0, 3000.0) < 1e-20);
        assert_eq!(law.darcy(0.0, 300.0), 0.0);
        assert!((law.darcy(1.0, 300.0) - law.darcy_constant / law.darcy_epsilon).abs() < 1e-6 * law.darcy(1.0, 300.0));
    }
}
