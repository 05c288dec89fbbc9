//! Evaporated metal leaves the metal fraction: the interface sink of the
//! Hertz-Knudsen-Langmuir flux ([`crate::material::vapour`];
//! docs/physics.md#evaporated-mass-leaves-the-metal).
//!
//! The energy step takes `dt V |grad alpha| (q_e(T^n) + q_e'(T^n) (T^{n+1} -
//! T^n))` from each surface cell as evaporation. The metal that heat
//! vaporised, that energy over L_v, leaves the metal fraction at the end of
//! the step: `d alpha = -m |grad alpha| dt / rho`, the sink of
//! `d alpha/dt + div(alpha U) = -m |grad alpha| / rho` (as in the VOF
//! evaporation models of Hardt & Wondra 2008, J. Comput. Phys. 227:5871,
//! and Khairallah et al. 2016, Acta Mater. 108:36). The cell keeps its
//! temperature; the gas that takes the metal's place brings its own
//! enthalpy, and the difference is booked as [`Ledger::vapour_enthalpy_j`],
//! so the energy balance still closes to round-off.
//!
//! `|grad alpha|` spreads a sharp interface over about three cells: the
//! partly filled cell and its full and empty neighbours. Taking the sink
//! from each of them would leave gas under metal (a full cell below the
//! interface losing metal) and could not take it from an empty one. So each
//! cell's share goes to the cell that holds the interface
//! ([`SinkTarget`]), and only what that cell lacks comes from the cell
//! itself; what neither holds is booked as
//! [`Ledger::evaporation_unremoved_kg`]. On a flat interface the sink is
//! then exactly `m / rho` of height per unit time. The cells are visited
//! serially in index order, so the result does not depend on the thread
//! count.

use super::{Energy, Ledger};
use crate::mesh::CellBox;
use crate::native::state::State;
use rayon::prelude::*;

/// Metal fractions at or below this count as empty when the cell that
/// holds the interface is chosen.
const EMPTY: f64 = 1e-9;

/// Cell volumes of metal below which a cell's share of the sink is not
/// taken: under half an ulp of a metal fraction of 1/4, so removing it
/// would leave the fraction unchanged.
const NEGLIGIBLE: f64 = 1e-17;

/// What is left of a share after its cells gave what they hold, relative
/// to the share, below which the rest is round-off and no further cell is
/// searched.
const ROUND_OFF: f64 = 1e-12;

/// Where one cell's share of the sink is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SinkTarget {
    /// The cell itself: it holds the interface.
    Own,
    /// A face neighbour that holds the interface.
    Neighbour(usize),
    /// The cell holds no metal and no neighbour does.
    Nowhere,
}

impl Energy {
    /// Remove the metal the last step evaporated (`t_old`: the temperatures
    /// the step started from) and book it; the interface geometry is
    /// refreshed before the next step reads it. Returns what was booked.
    pub(super) fn remove_evaporated(&self, s: &mut State, dt: f64, t_old: &[f64]) -> Ledger {
        let Some(vap) = self.losses.evaporation else { return Ledger::default() };
        let g = self.grid;
        let v = g.cell_volume();
        let plane = g.plane();
        let metal_mass = self.law.metal_density * v;
        let (surface, t_new) = (&self.surface, &s.temperature);
        // Each surface cell's evaporated mass, kg, in index order; the same
        // arithmetic as the energy step's booking.
        let sinks: Vec<(usize, f64)> = (0..g.nz)
            .into_par_iter()
            .flat_map_iter(|k| {
                (k * plane..(k + 1) * plane).filter_map(move |c| {
                    let a_surf = surface[c];
                    if a_surf <= 0.0 {
                        return None;
                    }
                    let (to, tn) = (t_old[c], t_new[c]);
                    let (q, slope) = vap.heat_flux_and_slope(to);
                    let energy = dt * v * a_surf * (q + slope * (tn - to));
                    (energy != 0.0).then_some((c, energy / vap.vaporization_heat))
                })
            })
            .collect();
        let mut booked = Ledger::default();
        let mut shortfall = 0.0;
        for (c, kg) in sinks {
            // A cell whose temperature fell by more than about T^2 / (L_v M
            // / R) in the step has a negative linearised loss: heat gained,
            // booked by the energy step, no metal to remove.
            if kg <= 0.0 {
                continue;
            }
            let mut want = kg / metal_mass;
            if want < NEGLIGIBLE {
                // Below the last bit of any metal fraction (a cold surface
                // evaporates some 1e-50 of a cell per step): nothing leaves.
                shortfall += want;
                continue;
            }
            let asked = want;
            let target = self.sink_target(s.alpha(), c);
            if let SinkTarget::Neighbour(n) = target {
                want -= self.take_metal(s, n, want, &mut booked);
            }
            if target != SinkTarget::Nowhere {
                want -= self.take_metal(s, c, want, &mut booked);
            }
            // The interface left the cells within the step: the rest comes
            // from the nearest cells that hold metal (within two cells).
            while want > ROUND_OFF * asked {
                let Some(n) = self.nearest_metal_within_two(s.alpha(), c) else { break };
                let got = self.take_metal(s, n, want, &mut booked);
                if got <= 0.0 {
                    // Below the cell's last bit of metal: round-off.
                    break;
                }
                want -= got;
            }
            shortfall += want.max(0.0);
        }
        booked.evaporated_kg *= metal_mass;
        booked.evaporation_unremoved_kg = shortfall * metal_mass;
        booked
    }

