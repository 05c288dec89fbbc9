//! Consolidation of molten powder for conduction-only scenes (the physics
//! model `consolidation`).
//!
//! Without a flow solve the metal fraction never moves, so a melted powder
//! layer would keep its particle shapes and gaps. Thermal-only powder-bed
//! models instead let powder that reached the liquidus shrink to full
//! density (Hodge, Ferencz & Solberg 2014, "Implementation of a
//! thermomechanical model for the simulation of selective laser melting",
//! Comput. Mech. 54:33-51, powder-to-solid consolidation; Wang et al. 2018
//! replace this by the VOF flow of Eq. 8-10). Here the shrinkage is
//! vertical and column by column, the simplest rule that conserves metal
//! exactly: in each column every contiguous run of cells whose peak
//! temperature reached the liquidus is compacted downward, the metal keeping
//! its order (the cumulative metal coordinate is mapped onto full cells from
//! the bottom of the run up). Each receiving cell takes the metal-weighted
//! mean metal enthalpy of what it receives, so the metal's heat moves with
//! it. Lateral spreading, balling and capillary smoothing need the flow
//! model (`flow`); this rule has none of them.

use crate::material::thermal::ThermalLaw;
use crate::mesh::Grid;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What one consolidation did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationReport {
    /// Columns holding at least one molten run.
    pub columns_melted: usize,
    /// Metal volume before and after, m3 (equal to round-off).
    pub metal_before_m3: f64,
    pub metal_after_m3: f64,
    /// Metal volume that changed cells (half the summed |change of alpha| times the cell volume), m3.
    pub metal_moved_m3: f64,
    /// Enthalpy after minus before, J (the gas part and the T inversion).
    pub enthalpy_change_j: f64,
}

/// One column's compaction; `alpha`, `temperature` and `peak` run bottom to top.
fn compact_column(alpha: &mut [f64], temperature: &mut [f64], peak: &[f64], law: &ThermalLaw, liquidus: f64) -> bool {
    let n = alpha.len();
    let mut k = 0;
    let mut any = false;
    while k < n {
        if peak[k] < liquidus {
            k += 1;
            continue;
        }
        let k0 = k;
        while k < n && peak[k] >= liquidus {
            k += 1;
        }
        let k1 = k; // run is k0..k1
        let metal: f64 = alpha[k0..k1].iter().sum();
        if metal <= 0.0 {
            continue;
        }
        // Already dense at the bottom and empty above: nothing to move.
        let full = metal.floor() as usize;
        let dense = alpha[k0..k0 + full.min(k1 - k0)].iter().all(|&a| a == 1.0)
            && alpha[(k0 + full).min(k1)..k1].iter().skip(1).all(|&a| a == 0.0);
        if dense {
            continue;
        }
        any = true;
        // Source metal in order: (amount, metal enthalpy per metal volume).
        let sources: Vec<(f64, f64)> =
            (k0..k1).filter(|&c| alpha[c] > 0.0).map(|c| (alpha[c], law.enthalpy(1.0, temperature[c]))).collect();
        let mut src = sources.iter().copied();
        let mut current = src.next();
        let mut left = metal;
        for c in k0..k1 {
            let take_total = left.min(1.0);
            if take_total <= 0.0 {
                alpha[c] = 0.0;
                continue;
            }
            let (mut need, mut heat, t_ref) = (take_total, 0.0, temperature[c]);
            while need > 1e-15 {
                let Some((amount, h)) = current else { break };
                let take = amount.min(need);
                heat += take * h;
                need -= take;
                current = if amount - take > 1e-15 { Some((amount - take, h)) } else { src.next() };
            }
            let got = take_total - need;
            left -= take_total;
            alpha[c] = got;
            if got > 0.0 {
                let target = heat / got;
                let base = law.enthalpy(1.0, t_ref);
                if let Some(t) = law.solve(1.0, t_ref, target - base, 0.0) {
                    temperature[c] = t;
                }
            }
        }
    }
    any
}

