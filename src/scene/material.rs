//! Material presets and the resolved material (preset + overrides).

use super::schema::{MaterialPreset, MaterialSpec};
use crate::native::evaporation::Vapour;
use serde::Serialize;

/// The shielding gas, constant properties.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Gas {
    /// kg/m3
    pub density: f64,
    /// J/(kg K)
    pub specific_heat: f64,
    /// W/(m K)
    pub conductivity: f64,
    /// Pa s
    pub viscosity: f64,
}

/// A metal with every number the melt model needs, resolved from a preset
/// and the scene's overrides.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Material {
    /// Which preset it started from.
    pub preset: &'static str,
    /// Metal density rho_1, kg/m3 (Eq. 7; constant, Boussinesq elsewhere).
    pub density: f64,
    /// C1(T) = c[0] + c[1] T + c[2] T^2, J/(kg K) (Eq. 13).
    pub specific_heat: [f64; 3],
    /// k1(T) = k[0] + k[1] T + k[2] T^2, W/(m K) (Eq. 14).
    pub conductivity: [f64; 3],
    /// mu_l, Pa s.
    pub liquid_viscosity: f64,
    /// mu_s, Pa s (Eq. 17).
    pub solid_viscosity: f64,
    /// sigma_l, N/m (Eq. 15).
    pub surface_tension: f64,
    /// dsigma/dT above T_l, N/(m K).
    pub surface_tension_gradient: f64,
    /// T_s, K.
    pub solidus: f64,
    /// T_l, K.
    pub liquidus: f64,
    /// L, J/kg.
    pub latent_heat: f64,
    /// eps, 1.
    pub emissivity: f64,
    /// h_c, W/(m2 K).
    pub convection_coefficient: f64,
    /// T_ref of radiation and convection, K.
    pub ambient_temperature: f64,
    /// Darcy constant Dc, kg/(m3 s).
    pub darcy_constant: f64,
    /// T_b at `ambient_pressure`, K (evaporation and recoil).
    pub boiling_temperature: f64,
    /// Heat of vaporisation L_v, J/kg.
    pub vaporization_heat: f64,
    /// Molar mass of the vapour M, kg/mol.
    pub molar_mass: f64,
    /// Ambient pressure p_a, Pa.
    pub ambient_pressure: f64,
    /// The gas phase.
    pub gas: Gas,
}

/// Air/argon-like gas of the paper (PHYSICS.md section 4; k not given there).
const PAPER_GAS: Gas = Gas { density: 1.0, specific_heat: 1164.0, conductivity: 0.026, viscosity: 1.5e-5 };

/// Ti-6Al-4V as printed in the paper's Appendix A (Wang et al. 2018), with
/// PHYSICS.md's unit fixes. T_s = 1200 C and T_l = 1659 C as printed. The
/// paper has no vapour data (it runs without evaporation); the vapour
/// numbers are the literature preset's.
pub const TI64_PAPER: Material = Material {
    preset: "ti64-paper",
    density: 4510.0,
    specific_heat: [411.0, 0.0, 0.0],
    conductivity: [8.0, 0.0, 0.0],
    liquid_viscosity: 5.2e-3,
    solid_viscosity: 1.0e3,
    surface_tension: 1.5,
    surface_tension_gradient: -2.6e-4,
    solidus: 1473.15,
    liquidus: 1932.15,
    latent_heat: 2.88e5,
    emissivity: 1.0,
    convection_coefficient: 19.0,
    ambient_temperature: 393.15,
    darcy_constant: 1.0e9,
    boiling_temperature: 3315.0,
    vaporization_heat: 9.83e6,
    molar_mass: 0.0446,
    ambient_pressure: 101_325.0,
    gas: PAPER_GAS,
};

