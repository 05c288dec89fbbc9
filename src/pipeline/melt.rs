//! The native conduction melt stage as the pipeline runs it: time loop,
//! melt-pool history, checkpoints, cancellation and resume.

use super::artifacts::{AlphaField, ArtifactError, FlowFields, FlowSummary, MeltResult, MeltSummary, PhaseWall};
use super::history::HistoryRow;
use super::melt_checkpoint::{read_checkpoint, resume_point, write_checkpoint, Checkpoint, ResumePoint, Totals};
use super::melt_flow::stepper;
use super::plan::Plan;
use crate::geometry::layer_metrics::height_map;
use crate::geometry::pool::{pool_size, pool_under_beam, track_extents, PoolSize};
use crate::material::thermal::ThermalLaw;
use crate::mesh::Grid;
use crate::native::laser::Beam;
use crate::native::melt::{Stepper, StepperError};
use crate::native::optics::{Absorption, RefractiveIndex, TraceSettings};
use crate::native::state::State;
use crate::native::thermal::{Boundary, SurfaceLosses, ThermalError, ThermalSetup, ThermalSolver};
use crate::scene::scan::{BeamState, ScanPath};
use crate::scene::schema::{AbsorptionModel, PhysicsModel, ThermalBoundarySpec, TimeScheme};
use crate::scene::Scene;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Progress of the time loop, for a progress bar.
#[derive(Debug, Clone, Copy)]
pub struct StepProgress {
    pub step: u64,
    pub steps: u64,
    pub time_s: f64,
}

