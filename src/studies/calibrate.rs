//! `slmsim check --calibrate`: measure this machine's cost per unit of work
//! ([`Throughput`]) by running small built-in scenes through the real
//! stages (`pipeline::run_scene`, into a temporary run directory), some
//! ten seconds in all. The
//! reference engines are measured only when a scene needs them and they
//! are installed (each takes some tens of seconds: case set-up and start-up
//! dominate small runs).
//!
//! What each figure is and how `check` uses it: docs/design.md#wall-time-estimate.

use super::scene_edit::{with_values, SetValue};
use crate::pipeline::estimate::{
    EngineCost, EngineNeeds, ImplicitCost, MachineKey, Throughput, LIGGGHTS, OPENFOAM, THROUGHPUT_VERSION,
};
use crate::pipeline::plan::Plan;
use crate::pipeline::rundir::{Manifest, StageRecord};
use crate::pipeline::{self, RunOptions, Stage};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("calibration scene {name}: {source}")]
    Scene { name: &'static str, source: Box<crate::scene::SceneError> },
    #[error("calibration run {name}: {source}")]
    Run { name: &'static str, source: Box<pipeline::PipelineError> },
    #[error("calibration run {name}: {message}")]
    Missing { name: &'static str, message: String },
    #[error("calibration directory {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Explicit conduction with every surface term: a 64 x 40 x 24 box of
/// 4 um cells, 200 W along +x, the outputs a user's run writes.
const CONDUCTION: &str = r#"
title = "calibration: explicit conduction"
[domain]
size = [256.0e-6, 160.0e-6, 96.0e-6]
substrate_thickness = 64.0e-6
[mesh]
cell_size = 4.0e-6
[time]
end = 3.0e-5
[material]
preset = "ti64-literature"
[laser]
power = 200.0
radius = 40.0e-6
absorptivity = 0.5
[scan]
start = [64.0e-6, 80.0e-6]
track_length = 128.0e-6
speed = 1.0
[physics]
models = ["conduction", "latent_heat", "radiation", "convection", "evaporation"]
[boundary]
bottom = { fixed_temperature = 393.15 }
[output]
history_interval = 2.0e-6
"#;

/// The paper's single-track physics (300 W, 1.25 m/s, flow with every
/// force, evaporation) on a 32 x 20 x 14 box of 8 um cells for 60 us: the
/// pool forms and its flow develops, so the cost per cell-step includes
/// the pressure iterations, region updates and outputs of a real run.
const FLOW: &str = r#"
title = "calibration: flow"
[domain]
size = [256.0e-6, 160.0e-6, 112.0e-6]
substrate_thickness = 80.0e-6
[mesh]
cell_size = 8.0e-6
[time]
end = 6.0e-5
[material]
preset = "ti64-paper"
[laser]
power = 300.0
radius = 42.0e-6
absorptivity = 0.5
[scan]
start = [64.0e-6, 80.0e-6]
track_length = 160.0e-6
speed = 1.25
[physics]
models = ["conduction", "latent_heat", "radiation", "convection", "flow", "surface_tension", "marangoni", "darcy", "buoyancy", "evaporation"]
[boundary]
bottom = { fixed_temperature = 393.15 }
[output]
history_interval = 4.0e-6
"#;

/// A powder layer on a plate with the softened contact of the shipped
/// layer scenes and the default settling rule (about 120 particles).
const DEPOSIT: &str = r#"
title = "calibration: deposit"
[domain]
size = [200.0e-6, 200.0e-6, 120.0e-6]
substrate_thickness = 40.0e-6
[mesh]
cell_size = 5.0e-6
[material]
preset = "ti64-paper"
[laser]
power = 0.0
radius = 40.0e-6
absorptivity = 0.5
[scan]
start = [50.0e-6, 100.0e-6]
track_length = 100.0e-6
speed = 1.0
[powder]
layer_thickness = 30.0e-6
size_distribution = { median_diameter = 20.0e-6, sigma_ln = 0.25, min_diameter = 10.0e-6, max_diameter = 35.0e-6 }
seed = 1
fill_fraction = 0.5
[deposit]
young_modulus = 1.0e7
drop_speed = 0.05
[physics]
models = ["conduction"]
"#;

/// The OpenFOAM melt case: the reduced compare-melt box.
const OPENFOAM_MELT: &str = r#"
title = "calibration: OpenFOAM melt"
[domain]
size = [224.0e-6, 160.0e-6, 96.0e-6]
substrate_thickness = 64.0e-6
[mesh]
cell_size = 8.0e-6
[time]
end = 1.0e-6
[material]
preset = "ti64-literature"
[laser]
power = 150.0
radius = 42.0e-6
absorptivity = 0.5
[scan]
start = [64.0e-6, 80.0e-6]
track_length = 96.0e-6
speed = 1.25
[physics]
models = ["conduction", "latent_heat", "flow", "surface_tension", "darcy"]
[backend]
melt = "openfoam"
[output]
vtk = false
plots = false
"#;

fn scene(name: &'static str, text: &str, dir: &Path) -> Result<Scene, CalibrateError> {
    Scene::from_str_at(text, &dir.join(format!("{name}.toml")))
        .map_err(|e| CalibrateError::Scene { name, source: Box::new(e) })
}

fn edited(name: &'static str, s: &Scene, sets: &[(&str, SetValue)]) -> Result<Scene, CalibrateError> {
    with_values(s, sets).map_err(|e| CalibrateError::Scene { name, source: Box::new(e) })
}

/// Run `scene` into `dir/name` up to `until`; the manifest's stage records.
fn run(
    name: &'static str,
    scene: &Scene,
    dir: &Path,
    until: Option<Stage>,
) -> Result<(Vec<StageRecord>, pipeline::RunReport), CalibrateError> {
    let out = dir.join(name);
    let cancel = AtomicBool::new(false);
    let report = pipeline::run_scene(
        scene,
        RunOptions {
            out: out.clone(),
            resume: false,
            cancel: &cancel,
            progress: &mut |_, _| {},
            deposit_bar: None,
            until,
        },
    )
    .map_err(|e| CalibrateError::Run { name, source: Box::new(e) })?;
    let path = out.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|source| CalibrateError::Io { path: path.clone(), source })?;
    let manifest: Manifest =
        serde_json::from_str(&text).map_err(|e| CalibrateError::Missing { name, message: e.to_string() })?;
    Ok((manifest.stages, report))
}

fn record<'a>(name: &'static str, stages: &'a [StageRecord], stage: &str) -> Result<&'a StageRecord, CalibrateError> {
    stages
        .iter()
        .find(|r| r.stage == stage)
        .ok_or_else(|| CalibrateError::Missing { name, message: format!("no {stage} stage in the manifest") })
}

fn wall(name: &'static str, stages: &[StageRecord], stage: &str) -> Result<f64, CalibrateError> {
    Ok(record(name, stages, stage)?.wall_time_s)
}

/// A scratch directory removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch() -> Result<Scratch, CalibrateError> {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let path = std::env::temp_dir().join(format!("slmsim-calibrate-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&path).map_err(|source| CalibrateError::Io { path: path.clone(), source })?;
    Ok(Scratch(path))
}

/// Seconds per cell-step of the native implicit step at `stiffness` times
/// the explicit limit: the conduction scene, implicit, 6 steps.
fn implicit_at(base: &Scene, plan: &Plan, stiffness: f64, dir: &Path) -> Result<f64, CalibrateError> {
    const NAME: &str = "implicit";
    let limit = plan.limits.iter().find(|l| l.name == "thermal").map_or(plan.dt_s, |l| l.dt_s);
    let dt = stiffness * limit;
    let s = edited(
        NAME,
        base,
        &[
            ("time.scheme", "implicit".into()),
            ("time.dt", dt.into()),
            ("time.end", (6.0 * dt).into()),
            ("output.vtk", false.into()),
            ("output.plots", false.into()),
        ],
    )?;
    let p = Plan::new(&s).map_err(|e| CalibrateError::Scene { name: NAME, source: Box::new(e) })?;
    let (stages, _) = run(NAME, &s, &dir.join(format!("{stiffness}")), Some(Stage::Melt))?;
    Ok(wall(NAME, &stages, "melt")? / (p.cells as f64 * p.steps as f64))
}

/// What the flow adds per cell-step of its active region: the flow scene's
/// melt stage less its whole-domain conduction, over the region's
/// cell-steps (the region's mean share from the stage summary).
fn flow(dir: &Path, conduction: f64) -> Result<f64, CalibrateError> {
    const NAME: &str = "flow";
    let s = scene(NAME, FLOW, dir)?;
    let plan = Plan::new(&s).map_err(|e| CalibrateError::Scene { name: NAME, source: Box::new(e) })?;
    let (stages, _) = run(NAME, &s, dir, Some(Stage::Melt))?;
    let melt = record(NAME, &stages, "melt")?;
    let number = |v: &serde_json::Value, what: &str| {
        v.as_f64().ok_or_else(|| CalibrateError::Missing { name: NAME, message: format!("no {what} in the summary") })
    };
    let steps = number(&melt.summary["steps"], "steps")?;
    let share = number(&melt.summary["flow"]["region_fraction_mean"], "flow.region_fraction_mean")?;
    let cells = plan.cells as f64;
    let flow = (melt.wall_time_s - conduction * cells * steps).max(0.0);
    Ok(flow / (share.max(1e-3) * cells * steps))
}

/// The native figures: conduction (melt, alpha and surface stages),
/// implicit steps at two stiffnesses, the flow step, the DEM.
fn native(dir: &Path) -> Result<Throughput, CalibrateError> {
    let started = Instant::now();
    let cond = scene("conduction", CONDUCTION, dir)?;
    let plan = Plan::new(&cond).map_err(|e| CalibrateError::Scene { name: "conduction", source: Box::new(e) })?;
    let (stages, _) = run("conduction", &cond, dir, None)?;
    let cells = plan.cells as f64;
    let conduction = wall("conduction", &stages, "melt")? / (cells * plan.steps as f64);
    let surface = wall("conduction", &stages, "surface")? / cells;
    // Two stiffnesses of implicit melt steps (the laser-travel limit is some
    // tens to a hundred explicit limits; dwell steps, some hundreds, take the
    // fitted power beyond).
    let (r1, r2) = (10.0, 100.0);
    let (c1, c2) = (implicit_at(&cond, &plan, r1, dir)?, implicit_at(&cond, &plan, r2, dir)?);
    let exponent = ((c2 / c1).ln() / (r2 / r1).ln()).clamp(0.0, 1.0);
    let flow_extra = flow(dir, conduction)?;
    let dep = scene("deposit", DEPOSIT, dir)?;
    let (stages, report) = run("deposit", &dep, dir, Some(Stage::Alpha))?;
    let d = report
        .deposit
        .first()
        .ok_or_else(|| CalibrateError::Missing { name: "deposit", message: "no deposit summary".into() })?;
    let dep_plan = Plan::new(&dep).map_err(|e| CalibrateError::Scene { name: "deposit", source: Box::new(e) })?;
    let check = pipeline::deposit::plan_deposit(&dep, &dep_plan.grid, 1)
        .map_err(|e| CalibrateError::Scene { name: "deposit", source: Box::new(e) })?
        .check();
    let alpha = wall("deposit", &stages, "alpha")? / dep_plan.cells as f64;
    let mesh = mesh_floor(dir)?;
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    Ok(Throughput {
        version: THROUGHPUT_VERSION,
        machine: MachineKey::here(),
        measured_at_unix_s: now,
        calibration_wall_time_s: started.elapsed().as_secs_f64(),
        conduction_s_per_cell_step: conduction,
        implicit: ImplicitCost { s_per_cell_step: c2, stiffness: r2, exponent },
        flow_extra_s_per_cell_step: flow_extra,
        dem_s_per_particle_step: d.wall_time_s / (d.particles as f64 * d.steps.max(1) as f64),
        dem_mesh_floor_s_per_particle_step: mesh,
        settle_over_fall: d.simulated_time_s / check.min_time_s,
        alpha_s_per_cell: alpha,
        surface_s_per_cell: surface,
        openfoam_melt: None,
        liggghts_deposit: None,
        engines_not_measured: Vec::new(),
    })
}

/// OpenFOAM's start-up and cost per cell-step: the same case for 4 and for
/// 40 steps.
fn openfoam(dir: &Path) -> Result<EngineCost, CalibrateError> {
    const NAME: &str = "openfoam";
    let base = scene(NAME, OPENFOAM_MELT, dir)?;
    let plan = Plan::new(&base).map_err(|e| CalibrateError::Scene { name: NAME, source: Box::new(e) })?;
    let mut walls = Vec::new();
    for steps in [4.0, 40.0] {
        let s = edited(NAME, &base, &[("time.dt", plan.dt_s.into()), ("time.end", (steps * plan.dt_s).into())])?;
        let (stages, _) = run(NAME, &s, &dir.join(format!("foam{steps}")), Some(Stage::Melt))?;
        walls.push(wall(NAME, &stages, "melt")?);
    }
    let per = ((walls[1] - walls[0]) / (36.0 * plan.cells as f64)).max(0.0);
    Ok(EngineCost { startup_s: (walls[0] - 4.0 * plan.cells as f64 * per).max(0.0), s_per_unit: per })
}

/// The native DEM's cost per particle-step on a triangle floor (later
/// layers settle on the last layer's STL): a smaller bed of the same
/// powder on the plate written as an STL of two triangles per cell.
fn mesh_floor(dir: &Path) -> Result<f64, CalibrateError> {
    const NAME: &str = "mesh-floor";
    let h: f64 = 5.0e-6;
    let (l, z): (f64, f64) = (100.0e-6, 40.0e-6);
    let n = (l / h).round() as usize;
    let triangles = crate::mesh::triangle::triangulate_height_field(l, l, n, n, |_, _| z);
    let mesh = crate::formats::stl::StlMesh { name: "plate".into(), triangles };
    let mut bytes = Vec::new();
    mesh.write_ascii(1.0, &mut bytes).map_err(|e| CalibrateError::Missing { name: NAME, message: e.to_string() })?;
    let path = dir.join("floor.stl");
    std::fs::write(&path, bytes).map_err(|source| CalibrateError::Io { path, source })?;
    let text = DEPOSIT
        .replace("size = [200.0e-6, 200.0e-6, 120.0e-6]", "size = [100.0e-6, 100.0e-6, 120.0e-6]")
        .replace("[physics]", "floor = { stl = \"floor.stl\" }\n[physics]");
    let s = scene(NAME, &text, dir)?;
    let (_, report) = run(NAME, &s, dir, Some(Stage::Deposit))?;
    let d = report
        .deposit
        .first()
        .ok_or_else(|| CalibrateError::Missing { name: NAME, message: "no deposit summary".into() })?;
    Ok(d.wall_time_s / (d.particles as f64 * d.steps.max(1) as f64))
}

/// LIGGGHTS's cost per particle-step on the calibration bed (its start-up
/// folded in).
fn liggghts(dir: &Path) -> Result<EngineCost, CalibrateError> {
    const NAME: &str = "liggghts";
    let base = scene(NAME, DEPOSIT, dir)?;
    let s = edited(NAME, &base, &[("backend.deposit", "liggghts".into())])?;
    let (_, report) = run(NAME, &s, dir, Some(Stage::Deposit))?;
    let d = report
        .deposit
        .first()
        .ok_or_else(|| CalibrateError::Missing { name: NAME, message: "no deposit summary".into() })?;
    Ok(EngineCost { startup_s: 0.0, s_per_unit: d.wall_time_s / (d.particles as f64 * d.steps.max(1) as f64) })
}

/// Measure what `needs` asks for: the native figures unless `keep` has
/// them (then its engine figures are kept too), and each engine `needs`
/// names that `keep` has neither measured nor tried. An engine that cannot
/// run here is left unmeasured and named, with why, in
/// `engines_not_measured`.
pub fn calibrate(keep: Option<Throughput>, needs: EngineNeeds) -> Result<Throughput, CalibrateError> {
    let dir = scratch()?;
    let mut t = match keep {
        Some(t) => t,
        None => native(&dir.0)?,
    };
    if needs.openfoam_melt && t.openfoam_melt.is_none() {
        match openfoam(&dir.0) {
            Ok(c) => t.openfoam_melt = Some(c),
            Err(e) => t.engines_not_measured.push(format!("{OPENFOAM}: {e}")),
        }
    }
    if needs.liggghts_deposit && t.liggghts_deposit.is_none() {
        match liggghts(&dir.0) {
            Ok(c) => t.liggghts_deposit = Some(c),
            Err(e) => t.engines_not_measured.push(format!("{LIGGGHTS}: {e}")),
        }
    }
    Ok(t)
}
