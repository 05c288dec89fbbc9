//! `slmsim bench melt`: cell updates per second of the native full-physics
//! melt step ([`MeltFlow::step`]: interface, energy, curvature, momentum and
//! pressure), with the wall time split by phase.
//!
//! The case: a Ti-6Al-4V substrate (`ti64-paper`, Wang et al. 2018,
//! Appendix A) under gas, walls on the sides and the bottom, an open top
//! (Fig. 1 of the paper), a Gaussian beam moving along +x. A melt pool is
//! put in at the start, a half-ellipsoid under the beam whose temperature
//! falls smoothly from `T_peak` at the centre through the liquidus on the
//! ellipsoid to the ambient far away, so that every term acts from the first
//! step: surface tension on the whole surface, Marangoni and latent heat in
//! and around the pool, Darcy in the mushy rim and the solid, buoyancy
//! everywhere.
//!
//! The time step is the smallest of the explicit limits
//! (docs/physics.md#stability-limits-of-the-time-step): Brackbill's
//! capillary limit, the gas's viscous limit `rho h^2 / (6 mu)` and the
//! conduction limit, times a safety factor of 0.5; the metal
//! viscosity is capped at `0.5 rho_1 h^2 / (6 dt)` so that its explicit
//! step is stable too (the Darcy term holds the solid;
//! docs/physics.md#viscosity-cap).

use super::stream::{triad_bandwidth, STREAM_ELEMENTS, STREAM_REPETITIONS};
use crate::geometry::substrate_alpha;
use crate::material::flow::FlowLaw;
use crate::material::thermal::ThermalLaw;
use crate::material::TI64_PAPER;
use crate::mesh::Grid;
use crate::native::flow::active::ActiveRegion;
use crate::native::flow::melt::MeltFlow;
use crate::native::flow::step::FlowTerms;
use crate::native::flow::{FlowError, Side};
use crate::native::laser::Beam;
use crate::native::melt::{Stepper, StepperError};
use crate::native::stability::{capillary_limit, thermal_limit, viscous_limit};
use crate::native::thermal::{Boundary, ImplicitSettings, SurfaceLosses, ThermalError, ThermalSetup, ThermalSolver};
use crate::native::vof::{Scheme, Settings};
use crate::scene::scan::BeamState;
use crate::scene::schema::{Deposition, TimeScheme};
use serde::Serialize;
use std::time::Instant;

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum MeltBenchError {
    /// A grid edge is too small for the case (substrate, pool and gas).
    #[error("grid {0} x {1} x {2} is too small: at least 16 x 8 x 8 cells")]
    GridTooSmall(usize, usize, usize),
    /// The energy solver would not set up.
    #[error(transparent)]
    Thermal(#[from] ThermalError),
    /// The flow solver would not set up.
    #[error(transparent)]
    Flow(#[from] FlowError),
    /// A step failed.
    #[error("step {step}: {source}")]
    Step {
        /// Which step (warm-up steps included), from 0.
        step: usize,
        /// What failed.
        source: Box<StepperError>,
    },
}

/// What to run.
#[derive(Debug, Clone, Copy)]
pub struct MeltBenchSetup {
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Cell edge, m.
    pub cell_size: f64,
    /// Untimed steps first (page faults, the thread pool, the first
    /// multigrid set-up).
    pub warmup: usize,
    /// Timed steps.
    pub steps: usize,
    /// Laser power, W.
    pub power: f64,
    /// Scan speed along +x, m/s.
    pub speed: f64,
    /// Solve the flow only in the active region ([`ActiveRegion`]) instead
    /// of the whole domain.
    pub active_region: Option<ActiveRegion>,
}

impl Default for MeltBenchSetup {
    /// 160 x 80 x 80 cells (1.02 M) at 2.5 um, 3 warm-up and 10 timed steps,
    /// 200 W at 1 m/s.
    fn default() -> MeltBenchSetup {
        MeltBenchSetup {
            cells: [160, 80, 80],
            cell_size: 2.5e-6,
            warmup: 3,
            steps: 10,
            power: 200.0,
            speed: 1.0,
            active_region: None,
        }
    }
}

/// Seconds spent per phase over the timed steps.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct MeltProfile {
    /// Interface advection (isoAdvector).
    pub interface_s: f64,
    /// Height-function curvature.
    pub curvature_s: f64,
    /// Enthalpy advection and the thermal step (conduction, laser, losses,
    /// latent heat).
    pub thermal_s: f64,
    /// Densities, viscosities, mass fluxes and the momentum predictor.
    pub predictor_s: f64,
    /// Surface tension, Marangoni, gravity, Darcy and the projection
    /// assembly (U**, beta, div U**).
    pub forces_s: f64,
    /// Pressure coefficients (multigrid set-up) and the MGPCG solve.
    pub pressure_s: f64,
    /// Velocity correction, checks and everything else in the step loop.
    pub other_s: f64,
}

/// One phase against the memory-bandwidth bound.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct PhaseTraffic {
    /// Estimated memory traffic per cell and step, B
    /// (docs/performance.md#memory-traffic-per-phase).
    pub bytes_per_cell: f64,
    /// Wall time over the timed steps, s.
    pub time_s: f64,
    /// The traffic divided by the time, GB/s.
    pub achieved_gb_s: f64,
    /// The time the traffic takes at the measured STREAM bandwidth, s.
    pub time_at_stream_s: f64,
    /// `time_s / time_at_stream_s`: how many times slower than the
    /// bandwidth bound the phase runs (1: at the bound).
    pub times_bound: f64,
}