/// Why the melt stage stopped.
#[derive(Debug, thiserror::Error)]
pub enum MeltError {
    #[error("melt stage, native conduction: {0}")]
    Thermal(#[from] ThermalError),
    #[error("melt stage, native flow setup: {0}")]
    Setup(StepperError),
    /// A step the solver could not take; `kept` says what became of the
    /// last good state and how to go on from it.
    #[error("melt stage, step {step}: {source}; {kept}")]
    Step { step: u64, source: StepperError, kept: String },
    /// A bound broken (velocity, temperature, metal volume); `kept` as for
    /// [`MeltError::Step`].
    #[error("melt stage, step {step}, t = {time_s:e} s: {what}; {kept}")]
    Unbounded { step: u64, time_s: f64, what: String, kept: String },
    #[error("melt stage: interrupted at step {step} (t = {time_s:e} s); checkpoint written, rerun with --resume")]
    Interrupted { step: u64, time_s: f64 },
    #[error("melt stage: {0}")]
    Artifact(#[from] ArtifactError),
    #[error("melt stage, time series: {0}")]
    Series(#[from] super::series::SeriesError),
    #[error("melt stage, {0}")]
    OpenFoam(#[from] crate::engines::openfoam::melt::OpenFoamMeltError),
    #[error(
        "melt stage: time.dt = {dt_s:e} s exceeds the explicit thermal limit {limit_s:e} s of this layer's powder \
         field (cells of little metal next to dense metal); lower time.dt or use dt = \"auto\""
    )]
    TimeStep { dt_s: f64, limit_s: f64 },
}

/// A snapshot of the fields at one instant, for plots.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub time_s: f64,
    pub temperature: Vec<f64>,
    pub laser: [f64; 2],
}

/// Everything the stage produced in memory.
pub struct MeltRun {
    pub result: MeltResult,
    pub history: Vec<HistoryRow>,
    /// Fields at the end of the scan path (before any cool-down).
    pub scan_end: Snapshot,
}

fn thermal_boundary(b: ThermalBoundarySpec) -> Boundary {
    match b {
        ThermalBoundarySpec::Keyword(_) => Boundary::Adiabatic,
        ThermalBoundarySpec::Fixed { fixed_temperature } => Boundary::Fixed(fixed_temperature),
    }
}

/// The thermal solver a scene asks for, on `alpha`, starting from
/// `temperature` (K per cell; `None`: the scene's initial temperature).
pub fn build_solver(
    scene: &Scene,
    alpha: &AlphaField,
    temperature: Option<&[f64]>,
) -> Result<ThermalSolver, ThermalError> {
    let s = &scene.spec;
    let m = &scene.material;
    let p = &s.physics;
    let b = &s.boundary;
    let sides = thermal_boundary(b.sides);
    let setup = ThermalSetup {
        grid: alpha.grid,
        alpha: alpha.alpha.clone(),
        temperature: temperature
            .map_or_else(|| vec![s.domain.initial_temperature; alpha.grid.cells()], <[f64]>::to_vec),
        law: ThermalLaw::new(m, p.has(PhysicsModel::LatentHeat)),
        beam: Beam {
            radius: s.laser.radius,
            absorptivity: s.laser.constant_absorptivity(),
            wavelength: s.laser.wavelength,
            focus_height: s.laser.focus_height.unwrap_or(alpha.surface_height),
            deposition: s.laser.deposition,
        },
        losses: SurfaceLosses {
            emissivity: if p.has(PhysicsModel::Radiation) { m.emissivity } else { 0.0 },
            convection_coefficient: if p.has(PhysicsModel::Convection) { m.convection_coefficient } else { 0.0 },
            ambient_temperature: m.ambient_temperature,
            evaporation: p.has(PhysicsModel::Evaporation).then(|| m.vapour()),
        },
        boundaries: [
            sides.clone(),
            sides.clone(),
            sides.clone(),
            sides,
            thermal_boundary(b.bottom),
            thermal_boundary(b.top),
        ],
    };
    let mut solver = ThermalSolver::new(setup)?;
    if s.laser.absorption == AbsorptionModel::Fresnel {
        let [n, k] = m.refractive_index;
        solver.set_absorption(Absorption::Fresnel {
            index: RefractiveIndex { n, k },
            rays: s.laser.rays as usize,
            settings: TraceSettings { max_bounces: s.laser.max_bounces as usize, ..TraceSettings::default() },
        });
    }
    Ok(solver)
}

/// Melt-pool metrics of the current state: (liquid, mushy), each the hot
/// metal connected to the metal under the beam's spot (radius R0).
pub fn pool_now(state: &State, scene: &Scene, beam: &BeamState, surface: f64) -> (PoolSize, PoolSize) {
    let g = state.grid();
    let m = &scene.material;
    let r0 = scene.spec.laser.radius;
    let (t, a) = (&state.temperature, state.alpha());
    let liquid = pool_under_beam(g, t, a, m.liquidus, beam.position, r0);
    let mushy = pool_under_beam(g, t, a, m.solidus, beam.position, r0);
    (pool_size(liquid, beam.direction, surface), pool_size(mushy, beam.direction, surface))
}

/// The scan path's segments with the beam on, as (from, to).
pub fn lit_segments(path: &ScanPath) -> Vec<([f64; 2], [f64; 2])> {
    path.segments.iter().filter(|s| s.power > 0.0 && s.duration > 0.0).map(|s| (s.from, s.to)).collect()
}

fn history_row(stepper: &Stepper, scene: &Scene, path: &ScanPath, surface: f64, wall: f64) -> HistoryRow {
    let (s, e) = (&stepper.state, &stepper.energy);
    let beam = path.beam_at(s.time());
    let (liq, mushy) = pool_now(s, scene, &beam, surface);
    let l = s.ledger;
    let stored = e.stored_enthalpy_j(s);
    HistoryRow {
        time_s: s.time(),
        laser_x_m: beam.position[0],
        laser_y_m: beam.position[1],
        laser_power_w: beam.power,
        peak_temperature_k: s.temperature.iter().cloned().fold(0.0, f64::max),
        melt_length_m: liq.length_m,
        melt_width_m: liq.width_m,
        melt_depth_m: liq.depth_m,
        mushy_length_m: mushy.length_m,
        mushy_width_m: mushy.width_m,
        mushy_depth_m: mushy.depth_m,
        absorbed_energy_j: l.absorbed_j,
        stored_enthalpy_change_j: stored - s.initial_enthalpy_j,
        latent_enthalpy_j: e.latent_enthalpy_j(s),
        radiated_j: l.radiated_j,
        convected_j: l.convected_j,
        boundary_in_j: l.boundary_in_j,
        evaporated_j: l.evaporated_j,
        evaporated_kg: l.evaporated_kg,
        depression_depth_m: depression_depth(s.grid(), s.alpha(), scene.spec.laser.radius, beam.position, surface),
        energy_balance_error: e.balance_error_at(s, stored),
        step: s.steps() as f64,
        wall_time_s: wall,
    }
}

/// The substrate top `surface` minus the lowest top-surface height
/// (`height_map` at alpha = 1/2, the topmost crossing of each column)
/// among the columns whose centre lies within `radius` of the beam axis at
/// `position`, m; NaN when no column centre is that close (a beam off the
/// box). A depression that bends under an overhang reads as the
/// overhang's top.
fn depression_depth(g: &Grid, alpha: &[f64], radius: f64, position: [f64; 2], surface: f64) -> f64 {
    let map = height_map(g, alpha, 0.5);
    let lowest = (0..g.plane())
        .filter(|&c| {
            let [x, y, _] = g.centre(c % g.nx, c / g.nx, 0);
            (x - position[0]).hypot(y - position[1]) <= radius
        })
        .map(|c| map.heights[c])
        .fold(f64::NAN, f64::min);
    surface - lowest
}

/// The time step and step count of this stage: the plan's, shortened where
/// the stage's real metal fraction (powder, a solidified layer) has cells
/// with less heat capacity per conductance than the flat substrate the plan
/// was derived on. A fixed `time.dt` above that limit is refused.
pub fn stage_time_step(scene: &Scene, plan: &Plan, alpha: &AlphaField) -> Result<(f64, u64), MeltError> {
    if scene.spec.time.scheme != TimeScheme::Explicit || !scene.spec.physics.has(PhysicsModel::Conduction) {
        return Ok((plan.dt_s, plan.steps));
    }
    let limit = super::plan::thermal_limit_of(scene, &alpha.grid, &alpha.alpha);
    if plan.dt_s <= scene.spec.time.safety * limit {
        return Ok((plan.dt_s, plan.steps));
    }
    if let crate::scene::schema::TimeStep::Fixed(dt) = scene.spec.time.dt {
        if dt > limit {
            return Err(MeltError::TimeStep { dt_s: dt, limit_s: limit });
        }
        return Ok((plan.dt_s, plan.steps));
    }
    let steps = (plan.end_time_s / (scene.spec.time.safety * limit)).ceil().max(1.0) as u64;
    tracing::info!(
        plan_dt_s = plan.dt_s,
        dt_s = plan.end_time_s / steps as f64,
        limit_s = limit,
        "the powder field needs a shorter explicit step than the flat substrate"
    );
    Ok((plan.end_time_s / steps as f64, steps))
}

/// The stage step and count with flow: `limits` (in a run the scene's
/// `flow.stage_limits`) of the explicit step `(dt, steps)` from
/// [`stage_time_step`] per stage step when
/// the step is the solver's to choose (explicit, `dt = "auto"`, flow on),
/// but no longer than the plan's `laser_travel` step, so that the active
/// region, re-chosen once per stage step, still follows a fast beam within
/// a fraction of its radius; otherwise `(dt, steps)` as they are. The
/// stage still ends at `plan.end_time_s`.
pub fn flow_stage_step(scene: &Scene, plan: &Plan, (dt, steps): (f64, u64), limits: u64) -> (f64, u64) {
    let s = &scene.spec;
    let auto = !matches!(s.time.dt, crate::scene::schema::TimeStep::Fixed(_));
    if !(auto && s.time.scheme == TimeScheme::Explicit && s.physics.has(PhysicsModel::Flow)) {
        return (dt, steps);
    }
    let end = plan.end_time_s;
    let travel = plan.limits.iter().find(|l| l.applies && l.name == "laser_travel").map(|l| s.time.safety * l.dt_s);
    let by_travel = travel.map_or(1, |t| (end / t - 1e-9).ceil().max(1.0) as u64);
    let stage = steps.div_ceil(limits.max(1)).max(by_travel).clamp(1, steps.max(1));
    (end / stage as f64, stage)
}

/// What one melt stage reads.
pub struct MeltJob<'a> {
    pub scene: &'a Scene,
    pub plan: &'a Plan,
    pub alpha: &'a AlphaField,
    /// This layer's scan path.
    pub path: &'a ScanPath,
    /// Where checkpoints go (and are resumed from).
    pub checkpoint: &'a Path,
    /// Hash of everything the stage reads; a checkpoint of other inputs is ignored.
    pub inputs_hash: &'a str,
    /// Temperature the stage starts from (the previous layer's, new powder
    /// blended in), K per cell; `None`: the scene's initial temperature.
    pub initial_temperature: Option<&'a [f64]>,
    /// Explicit limits a stage step with flow may span
    /// ([`flow_stage_step`]): the scene's `flow.stage_limits` in a run, 1
    /// where the steps must be another solver's (`compare melt`).
    pub stage_limits: u64,
}

