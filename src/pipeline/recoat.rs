//! Recoating (`deposit.recoater`): the powder is dosed as a pile in front of
//! a blade or roller that spreads it along +x over the floor, its lower edge
//! at the layer's recoat plane; what it pushes past the far end of the floor
//! leaves and is counted. docs/physics.md#recoating gives the model.
//!
//! The DEM runs in its own frame along x (y stays the melt grid's periodic
//! width): the recoater starts at x = 0, the pile lies in front of it, then
//! the build area (the melt grid's x extent, shifted by [`RecoatPlan::x_build`]),
//! then a lip of floor up to [`RecoatPlan::x_far`]. The DEM box is periodic
//! in x with a period past the recoater's stop, so nothing comes round.

use crate::geometry::powder::{self, sphere_volume, CloudBox, PowderError, Spheres};
use crate::mesh::triangle::Tri;
use crate::native::dem::{RecoaterPath, RecoaterShape};
use crate::scene::deposit::{RecoaterKind, RecoaterSpec};
use serde::{Deserialize, Serialize};

/// Where everything sits in the DEM frame along x, and how the recoater moves.
#[derive(Debug, Clone)]
pub struct RecoatPlan {
    pub spec: RecoaterSpec,
    /// DEM period along x, m.
    pub dem_lx: f64,
    /// Start of the build area in the DEM frame, m (its end is this plus the
    /// melt grid's x extent).
    pub x_build: f64,
    /// End of the floor, m: particles whose centre passes it have left.
    pub x_far: f64,
    /// The recoat plane: the blade's lower edge, the roller's lowest line, m.
    pub z_edge: f64,
    /// Floor height of the dose area and the lip (an STL floor covers only
    /// the build area): the base, or the STL's lowest point if lower, m.
    pub z_base: f64,
    pub shape: RecoaterShape,
    pub path: RecoaterPath,
    /// Time the recoater needs from start to stop, s.
    pub travel_time_s: f64,
}

/// How many particles went where.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecoatSummary {
    pub kind: String,
    pub speed_m_per_s: f64,
    pub dose: f64,
    /// Recoater lower edge (the recoat plane), m.
    pub edge_height_m: f64,
    pub dosed_particles: usize,
    pub dosed_volume_m3: f64,
    /// Centres in the build area at the end: the bed handed on.
    pub bed_particles: usize,
    pub bed_volume_m3: f64,
    /// Pushed past the far end of the floor, and (counted among them, should
    /// any) fallen through the floor.
    pub excess_particles: usize,
    pub excess_volume_m3: f64,
    #[serde(default)]
    pub fell_through_particles: usize,
    /// Left on the floor outside the build area (dose area and lip).
    /// Left on the floor outside the build area (dose area and lip), and
    /// those cut at the build area's x ends (see [`drop_seam_overlaps`]).
    pub outside_particles: usize,
    pub outside_volume_m3: f64,
}

