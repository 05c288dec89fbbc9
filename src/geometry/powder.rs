//! The powder both deposition backends start from: diameters drawn from the
//! scene's truncated log-normal, and a loose cloud of non-overlapping spheres
//! (periodic in x and y) above the floor. Seeded with ChaCha12, so the same
//! seed gives the same particles on every machine and every thread count.

use crate::scene::deposit::LogNormalParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

/// Spheres: centres (m) and radii (m), in the order they were drawn.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Spheres {
    pub centres: Vec<[f64; 3]>,
    pub radii: Vec<f64>,
}

/// The powder could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum PowderError {
    #[error("the layer box of {volume_m3:e} m3 holds not even one particle of the distribution")]
    Empty { volume_m3: f64 },
    #[error("cannot place particle {index} of {count} without overlap after growing the cloud to {height_m:e} m")]
    Crowded { index: usize, count: usize, height_m: f64 },
}

/// Cumulative distribution of the truncated log-normal at diameter `d` (m).
pub fn truncated_cdf(p: &LogNormalParams, d: f64) -> f64 {
    let raw = |x: f64| {
        if p.sigma <= 0.0 {
            if x.ln() >= p.mu {
                1.0
            } else {
                0.0
            }
        } else {
            0.5 * (1.0 + libm::erf((x.ln() - p.mu) / (p.sigma * std::f64::consts::SQRT_2)))
        }
    };
    let (lo, hi) = (raw(p.min_diameter), raw(p.max_diameter));
    if d <= p.min_diameter {
        0.0
    } else if d >= p.max_diameter {
        1.0
    } else if hi > lo {
        (raw(d) - lo) / (hi - lo)
    } else {
        0.5
    }
}

/// One diameter from the truncated log-normal (rejection from the full one;
/// validation guarantees the window keeps at least 0.1 % of it).
fn draw(p: &LogNormalParams, rng: &mut ChaCha12Rng) -> f64 {
    for _ in 0..1_000_000 {
        let z: f64 = rng.sample(StandardNormal);
        let d = (p.mu + p.sigma * z).exp();
        if d >= p.min_diameter && d <= p.max_diameter {
            return d;
        }
    }
    // Unreachable for validated scenes; the window's centre keeps us in range.
    (p.min_diameter * p.max_diameter).sqrt()
}

/// `count` diameters (m), seeded.
pub fn sample_diameters(p: &LogNormalParams, count: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    (0..count).map(|_| draw(p, &mut rng)).collect()
}

/// Volume of a sphere of radius `r` (m), m3.
#[inline]
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Diameters (m) until their total sphere volume reaches `target_volume` (m3);
/// the last particle is kept when it brings the total closer to the target.
pub fn sample_to_volume(p: &LogNormalParams, target_volume: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut total = 0.0;
    while total < target_volume {
        let d = draw(p, &mut rng);
        let v = std::f64::consts::PI / 6.0 * d * d * d;
        if total + v > target_volume && (total + v - target_volume) > (target_volume - total) {
            break;
        }
        total += v;
        out.push(d);
    }
    out
}

/// Kolmogorov-Smirnov statistic of `samples` against `cdf`.
pub fn ks_statistic(samples: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len() as f64;
    s.iter().enumerate().fold(0.0f64, |d, (i, &x)| {
        let f = cdf(x);
        d.max((f - i as f64 / n).abs()).max(((i + 1) as f64 / n - f).abs())
    })
}

/// Asymptotic KS critical value at significance `alpha` for `n` samples
/// (`c(alpha) / sqrt(n)`, c = sqrt(-ln(alpha / 2) / 2): 1.628 at 1 %).
pub fn ks_critical(n: usize, alpha: f64) -> f64 {
    (-(alpha / 2.0).ln() / 2.0).sqrt() / (n as f64).sqrt()
}

/// The cloud's box: periodic x-y extent (m) and the bottom of the cloud, m.
#[derive(Debug, Clone, Copy)]
pub struct CloudBox {
    pub lx: f64,
    pub ly: f64,
    /// Lowest z a sphere may reach, m (the floor top plus a gap).
    pub z_bottom: f64,
    /// Solid fraction of the cloud, sets its height.
    pub solid_fraction: f64,
    /// Smallest gap kept between two spheres, m.
    pub gap: f64,
}

