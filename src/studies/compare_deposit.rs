//! `slmsim compare deposit SCENE`: the native DEM and LIGGGHTS settle the
//! same initial particles (one [`DepositPlan`]) with the same contact
//! parameters and time step; one table of the bed metrics, wall time and
//! particle-steps per second, the packing profiles overlaid in a PNG.

use crate::pipeline::deposit::{plan_deposit, DepositSummary};
use crate::pipeline::deposit_outputs::write_deposit_outputs;
use crate::pipeline::deposit_run::{run_backend, summarize, DepositError};
use crate::pipeline::plan::Plan;
use crate::pipeline::PipelineError;
use crate::report::plots::line_plot;
use crate::scene::schema::DepositBackend;
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// One backend's row (`--json`: an array of these).
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub backend: String,
    pub particles: usize,
    pub packing_fraction: f64,
    pub mean_top_height_m: f64,
    pub coordination_number: f64,
    pub segregation_index: f64,
    pub kinetic_energy_j: f64,
    pub max_overlap_rel: f64,
    pub steps: u64,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    pub processes: u32,
    /// Packing fraction profile: (bin centre height m, fraction).
    pub packing_profile: Vec<[f64; 2]>,
}

/// Why the comparison could not finish.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error(transparent)]
    Pipeline(#[from] Box<PipelineError>),
    #[error("{0}")]
    Deposit(#[from] DepositError),
    #[error("{}: {reason}", path.display())]
    Output { path: PathBuf, reason: String },
}

impl From<crate::scene::SceneError> for CompareError {
    fn from(e: crate::scene::SceneError) -> Self {
        CompareError::Pipeline(Box::new(PipelineError::Scene(e)))
    }
}

/// Run both backends on layer 1 of `scene` in `out` (`out/native`, `out/liggghts`).
pub fn compare_deposit(scene: &Scene, out: &Path, cancel: &AtomicBool) -> Result<Vec<CompareRow>, CompareError> {
    let plan = Plan::new(scene)?;
    let dplan = plan_deposit(scene, &plan.grid, 1)?;
    let mut rows = Vec::new();
    let mut profiles: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for backend in [DepositBackend::Native, DepositBackend::Liggghts] {
        let name = match backend {
            DepositBackend::Native => "native",
            DepositBackend::Liggghts => "liggghts",
        };
        let dir = out.join(name);
        std::fs::create_dir_all(&dir).map_err(|e| CompareError::Output { path: dir.clone(), reason: e.to_string() })?;
        tracing::info!(backend = name, particles = dplan.cloud.radii.len(), "compare deposit: running");
        let run = run_backend(scene, &dplan, backend, &dir.join("liggghts"), cancel, |_| {})?;
        let (summary, profile, tops): (DepositSummary, _, _) = summarize(scene, &dplan, &run);
        write_deposit_outputs(&dir, &run.bed, &dplan, &summary, &profile, &tops, true)
            .map_err(|e| CompareError::Output { path: e.path, reason: e.reason })?;
        profiles.push((
            name.to_string(),
            profile.iter().map(|b| b.z_m).collect(),
            profile.iter().map(|b| b.packing_fraction).collect(),
        ));
        rows.push(CompareRow {
            backend: name.into(),
            particles: summary.particles,
            packing_fraction: summary.packing_fraction,
            mean_top_height_m: summary.mean_top_height_m,
            coordination_number: summary.coordination_number,
            segregation_index: summary.segregation_index,
            kinetic_energy_j: summary.kinetic_energy_j,
            max_overlap_rel: summary.max_overlap_rel,
            steps: summary.steps,
            simulated_time_s: summary.simulated_time_s,
            wall_time_s: summary.wall_time_s,
            particle_steps_per_s: summary.particle_steps_per_s,
            processes: summary.processes,
            packing_profile: profile.iter().map(|b| [b.z_m, b.packing_fraction]).collect(),
        });
    }
    // The two profiles on one plot, on the first one's bins (both use the same).
    if let (Some(a), Some(b)) = (profiles.first(), profiles.get(1)) {
        let n = a.1.len().min(b.1.len());
        let z: Vec<f64> = a.1[..n].iter().map(|z| z * 1e6).collect();
        let png = out.join("packing_compare.png");
        line_plot(
            &png,
            "packing fraction against height, same particles",
            &z,
            "z [um]",
            &[(a.0.as_str(), &a.2[..n]), (b.0.as_str(), &b.2[..n])],
            "solid fraction",
        )
        .map_err(|e| CompareError::Output { path: png.clone(), reason: e.to_string() })?;
    }
    let json = out.join("compare.json");
    let text = serde_json::to_string_pretty(&rows).unwrap_or_default();
    crate::pipeline::rundir::write_atomic(&json, text.as_bytes())
        .map_err(|e| CompareError::Output { path: json.clone(), reason: e.to_string() })?;
    Ok(rows)
}