impl PhaseTraffic {
    fn new(bytes_per_cell: f64, time_s: f64, cell_steps: f64, stream_b_s: f64) -> PhaseTraffic {
        let bytes = bytes_per_cell * cell_steps;
        let time_at_stream_s = bytes / stream_b_s;
        PhaseTraffic {
            bytes_per_cell,
            time_s,
            achieved_gb_s: if time_s > 0.0 { bytes / time_s / 1e9 } else { 0.0 },
            time_at_stream_s,
            times_bound: if time_at_stream_s > 0.0 { time_s / time_at_stream_s } else { 0.0 },
        }
    }
}

/// The phases against the bandwidth bound ("other": the velocity
/// correction, the speed and divergence checks and the sub-step
/// bookkeeping).
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct BandwidthProfile {
    pub interface: PhaseTraffic,
    pub curvature: PhaseTraffic,
    pub thermal: PhaseTraffic,
    pub predictor: PhaseTraffic,
    pub forces: PhaseTraffic,
    pub pressure: PhaseTraffic,
    pub other: PhaseTraffic,
}

/// Estimated traffic per cell and step of the phases other than the
/// pressure solve, B, counted pass by pass for this case (whole-domain
/// flow, all terms but recoil, k(T), first-hit deposition) in
/// docs/performance.md#memory-traffic-per-phase: interface, curvature,
/// thermal, predictor, forces, other.
pub const PHASE_BYTES_PER_CELL: [f64; 6] = [251.0, 88.0, 1523.0, 376.0, 544.0, 176.0];

/// What `slmsim bench melt --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct MeltBench {
    pub cells: usize,
    pub steps: usize,
    /// Wall time of the timed steps, s.
    pub wall_time_s: f64,
    pub cell_updates_per_s: f64,
    /// Mean pressure-solver iterations per timed step.
    pub pressure_iterations_per_step: f64,
    /// Rayon threads.
    pub threads: usize,
    pub dt_s: f64,
    /// Largest face speed after the last step, m/s.
    pub max_speed_m_s: f64,
    /// `cell_updates_per_s / threads`.
    pub cell_updates_per_s_per_core: f64,
    pub profile: MeltProfile,
    /// Estimated memory traffic of one cell update, B (the phases of
    /// `bandwidth` summed).
    pub bytes_per_cell_update: f64,
    /// STREAM triad bandwidth of this machine on the same pool, GB/s
    /// ([`super::stream`]).
    pub stream_bandwidth_gb_s: f64,
    /// `cell_updates_per_s_per_core` if every phase ran at the STREAM
    /// bandwidth with its estimated traffic.
    pub bandwidth_bound_cell_updates_per_s_per_core: f64,
    /// Each phase's traffic, time and distance from the bandwidth bound.
    pub bandwidth: BandwidthProfile,
    /// Kinetic energy after the last step, J (a fingerprint of the result:
    /// speed-ups must leave it unchanged to round-off).
    pub kinetic_energy_j: f64,
    /// Cells at or above the liquidus after the last step.
    pub liquid_cells: usize,
    /// Mean share of the cells the flow was solved in (1: whole domain).
    pub region_fraction_mean: f64,
    /// Peak temperature after the last step, K.
    pub peak_temperature_k: f64,
}

