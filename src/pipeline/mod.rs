//! The layer loop: stages in order, each reading only the typed output of
//! the one before, each recorded in the run directory's manifest so that an
//! interrupted run resumes where it stopped.

pub mod artifacts;
pub mod current;
pub mod deposit;
pub mod deposit_outputs;
pub mod deposit_run;
pub mod estimate;
pub mod history;
pub mod layer_state;
pub mod layers_table;
pub mod melt;
pub mod melt_checkpoint;
pub mod melt_flow;
pub mod melt_openfoam;
pub mod outputs;
pub mod plan;
pub mod recoat;
pub mod rundir;
pub mod series;
pub mod status;
pub mod surface_stage;

use crate::scene::schema::{AbsorptionModel, MeltBackend};
use crate::scene::{Scene, SceneError};
use artifacts::{AlphaField, ArtifactError};
use layer_state::LayerState;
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
    /// The fields the plan needs could not be allocated.
    #[error(
        "stage {stage}: cannot allocate the {} ({bytes} bytes) its fields need ({cells} cells); use larger cells or a \
         smaller domain (mesh.cell_size, domain.size), or free memory",
        plan::human_bytes(*bytes as f64)
    )]
    Memory { stage: &'static str, bytes: usize, cells: usize },
}

impl PipelineError {
    /// Whether the user's input is at fault (exit code 2) rather than the program (1).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            PipelineError::Scene(_)
                | PipelineError::Unsupported { .. }
                | PipelineError::Memory { .. }
                | PipelineError::RunDir(RunDirError::Exists { .. })
        )
    }

    /// The storage fault the run stopped on, when it stopped on one: no
    /// space, no write permission, a file-size or quota limit, a read-only
    /// file system. Read from the `io::Error` in the chain of causes, or
    /// from its "(os error N)" where a cause kept only the message.
    pub fn storage_fault(&self) -> Option<StorageFault> {
        let mut cause: Option<&dyn std::error::Error> = Some(self);
        while let Some(e) = cause {
            if let Some(code) = e.downcast_ref::<std::io::Error>().and_then(std::io::Error::raw_os_error) {
                if let Some(f) = StorageFault::of_os_error(code) {
                    return Some(f);
                }
            }
            cause = e.source();
        }
        let text = self.to_string();
        STORAGE_FAULTS
            .iter()
            .find(|(code, _)| text.contains(&format!("(os error {code})")))
            .map(|&(code, what)| StorageFault { os_error: code, what })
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
    Surface,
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
    /// One entry per finished layer (surface stage), in layer order.
    pub layers: Vec<surface_stage::LayerSummary>,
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
    if let (Some(r), crate::scene::schema::DepositBackend::Liggghts) = (&s.deposit.recoater, s.backend.deposit) {
        let stl_floor = matches!(s.deposit.floor, crate::scene::deposit::FloorSpec::Stl { .. }) || s.layers.count > 1;
        if r.kind == crate::scene::deposit::RecoaterKind::Roller || stl_floor {
            return Err(unsupported(
                "deposit.recoater",
                "a roller, or recoating over an STL floor (any layer after the first), on the LIGGGHTS backend",
                "the LIGGGHTS case writes a blade over the plate only; use deposit = \"native\"",
            ));
        }
    }
    if s.backend.melt == MeltBackend::Openfoam && s.laser.absorption == AbsorptionModel::Fresnel {
        return Err(unsupported(
            "laser.absorption",
            "Fresnel ray-traced absorption on the OpenFOAM melt backend",
            "not built for the OpenFOAM case yet; use melt = \"native\" or absorption = \"constant\"",
        ));
    }
    if s.backend.melt == MeltBackend::Openfoam {
        let g = crate::mesh::Grid::covering(s.domain.size, s.mesh.cell_size);
        if g.nx < 2 || g.ny < 2 || g.nz < 2 {
            return Err(unsupported(
                "backend.melt",
                "the OpenFOAM melt backend on a 2-D grid",
                "laserDTRM and icoReactingMultiphaseInterFoam are 3-D only; give every axis at least 2 cells or use \
                 melt = \"native\"",
            ));
        }
    }
    Ok(())
}

