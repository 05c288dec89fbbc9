//! `slmsim compare melt SCENE`: the native melt solver and the stock
//! OpenFOAM reference (`icoReactingMultiphaseInterFoam` + `laserDTRM`,
//! [`crate::engines::openfoam::melt`]) on the same cells, the same scan
//! path, time step and material, and the same physics subset: the scene's
//! models restricted to what the reference has (conduction, latent heat,
//! flow, surface tension, Darcy, buoyancy; no Marangoni, no radiative or
//! convective losses), the absorbed power deposited where the beam first
//! meets metal (`first_hit`) in both.
//!
//! Both are measured by the same code ([`crate::geometry::pool`]) at the same
//! instants (the scene's `output.history_interval`: the native history rows
//! and OpenFOAM's written times), so the pool dimensions are sampled alike.
//!
//! The modelling differences that remain (see the module docs of
//! [`crate::engines::openfoam::melt::case`]): Lee mass transfer with one
//! activation temperature per direction against the native enthalpy
//! method's mushy zone; the solid's C(T), k(T) as fitted power laws; MULES
//! against isoAdvector; a closed lid against the native open top; rays
//! without the native beam's defocus.

use crate::engines::openfoam::melt::{self, FoamMeltRun, MeltCase, OpenFoamMeltError, RunSettings};
use crate::geometry::surface::{self, SurfaceOptions};
use crate::pipeline::artifacts::AlphaField;
use crate::pipeline::melt::{run_melt, MeltError, MeltJob, MeltRun};
use crate::pipeline::plan::Plan;
use crate::report::plots::{heat_map, Slice};
use crate::scene::scan::ScanPath;
use crate::scene::schema::{Deposition, PhysicsModel};
use crate::scene::{Scene, SceneError};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The models the reference has; everything else is switched off in both.
pub const SHARED_MODELS: [PhysicsModel; 6] = [
    PhysicsModel::Conduction,
    PhysicsModel::LatentHeat,
    PhysicsModel::Flow,
    PhysicsModel::SurfaceTension,
    PhysicsModel::Darcy,
    PhysicsModel::Buoyancy,
];

/// One instant of a backend's history.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PoolSample {
    pub time_s: f64,
    pub melt_length_m: f64,
    pub melt_width_m: f64,
    pub melt_depth_m: f64,
    pub peak_temperature_k: f64,
}

/// One backend's row (`--json`: an array of these).
#[derive(Debug, Clone, Serialize)]
pub struct MeltCompareRow {
    pub backend: String,
    /// Largest melt pool over the sampled instants.
    pub melt_length_m: f64,
    pub melt_width_m: f64,
    pub melt_depth_m: f64,
    pub peak_temperature_k: f64,
    /// (final - initial) / initial metal mass.
    pub metal_mass_change_rel: f64,
    pub energy_absorbed_j: f64,
    pub wall_time_s: f64,
    pub cell_steps_per_s: f64,
    pub steps: u64,
    pub cells: usize,
    pub dt_s: f64,
    pub max_speed_m_s: f64,
    pub history: Vec<PoolSample>,
}

/// The comparison.
#[derive(Debug, Clone, Serialize)]
pub struct MeltComparison {
    pub rows: Vec<MeltCompareRow>,
    /// The physics models both ran.
    pub models: Vec<&'static str>,
    /// The models of the scene that were switched off.
    pub dropped_models: Vec<&'static str>,
    pub out: PathBuf,
    pub files: Vec<PathBuf>,
}