/// Place the spheres (diameters in m) without overlap (periodic images in x
/// and y included) by random sequential addition, largest first, in a box
/// of height `sum(V) / (lx ly solid_fraction)`; the box grows by 10 % when a
/// sphere finds no room in 2000 tries. Returned in the order of `diameters`.
pub fn loose_cloud(diameters: &[f64], b: &CloudBox, seed: u64) -> Result<Spheres, PowderError> {
    let n = diameters.len();
    let volume: f64 = diameters.iter().map(|d| std::f64::consts::PI / 6.0 * d * d * d).sum();
    if n == 0 {
        return Err(PowderError::Empty { volume_m3: b.lx * b.ly });
    }
    let d_max = diameters.iter().cloned().fold(0.0, f64::max);
    let mut height = (volume / (b.lx * b.ly * b.solid_fraction)).max(d_max * 1.5);
    let mut rng = ChaCha12Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &c| diameters[c].total_cmp(&diameters[a]).then(a.cmp(&c)));
    let cell = d_max + b.gap;
    let nx = ((b.lx / cell).floor() as usize).max(1);
    let ny = ((b.ly / cell).floor() as usize).max(1);
    let (cx, cy) = (b.lx / nx as f64, b.ly / ny as f64);
    let mut grid = CellList { nx, ny, cx, cy, cz: cell, columns: vec![Vec::new(); nx * ny] };
    let mut centres = vec![[0.0; 3]; n];
    let mut placed: Vec<usize> = Vec::with_capacity(n);
    for (rank, &i) in order.iter().enumerate() {
        let r = 0.5 * diameters[i];
        let mut tries = 0;
        loop {
            let p = [
                rng.random::<f64>() * b.lx,
                rng.random::<f64>() * b.ly,
                b.z_bottom + r + rng.random::<f64>() * (height - 2.0 * r).max(0.0),
            ];
            if grid.free(&p, r, b.gap, &centres, diameters, b.lx, b.ly) {
                centres[i] = p;
                grid.insert(i, &p);
                placed.push(i);
                break;
            }
            tries += 1;
            if tries >= 2000 {
                tries = 0;
                height *= 1.1;
                if height > 1e3 * (volume / (b.lx * b.ly)).max(d_max) {
                    return Err(PowderError::Crowded { index: rank, count: n, height_m: height });
                }
            }
        }
    }
    Ok(Spheres { centres, radii: diameters.iter().map(|d| 0.5 * d).collect() })
}

/// Columns of a cell list in x-y (z is unbounded, binned per column by layer).
struct CellList {
    nx: usize,
    ny: usize,
    cx: f64,
    cy: f64,
    cz: f64,
    /// Per x-y column: (z bin, sphere index).
    columns: Vec<Vec<(i64, usize)>>,
}

impl CellList {
    fn column(&self, p: &[f64; 3]) -> (usize, usize) {
        let i = ((p[0] / self.cx).floor() as isize).rem_euclid(self.nx as isize) as usize;
        let j = ((p[1] / self.cy).floor() as isize).rem_euclid(self.ny as isize) as usize;
        (i, j)
    }

    fn insert(&mut self, index: usize, p: &[f64; 3]) {
        let (i, j) = self.column(p);
        let kz = (p[2] / self.cz).floor() as i64;
        self.columns[i + self.nx * j].push((kz, index));
    }

    #[allow(clippy::too_many_arguments)]
    fn free(&self, p: &[f64; 3], r: f64, gap: f64, centres: &[[f64; 3]], d: &[f64], lx: f64, ly: f64) -> bool {
        let (i, j) = self.column(p);
        let kz = (p[2] / self.cz).floor() as i64;
        let reach_x = if self.nx >= 3 { 1 } else { self.nx as isize };
        let reach_y = if self.ny >= 3 { 1 } else { self.ny as isize };
        let mut seen_x = Vec::with_capacity(3);
        for di in -reach_x..=reach_x {
            let ii = (i as isize + di).rem_euclid(self.nx as isize) as usize;
            if seen_x.contains(&ii) {
                continue;
            }
            seen_x.push(ii);
            let mut seen_y = Vec::with_capacity(3);
            for dj in -reach_y..=reach_y {
                let jj = (j as isize + dj).rem_euclid(self.ny as isize) as usize;
                if seen_y.contains(&jj) {
                    continue;
                }
                seen_y.push(jj);
                for &(k, q) in &self.columns[ii + self.nx * jj] {
                    if (k - kz).abs() > 1 {
                        continue;
                    }
                    let c = centres[q];
                    let dx = periodic_delta(p[0] - c[0], lx);
                    let dy = periodic_delta(p[1] - c[1], ly);
                    let dz = p[2] - c[2];
                    let min = r + 0.5 * d[q] + gap;
                    if dx * dx + dy * dy + dz * dz < min * min {
                        return false;
                    }
                }
            }
        }
        true
    }
}

/// The shortest periodic image of a separation `delta` in a box of length `l`.
pub fn periodic_delta(delta: f64, l: f64) -> f64 {
    delta - l * (delta / l).round()
}

