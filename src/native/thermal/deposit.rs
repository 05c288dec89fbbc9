//! The laser's heat source of the energy equation, per step: the Gaussian
//! beam of Eq. 12 of Wang et al. (2018) with its caustic
//! ([`crate::native::laser::Beam`]), absorbed at a constant absorptivity
//! on the interface cells of each column (`laser.deposition = "interface"`,
//! the paper's `|grad alpha|` form) or in the first metal cell from the top
//! (`"first_hit"`), or ray-traced with Fresnel absorption
//! ([`crate::native::optics`]; docs/physics.md#ray-traced-fresnel-absorption).
//! The power goes into the operator's `source` (W/m3), which the
//! conduction step adds; what it absorbed is booked by the step.

use super::{Energy, ThermalError};
use crate::mesh::{CellBox, Grid};
use crate::native::laser::CUT_RADII;
use crate::native::optics::{beam_rays, trace, Absorption, RefractiveIndex, TraceSettings};
use crate::native::state::State;
use crate::scene::scan::BeamState;
use crate::scene::schema::Deposition;

impl Energy {
    /// Put the laser's heat for this step into `source` (W/m3); returns the
    /// power absorbed and the power that escaped (reflected out of the box,
    /// Fresnel absorption only), W.
    pub(super) fn deposit(&mut self, s: &State, beam: &BeamState) -> Result<(f64, f64), ThermalError> {
        for &c in &self.touched {
            self.source[c] = 0.0;
        }
        self.touched.clear();
        if beam.power <= 0.0 {
            return Ok((0.0, 0.0));
        }
        if let Absorption::Fresnel { index, rays, settings } = self.absorption {
            return self.deposit_traced(s, beam, index, rays, &settings);
        }
        if self.beam.absorptivity <= 0.0 {
            return Ok((0.0, 0.0));
        }
        let g = self.grid;
        let h = g.cell_size;
        let reach = CUT_RADII * self.beam.max_radius(0.0, g.extent()[2]);
        let range = |centre: f64, n: usize| {
            let lo = ((centre - reach) / h).floor().max(0.0) as usize;
            let hi = (((centre + reach) / h).ceil().max(0.0) as usize).min(n);
            lo..hi
        };
        let (ir, jr) = (range(beam.position[0], g.nx), range(beam.position[1], g.ny));
        let mut absorbed = 0.0;
        let v = g.cell_volume();
        for j in jr {
            for i in ir.clone() {
                let [x, y, _] = g.centre(i, j, 0);
                match self.beam.deposition {
                    Deposition::Interface => {
                        for &(c, a) in self.columns.column(&g, i, j) {
                            let z = (c / g.plane()) as f64 * h + 0.5 * h;
                            let q = a * self.beam.flux(beam.power, beam.position, x, y, z);
                            if q > 0.0 {
                                self.source[c] = q;
                                self.touched.push(c);
                                absorbed += q * v;
                            }
                        }
                    }
                    Deposition::FirstHit => {
                        if let Some(c) = self.first_hit[i + g.nx * j] {
                            let z = (c / g.plane()) as f64 * h + h;
                            let q = self.beam.flux(beam.power, beam.position, x, y, z) / h;
                            if q > 0.0 {
                                self.source[c] = q;
                                self.touched.push(c);
                                absorbed += q * v;
                            }
                        }
                    }
                }
            }
        }
        Ok((absorbed, 0.0))
    }

    /// The laser by ray tracing (docs/physics.md#ray-traced-fresnel-absorption):
    /// `rays` rays of the beam from the top of the box, traced on the
    /// current alpha; each cell's traced power becomes its source.
    fn deposit_traced(
        &mut self,
        s: &State,
        beam: &BeamState,
        index: RefractiveIndex,
        rays: usize,
        settings: &TraceSettings,
    ) -> Result<(f64, f64), ThermalError> {
        let g = self.grid;
        let bundle = beam_rays(&self.beam, beam.power, beam.position, g.extent()[2], rays);
        let ledger = trace(&g, s.alpha(), &bundle, index, settings, &mut self.traced)
            .map_err(|e| ThermalError::Setup(format!("ray tracing: {e}")))?;
        let v = g.cell_volume();
        let mut traced = std::mem::take(&mut self.traced);
        for (c, p) in traced.iter_mut().enumerate() {
            if *p != 0.0 {
                let to = metal_under(&g, s.alpha(), c);
                self.source[to] += *p / v;
                self.touched.push(to);
                *p = 0.0;
            }
        }
        self.traced = traced;
        Ok((ledger.absorbed_w, ledger.escaped_w))
    }
}

/// The cell that takes the power absorbed at a surface hit in cell `c`:
/// `c` itself when at least half full, else the fullest of its 26
/// neighbours (the first in index order among equals). The tracer hits
/// a cell under half full only when such a neighbour exists (it passes
/// dust, `optics::trace`). A hit in a mostly gas cell (a plane near the
/// bottom of a cell of alpha 1e-5 that the flow left above the surface)
/// would otherwise heat gas-sized heat capacity: the `first_hit` rule
/// of the constant model, applied to the traced hits
/// (docs/physics.md#ray-traced-fresnel-absorption).
fn metal_under(g: &Grid, alpha: &[f64], c: usize) -> usize {
    if alpha[c] >= 0.5 {
        return c;
    }
    CellBox::around(g.cell_of(c), 1, g).cell_indices(g).fold(c, |best, n| if alpha[n] > alpha[best] { n } else { best })
}