/// The melt grid (and the bed metrics) treat x as periodic, but a spread
/// layer is not: a particle near x = 0 can overlap the periodic image of one
/// near x = lx. Drop, largest overlap first, the particle of such a pair
/// whose centre lies nearer its end (the one further out of the build
/// area), until no pair across the x ends overlaps by more than 1e-3 of the
/// smaller radius (contacts inside a settled bed overlap far less).
/// Returns how many were dropped and their volume (m3).
pub fn drop_seam_overlaps(bed: &mut crate::pipeline::artifacts::ParticleBed, lx: f64, ly: f64) -> (usize, f64) {
    let rmax = bed.radii.iter().cloned().fold(0.0, f64::max);
    let near_start: Vec<usize> = (0..bed.radii.len()).filter(|&i| bed.centres[i][0] < 2.0 * rmax).collect();
    let near_end: Vec<usize> = (0..bed.radii.len()).filter(|&i| bed.centres[i][0] > lx - 2.0 * rmax).collect();
    let mut pairs = Vec::new();
    for &i in &near_start {
        for &j in &near_end {
            let (a, b) = (bed.centres[i], bed.centres[j]);
            let d = [a[0] + lx - b[0], a[1] - b[1], a[2] - b[2]];
            // y stays periodic: minimum image there.
            let ly_free = d[1] - ly * (d[1] / ly).round();
            let dist = (d[0] * d[0] + ly_free * ly_free + d[2] * d[2]).sqrt();
            let overlap = bed.radii[i] + bed.radii[j] - dist;
            if overlap > 1e-3 * bed.radii[i].min(bed.radii[j]) {
                pairs.push((overlap, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut dropped = vec![false; bed.radii.len()];
    for (_, i, j) in pairs {
        if dropped[i] || dropped[j] {
            continue;
        }
        // i's distance out of the area's start against j's from its end
        let drop = if bed.centres[i][0] < lx - bed.centres[j][0] { i } else { j };
        dropped[drop] = true;
    }
    let old = std::mem::take(bed);
    let (mut n, mut v) = (0, 0.0);
    for (((c, r), u), drop) in old.centres.into_iter().zip(old.radii).zip(old.velocities).zip(dropped) {
        if drop {
            n += 1;
            v += sphere_volume(r);
        } else {
            bed.centres.push(c);
            bed.radii.push(r);
            bed.velocities.push(u);
        }
    }
    (n, v)
}

/// The recoater's shape and its start position (front face or axis), m.
fn shape_of(spec: &RecoaterSpec, z_edge: f64) -> (RecoaterShape, f64) {
    match spec.kind {
        RecoaterKind::Blade => (RecoaterShape::Blade { thickness: spec.thickness, z_edge }, spec.thickness),
        RecoaterKind::Roller => (
            RecoaterShape::Roller { radius: spec.radius, z_axis: z_edge + spec.radius, omega: spec.rotation },
            spec.radius,
        ),
    }
}

/// Lay out the run: the pile of `diameters` (placed by `box_of` rules with
/// `cloud_fraction` and `seed`) in front of the recoater, the build area of
/// `lx` x `ly` behind the pile. `z_base` is the floor's top (plate) or base
/// height (STL), `z_edge` the recoat plane, `fall_s` (s) a function of the
/// pile's height giving the time it needs to land.
#[allow(clippy::too_many_arguments)]
pub fn plan_recoat(
    spec: &RecoaterSpec,
    diameters: &[f64],
    lx: f64,
    ly: f64,
    z_base: f64,
    floor_top: f64,
    z_edge: f64,
    cloud_fraction: f64,
    seed: u64,
    fall_s: impl Fn(f64) -> f64,
) -> Result<(RecoatPlan, Spheres), PowderError> {
    let d_min = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let d_max = diameters.iter().cloned().fold(0.0, f64::max);
    let (shape, x0) = shape_of(spec, z_edge);
    // The pile spans as long as the build area, a largest particle clear of
    // the recoater's face.
    let pile_start = x0 + d_max;
    let pile_len = lx;
    let cloud_box = CloudBox {
        lx: pile_len,
        ly,
        z_bottom: floor_top + 0.05 * d_min,
        solid_fraction: cloud_fraction,
        gap: 1e-3 * d_min,
    };
    let mut pile = powder::loose_cloud(diameters, &cloud_box, seed)?;
    for c in &mut pile.centres {
        c[0] += pile_start;
    }
    let top = pile.centres.iter().zip(&pile.radii).map(|(c, r)| c[2] + r).fold(floor_top, f64::max);
    let x_build = pile_start + pile_len + d_max;
    let x_far = x_build + lx + d_max;
    // The recoater stops once its trailing side has passed the floor's end.
    let reach = match shape {
        RecoaterShape::Blade { thickness, .. } => thickness,
        RecoaterShape::Roller { radius, .. } => radius,
    };
    let stop_x = x_far + reach + d_max;
    let start = fall_s(top - floor_top);
    let path = RecoaterPath { x0, speed: spec.speed, start, stop_x };
    let plan = RecoatPlan {
        spec: spec.clone(),
        dem_lx: stop_x + reach + 3.0 * d_max,
        x_build,
        x_far,
        z_edge,
        z_base,
        shape,
        path,
        travel_time_s: (stop_x - x0) / spec.speed,
    };
    Ok((plan, pile))
}

impl RecoatPlan {
    /// The floor triangles of an STL floor (melt frame, covering the build
    /// area) in the DEM frame: shifted to the build area, with their images
    /// across y, and flat floor at `z_base` over the dose area and the lip.
    pub fn floor_triangles(&self, build: &[Tri], lx: f64, ly: f64, margin: f64) -> Vec<Tri> {
        let mut out = Vec::with_capacity(3 * build.len() + 4);
        for sy in [-1.0, 0.0, 1.0] {
            for t in build {
                let moved = t.map(|p| [p[0] + self.x_build, p[1] + sy * ly, p[2]]);
                let (lo, hi) =
                    moved.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[1]), b.max(p[1])));
                if sy == 0.0 || (hi >= -margin && lo <= ly + margin) {
                    out.push(moved);
                }
            }
        }
        let z = self.z_base;
        let (y0, y1) = (-margin, ly + margin);
        for (a, b) in [(0.0, self.x_build), (self.x_build + lx, self.dem_lx)] {
            out.push([[a, y0, z], [b, y0, z], [b, y1, z]]);
            out.push([[a, y0, z], [b, y1, z], [a, y1, z]]);
        }
        out
    }

    /// Sort the final particles (DEM frame) into the bed (centres in the
    /// build area, shifted to the melt frame) and the rest; `dosed` are the
    /// radii of the pile, `excess` (count, m3) those removed past the far
    /// end during the run. `lx` x `ly` is the build area.
    #[allow(clippy::too_many_arguments)]
    pub fn split(
        &self,
        lx: f64,
        ly: f64,
        centres: &[[f64; 3]],
        radii: &[f64],
        velocities: &[[f64; 3]],
        dosed: &[f64],
        excess: (usize, f64),
    ) -> (crate::pipeline::artifacts::ParticleBed, RecoatSummary) {
        let mut bed = crate::pipeline::artifacts::ParticleBed::default();
        let (mut outside, mut outside_v) = (0usize, 0.0);
        for ((c, &r), v) in centres.iter().zip(radii).zip(velocities) {
            let x = c[0] - self.x_build;
            if (0.0..lx).contains(&x) {
                bed.centres.push([x, c[1], c[2]]);
                bed.radii.push(r);
                bed.velocities.push(*v);
            } else {
                outside += 1;
                outside_v += sphere_volume(r);
            }
        }
        let (cut, cut_v) = drop_seam_overlaps(&mut bed, lx, ly);
        outside += cut;
        outside_v += cut_v;
        let summary = RecoatSummary {
            kind: self.spec.kind.name().into(),
            speed_m_per_s: self.spec.speed,
            dose: self.spec.dose,
            edge_height_m: self.z_edge,
            dosed_particles: dosed.len(),
            dosed_volume_m3: dosed.iter().map(|&r| sphere_volume(r)).sum(),
            bed_particles: bed.radii.len(),
            bed_volume_m3: bed.radii.iter().map(|&r| sphere_volume(r)).sum(),
            excess_particles: excess.0,
            excess_volume_m3: excess.1,
            fell_through_particles: 0,
            outside_particles: outside,
            outside_volume_m3: outside_v,
        };
        (bed, summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::artifacts::ParticleBed;

    /// Two particles that overlap only through the periodic x ends: the one
    /// further out of the build area goes; a third, clear of both, and a
    /// pair overlapping across the y sides only (y stays periodic) stay.
    #[test]
    fn seam_overlaps_drop_the_particle_further_out() {
        let (lx, ly, r) = (100.0e-6, 50.0e-6, 10.0e-6);
        let mut bed = ParticleBed {
            // 8 um in from x = 0, and 1 um short of x = lx: 9 um apart
            // through the ends, overlapping by 11 um.
            centres: vec![[8.0e-6, 20.0e-6, r], [99.0e-6, 20.0e-6, r], [50.0e-6, 25.0e-6, r]],
            radii: vec![r; 3],
            velocities: vec![[0.0; 3]; 3],
        };
        let (n, v) = drop_seam_overlaps(&mut bed, lx, ly);
        assert_eq!(n, 1);
        assert!((v - sphere_volume(r)).abs() < 1e-30);
        assert_eq!(bed.centres, vec![[8.0e-6, 20.0e-6, r], [50.0e-6, 25.0e-6, r]]);
        // Across the ends in x and the y sides at once: min image in y.
        let mut bed = ParticleBed {
            centres: vec![[5.0e-6, 1.0e-6, r], [97.0e-6, 49.0e-6, r]],
            radii: vec![r; 2],
            velocities: vec![[0.0; 3]; 2],
        };
        assert_eq!(drop_seam_overlaps(&mut bed, lx, ly).0, 1);
        assert_eq!(bed.centres, vec![[5.0e-6, 1.0e-6, r]]);
    }
}