/// The first multiple of `every` after `t` (a `t` within `eps` below a
/// multiple counts as on it): when the next history row, checkpoint or
/// time-series frame is due.
pub(super) fn next_multiple(t: f64, every: f64, eps: f64) -> f64 {
    ((t + eps) / every).floor() * every + every
}

/// How the stage steps: the step the scene asks for (after
/// [`stage_time_step`]), the step in use and the stage's step count.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepPlan {
    /// The stage step the scene asked for, s.
    pub scene_dt_s: f64,
    /// The stage step in use, s.
    pub dt_s: f64,
    /// The stage's step count at its end.
    pub steps: u64,
}

/// The stage's steps when it resumes from `resume`. A checkpoint written
/// with the step the scene still asks for goes on exactly as it was going
/// (bit for bit). After the scene's step changed (`time.dt`, `time.safety`
/// or `vof.max_courant`, as after a stop on a bound) the remaining time is
/// split into equal steps no longer than the new one, so the stage still
/// ends at `end_s`.
pub fn resumed_step_plan(end_s: f64, scene: (f64, u64), resume: Option<ResumePoint>) -> StepPlan {
    let (dt, steps) = scene;
    let fresh = StepPlan { scene_dt_s: dt, dt_s: dt, steps };
    let Some(p) = resume else { return fresh };
    let Some(was) = p.step_plan else { return fresh };
    if (was.scene_dt_s - dt).abs() <= 1e-12 * dt {
        return was;
    }
    let left = end_s - p.time_s;
    if left <= 1e-9 * dt {
        return StepPlan { scene_dt_s: dt, dt_s: was.dt_s, steps: p.steps };
    }
    let k = (left / dt - 1e-9).ceil().max(1.0) as u64;
    tracing::info!(
        from_dt_s = was.dt_s,
        dt_s = left / k as f64,
        remaining_steps = k,
        "the scene's step changed since the checkpoint; the stage goes on at the new step"
    );
    StepPlan { scene_dt_s: dt, dt_s: left / k as f64, steps: p.steps + k }
}

