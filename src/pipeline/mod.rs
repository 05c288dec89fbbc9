//! The layer loop: stages in order, each reading only the typed output of
//! the one before, each recorded in the run directory's manifest so that an
//! interrupted run resumes where it stopped.

pub mod artifacts;
pub mod deposit;
pub mod deposit_outputs;
pub mod deposit_run;
pub mod melt;
pub mod outputs;
pub mod plan;
pub mod rundir;

use crate::scene::schema::{MeltBackend, PhysicsModel};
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
    #[error("{source}")]
    Deposit {
        layer: u32,
        #[source]
        source: deposit_run::DepositError,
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
            || matches!(self, PipelineError::Deposit { source, .. } if source.is_interrupted())
    }
}

/// A stage of a layer, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Deposit,
    Alpha,
    Melt,
}

/// How to run.
pub struct RunOptions<'a> {
    pub out: PathBuf,
    pub resume: bool,
    /// Set from a signal handler to stop cleanly.
    pub cancel: &'a AtomicBool,
    /// Called as the melt stage advances.
    pub progress: &'a mut dyn FnMut(u32, StepProgress),
    /// Moved as a deposition settles (simulated time, fastest particle).
    pub deposit_bar: Option<indicatif::ProgressBar>,
    /// Stop after this stage of the last layer (`None`: run everything).
    pub until: Option<Stage>,
}

