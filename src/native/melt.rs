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

use super::flow::active::ActiveRegion;
use super::flow::melt::{MeltFlow, MeltFlowError, MeltFlowStats};
use super::flow::step::FlowTerms;
use super::flow::{FlowError, MeltPhases, MomentumPhases};
use super::state::State;
use super::thermal::{Energy, ImplicitSettings, ImplicitStats, ThermalError, ThermalSolver};
use super::vof::{Scheme, Settings};
use crate::material::flow::FlowLaw;
use crate::mesh::Side;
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

/// The stage's solver: the whole-domain state, the energy operator and,
/// when the scene names `flow`, the flow operators.
pub struct Stepper {
    /// Everything that evolves ([`State`]).
    pub state: State,
    /// The energy equation.
    pub energy: Energy,
    /// The flow, when on.
    pub flow: Option<Box<MeltFlow>>,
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
    /// Conduction only.
    pub fn conduction(thermal: ThermalSolver) -> Stepper {
        Stepper { state: thermal.state, energy: thermal.energy, flow: None }
    }

    /// The coupled flow on `thermal`'s state, a fluid at rest solved on the
    /// whole domain ([`MeltFlow::new`]).
    pub fn with_flow(
        thermal: ThermalSolver,
        law: FlowLaw,
        terms: FlowTerms,
        sides: [Side; 6],
        scheme: Scheme,
        vof: Settings,
    ) -> Result<Stepper, FlowError> {
        let ThermalSolver { mut state, energy } = thermal;
        let flow = MeltFlow::new(&mut state, law, terms, sides, scheme, vof)?;
        Ok(Stepper { state, energy, flow: Some(Box::new(flow)) })
    }

    /// Solve the flow only in the active region ([`MeltFlow::set_active_region`]).
    pub fn set_active_region(&mut self, active: ActiveRegion) -> Result<(), FlowError> {
        match self.flow.as_deref_mut() {
            Some(f) => f.set_active_region(active, &mut self.energy, &mut self.state),
            None => Ok(()),
        }
    }

    /// The flow, when on.
    pub fn flow(&self) -> Option<&MeltFlow> {
        self.flow.as_deref()
    }

    /// The flow, mutable (its settings).
    pub fn flow_mut(&mut self) -> Option<&mut MeltFlow> {
        self.flow.as_deref_mut()
    }

    /// Take up a state restored from a checkpoint: the energy operator
    /// derives its interface geometry from it, the flow its region.
    pub fn resume(&mut self, state: State) -> Result<(), FlowError> {
        self.state = state;
        self.energy.refresh_if_stale(&self.state);
        match self.flow.as_deref_mut() {
            Some(f) => f.resume(&self.state),
            None => Ok(()),
        }
    }

    /// Whether the metal fraction moves (flow or evaporation), so a saved
    /// state must carry it.
    pub fn alpha_moves(&self) -> bool {
        self.flow.is_some() || self.energy.evaporates()
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.state.time()
    }

    /// Stage steps taken.
    pub fn steps(&self) -> u64 {
        self.state.steps()
    }

    /// Relative energy-balance error ([`Energy::balance_error`]).
    pub fn balance_error(&self) -> f64 {
        self.energy.balance_error(&self.state)
    }

    /// Melt fraction per cell ([`Energy::melt_fraction`]).
    pub fn melt_fraction(&self) -> Vec<f64> {
        self.energy.melt_fraction(&self.state)
    }

    /// Kinetic energy of the flow, J (0 without flow).
    pub fn kinetic_energy(&self) -> f64 {
        self.flow().map_or(0.0, |f| f.kinetic_energy(&self.state))
    }

    /// Metal that left the box (spatter, debris), cell volumes (0 without
    /// flow).
    pub fn metal_left(&self) -> f64 {
        self.state.flow.as_ref().map_or(0.0, |f| f.metal_left)
    }

    /// Once per stage step with flow: debris and the active region
    /// ([`MeltFlow::update_region`]); false without flow.
    pub fn update_region(&mut self) -> Result<bool, FlowError> {
        match self.flow.as_deref_mut() {
            Some(f) => f.update_region(&mut self.energy, &mut self.state),
            None => Ok(false),
        }
    }

