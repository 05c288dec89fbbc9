//! `slmsim status RUN_DIR`: what a run in progress or stopped has done,
//! read from its directory alone (the manifest, the scene copy, the melt
//! checkpoint's header, the log): the stages completed, the stage under
//! way and how far it got, the last history row, the time left by the
//! estimate (`pipeline::estimate`, from the cached throughput) and the last
//! error in the log.

use super::deposit::plan_deposit;
use super::estimate::{self, Estimate};
use super::history::HistoryRow;
use super::melt_checkpoint;
use super::plan::Plan;
use super::rundir::Manifest;
use crate::scene::{Scene, SceneError};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Why the status cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum StatusError {
    #[error("{}: {source} (is this a run directory? `slmsim run` writes manifest.json there)", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: not a slmsim manifest: {reason}", path.display())]
    Manifest { path: PathBuf, reason: String },
    #[error("the run's scene copy: {0}")]
    Scene(#[from] SceneError),
}

/// A completed stage.
#[derive(Debug, Clone, Serialize)]
pub struct StageDone {
    pub layer: u32,
    pub stage: String,
    pub backend: String,
    pub wall_time_s: f64,
}

/// The stage the run was in when it stopped, or is in now.
#[derive(Debug, Clone, Serialize)]
pub struct StageUnderWay {
    pub layer: u32,
    pub stage: &'static str,
    /// Simulated time reached (melt stage with a checkpoint), s.
    pub simulated_time_s: Option<f64>,
    /// Simulated end of the stage, s.
    pub end_time_s: Option<f64>,
    pub steps: Option<u64>,
    /// Share of the stage done (simulated time over end time).
    pub fraction_done: Option<f64>,
    /// Wall time of the stage up to its checkpoint, s.
    pub wall_time_s: Option<f64>,
    /// The last history row written to the checkpoint.
    pub last_history_row: Option<HistoryRow>,
}

/// What `status` reports.
#[derive(Debug, Clone, Serialize)]
pub struct RunStatus {
    pub run_dir: PathBuf,
    pub scene_file: String,
    pub title: String,
    /// `complete`, or `incomplete` (running, interrupted or stopped on an error).
    pub state: &'static str,
    pub layers: u32,
    pub stages_done: Vec<StageDone>,
    pub under_way: Option<StageUnderWay>,
    /// Wall time of the completed stages, s.
    pub wall_time_done_s: f64,
    /// Estimated wall time left on this machine, s (`None`: no cached throughput).
    pub estimated_wall_time_left_s: Option<f64>,
    /// The last ERROR line of `slmsim.log`.
    pub last_error: Option<String>,
    /// Seconds since `slmsim.log` was last written.
    pub log_idle_s: Option<f64>,
}

/// The stages of one layer, in order.
fn layer_stages(powder: bool) -> &'static [&'static str] {
    if powder {
        &["deposit", "alpha", "melt", "surface"]
    } else {
        &["alpha", "melt", "surface"]
    }
}