/// Ti-6Al-4V from the literature: K. C. Mills, "Recommended Values of
/// Thermophysical Properties for Selected Commercial Alloys" (2002), fitted as
/// quadratics over 300-1900 K (C: 544 J/(kg K) at 300 K rising to ~750 at the
/// liquidus; k: 6.3 W/(m K) at 300 K rising to ~28 at the liquidus), T_s 1878 K,
/// T_l 1928 K, L 2.86e5 J/kg, sigma_l 1.52 N/m, dsigma/dT -2.8e-4 N/(m K),
/// emissivity 0.4, liquid viscosity 4e-3 Pa s; vapour (Mills 2002): T_b 3315 K
/// at 1 atm, L_v 9.83e6 J/kg, M 0.0446 kg/mol (the alloy's mean).
pub const TI64_LITERATURE: Material = Material {
    preset: "ti64-literature",
    density: 4420.0,
    specific_heat: [483.0, 0.215, -4.0e-5],
    conductivity: [1.57, 1.6e-2, -1.0e-6],
    liquid_viscosity: 4.0e-3,
    solid_viscosity: 1.0e3,
    surface_tension: 1.52,
    surface_tension_gradient: -2.8e-4,
    solidus: 1878.0,
    liquidus: 1928.0,
    latent_heat: 2.86e5,
    emissivity: 0.4,
    convection_coefficient: 19.0,
    ambient_temperature: 393.15,
    darcy_constant: 1.0e9,
    boiling_temperature: 3315.0,
    vaporization_heat: 9.83e6,
    molar_mass: 0.0446,
    ambient_pressure: 101_325.0,
    gas: PAPER_GAS,
};

impl Material {
    /// The preset with the scene's overrides applied.
    pub fn resolve(spec: &MaterialSpec) -> Material {
        let mut m = match spec.preset {
            MaterialPreset::Ti64Paper => TI64_PAPER,
            MaterialPreset::Ti64Literature => TI64_LITERATURE,
        };
        macro_rules! over {
            ($($f:ident),*) => { $( if let Some(v) = spec.$f { m.$f = v; } )* };
        }
        over!(
            density,
            specific_heat,
            conductivity,
            liquid_viscosity,
            solid_viscosity,
            surface_tension,
            surface_tension_gradient,
            solidus,
            liquidus,
            latent_heat,
            emissivity,
            convection_coefficient,
            ambient_temperature,
            darcy_constant,
            boiling_temperature,
            vaporization_heat,
            molar_mass,
            ambient_pressure
        );
        let g = &spec.gas;
        if let Some(v) = g.density {
            m.gas.density = v;
        }
        if let Some(v) = g.specific_heat {
            m.gas.specific_heat = v;
        }
        if let Some(v) = g.conductivity {
            m.gas.conductivity = v;
        }
        if let Some(v) = g.viscosity {
            m.gas.viscosity = v;
        }
        m
    }

    /// The vapour properties evaporation and recoil use.
    pub fn vapour(&self) -> Vapour {
        Vapour {
            boiling_temperature: self.boiling_temperature,
            vaporization_heat: self.vaporization_heat,
            molar_mass: self.molar_mass,
            ambient_pressure: self.ambient_pressure,
        }
    }

    /// C1(T), J/(kg K) (Eq. 13).
    #[inline]
    pub fn metal_specific_heat(&self, t: f64) -> f64 {
        let c = &self.specific_heat;
        c[0] + t * (c[1] + t * c[2])
    }

    /// k1(T), W/(m K) (Eq. 14).
    #[inline]
    pub fn metal_conductivity(&self, t: f64) -> f64 {
        let k = &self.conductivity;
        k[0] + t * (k[1] + t * k[2])
    }

    /// Largest metal diffusivity k/(rho C) over [t_lo, t_hi], m2/s (sampled).
    pub fn max_metal_diffusivity(&self, t_lo: f64, t_hi: f64) -> f64 {
        (0..=64)
            .map(|i| t_lo + (t_hi - t_lo) * i as f64 / 64.0)
            .map(|t| self.metal_conductivity(t) / (self.density * self.metal_specific_heat(t)))
            .fold(0.0, f64::max)
    }
}
