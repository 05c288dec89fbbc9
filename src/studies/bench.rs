//! `slmsim bench conduction`: native cell-updates per second of the
//! conduction step on a ~1 M-cell grid, and OpenFOAM's laplacianFoam on the
//! same mesh and step count in the same invocation, as a ratio.

use crate::engines::openfoam::laplacian_bench::{laplacian_foam_available, run_laplacian_foam_bench};
use crate::geometry::substrate_alpha;
use crate::material::thermal::ThermalLaw;
use crate::material::{Material, TI64_LITERATURE, TI64_PAPER};
use crate::mesh::Grid;
use crate::native::laser::Beam;
use crate::native::stability::thermal_limit;
use crate::native::thermal::{Boundary, SurfaceLosses, ThermalSetup, ThermalSolver};
use crate::scene::scan::BeamState;
use crate::scene::schema::Deposition;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// One native measurement.
#[derive(Debug, Clone, Serialize)]
pub struct NativeCase {
    /// `ti64-paper` (constant k) or `ti64-literature` (k(T), C(T)).
    pub material: String,
    pub wall_time_s: f64,
    pub cell_updates_per_s: f64,
}

/// What `slmsim bench conduction --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct ConductionBench {
    pub cells: usize,
    pub steps: usize,
    pub dt_s: f64,
    pub threads: usize,
    /// Native wall time of the step loop, ti64-paper scene, s.
    pub wall_time_s: f64,
    pub cell_updates_per_s: f64,
    /// Every native case measured.
    pub native_cases: Vec<NativeCase>,
    pub laplacianfoam_wall_time_s: Option<f64>,
    pub laplacianfoam_cell_updates_per_s: Option<f64>,
    /// native / laplacianFoam cell-updates per second.
    pub speed_ratio: Option<f64>,
    /// Why laplacianFoam did not run, when it did not.
    pub laplacianfoam_skipped: Option<String>,
}

fn native_run(material: &Material, n: usize, steps: usize) -> (f64, f64) {
    let h = 2.0e-6;
    let grid = Grid { nx: n, ny: n, nz: n, cell_size: h };
    let thickness = 0.7 * n as f64 * h;
    let alpha = substrate_alpha(&grid, thickness);
    let law = ThermalLaw::new(material, true);
    let dt = 0.9
        * thermal_limit(
            &Grid { nx: 3, ny: 3, nz: n, cell_size: h },
            &substrate_alpha(&Grid { nx: 3, ny: 3, nz: n, cell_size: h }, thickness),
            &law,
            300.0,
            law.property_cap,
            [false; 6],
        );
    let setup = ThermalSetup {
        grid,
        temperature: vec![393.15; grid.cells()],
        alpha,
        law,
        beam: Beam {
            radius: 42e-6,
            absorptivity: 0.5,
            wavelength: 1.07e-6,
            focus_height: thickness,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: material.emissivity,
            convection_coefficient: material.convection_coefficient,
            ambient_temperature: 393.15,
            evaporation: None,
        },
        boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
    };
    let mut solver = match ThermalSolver::new(setup) {
        Ok(s) => s,
        Err(_) => return (f64::NAN, dt),
    };
    let beam = |t: f64| BeamState {
        position: [0.3 * n as f64 * h + 1.25 * t, 0.5 * n as f64 * h],
        power: 300.0,
        direction: [1.0, 0.0],
        speed: 1.25,
    };
    // Warm-up (page faults, thread pool).
    for _ in 0..3 {
        let _ = solver.step(dt, &beam(solver.time()));
    }
    let start = Instant::now();
    for _ in 0..steps {
        if solver.step(dt, &beam(solver.time())).is_err() {
            return (f64::NAN, dt);
        }
    }
    (start.elapsed().as_secs_f64(), dt)
}

/// Run the benchmark on an `n^3` grid for `steps` steps; laplacianFoam runs
/// in `work_dir` unless `skip_openfoam`.
pub fn conduction(n: usize, steps: usize, work_dir: &Path, skip_openfoam: bool) -> ConductionBench {
    let cells = n * n * n;
    let mut native_cases = Vec::new();
    let mut dt_s = 0.0;
    for m in [TI64_PAPER, TI64_LITERATURE] {
        let (wall, dt) = native_run(&m, n, steps);
        if m.preset == TI64_PAPER.preset {
            dt_s = dt;
        }
        tracing::info!(material = m.preset, wall_time_s = wall, "native conduction bench");
        native_cases.push(NativeCase {
            material: m.preset.to_string(),
            wall_time_s: wall,
            cell_updates_per_s: cells as f64 * steps as f64 / wall,
        });
    }
    let (wall_time_s, cell_updates_per_s) = (native_cases[0].wall_time_s, native_cases[0].cell_updates_per_s);
    let mut out = ConductionBench {
        cells,
        steps,
        dt_s,
        threads: rayon::current_num_threads(),
        wall_time_s,
        cell_updates_per_s,
        native_cases,
        laplacianfoam_wall_time_s: None,
        laplacianfoam_cell_updates_per_s: None,
        speed_ratio: None,
        laplacianfoam_skipped: None,
    };
    if skip_openfoam {
        out.laplacianfoam_skipped = Some("--no-openfoam".into());
    } else if !laplacian_foam_available() {
        out.laplacianfoam_skipped = Some("laplacianFoam is not installed (apt-get install openfoam)".into());
    } else {
        let a = TI64_PAPER.conductivity[0] / (TI64_PAPER.density * TI64_PAPER.specific_heat[0]);
        match run_laplacian_foam_bench(work_dir, n, n, n, 2.0e-6, steps, dt_s, a) {
            Ok(r) => {
                out.laplacianfoam_wall_time_s = Some(r.wall_time_s);
                out.laplacianfoam_cell_updates_per_s = Some(r.cell_updates_per_s);
                out.speed_ratio = Some(cell_updates_per_s / r.cell_updates_per_s);
            }
            Err(e) => out.laplacianfoam_skipped = Some(format!("laplacianFoam failed: {e}")),
        }
    }
    out
}
