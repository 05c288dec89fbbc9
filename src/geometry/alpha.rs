//! Exact metal fraction of spheres (powder particles) on the uniform melt grid.
//!
//! # The closed form
//!
//! Everything rests on one function, the *octant corner volume*
//! `P(a, b, c) = |B_r ∩ {x >= a, y >= b, z >= c}|` for a ball `B_r` of radius
//! `r` centred at the origin and `0 <= a, b, c <= r`. When
//! `a² + b² + c² >= r²` the region is empty. Otherwise it is a solid bounded
//! by three plane faces and one spherical face, and the divergence theorem
//! with the field `p` (`div p = 3`) gives
//!
//! ```text
//! 3 P = ∮ p·n dS = r S - a A_x - b A_y - c A_z
//! ```
//!
//! (`p·n = r` on the sphere, `-a` on the face `x = a` whose outward normal is
//! `-e_x`, ...). `A_x` is the area of the face `x = a`: a disk of radius
//! `ρ_a = sqrt(r² - a²)` cut by the quadrant `y >= b, z >= c`, in closed form
//! the circular sector between its two rim points `(b, Z_ab)` and
//! `(Y_ac, c)` minus triangles,
//!
//! ```text
//! A_x = b c - (b Z_ab + c Y_ac) / 2 + ρ_a² φ_a / 2,
//! φ_a = atan2(Z_ab, b) - atan2(c, Y_ac),
//! Z_ab = sqrt(r² - a² - b²), Y_ac = sqrt(r² - a² - c²), X_bc = sqrt(r² - b² - c²)
//! ```
//!
//! (and `A_y`, `A_z`, `φ_b`, `φ_c` by permutation). `S` is the area of the
//! spherical face, a curvilinear triangle with vertices `(a, b, Z_ab)`,
//! `(a, Y_ac, c)`, `(X_bc, b, c)` whose edges are small circles. The
//! Gauss–Bonnet theorem (Gaussian curvature `1/r²`, geodesic curvature of
//! the circle `x = a` equal to `a / (r ρ_a)`, arc length `ρ_a φ_a`) gives
//!
//! ```text
//! S = r² (α_ab + α_ac + α_bc - π) - r (a φ_a + b φ_b + c φ_c),
//! α_ab = atan2(r Z_ab, a b)
//! ```
//!
//! where `α_ab` is the interior angle at the vertex on the planes `x = a`
//! and `y = b` (`cos α_ab = a b / (ρ_a ρ_b)`, `sin α_ab = r Z_ab / (ρ_a ρ_b)`).
//! Checks: `P(0, 0, 0) = π r³ / 6`; `P(0, 0, c)` is a quarter of the cap
//! `π (r - c)² (2 r + c) / 3`; and the tests below compare `P` against
//! nested adaptive Gauss–Kronrod quadrature.
//!
//! The same divergence-theorem / Gauss–Bonnet decomposition is the one used
//! for sphere–polyhedron overlaps by Strobl, Formella & Pöschel, "Exact
//! calculation of the overlap volume of spheres and mesh elements",
//! J. Comput. Phys. 311 (2016) 158–172; here it is specialised to the
//! axis-aligned octant, which gives the short formula above.
//!
//! A box is reduced to octant corners without any subtraction of large
//! volumes: it is clamped to the ball's bounding cube, split at the centre's
//! planes into at most eight pieces each lying in one octant, each piece is
//! reflected (exactly: negation) into the positive octant, and its volume is
//! the inclusion–exclusion `Σ ± P` over its eight corners. Corners outside
//! the ball contribute an exact zero, a piece whose far corner is inside the
//! ball is returned as its exact box volume.
//!
//! Accuracy: the radicands `r² - a² - b²` are evaluated in double-double
//! arithmetic (Dekker products), so the square roots stay accurate even for
//! grid lines tangent to the sphere; every remaining term has an absolute
//! rounding error of a few `ε r³`. The measured error is below `1e-14` of the
//! ball's volume (see the tests).

use crate::formats::foam::{write_vol_field, Dict, Dimensions, EntryValue, FieldData, FoamError, Value, VolField};
use crate::mesh::vector::dot;
use crate::mesh::Grid;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;
use std::path::Path;

/// `x²` as an unevaluated sum `hi + lo` (Dekker's exact product, no FMA).
#[inline]
fn square_dd(x: f64) -> (f64, f64) {
    let p = x * x;
    let t = 134_217_729.0 * x; // 2^27 + 1
    let hi = t - (t - x);
    let lo = x - hi;
    (p, ((hi * hi - p) + 2.0 * hi * lo) + lo * lo)
}

/// Knuth's exact sum: `a + b = s + e`.
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `r² - Σ x²` for squares given as double-doubles, rounded once at the end
/// (relative error a few `ε` unless the result is below `ε² r²`).
#[inline]
fn radicand(r2: (f64, f64), xs: &[(f64, f64)]) -> f64 {
    let (mut s, mut err) = r2;
    for &(hi, lo) in xs {
        let (t, e) = two_sum(s, -hi);
        s = t;
        err += e - lo;
    }
    s + err
}

/// The octant corner volume `|B_r ∩ {x >= a, y >= b, z >= c}|` (m³) for a
/// ball centred at the origin and `0 <= a, b, c <= r` (see the module docs).
fn octant_corner(r: f64, a: f64, b: f64, c: f64) -> f64 {
    let r2 = square_dd(r);
    let (a2, b2, c2) = (square_dd(a), square_dd(b), square_dd(c));
    if radicand(r2, &[a2, b2, c2]) <= 0.0 {
        return 0.0;
    }
    let z_ab = radicand(r2, &[a2, b2]).max(0.0).sqrt();
    let y_ac = radicand(r2, &[a2, c2]).max(0.0).sqrt();
    let x_bc = radicand(r2, &[b2, c2]).max(0.0).sqrt();
    // Interior angles of the spherical triangle.
    let alpha = (r * z_ab).atan2(a * b) + (r * y_ac).atan2(a * c) + (r * x_bc).atan2(b * c);
    // Arc angles on the three small circles.
    let phi_a = z_ab.atan2(b) - c.atan2(y_ac);
    let phi_b = z_ab.atan2(a) - c.atan2(x_bc);
    let phi_c = y_ac.atan2(a) - b.atan2(x_bc);
    // Plane faces.
    let rho_a2 = (r - a) * (r + a);
    let rho_b2 = (r - b) * (r + b);
    let rho_c2 = (r - c) * (r + c);
    let area_x = b * c - 0.5 * (b * z_ab + c * y_ac) + 0.5 * rho_a2 * phi_a;
    let area_y = a * c - 0.5 * (a * z_ab + c * x_bc) + 0.5 * rho_b2 * phi_b;
    let area_z = a * b - 0.5 * (a * y_ac + b * x_bc) + 0.5 * rho_c2 * phi_c;
    // Spherical face (Gauss–Bonnet).
    let sphere = r * r * (alpha - PI) - r * (a * phi_a + b * phi_b + c * phi_c);
    ((r * sphere - a * area_x - b * area_y - c * area_z) / 3.0).max(0.0)
}

