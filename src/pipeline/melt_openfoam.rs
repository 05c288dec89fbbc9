//! The melt stage on the OpenFOAM reference (`backend.melt = "openfoam"`):
//! the case of [`crate::engines::openfoam::melt`] on the alpha stage's
//! field (the substrate, the previous layers and the powder particles), run
//! in `melt/openfoam/`, read back into the same [`MeltRun`] the native
//! stage produces, so the melt outputs, the surface stage and the next
//! layer take it unchanged.
//!
//! What the reference lacks is named in a warning and left out: Marangoni,
//! radiative and convective losses (the stock laserDTRM emits nothing and
//! the box has no convective boundary). History rows are the written times
//! (every `output.history_interval`, rounded so the end is one of them);
//! the energy columns the reference does not book are NaN.

use super::artifacts::{AlphaField, FlowFields, FlowSummary, MeltResult, MeltSummary};
use super::history::HistoryRow;
use super::melt::{peak_metal_temperature, physics_warnings, MeltError, MeltRun, Snapshot};
use super::plan::Plan;
use crate::engines::openfoam::melt::{self, FoamMeltRun, MeltCase, RunSettings};
use crate::geometry::pool::{pool_size, track_extents, PoolSize};
use crate::native::thermal::Ledger;
use crate::scene::scan::ScanPath;
use crate::scene::schema::PhysicsModel;
use crate::scene::Scene;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Scene models the stock reference has no counterpart for.
pub const NOT_IN_REFERENCE: [PhysicsModel; 5] = [
    PhysicsModel::Marangoni,
    PhysicsModel::Radiation,
    PhysicsModel::Convection,
    PhysicsModel::Evaporation,
    PhysicsModel::Recoil,
];

/// Run the stage on OpenFOAM in `dir` (the case goes to `dir/case`).
#[allow(clippy::too_many_arguments)]
pub fn run_openfoam_melt(
    scene: &Scene,
    plan: &Plan,
    alpha: &AlphaField,
    path: &ScanPath,
    initial_temperature: Option<&[f64]>,
    dir: &Path,
    cancel: &AtomicBool,
    bar: Option<indicatif::ProgressBar>,
) -> Result<MeltRun, MeltError> {
    warn_models_left_out(scene);
    let mut case = MeltCase::from_scene(scene, alpha.grid, alpha.alpha.clone(), path, plan.dt_s, plan.end_time_s);
    case.initial_temperature_field = initial_temperature.map(<[f64]>::to_vec);
    let case_dir = dir.join("case");
    let _ = std::fs::remove_dir_all(&case_dir);
    let run = melt::run_case(&case, &case_dir, &RunSettings { cancel: Some(cancel), progress: bar, timeout: None })?;
    let g = alpha.grid;
    let history = history_rows(&run, path, plan);
    // MULES keeps each fraction within round-off of [0, 1]; the surface stage wants it exact.
    let metal: Vec<f64> = run.last.metal().iter().map(|a| a.clamp(0.0, 1.0)).collect();
    let summary = melt_summary(scene, plan, alpha, path, &run, &metal);
    let n = g.cells();
    let mut velocity: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
    for (c, u) in run.last.velocity.iter().enumerate() {
        for d in 0..3 {
            velocity[d][c] = u[d];
        }
    }
    tracing::info!(
        steps = run.steps,
        wall_time_s = run.wall_time_s,
        metal_mass_change_rel = run.metal_mass_change_rel,
        absorbed_energy_j = run.absorbed_energy_j,
        "OpenFOAM melt stage read back"
    );
    let scan_end = Snapshot {
        time_s: run.scan_end.0,
        temperature: run.scan_end.1.clone(),
        laser: path.beam_at(run.scan_end.0).position,
    };
    let result = MeltResult {
        grid: g,
        temperature: run.last.temperature.clone(),
        peak_temperature: run.peak_temperature.clone(),
        alpha: metal,
        summary,
        flow: Some(FlowFields { velocity, pressure_rgh: run.last_pressure_rgh.clone() }),
    };
    Ok(MeltRun { result, history, scan_end })
}

/// Warns of the scene's models the reference has no counterpart for.
fn warn_models_left_out(scene: &Scene) {
    let ignored: Vec<&str> =
        scene.spec.physics.models.iter().filter(|m| NOT_IN_REFERENCE.contains(m)).map(|m| m.name()).collect();
    if !ignored.is_empty() {
        tracing::warn!(?ignored, "the OpenFOAM melt reference has no counterpart for these models; they are left out");
    }
}

