//! The melt step of a stage: conduction only ([`ThermalSolver`]) or, when
//! the scene names `flow`, the coupled thermal two-phase flow
//! ([`MeltFlow`]). A conduction-only scene allocates no flow field.
//!
//! [`Stepper::advance`] takes one stage step. With flow it is split into as
//! many equal sub-steps as the interface Courant number of the current
//! velocity asks for (`vof.max_courant`), so a fast melt pool shortens the
//! step instead of failing; a velocity or temperature beyond the sane
//! bounds below stops the run with the limit that was broken named. The
//! pipeline and `bench melt` both advance through it.

use super::flow::melt::{MeltFlow, MeltFlowError, MeltFlowStats};
use super::flow::{MeltPhases, MomentumPhases};
use super::thermal::{ImplicitSettings, ImplicitStats, ThermalError, ThermalSolver};
use crate::scene::scan::BeamState;
use crate::scene::schema::TimeScheme;

/// Largest sub-step count per stage step before the run is called unstable.
pub const MAX_SUBSTEPS: u32 = 64;

/// Speed above which the flow is called blown up by default, m/s (sound
/// speed in the gas; melt pools run at 0.1-10 m/s); a scene sets its own
/// with `flow.max_speed` ([`MeltFlow::speed_ceiling`]).
pub const SPEED_CEILING_M_S: f64 = 300.0;

/// Temperature above which the run is called blown up, K (several times the
/// boiling point of any alloy: evaporation, not modelled, would cap it).
pub const TEMPERATURE_CEILING_K: f64 = 5.0e4;

/// Largest relative change of the metal volume in the box a flow run
/// accepts beyond what left through the open top (booked as spatter,
/// [`MeltFlow::metal_left`]); checked at every
/// history row. The native flow conserves it to ~1e-12 in the tests, so
/// this catches metal lost by the interface scheme.
pub const METAL_VOLUME_TOLERANCE: f64 = 1.0e-6;

/// What is wrong with a temperature field: a value that is not finite
/// (`f64::max` would skip a NaN, so the scan counts them) or one above
/// [`TEMPERATURE_CEILING_K`]; `None` when every value is sane.
pub fn temperature_out_of_bounds(t: &[f64]) -> Option<String> {
    let (mut max, mut bad) = (f64::NEG_INFINITY, 0usize);
    for &v in t {
        if v.is_finite() {
            max = max.max(v);
        } else {
            bad += 1;
        }
    }
    if bad > 0 {
        Some(format!("{bad} cells have a temperature that is not finite (NaN or infinite)"))
    } else if max > TEMPERATURE_CEILING_K {
        Some(format!("T = {max:.0} K exceeds the sane bound {TEMPERATURE_CEILING_K} K"))
    } else {
        None
    }
}