    /// One coupled step of `dt` with the beam `beam` (mid-step), no
    /// sub-steps and no bound checks (the stage step, [`Stepper::advance`],
    /// is made of these); a conduction step without flow.
    pub fn coupled_step(&mut self, dt: f64, beam: &BeamState) -> Result<MeltFlowStats, MeltFlowError> {
        match self.flow.as_deref_mut() {
            Some(f) => f.step(&mut self.energy, &mut self.state, dt, beam),
            None => {
                let ledger = self.energy.step(&mut self.state, dt, beam)?;
                Ok(MeltFlowStats { ledger, ..MeltFlowStats::default() })
            }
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
        let (state, energy) = (&mut self.state, &mut self.energy);
        match self.flow.as_deref_mut() {
            None => {
                let beam = beam_at(state.time() + 0.5 * dt);
                let implicit = match scheme {
                    TimeScheme::Explicit => {
                        energy.step(state, dt, &beam)?;
                        None
                    }
                    TimeScheme::Implicit => Some(energy.step_implicit(state, dt, &beam, implicit)?.1),
                };
                Ok(StepInfo { implicit, substeps: 1, ..StepInfo::default() })
            }
            Some(f) => flow_stage_step(f, energy, state, dt, beam_at),
        }
    }
}

/// One stage step of the coupled flow: the region follows the melt pool,
/// then equal sub-steps within the interface Courant limit, each after the
/// speed check; the speed and the temperature are checked at the end.
fn flow_stage_step(
    f: &mut MeltFlow,
    energy: &mut Energy,
    state: &mut State,
    dt: f64,
    beam_at: &dyn Fn(f64) -> BeamState,
) -> Result<StepInfo, StepperError> {
    let start = state.clock;
    // The active region follows the melt pool and unresolved debris goes,
    // once per stage step.
    f.update_region(energy, state).map_err(MeltFlowError::Flow)?;
    let mut info = StepInfo::default();
    let mut remaining = dt;
    while remaining > 1e-12 * dt {
        let speed = checked_speed(f, state)?;
        let sub = sub_step(f, state, speed, remaining, dt, info.substeps)?;
        let beam = beam_at(state.time() + 0.5 * sub);
        let st = f.step(energy, state, sub, &beam)?;
        info.add(&st);
        remaining -= sub;
    }
    // One stage step, however many sub-steps it took.
    state.clock = start.after(dt);
    // The velocity the last sub-step left is checked here, so a stage step
    // that ends within the bounds hands on a state that is within them.
    checked_speed(f, state)?;
    if let Some(what) = temperature_out_of_bounds(&state.temperature) {
        return Err(StepperError::BlowUp { time_s: state.time(), what });
    }
    Ok(info)
}

/// The flow's largest face speed, or the blow-up that names where it broke
/// the ceiling.
fn checked_speed(f: &MeltFlow, state: &State) -> Result<f64, StepperError> {
    let (speed, ceiling) = (f.max_speed(), f.speed_ceiling);
    if speed.is_finite() && speed <= ceiling {
        return Ok(speed);
    }
    let at = MeltFlow::fastest_face(state, 0.0).map_or_else(String::new, |face| format!(" ({face})"));
    let metal =
        MeltFlow::fastest_face(state, 0.5).map_or_else(String::new, |face| format!("; fastest in the metal: {face}"));
    Err(StepperError::BlowUp {
        time_s: state.time(),
        what: format!("|U| = {speed:e} m/s exceeds the sane bound {ceiling} m/s{at}{metal}"),
    })
}

/// The next sub-step: `remaining` split into as many equal parts as keep
/// the interface Courant number at 0.8 of `vof.max_courant` at `speed`
/// (re-checked at every sub-step: the flow can speed up within a stage
/// step) and each part within `MeltFlow::max_substep_s`; a blow-up when
/// the stage step of `dt` would need more than [`MAX_SUBSTEPS`] per
/// `max_substep_s` it spans (`done` taken so far).
fn sub_step(f: &MeltFlow, state: &State, speed: f64, remaining: f64, dt: f64, done: u32) -> Result<f64, StepperError> {
    let h = state.grid().cell_size;
    let limit = f.vof.max_courant;
    let allowed = if speed > 0.0 { 0.8 * limit * h / speed } else { f64::INFINITY };
    // Parts of the longest sub-step: a stage step planned as a whole
    // number of them is that many parts, not one more for round-off.
    let spans = |t: f64| if f.max_substep_s.is_finite() { (t / f.max_substep_s - 1e-9).ceil().max(1.0) } else { 1.0 };
    let left = (remaining / allowed).ceil().max(spans(remaining));
    let budget = f64::from(MAX_SUBSTEPS) * spans(dt);
    if done as f64 + left > budget {
        return Err(StepperError::BlowUp {
            time_s: state.time(),
            what: format!(
                "the advection limit (vof.max_courant {limit}) at |U| = {speed:.3e} m/s needs more than \
                 {budget} sub-steps of the stage step {dt:e} s"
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
