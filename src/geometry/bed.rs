//! Metrics of a deposited powder bed (the same code for every backend):
//! packing fraction against height (exact sphere-slab volumes), layer top
//! height, coordination number, overlaps, size segregation.

use super::powder::periodic_delta;
use serde::{Deserialize, Serialize};

/// Volume of the slice `z in [a, b]` of a sphere of radius `r` centred at
/// `zc`, m3 (exact: pi * integral of (r^2 - (z - zc)^2)).
pub fn sphere_slab_volume(zc: f64, r: f64, a: f64, b: f64) -> f64 {
    let lo = (a - zc).clamp(-r, r);
    let hi = (b - zc).clamp(-r, r);
    if hi <= lo {
        return 0.0;
    }
    let prim = |t: f64| r * r * t - t * t * t / 3.0;
    std::f64::consts::PI * (prim(hi) - prim(lo))
}

/// One bin of the packing-fraction profile.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PackingBin {
    /// Bin centre height, m.
    pub z_m: f64,
    /// Solid fraction of particles in the bin.
    pub packing_fraction: f64,
}

/// Packing fraction of the particles in slabs of thickness `dz` from `z0` to `z1`.
pub fn packing_profile(centres: &[[f64; 3]], radii: &[f64], area: f64, z0: f64, z1: f64, dz: f64) -> Vec<PackingBin> {
    let n = (((z1 - z0) / dz).ceil() as usize).max(1);
    let mut v = vec![0.0; n];
    for (c, &r) in centres.iter().zip(radii) {
        let first = (((c[2] - r - z0) / dz).floor().max(0.0)) as usize;
        let last = ((((c[2] + r - z0) / dz).floor()) as usize).min(n - 1);
        for (k, slot) in v.iter_mut().enumerate().take(last + 1).skip(first) {
            let a = z0 + k as f64 * dz;
            *slot += sphere_slab_volume(c[2], r, a, a + dz);
        }
    }
    v.iter()
        .enumerate()
        .map(|(k, vol)| PackingBin { z_m: z0 + (k as f64 + 0.5) * dz, packing_fraction: vol / (area * dz) })
        .collect()
}

/// Height of the powder's top surface on an `nx` x `ny` raster of column
/// centres (periodic images included): the highest sphere point above each,
/// or `floor` where no sphere covers the column. Row-major, x fastest.
pub fn top_heights(
    centres: &[[f64; 3]],
    radii: &[f64],
    lx: f64,
    ly: f64,
    nx: usize,
    ny: usize,
    floor: f64,
) -> Vec<f64> {
    let mut top = vec![floor; nx * ny];
    let (hx, hy) = (lx / nx as f64, ly / ny as f64);
    for (c, &r) in centres.iter().zip(radii) {
        let i0 = ((c[0] - r) / hx - 0.5).floor() as isize;
        let i1 = ((c[0] + r) / hx - 0.5).ceil() as isize;
        let j0 = ((c[1] - r) / hy - 0.5).floor() as isize;
        let j1 = ((c[1] + r) / hy - 0.5).ceil() as isize;
        for j in j0..=j1 {
            let y = (j as f64 + 0.5) * hy;
            let jj = j.rem_euclid(ny as isize) as usize;
            for i in i0..=i1 {
                let x = (i as f64 + 0.5) * hx;
                let ii = i.rem_euclid(nx as isize) as usize;
                let rho2 = (x - c[0]).powi(2) + (y - c[1]).powi(2);
                if rho2 < r * r {
                    let z = c[2] + (r * r - rho2).sqrt();
                    let slot = &mut top[ii + nx * jj];
                    if z > *slot {
                        *slot = z;
                    }
                }
            }
        }
    }
    top
}

/// Contacts and overlaps between spheres (periodic in x and y).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Default)]
pub struct Contacts {
    /// Particle pairs closer than the sum of radii plus the tolerance.
    pub pairs: usize,
    /// Mean contacts per particle (2 pairs / particles).
    pub coordination_number: f64,
    /// Largest overlap over the smaller radius.
    pub max_overlap_rel: f64,
}

/// Count contacts: pairs with a gap below `tolerance` (m); overlaps
/// relative to the smaller radius. Cell list, O(N).
pub fn contacts(centres: &[[f64; 3]], radii: &[f64], lx: f64, ly: f64, tolerance: f64) -> Contacts {
    let n = radii.len();
    if n == 0 {
        return Contacts::default();
    }
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * r_max + tolerance;
    let nx = ((lx / cell).floor() as usize).max(1);
    let ny = ((ly / cell).floor() as usize).max(1);
    let z_min = centres.iter().map(|c| c[2]).fold(f64::INFINITY, f64::min);
    let z_max = centres.iter().map(|c| c[2]).fold(f64::NEG_INFINITY, f64::max);
    let nz = (((z_max - z_min) / cell).floor() as usize) + 1;
    let bin = |c: &[f64; 3]| {
        let i = ((c[0] / lx * nx as f64).floor() as isize).rem_euclid(nx as isize) as usize;
        let j = ((c[1] / ly * ny as f64).floor() as isize).rem_euclid(ny as isize) as usize;
        let k = (((c[2] - z_min) / cell).floor() as usize).min(nz - 1);
        (i, j, k)
    };
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); nx * ny * nz];
    for (p, c) in centres.iter().enumerate() {
        let (i, j, k) = bin(c);
        cells[i + nx * (j + ny * k)].push(p);
    }
    let mut out = Contacts::default();
    let span = |n: usize| if n >= 3 { -1isize..=1 } else { 0..=(n as isize - 1) };
    for (p, c) in centres.iter().enumerate() {
        let (i, j, k) = bin(c);
        for dk in -1isize..=1 {
            let kk = k as isize + dk;
            if kk < 0 || kk >= nz as isize {
                continue;
            }
            for dj in span(ny) {
                let jj = if ny >= 3 { (j as isize + dj).rem_euclid(ny as isize) } else { dj } as usize;
                for di in span(nx) {
                    let ii = if nx >= 3 { (i as isize + di).rem_euclid(nx as isize) } else { di } as usize;
                    for &q in &cells[ii + nx * (jj + ny * kk as usize)] {
                        if q <= p {
                            continue;
                        }
                        let d = &centres[q];
                        let dx = periodic_delta(c[0] - d[0], lx);
                        let dy = periodic_delta(c[1] - d[1], ly);
                        let dz = c[2] - d[2];
                        let gap = (dx * dx + dy * dy + dz * dz).sqrt() - radii[p] - radii[q];
                        if gap < tolerance {
                            out.pairs += 1;
                            let rel = -gap / radii[p].min(radii[q]);
                            out.max_overlap_rel = out.max_overlap_rel.max(rel);
                        }
                    }
                }
            }
        }
    }
    out.coordination_number = 2.0 * out.pairs as f64 / n as f64;
    out
}