/// Why a stepper step failed.
#[derive(Debug, thiserror::Error)]
pub enum StepperError {
    #[error(transparent)]
    Thermal(#[from] ThermalError),
    #[error(transparent)]
    Flow(#[from] MeltFlowError),
    /// A bound broken within the stage step (the stepper's state is then
    /// part-way through it; the caller keeps its own copy of the last good
    /// one).
    #[error("the flow blew up at t = {time_s:e} s: {what}")]
    BlowUp { time_s: f64, what: String },
}

/// The stage's solver (one per stage, so the size difference of the
/// variants costs nothing).
#[allow(clippy::large_enum_variant)]
pub enum Stepper {
    Conduction(ThermalSolver),
    Flow(Box<MeltFlow>),
}

/// What one stage step did (solver statistics for the summary).
#[derive(Debug, Clone, Copy, Default)]
pub struct StepInfo {
    pub implicit: Option<ImplicitStats>,
    pub substeps: u32,
    pub pressure_iterations: usize,
    pub max_speed_m_s: f64,
    /// Cells of the flow's region, summed over the sub-steps.
    pub region_cells: u64,
    /// Wall time of the coupled step's phases, summed over the sub-steps
    /// (zero for conduction only).
    pub phases: MeltPhases,
    /// Wall time of the momentum step's phases, summed over the sub-steps.
    pub momentum: MomentumPhases,
}

impl Stepper {
    /// The energy equation's solver.
    pub fn solver(&self) -> &ThermalSolver {
        match self {
            Stepper::Conduction(s) => s,
            Stepper::Flow(f) => &f.thermal,
        }
    }

    /// Mutable access (resume).
    pub fn solver_mut(&mut self) -> &mut ThermalSolver {
        match self {
            Stepper::Conduction(s) => s,
            Stepper::Flow(f) => &mut f.thermal,
        }
    }

    /// The flow, when on.
    pub fn flow(&self) -> Option<&MeltFlow> {
        match self {
            Stepper::Conduction(_) => None,
            Stepper::Flow(f) => Some(f),
        }
    }

    /// The flow, mutable (resume).
    pub fn flow_mut(&mut self) -> Option<&mut MeltFlow> {
        match self {
            Stepper::Conduction(_) => None,
            Stepper::Flow(f) => Some(f),
        }
    }

    /// Advance one stage step of `dt` with the beam at `beam_at(t)`.
    pub fn advance(
        &mut self,
        scheme: TimeScheme,
        dt: f64,
        beam_at: &dyn Fn(f64) -> BeamState,
        implicit: &ImplicitSettings,
    ) -> Result<StepInfo, StepperError> {
        match self {
            Stepper::Conduction(s) => {
                let beam = beam_at(s.time() + 0.5 * dt);
                let implicit = match scheme {
                    TimeScheme::Explicit => {
                        s.step(dt, &beam)?;
                        None
                    }
                    TimeScheme::Implicit => Some(s.step_implicit(dt, &beam, implicit)?.1),
                };
                Ok(StepInfo { implicit, substeps: 1, ..StepInfo::default() })
            }
            Stepper::Flow(f) => flow_stage_step(f, dt, beam_at),
        }
    }
}

/// One stage step of the coupled flow: the region follows the melt pool,
/// then equal sub-steps within the interface Courant limit, each after the
/// speed check; the speed and the temperature are checked at the end.
fn flow_stage_step(f: &mut MeltFlow, dt: f64, beam_at: &dyn Fn(f64) -> BeamState) -> Result<StepInfo, StepperError> {
    let start = f.thermal.clock();
    // The active region follows the melt pool and unresolved debris goes,
    // once per stage step.
    f.update_region().map_err(MeltFlowError::Flow)?;
    let mut info = StepInfo::default();
    let mut remaining = dt;
    while remaining > 1e-12 * dt {
        let speed = checked_speed(f)?;
        let sub = sub_step(f, speed, remaining, dt, info.substeps)?;
        let beam = beam_at(f.thermal.time() + 0.5 * sub);
        let st = f.step(sub, &beam)?;
        info.add(&st);
        remaining -= sub;
    }
    // One stage step, however many sub-steps it took.
    f.thermal.end_stage_step(start.after(dt));
    // The velocity the last sub-step left is checked here, so a stage step
    // that ends within the bounds hands on a state that is within them.
    checked_speed(f)?;
    if let Some(what) = temperature_out_of_bounds(f.thermal.temperature()) {
        return Err(StepperError::BlowUp { time_s: f.thermal.time(), what });
    }
    Ok(info)
}

/// The flow's largest face speed, or the blow-up that names where it broke
/// the ceiling.
fn checked_speed(f: &MeltFlow) -> Result<f64, StepperError> {
    let (speed, ceiling) = (f.max_speed(), f.speed_ceiling);
    if speed.is_finite() && speed <= ceiling {
        return Ok(speed);
    }
    let at = f.fastest_face(0.0).map_or_else(String::new, |face| format!(" ({face})"));
    let metal = f.fastest_face(0.5).map_or_else(String::new, |face| format!("; fastest in the metal: {face}"));
    Err(StepperError::BlowUp {
        time_s: f.thermal.time(),
        what: format!("|U| = {speed:e} m/s exceeds the sane bound {ceiling} m/s{at}{metal}"),
    })
}

/// The next sub-step: `remaining` split into as many equal parts as keep
/// the interface Courant number at 0.8 of `vof.max_courant` at `speed`
/// (re-checked at every sub-step: the flow can speed up within a stage
/// step); a blow-up when the stage step of `dt` would need more than
/// [`MAX_SUBSTEPS`] (`done` taken so far).
fn sub_step(f: &MeltFlow, speed: f64, remaining: f64, dt: f64, done: u32) -> Result<f64, StepperError> {
    let h = f.thermal.grid().cell_size;
    let limit = f.vof.max_courant;
    let allowed = if speed > 0.0 { 0.8 * limit * h / speed } else { f64::INFINITY };
    let left = (remaining / allowed).ceil().max(1.0);
    if done as f64 + left > MAX_SUBSTEPS as f64 {
        return Err(StepperError::BlowUp {
            time_s: f.thermal.time(),
            what: format!(
                "the advection limit (vof.max_courant {limit}) at |U| = {speed:.3e} m/s needs more than \
                 {MAX_SUBSTEPS} sub-steps of the stage step {dt:e} s"
            ),
        });
    }
    Ok(remaining / left)
}

impl StepInfo {
    /// Book one sub-step of the coupled flow.
    fn add(&mut self, st: &MeltFlowStats) {
        self.substeps += 1;
        self.pressure_iterations += st.flow.pressure_iterations;
        self.max_speed_m_s = self.max_speed_m_s.max(st.flow.max_speed_m_s);
        self.region_cells += st.region_cells as u64;
        self.phases += st.phases;
        self.momentum += st.flow.phases;
    }
}