    /// Take up to `want` cell volumes of metal out of cell `c` (what it
    /// holds at most), booking the volume in `booked.evaporated_kg` (cell
    /// volumes until the caller scales it) and the enthalpy it held; returns
    /// the volume taken.
    fn take_metal(&self, s: &mut State, c: usize, want: f64, booked: &mut Ledger) -> f64 {
        let a = s.alpha()[c];
        let taken = want.min(a);
        if taken <= 0.0 {
            return 0.0;
        }
        let after = if taken == a { 0.0 } else { a - taken };
        let t = s.temperature[c];
        booked.vapour_enthalpy_j += (self.law.enthalpy(a, t) - self.law.enthalpy(after, t)) * self.grid.cell_volume();
        booked.evaporated_kg += a - after;
        s.alpha_mut()[c] = after;
        a - after
    }

    /// The face neighbours of cell `c` inside the grid, in face order (x-,
    /// x+, y-, y+, z-, z+).
    fn face_neighbours(&self, c: usize) -> impl Iterator<Item = usize> {
        let g = self.grid;
        let plane = g.plane();
        let (i, j, k) = (c % g.nx, (c / g.nx) % g.ny, c / plane);
        [
            (i > 0).then(|| c - 1),
            (i + 1 < g.nx).then(|| c + 1),
            (j > 0).then(|| c - g.nx),
            (j + 1 < g.ny).then(|| c + g.nx),
            (k > 0).then(|| c - plane),
            (k + 1 < g.nz).then(|| c + plane),
        ]
        .into_iter()
        .flatten()
    }

    /// The first face neighbour of `c` (in face order) whose metal fraction
    /// no other neighbour's beats by `beats`.
    fn first_neighbour_by(&self, alpha: &[f64], c: usize, beats: impl Fn(f64, f64) -> bool) -> Option<usize> {
        self.face_neighbours(c).fold(None, |best, n| match best {
            Some(b) if !beats(alpha[n], alpha[b]) => Some(b),
            _ => Some(n),
        })
    }

    /// The first face neighbour of `c` with the most metal, when any holds
    /// metal.
    fn fullest_neighbour(&self, alpha: &[f64], c: usize) -> Option<usize> {
        self.first_neighbour_by(alpha, c, |a, b| a > b).filter(|&n| alpha[n] > 0.0)
    }

    /// The nearest cell holding metal among those within two cells of `c`
    /// along every axis (ties: the fuller, then the first), when any does.
    fn nearest_metal_within_two(&self, alpha: &[f64], c: usize) -> Option<usize> {
        let g = self.grid;
        let at = |n: usize| [n % g.nx, (n / g.nx) % g.ny, n / g.plane()];
        let q = at(c);
        let mut best: Option<(usize, usize)> = None;
        for n in CellBox::around(q, 2, &g).cell_indices(&g) {
            if alpha[n] <= 0.0 {
                continue;
            }
            let d: usize = at(n).iter().zip(q).map(|(&a, b)| a.abs_diff(b).pow(2)).sum();
            let better = best.is_none_or(|(bd, b)| d < bd || (d == bd && alpha[n] > alpha[b]));
            if better {
                best = Some((d, n));
            }
        }
        best.map(|(_, n)| n)
    }

    /// The cell that holds the interface for cell `c`'s share of the sink.
    /// From a cell with metal, the walk down the metal fraction (to the
    /// emptiest face neighbour while that one is emptier and still holds
    /// metal) ends in the cell next to the gas: a full cell under a partly
    /// filled one hands its share up to it, a full cell under an empty one
    /// keeps it (the interface is on their common face). From an empty
    /// cell, its fullest face neighbour.
    fn sink_target(&self, alpha: &[f64], c: usize) -> SinkTarget {
        if alpha[c] <= EMPTY {
            return match self.fullest_neighbour(alpha, c) {
                Some(n) if alpha[n] > EMPTY => SinkTarget::Neighbour(n),
                _ if alpha[c] > 0.0 => SinkTarget::Own,
                _ => SinkTarget::Nowhere,
            };
        }
        let mut at = c;
        loop {
            // The first emptiest neighbour in face order.
            match self.first_neighbour_by(alpha, at, |a, b| a < b) {
                Some(n) if alpha[n] > EMPTY && alpha[n] < alpha[at] => at = n,
                _ => break,
            }
        }
        if at == c {
            SinkTarget::Own
        } else {
            SinkTarget::Neighbour(at)
        }
    }
}