/// Why the comparison could not finish.
#[derive(Debug, thiserror::Error)]
pub enum CompareMeltError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("native melt: {0}")]
    Native(#[from] MeltError),
    #[error(transparent)]
    OpenFoam(#[from] OpenFoamMeltError),
    #[error("{}: powder: compare melt runs bare-plate scenes (run the pipeline with backend.melt = \"openfoam\" for a powder bed)", .0.display())]
    Powder(PathBuf),
    #[error("{}: {reason}", path.display())]
    Output { path: PathBuf, reason: String },
}

/// The scene restricted to the shared physics, `first_hit` deposition.
pub fn matched_scene(scene: &Scene) -> (Scene, Vec<&'static str>) {
    let mut s = scene.clone();
    let dropped = s.spec.physics.models.iter().filter(|m| !SHARED_MODELS.contains(m)).map(|m| m.name()).collect();
    s.spec.physics.models.retain(|m| SHARED_MODELS.contains(m));
    s.spec.laser.deposition = Deposition::FirstHit;
    (s, dropped)
}

/// Run both backends on layer 1 of `scene` in `out` (`out/native`, `out/openfoam`).
pub fn compare_melt(scene: &Scene, out: &Path, cancel: &AtomicBool) -> Result<MeltComparison, CompareMeltError> {
    if scene.spec.powder.is_some() {
        return Err(CompareMeltError::Powder(scene.path.clone()));
    }
    let (mut scene, dropped_models) = matched_scene(scene);
    let plan = Plan::new(&scene)?;
    // Both sample at the same instants, the end of the run among them.
    scene.spec.output.history_interval =
        crate::engines::openfoam::melt::case::whole_interval(scene.spec.output.history_interval, plan.end_time_s);
    let grid = plan.grid;
    let thickness = scene.spec.domain.substrate_thickness;
    let alpha =
        AlphaField { grid, alpha: crate::geometry::substrate_alpha(&grid, thickness), surface_height: thickness };
    let path = scene.scan_for_layer(0);
    let mkdir = |d: &Path| {
        std::fs::create_dir_all(d)
            .map_err(|e| CompareMeltError::Output { path: d.to_path_buf(), reason: e.to_string() })
    };
    let native_dir = out.join("native");
    let foam_dir = out.join("openfoam");
    mkdir(&native_dir)?;
    mkdir(&foam_dir)?;
    let (native, native_row) = run_native(&scene, &plan, &alpha, &path, &native_dir, cancel)?;
    let (foam, foam_row) = run_openfoam(&scene, &plan, &alpha, &path, &foam_dir, cancel)?;
    let mut files = write_surfaces(out, &foam_dir, &grid, &native.result.alpha, &foam)?;
    files.extend(write_pool_pngs(out, &scene, &alpha, &native.result.peak_temperature, &foam.peak_temperature, &path)?);
    let rows = vec![native_row, foam_row];
    let json = out.join("compare.json");
    let text = serde_json::to_string_pretty(&rows).unwrap_or_default();
    crate::pipeline::rundir::write_atomic(&json, text.as_bytes())
        .map_err(|e| CompareMeltError::Output { path: json.clone(), reason: e.to_string() })?;
    files.push(json);
    let models = scene.spec.physics.models.iter().map(|m| m.name()).collect();
    Ok(MeltComparison { rows, models, dropped_models, out: out.to_path_buf(), files })
}

/// Runs the native melt solver on `alpha` in `dir` (no checkpoint kept)
/// and measures its row.
fn run_native(
    scene: &Scene,
    plan: &Plan,
    alpha: &AlphaField,
    path: &ScanPath,
    dir: &Path,
    cancel: &AtomicBool,
) -> Result<(MeltRun, MeltCompareRow), CompareMeltError> {
    tracing::info!(cells = plan.cells, steps = plan.steps, dt_s = plan.dt_s, "compare melt: native");
    let checkpoint = dir.join("checkpoint.bin");
    let _ = std::fs::remove_file(&checkpoint);
    let job = MeltJob {
        scene,
        plan,
        alpha,
        path,
        checkpoint: &checkpoint,
        inputs_hash: "compare-melt",
        initial_temperature: None,
        // The engine's step: one explicit limit per stage step.
        stage_limits: 1,
    };
    let native = run_melt(&job, cancel, &mut |_| {})?;
    let _ = std::fs::remove_file(&checkpoint);
    let row = native_row(&native, alpha, &plan.grid);
    Ok((native, row))
}

/// The native run's row: the largest pool of its summary, the peak of its
/// history rows, the metal mass change from `alpha`.
fn native_row(native: &MeltRun, alpha: &AlphaField, grid: &crate::mesh::Grid) -> MeltCompareRow {
    let ns = &native.result.summary;
    let v = grid.cell_volume();
    let m0: f64 = alpha.alpha.iter().sum::<f64>() * v;
    let m1: f64 = native.result.alpha.iter().sum::<f64>() * v;
    let history: Vec<PoolSample> = native
        .history
        .iter()
        .map(|r| PoolSample {
            time_s: r.time_s,
            peak_temperature_k: r.peak_temperature_k,
            melt_length_m: r.melt_length_m,
            melt_width_m: r.melt_width_m,
            melt_depth_m: r.melt_depth_m,
        })
        .collect();
    MeltCompareRow {
        backend: "native".into(),
        melt_length_m: ns.max_melt.length_m,
        melt_width_m: ns.max_melt.width_m,
        melt_depth_m: ns.max_melt.depth_m,
        peak_temperature_k: history.iter().map(|h| h.peak_temperature_k).fold(0.0, f64::max),
        metal_mass_change_rel: (m1 - m0) / m0,
        energy_absorbed_j: ns.ledger.absorbed_j,
        wall_time_s: ns.wall_time_s,
        cell_steps_per_s: ns.cell_updates_per_s,
        steps: ns.steps,
        cells: ns.cells,
        dt_s: ns.dt_s,
        max_speed_m_s: ns.flow.map_or(0.0, |f| f.max_speed_m_s),
        history,
    }
}

/// Runs the OpenFOAM reference on `alpha` in `dir/case` and measures its
/// row (the largest pool and peak over its written times).
fn run_openfoam(
    scene: &Scene,
    plan: &Plan,
    alpha: &AlphaField,
    path: &ScanPath,
    dir: &Path,
    cancel: &AtomicBool,
) -> Result<(FoamMeltRun, MeltCompareRow), CompareMeltError> {
    let grid = plan.grid;
    let case = MeltCase::from_scene(scene, grid, alpha.alpha.clone(), path, plan.dt_s, plan.end_time_s);
    tracing::info!(cells = plan.cells, dt_s = plan.dt_s, "compare melt: OpenFOAM icoReactingMultiphaseInterFoam");
    let case_dir = dir.join("case");
    let _ = std::fs::remove_dir_all(&case_dir);
    let foam = melt::run_case(&case, &case_dir, &RunSettings { cancel: Some(cancel), ..Default::default() })?;
    let fh: Vec<PoolSample> = foam
        .frames
        .iter()
        .map(|f| PoolSample {
            time_s: f.time_s,
            melt_length_m: f.melt.length_m,
            melt_width_m: f.melt.width_m,
            melt_depth_m: f.melt.depth_m,
            peak_temperature_k: f.peak_temperature_k,
        })
        .collect();
    let max = |g: fn(&PoolSample) -> f64| fh.iter().map(g).fold(0.0, f64::max);
    let row = MeltCompareRow {
        backend: "openfoam".into(),
        melt_length_m: max(|s| s.melt_length_m),
        melt_width_m: max(|s| s.melt_width_m),
        melt_depth_m: max(|s| s.melt_depth_m),
        peak_temperature_k: max(|s| s.peak_temperature_k),
        metal_mass_change_rel: foam.metal_mass_change_rel,
        energy_absorbed_j: foam.absorbed_energy_j,
        wall_time_s: foam.wall_time_s,
        cell_steps_per_s: grid.cells() as f64 * foam.steps as f64 / foam.wall_time_s.max(1e-12),
        steps: foam.steps,
        cells: grid.cells(),
        dt_s: plan.dt_s,
        max_speed_m_s: foam.frames.iter().map(|f| f.max_speed_m_s).fold(0.0, f64::max),
        history: fh,
    };
    Ok((foam, row))
}

/// Solidified surfaces: ours on both metal fields (`out/<backend>/surface.stl`),
/// OpenFOAM's isoSurface on its own (a failure of it is logged, not an error).
fn write_surfaces(
    out: &Path,
    foam_dir: &Path,
    grid: &crate::mesh::Grid,
    native_metal: &[f64],
    foam: &FoamMeltRun,
) -> Result<Vec<PathBuf>, CompareMeltError> {
    let mut files = Vec::new();
    let foam_metal = foam.last.metal();
    for (name, metal) in [("native", native_metal), ("openfoam", foam_metal.as_slice())] {
        let p = out.join(name).join("surface.stl");
        write_surface(grid, metal, &p)?;
        files.push(p);
    }
    match crate::engines::openfoam::isosurface::openfoam_isosurface(
        grid,
        &foam_metal,
        0.5,
        &foam_dir.join("isosurface"),
        &crate::engines::runner::RunControl::new(),
    ) {
        Ok(iso) => {
            let p = foam_dir.join("surface_openfoam_isosurface.stl");
            let mesh = crate::formats::stl::StlMesh { name: "openfoam_isosurface".into(), triangles: iso.triangles };
            write_stl(&mesh, &p)?;
            files.push(p);
        }
        Err(e) => tracing::warn!("OpenFOAM isoSurface of the solidified metal failed: {e}"),
    }
    Ok(files)
}

fn write_stl(mesh: &crate::formats::stl::StlMesh, p: &Path) -> Result<(), CompareMeltError> {
    let mut buf = Vec::new();
    mesh.write_ascii(1.0, &mut buf)
        .map_err(|e| CompareMeltError::Output { path: p.to_path_buf(), reason: e.to_string() })?;
    crate::pipeline::rundir::write_atomic(p, &buf)
        .map_err(|e| CompareMeltError::Output { path: p.to_path_buf(), reason: e.to_string() })
}

/// The alpha = 1/2 surface of `metal` by slmsim's own reconstruction.
fn write_surface(grid: &crate::mesh::Grid, metal: &[f64], p: &Path) -> Result<(), CompareMeltError> {
    let surf = surface::isosurface(grid, metal, &SurfaceOptions::floor())
        .map_err(|e| CompareMeltError::Output { path: p.to_path_buf(), reason: e.to_string() })?;
    let h = grid.cell_size;
    let floor = 1e-12 * h * h;
    let triangles = (0..surf.triangles.len())
        .filter(|&t| {
            let [x, y, z] = surf.area_vector(t);
            0.5 * (x * x + y * y + z * z).sqrt() > floor
        })
        .map(|t| surf.triangle(t))
        .collect();
    write_stl(&crate::formats::stl::StlMesh { name: "slmsim_surface".into(), triangles }, p)
}

/// Top view (the highest metal plane) and cross-section (y-z across the
/// middle of the first track) of the peak temperature of both backends,
/// side by side (native left, OpenFOAM right, one blank column between),
/// with solidus and liquidus contours: the two pools.
fn write_pool_pngs(
    out: &Path,
    scene: &Scene,
    alpha: &AlphaField,
    native: &[f64],
    foam: &[f64],
    path: &crate::scene::scan::ScanPath,
) -> Result<Vec<PathBuf>, CompareMeltError> {
    let g = alpha.grid;
    let h = g.cell_size;
    let m = &scene.material;
    let levels = [m.solidus, m.liquidus];
    let k_top = (((alpha.surface_height / h) - 0.5).floor().max(0.0) as usize).min(g.nz - 1);
    let mid = path.segments.iter().find(|s| s.duration > 0.0).map_or([0.5 * g.extent()[0], 0.5 * g.extent()[1]], |s| {
        [0.5 * (s.from[0] + s.to[0]), 0.5 * (s.from[1] + s.to[1])]
    });
    let i_mid = ((mid[0] / h) as usize).min(g.nx - 1);
    let mut files = Vec::new();
    let err = |p: &Path, e: String| CompareMeltError::Output { path: p.to_path_buf(), reason: e };
    // Top: (nx + 1 + nx) x ny.
    let w = 2 * g.nx + 1;
    let mut top = vec![f64::NAN; w * g.ny];
    for j in 0..g.ny {
        for i in 0..g.nx {
            let c = g.index(i, j, k_top);
            top[i + w * j] = native[c];
            top[g.nx + 1 + i + w * j] = foam[c];
        }
    }
    let e = g.extent();
    let p = out.join("pools_top.png");
    heat_map(
        &p,
        &format!(
            "peak T at z = {:.1} um: native (left), OpenFOAM (right); solidus, liquidus",
            (k_top as f64 + 0.5) * h * 1e6
        ),
        &Slice { values: &top, nx: w, ny: g.ny, extent: [0.0, w as f64 * h, 0.0, e[1]], axis_labels: ["x", "y"] },
        "T [K]",
        Some(&top),
        &levels,
    )
    .map_err(|x| err(&p, x.to_string()))?;
    files.push(p);
    // Cross-section: (ny + 1 + ny) x nz at x = track middle.
    let w = 2 * g.ny + 1;
    let mut sec = vec![f64::NAN; w * g.nz];
    for k in 0..g.nz {
        for j in 0..g.ny {
            let c = g.index(i_mid, j, k);
            let solid = alpha.alpha[c] >= 0.5;
            sec[j + w * k] = if solid { native[c] } else { f64::NAN };
            sec[g.ny + 1 + j + w * k] = if solid { foam[c] } else { f64::NAN };
        }
    }
    let p = out.join("pools_cross_section.png");
    heat_map(
        &p,
        &format!(
            "peak T in the metal at x = {:.1} um: native (left), OpenFOAM (right); solidus, liquidus",
            (i_mid as f64 + 0.5) * h * 1e6
        ),
        &Slice { values: &sec, nx: w, ny: g.nz, extent: [0.0, w as f64 * h, 0.0, e[2]], axis_labels: ["y", "z"] },
        "T [K]",
        Some(&sec),
        &levels,
    )
    .map_err(|x| err(&p, x.to_string()))?;
    files.push(p);
    Ok(files)
}
