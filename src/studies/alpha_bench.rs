//! `slmsim bench alpha`: how fast particles become the exact metal fraction
//! field. A loose cloud of the paper's powder (log-normal, median 26 um)
//! filling a layer of the Fig. 1 domain (2.1 x 0.7 mm by default) is turned
//! into alpha on a uniform grid; throughput in particles per second and in
//! (cell, particle) pairs per second, and the metal volume error, which
//! must stay at rounding level (the construction is exact).

use crate::geometry::alpha::add_spheres;
use crate::geometry::powder::{loose_cloud, sample_to_volume, CloudBox};
use crate::mesh::Grid;
use crate::scene::deposit::LogNormalParams;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone, Copy)]
pub struct AlphaBenchSetup {
    /// Box x-y edges, m.
    pub size_xy: [f64; 2],
    /// Powder layer thickness, m.
    pub layer_thickness: f64,
    /// Cell edge, m.
    pub cell_size: f64,
    /// Particle volume over the layer box.
    pub fill_fraction: f64,
    pub repeats: usize,
}

/// What `slmsim bench alpha --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct AlphaBench {
    pub particles: usize,
    pub cells: usize,
    pub cell_size_m: f64,
    pub threads: usize,
    /// Best wall time of the repeats, s.
    pub wall_time_s: f64,
    pub particles_per_s: f64,
    pub cell_sphere_pairs: u64,
    pub cell_sphere_pairs_per_s: f64,
    /// Particles times grid cells per second (the brute-force work rate).
    pub particle_cells_per_s: f64,
    /// |sum(alpha) V_cell - sum(4/3 pi r^3)| / sum(4/3 pi r^3).
    pub volume_error_rel: f64,
}

/// Run the benchmark.
pub fn run_alpha_bench(s: &AlphaBenchSetup) -> AlphaBench {
    let params = LogNormalParams { mu: (26.0e-6f64).ln(), sigma: 0.3, min_diameter: 10.0e-6, max_diameter: 50.0e-6 };
    let [lx, ly] = s.size_xy;
    let target = s.fill_fraction * lx * ly * s.layer_thickness;
    let diameters = sample_to_volume(&params, target, 20181);
    let cloud = CloudBox { lx, ly, z_bottom: 0.5e-6, solid_fraction: 0.3, gap: 1e-9 };
    let spheres = loose_cloud(&diameters, &cloud, 20181).unwrap_or_default();
    let z_top = spheres.centres.iter().zip(&spheres.radii).map(|(c, r)| c[2] + r).fold(0.0, f64::max);
    let grid = Grid::covering([lx, ly, z_top + 2.0 * s.cell_size], s.cell_size);
    // Keep every sphere inside the covered x-y box (covering rounds the cell count).
    let ext = grid.extent();
    let centres: Vec<[f64; 3]> =
        spheres.centres.iter().map(|c| [c[0] * ext[0] / lx, c[1] * ext[1] / ly, c[2]]).collect();
    let mut best = f64::INFINITY;
    let mut report = None;
    for _ in 0..s.repeats.max(1) {
        let mut alpha = vec![0.0; grid.cells()];
        let t0 = Instant::now();
        let r = add_spheres(&grid, &centres, &spheres.radii, &mut alpha);
        best = best.min(t0.elapsed().as_secs_f64());
        let metal: f64 = alpha.iter().sum::<f64>() * grid.cell_volume();
        report = Some((r, metal));
    }
    let (r, metal) = report.unwrap_or_default();
    let exact: f64 = spheres.radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
    let n = spheres.radii.len();
    AlphaBench {
        particles: n,
        cells: grid.cells(),
        cell_size_m: s.cell_size,
        threads: rayon::current_num_threads(),
        wall_time_s: best,
        particles_per_s: n as f64 / best,
        cell_sphere_pairs: r.cell_sphere_pairs,
        cell_sphere_pairs_per_s: r.cell_sphere_pairs as f64 / best,
        particle_cells_per_s: n as f64 * grid.cells() as f64 / best,
        volume_error_rel: ((metal + r.capped_volume_m3) - exact).abs() / exact,
    }
}
