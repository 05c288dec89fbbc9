//! The layer loop: stages in order, each reading only the typed output of
//! the one before, each recorded in the run directory's manifest so that an
//! interrupted run resumes where it stopped.

pub mod artifacts;
pub mod melt;
pub mod outputs;
pub mod plan;
pub mod rundir;

use crate::scene::schema::{DepositBackend, MeltBackend, PhysicsModel};
use crate::scene::{Scene, SceneError};
use artifacts::{AlphaField, ArtifactError};
use melt::{MeltError, StepProgress};
use plan::Plan;
use rundir::{hash_parts, RunDir, RunDirError, StageRecord};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// What can stop a run; every variant says which layer and stage.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("run directory: {0}")]
    RunDir(#[from] RunDirError),
    #[error("layer {layer}, {source}")]
    Melt {
        layer: u32,
        #[source]
        source: MeltError,
    },
    #[error("layer {layer}, stage {stage}: {source}")]
    Artifact {
        layer: u32,
        stage: &'static str,
        #[source]
        source: ArtifactError,
    },
    #[error("layer {layer}, stage {stage}: {source}")]
    Output {
        layer: u32,
        stage: &'static str,
        #[source]
        source: outputs::OutputError,
    },
    #[error("{}: {field}: {what} is not available yet ({needs})", file.display())]
    Unsupported { file: PathBuf, field: String, what: String, needs: String },
}

impl PipelineError {
    /// Whether the user's input is at fault (exit code 2) rather than the program (1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            PipelineError::Scene(_)
                | PipelineError::Unsupported { .. }
                | PipelineError::RunDir(RunDirError::Exists { .. })
        )
    }

    /// Whether the run was interrupted (Ctrl-C / SIGTERM) and can be resumed.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, PipelineError::Melt { source: MeltError::Interrupted { .. }, .. })
    }
}

/// How to run.
pub struct RunOptions<'a> {
    pub out: PathBuf,
    pub resume: bool,
    /// Set from a signal handler to stop cleanly.
    pub cancel: &'a AtomicBool,
    /// Called as the melt stage advances.
    pub progress: &'a mut dyn FnMut(u32, StepProgress),
}

/// What a finished run reports.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub run_dir: PathBuf,
    pub stages_run: Vec<String>,
    pub stages_skipped: Vec<String>,
    pub melt: Vec<artifacts::MeltSummary>,
    pub wall_time_s: f64,
}

/// Refuse what this build cannot do yet, naming the scene field.
pub fn check_supported(scene: &Scene) -> Result<(), PipelineError> {
    let s = &scene.spec;
    let unsupported = |field: &str, what: &str, needs: &str| PipelineError::Unsupported {
        file: scene.path.clone(),
        field: field.to_string(),
        what: what.to_string(),
        needs: needs.to_string(),
    };
    if s.powder.is_some() {
        let what = match s.backend.deposit {
            DepositBackend::Native => "powder deposition with the native DEM",
            DepositBackend::Liggghts => "powder deposition with LIGGGHTS",
        };
        return Err(unsupported(
            "powder",
            what,
            "the deposition stage lands with issues 4 and 5; run a bare-substrate scene, without [powder]",
        ));
    }
    if s.backend.melt == MeltBackend::Openfoam {
        return Err(unsupported(
            "backend.melt",
            "the OpenFOAM melt backend",
            "it lands with issue 8; use melt = \"native\"",
        ));
    }
    if let Some((i, m)) = s.physics.models.iter().enumerate().find(|(_, m)| {
        !matches!(
            m,
            PhysicsModel::Conduction | PhysicsModel::LatentHeat | PhysicsModel::Radiation | PhysicsModel::Convection
        )
    }) {
        return Err(unsupported(
            &format!("physics.models[{i}]"),
            &format!("the native `{}` term", m.name()),
            "the native flow solver lands with issue 7; this build runs conduction, latent_heat, radiation, convection",
        ));
    }
    if s.layers.count > 1 {
        return Err(unsupported(
            "layers.count",
            "more than one layer",
            "the surface stage and layer loop land with issue 6",
        ));
    }
    Ok(())
}

