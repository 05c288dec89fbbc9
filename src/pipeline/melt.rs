//! The native conduction melt stage as the pipeline runs it: time loop,
//! melt-pool history, checkpoints, cancellation and resume.

use super::artifacts::{AlphaField, ArtifactError, FlowFields, FlowSummary, MeltResult, MeltSummary};
use super::history::HistoryRow;
use super::melt_checkpoint::{read_checkpoint, write_checkpoint};
use super::melt_flow::stepper;
use super::plan::Plan;
use crate::geometry::pool::{isotherm_extents, pool_size, PoolSize};
use crate::material::thermal::ThermalLaw;
use crate::native::laser::Beam;
use crate::native::melt::{StepInfo, Stepper};
use crate::native::thermal::{Boundary, SurfaceLosses, ThermalError, ThermalSetup, ThermalSolver};
use crate::scene::scan::ScanPath;
use crate::scene::schema::{PhysicsModel, ThermalBoundarySpec, TimeScheme};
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
    #[error("melt stage, native flow, step {step}: {source}")]
    Flow { step: u64, source: crate::native::melt::StepperError },
    #[error(
        "melt stage, step {step}, t = {time_s:e} s: {what}; the run stopped there (see `slmsim study \
         extremes` for where the model holds)"
    )]
    Unbounded { step: u64, time_s: f64, what: String },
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
            absorptivity: s.laser.absorptivity,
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
    ThermalSolver::new(setup)
}

/// Melt-pool metrics of the current state: (liquid, mushy).
pub fn pool_now(solver: &ThermalSolver, scene: &Scene, direction: [f64; 2], surface: f64) -> (PoolSize, PoolSize) {
    let g = solver.grid();
    let m = &scene.material;
    let liquid = isotherm_extents(g, solver.temperature(), solver.alpha(), m.liquidus);
    let mushy = isotherm_extents(g, solver.temperature(), solver.alpha(), m.solidus);
    (pool_size(liquid, direction, surface), pool_size(mushy, direction, surface))
}

fn history_row(solver: &ThermalSolver, scene: &Scene, path: &ScanPath, surface: f64, wall: f64) -> HistoryRow {
    let beam = path.beam_at(solver.time);
    let (liq, mushy) = pool_now(solver, scene, beam.direction, surface);
    let l = solver.ledger;
    let stored = solver.stored_enthalpy_j();
    HistoryRow {
        time_s: solver.time,
        laser_x_m: beam.position[0],
        laser_y_m: beam.position[1],
        laser_power_w: beam.power,
        peak_temperature_k: solver.temperature().iter().cloned().fold(0.0, f64::max),
        melt_length_m: liq.length_m,
        melt_width_m: liq.width_m,
        melt_depth_m: liq.depth_m,
        mushy_length_m: mushy.length_m,
        mushy_width_m: mushy.width_m,
        mushy_depth_m: mushy.depth_m,
        absorbed_energy_j: l.absorbed_j,
        stored_enthalpy_change_j: stored - solver.initial_enthalpy_j(),
        latent_enthalpy_j: solver.latent_enthalpy_j(),
        radiated_j: l.radiated_j,
        convected_j: l.convected_j,
        boundary_in_j: l.boundary_in_j,
        evaporated_j: l.evaporated_j,
        energy_balance_error: solver.balance_error_at(stored),
        step: solver.steps as f64,
        wall_time_s: wall,
    }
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
}

/// The first multiple of `every` after `t` (a `t` within `eps` below a
/// multiple counts as on it): when the next history row, checkpoint or
/// time-series frame is due.
pub(super) fn next_multiple(t: f64, every: f64, eps: f64) -> f64 {
    ((t + eps) / every).floor() * every + every
}

