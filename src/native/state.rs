//! The melt solver's state on the whole domain: the metal fraction, the
//! temperature and its peak, the simulated clock, the energy ledger and,
//! with flow, the face velocities and p_rgh. Everything a checkpoint holds
//! and a resume needs lives here, and nothing else does: the operators
//! (`native::thermal::Energy`, `native::flow::melt::MeltFlow`) keep only
//! settings, work buffers and what they derive from this state, so a copy
//! of a `State` is a complete saved state (the melt stage's last good
//! state is one, docs/design.md#a-stop-on-a-bound-and-the-last-good-state).
//!
//! The metal fraction is read with [`State::alpha`] and changed only
//! through [`State::alpha_mut`], which gives the field a new generation:
//! the energy operator derives its interface geometry (|grad alpha|, the
//! beam's columns, the face conductances) again when the generation it
//! derived them from is not the state's.

use super::clock::Clock;
use crate::mesh::{CellBox, Grid, Layout};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// Source of alpha generations: unique across every state of the process,
/// so an operator never mistakes another state's field for the one it
/// derived its geometry from.
static GENERATIONS: AtomicU64 = AtomicU64::new(1);

fn next_generation() -> u64 {
    GENERATIONS.fetch_add(1, Ordering::Relaxed)
}

/// Energy booked over one step or a whole run, J.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    /// Laser energy put into cells.
    pub absorbed_j: f64,
    /// Radiated away (negative if the surface absorbs from warmer ambient).
    pub radiated_j: f64,
    /// Convected away.
    pub convected_j: f64,
    /// Entered through fixed-temperature box faces.
    pub boundary_in_j: f64,
    /// Carried in by the flow through open box sides (negative: out).
    #[serde(default)]
    pub advected_in_j: f64,
    /// Taken away by evaporation (the heat of vaporisation of the
    /// evaporated metal).
    #[serde(default)]
    pub evaporated_j: f64,
    /// Enthalpy of the unresolved metal fragments removed as spatter
    /// (`Energy::remove_metal`).
    #[serde(default)]
    pub debris_j: f64,
    /// Laser energy that was not absorbed: reflected out of the box or left
    /// in rays past the bounce limit (Fresnel absorption only; not part of
    /// the stored energy).
    #[serde(default)]
    pub escaped_j: f64,
    /// Metal that evaporated and left the metal fraction, kg (the heat
    /// `evaporated_j` took, over L_v).
    #[serde(default)]
    pub evaporated_kg: f64,
    /// Sensible and latent enthalpy the evaporated metal carried off (the
    /// metal's enthalpy at its cell's temperature less that of the gas that
    /// took its place; the heat of vaporisation is `evaporated_j`), J.
    #[serde(default)]
    pub vapour_enthalpy_j: f64,
    /// Evaporated mass the sink found no metal for within two cells (zero
    /// while every evaporating cell has metal within reach), and the shares
    /// below 1e-17 cell volumes, which would leave a metal fraction
    /// unchanged (a cold surface's), kg. With it,
    /// `evaporated_kg + evaporation_unremoved_kg` is `evaporated_j / L_v`
    /// but for the cells whose linearised loss was negative (a cell that
    /// cooled by more than about T^2 / (L_v M / R) in one step gains heat
    /// there, and no metal condenses).
    #[serde(default)]
    pub evaporation_unremoved_kg: f64,
}

impl Ledger {
    /// Both ledgers' terms added.
    pub(crate) fn add(self, o: Ledger) -> Ledger {
        Ledger {
            absorbed_j: self.absorbed_j + o.absorbed_j,
            radiated_j: self.radiated_j + o.radiated_j,
            convected_j: self.convected_j + o.convected_j,
            boundary_in_j: self.boundary_in_j + o.boundary_in_j,
            advected_in_j: self.advected_in_j + o.advected_in_j,
            evaporated_j: self.evaporated_j + o.evaporated_j,
            debris_j: self.debris_j + o.debris_j,
            escaped_j: self.escaped_j + o.escaped_j,
            evaporated_kg: self.evaporated_kg + o.evaporated_kg,
            vapour_enthalpy_j: self.vapour_enthalpy_j + o.vapour_enthalpy_j,
            evaporation_unremoved_kg: self.evaporation_unremoved_kg + o.evaporation_unremoved_kg,
        }
    }

    /// What was booked since `before` (an earlier state of the same ledger).
    pub fn since(self, before: Ledger) -> Ledger {
        Ledger {
            absorbed_j: self.absorbed_j - before.absorbed_j,
            radiated_j: self.radiated_j - before.radiated_j,
            convected_j: self.convected_j - before.convected_j,
            boundary_in_j: self.boundary_in_j - before.boundary_in_j,
            advected_in_j: self.advected_in_j - before.advected_in_j,
            evaporated_j: self.evaporated_j - before.evaporated_j,
            debris_j: self.debris_j - before.debris_j,
            escaped_j: self.escaped_j - before.escaped_j,
            evaporated_kg: self.evaporated_kg - before.evaporated_kg,
            vapour_enthalpy_j: self.vapour_enthalpy_j - before.vapour_enthalpy_j,
            evaporation_unremoved_kg: self.evaporation_unremoved_kg - before.evaporation_unremoved_kg,
        }
    }

    /// Net energy that should now be stored above the initial state, J.
    pub fn net_in_j(&self) -> f64 {
        self.absorbed_j
            - self.radiated_j
            - self.convected_j
            - self.evaporated_j
            - self.vapour_enthalpy_j
            - self.debris_j
            + self.boundary_in_j
            + self.advected_in_j
    }
}