/// Size segregation index: (mean diameter of the upper half of the
/// particles by height - that of the lower half) / overall mean diameter.
/// 0 for a well-mixed bed; positive when the large particles sit on top.
pub fn segregation_index(centres: &[[f64; 3]], radii: &[f64]) -> f64 {
    let n = radii.len();
    if n < 2 {
        return 0.0;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| centres[a][2].total_cmp(&centres[b][2]));
    let mean = |ix: &[usize]| ix.iter().map(|&i| radii[i]).sum::<f64>() / ix.len() as f64;
    let (low, high) = order.split_at(n / 2);
    (mean(high) - mean(low)) / mean(&order)
}

/// Mean, standard deviation, minimum and maximum of a sample.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
pub struct Stats {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

/// [`Stats`] of `v` (zeros for an empty sample).
pub fn stats(v: &[f64]) -> Stats {
    if v.is_empty() {
        return Stats::default();
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    Stats {
        mean,
        std: var.sqrt(),
        min: v.iter().cloned().fold(f64::INFINITY, f64::min),
        max: v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_of_a_sphere_add_up_to_its_volume() {
        let (zc, r) = (3.3e-6, 1.7e-6);
        let total: f64 = (0..20).map(|k| sphere_slab_volume(zc, r, k as f64 * 0.4e-6, (k + 1) as f64 * 0.4e-6)).sum();
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((total / exact - 1.0).abs() < 1e-13);
        assert!((sphere_slab_volume(zc, r, zc, 1.0) / exact - 0.5).abs() < 1e-14);
    }

    #[test]
    fn packing_profile_of_a_simple_cubic_lattice() {
        // Spheres of radius a/2 on a cubic lattice of spacing a: pi/6 on average.
        let a = 1e-5;
        let (mut c, mut r) = (Vec::new(), Vec::new());
        for k in 0..4 {
            for j in 0..5 {
                for i in 0..5 {
                    c.push([(i as f64 + 0.5) * a, (j as f64 + 0.5) * a, (k as f64 + 0.5) * a]);
                    r.push(0.5 * a);
                }
            }
        }
        let p = packing_profile(&c, &r, 25.0 * a * a, 0.0, 4.0 * a, a);
        for b in &p {
            assert!((b.packing_fraction - std::f64::consts::PI / 6.0).abs() < 1e-12, "{b:?}");
        }
        let k = contacts(&c, &r, 5.0 * a, 5.0 * a, 1e-9);
        // Touching neighbours: 6 in the bulk, 5 at the top and bottom planes.
        assert!((k.coordination_number - (6.0 * 50.0 + 5.0 * 50.0) / 100.0).abs() < 1e-12, "{k:?}");
        assert!(k.max_overlap_rel < 1e-9);
    }

    #[test]
    fn overlap_across_the_periodic_boundary_is_seen() {
        let c = [[0.5e-6, 5e-6, 5e-6], [9.7e-6, 5e-6, 5e-6]];
        let r = [0.5e-6, 0.5e-6];
        let k = contacts(&c, &r, 10e-6, 10e-6, 0.0);
        assert_eq!(k.pairs, 1);
        assert!((k.max_overlap_rel - 0.4).abs() < 1e-9, "{k:?}"); // 0.8 um apart through x = 0
    }

    #[test]
    fn top_heights_see_periodic_images_and_the_floor() {
        let t = top_heights(&[[0.0, 0.0, 2e-6]], &[1e-6], 10e-6, 10e-6, 10, 10, 1e-6);
        // The column at (0.5, 0.5) um of the sphere at the origin, and its image at (9.5, 9.5).
        let expect = 2e-6 + (1e-12f64 - 0.5e-12).sqrt();
        assert!((t[0] - expect).abs() < 1e-15 && (t[99] - expect).abs() < 1e-15);
        assert_eq!(t[55], 1e-6);
    }

    #[test]
    fn segregation_sign_follows_the_big_particles() {
        let c = [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 3.0], [0.0, 0.0, 4.0]];
        assert!(segregation_index(&c, &[1.0, 1.0, 2.0, 2.0]) > 0.0);
        assert!(segregation_index(&c, &[2.0, 2.0, 1.0, 1.0]) < 0.0);
        assert_eq!(segregation_index(&c, &[1.0; 4]), 0.0);
    }
}