/// Run every stage of every layer.
pub fn run_scene(scene: &Scene, opts: RunOptions) -> Result<RunReport, PipelineError> {
    check_supported(scene)?;
    let plan = Plan::new(scene)?;
    let started = Instant::now();
    let version = env!("CARGO_PKG_VERSION");
    let scene_hash = hash_parts(&[scene.source.as_bytes()]);
    let mut dir = RunDir::open(&opts.out, &scene.path, &scene_hash, opts.resume)?;
    let copy = opts.out.join("scene.toml");
    rundir::write_atomic(&copy, scene.source.as_bytes())?;
    let mut report = RunReport {
        run_dir: opts.out.clone(),
        stages_run: Vec::new(),
        stages_skipped: Vec::new(),
        melt: Vec::new(),
        wall_time_s: 0.0,
    };
    for layer in 1..=scene.spec.layers.count {
        // Stage alpha: the metal fraction of the substrate (exact cut cells).
        let alpha_hash = hash_parts(&[version.as_bytes(), b"alpha", scene_hash.as_bytes(), &layer.to_le_bytes()]);
        let alpha_dir = dir.stage_dir(layer, "alpha")?;
        let alpha_file = alpha_dir.join("alpha.bin");
        let alpha = if dir.completed(layer, "alpha", &alpha_hash).is_some() {
            report.stages_skipped.push(format!("layer-{layer:02}/alpha"));
            AlphaField::load(&alpha_file).map_err(|source| PipelineError::Artifact { layer, stage: "alpha", source })?
        } else {
            let t0 = Instant::now();
            let thickness = scene.spec.domain.substrate_thickness;
            let field = AlphaField {
                grid: plan.grid,
                alpha: crate::geometry::substrate_alpha(&plan.grid, thickness),
                surface_height: thickness,
            };
            field.save(&alpha_file).map_err(|source| PipelineError::Artifact { layer, stage: "alpha", source })?;
            let metal: f64 = field.alpha.iter().sum::<f64>() * plan.grid.cell_volume();
            dir.record(StageRecord {
                layer,
                stage: "alpha".into(),
                backend: "analytic".into(),
                inputs_hash: alpha_hash.clone(),
                outputs: vec![dir.relative(&alpha_file)],
                wall_time_s: t0.elapsed().as_secs_f64(),
                completed_at_unix_s: now(),
                summary: serde_json::json!({"cells": plan.cells, "metal_volume_m3": metal}),
            })?;
            report.stages_run.push(format!("layer-{layer:02}/alpha"));
            field
        };
        // Stage melt.
        let melt_hash = hash_parts(&[version.as_bytes(), b"melt", scene_hash.as_bytes(), alpha_hash.as_bytes()]);
        let melt_dir = dir.stage_dir(layer, "melt")?;
        if let Some(rec) = dir.completed(layer, "melt", &melt_hash) {
            if let Ok(s) = serde_json::from_value(rec.summary.clone()) {
                report.melt.push(s);
            }
            report.stages_skipped.push(format!("layer-{layer:02}/melt"));
            continue;
        }
        let path = scene.scan_for_layer(layer - 1);
        let t0 = Instant::now();
        tracing::info!(
            layer,
            cells = plan.cells,
            steps = plan.steps,
            dt_s = plan.dt_s,
            "melt stage (native conduction) starts"
        );
        let checkpoint = melt_dir.join("checkpoint.bin");
        let progress = &mut *opts.progress;
        let job = melt::MeltJob {
            scene,
            plan: &plan,
            alpha: &alpha,
            path: &path,
            checkpoint: &checkpoint,
            inputs_hash: &melt_hash,
        };
        let run = melt::run_melt(&job, opts.cancel, &mut |p| progress(layer, p))
            .map_err(|source| PipelineError::Melt { layer, source })?;
        let files = outputs::write_melt_outputs(&melt_dir, scene, &run, alpha.surface_height)
            .map_err(|source| PipelineError::Output { layer, stage: "melt", source })?;
        let summary = run.result.summary.clone();
        tracing::info!(
            layer,
            wall_time_s = summary.wall_time_s,
            cell_updates_per_s = summary.cell_updates_per_s,
            energy_balance_error = summary.energy_balance_error,
            "melt stage done"
        );
        dir.record(StageRecord {
            layer,
            stage: "melt".into(),
            backend: "native".into(),
            inputs_hash: melt_hash,
            outputs: files.iter().map(|f| dir.relative(f)).collect(),
            wall_time_s: t0.elapsed().as_secs_f64(),
            completed_at_unix_s: now(),
            summary: serde_json::to_value(&summary).unwrap_or_default(),
        })?;
        // The checkpoint has served its purpose once the outputs are recorded.
        let _ = std::fs::remove_file(&checkpoint);
        report.melt.push(summary);
        report.stages_run.push(format!("layer-{layer:02}/melt"));
    }
    report.wall_time_s = started.elapsed().as_secs_f64();
    Ok(report)
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// The run directory a scene gets by default: `runs/<scene file stem>`.
pub fn default_out(scene_path: &Path) -> PathBuf {
    let stem = scene_path.file_stem().map_or("run".into(), |s| s.to_string_lossy().to_string());
    PathBuf::from("runs").join(stem)
}