/// Read the status of the run in `dir`.
pub fn status(dir: &Path) -> Result<RunStatus, StatusError> {
    let manifest_path = dir.join("manifest.json");
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| StatusError::Io { path, source }
    };
    let text = std::fs::read_to_string(&manifest_path).map_err(io(&manifest_path))?;
    let manifest: Manifest = serde_json::from_str(&text)
        .map_err(|e| StatusError::Manifest { path: manifest_path.clone(), reason: e.to_string() })?;
    let scene_copy = dir.join("scene.toml");
    let source = std::fs::read_to_string(&scene_copy).map_err(io(&scene_copy))?;
    // Parsed as if at its original place, so relative scan-path files resolve.
    let scene = Scene::from_str_at(&source, Path::new(&manifest.scene_file))
        .or_else(|_| Scene::from_str_at(&source, &scene_copy))?;
    let layers = scene.spec.layers.count;
    let stages = layer_stages(scene.spec.powder.is_some());
    let done = |layer: u32, stage: &str| manifest.stages.iter().any(|r| r.layer == layer && r.stage == stage);
    let next = (1..=layers).flat_map(|l| stages.iter().map(move |s| (l, *s))).find(|(l, s)| !done(*l, s));
    let plan = Plan::new(&scene).ok();
    let under_way = next.map(|(layer, stage)| under_way(dir, layer, stage, plan.as_ref()));
    let stages_done: Vec<StageDone> = manifest
        .stages
        .iter()
        .map(|r| StageDone {
            layer: r.layer,
            stage: r.stage.clone(),
            backend: r.backend.clone(),
            wall_time_s: r.wall_time_s,
        })
        .collect();
    let left = plan.as_ref().and_then(|p| time_left(&scene, p, next, under_way.as_ref()));
    let log = dir.join("slmsim.log");
    Ok(RunStatus {
        run_dir: dir.to_path_buf(),
        scene_file: manifest.scene_file.clone(),
        title: scene.spec.title.clone(),
        state: if next.is_none() { "complete" } else { "incomplete" },
        layers,
        wall_time_done_s: stages_done.iter().map(|s| s.wall_time_s).sum(),
        stages_done,
        under_way,
        estimated_wall_time_left_s: if next.is_none() { Some(0.0) } else { left },
        last_error: last_error(&log),
        log_idle_s: std::fs::metadata(&log)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .map(|d| d.as_secs_f64()),
    })
}

fn under_way(dir: &Path, layer: u32, stage: &'static str, plan: Option<&Plan>) -> StageUnderWay {
    let mut u = StageUnderWay {
        layer,
        stage,
        simulated_time_s: None,
        end_time_s: None,
        steps: None,
        fraction_done: None,
        wall_time_s: None,
        last_history_row: None,
    };
    if stage != "melt" {
        return u;
    }
    u.end_time_s = plan.map(|p| p.end_time_s);
    let checkpoint = dir.join(format!("layer-{layer:02}")).join("melt").join("checkpoint.bin");
    if let Ok(p) = melt_checkpoint::read_progress(&checkpoint) {
        u.simulated_time_s = Some(p.time_s);
        u.steps = Some(p.steps);
        u.wall_time_s = Some(p.wall_time_s);
        u.fraction_done = u.end_time_s.map(|e| (p.time_s / e).clamp(0.0, 1.0));
        u.last_history_row = p.last_row;
    }
    u
}

/// The estimate of the stages not done, the stage under way counted by
/// the share it has left.
fn time_left(
    scene: &Scene,
    plan: &Plan,
    next: Option<(u32, &'static str)>,
    under: Option<&StageUnderWay>,
) -> Option<f64> {
    let (layer, stage) = next?;
    let cache = estimate::cache_path();
    let t = estimate::load_cached(&cache)?;
    let deposit = scene.spec.powder.as_ref().and_then(|_| plan_deposit(scene, &plan.grid, 1).ok());
    let e: Estimate = estimate::estimate(scene, plan, deposit.as_ref(), &t, &cache);
    let stages = layer_stages(scene.spec.powder.is_some());
    let position = stages.iter().position(|s| *s == stage)?;
    let per_layer = |name: &str| e.stages.iter().find(|s| s.stage == name).and_then(|s| s.per_layer_s);
    let share_left = 1.0 - under.and_then(|u| u.fraction_done).unwrap_or(0.0);
    let mut left = per_layer(stage)? * share_left;
    for s in &stages[position + 1..] {
        left += per_layer(s)?;
    }
    let later_layers = f64::from(scene.spec.layers.count - layer);
    for s in stages {
        left += later_layers * per_layer(s)?;
    }
    Some(left)
}

/// The last line of the log that records an error.
fn last_error(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines().rev().find(|l| l.contains(" ERROR ")).map(|l| l.trim().to_string())
}