/// The storage faults a run survives (Linux error numbers): what was
/// written before stays valid and `--resume` goes on once they are mended.
const STORAGE_FAULTS: [(i32, &str); 6] = [
    (28, "the disk is full"),
    (122, "the disk quota is exceeded"),
    (27, "a file-size limit was reached"),
    (13, "write permission is missing"),
    (30, "the file system is read-only"),
    (1, "the operation is not permitted"),
];

/// A storage fault ([`PipelineError::storage_fault`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StorageFault {
    /// The OS error number.
    pub os_error: i32,
    /// What it means, in words.
    pub what: &'static str,
}

impl StorageFault {
    fn of_os_error(code: i32) -> Option<StorageFault> {
        STORAGE_FAULTS.iter().find(|(c, _)| *c == code).map(|&(os_error, what)| StorageFault { os_error, what })
    }
}

impl std::fmt::Display for StorageFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: what the run wrote before (the manifest, the complete stages, the last checkpoint) stays valid; \
             free space or restore write access, then rerun with --resume to go on from there",
            self.what
        )
    }
}

/// Reserve (and give back) the memory the plan's fields need before any
/// stage allocates them, so that a machine or a limit (`ulimit -v`, a
/// container) that cannot give it ends in an error naming the stage and the
/// size instead of an abort in the middle of a stage.
fn probe_memory(plan: &Plan) -> Result<(), PipelineError> {
    let refused = PipelineError::Memory { stage: "melt", bytes: plan.memory_bytes, cells: plan.cells };
    let Ok(layout) = std::alloc::Layout::from_size_align(plan.memory_bytes.max(1), 8) else { return Err(refused) };
    // The system allocator itself, not the global one: a binary's global
    // allocator may end the process on a failed allocation (it names the
    // stage), and this one is meant to fail gently.
    // SAFETY: the layout has a non-zero size; the block is freed at once
    // with the same layout and never touched.
    unsafe {
        let p = std::alloc::GlobalAlloc::alloc(&std::alloc::System, layout);
        if p.is_null() {
            return Err(refused);
        }
        std::alloc::GlobalAlloc::dealloc(&std::alloc::System, p, layout);
    }
    Ok(())
}