/// Run the stage from the start or from the job's checkpoint (if it matches
/// the inputs hash); stops cleanly with a checkpoint when `cancel` is set.
/// A step that fails (a bound broken, a solver that does not converge)
/// leaves the last state that passed every check as the checkpoint.
pub fn run_melt(
    job: &MeltJob,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(StepProgress),
) -> Result<MeltRun, MeltError> {
    let MeltJob { scene, plan, alpha, path, checkpoint, inputs_hash, initial_temperature, stage_limits } = *job;
    let limit_step = stage_time_step(scene, plan, alpha)?;
    let scene_step = flow_stage_step(scene, plan, limit_step, stage_limits);
    let steps = resumed_step_plan(plan.end_time_s, scene_step, resume_point(checkpoint, inputs_hash)?);
    let dt = steps.dt_s;
    // Every coupled sub-step stays within the step the explicit limits allow.
    let sub_limit = limit_step.0.min(dt);
    let stepper =
        stepper(scene, build_solver(scene, alpha, initial_temperature)?, sub_limit).map_err(MeltError::Setup)?;
    let mut lp = StageLoop::new(job, stepper, steps)?;
    let out = &scene.spec.output;
    let eps_t = 1e-9 * dt;
    let next_at = |t: f64, every: f64| next_multiple(t, every, eps_t);
    let mut next_history = next_at(lp.stepper.time(), out.history_interval);
    let mut next_checkpoint = next_at(lp.stepper.time(), out.checkpoint_interval);
    let implicit = crate::native::thermal::ImplicitSettings::default();
    let mut series = (out.vtk_interval > 0.0).then(|| {
        let dir = checkpoint.parent().unwrap_or(Path::new("."));
        super::series::Series::open(dir, out.vtk_interval, lp.stepper.time())
    });
    if let Some(s) = series.as_mut() {
        s.maybe_write(&lp.stepper, lp.stepper.time(), false)?;
    }
    while lp.stepper.steps() < steps.steps {
        let beam = path.beam_at(lp.stepper.time() + 0.5 * dt);
        let step_no = lp.stepper.steps() + 1;
        match lp.stepper.advance(scene.spec.time.scheme, dt, &|t| path.beam_at(t), &implicit) {
            Ok(info) => {
                lp.totals.add(&info);
                lp.phases.add(&info);
            }
            Err(StepperError::BlowUp { time_s, what }) => {
                return Err(lp.stop(step_no, Failure::Bound { time_s, what: format!("the flow blew up: {what}") }))
            }
            Err(source) => return Err(lp.stop(step_no, Failure::Step(source))),
        }
        let t = lp.stepper.time();
        if lp.scan_end.is_none() && t + eps_t >= plan.scan_end_s.min(plan.end_time_s) {
            let temperature = lp.stepper.state.temperature.clone();
            lp.scan_end = Some(Snapshot { time_s: t, temperature, laser: beam.position });
        }
        let last = lp.stepper.steps() == steps.steps;
        let row_due = t + eps_t >= next_history || last;
        let cancelled = cancel.load(Ordering::Relaxed);
        let checkpoint_due = (t + eps_t >= next_checkpoint && !last) || cancelled;
        // The flow is checked after every stage step (its state moves
        // metal); conduction at every history row and before a checkpoint.
        if lp.stepper.flow().is_some() || row_due || checkpoint_due || last {
            if let Err(what) = check_bounds(&lp.stepper, lp.metal_0) {
                return Err(lp.stop(step_no, Failure::Bound { time_s: t, what }));
            }
            if row_due {
                let row = history_row(&lp.stepper, scene, path, alpha.surface_height, lp.wall());
                lp.history.push(row);
                next_history = next_at(t, out.history_interval);
            }
            lp.keep_good();
        }
        if let Some(s) = series.as_mut() {
            if let Err(e) = s.maybe_write(&lp.stepper, t, last) {
                lp.write_good();
                return Err(e.into());
            }
        }
        // The last step's checkpoint keeps the finished stage should its
        // outputs fail to be written (a full disk).
        if checkpoint_due || last {
            lp.write(&lp.good, lp.good_totals)?;
            next_checkpoint = next_at(t, out.checkpoint_interval);
            tracing::info!("checkpoint at step {} (t = {:e} s)", lp.good.steps(), lp.good.time());
        }
        if cancelled {
            return Err(MeltError::Interrupted { step: lp.stepper.steps(), time_s: t });
        }
        let step = lp.stepper.steps();
        if step % 25 == 0 || last {
            progress(StepProgress { step, steps: steps.steps, time_s: t });
        }
    }
    let ends = StageEnd {
        wall_time_s: lp.wall(),
        dt,
        metal_0: lp.metal_0,
        scheme: scene.spec.time.scheme,
        totals: lp.totals,
        phases: lp.phases,
    };
    let mut run = finish(scene, path, alpha.surface_height, &lp.stepper, lp.history, lp.scan_end, &ends);
    if let Some(s) = &series {
        tracing::info!(
            frames = s.stats.frames,
            bytes = s.stats.bytes,
            write_time_s = s.stats.write_time_s,
            "time series {}",
            s.pvd().display()
        );
        run.result.summary.series = Some(s.stats);
    }
    Ok(run)
}

