//! Material presets, each value with its source.

use super::{Gas, Material};

/// Titanium at 1.07 um, `[n, k]`: Ordal et al. (1988), Appl. Opt. 27:1203,
/// as tabulated in the refractiveindex.info database (`main/Ti/nk/Ordal.yml`):
/// n = 3.4440, k = 3.2990 at 1.05 um and n = 3.5179, k = 3.3610 at 1.11 um,
/// interpolated linearly to 1.07 um and rounded (clean titanium at room
/// temperature; Ti-6Al-4V is taken as titanium, the alloying elements are
/// 10 % of it). Normal-incidence absorptance 0.448.
pub const TITANIUM_1070NM: [f64; 2] = [3.47, 3.32];
/// Air/argon-like gas of the paper (docs/physics.md#material-presets; k not given there).
pub const PAPER_GAS: Gas = Gas { density: 1.0, specific_heat: 1164.0, conductivity: 0.026, viscosity: 1.5e-5 };

/// Ti-6Al-4V as printed in the paper's Appendix A (Wang et al. 2018), with
/// the unit fixes of docs/physics.md#appendix-a-numbers-and-unit-fixes. T_s = 1200 C and T_l = 1659 C as printed. The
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
    refractive_index: TITANIUM_1070NM,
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
    refractive_index: TITANIUM_1070NM,
    gas: PAPER_GAS,
};
