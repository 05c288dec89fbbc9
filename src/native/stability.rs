//! Stability limits of the time step (docs/physics.md#stability-limits-of-the-time-step).

use crate::material::thermal::ThermalLaw;
use crate::mesh::Grid;
use serde::Serialize;

/// One limit on dt.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Limit {
    /// `thermal`, `laser_travel`, `capillary`, `viscous`, `advection`.
    pub name: &'static str,
    /// Largest stable dt, s.
    pub dt_s: f64,
    /// Whether the scene's physics makes it apply.
    pub applies: bool,
    /// How it was computed.
    pub formula: String,
}

/// Explicit-conduction limit over the cells of `alpha`: the largest dt with
/// `dt * sum_faces k_f / (H'(T) h^2) <= 1` for every cell (the update stays a
/// convex combination), with H' at its smallest (no latent part) and k at its
/// largest over [t_min, t_max]. `fixed_faces` adds 2 k_c for each
/// fixed-temperature face a box-face cell has (x-, x+, y-, y+, z-, z+).
pub fn thermal_limit(
    grid: &Grid,
    alpha: &[f64],
    law: &ThermalLaw,
    t_min: f64,
    t_max: f64,
    fixed_faces: [bool; 6],
) -> f64 {
    // Sample the temperature range for the extreme metal properties.
    let samples = (0..=64).map(|i| t_min + (t_max - t_min) * i as f64 / 64.0);
    let (mut c_min, mut k_max) = (f64::INFINITY, 0.0_f64);
    for t in samples {
        let c = &law.specific_heat;
        c_min = c_min.min(c[0] + t * (c[1] + t * c[2]));
        k_max = k_max.max(law.cell_conductivity(1.0, t));
    }
    let cap = |a: f64| a * law.metal_density * c_min + (1.0 - a) * law.gas_capacity;
    let kof = |a: f64| a * k_max + (1.0 - a) * law.gas_conductivity;
    let hm = |a: f64, b: f64| 2.0 * a * b / (a + b);
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let h2 = grid.cell_size * grid.cell_size;
    let mut best = f64::INFINITY;
    // Cells with the same alpha and the same neighbour alphas give the same
    // bound; a flat substrate has only a handful of distinct cases.
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = grid.index(i, j, k);
                let kc = kof(alpha[c]);
                let mut sum = 0.0;
                let mut nb = |cond: bool, n: usize, fixed: bool| {
                    if cond {
                        sum += hm(kc, kof(alpha[n]));
                    } else if fixed {
                        sum += 2.0 * kc;
                    }
                };
                nb(i > 0, c.wrapping_sub(1), fixed_faces[0]);
                nb(i + 1 < nx, c + 1, fixed_faces[1]);
                nb(j > 0, c.wrapping_sub(nx), fixed_faces[2]);
                nb(j + 1 < ny, c + nx, fixed_faces[3]);
                nb(k > 0, c.wrapping_sub(nx * ny), fixed_faces[4]);
                nb(k + 1 < nz, c + nx * ny, fixed_faces[5]);
                if sum > 0.0 {
                    best = best.min(cap(alpha[c]) * h2 / sum);
                }
            }
        }
    }
    best
}

/// Brackbill's capillary limit sqrt(rho_avg h^3 / (2 pi sigma)), s.
pub fn capillary_limit(metal_density: f64, gas_density: f64, surface_tension: f64, h: f64) -> f64 {
    let rho = 0.5 * (metal_density + gas_density);
    (rho * h.powi(3) / (2.0 * std::f64::consts::PI * surface_tension.max(1e-300))).sqrt()
}

/// Explicit viscous limit rho h^2 / (6 mu), s.
pub fn viscous_limit(density: f64, viscosity: f64, h: f64) -> f64 {
    density * h * h / (6.0 * viscosity)
}