/// Volume (m³) of `B_r(0) ∩ [lo, hi]` for a box inside the positive octant
/// (`0 <= lo <= hi <= r` componentwise).
fn octant_box(r: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let r2 = r * r;
    let d2 = |p: [f64; 3]| dot(p, p);
    if d2(lo) >= r2 {
        return 0.0;
    }
    if d2(hi) <= r2 {
        return (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    }
    let mut v = 0.0;
    for (n, sign) in [(0, 1.0), (1, -1.0), (2, -1.0), (3, 1.0), (4, -1.0), (5, 1.0), (6, 1.0), (7, -1.0)] {
        let x = if n & 1 == 0 { lo[0] } else { hi[0] };
        let y = if n & 2 == 0 { lo[1] } else { hi[1] };
        let z = if n & 4 == 0 { lo[2] } else { hi[2] };
        v += sign * octant_corner(r, x, y, z);
    }
    v.max(0.0)
}

/// The pieces of `[l, u]` (already inside `[-r, r]`) folded into `[0, r]`:
/// one interval when it lies on one side of 0, two when it straddles 0.
#[inline]
fn fold(l: f64, u: f64) -> ([(f64, f64); 2], usize) {
    if l >= 0.0 {
        ([(l, u), (0.0, 0.0)], 1)
    } else if u <= 0.0 {
        ([(-u, -l), (0.0, 0.0)], 1)
    } else {
        ([(0.0, -l), (0.0, u)], 2)
    }
}

/// [`sphere_box_volume`] with the box given relative to the centre.
fn ball_box_relative(r: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    if r.is_nan() || r <= 0.0 {
        return 0.0;
    }
    let mut pieces = [([(0.0, 0.0); 2], 0usize); 3];
    for d in 0..3 {
        let l = lo[d].max(-r);
        let u = hi[d].min(r);
        if l.partial_cmp(&u) != Some(std::cmp::Ordering::Less) {
            return 0.0;
        }
        pieces[d] = fold(l, u);
    }
    let mut v = 0.0;
    for &(x0, x1) in &pieces[0].0[..pieces[0].1] {
        for &(y0, y1) in &pieces[1].0[..pieces[1].1] {
            for &(z0, z1) in &pieces[2].0[..pieces[2].1] {
                v += octant_box(r, [x0, y0, z0], [x1, y1, z1]);
            }
        }
    }
    v
}

/// The exact volume (m³) of the intersection of the ball of `radius` (m)
/// about `centre` (m) with the axis-aligned box `[lo, hi]` (m), in closed
/// form (arctangents and square roots; see the module documentation for the
/// derivation). Absolute error below about `1e-14` of the ball's volume.
///
/// A box with `hi < lo` on some axis, a non-positive or NaN radius give 0.
/// Infinite box faces are allowed (`lo = [-inf; 3]`, `hi = [inf; 3]` give
/// the whole ball).
pub fn sphere_box_volume(centre: [f64; 3], radius: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let rel = |p: [f64; 3]| [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
    ball_box_relative(radius, rel(lo), rel(hi))
}

/// What [`add_spheres`] deposited. Volumes in m³.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SphereAlphaReport {
    /// Particles given.
    pub particles: usize,
    /// Particles left out because their radius is not positive and finite or
    /// their centre is not finite (they count nowhere else).
    pub skipped: usize,
    /// Total analytic volume `Σ 4/3 π r³` of the particles used, m³.
    pub particle_volume_m3: f64,
    /// Metal volume added to the field, after the clipping in z and the
    /// capping at 1: `Σ(added fractions) * cell volume - capped_volume_m3`, m³.
    pub deposited_volume_m3: f64,
    /// Particle volume below `z = 0` or above the top of the domain (lost), m³.
    pub clipped_volume_m3: f64,
    /// Cells whose metal fraction exceeded 1 after adding and were capped.
    pub capped_cells: usize,
    /// The excess over 1 removed by capping (whether it came from
    /// overlapping particles or from the field given), m³.
    pub capped_volume_m3: f64,
    /// Largest metal fraction of any cell before capping (0 on an empty grid).
    pub max_raw_alpha: f64,
    /// (cell, particle-image) pairs that received a positive contribution,
    /// cells wholly inside the particle included.
    pub cell_sphere_pairs: u64,
}

/// One usable particle: centre (m), radius (m), cell-index ranges.
struct Particle {
    c: [f64; 3],
    r: f64,
    i: (i64, i64),
    j: (i64, i64),
}

/// Per z-plane results, summed in plane order afterwards.
#[derive(Default)]
struct PlaneStats {
    added: f64,
    pairs: u64,
    capped_cells: usize,
    capped: f64,
    max_raw: f64,
}

/// Distance (m) from `c` to the interval `[lo, hi]` along one axis, and the
/// distance to its farther end.
#[inline]
fn near_far(c: f64, lo: f64, hi: f64) -> (f64, f64) {
    let near = if c < lo {
        lo - c
    } else if c > hi {
        c - hi
    } else {
        0.0
    };
    (near, (c - lo).abs().max((hi - c).abs()))
}

/// Add the exact covered fraction of each sphere (`centres`, m; `radii`, m)
/// to every cell of `alpha` (one value per cell, [`Grid::index`] order) it
/// touches, then cap every cell at 1.
///
/// * x and y are periodic with periods `nx * h` and `ny * h`: the part of a
///   sphere beyond a side face is added, exactly, to the cells at the
///   opposite side (each periodic image of each cell is a separate
///   (cell, particle) pair). This is exact for any radius; a sphere wider
///   than half the domain (`r >= Lx / 2`) overlaps its own image, and that
///   overlap is capped like any other.
/// * z is not periodic: the parts below `z = 0` and above `z = nz * h` are
///   dropped and reported as `clipped_volume_m3`.
/// * `alpha` may already hold metal (substrate, earlier layers); a cell that
///   exceeds 1 after adding is set to exactly 1 and its excess reported.
/// * Cells wholly inside a sphere (all eight corners inside) get exactly 1,
///   cells that it misses are skipped by a box–sphere distance test, the
///   rest get [`sphere_box_volume`] / cell volume.
///
/// Parallel over z-planes (rayon); each plane adds the particles that
/// overlap it in input order, so the result is bit-identical for any number
/// of threads. Particles with a non-positive or non-finite radius or a
/// non-finite centre are skipped and counted in `skipped`.
///
/// # Panics
///
/// When `centres` and `radii` differ in length or `alpha.len()` is not
/// `grid.cells()` (programming errors, not data errors).
pub fn add_spheres(grid: &Grid, centres: &[[f64; 3]], radii: &[f64], alpha: &mut [f64]) -> SphereAlphaReport {
    assert_eq!(centres.len(), radii.len(), "add_spheres: one radius per centre");
    assert_eq!(alpha.len(), grid.cells(), "add_spheres: one alpha value per cell");
    let h = grid.cell_size;
    let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
    let lz = nz as f64 * h;
    let usable_grid = grid.cells() > 0 && h > 0.0 && h.is_finite();
    let mut report = SphereAlphaReport { particles: centres.len(), ..SphereAlphaReport::default() };

    let mut particles = Vec::with_capacity(centres.len());
    let mut planes: Vec<Vec<u32>> = vec![Vec::new(); if usable_grid { nz } else { 0 }];
    for (c, &r) in centres.iter().zip(radii) {
        if !(r > 0.0 && r.is_finite() && c.iter().all(|x| x.is_finite())) {
            report.skipped += 1;
            continue;
        }
        let volume = 4.0 / 3.0 * PI * r * r * r;
        report.particle_volume_m3 += volume;
        if !usable_grid {
            report.clipped_volume_m3 += volume;
            continue;
        }
        if c[2] - r < 0.0 || c[2] + r > lz {
            let kept = sphere_box_volume(*c, r, [c[0] - r, c[1] - r, 0.0], [c[0] + r, c[1] + r, lz]);
            report.clipped_volume_m3 += (volume - kept).max(0.0);
        }
        if c[2] + r <= 0.0 || c[2] - r >= lz {
            continue;
        }
        let cells = |lo: f64, hi: f64| ((lo / h).floor() as i64, (hi / h).floor() as i64);
        let k = cells(c[2] - r, c[2] + r);
        let k0 = k.0.max(0) as usize;
        let k1 = (k.1.max(0) as usize).min(nz - 1);
        let id = particles.len() as u32;
        particles.push(Particle { c: *c, r, i: cells(c[0] - r, c[0] + r), j: cells(c[1] - r, c[1] + r) });
        for plane in &mut planes[k0..=k1] {
            plane.push(id);
        }
    }
    if !usable_grid {
        return report;
    }

    let cell_volume = grid.cell_volume();
    let stats: Vec<PlaneStats> = alpha
        .par_chunks_mut(grid.plane())
        .zip(planes.par_iter())
        .enumerate()
        .map(|(k, (row, list))| {
            let mut s = PlaneStats { max_raw: f64::NEG_INFINITY, ..PlaneStats::default() };
            let (z0, z1) = (k as f64 * h, (k + 1) as f64 * h);
            for &id in list {
                let p = &particles[id as usize];
                let (r, r2) = (p.r, p.r * p.r);
                let (dz, fz) = near_far(p.c[2], z0, z1);
                for j in p.j.0..=p.j.1 {
                    let (y0, y1) = (j as f64 * h, (j + 1) as f64 * h);
                    let (dy, fy) = near_far(p.c[1], y0, y1);
                    let near_yz = dy * dy + dz * dz;
                    if near_yz >= r2 {
                        continue;
                    }
                    let far_yz = fy * fy + fz * fz;
                    let base = nx * j.rem_euclid(ny as i64) as usize;
                    for i in p.i.0..=p.i.1 {
                        let (x0, x1) = (i as f64 * h, (i + 1) as f64 * h);
                        let (dx, fx) = near_far(p.c[0], x0, x1);
                        if dx * dx + near_yz >= r2 {
                            continue;
                        }
                        let f = if fx * fx + far_yz <= r2 {
                            1.0
                        } else {
                            let lo = [x0 - p.c[0], y0 - p.c[1], z0 - p.c[2]];
                            let hi = [x1 - p.c[0], y1 - p.c[1], z1 - p.c[2]];
                            ball_box_relative(r, lo, hi) / cell_volume
                        };
                        if f > 0.0 {
                            row[base + i.rem_euclid(nx as i64) as usize] += f;
                            s.added += f;
                            s.pairs += 1;
                        }
                    }
                }
            }
            for a in row.iter_mut() {
                s.max_raw = s.max_raw.max(*a);
                if *a > 1.0 {
                    s.capped += *a - 1.0;
                    s.capped_cells += 1;
                    *a = 1.0;
                }
            }
            s
        })
        .collect();

    let mut added = 0.0;
    let mut capped = 0.0;
    let mut max_raw = f64::NEG_INFINITY;
    for s in &stats {
        added += s.added;
        capped += s.capped;
        report.capped_cells += s.capped_cells;
        report.cell_sphere_pairs += s.pairs;
        max_raw = max_raw.max(s.max_raw);
    }
    report.capped_volume_m3 = capped * cell_volume;
    report.deposited_volume_m3 = added * cell_volume - report.capped_volume_m3;
    report.max_raw_alpha = if max_raw.is_finite() { max_raw } else { 0.0 };
    report
}

/// The default `boundaryField` of [`write_openfoam_alpha`]: `(patch name,
/// boundary condition type)` for the box faces as the scene's `[boundary]`
/// names them (`bottom` z = 0, `top` z = Lz, `sides` the four side faces),
/// all `zeroGradient`.
pub const DEFAULT_ALPHA_PATCHES: [(&str, &str); 3] =
    [("bottom", "zeroGradient"), ("top", "zeroGradient"), ("sides", "zeroGradient")];

/// Write `alpha` (one metal fraction per cell of `grid`, dimensionless) as
/// the OpenFOAM `volScalarField` `field_name` at `path` (text format, values
/// written so that they read back bit for bit), with the patches of
/// [`DEFAULT_ALPHA_PATCHES`]. The internal field is a
/// `nonuniform List<scalar>` in blockMesh cell order for a single
/// `hex (0 1 2 3 4 5 6 7) (nx ny nz)` block: x fastest, then y, then z, the
/// order of [`Grid::index`].
pub fn write_openfoam_alpha(path: &Path, grid: &Grid, alpha: &[f64], field_name: &str) -> Result<(), FoamError> {
    write_openfoam_alpha_with(path, grid, alpha, field_name, &DEFAULT_ALPHA_PATCHES, true)
}

/// [`write_openfoam_alpha`] with the `boundaryField` patches given as
/// `(patch name, type)` pairs and a choice of text (`ascii`) or binary
/// format (`path` ending in `.gz` writes it gzip-compressed). Types that
/// need a value get a uniform 0: `fixedValue` (`value`), `inletOutlet`
/// (`inletValue` and `value`); `cyclic`, `zeroGradient`, `empty`,
/// `symmetryPlane` and the like get their `type` only.
///
/// An `alpha` whose length is not `grid.cells()` is refused with a
/// [`FoamError::Io`] of kind `InvalidInput` and nothing is written.
pub fn write_openfoam_alpha_with(
    path: &Path,
    grid: &Grid,
    alpha: &[f64],
    field_name: &str,
    patches: &[(&str, &str)],
    ascii: bool,
) -> Result<(), FoamError> {
    if alpha.len() != grid.cells() {
        let msg = format!("{} alpha values for a grid of {} cells", alpha.len(), grid.cells());
        return Err(FoamError::Io {
            file: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, msg),
        });
    }
    let zero = || vec![Value::Word("uniform".into()), Value::Num(0.0)];
    let mut boundary = Dict::new();
    for &(name, kind) in patches {
        let mut p = Dict::new();
        p.set("type", vec![Value::Word(kind.into())]);
        match kind {
            "fixedValue" => p.set("value", zero()),
            "inletOutlet" => {
                p.set("inletValue", zero());
                p.set("value", zero());
            }
            _ => {}
        }
        boundary.insert(name, EntryValue::Dict(p));
    }
    let field = VolField {
        class: "volScalarField".into(),
        object: field_name.into(),
        dimensions: Dimensions::NONE,
        internal: FieldData::Scalars(alpha.to_vec()),
        boundary,
    };
    write_vol_field(path, &field, ascii)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::foam::read_vol_field;
    use proptest::prelude::*;

    fn ball(r: f64) -> f64 {
        4.0 / 3.0 * PI * r * r * r
    }

    /// A small deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    // ---- independent reference: nested adaptive Gauss–Kronrod (G7/K15) ----

    const XK: [f64; 8] = [
        0.991_455_371_120_812_6,
        0.949_107_912_342_758_5,
        0.864_864_423_359_769_1,
        0.741_531_185_599_394_4,
        0.586_087_235_467_691_1,
        0.405_845_151_377_397_2,
        0.207_784_955_007_898_5,
        0.0,
    ];
    const WK: [f64; 8] = [
        0.022_935_322_010_529_22,
        0.063_092_092_629_978_55,
        0.104_790_010_322_250_2,
        0.140_653_259_715_525_9,
        0.169_004_726_639_267_9,
        0.190_350_578_064_785_4,
        0.204_432_940_075_298_9,
        0.209_482_141_084_727_8,
    ];
    const WG: [f64; 4] =
        [0.129_484_966_168_869_7, 0.279_705_391_489_276_7, 0.381_830_050_505_118_9, 0.417_959_183_673_469_4];

    fn gk15(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
        let (m, hw) = (0.5 * (a + b), 0.5 * (b - a));
        let fc = f(m);
        let (mut k, mut g) = (WK[7] * fc, WG[3] * fc);
        for n in 0..7 {
            let s = f(m - hw * XK[n]) + f(m + hw * XK[n]);
            k += WK[n] * s;
            if n % 2 == 1 {
                g += WG[n / 2] * s;
            }
        }
        (k * hw, ((k - g) * hw).abs())
    }

    fn adapt(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32) -> f64 {
        let (v, e) = gk15(f, a, b);
        // Stop at the tolerance or at the rounding level of this piece.
        if e <= tol || e <= 1e-15 * v.abs() || depth == 0 {
            return v;
        }
        let m = 0.5 * (a + b);
        adapt(f, a, m, 0.5 * tol, depth - 1) + adapt(f, m, b, 0.5 * tol, depth - 1)
    }

    /// Integrate over `[a, b]` cut at the sorted `breaks` that fall inside.
    fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, mut breaks: Vec<f64>, tol: f64) -> f64 {
        breaks.retain(|&t| t > a && t < b && t.is_finite());
        breaks.sort_by(f64::total_cmp);
        let mut pts = vec![a];
        pts.extend(breaks);
        pts.push(b);
        let n = (pts.len() - 1) as f64;
        pts.windows(2).map(|w| adapt(f, w[0], w[1], tol / n, 30)).sum()
    }

    /// Area of the disk of radius `rho` about the origin inside
    /// `[y0, y1] x [z0, z1]`: ∫ chord dy with `y = rho sin θ`.
    fn disk_rect_area(rho: f64, y0: f64, y1: f64, z0: f64, z1: f64, tol: f64) -> f64 {
        let (ya, yb) = (y0.max(-rho), y1.min(rho));
        if ya.partial_cmp(&yb) != Some(std::cmp::Ordering::Less) || rho <= 0.0 {
            return 0.0;
        }
        let (ta, tb) = ((ya / rho).clamp(-1.0, 1.0).asin(), (yb / rho).clamp(-1.0, 1.0).asin());
        let chord = |t: f64| {
            let w = rho * t.cos();
            (z1.min(w) - z0.max(-w)).max(0.0) * w
        };
        let mut breaks = Vec::new();
        for z in [z0, z1] {
            if z.abs() < rho {
                let t = (z.abs() / rho).acos();
                breaks.extend([t, -t]);
            }
        }
        integrate(&chord, ta, tb, breaks, tol)
    }

    /// Reference volume of ball ∩ box by nested quadrature (box relative to
    /// the centre): ∫ area(x) dx with `x = r sin ψ`, cut where the area's
    /// derivative jumps.
    fn quad_volume(r: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
        let tol = 1e-15 * r * r * r;
        let (xa, xb) = (lo[0].max(-r), hi[0].min(r));
        if xa.partial_cmp(&xb) != Some(std::cmp::Ordering::Less) {
            return 0.0;
        }
        let (pa, pb) = ((xa / r).clamp(-1.0, 1.0).asin(), (xb / r).clamp(-1.0, 1.0).asin());
        let area = |p: f64| {
            let rho = r * p.cos();
            disk_rect_area(rho, lo[1], hi[1], lo[2], hi[2], 1e-16 * r * r) * rho
        };
        let mut breaks = Vec::new();
        let mut add = |rho2: f64| {
            if rho2 < r * r && rho2 > 0.0 {
                let p = (rho2.sqrt() / r).acos();
                breaks.extend([p, -p]);
            }
        };
        for y in [lo[1], hi[1]] {
            add(y * y);
            for z in [lo[2], hi[2]] {
                add(y * y + z * z);
            }
        }
        for z in [lo[2], hi[2]] {
            add(z * z);
        }
        integrate(&area, pa, pb, breaks, tol)
    }

    // ---- the closed form ----

    #[test]
    fn quadrature_reference_is_itself_accurate() {
        let r = 1.3;
        let q = quad_volume(r, [-2.0; 3], [2.0; 3]);
        assert!((q - ball(r)).abs() < 1e-13 * ball(r), "{q} vs {}", ball(r));
        let cap = quad_volume(r, [-2.0, -2.0, 0.4], [2.0; 3]);
        let exact = PI * (r - 0.4) * (r - 0.4) * (2.0 * r + 0.4) / 3.0;
        assert!((cap - exact).abs() < 1e-13 * ball(r));
    }

    #[test]
    fn whole_ball_in_a_big_box() {
        for (c, r) in [([0.0; 3], 1.0), ([3.0, -2.0, 7.5], 0.37), ([1e-5, 2e-5, 3e-5], 1.1e-5)] {
            let v = sphere_box_volume(c, r, [-10.0; 3], [10.0; 3]);
            assert!((v - ball(r)).abs() <= 1e-14 * ball(r), "{v} vs {}", ball(r));
            let v = sphere_box_volume(c, r, [f64::NEG_INFINITY; 3], [f64::INFINITY; 3]);
            assert!((v - ball(r)).abs() <= 1e-14 * ball(r));
        }
    }

    #[test]
    fn corner_formula_special_values() {
        let r = 2.0;
        let eighth = octant_corner(r, 0.0, 0.0, 0.0);
        assert!((eighth - ball(r) / 8.0).abs() <= 1e-15 * ball(r));
        for c in [0.0, 0.3, 1.0, 1.9, 1.999_999] {
            let quarter_cap = PI * (r - c) * (r - c) * (2.0 * r + c) / 12.0;
            for v in [octant_corner(r, 0.0, 0.0, c), octant_corner(r, c, 0.0, 0.0), octant_corner(r, 0.0, c, 0.0)] {
                assert!((v - quarter_cap).abs() <= 1e-15 * ball(r), "c={c}: {v} vs {quarter_cap}");
            }
        }
        assert_eq!(octant_corner(r, 2.0, 0.0, 0.0), 0.0);
        assert_eq!(octant_corner(r, 1.5, 1.5, 0.0), 0.0);
    }

    #[test]
    fn half_spaces_and_octants() {
        let (c, r) = ([0.25, -0.5, 1.0], 0.8);
        let big = 5.0;
        for d in 0..3 {
            let mut hi = [big; 3];
            hi[d] = c[d];
            let half = sphere_box_volume(c, r, [-big; 3], hi);
            assert!((half - ball(r) / 2.0).abs() <= 1e-15 * ball(r), "axis {d}: {half}");
            let mut lo = [-big; 3];
            lo[d] = c[d];
            let other = sphere_box_volume(c, r, lo, [big; 3]);
            assert!((other - ball(r) / 2.0).abs() <= 1e-15 * ball(r));
        }
        for n in 0..8 {
            let mut lo = [-big; 3];
            let mut hi = [big; 3];
            for d in 0..3 {
                if n >> d & 1 == 0 {
                    hi[d] = c[d];
                } else {
                    lo[d] = c[d];
                }
            }
            let v = sphere_box_volume(c, r, lo, hi);
            assert!((v - ball(r) / 8.0).abs() <= 1e-15 * ball(r), "octant {n}: {v}");
        }
        // Caps through a plane off the centre.
        let cap = sphere_box_volume(c, r, [-big, -big, c[2] + 0.3], [big; 3]);
        let exact = PI * (r - 0.3) * (r - 0.3) * (2.0 * r + 0.3) / 3.0;
        assert!((cap - exact).abs() <= 2e-15 * ball(r));
    }

    #[test]
    fn degenerate_and_tangent_boxes() {
        let (c, r) = ([0.0; 3], 1.0);
        assert_eq!(sphere_box_volume(c, r, [0.5, 0.0, 0.0], [0.5, 1.0, 1.0]), 0.0);
        assert_eq!(sphere_box_volume(c, r, [0.5, 0.0, 0.0], [0.4, 1.0, 1.0]), 0.0);
        assert_eq!(sphere_box_volume(c, r, [1.0, -1.0, -1.0], [2.0, 1.0, 1.0]), 0.0);
        assert_eq!(sphere_box_volume(c, 0.0, [-1.0; 3], [1.0; 3]), 0.0);
        assert_eq!(sphere_box_volume(c, -1.0, [-1.0; 3], [1.0; 3]), 0.0);
        assert_eq!(sphere_box_volume(c, f64::NAN, [-1.0; 3], [1.0; 3]), 0.0);
        // A box inside the ball is its own volume exactly.
        assert_eq!(sphere_box_volume(c, r, [0.1, 0.2, 0.3], [0.3, 0.4, 0.5]), (0.3 - 0.1) * (0.4 - 0.2) * (0.5 - 0.3));
        let v = sphere_box_volume(c, r, [0.1, 0.2, -0.3], [0.3, 0.4, 0.2]);
        assert!((v - 0.2 * 0.2 * 0.5).abs() <= 1e-16);
        // A box whose edge line is tangent to the sphere (x² + y² = r²).
        let s = std::f64::consts::FRAC_1_SQRT_2;
        for (lo, hi) in [
            ([s - 0.2, s - 0.2, -0.1], [s, s, 0.1]),
            ([s - 1e-9, s - 1e-9, -1.0], [s, s, 1.0]),
            ([0.6, 0.8 - 1e-3, -0.05], [0.6 + 1e-3, 0.8, 0.05]),
            ([0.0, 0.0, 0.999_999], [0.01, 0.01, 1.0]),
        ] {
            let v = sphere_box_volume(c, r, lo, hi);
            let q = quad_volume(r, lo, hi);
            assert!((v - q).abs() <= 1e-14 * ball(r), "{lo:?} {hi:?}: {v} vs {q}");
        }
    }

    #[test]
    fn random_boxes_match_quadrature() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut worst: f64 = 0.0;
        for _ in 0..300 {
            let r = rng.range(0.2, 2.0);
            let c = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
            let mut lo = [0.0; 3];
            let mut hi = [0.0; 3];
            for d in 0..3 {
                let a = rng.range(-3.0, 3.0);
                let b = a + rng.range(0.0, 2.5) * rng.next();
                (lo[d], hi[d]) = (a, b);
            }
            let v = sphere_box_volume(c, r, lo, hi);
            let rel = |p: [f64; 3]| [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            let q = quad_volume(r, rel(lo), rel(hi));
            let err = (v - q).abs() / ball(r);
            worst = worst.max(err);
            assert!(err <= 1e-13, "r={r} c={c:?} {lo:?} {hi:?}: {v} vs {q}");
        }
        eprintln!("random boxes: worst |closed form - quadrature| / ball volume = {worst:.2e}");
    }

    // ---- the grid ----

    fn alpha_sum(grid: &Grid, alpha: &[f64]) -> f64 {
        alpha.iter().sum::<f64>() * grid.cell_volume()
    }

    #[test]
    fn sphere_on_a_vertex_gives_each_cell_an_eighth() {
        let h = 2e-6;
        let grid = Grid { nx: 2, ny: 2, nz: 2, cell_size: h };
        let r = 0.9 * h;
        let mut alpha = vec![0.0; 8];
        let rep = add_spheres(&grid, &[[h, h, h]], &[r], &mut alpha);
        let eighth = ball(r) / 8.0 / grid.cell_volume();
        for &a in &alpha {
            assert!((a - eighth).abs() <= 1e-15 * 8.0 * eighth, "{a} vs {eighth}");
            assert_eq!(a, alpha[0]);
        }
        assert_eq!(rep.cell_sphere_pairs, 8);
        assert_eq!(rep.clipped_volume_m3, 0.0);
    }

    #[test]
    fn off_centre_sphere_over_eight_cells_matches_quadrature() {
        let h = 1.0;
        let grid = Grid { nx: 2, ny: 2, nz: 2, cell_size: h };
        let (c, r) = ([1.13, 0.91, 1.07], 0.83);
        let mut alpha = vec![0.0; 8];
        add_spheres(&grid, &[c], &[r], &mut alpha);
        let mut worst: f64 = 0.0;
        for k in 0..2 {
            for j in 0..2 {
                for i in 0..2 {
                    let lo = [i as f64 - c[0], j as f64 - c[1], k as f64 - c[2]];
                    let hi = [lo[0] + h, lo[1] + h, lo[2] + h];
                    let q = quad_volume(r, lo, hi) / grid.cell_volume();
                    let a = alpha[grid.index(i, j, k)];
                    worst = worst.max((a - q).abs());
                    assert!((a - q).abs() <= 1e-10, "cell {i} {j} {k}: {a} vs {q}");
                }
            }
        }
        eprintln!("eight cells: worst |alpha - quadrature| = {worst:.2e} of the cell volume");
    }

    /// Random spheres that do not overlap each other (centres at least the
    /// sum of radii apart), all inside `[0, L]` in z.
    fn random_spheres(
        rng: &mut Rng,
        n: usize,
        size: [f64; 3],
        rmin: f64,
        rmax: f64,
        margin_xy: bool,
    ) -> Vec<([f64; 3], f64)> {
        let mut out: Vec<([f64; 3], f64)> = Vec::new();
        let mut tries = 0;
        while out.len() < n && tries < 1_000_000 {
            tries += 1;
            let r = rng.range(rmin, rmax);
            let m = if margin_xy { r } else { 0.0 };
            let c = [rng.range(m, size[0] - m), rng.range(m, size[1] - m), rng.range(r, size[2] - r)];
            let clear = out.iter().all(|(q, s)| {
                // Periodic distance in x and y.
                let mut d2 = 0.0;
                for d in 0..3 {
                    let mut dd = (c[d] - q[d]).abs();
                    if d < 2 {
                        dd = dd.min(size[d] - dd);
                    }
                    d2 += dd * dd;
                }
                d2 > (r + s) * (r + s)
            });
            if clear {
                out.push((c, r));
            }
        }
        assert_eq!(out.len(), n);
        out
    }

    #[test]
    fn random_spheres_inside_conserve_volume() {
        let grid = Grid { nx: 40, ny: 30, nz: 25, cell_size: 2e-6 };
        let mut rng = Rng(42);
        let spheres = random_spheres(&mut rng, 50, grid.extent(), 3e-6, 9e-6, true);
        let (centres, radii): (Vec<_>, Vec<_>) = spheres.into_iter().unzip();
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &centres, &radii, &mut alpha);
        let exact: f64 = radii.iter().map(|&r| ball(r)).sum();
        let sum = alpha_sum(&grid, &alpha);
        assert!((sum - exact).abs() <= 1e-9 * exact, "{sum} vs {exact}");
        assert!((rep.particle_volume_m3 - exact).abs() <= 1e-14 * exact);
        assert!((rep.deposited_volume_m3 - exact).abs() <= 1e-9 * exact);
        assert_eq!(rep.clipped_volume_m3, 0.0);
        assert_eq!(rep.capped_cells, 0);
        assert_eq!(rep.particles, 50);
        assert!(rep.max_raw_alpha <= 1.0 && rep.max_raw_alpha == 1.0);
        eprintln!("50 spheres: |Σα V - Σ 4/3 π r³| / Σ = {:.2e}", (sum - exact).abs() / exact);
    }

    #[test]
    fn spheres_cut_by_periodic_sides_conserve_volume() {
        let grid = Grid { nx: 20, ny: 16, nz: 12, cell_size: 2e-6 };
        let [lx, ly, _] = grid.extent();
        let r = 7e-6;
        let z = 12e-6;
        // Across x = 0, across y = Ly, across the corner x = 0, y = 0, and
        // one whose centre lies outside the domain (x < 0).
        let centres = [[1e-6, 15e-6, z], [20e-6, ly - 2e-6, z], [0.5e-6, 0.3e-6, z], [lx + 9e-6 - 2.0 * lx, 17e-6, z]];
        for c in &centres {
            let mut alpha = vec![0.0; grid.cells()];
            let rep = add_spheres(&grid, &[*c], &[r], &mut alpha);
            let sum = alpha_sum(&grid, &alpha);
            assert!((sum - ball(r)).abs() <= 1e-9 * ball(r), "{c:?}: {sum} vs {}", ball(r));
            assert_eq!(rep.capped_cells, 0);
            // The image really lands on the far side.
            assert!(alpha.iter().all(|&a| a <= 1.0));
        }
        // The corner case puts metal in all four corner columns.
        let mut alpha = vec![0.0; grid.cells()];
        add_spheres(&grid, &[centres[2]], &[r], &mut alpha);
        let k = 6;
        for (i, j) in [(0, 0), (grid.nx - 1, 0), (0, grid.ny - 1), (grid.nx - 1, grid.ny - 1)] {
            assert!(alpha[grid.index(i, j, k)] > 0.5, "corner column {i} {j}");
        }
        // Many random spheres cut by the sides, all at once.
        let mut rng = Rng(7);
        let spheres = random_spheres(&mut rng, 30, grid.extent(), 2e-6, 5e-6, false);
        let (centres, radii): (Vec<_>, Vec<_>) = spheres.into_iter().unzip();
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &centres, &radii, &mut alpha);
        let exact: f64 = radii.iter().map(|&r| ball(r)).sum();
        assert!((alpha_sum(&grid, &alpha) - exact).abs() <= 1e-9 * exact);
        assert_eq!(rep.capped_cells, 0);
    }

    #[test]
    fn z_clipping_is_reported() {
        let grid = Grid { nx: 10, ny: 10, nz: 5, cell_size: 1e-6 };
        let r = 2e-6;
        // Centre at z = 0.5 um: the part below z = 0 is a cap of height 1.5 um.
        let c = [5e-6, 5e-6, 0.5e-6];
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &[c], &[r], &mut alpha);
        let hcap = r - c[2];
        let lost = PI * hcap * hcap * (3.0 * r - hcap) / 3.0;
        assert!((rep.clipped_volume_m3 - lost).abs() <= 1e-12 * ball(r), "{} vs {lost}", rep.clipped_volume_m3);
        let sum = alpha_sum(&grid, &alpha);
        assert!((sum - (ball(r) - lost)).abs() <= 1e-12 * ball(r));
        assert!((rep.deposited_volume_m3 - sum).abs() <= 1e-12 * ball(r));
        // Above the top: a sphere entirely above is all clipped.
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &[[5e-6, 5e-6, 9e-6]], &[r], &mut alpha);
        assert!((rep.clipped_volume_m3 - ball(r)).abs() <= 1e-14 * ball(r));
        assert!(alpha.iter().all(|&a| a == 0.0));
        // Half above the top.
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &[[5e-6, 5e-6, 5e-6]], &[r], &mut alpha);
        assert!((rep.clipped_volume_m3 - ball(r) / 2.0).abs() <= 1e-14 * ball(r));
    }

    #[test]
    fn overlap_is_capped_and_reported() {
        let grid = Grid { nx: 12, ny: 12, nz: 12, cell_size: 1e-6 };
        let r = 3e-6;
        let centres = [[6e-6, 6e-6, 6e-6], [7.5e-6, 6e-6, 6e-6]];
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(&grid, &centres, &[r, r], &mut alpha);
        assert!(rep.capped_cells > 0);
        assert!(rep.max_raw_alpha > 1.5);
        assert!(alpha.iter().all(|&a| (0.0..=1.0).contains(&a)));
        // The union of two balls of radius r, d apart: 2 V - lens.
        let d = 1.5e-6;
        let lens = PI * (4.0 * r + d) * (2.0 * r - d) * (2.0 * r - d) / 12.0;
        let sum = alpha_sum(&grid, &alpha);
        assert!((rep.capped_volume_m3 - (2.0 * ball(r) - sum)).abs() <= 1e-12 * ball(r));
        assert!((rep.deposited_volume_m3 - sum).abs() <= 1e-12 * ball(r));
        // Capping per cell cannot remove less than the lens (cells partly
        // covered by one ball keep their fraction), and not more.
        assert!(rep.capped_volume_m3 <= lens * (1.0 + 1e-12), "{} vs lens {lens}", rep.capped_volume_m3);
        assert!(rep.capped_volume_m3 > 0.5 * lens);
        // Existing metal: a full substrate below caps too.
        let mut alpha = crate::geometry::substrate_alpha(&grid, 4e-6);
        let before = alpha_sum(&grid, &alpha);
        let rep = add_spheres(&grid, &[[6e-6, 6e-6, 4e-6]], &[r], &mut alpha);
        assert!(alpha.iter().all(|&a| a <= 1.0));
        assert!((rep.capped_volume_m3 - ball(r) / 2.0).abs() <= 1e-12 * ball(r));
        assert!((alpha_sum(&grid, &alpha) - before - ball(r) / 2.0).abs() <= 1e-12 * ball(r));
    }

    #[test]
    fn bad_particles_are_skipped() {
        let grid = Grid { nx: 4, ny: 4, nz: 4, cell_size: 1.0 };
        let mut alpha = vec![0.0; grid.cells()];
        let rep = add_spheres(
            &grid,
            &[[2.0; 3], [f64::NAN, 1.0, 1.0], [2.0; 3], [2.0; 3]],
            &[0.5, 0.5, -1.0, f64::INFINITY],
            &mut alpha,
        );
        assert_eq!((rep.particles, rep.skipped), (4, 3));
        assert!((alpha_sum(&grid, &alpha) - ball(0.5)).abs() < 1e-14);
    }

    #[test]
    fn result_does_not_depend_on_thread_count() {
        let grid = Grid { nx: 30, ny: 30, nz: 20, cell_size: 2e-6 };
        let mut rng = Rng(123);
        let mut centres = Vec::new();
        let mut radii = Vec::new();
        for _ in 0..200 {
            centres.push([rng.range(-5e-6, 65e-6), rng.range(-5e-6, 65e-6), rng.range(-5e-6, 45e-6)]);
            radii.push(rng.range(3e-6, 12e-6));
        }
        let base = crate::geometry::substrate_alpha(&grid, 7e-6);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
            pool.install(|| {
                let mut alpha = base.clone();
                let rep = add_spheres(&grid, &centres, &radii, &mut alpha);
                (alpha, rep)
            })
        };
        let (a1, r1) = run(1);
        for threads in [2, 3, 8] {
            let (a, r) = run(threads);
            assert!(a1.iter().zip(&a).all(|(x, y)| x.to_bits() == y.to_bits()), "{threads} threads");
            assert_eq!(r1.deposited_volume_m3.to_bits(), r.deposited_volume_m3.to_bits());
            assert_eq!(r1.capped_volume_m3.to_bits(), r.capped_volume_m3.to_bits());
            assert_eq!(r1, r);
        }
        assert!(r1.capped_cells > 0 && r1.clipped_volume_m3 > 0.0);
    }

    /// Throughput on 3000 particles of r ≈ 10 µm on a 2 µm grid: run with
    /// `cargo test --release --lib geometry::alpha::tests::throughput -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn throughput() {
        let grid = Grid { nx: 250, ny: 250, nz: 100, cell_size: 2e-6 };
        let mut rng = Rng(2024);
        let mut centres = Vec::new();
        let mut radii = Vec::new();
        for _ in 0..3000 {
            centres.push([rng.range(0.0, 500e-6), rng.range(0.0, 500e-6), rng.range(10e-6, 190e-6)]);
            radii.push(rng.range(8e-6, 12e-6));
        }
        for threads in [1, rayon::current_num_threads()] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
            let mut alpha = vec![0.0; grid.cells()];
            let t = std::time::Instant::now();
            let rep = pool.install(|| add_spheres(&grid, &centres, &radii, &mut alpha));
            let s = t.elapsed().as_secs_f64();
            eprintln!(
                "{threads} threads: {:.3} s, {} pairs, {:.3e} pairs/s, {:.0} particles/s",
                s,
                rep.cell_sphere_pairs,
                rep.cell_sphere_pairs as f64 / s,
                3000.0 / s
            );
        }
    }

    // ---- OpenFOAM output ----

    #[test]
    fn openfoam_alpha_reads_back_bit_exact() {
        let grid = Grid { nx: 6, ny: 5, nz: 4, cell_size: 2e-6 };
        let mut alpha = crate::geometry::substrate_alpha(&grid, 2.5e-6);
        add_spheres(&grid, &[[5e-6, 4e-6, 4e-6], [0.5e-6, 9.7e-6, 5e-6]], &[2.7e-6, 1.9e-6], &mut alpha);
        alpha[3] = 1.0 / 3.0;
        alpha[4] = 1e-300;
        let dir = tempfile::tempdir().expect("temp dir");
        for (name, ascii) in [("alpha.metal", true), ("alpha.bin", false), ("alpha.gz", true)] {
            let path = dir.path().join(name);
            if ascii && name == "alpha.metal" {
                write_openfoam_alpha(&path, &grid, &alpha, "alpha.metal").expect("write");
            } else {
                let patches = [("xMin", "cyclic"), ("top", "inletOutlet"), ("bottom", "fixedValue")];
                write_openfoam_alpha_with(&path, &grid, &alpha, "alpha.metal", &patches, ascii).expect("write");
            }
            let back = read_vol_field(&path).expect("read");
            assert_eq!(back.class, "volScalarField");
            assert_eq!(back.object, "alpha.metal");
            assert_eq!(back.dimensions, Dimensions::NONE);
            let FieldData::Scalars(v) = &back.internal else { panic!("not a scalar list: {:?}", back.internal) };
            assert_eq!(v.len(), grid.cells());
            assert!(v.iter().zip(&alpha).all(|(a, b)| a.to_bits() == b.to_bits()), "{name}");
            if name == "alpha.metal" {
                for p in ["bottom", "top", "sides"] {
                    assert_eq!(back.boundary.word(&format!("{p}/type")), Some("zeroGradient"), "{p}");
                }
                let text = std::fs::read_to_string(&path).expect("text");
                assert!(text.contains("nonuniform List<scalar>"), "{text}");
            } else {
                assert_eq!(back.boundary.word("xMin/type"), Some("cyclic"));
                assert_eq!(back.boundary.word("top/type"), Some("inletOutlet"));
                assert!(back.boundary.dict("top").and_then(|d| d.get("inletValue")).is_some());
                assert!(back.boundary.dict("bottom").and_then(|d| d.get("value")).is_some());
            }
        }
        // Wrong length: refused, nothing written.
        let path = dir.path().join("short");
        assert!(write_openfoam_alpha(&path, &grid, &alpha[1..], "alpha").is_err());
        assert!(!path.exists());
    }

    // ---- properties ----

    fn arb_case() -> impl Strategy<Value = ([f64; 3], f64, [f64; 3], [f64; 3])> {
        (
            prop::array::uniform3(-1.0f64..1.0),
            0.05f64..2.0,
            prop::array::uniform3(-3.0f64..3.0),
            prop::array::uniform3(0.0f64..3.0),
        )
            .prop_map(|(c, r, lo, size)| (c, r, lo, [lo[0] + size[0], lo[1] + size[1], lo[2] + size[2]]))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn split_box_is_additive((c, r, lo, hi) in arb_case(), axis in 0usize..3, t in 0.0f64..1.0) {
            let cut = lo[axis] + t * (hi[axis] - lo[axis]);
            let (mut hi1, mut lo2) = (hi, lo);
            hi1[axis] = cut;
            lo2[axis] = cut;
            let whole = sphere_box_volume(c, r, lo, hi);
            let parts = sphere_box_volume(c, r, lo, hi1) + sphere_box_volume(c, r, lo2, hi);
            prop_assert!((whole - parts).abs() <= 1e-14 * ball(r), "{} vs {}", whole, parts);
            prop_assert!(whole >= 0.0 && whole <= ball(r) * (1.0 + 1e-15));
            let box_volume = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
            prop_assert!(whole <= box_volume * (1.0 + 1e-14) + 1e-15 * ball(r));
        }

        #[test]
        fn box_and_complement_make_the_ball((c, r, lo, hi) in arb_case()) {
            // K = a cube holding the ball; K minus the box is six boxes.
            let k_lo = [c[0] - 2.0 * r - 4.0, c[1] - 2.0 * r - 4.0, c[2] - 2.0 * r - 4.0];
            let k_hi = [c[0] + 2.0 * r + 4.0, c[1] + 2.0 * r + 4.0, c[2] + 2.0 * r + 4.0];
            let v = |a: [f64; 3], b: [f64; 3]| sphere_box_volume(c, r, a, b);
            let inner = v(lo, hi);
            let outside = v(k_lo, [lo[0], k_hi[1], k_hi[2]])
                + v([hi[0], k_lo[1], k_lo[2]], k_hi)
                + v([lo[0], k_lo[1], k_lo[2]], [hi[0], lo[1], k_hi[2]])
                + v([lo[0], hi[1], k_lo[2]], [hi[0], k_hi[1], k_hi[2]])
                + v([lo[0], lo[1], k_lo[2]], [hi[0], hi[1], lo[2]])
                + v([lo[0], lo[1], hi[2]], [hi[0], hi[1], k_hi[2]]);
            prop_assert!((inner + outside - ball(r)).abs() <= 2e-14 * ball(r), "{} + {} vs {}", inner, outside, ball(r));
        }

        #[test]
        fn reflection_about_the_centre((c, r, lo, hi) in arb_case(), axis in 0usize..3) {
            let (mut lo2, mut hi2) = (lo, hi);
            lo2[axis] = 2.0 * c[axis] - hi[axis];
            hi2[axis] = 2.0 * c[axis] - lo[axis];
            let a = sphere_box_volume(c, r, lo, hi);
            let b = sphere_box_volume(c, r, lo2, hi2);
            prop_assert!((a - b).abs() <= 1e-14 * ball(r));
        }
    }
}