/// Run every stage of every layer: deposit on the previous layer's surface,
/// alpha from the new particles plus the solidified metal, melt from the
/// previous layer's temperature, surface (consolidate, reconstruct,
/// measure, dwell) handing the state to the next layer.
pub fn run_scene(scene: &Scene, mut opts: RunOptions) -> Result<RunReport, PipelineError> {
    check_supported(scene)?;
    let plan = Plan::new(scene)?;
    probe_memory(&plan)?;
    let started = Instant::now();
    let version = env!("CARGO_PKG_VERSION");
    // The step controls are left out: a resume at a smaller step keeps
    // what is complete and goes on from the checkpoint.
    let scene_hash = rundir::scene_inputs_hash(&scene.source);
    let mut dir = RunDir::open(&opts.out, &scene.path, &scene_hash, opts.resume)?;
    let copy = opts.out.join("scene.toml");
    if opts.resume {
        warn_changed_step_controls(&copy, &scene.source);
    }
    rundir::write_atomic(&copy, scene.source.as_bytes())?;
    let mut report = RunReport {
        run_dir: opts.out.clone(),
        stages_run: Vec::new(),
        stages_skipped: Vec::new(),
        deposit: Vec::new(),
        melt: Vec::new(),
        layers: Vec::new(),
        wall_time_s: 0.0,
    };
    let count = scene.spec.layers.count;
    // Hash of what the previous layer handed over ("" for the first layer).
    let mut previous: Option<(LayerState, String)> = None;
    for layer in 1..=count {
        let last = layer == count;
        let prev_hash = previous.as_ref().map_or(String::new(), |(_, h)| h.clone());
        let chain = |stage: &[u8], extra: &[u8]| {
            hash_parts(&[
                version.as_bytes(),
                stage,
                scene_hash.as_bytes(),
                &layer.to_le_bytes(),
                prev_hash.as_bytes(),
                extra,
            ])
        };
        // Stage deposit: a powder layer settled by the DEM backend, on the
        // floor (layer 1) or on the previous layer's solidified surface.
        let deposit_hash = chain(b"deposit", b"");
        current::enter(layer, Stage::Deposit);
        let (bed, bed_hash) = if scene.spec.powder.is_some() {
            let prev = previous.as_ref().map(|(s, _)| s);
            let (bed, h) = deposit_stage(scene, &plan, &mut dir, layer, &deposit_hash, prev, &opts, &mut report)?;
            (Some(bed), h)
        } else {
            (None, String::new())
        };
        if last && opts.until == Some(Stage::Deposit) {
            break;
        }
        // Stage alpha: the metal fraction of the solid below (substrate, STL
        // floor or the previous layer's metal) plus the particles, exact
        // cut-cell volumes.
        let alpha_hash = chain(b"alpha", bed_hash.as_bytes());
        current::enter(layer, Stage::Alpha);
        let prev = previous.as_ref().map(|(s, _)| s);
        let (alpha, alpha_product) =
            alpha_stage(scene, &plan, &mut dir, layer, &alpha_hash, bed.as_ref(), prev, &mut report)?;
        if last && opts.until == Some(Stage::Alpha) {
            break;
        }
        // Stage melt: from the previous layer's temperature, new powder mixed in.
        let melt_hash = chain(b"melt", alpha_product.as_bytes());
        current::enter(layer, Stage::Melt);
        let initial_t = prev.map(|p| {
            layer_state::blend_new_powder(&p.alpha, &p.temperature, &alpha.alpha, scene.spec.domain.initial_temperature)
        });
        let path = scene.scan_for_layer(layer - 1);
        let (melt, melt_product) = melt_stage(
            scene,
            &plan,
            &mut dir,
            layer,
            &melt_hash,
            &alpha,
            &path,
            initial_t.as_deref(),
            &mut opts,
            &mut report,
        )?;
        if last && opts.until == Some(Stage::Melt) {
            break;
        }
        // Stage surface: consolidate, reconstruct, measure, dwell; hand over.
        let surface_hash = chain(b"surface", melt_product.as_bytes());
        current::enter(layer, Stage::Surface);
        let job = surface_stage::SurfaceJob {
            scene,
            plan: &plan,
            layer,
            last,
            melt: &melt,
            alpha: &alpha,
            bed: bed.as_ref(),
            path: &path,
        };
        let (state, state_hash) = surface_stage::run(&job, &mut dir, &surface_hash, &mut report)?;
        layers_table::write(&dir.root, &report.layers, scene.spec.output.plots)
            .map_err(|source| PipelineError::Output { layer, stage: "surface", source })?;
        previous = Some((state, state_hash));
    }
    current::leave();
    report.wall_time_s = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Say which step controls differ from those of the run being resumed
/// (its `scene.toml` copy at `copy`).
fn warn_changed_step_controls(copy: &Path, source: &str) {
    let Ok(before) = std::fs::read_to_string(copy) else { return };
    let now = rundir::step_controls(source);
    for ((key, was), (_, is)) in rundir::step_controls(&before).into_iter().zip(now) {
        if was != is {
            let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "(default)".into());
            tracing::warn!(
                "{key} changed since the run started ({} -> {}): complete stages keep their results; the melt stage \
                 in progress goes on from its checkpoint at the new step (a new run directory redoes them all)",
                show(&was),
                show(&is)
            );
        }
    }
}

/// The hash a completed stage recorded for its output file ending in `name`
/// (the content the next stage builds on).
fn product_hash(rec: &StageRecord, name: &str) -> String {
    rec.outputs
        .iter()
        .zip(&rec.output_hashes)
        .find(|(o, _)| o.ends_with(name))
        .map_or_else(|| rec.inputs_hash.clone(), |(_, h)| h.clone())
}

/// The alpha stage of one layer (skipped when complete).
#[allow(clippy::too_many_arguments)]
fn alpha_stage(
    scene: &Scene,
    plan: &Plan,
    dir: &mut RunDir,
    layer: u32,
    hash: &str,
    bed: Option<&artifacts::ParticleBed>,
    previous: Option<&LayerState>,
    report: &mut RunReport,
) -> Result<(AlphaField, String), PipelineError> {
    let alpha_dir = dir.stage_dir(layer, "alpha")?;
    let alpha_file = alpha_dir.join("alpha.bin");
    let art = |source| PipelineError::Artifact { layer, stage: "alpha", source };
    if let Some(rec) = dir.completed(layer, "alpha", hash) {
        let product = product_hash(rec, "alpha.bin");
        report.stages_skipped.push(format!("layer-{layer:02}/alpha"));
        return Ok((AlphaField::load(&alpha_file).map_err(art)?, product));
    }
    let t0 = Instant::now();
    let (field, summary) = build_alpha(scene, plan, layer, bed, previous)?;
    field.save(&alpha_file).map_err(art)?;
    let foam = alpha_dir.join("alpha.metal");
    crate::geometry::alpha::write_openfoam_alpha(&foam, &plan.grid, &field.alpha, "alpha.metal").map_err(|e| {
        PipelineError::Output {
            layer,
            stage: "alpha",
            source: outputs::OutputError { path: foam.clone(), reason: e.to_string() },
        }
    })?;
    let outputs = vec![dir.relative(&alpha_file), dir.relative(&foam)];
    let rec = StageRecord::finished(layer, "alpha", "analytic", hash, outputs, t0.elapsed().as_secs_f64(), summary);
    let product = product_hash(dir.record(rec)?, "alpha.bin");
    report.stages_run.push(format!("layer-{layer:02}/alpha"));
    Ok((field, product))
}