/// Build the case and its time step.
fn build(s: &MeltBenchSetup) -> Result<(Stepper, f64, f64), MeltBenchError> {
    let [nx, ny, nz] = s.cells;
    if nx < 16 || ny < 8 || nz < 8 {
        return Err(MeltBenchError::GridTooSmall(nx, ny, nz));
    }
    let m = TI64_PAPER;
    let h = s.cell_size;
    let grid = Grid { nx, ny, nz, cell_size: h };
    // Substrate up to 5/8 of the height, gas above.
    let thickness = (nz * 5 / 8) as f64 * h;
    let alpha = substrate_alpha(&grid, thickness);
    // The pool: half-ellipsoid at the surface, semi-axes 3/8 L_x (x) and
    // 1/4 L_y (y) but at most 60 and 40 um, depth 0.6 of its half-width.
    let centre = [0.35 * nx as f64 * h, 0.5 * ny as f64 * h, thickness];
    let ax = (0.375 * nx as f64 * h).min(60e-6);
    let ay = (0.25 * ny as f64 * h).min(40e-6);
    let az = (0.6 * ay).min(0.5 * thickness);
    let (t_amb, t_peak) = (m.ambient_temperature, m.liquidus + 600.0);
    // T = T_amb + (T_peak - T_amb) exp(-r^2 ln q), q = (T_peak - T_amb) /
    // (T_l - T_amb): T_l on the ellipsoid r = 1.
    let lnq = ((t_peak - t_amb) / (m.liquidus - t_amb)).ln();
    let mut temperature = vec![t_amb; grid.cells()];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let x = [(i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h];
                let r2 = ((x[0] - centre[0]) / ax).powi(2)
                    + ((x[1] - centre[1]) / ay).powi(2)
                    + ((x[2] - centre[2]) / az).powi(2);
                temperature[grid.index(i, j, k)] = t_amb + (t_peak - t_amb) * (-r2 * lnq).exp();
            }
        }
    }
    let law = ThermalLaw::new(&m, true);
    let column = Grid { nx: 3, ny: 3, nz, cell_size: h };
    let dt_thermal = thermal_limit(&column, &substrate_alpha(&column, thickness), &law, t_amb, t_peak, [false; 6]);
    let dt = 0.5
        * capillary_limit(m.density, m.gas.density, m.surface_tension, h)
            .min(viscous_limit(m.gas.density, m.gas.viscosity, h))
            .min(dt_thermal);
    let thermal = ThermalSolver::new(ThermalSetup {
        grid,
        temperature,
        alpha,
        law,
        beam: Beam {
            radius: 35e-6,
            absorptivity: 0.5,
            wavelength: 1.07e-6,
            focus_height: thickness,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: m.emissivity,
            convection_coefficient: m.convection_coefficient,
            ambient_temperature: t_amb,
            evaporation: None,
        },
        boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
    })?;
    let mut flow_law = FlowLaw::new(&m);
    flow_law.viscosity_cap = 0.5 * m.density * h * h / (6.0 * dt);
    let sides = [Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::Wall, Side::Open];
    let mut melt =
        Stepper::with_flow(thermal, flow_law, FlowTerms::all(), sides, Scheme::IsoAdvector, Settings::default())?;
    if let Some(a) = s.active_region {
        melt.set_active_region(a)?;
    }
    Ok((melt, dt, centre[0]))
}

/// The beam at time t: along +x from `x0` on the box's centre line.
fn beam_path(s: &MeltBenchSetup, x0: f64) -> impl Fn(f64) -> BeamState + '_ {
    let y0 = 0.5 * s.cells[1] as f64 * s.cell_size;
    move |t: f64| BeamState { position: [x0 + s.speed * t, y0], power: s.power, direction: [1.0, 0.0], speed: s.speed }
}