/// How a stage step failed.
enum Failure {
    /// A bound broken (what, and when).
    Bound { time_s: f64, what: String },
    /// The solver's own error.
    Step(StepperError),
}

/// What the time loop carries from step to step.
struct StageLoop<'a> {
    job: &'a MeltJob<'a>,
    stepper: Stepper,
    steps: StepPlan,
    history: Vec<HistoryRow>,
    scan_end: Option<Snapshot>,
    totals: Totals,
    /// Wall time per phase since this process started the stage.
    phases: PhaseWall,
    /// The last state that passed every check, and the totals up to it.
    good: State,
    good_totals: Totals,
    wall_before: f64,
    start: Instant,
    /// Metal volume (in cells) the stage started from, resumed or not.
    metal_0: f64,
}

impl<'a> StageLoop<'a> {
    /// The loop at the stage's start or at the job's checkpoint.
    fn new(job: &'a MeltJob<'a>, mut stepper: Stepper, steps: StepPlan) -> Result<StageLoop<'a>, MeltError> {
        let (mut history, mut scan_end, mut wall_before, mut totals) = (Vec::new(), None, 0.0, Totals::default());
        if let Some(r) = read_checkpoint(job.checkpoint, &mut stepper, job.inputs_hash)? {
            tracing::info!("resuming melt stage from step {} (t = {:e} s)", stepper.steps(), stepper.time());
            (history, scan_end, wall_before, totals) = (r.history, r.scan_end, r.wall, r.totals);
        }
        if history.is_empty() {
            history.push(history_row(&stepper, job.scene, job.path, job.alpha.surface_height, 0.0));
        }
        let good = stepper.state.clone();
        Ok(StageLoop {
            job,
            stepper,
            steps,
            history,
            scan_end,
            totals,
            phases: PhaseWall::default(),
            good,
            good_totals: totals,
            wall_before,
            start: Instant::now(),
            metal_0: job.alpha.alpha.iter().sum(),
        })
    }

    /// Wall time of the stage so far (before a resume included), s.
    fn wall(&self) -> f64 {
        self.wall_before + self.start.elapsed().as_secs_f64()
    }

    /// The current state passed every check: keep it.
    fn keep_good(&mut self) {
        self.good.clone_from(&self.stepper.state);
        self.good_totals = self.totals;
    }

    /// Write `state` as the checkpoint.
    fn write(&self, state: &State, totals: Totals) -> Result<(), ArtifactError> {
        write_checkpoint(
            self.job.checkpoint,
            &Checkpoint {
                state,
                alpha_moves: self.stepper.alpha_moves(),
                history: &self.history,
                inputs_hash: self.job.inputs_hash,
                scan_end: self.scan_end.as_ref(),
                wall_time_s: self.wall(),
                step_plan: self.steps,
                totals,
            },
        )
    }

    /// Write the last good state as the checkpoint, saying what became of it.
    fn write_good(&self) -> String {
        let (n, t) = (self.good.steps(), self.good.time());
        match self.write(&self.good, self.good_totals) {
            Ok(()) => format!("the checkpoint holds the last state that passed every check (step {n}, t = {t:e} s)"),
            Err(e) => {
                tracing::warn!("could not write the checkpoint after the failure: {e}");
                format!(
                    "the last state that passed every check (step {n}, t = {t:e} s) could not be written ({e}); \
                     an earlier checkpoint, if any, stays"
                )
            }
        }
    }

    /// The stage stops on a failed step `step`: the last good state goes to
    /// the checkpoint and the error says how to go on from it.
    fn stop(&self, step: u64, failure: Failure) -> MeltError {
        let kept = format!("{}; {}", self.write_good(), self.resume_advice(&failure));
        match failure {
            Failure::Bound { time_s, what } => MeltError::Unbounded { step, time_s, what, kept },
            Failure::Step(source) => MeltError::Step { step, source, kept },
        }
    }

    /// How to go on from the last good state.
    fn resume_advice(&self, failure: &Failure) -> String {
        let spec = &self.job.scene.spec;
        let dt = self.steps.dt_s;
        let mut advice = if self.stepper.flow().is_some() {
            format!(
                "to go on from there, lower time.dt (now {dt:e} s; or time.safety with dt = \"auto\") or \
                 vof.max_courant (now {}) and rerun with --resume",
                spec.vof.max_courant
            )
        } else {
            format!(
                "to go on from there, lower time.dt (now {dt:e} s; or time.safety with dt = \"auto\") and rerun with \
                 --resume"
            )
        };
        let fast = matches!(failure, Failure::Bound { what, .. } if what.contains(" m/s exceeds the sane bound"));
        if fast {
            advice.push_str(&format!(
                "; a speed the melt pool really reaches calls for a wider bound: flow.max_speed (now {} m/s)",
                spec.flow.max_speed
            ));
        }
        let hot = matches!(failure, Failure::Bound { what, .. } if what.contains(" K exceeds the sane bound"));
        if hot && !spec.physics.has(PhysicsModel::Evaporation) {
            advice.push_str(
                "; without evaporation nothing takes the heat of vaporisation and the surface runs away: add \
                 \"evaporation\" to physics.models (that starts the stage over)",
            );
        }
        advice
    }
}