/// The melt stage of one layer (skipped when complete; resumed from its
/// checkpoint when interrupted).
#[allow(clippy::too_many_arguments)]
fn melt_stage(
    scene: &Scene,
    plan: &Plan,
    dir: &mut RunDir,
    layer: u32,
    hash: &str,
    alpha: &AlphaField,
    path: &crate::scene::scan::ScanPath,
    initial_temperature: Option<&[f64]>,
    opts: &mut RunOptions,
    report: &mut RunReport,
) -> Result<(artifacts::MeltState, String), PipelineError> {
    let melt_dir = dir.stage_dir(layer, "melt")?;
    let state_file = melt_dir.join("state.bin");
    let art = |source| PipelineError::Artifact { layer, stage: "melt", source };
    if let Some(rec) = dir.completed(layer, "melt", hash) {
        if let Ok(s) = serde_json::from_value(rec.summary.clone()) {
            report.melt.push(s);
        }
        let product = product_hash(rec, "state.bin");
        report.stages_skipped.push(format!("layer-{layer:02}/melt"));
        return Ok((artifacts::MeltState::load(&state_file).map_err(art)?, product));
    }
    let t0 = Instant::now();
    let solver = if plan.vof_scheme.is_some() { "native flow" } else { "native conduction" };
    tracing::info!(layer, cells = plan.cells, steps = plan.steps, dt_s = plan.dt_s, solver, "melt stage starts");
    let checkpoint = melt_dir.join("checkpoint.bin");
    let openfoam = scene.spec.backend.melt == MeltBackend::Openfoam;
    let run = if openfoam {
        let dir = melt_dir.join("openfoam");
        let run = melt_openfoam::run_openfoam_melt(
            scene,
            plan,
            alpha,
            path,
            initial_temperature,
            &dir,
            opts.cancel,
            opts.deposit_bar.clone(),
        )
        .map_err(|source| PipelineError::Melt { layer, source })?;
        let s = &run.result.summary;
        (opts.progress)(layer, StepProgress { step: s.steps, steps: s.steps, time_s: s.end_time_s });
        run
    } else {
        let job = melt::MeltJob {
            scene,
            plan,
            alpha,
            path,
            checkpoint: &checkpoint,
            inputs_hash: hash,
            initial_temperature,
            stage_limits: u64::from(scene.spec.flow.stage_limits),
        };
        let progress = &mut *opts.progress;
        melt::run_melt(&job, opts.cancel, &mut |p| progress(layer, p))
            .map_err(|source| PipelineError::Melt { layer, source })?
    };
    let files = outputs::write_melt_outputs(&melt_dir, scene, &run, alpha.surface_height, path)
        .map_err(|source| PipelineError::Output { layer, stage: "melt", source })?;
    let summary = run.result.summary.clone();
    tracing::info!(
        layer,
        wall_time_s = summary.wall_time_s,
        cell_updates_per_s = summary.cell_updates_per_s,
        energy_balance_error = summary.energy_balance_error,
        "melt stage done"
    );
    let rec = StageRecord::finished(
        layer,
        "melt",
        if openfoam { "openfoam" } else { "native" },
        hash,
        files.iter().map(|f| dir.relative(f)).collect(),
        t0.elapsed().as_secs_f64(),
        serde_json::to_value(&summary).unwrap_or_default(),
    );
    let product = product_hash(dir.record(rec)?, "state.bin");
    // The checkpoint has served its purpose once the outputs are recorded.
    let _ = std::fs::remove_file(&checkpoint);
    report.melt.push(summary);
    report.stages_run.push(format!("layer-{layer:02}/melt"));
    let r = run.result;
    Ok((
        artifacts::MeltState {
            grid: r.grid,
            temperature: r.temperature,
            peak_temperature: r.peak_temperature,
            alpha: r.alpha,
        },
        product,
    ))
}