/// Run the benchmark.
pub fn melt(s: &MeltBenchSetup) -> Result<MeltBench, MeltBenchError> {
    let (mut stepper, dt, x0) = build(s)?;
    let beam = beam_path(s, x0);
    let implicit = ImplicitSettings::default();
    let advance = |stepper: &mut Stepper, step: usize| {
        stepper
            .advance(TimeScheme::Explicit, dt, &beam, &implicit)
            .map_err(|source| MeltBenchError::Step { step, source: Box::new(source) })
    };
    for step in 0..s.warmup {
        advance(&mut stepper, step)?;
    }
    let mut region_cells = 0u64;
    let mut phase = [0.0; 7];
    let mut iterations = 0usize;
    let mut substeps = 0u64;
    let mut max_speed = 0.0;
    let start = Instant::now();
    for step in s.warmup..s.warmup + s.steps {
        let st = advance(&mut stepper, step)?;
        region_cells += st.region_cells;
        iterations += st.pressure_iterations;
        substeps += u64::from(st.substeps);
        max_speed = st.max_speed_m_s;
        let (p, m) = (st.phases, st.momentum);
        let times = [p.interface_s, p.curvature_s, p.energy_s, m.predictor_s, m.forces_s, m.pressure_s];
        for (acc, v) in phase.iter_mut().zip(times) {
            *acc += v;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    phase[6] = (wall - phase[..6].iter().sum::<f64>()).max(0.0);
    let cells = s.cells[0] * s.cells[1] * s.cells[2];
    let threads = rayon::current_num_threads();
    let rate = cells as f64 * s.steps as f64 / wall;
    let pressure_bytes = stepper.flow().and_then(MeltFlow::flow).map_or(0.0, |f| {
        let (setup, one) = (f.pressure_traffic_bytes(0), f.pressure_traffic_bytes(1));
        substeps as f64 * setup + iterations as f64 * (one - setup)
    });
    let cell_steps = cells as f64 * s.steps as f64;
    let stream = triad_bandwidth(STREAM_ELEMENTS, STREAM_REPETITIONS);
    let traffic = |bytes_per_cell: f64, time_s: f64| PhaseTraffic::new(bytes_per_cell, time_s, cell_steps, stream);
    let [b_interface, b_curvature, b_thermal, b_predictor, b_forces, b_other] = PHASE_BYTES_PER_CELL;
    let bandwidth = BandwidthProfile {
        interface: traffic(b_interface, phase[0]),
        curvature: traffic(b_curvature, phase[1]),
        thermal: traffic(b_thermal, phase[2]),
        predictor: traffic(b_predictor, phase[3]),
        forces: traffic(b_forces, phase[4]),
        pressure: traffic(pressure_bytes / cell_steps.max(1.0), phase[5]),
        other: traffic(b_other, phase[6]),
    };
    let bytes_per_cell_update = PHASE_BYTES_PER_CELL.iter().sum::<f64>() + bandwidth.pressure.bytes_per_cell;
    let liquidus = TI64_PAPER.liquidus;
    let temperature = &stepper.state.temperature;
    let liquid_cells = temperature.iter().filter(|&&t| t >= liquidus).count();
    Ok(MeltBench {
        cells,
        steps: s.steps,
        wall_time_s: wall,
        cell_updates_per_s: rate,
        pressure_iterations_per_step: iterations as f64 / s.steps.max(1) as f64,
        threads,
        dt_s: dt,
        max_speed_m_s: max_speed,
        cell_updates_per_s_per_core: rate / threads as f64,
        bytes_per_cell_update,
        stream_bandwidth_gb_s: stream / 1e9,
        bandwidth_bound_cell_updates_per_s_per_core: stream / bytes_per_cell_update / threads as f64,
        bandwidth,
        profile: MeltProfile {
            interface_s: phase[0],
            curvature_s: phase[1],
            thermal_s: phase[2],
            predictor_s: phase[3],
            forces_s: phase[4],
            pressure_s: phase[5],
            other_s: phase[6],
        },
        kinetic_energy_j: stepper.kinetic_energy(),
        liquid_cells,
        region_fraction_mean: region_cells as f64 / (cells * s.steps.max(1)) as f64,
        peak_temperature_k: temperature.iter().cloned().fold(0.0, f64::max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The state after `steps` coupled steps of the benchmark case on a
    /// pool of `threads`: T, alpha, the face velocities and p_rgh on the
    /// whole grid.
    fn state_after(setup: &MeltBenchSetup, threads: usize) -> Vec<Vec<f64>> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool");
        pool.install(|| {
            let (mut stepper, dt, x0) = build(setup).expect("the case builds");
            let beam = beam_path(setup, x0);
            for _ in 0..setup.steps {
                stepper.advance(TimeScheme::Explicit, dt, &beam, &ImplicitSettings::default()).expect("a step");
            }
            let s = &stepper.state;
            let flow = s.flow.as_ref().expect("the flow is on");
            let mut out = vec![s.temperature.clone(), s.alpha().to_vec()];
            out.extend(flow.velocity.iter().cloned());
            out.push(flow.pressure.clone());
            out
        })
    }

    #[test]
    fn the_coupled_step_gives_the_same_bits_on_any_thread_count() {
        // Every parallel pass of the step (the pressure sweeps by slab of
        // planes, the isoAdvector and enthalpy-advection passes by plane,
        // the deterministic sums) must leave the values a serial run gives:
        // 48 x 24 x 24 cells put the fine pressure level above the parallel
        // threshold, and the active region exercises the advection's
        // touched box.
        for active_region in [None, Some(ActiveRegion::default())] {
            let setup = MeltBenchSetup { cells: [48, 24, 24], steps: 3, active_region, ..MeltBenchSetup::default() };
            let serial = state_after(&setup, 1);
            for threads in [2, 3] {
                let parallel = state_after(&setup, threads);
                for (f, (a, b)) in serial.iter().zip(&parallel).enumerate() {
                    assert!(a == b, "field {f} differs on {threads} threads (active region {active_region:?})");
                }
            }
        }
    }
}