/// The bounds of the state: the temperature of the conduction path, the
/// metal volume of the flow (`metal_0`: the stage's start, cell volumes).
/// Returns what is out of bounds.
fn check_bounds(stepper: &Stepper, metal_0: f64) -> Result<(), String> {
    let s = &stepper.state;
    // The conduction path has no per-step bound (its dt is within the
    // stability limit); a NaN or a runaway temperature still stops the run
    // here, never silently.
    if stepper.flow().is_none() {
        if let Some(what) = crate::native::melt::temperature_out_of_bounds(&s.temperature) {
            return Err(what);
        }
    } else {
        // The flow moves metal: it may not vanish unnoticed. Metal that
        // left through the open top (spatter) or evaporated is booked, not
        // lost.
        let left = stepper.metal_left() + evaporated_volume(stepper);
        let v: f64 = s.alpha().iter().sum();
        let change = (v + left - metal_0) / metal_0.max(f64::MIN_POSITIVE);
        if change.is_nan() || change.abs() > crate::native::melt::METAL_VOLUME_TOLERANCE {
            return Err(format!(
                "the metal volume changed by {change:.3e} relative (bound {:e}), beyond what left through the open \
                 top or evaporated: the interface scheme lost it",
                crate::native::melt::METAL_VOLUME_TOLERANCE
            ));
        }
    }
    Ok(())
}

/// The metal that evaporated so far, cell volumes.
fn evaporated_volume(stepper: &Stepper) -> f64 {
    let s = &stepper.state;
    s.ledger.evaporated_kg / (stepper.energy.law().metal_density * s.grid().cell_volume())
}

/// What the end of the time loop hands to [`finish`].
struct StageEnd {
    wall_time_s: f64,
    dt: f64,
    metal_0: f64,
    scheme: TimeScheme,
    totals: Totals,
    phases: PhaseWall,
}

/// The stage's summary and fields once the time loop is done.
fn finish(
    scene: &Scene,
    path: &ScanPath,
    surface: f64,
    stepper: &Stepper,
    history: Vec<HistoryRow>,
    scan_end: Option<Snapshot>,
    ends: &StageEnd,
) -> MeltRun {
    let flow_on = stepper.flow().is_some();
    let (s, e) = (&stepper.state, &stepper.energy);
    // Every coupled sub-step updates every cell (the energy equation on the
    // whole domain), so a stage step with flow counts its sub-steps.
    let updates = if flow_on { ends.totals.substeps } else { s.steps() };
    let wall_time_s = ends.wall_time_s;
    let t = &ends.totals;
    let m = &scene.material;
    let g = *s.grid();
    let lit = lit_segments(path);
    let track = track_extents(&g, &s.peak, s.alpha(), m.liquidus, &lit, scene.spec.laser.radius);
    let track_size = pool_size(track, path.beam_at(0.0).direction, surface);
    let stored = e.stored_enthalpy_j(s);
    let warnings = physics_warnings(scene, peak_metal_temperature(&s.peak, s.alpha()));
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let summary = MeltSummary {
        warnings,
        series: None,
        steps: s.steps(),
        dt_s: ends.dt,
        end_time_s: s.time(),
        cells: g.cells(),
        wall_time_s,
        cell_updates_per_s: g.cells() as f64 * updates as f64 / wall_time_s.max(1e-12),
        peak_temperature_k: s.peak.iter().cloned().fold(0.0, f64::max),
        max_melt: largest_pool(history.iter().map(HistoryRow::melt)),
        max_mushy: largest_pool(history.iter().map(HistoryRow::mushy)),
        melted_track_width_m: track_size.width_m,
        melted_track_depth_m: track_size.depth_m,
        max_depression_depth_m: history.iter().map(|r| r.depression_depth_m).filter(|d| d.is_finite()).reduce(f64::max),
        ledger: s.ledger,
        evaporated_metal_rel: evaporated_volume(stepper) / ends.metal_0.max(f64::MIN_POSITIVE),
        stored_enthalpy_change_j: stored - s.initial_enthalpy_j,
        energy_balance_error: e.balance_error_at(s, stored),
        time_scheme: match ends.scheme {
            TimeScheme::Explicit => "explicit".into(),
            TimeScheme::Implicit => "implicit".into(),
        },
        newton_iterations: t.newton_iterations,
        cg_iterations: t.cg_iterations,
        flow: flow_on.then(|| FlowSummary {
            substeps: t.substeps,
            pressure_iterations_per_step: t.pressure_iterations as f64 / t.substeps.max(1) as f64,
            max_speed_m_s: t.max_speed_m_s,
            region_fraction_mean: t.region_cells as f64 / (t.substeps.max(1) as f64 * g.cells() as f64),
            region_rebuilds: stepper.flow().map_or(0, |f| f.rebuilds),
            metal_left_rel: stepper.metal_left() / ends.metal_0.max(f64::MIN_POSITIVE),
            debris_removed_rel: s.flow.as_ref().map_or(0.0, |f| f.debris_removed) / ends.metal_0.max(f64::MIN_POSITIVE),
            phase_wall_s: ends.phases,
        }),
    };
    let scan_end = scan_end.unwrap_or_else(|| Snapshot {
        time_s: s.time(),
        temperature: s.temperature.clone(),
        laser: path.beam_at(s.time()).position,
    });
    let flow = s.flow.as_ref().map(|f| FlowFields { velocity: f.cell_velocity(&g), pressure_rgh: f.pressure.clone() });
    let result = MeltResult {
        flow,
        grid: g,
        temperature: s.temperature.clone(),
        peak_temperature: s.peak.clone(),
        alpha: s.alpha().to_vec(),
        summary,
    };
    MeltRun { result, history, scan_end }
}