/// The deposit stage of one layer (skipped when complete); returns the bed.
#[allow(clippy::too_many_arguments)]
fn deposit_stage(
    scene: &Scene,
    plan: &Plan,
    dir: &mut RunDir,
    layer: u32,
    hash: &str,
    previous: Option<&LayerState>,
    opts: &RunOptions,
    report: &mut RunReport,
) -> Result<(artifacts::ParticleBed, String), PipelineError> {
    let stage_dir = dir.stage_dir(layer, "deposit")?;
    let bed_file = stage_dir.join(deposit_outputs::BED_FILE);
    let out_err = |source| PipelineError::Output { layer, stage: "deposit", source };
    if let Some(rec) = dir.completed(layer, "deposit", hash) {
        if let Ok(s) = serde_json::from_value(rec.summary.clone()) {
            report.deposit.push(s);
        }
        let product = product_hash(rec, deposit_outputs::BED_FILE);
        report.stages_skipped.push(format!("layer-{layer:02}/deposit"));
        return Ok((deposit_outputs::load_bed(&bed_file).map_err(out_err)?, product));
    }
    let t0 = Instant::now();
    let dplan = match previous {
        None => deposit::plan_deposit(scene, &plan.grid, layer)?,
        Some(p) => deposit::plan_deposit_on(scene, &plan.grid, layer, p.floor.clone(), p.gap_volume_m3)?,
    };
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
    let rec = StageRecord::finished(
        layer,
        "deposit",
        backend,
        hash,
        files.iter().map(|f| dir.relative(f)).collect(),
        t0.elapsed().as_secs_f64(),
        serde_json::to_value(&summary).unwrap_or_default(),
    );
    let product = product_hash(dir.record(rec)?, deposit_outputs::BED_FILE);
    report.deposit.push(summary);
    report.stages_run.push(format!("layer-{layer:02}/deposit"));
    Ok((bed, product))
}

/// The metal fraction a layer's melt starts from: the floor's solid (the
/// substrate plate or the solid below the STL floor) plus the particles.
fn build_alpha(
    scene: &Scene,
    plan: &Plan,
    layer: u32,
    bed: Option<&artifacts::ParticleBed>,
    previous: Option<&LayerState>,
) -> Result<(AlphaField, serde_json::Value), PipelineError> {
    let grid = plan.grid;
    let thickness = scene.spec.domain.substrate_thickness;
    // The STL floor counts only under a powder (without one the scene is a bare substrate).
    let floor =
        if bed.is_some() { deposit::floor_geometry(scene)? } else { deposit::FloorGeometry::Plate { z: thickness } };
    let (mut alpha, surface_height, floor) = match (&floor, previous) {
        (_, Some(p)) => (p.alpha.clone(), p.surface_height, "previous_layer"),
        (deposit::FloorGeometry::Mesh { triangles, .. }, None) => {
            let a = crate::geometry::heightfield::solid_below_mesh(&grid, triangles);
            let area = grid.extent()[0] * grid.extent()[1];
            let h = a.iter().sum::<f64>() * grid.cell_volume() / area;
            (a, h, "stl")
        }
        (deposit::FloorGeometry::Plate { z }, None) => (crate::geometry::substrate_alpha(&grid, *z), *z, "plate"),
    };
    let floor_metal = alpha.iter().sum::<f64>() * grid.cell_volume();
    let spheres = bed.map(|b| crate::geometry::alpha::add_spheres(&grid, &b.centres, &b.radii, &mut alpha));
    if let Some(r) = &spheres {
        // Capping at round-off level (a particle touching the solid) is not worth a warning.
        if r.capped_volume_m3 > 1e-6 * r.particle_volume_m3 || r.clipped_volume_m3 > 0.0 {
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

/// The run directory a scene gets by default: `runs/<scene file stem>`.
pub fn default_out(scene_path: &Path) -> PathBuf {
    let stem = scene_path.file_stem().map_or("run".into(), |s| s.to_string_lossy().to_string());
    PathBuf::from("runs").join(stem)
}