/// The log-normal discretised into `classes` size classes for template
/// insertion: equal-count groups of the sorted sample, each represented by
/// the diameter of equal mean volume, so the classes hold the sample's
/// volume exactly. Returns (diameter m, number fraction) per class.
pub fn size_classes(diameters: &[f64], classes: usize) -> Vec<(f64, f64)> {
    let mut s = diameters.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let k = classes.clamp(1, n.max(1));
    (0..k)
        .filter_map(|c| {
            let (a, b) = (c * n / k, (c + 1) * n / k);
            (b > a).then(|| {
                let mean_cube = s[a..b].iter().map(|d| d * d * d).sum::<f64>() / (b - a) as f64;
                (mean_cube.cbrt(), (b - a) as f64 / n as f64)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(sigma: f64) -> LogNormalParams {
        LogNormalParams { mu: (26.0e-6f64).ln(), sigma, min_diameter: 10.0e-6, max_diameter: 50.0e-6 }
    }

    #[test]
    fn sampler_passes_kolmogorov_smirnov_at_one_percent() {
        let p = params(0.3);
        for seed in [1u64, 2, 3] {
            let d = sample_diameters(&p, 4000, seed);
            let stat = ks_statistic(&d, |x| truncated_cdf(&p, x));
            assert!(stat < ks_critical(d.len(), 0.01), "seed {seed}: D = {stat}");
            assert!(d.iter().all(|&x| (p.min_diameter..=p.max_diameter).contains(&x)));
        }
    }

    #[test]
    fn the_test_has_power_a_wrong_sigma_fails_it() {
        let d = sample_diameters(&params(0.3), 4000, 7);
        let wrong = params(0.4);
        let stat = ks_statistic(&d, |x| truncated_cdf(&wrong, x));
        assert!(stat > ks_critical(d.len(), 0.01), "D = {stat}");
    }

    #[test]
    fn same_seed_same_particles_other_seed_others() {
        let p = params(0.3);
        assert_eq!(sample_diameters(&p, 100, 5), sample_diameters(&p, 100, 5));
        assert_ne!(sample_diameters(&p, 100, 5), sample_diameters(&p, 100, 6));
    }

    #[test]
    fn volume_target_is_met_within_one_particle() {
        let p = params(0.3);
        let target = 2.0e-12;
        let d = sample_to_volume(&p, target, 3);
        let v: f64 = d.iter().map(|d| std::f64::consts::PI / 6.0 * d * d * d).sum();
        let v_max = std::f64::consts::PI / 6.0 * p.max_diameter.powi(3);
        assert!((v - target).abs() <= v_max, "{v} vs {target}");
    }

    #[test]
    fn cloud_has_no_overlap_across_periodic_images() {
        let p = params(0.3);
        let d = sample_diameters(&p, 400, 11);
        let b = CloudBox { lx: 200e-6, ly: 150e-6, z_bottom: 50e-6, solid_fraction: 0.2, gap: 0.5e-6 };
        let s = loose_cloud(&d, &b, 11).expect("room");
        let mut worst = f64::INFINITY;
        for i in 0..s.radii.len() {
            assert!(s.centres[i][2] - s.radii[i] >= b.z_bottom - 1e-15);
            assert!((0.0..b.lx).contains(&s.centres[i][0]) && (0.0..b.ly).contains(&s.centres[i][1]));
            for j in 0..i {
                let dx = periodic_delta(s.centres[i][0] - s.centres[j][0], b.lx);
                let dy = periodic_delta(s.centres[i][1] - s.centres[j][1], b.ly);
                let dz = s.centres[i][2] - s.centres[j][2];
                let gap = (dx * dx + dy * dy + dz * dz).sqrt() - s.radii[i] - s.radii[j];
                worst = worst.min(gap);
            }
        }
        assert!(worst >= b.gap * (1.0 - 1e-9), "smallest gap {worst}");
        assert_eq!(s, loose_cloud(&d, &b, 11).expect("room"), "deterministic");
    }

    #[test]
    fn size_classes_keep_the_sample_volume() {
        let d = sample_diameters(&params(0.3), 1000, 2);
        let classes = size_classes(&d, 8);
        assert_eq!(classes.len(), 8);
        let n = d.len() as f64;
        let v_classes: f64 = classes.iter().map(|(c, f)| f * n * c.powi(3)).sum();
        let v_sample: f64 = d.iter().map(|x| x.powi(3)).sum();
        assert!((v_classes / v_sample - 1.0).abs() < 1e-12);
        assert!((classes.iter().map(|c| c.1).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