/// Largest temperature any metal cell (alpha >= 1/2 at the end) reached, K.
pub fn peak_metal_temperature(peak_temperature: &[f64], alpha: &[f64]) -> f64 {
    peak_temperature.iter().zip(alpha).filter(|(_, &a)| a >= 0.5).map(|(&t, _)| t).fold(f64::NEG_INFINITY, f64::max)
}

/// The physics warnings of a finished melt stage: metal that passed the
/// boiling temperature with `evaporation` off, naming the term to turn on
/// (without it nothing takes the latent heat of vaporisation, so the
/// surface heats far beyond boiling).
pub fn physics_warnings(scene: &Scene, peak_metal_k: f64) -> Vec<String> {
    let mut out = Vec::new();
    let boiling = scene.material.boiling_temperature;
    if peak_metal_k > boiling && !scene.spec.physics.has(PhysicsModel::Evaporation) {
        out.push(format!(
            "the metal reached {peak_metal_k:.0} K, above its boiling temperature {boiling:.0} K, with evaporation \
             off: nothing takes the heat of vaporisation, so temperatures and pool sizes are too high; add \
             \"evaporation\" to physics.models"
        ));
    }
    out
}

/// Largest length, width and depth over the history rows' pool sizes.
fn largest_pool(sizes: impl Iterator<Item = [f64; 3]>) -> PoolSize {
    sizes.fold(PoolSize::default(), |p, [l, w, d]| PoolSize {
        length_m: p.length_m.max(l),
        width_m: p.width_m.max(w),
        depth_m: p.depth_m.max(d),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(time_s: f64, steps: u64, plan: Option<StepPlan>) -> Option<ResumePoint> {
        Some(ResumePoint { time_s, steps, step_plan: plan })
    }

    /// A plate ending on the face k = 10 with a hole dug to k = 6 in the
    /// columns within 2 cells of (12, 12): 4 cells deep under a beam there
    /// (the height map is exact on cell faces), 0 under a beam elsewhere,
    /// and NaN for a beam off the box.
    #[test]
    fn the_depression_is_the_lowest_surface_within_r0_of_the_beam() {
        let h = 1e-6;
        let g = Grid { nx: 24, ny: 24, nz: 16, cell_size: h };
        let hole = |i: usize, j: usize| (i as f64 - 11.5).hypot(j as f64 - 11.5) <= 2.0;
        let alpha: Vec<f64> = (0..g.cells())
            .map(|c| {
                let (i, j, k) = (c % g.nx, (c / g.nx) % g.ny, c / g.plane());
                let top = if hole(i, j) { 6 } else { 10 };
                if k < top {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let surface = 10.0 * h;
        let under = depression_depth(&g, &alpha, 3.0 * h, [12.0 * h, 12.0 * h], surface);
        assert!((under - 4.0 * h).abs() < 1e-12 * h, "{under:e}");
        let beside = depression_depth(&g, &alpha, 3.0 * h, [4.0 * h, 4.0 * h], surface);
        assert!(beside.abs() < 1e-12 * h, "{beside:e}");
        assert!(depression_depth(&g, &alpha, 3.0 * h, [-1.0, -1.0], surface).is_nan());
    }

    #[test]
    fn a_stage_step_with_flow_spans_four_explicit_limits_when_the_step_is_the_solvers() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/flow-box.toml");
        let text = std::fs::read_to_string(&path).expect("flow-box.toml");
        assert!(text.contains("dt = \"auto\""), "flow-box.toml changed");
        let scene = |t: &str| Scene::from_str_at(t, &path).expect("valid scene");
        let flow_box = scene(&text);
        let plan = Plan::new(&flow_box).expect("plan");
        let end = plan.end_time_s;
        let travel = plan.limits.iter().find(|l| l.name == "laser_travel" && l.applies).expect("a moving beam");
        let travel_steps = (end / (flow_box.spec.time.safety * travel.dt_s) - 1e-9).ceil() as u64;
        // 4 x 1000 limits: 1000 stage steps that end on time, unless the
        // beam's travel asks for more.
        let (dt, steps) = flow_stage_step(&flow_box, &plan, (end / 4000.0, 4000), 4);
        assert_eq!(steps, 1000.max(travel_steps));
        assert!((dt * steps as f64 - end).abs() < 1e-12 * end && dt <= 4.0 * end / 4000.0 * (1.0 + 1e-12));
        // Limits far shorter than the travel step: four per stage step, the
        // count rounded up.
        let many = 4 * travel_steps + 2;
        assert_eq!(flow_stage_step(&flow_box, &plan, (end / many as f64, many), 4).1, travel_steps + 1);
        // Never more stage steps than limits.
        assert_eq!(flow_stage_step(&flow_box, &plan, (end, 1), 4), (end, 1));
        // One limit per stage step, as `compare melt` asks.
        assert_eq!(flow_stage_step(&flow_box, &plan, (end / 4000.0, 4000), 1), (end / 4000.0, 4000));
        // A step the scene fixes, or no flow, keeps its steps.
        let fixed = text.replace("dt = \"auto\"", "dt = 1.0e-7");
        assert_eq!(flow_stage_step(&scene(&fixed), &plan, (1.0e-7, 1000), 4), (1.0e-7, 1000));
        let models = text.lines().find(|l| l.starts_with("models")).expect("a models line");
        let still = text.replace(models, "models = [\"conduction\", \"latent_heat\"]");
        assert!(!scene(&still).spec.physics.has(PhysicsModel::Flow));
        assert_eq!(flow_stage_step(&scene(&still), &plan, (1.0e-7, 1000), 4), (1.0e-7, 1000));
    }

    #[test]
    fn a_resume_at_the_scenes_own_step_goes_on_exactly_as_it_was() {
        let end = 1.0e-4;
        let fresh = resumed_step_plan(end, (1.0e-6, 100), None);
        assert_eq!(fresh, StepPlan { scene_dt_s: 1.0e-6, dt_s: 1.0e-6, steps: 100 });
        // A checkpoint of a stage that was itself resumed at a new step:
        // the same scene keeps that stage's steps, bit for bit.
        let was = StepPlan { scene_dt_s: 1.0e-6, dt_s: 0.97e-6, steps: 103 };
        assert_eq!(resumed_step_plan(end, (1.0e-6, 100), at(4.0e-5, 40, Some(was))), was);
        // One written before the steps were recorded keeps the scene's.
        assert_eq!(resumed_step_plan(end, (1.0e-6, 100), at(4.0e-5, 40, None)), fresh);
    }

    #[test]
    fn a_resume_at_a_smaller_step_splits_the_time_left_and_ends_on_time() {
        let end = 1.0e-4;
        let was = StepPlan { scene_dt_s: 1.0e-6, dt_s: 1.0e-6, steps: 100 };
        let t = 40.0 * 1.0e-6;
        let p = resumed_step_plan(end, (0.3e-6, 334), at(t, 40, Some(was)));
        // 60 us left at no more than 0.3 us: 200 steps of 0.3 us.
        assert_eq!(p.steps, 240);
        assert!((p.dt_s - 0.3e-6).abs() < 1e-18 && p.dt_s <= 0.3e-6 * (1.0 + 1e-12));
        assert!((t + 200.0 * p.dt_s - end).abs() < 1e-12 * end);
        let q = resumed_step_plan(end, (0.7e-6, 143), at(t, 40, Some(was)));
        // 60 / 0.7 = 85.7: 86 equal steps, each below 0.7 us.
        assert_eq!(q.steps, 126);
        assert!(q.dt_s < 0.7e-6 && (t + 86.0 * q.dt_s - end).abs() < 1e-12 * end);
        assert_eq!(q.scene_dt_s, 0.7e-6);
        // A stage already at its end takes no more steps.
        let done = resumed_step_plan(end, (0.3e-6, 334), at(end, 100, Some(was)));
        assert_eq!(done.steps, 100);
    }
}