/// Compact every molten run of every column in place (see the module
/// docs). `peak_temperature` is the highest T each cell reached, K.
pub fn consolidate(
    grid: &Grid,
    alpha: &mut [f64],
    temperature: &mut [f64],
    peak_temperature: &[f64],
    law: &ThermalLaw,
    liquidus: f64,
) -> ConsolidationReport {
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let v = grid.cell_volume();
    let plane = nx * ny;
    let enthalpy =
        |a: &[f64], t: &[f64]| -> f64 { crate::native::reduce::sum_zip(a, t, |a, t| law.enthalpy(a, t)) * v };
    let before_h = enthalpy(alpha, temperature);
    let metal_before: f64 = alpha.iter().sum::<f64>() * v;
    // Gather columns, compact them in parallel, scatter back (deterministic:
    // every column is independent).
    let columns: Vec<(Vec<f64>, Vec<f64>, bool, f64)> = (0..plane)
        .into_par_iter()
        .map(|c| {
            let mut a: Vec<f64> = (0..nz).map(|k| alpha[c + plane * k]).collect();
            let mut t: Vec<f64> = (0..nz).map(|k| temperature[c + plane * k]).collect();
            let p: Vec<f64> = (0..nz).map(|k| peak_temperature[c + plane * k]).collect();
            let before = a.clone();
            let moved = compact_column(&mut a, &mut t, &p, law, liquidus);
            let change: f64 = a.iter().zip(&before).map(|(x, y)| (x - y).abs()).sum();
            (a, t, moved, 0.5 * change)
        })
        .collect();
    let mut report = ConsolidationReport::default();
    for (c, (a, t, moved, gas)) in columns.into_iter().enumerate() {
        for k in 0..nz {
            alpha[c + plane * k] = a[k];
            temperature[c + plane * k] = t[k];
        }
        report.columns_melted += usize::from(moved);
        report.metal_moved_m3 += gas * v;
    }
    report.metal_before_m3 = metal_before;
    report.metal_after_m3 = alpha.iter().sum::<f64>() * v;
    report.enthalpy_change_j = enthalpy(alpha, temperature) - before_h;
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;
    use crate::scene::schema::MaterialSpec;

    fn law() -> ThermalLaw {
        ThermalLaw::new(&Material::resolve(&MaterialSpec::default()), true)
    }

    #[test]
    fn a_molten_powder_column_compacts_onto_the_solid_with_its_metal() {
        let law = law();
        let liq = 1928.0;
        // Substrate (1, 1), powder with gaps (0.5, 0.2, 0.6, 0.1), gas; all molten but the bottom.
        let mut a = vec![1.0, 1.0, 0.5, 0.2, 0.6, 0.1, 0.0, 0.0];
        let mut t = vec![1500.0, 2000.0, 2100.0, 2200.0, 2300.0, 2400.0, 2500.0, 2500.0];
        let p = vec![1500.0, 2000.0, 2100.0, 2200.0, 2300.0, 2400.0, 2500.0, 2500.0];
        let m0: f64 = a.iter().sum();
        assert!(compact_column(&mut a, &mut t, &p, &law, liq));
        let m1: f64 = a.iter().sum();
        assert!((m0 - m1).abs() < 1e-14, "metal {m0} -> {m1}");
        assert_eq!(&a[..3], &[1.0, 1.0, 1.0]);
        assert!((a[3] - 0.4).abs() < 1e-14, "{a:?}");
        assert!(a[4..].iter().all(|&x| x == 0.0), "{a:?}");
        // The unmelted bottom cell keeps its temperature; cell 1 keeps its own metal.
        assert_eq!(t[0], 1500.0);
        assert!((t[1] - 2000.0).abs() < 1e-6, "{}", t[1]);
        // Cell 2 receives 0.5 of its own metal at 2100 K, 0.2 at 2200 K, 0.3 at 2300 K.
        let h = |t: f64| law.enthalpy(1.0, t);
        let want = (0.5 * h(2100.0) + 0.2 * h(2200.0) + 0.3 * h(2300.0)) / 1.0;
        assert!((h(t[2]) - want).abs() < 1e-6 * want, "{} vs {want}", h(t[2]));
    }

    #[test]
    fn cold_columns_and_dense_runs_are_left_alone() {
        let law = law();
        let mut a = vec![1.0, 0.4, 0.0];
        let mut t = vec![400.0; 3];
        let p = vec![400.0; 3];
        assert!(!compact_column(&mut a, &mut t, &p, &law, 1928.0));
        assert_eq!(a, vec![1.0, 0.4, 0.0]);
        let mut a = vec![1.0, 1.0, 0.3, 0.0];
        let mut t = vec![2500.0; 4];
        let p = vec![2500.0; 4];
        assert!(!compact_column(&mut a, &mut t, &p, &law, 1928.0));
        assert_eq!(a, vec![1.0, 1.0, 0.3, 0.0]);
    }

    #[test]
    fn consolidation_conserves_metal_to_round_off_on_a_grid() {
        let law = law();
        let grid = Grid { nx: 6, ny: 5, nz: 12, cell_size: 2e-6 };
        let n = grid.cells();
        let mut a: Vec<f64> = (0..n).map(|c| ((c * 7919 % 101) as f64 / 100.0).min(1.0)).collect();
        let mut t: Vec<f64> = (0..n).map(|c| 1000.0 + (c % 13) as f64 * 150.0).collect();
        let p: Vec<f64> = (0..n).map(|c| if (c / grid.plane()) > 4 { 2500.0 } else { t[c] }).collect();
        let r = consolidate(&grid, &mut a, &mut t, &p, &law, 1928.0);
        assert!(r.columns_melted > 0);
        assert!((r.metal_after_m3 - r.metal_before_m3).abs() < 1e-13 * r.metal_before_m3, "{r:?}");
        assert!(r.metal_moved_m3 > 0.0);
        assert!(a.iter().all(|&x| (0.0..=1.0).contains(&x)));
    }
}