/// The flow's part of the state: face velocities and p_rgh on the whole
/// grid (zero outside the region the flow is solved in), the region, and
/// the metal booked as gone.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlowFields {
    /// The cells the flow is solved in (`None`: nothing flows).
    pub region: Option<CellBox>,
    /// Face velocities normal to x, y, z on the whole grid
    /// ([`Layout::face`] order), m/s.
    pub velocity: [Vec<f64>; 3],
    /// p_rgh per cell on the whole grid, Pa.
    pub pressure: Vec<f64>,
    /// Metal volume that left through the open sides (spatter through the
    /// top) or was removed as unresolved debris, cell volumes: what the box
    /// lost that is not a numerical loss.
    pub metal_left: f64,
    /// Of `metal_left`, the part removed as debris, cell volumes.
    pub debris_removed: f64,
}

impl FlowFields {
    /// A fluid at rest on `grid`, solved in `region`.
    pub fn at_rest(grid: &Grid, region: Option<CellBox>) -> FlowFields {
        let l = Layout::new(grid);
        FlowFields {
            region,
            velocity: std::array::from_fn(|d| vec![0.0; l.faces(d)]),
            pressure: vec![0.0; grid.cells()],
            metal_left: 0.0,
            debris_removed: 0.0,
        }
    }

    /// Cell-centred velocity (the mean of the two faces per axis; zero
    /// outside the region), m/s.
    pub fn cell_velocity(&self, grid: &Grid) -> [Vec<f64>; 3] {
        let l = Layout::new(grid);
        let mut v: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.cells()]);
        for (d, v_d) in v.iter_mut().enumerate().take(l.dims) {
            for q in crate::mesh::layout::positions(l.n) {
                let mut up = q;
                up[d] += 1;
                v_d[l.cell(q)] = 0.5 * (self.velocity[d][l.face(d, q)] + self.velocity[d][l.face(d, up)]);
            }
        }
        v
    }
}

/// The melt solver's whole-domain state.
#[derive(Debug, Clone)]
pub struct State {
    grid: Grid,
    alpha: Vec<f64>,
    alpha_generation: u64,
    /// Temperature per cell, K.
    pub temperature: Vec<f64>,
    /// Highest temperature each cell has reached, K.
    pub peak: Vec<f64>,
    /// Simulated time and steps (advanced by the solvers' steps).
    pub clock: Clock,
    /// Energy booked since the start.
    pub ledger: Ledger,
    /// Stored enthalpy at the start, J (the ledger's reference).
    pub initial_enthalpy_j: f64,
    /// The flow, when on.
    pub flow: Option<FlowFields>,
}

/// Why a state could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} has {got} values for {expected}")]
pub struct StateSizeError {
    pub what: &'static str,
    pub got: usize,
    pub expected: usize,
}

impl State {
    /// The state at the start: `alpha` and `temperature` per cell of
    /// `grid`, the peak at the temperature, the clock at zero, nothing
    /// booked, no flow.
    pub fn new(grid: Grid, alpha: Vec<f64>, temperature: Vec<f64>) -> Result<State, StateSizeError> {
        let n = grid.cells();
        for (what, got) in [("alpha", alpha.len()), ("temperature", temperature.len())] {
            if got != n {
                return Err(StateSizeError { what, got, expected: n });
            }
        }
        Ok(State {
            grid,
            peak: temperature.clone(),
            alpha,
            alpha_generation: next_generation(),
            temperature,
            clock: Clock::default(),
            ledger: Ledger::default(),
            initial_enthalpy_j: 0.0,
            flow: None,
        })
    }

    /// The grid the fields live on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Metal fraction per cell.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// The metal fraction to change; the field takes a new generation.
    pub fn alpha_mut(&mut self) -> &mut [f64] {
        self.alpha_generation = next_generation();
        &mut self.alpha
    }

    /// Replace the metal fraction (a resume); it must have a value per cell.
    pub fn set_alpha(&mut self, alpha: &[f64]) -> Result<(), StateSizeError> {
        if alpha.len() != self.grid.cells() {
            return Err(StateSizeError { what: "alpha", got: alpha.len(), expected: self.grid.cells() });
        }
        self.alpha_mut().copy_from_slice(alpha);
        Ok(())
    }

    /// The generation of the metal fraction: changed by every
    /// [`State::alpha_mut`].
    pub fn alpha_generation(&self) -> u64 {
        self.alpha_generation
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.clock.time()
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.clock.steps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_change_of_alpha_is_a_new_generation_and_a_copy_keeps_it() {
        let g = Grid { nx: 2, ny: 2, nz: 1, cell_size: 1e-6 };
        let mut s = State::new(g, vec![0.5; 4], vec![300.0; 4]).expect("state");
        let first = s.alpha_generation();
        s.alpha_mut()[0] = 1.0;
        assert_ne!(s.alpha_generation(), first);
        let copy = s.clone();
        assert_eq!(copy.alpha_generation(), s.alpha_generation());
        let other = State::new(g, vec![0.5; 4], vec![300.0; 4]).expect("state");
        assert_ne!(other.alpha_generation(), s.alpha_generation());
        assert!(State::new(g, vec![0.5; 3], vec![300.0; 4]).is_err());
        assert!(s.set_alpha(&[0.0; 5]).is_err());
    }
}