/// One history row per written time of the reference: the beam there, the
/// pool sizes, the absorbed energy integrated by the trapezoidal rule over
/// the written times; NaN where the reference books nothing.
fn history_rows(run: &FoamMeltRun, path: &ScanPath, plan: &Plan) -> Vec<HistoryRow> {
    let mut absorbed = 0.0;
    let mut history = Vec::with_capacity(run.frames.len());
    for (i, f) in run.frames.iter().enumerate() {
        if i > 0 {
            let p = &run.frames[i - 1];
            absorbed += 0.5 * (p.absorbed_power_w + f.absorbed_power_w) * (f.time_s - p.time_s);
        }
        let beam = path.beam_at(f.time_s);
        history.push(HistoryRow {
            time_s: f.time_s,
            laser_x_m: beam.position[0],
            laser_y_m: beam.position[1],
            laser_power_w: beam.power,
            peak_temperature_k: f.peak_temperature_k,
            melt_length_m: f.melt.length_m,
            melt_width_m: f.melt.width_m,
            melt_depth_m: f.melt.depth_m,
            mushy_length_m: f.mushy.length_m,
            mushy_width_m: f.mushy.width_m,
            mushy_depth_m: f.mushy.depth_m,
            absorbed_energy_j: absorbed,
            stored_enthalpy_change_j: f64::NAN,
            latent_enthalpy_j: f64::NAN,
            radiated_j: 0.0,
            convected_j: 0.0,
            boundary_in_j: f64::NAN,
            evaporated_j: 0.0,
            evaporated_kg: 0.0,
            depression_depth_m: f64::NAN,
            energy_balance_error: f64::NAN,
            step: (f.time_s / plan.dt_s).round(),
            wall_time_s: f64::NAN,
        });
    }
    history
}

/// The stage summary of the reference's run: the largest pools over its
/// written times, the melted track of its peak temperature on the end
/// `metal`, the absorbed energy; NaN for what the reference does not book.
fn melt_summary(
    scene: &Scene,
    plan: &Plan,
    alpha: &AlphaField,
    path: &ScanPath,
    run: &FoamMeltRun,
    metal: &[f64],
) -> MeltSummary {
    let g = alpha.grid;
    let m = &scene.material;
    let direction = path.beam_at(0.0).direction;
    let surface = alpha.surface_height;
    let lit = super::melt::lit_segments(path);
    let track = track_extents(&g, &run.peak_temperature, metal, m.liquidus, &lit, scene.spec.laser.radius);
    let track_size = pool_size(track, direction, surface);
    let largest = |sel: fn(&melt::FrameMetrics) -> PoolSize| {
        run.frames.iter().map(sel).fold(PoolSize::default(), |a, b| PoolSize {
            length_m: a.length_m.max(b.length_m),
            width_m: a.width_m.max(b.width_m),
            depth_m: a.depth_m.max(b.depth_m),
        })
    };
    let max_speed = run.frames.iter().map(|f| f.max_speed_m_s).fold(0.0, f64::max);
    let warnings = physics_warnings(scene, peak_metal_temperature(&run.peak_temperature, metal));
    MeltSummary {
        warnings,
        series: None,
        steps: run.steps,
        dt_s: plan.dt_s,
        end_time_s: plan.end_time_s,
        cells: g.cells(),
        wall_time_s: run.wall_time_s,
        cell_updates_per_s: g.cells() as f64 * run.steps as f64 / run.wall_time_s.max(1e-12),
        peak_temperature_k: run.peak_temperature.iter().cloned().fold(0.0, f64::max),
        max_melt: largest(|f| f.melt),
        max_mushy: largest(|f| f.mushy),
        melted_track_width_m: track_size.width_m,
        melted_track_depth_m: track_size.depth_m,
        max_depression_depth_m: None,
        ledger: Ledger { absorbed_j: run.absorbed_energy_j, ..Ledger::default() },
        // The reference has no evaporation.
        evaporated_metal_rel: 0.0,
        // Not booked by the reference.
        stored_enthalpy_change_j: f64::NAN,
        energy_balance_error: f64::NAN,
        time_scheme: "openfoam".into(),
        newton_iterations: 0,
        cg_iterations: 0,
        flow: Some(FlowSummary {
            substeps: run.steps,
            pressure_iterations_per_step: f64::NAN,
            max_speed_m_s: max_speed,
            // The reference solves the whole domain.
            region_fraction_mean: 1.0,
            region_rebuilds: 0,
            // The reference's top is a closed lid.
            metal_left_rel: 0.0,
            debris_removed_rel: 0.0,
            phase_wall_s: Default::default(),
        }),
    }
}