/// What a finished run reports.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub run_dir: PathBuf,
    pub stages_run: Vec<String>,
    pub stages_skipped: Vec<String>,
    pub deposit: Vec<deposit::DepositSummary>,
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
    if s.deposit.blade.is_some() {
        return Err(unsupported(
            "deposit.blade",
            "blade recoating",
            "not built yet; leave deposit.blade out (particles settle from a loose cloud)",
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
        deposit: Vec::new(),
        melt: Vec::new(),
        wall_time_s: 0.0,
    };
    for layer in 1..=scene.spec.layers.count {
        // Stage deposit: a powder layer settled by the DEM backend.
        let deposit_hash = hash_parts(&[version.as_bytes(), b"deposit", scene_hash.as_bytes(), &layer.to_le_bytes()]);
        let bed = if scene.spec.powder.is_some() {
            Some(deposit_stage(scene, &plan, &mut dir, layer, &deposit_hash, &opts, &mut report)?)
        } else {
            None
        };
        let last = layer == scene.spec.layers.count;
        if last && opts.until == Some(Stage::Deposit) {
            break;
        }
        // Stage alpha: the metal fraction of the floor (substrate or STL) plus
        // the particles, exact cut-cell volumes.
        let alpha_hash = hash_parts(&[
            version.as_bytes(),
            b"alpha",
            scene_hash.as_bytes(),
            deposit_hash.as_bytes(),
            &layer.to_le_bytes(),
        ]);
        let alpha_dir = dir.stage_dir(layer, "alpha")?;
        let alpha_file = alpha_dir.join("alpha.bin");
        let alpha = if dir.completed(layer, "alpha", &alpha_hash).is_some() {
            report.stages_skipped.push(format!("layer-{layer:02}/alpha"));
            AlphaField::load(&alpha_file).map_err(|source| PipelineError::Artifact { layer, stage: "alpha", source })?
        } else {
            let t0 = Instant::now();
            let (field, summary) = build_alpha(scene, &plan, layer, bed.as_ref())?;
            field.save(&alpha_file).map_err(|source| PipelineError::Artifact { layer, stage: "alpha", source })?;
            let foam = alpha_dir.join("alpha.metal");
            crate::geometry::alpha::write_openfoam_alpha(&foam, &plan.grid, &field.alpha, "alpha.metal").map_err(
                |e| PipelineError::Output {
                    layer,
                    stage: "alpha",
                    source: outputs::OutputError { path: foam.clone(), reason: e.to_string() },
                },
            )?;
            dir.record(StageRecord {
                layer,
                stage: "alpha".into(),
                backend: "analytic".into(),
                inputs_hash: alpha_hash.clone(),
                outputs: vec![dir.relative(&alpha_file), dir.relative(&foam)],
                wall_time_s: t0.elapsed().as_secs_f64(),
                completed_at_unix_s: now(),
                summary,
            })?;
            report.stages_run.push(format!("layer-{layer:02}/alpha"));
            field
        };
        if last && opts.until == Some(Stage::Alpha) {
            break;
        }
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

/// The deposit stage of one layer (skipped when complete); returns the bed.
fn deposit_stage(
    scene: &Scene,
    plan: &Plan,
    dir: &mut RunDir,
    layer: u32,
    hash: &str,
    opts: &RunOptions,
    report: &mut RunReport,
) -> Result<artifacts::ParticleBed, PipelineError> {
    let stage_dir = dir.stage_dir(layer, "deposit")?;
    let bed_file = stage_dir.join(deposit_outputs::BED_FILE);
    let out_err = |source| PipelineError::Output { layer, stage: "deposit", source };
    if let Some(rec) = dir.completed(layer, "deposit", hash) {
        if let Ok(s) = serde_json::from_value(rec.summary.clone()) {
            report.deposit.push(s);
        }
        report.stages_skipped.push(format!("layer-{layer:02}/deposit"));
        return deposit_outputs::load_bed(&bed_file).map_err(out_err);
    }
    let t0 = Instant::now();
    let dplan = deposit::plan_deposit(scene, &plan.grid, layer)?;
    let backend = scene.spec.deposit_backend_name();
    tracing::info!(
        layer,
        backend,
        particles = dplan.cloud.radii.len(),
        dt_s = dplan.dt_s,
        rayleigh_time_s = dplan.rayleigh_time_s,
        "deposit stage starts"
    );
    let bar = opts.deposit_bar.clone();
    let max_time = scene.spec.deposit.max_time;
    let progress = move |p: crate::engines::liggghts::DepositProgress| {
        if let Some(b) = &bar {
            b.set_length(1000);
            b.set_position(((p.time_s / max_time).clamp(0.0, 1.0) * 1000.0) as u64);
            b.set_message(format!(
                "deposit layer {layer}: t = {:.3e} s, step {}, {} particles, fastest {:.2e} m/s, KE {:.2e} J",
                p.time_s, p.step, p.atoms, p.max_speed, p.kinetic_energy_j
            ));
        }
    };
    let run = deposit_run::run_backend(
        scene,
        &dplan,
        scene.spec.backend.deposit,
        &stage_dir.join("liggghts"),
        opts.cancel,
        progress,
    )
    .map_err(|source| PipelineError::Deposit { layer, source })?;
    let (summary, profile, tops) = deposit_run::summarize(scene, &dplan, &run);
    let bed = run.bed;
    let files = deposit_outputs::write_deposit_outputs(
        &stage_dir,
        &bed,
        &dplan,
        &summary,
        &profile,
        &tops,
        scene.spec.output.plots,
    )
    .map_err(out_err)?;
    tracing::info!(
        layer,
        wall_time_s = summary.wall_time_s,
        packing_fraction = summary.packing_fraction,
        mean_top_height_m = summary.mean_top_height_m,
        "deposit stage done"
    );
    dir.record(StageRecord {
        layer,
        stage: "deposit".into(),
        backend: backend.into(),
        inputs_hash: hash.to_string(),
        outputs: files.iter().map(|f| dir.relative(f)).collect(),
        wall_time_s: t0.elapsed().as_secs_f64(),
        completed_at_unix_s: now(),
        summary: serde_json::to_value(&summary).unwrap_or_default(),
    })?;
    report.deposit.push(summary);
    report.stages_run.push(format!("layer-{layer:02}/deposit"));
    Ok(bed)
}

/// The metal fraction a layer's melt starts from: the floor's solid (the
/// substrate plate or the solid below the STL floor) plus the particles.
fn build_alpha(
    scene: &Scene,
    plan: &Plan,
    layer: u32,
    bed: Option<&artifacts::ParticleBed>,
) -> Result<(AlphaField, serde_json::Value), PipelineError> {
    let grid = plan.grid;
    let thickness = scene.spec.domain.substrate_thickness;
    // The STL floor counts only under a powder (without one the scene is a bare substrate).
    let floor =
        if bed.is_some() { deposit::floor_geometry(scene)? } else { deposit::FloorGeometry::Plate { z: thickness } };
    let (mut alpha, surface_height, floor) = match &floor {
        deposit::FloorGeometry::Mesh { triangles, .. } => {
            let a = crate::geometry::heightfield::solid_below_mesh(&grid, triangles);
            let area = grid.extent()[0] * grid.extent()[1];
            let h = a.iter().sum::<f64>() * grid.cell_volume() / area;
            (a, h, "stl")
        }
        deposit::FloorGeometry::Plate { z } => (crate::geometry::substrate_alpha(&grid, *z), *z, "plate"),
    };
    let floor_metal = alpha.iter().sum::<f64>() * grid.cell_volume();
    let spheres = bed.map(|b| crate::geometry::alpha::add_spheres(&grid, &b.centres, &b.radii, &mut alpha));
    if let Some(r) = &spheres {
        if r.capped_cells > 0 || r.clipped_volume_m3 > 0.0 {
            tracing::warn!(
                layer,
                capped_cells = r.capped_cells,
                capped_volume_m3 = r.capped_volume_m3,
                clipped_volume_m3 = r.clipped_volume_m3,
                "alpha: overlapping metal capped at 1 / particle volume outside the domain"
            );
        }
    }
    let metal: f64 = alpha.iter().sum::<f64>() * grid.cell_volume();
    let summary = serde_json::json!({
        "cells": plan.cells,
        "floor": floor,
        "floor_metal_volume_m3": floor_metal,
        "metal_volume_m3": metal,
        "particles": spheres,
    });
    Ok((AlphaField { grid, alpha, surface_height }, summary))
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// The run directory a scene gets by default: `runs/<scene file stem>`.
pub fn default_out(scene_path: &Path) -> PathBuf {
    let stem = scene_path.file_stem().map_or("run".into(), |s| s.to_string_lossy().to_string());
    PathBuf::from("runs").join(stem)
}
