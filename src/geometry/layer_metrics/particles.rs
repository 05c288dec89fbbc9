//! Melted fraction of each powder particle.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::geometry::alpha::sphere_box_volume;
use crate::mesh::Grid;

/// For each sphere (`centres`, m; `radii`, m), the fraction of its volume
/// inside the box that lies in cells whose peak temperature reached
/// `threshold_t` (K; pass the solidus or the liquidus).
///
/// The sphere ∩ cell volumes are exact ([`sphere_box_volume`]); x and y are
/// periodic as in [`add_spheres`](crate::geometry::alpha::add_spheres): the
/// part of a sphere beyond a side face is measured in the cells at the
/// opposite side (every point of the sphere is counted in exactly one cell
/// image, for any radius). z is clipped: the fraction is taken of the part
/// of the sphere inside `0 <= z <= nz h`. A particle with a non-positive or
/// non-finite radius, a non-finite centre, or no volume inside the box gets
/// NaN. Values are clamped into [0, 1] (rounding). Parallel over particles;
/// each fraction is summed by one thread in cell order.
///
/// # Panics
///
/// When `centres` and `radii` differ in length or `peak_temperature.len()`
/// is not `grid.cells()`.
pub fn particle_melt_fractions(
    grid: &Grid,
    centres: &[[f64; 3]],
    radii: &[f64],
    peak_temperature: &[f64],
    threshold_t: f64,
) -> Vec<f64> {
    assert_eq!(centres.len(), radii.len(), "particle_melt_fractions: one radius per centre");
    assert_eq!(peak_temperature.len(), grid.cells(), "particle_melt_fractions: one peak temperature per cell");
    centres.par_iter().zip(radii).map(|(c, &r)| one_particle(grid, *c, r, peak_temperature, threshold_t)).collect()
}

fn one_particle(grid: &Grid, c: [f64; 3], r: f64, peak: &[f64], threshold_t: f64) -> f64 {
    let h = grid.cell_size;
    if !(r > 0.0 && r.is_finite() && c.iter().all(|x| x.is_finite()) && h > 0.0 && grid.cells() > 0) {
        return f64::NAN;
    }
    let lz = grid.nz as f64 * h;
    let inside =
        sphere_box_volume(c, r, [f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0], [f64::INFINITY, f64::INFINITY, lz]);
    if inside.is_nan() || inside <= 0.0 {
        return f64::NAN;
    }
    let cells = |lo: f64, hi: f64| ((lo / h).floor() as i64, (hi / h).floor() as i64);
    let (i0, i1) = cells(c[0] - r, c[0] + r);
    let (j0, j1) = cells(c[1] - r, c[1] + r);
    let (k0, k1) = cells(c[2] - r, c[2] + r);
    let k0 = k0.max(0);
    let k1 = k1.min(grid.nz as i64 - 1);
    let (nx, ny) = (grid.nx as i64, grid.ny as i64);
    let mut hot = 0.0;
    for k in k0..=k1 {
        for j in j0..=j1 {
            for i in i0..=i1 {
                let idx = grid.index(i.rem_euclid(nx) as usize, j.rem_euclid(ny) as usize, k as usize);
                if peak[idx] >= threshold_t {
                    let lo = [i as f64 * h, j as f64 * h, k as f64 * h];
                    hot += sphere_box_volume(c, r, lo, [lo[0] + h, lo[1] + h, lo[2] + h]);
                }
            }
        }
    }
    (hot / inside).clamp(0.0, 1.0)
}

/// Counts and volumes of particles by melted fraction (see [`summarize_particles`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ParticleMeltSummary {
    /// Particles given.
    pub particles: usize,
    /// Fraction below `unmelted_below`.
    pub unmelted: usize,
    /// Fraction from `unmelted_below` up to `melted_above` (inclusive).
    pub partly_melted: usize,
    /// Fraction above `melted_above`.
    pub fully_melted: usize,
    /// NaN fraction (invalid particle or none of it inside the box).
    pub undefined: usize,
    /// Whole volume `4/3 π r³` of the unmelted particles, m³.
    pub unmelted_volume_m3: f64,
    /// Whole volume of the partly melted particles, m³.
    pub partly_melted_volume_m3: f64,
    /// Whole volume of the fully melted particles, m³.
    pub fully_melted_volume_m3: f64,
    /// `Σ fraction · 4/3 π r³` over the particles with a fraction, m³.
    pub melted_volume_m3: f64,
}

/// Classify the particles by their melted fraction (from
/// [`particle_melt_fractions`], one per radius `radii`, m): unmelted when
/// `fraction < unmelted_below` (e.g. 0.01), fully melted when
/// `fraction > melted_above` (e.g. 0.99), partly melted otherwise; NaN
/// fractions are `undefined`. Volumes are whole-sphere volumes (a
/// non-finite radius contributes nothing).
///
/// # Panics
///
/// When `fractions` and `radii` differ in length.
pub fn summarize_particles(
    fractions: &[f64],
    radii: &[f64],
    unmelted_below: f64,
    melted_above: f64,
) -> ParticleMeltSummary {
    assert_eq!(fractions.len(), radii.len(), "summarize_particles: one radius per fraction");
    let mut s = ParticleMeltSummary { particles: fractions.len(), ..ParticleMeltSummary::default() };
    for (&f, &r) in fractions.iter().zip(radii) {
        let v = if r.is_finite() && r > 0.0 { 4.0 / 3.0 * PI * r * r * r } else { 0.0 };
        if f.is_nan() {
            s.undefined += 1;
            continue;
        }
        s.melted_volume_m3 += f * v;
        if f < unmelted_below {
            s.unmelted += 1;
            s.unmelted_volume_m3 += v;
        } else if f > melted_above {
            s.fully_melted += 1;
            s.fully_melted_volume_m3 += v;
        } else {
            s.partly_melted += 1;
            s.partly_melted_volume_m3 += v;
        }
    }
    s
}
