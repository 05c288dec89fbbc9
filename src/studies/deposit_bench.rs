//! `slmsim bench deposit SCENE`: the native DEM's cost on a triangle floor
//! against the flat plate, in one invocation. Later layers settle on the
//! last layer's STL; this bench settles the scene's layer-1 powder twice,
//! once on the substrate plate and once on a bumpy STL floor of the same
//! mean height (a periodic height field triangulated at the melt grid's cell
//! size, two triangles a cell, as fine as the surface stage writes), and
//! reports particle-steps per second for each and their ratio.
//!
//! Both runs share the powder (the plan's seed and gap volume); the STL
//! cloud sits higher by the bump amplitude. Timings are wall clock on a
//! shared machine: compare the ratio, not the absolute figures.

use crate::mesh::triangle::triangulate_height_field;
use crate::pipeline::deposit::{plan_deposit_on, FloorGeometry};
use crate::pipeline::deposit_run::{run_native, summarize, NativeDepositError};
use crate::pipeline::plan::Plan;
use crate::pipeline::PipelineError;
use crate::scene::Scene;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// What the bench varies.
#[derive(Debug, Clone, Copy)]
pub struct DepositBenchSetup {
    /// Bump amplitude of the STL floor, m (>= 0; 0 gives a flat mesh).
    pub bump_m: f64,
    /// Runs of each floor, alternating plate and STL (the fastest is kept).
    pub repeats: usize,
}

impl Default for DepositBenchSetup {
    fn default() -> Self {
        DepositBenchSetup { bump_m: 4.0e-6, repeats: 1 }
    }
}

/// One floor's settle.
#[derive(Debug, Clone, Serialize)]
pub struct FloorRun {
    pub floor: String,
    /// Floor triangles (0 for the plate), before periodic images.
    pub triangles: usize,
    pub particles: usize,
    pub steps: u64,
    pub simulated_time_s: f64,
    /// Fastest of the repeats.
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    pub packing_fraction: f64,
    pub mean_top_height_m: f64,
    pub max_floor_overlap_rel: f64,
    pub below_floor: usize,
}

/// Both floors and the ratio.
#[derive(Debug, Clone, Serialize)]
pub struct DepositBench {
    pub scene: PathBuf,
    pub threads: usize,
    pub bump_m: f64,
    pub stl_cell_m: f64,
    pub plate: FloorRun,
    pub stl: FloorRun,
    /// Wall time per particle-step on the STL over the plate's (1 = the
    /// plate's cost).
    pub stl_over_plate_cost: f64,
}

/// Why the bench could not finish.
#[derive(Debug, thiserror::Error)]
pub enum DepositBenchError {
    #[error(transparent)]
    Pipeline(#[from] Box<PipelineError>),
    #[error(transparent)]
    Native(#[from] NativeDepositError),
    #[error("--bump must be finite and >= 0 m, got {0}")]
    Bump(f64),
    #[error("--repeats must be at least 1")]
    Repeats,
}

impl From<crate::scene::SceneError> for DepositBenchError {
    fn from(e: crate::scene::SceneError) -> Self {
        DepositBenchError::Pipeline(Box::new(PipelineError::Scene(e)))
    }
}

/// The bumpy floor: mean height `z0`, amplitude `a`, two bumps along x and
/// one along y (periodic in the box), at `n` x `m` cells.
fn bumpy_floor(lx: f64, ly: f64, n: usize, m: usize, z0: f64, a: f64) -> Vec<crate::mesh::triangle::Tri> {
    use std::f64::consts::TAU;
    triangulate_height_field(lx, ly, n, m, |x, y| z0 + a * (2.0 * TAU * x / lx).sin() * (TAU * y / ly).cos())
}

/// Settle layer 1 of `scene` on the plate and on the bumpy STL floor.
pub fn deposit_bench(scene: &Scene, setup: DepositBenchSetup) -> Result<DepositBench, DepositBenchError> {
    if !(setup.bump_m.is_finite() && setup.bump_m >= 0.0) {
        return Err(DepositBenchError::Bump(setup.bump_m));
    }
    if setup.repeats == 0 {
        return Err(DepositBenchError::Repeats);
    }
    let plan = Plan::new(scene)?;
    let grid = &plan.grid;
    let ext = grid.extent();
    let z0 = scene.spec.domain.substrate_thickness;
    let gap = ext[0] * ext[1] * scene.spec.powder.as_ref().map_or(0.0, |p| p.layer_thickness);
    let (n, m) = (grid.nx, grid.ny);
    let tris = bumpy_floor(ext[0], ext[1], n, m, z0, setup.bump_m);
    let floors = [
        (FloorGeometry::Plate { z: z0 }, 0),
        (FloorGeometry::Mesh { path: PathBuf::from("(bumpy height field)"), scale: 1.0, triangles: tris }, 2 * n * m),
    ];
    let plans = floors
        .into_iter()
        .map(|(f, count)| Ok((plan_deposit_on(scene, grid, 1, f, gap)?, count)))
        .collect::<Result<Vec<_>, DepositBenchError>>()?;
    let cancel = AtomicBool::new(false);
    let mut best: [Option<FloorRun>; 2] = [None, None];
    for _ in 0..setup.repeats {
        for (k, (p, count)) in plans.iter().enumerate() {
            let run = run_native(scene, p, &cancel, |_| {})?;
            let (s, _, _) = summarize(scene, p, &run);
            let r = FloorRun {
                floor: if k == 0 { "plate".into() } else { "stl".into() },
                triangles: *count,
                particles: s.particles,
                steps: s.steps,
                simulated_time_s: s.simulated_time_s,
                wall_time_s: s.wall_time_s,
                particle_steps_per_s: s.particle_steps_per_s,
                packing_fraction: s.packing_fraction,
                mean_top_height_m: s.mean_top_height_m,
                max_floor_overlap_rel: s.max_floor_overlap_rel,
                below_floor: s.below_floor,
            };
            tracing::info!(floor = %r.floor, wall_s = r.wall_time_s, rate = r.particle_steps_per_s, "settled");
            if best[k].as_ref().is_none_or(|b| r.wall_time_s < b.wall_time_s) {
                best[k] = Some(r);
            }
        }
    }
    let [Some(plate), Some(stl)] = best else {
        unreachable!("repeats >= 1 fills both floors");
    };
    Ok(DepositBench {
        scene: scene.path.clone(),
        threads: rayon::current_num_threads(),
        bump_m: setup.bump_m,
        stl_cell_m: grid.cell_size,
        stl_over_plate_cost: plate.particle_steps_per_s / stl.particle_steps_per_s,
        plate,
        stl,
    })
}