/// Run the stage from the start or from the job's checkpoint (if it matches
/// the inputs hash); stops cleanly with a checkpoint when `cancel` is set.
pub fn run_melt(
    job: &MeltJob,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(StepProgress),
) -> Result<MeltRun, MeltError> {
    let MeltJob { scene, plan, alpha, path, checkpoint, inputs_hash, initial_temperature } = *job;
    let (dt, steps) = stage_time_step(scene, plan, alpha)?;
    let mut stepper = stepper(scene, build_solver(scene, alpha, initial_temperature)?, dt)
        .map_err(|source| MeltError::Flow { step: 0, source })?;
    let out = &scene.spec.output;
    let surface = alpha.surface_height;
    let mut history = Vec::new();
    let mut scan_end: Option<Snapshot> = None;
    let mut wall_before = 0.0;
    if let Some(r) = read_checkpoint(checkpoint, &mut stepper, inputs_hash)? {
        let solver = stepper.solver();
        tracing::info!("resuming melt stage from step {} (t = {:e} s)", solver.steps, solver.time);
        history = r.history;
        scan_end = r.scan_end;
        wall_before = r.wall;
    }
    let start = Instant::now();
    let wall = |s: &Instant| wall_before + s.elapsed().as_secs_f64();
    if history.is_empty() {
        history.push(history_row(stepper.solver(), scene, path, surface, 0.0));
    }
    let eps_t = 1e-9 * dt;
    let next_at = |t: f64, every: f64| next_multiple(t, every, eps_t);
    let mut next_history = next_at(stepper.solver().time, out.history_interval);
    let mut next_checkpoint = next_at(stepper.solver().time, out.checkpoint_interval);
    let scheme = scene.spec.time.scheme;
    // Metal volume (in cells) the stage started from, resumed or not.
    let metal_0: f64 = alpha.alpha.iter().sum();
    let implicit = crate::native::thermal::ImplicitSettings::default();
    let mut totals = Totals::default();
    let mut series = (out.vtk_interval > 0.0).then(|| {
        let dir = checkpoint.parent().unwrap_or(Path::new("."));
        super::series::Series::open(dir, out.vtk_interval, stepper.solver().time)
    });
    if let Some(s) = series.as_mut() {
        s.maybe_write(&stepper, stepper.solver().time, false)?;
    }
    while stepper.solver().steps < steps {
        let beam = path.beam_at(stepper.solver().time + 0.5 * dt);
        let step_no = stepper.solver().steps + 1;
        let info = match stepper.advance(scheme, dt, &|t| path.beam_at(t), &implicit) {
            Ok(info) => info,
            Err(source) => {
                // Keep what was computed: the last good state (a refused
                // step leaves it untouched) goes to the checkpoint.
                if let Err(e) =
                    write_checkpoint(checkpoint, &stepper, &history, inputs_hash, scan_end.as_ref(), wall(&start))
                {
                    tracing::warn!("could not write the checkpoint after the failure: {e}");
                }
                return Err(match source {
                    crate::native::melt::StepperError::Thermal(e) => MeltError::Thermal(e),
                    source => MeltError::Flow { step: step_no, source },
                });
            }
        };
        totals.add(&info);
        let solver = stepper.solver();
        let t = solver.time;
        if scan_end.is_none() && t + eps_t >= plan.scan_end_s.min(plan.end_time_s) {
            scan_end = Some(Snapshot { time_s: t, temperature: solver.temperature().to_vec(), laser: beam.position });
        }
        let last = solver.steps == steps;
        if t + eps_t >= next_history || last {
            check_bounds(&stepper, metal_0)?;
            history.push(history_row(solver, scene, path, surface, wall(&start)));
            next_history = next_at(t, out.history_interval);
        }
        if let Some(s) = series.as_mut() {
            s.maybe_write(&stepper, t, last)?;
        }
        let cancelled = cancel.load(Ordering::Relaxed);
        if (t + eps_t >= next_checkpoint && !last) || cancelled {
            write_checkpoint(checkpoint, &stepper, &history, inputs_hash, scan_end.as_ref(), wall(&start))?;
            next_checkpoint = next_at(t, out.checkpoint_interval);
            tracing::info!("checkpoint at step {} (t = {:e} s)", stepper.solver().steps, t);
        }
        let solver = stepper.solver();
        if cancelled {
            return Err(MeltError::Interrupted { step: solver.steps, time_s: t });
        }
        if solver.steps % 25 == 0 || last {
            progress(StepProgress { step: solver.steps, steps, time_s: t });
        }
    }
    let ends = StageEnd { wall_time_s: wall(&start), dt, metal_0, scheme, totals };
    let mut run = finish(scene, path, surface, &stepper, history, scan_end, &ends);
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

/// Solver statistics summed over the stage's steps.
#[derive(Debug, Clone, Copy, Default)]
struct Totals {
    newton_iterations: u64,
    cg_iterations: u64,
    pressure_iterations: u64,
    substeps: u64,
    max_speed_m_s: f64,
    region_cells: u64,
}

impl Totals {
    fn add(&mut self, info: &StepInfo) {
        if let Some(st) = info.implicit {
            self.newton_iterations += st.newton_iterations as u64;
            self.cg_iterations += st.cg_iterations as u64;
        }
        self.pressure_iterations += info.pressure_iterations as u64;
        self.substeps += info.substeps as u64;
        self.region_cells += info.region_cells;
        self.max_speed_m_s = self.max_speed_m_s.max(info.max_speed_m_s);
    }
}

/// The bounds checked at every history row: the temperature of the
/// conduction path, the metal volume of the flow (`metal_0`: the stage's
/// start, cell volumes).
fn check_bounds(stepper: &Stepper, metal_0: f64) -> Result<(), MeltError> {
    let solver = stepper.solver();
    // The conduction path has no per-step bound (its dt is within
    // the stability limit); a NaN or a runaway temperature still
    // stops the run here, at every history row, never silently.
    if stepper.flow().is_none() {
        if let Some(what) = crate::native::melt::temperature_out_of_bounds(solver.temperature()) {
            return Err(MeltError::Unbounded { step: solver.steps, time_s: solver.time, what });
        }
    } else {
        // The flow moves metal: it may not vanish unnoticed.
        // Metal that left through the open top (spatter) is booked,
        // not lost.
        let left = stepper.flow().map_or(0.0, |f| f.metal_left);
        let v: f64 = solver.alpha().iter().sum();
        let change = (v + left - metal_0) / metal_0.max(f64::MIN_POSITIVE);
        if change.is_nan() || change.abs() > crate::native::melt::METAL_VOLUME_TOLERANCE {
            let what = format!(
                "the metal volume changed by {change:.3e} relative (bound {:e}), beyond what left through \
                 the open top: the interface scheme lost it",
                crate::native::melt::METAL_VOLUME_TOLERANCE
            );
            return Err(MeltError::Unbounded { step: solver.steps, time_s: solver.time, what });
        }
    }
    Ok(())
}

/// What the end of the time loop hands to [`finish`].
struct StageEnd {
    wall_time_s: f64,
    dt: f64,
    metal_0: f64,
    scheme: TimeScheme,
    totals: Totals,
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
    let solver = stepper.solver();
    let wall_time_s = ends.wall_time_s;
    let t = &ends.totals;
    let m = &scene.material;
    let g = *solver.grid();
    let track = isotherm_extents(&g, solver.peak_temperature(), solver.alpha(), m.liquidus);
    let track_size = pool_size(track, path.beam_at(0.0).direction, surface);
    let stored = solver.stored_enthalpy_j();
    let warnings = physics_warnings(scene, peak_metal_temperature(solver.peak_temperature(), solver.alpha()));
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let summary = MeltSummary {
        warnings,
        series: None,
        steps: solver.steps,
        dt_s: ends.dt,
        end_time_s: solver.time,
        cells: g.cells(),
        wall_time_s,
        cell_updates_per_s: g.cells() as f64 * (solver.steps as f64) / wall_time_s.max(1e-12),
        peak_temperature_k: solver.peak_temperature().iter().cloned().fold(0.0, f64::max),
        max_melt: largest_pool(history.iter().map(HistoryRow::melt)),
        max_mushy: largest_pool(history.iter().map(HistoryRow::mushy)),
        melted_track_width_m: track_size.width_m,
        melted_track_depth_m: track_size.depth_m,
        ledger: solver.ledger,
        stored_enthalpy_change_j: stored - solver.initial_enthalpy_j(),
        energy_balance_error: solver.balance_error_at(stored),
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
            metal_left_rel: stepper.flow().map_or(0.0, |f| f.metal_left) / ends.metal_0.max(f64::MIN_POSITIVE),
            debris_removed_rel: stepper.flow().map_or(0.0, |f| f.debris_removed) / ends.metal_0.max(f64::MIN_POSITIVE),
        }),
    };
    let scan_end = scan_end.unwrap_or_else(|| Snapshot {
        time_s: solver.time,
        temperature: solver.temperature().to_vec(),
        laser: path.beam_at(solver.time).position,
    });
    let flow = stepper.flow().map(|f| FlowFields { velocity: f.cell_velocity(), pressure_rgh: f.pressure_full() });
    let solver = stepper.solver();
    let result = MeltResult {
        flow,
        grid: g,
        temperature: solver.temperature().to_vec(),
        peak_temperature: solver.peak_temperature().to_vec(),
        alpha: solver.alpha().to_vec(),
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
