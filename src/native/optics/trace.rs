//! Ray tracing through the VOF metal fraction with Fresnel absorption and
//! specular reflection.
//!
//! Each ray is marched cell by cell with the 3-D digital differential
//! analyser of Amanatides & Woo (1987), "A fast voxel traversal algorithm
//! for ray tracing", Eurographics '87, 3-10. Cells are classified by their
//! metal fraction `alpha` with a tolerance `tol`:
//!
//! - gas (`alpha <= tol`): the ray passes;
//! - dust (`tol < alpha < 1/2` with no cell of at least 1/2 among its 26
//!   neighbours): the ray passes. Such a cell is no resolved surface but a
//!   sub-cell wisp of metal (spatter mist, the tail of a ligament); as a
//!   cloud of droplets of the cell's size it is optically thin (optical
//!   depth about `1.5 alpha`), and as a surface it would put a full hit's
//!   power into a cell of almost no heat capacity;
//! - mixed (`tol < alpha < 1 - tol`, not dust): the cell's PLIC plane `m . x = c`
//!   (unit-cell coordinates from the cell's lower corner, metal where
//!   `m . x <= c`; `m` the Youngs normal of [`youngs3`], out of the metal,
//!   `|m|_1 = 1`; `c` from [`cube_cell_alpha`] so the plane holds `alpha`) is
//!   hit where the ray crosses it moving into the metal (`m . d < 0`) inside
//!   the cell; a ray that enters the cell already on the metal side of the
//!   plane (the planes of neighbouring cells need not meet) hits at its
//!   entry point. A mixed cell whose Youngs normal vanishes is treated as
//!   full if `alpha >= 1/2`, else as gas;
//! - full (`alpha >= 1 - tol`): the ray hits the face it enters by, with the
//!   face normal (a ray entering the box straight into a full cell hits the
//!   box face, and its reflection leaves the box). A ray whose origin lies
//!   inside a full cell hits at its origin at normal incidence.
//!
//! At a hit with incidence cosine `cos = -d . n` the cell receives
//! `P A(cos)` ([`fresnel_absorptance`]) and the ray goes on from the hit
//! point with `P (1 - A)` along `d - 2 (d . n) n` (specular reflection). A
//! ray ends when it leaves the box (its power is escaped), or when it has
//! hit `max_bounces` times or its power has fallen below
//! `min_power_fraction` of its start: that remainder is booked as escaped
//! too, and also as `truncated_w` so it can be told apart.
//!
//! The rays are traced in parallel in fixed chunks; each chunk records its
//! hits in order and the deposits and ledger sums are added serially in ray
//! order afterwards, so the result is bit for bit the same for any number of
//! threads (and the same as a serial trace).

use super::fresnel::{fresnel_absorptance, RefractiveIndex};
use super::OpticsError;
use crate::mesh::vector::{add, dot, norm, scale, sub};
use crate::mesh::{CellBox, Grid};
use crate::native::vof::plic3d::{cube_cell_alpha, youngs3, Padded3};
use crate::native::vof::Boundary;
use rayon::prelude::*;

/// Rays per parallel chunk (fixed, so the summation order never depends on
/// the thread count).
const CHUNK: usize = 256;

/// No plane: the cell is not a mixed cell.
const NO_PLANE: u32 = u32::MAX;

/// One ray: start point, direction and power.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point, m (inside or outside the box).
    pub origin: [f64; 3],
    /// Direction (normalised by [`trace`]; must be non-zero).
    pub direction: [f64; 3],
    /// Power, W (>= 0).
    pub power: f64,
}

/// How rays are followed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSettings {
    /// Most surface hits per ray (>= 1); what is left after it is truncated.
    pub max_bounces: usize,
    /// A ray whose power falls below this fraction of its start power is
    /// stopped and its remainder truncated (in [0, 1)).
    pub min_power_fraction: f64,
    /// Metal-fraction tolerance of gas / full cells (in (0, 0.5)).
    pub tol: f64,
}

impl Default for TraceSettings {
    fn default() -> Self {
        TraceSettings { max_bounces: 32, min_power_fraction: 1e-6, tol: 1e-6 }
    }
}

impl TraceSettings {
    /// Whether the settings are in range.
    pub fn check(&self) -> Result<(), OpticsError> {
        if self.max_bounces == 0 {
            return Err(OpticsError::InvalidSetting { name: "max_bounces", value: 0.0, why: "need at least 1" });
        }
        let f = self.min_power_fraction;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            return Err(OpticsError::InvalidSetting { name: "min_power_fraction", value: f, why: "need [0, 1)" });
        }
        let t = self.tol;
        if !(t.is_finite() && t > 0.0 && t < 0.5) {
            return Err(OpticsError::InvalidSetting { name: "tol", value: t, why: "need (0, 0.5)" });
        }
        Ok(())
    }
}

/// Where the power of a trace went, W. `emitted_w = absorbed_w + escaped_w`
/// to round-off; `truncated_w` is the part of `escaped_w` left in rays
/// stopped by the bounce limit or the power floor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceLedger {
    /// Sum of the rays' start powers, W.
    pub emitted_w: f64,
    /// Deposited in cells, W.
    pub absorbed_w: f64,
    /// Left the box, plus `truncated_w`, W.
    pub escaped_w: f64,
    /// Left in rays stopped by `max_bounces` or `min_power_fraction`, W.
    pub truncated_w: f64,
    /// Rays traced.
    pub rays: usize,
    /// Surface hits, all rays.
    pub hits: usize,
    /// Rays stopped by `max_bounces` (with power above the floor).
    pub max_bounces_reached: usize,
}

/// A mixed cell's interface.
#[derive(Debug, Clone, Copy)]
struct Plane {
    /// Youngs normal, `|m|_1 = 1`, out of the metal.
    m: [f64; 3],
    /// Plane constant: metal is `m . x <= c`, x in the unit cell.
    c: f64,
    /// `m / |m|_2`.
    unit: [f64; 3],
}

/// What a cell is to a ray.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Gas,
    Full,
    Mixed(Plane),
}

/// A surface hit found by the march.
struct Hit {
    /// Point, unit-cell coordinates (global).
    point: [f64; 3],
    /// Unit normal out of the metal.
    normal: [f64; 3],
    /// Cell that absorbs.
    cell: usize,
    /// Cell the reflected ray starts in.
    next: [isize; 3],
}

/// The traced field: classification and planes of the mixed cells.
struct Field<'a> {
    n: [isize; 3],
    grid: &'a Grid,
    alpha: &'a [f64],
    tol: f64,
    /// Per cell, the index into `planes` or `NO_PLANE`.
    plane_of: Vec<u32>,
    planes: Vec<Option<Plane>>,
}

impl<'a> Field<'a> {
    fn new(grid: &'a Grid, alpha: &'a [f64], tol: f64) -> Field<'a> {
        let mut pad = Padded3::default();
        pad.fill(grid, alpha, Boundary::Closed);
        let (nx, ny) = (grid.nx, grid.ny);
        let mixed: Vec<usize> = (0..grid.cells())
            .into_par_iter()
            .filter(|&p| alpha[p] > tol && alpha[p] < 1.0 - tol && !is_dust(grid, alpha, p))
            .collect();
        let planes: Vec<Option<Plane>> = mixed
            .par_iter()
            .map(|&p| {
                let (i, j, k) = (p % nx, (p / nx) % ny, p / (nx * ny));
                let pp = (i + 1) + pad.s[0] * (j + 1) + pad.s[1] * (k + 1);
                let m = youngs3(&pad, pp);
                let l2 = norm(m);
                if l2 <= 0.0 || !l2.is_finite() {
                    return None;
                }
                Some(Plane { m, c: cube_cell_alpha(m, alpha[p]), unit: scale(m, 1.0 / l2) })
            })
            .collect();
        let mut plane_of = vec![NO_PLANE; grid.cells()];
        for (q, &p) in mixed.iter().enumerate() {
            plane_of[p] = q as u32;
        }
        Field { n: [grid.nx as isize, grid.ny as isize, grid.nz as isize], grid, alpha, tol, plane_of, planes }
    }

    fn index(&self, c: [isize; 3]) -> usize {
        self.grid.index(c[0] as usize, c[1] as usize, c[2] as usize)
    }

    fn kind(&self, p: usize) -> Kind {
        let q = self.plane_of[p];
        if q != NO_PLANE {
            return match self.planes[q as usize] {
                Some(pl) => Kind::Mixed(pl),
                None if self.alpha[p] >= 0.5 => Kind::Full,
                None => Kind::Gas,
            };
        }
        if self.alpha[p] >= 1.0 - self.tol {
            Kind::Full
        } else {
            Kind::Gas
        }
    }

    fn inside(&self, c: [isize; 3]) -> bool {
        (0..3).all(|a| c[a] >= 0 && c[a] < self.n[a])
    }

    /// March from `o` (unit coordinates, inside cell `c`) along unit `d`
    /// to the first surface hit; `entry` is the axis by which `c` was
    /// entered, if any. `None`: the ray leaves the box.
    fn march(&self, o: [f64; 3], d: [f64; 3], mut c: [isize; 3], mut entry: Option<usize>) -> Option<Hit> {
        let mut step = [0isize; 3];
        let mut t_max = [f64::INFINITY; 3];
        let mut t_delta = [f64::INFINITY; 3];
        for a in 0..3 {
            if d[a] > 0.0 {
                step[a] = 1;
                t_max[a] = ((c[a] + 1) as f64 - o[a]) / d[a];
                t_delta[a] = 1.0 / d[a];
            } else if d[a] < 0.0 {
                step[a] = -1;
                t_max[a] = (c[a] as f64 - o[a]) / d[a];
                t_delta[a] = -1.0 / d[a];
            }
            t_max[a] = t_max[a].max(0.0);
        }
        // The point at parameter t along the ray.
        let at = |t: f64| add(o, scale(d, t));
        let mut t_in = 0.0;
        loop {
            let p = self.index(c);
            let t_out = t_max[0].min(t_max[1]).min(t_max[2]);
            match self.kind(p) {
                Kind::Gas => {}
                Kind::Full => {
                    let point = at(t_in);
                    return Some(match entry {
                        Some(a) => {
                            let mut normal = [0.0; 3];
                            normal[a] = -(step[a] as f64);
                            let mut next = c;
                            next[a] -= step[a];
                            Hit { point, normal, cell: p, next }
                        }
                        None => Hit { point, normal: scale(d, -1.0), cell: p, next: c },
                    });
                }
                Kind::Mixed(pl) => {
                    let dn = dot(pl.m, d);
                    if dn < 0.0 {
                        let corner = [c[0] as f64, c[1] as f64, c[2] as f64];
                        let local = |t: f64| sub(at(t), corner);
                        let s_out = dot(pl.m, local(t_out)) - pl.c;
                        if s_out < 0.0 {
                            let s_in = dot(pl.m, local(t_in)) - pl.c;
                            let t = if s_in <= 0.0 { t_in } else { (t_in + s_in / -dn).min(t_out) };
                            return Some(Hit { point: at(t), normal: pl.unit, cell: p, next: c });
                        }
                    }
                }
            }
            // Step to the next cell (Amanatides & Woo).
            let a = if t_max[0] <= t_max[1] && t_max[0] <= t_max[2] {
                0
            } else if t_max[1] <= t_max[2] {
                1
            } else {
                2
            };
            t_in = t_max[a];
            c[a] += step[a];
            if !self.inside(c) {
                return None;
            }
            t_max[a] += t_delta[a];
            entry = Some(a);
        }
    }
}

/// A partly filled cell under one half with no cell of at least one half
/// among its 26 neighbours (the module doc's dust: rays pass it).
fn is_dust(grid: &Grid, alpha: &[f64], p: usize) -> bool {
    alpha[p] < 0.5 && !CellBox::half_full_near(grid, alpha, p)
}

/// One chunk's outcomes (in ray order) and hits (cell, W, in hit order).
type ChunkResult = (Vec<RayOutcome>, Vec<(usize, f64)>);

/// What one ray did.
#[derive(Debug, Clone, Copy, Default)]
struct RayOutcome {
    absorbed: f64,
    escaped: f64,
    truncated: f64,
    hits: usize,
    bounce_limited: bool,
}

/// Enter the box `[0, n]` (unit coordinates): start point, cell and entry
/// axis, or `None` if the ray misses it.
fn enter_box(o: [f64; 3], d: [f64; 3], n: [isize; 3]) -> Option<([f64; 3], [isize; 3], Option<usize>)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    let mut axis = None;
    for a in 0..3 {
        let hi = n[a] as f64;
        if d[a] == 0.0 {
            if o[a] < 0.0 || o[a] > hi {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((0.0 - o[a]) / d[a], (hi - o[a]) / d[a]);
        let (near, far) = if ta < tb { (ta, tb) } else { (tb, ta) };
        if near > t0 {
            t0 = near;
            axis = Some(a);
        }
        t1 = t1.min(far);
    }
    if t0 >= t1 {
        return None;
    }
    let p = add(o, scale(d, t0));
    let mut c = [0isize; 3];
    for a in 0..3 {
        c[a] = (p[a].floor() as isize).clamp(0, n[a] - 1);
    }
    if let Some(a) = axis {
        c[a] = if d[a] > 0.0 { 0 } else { n[a] - 1 };
    }
    Some((p, c, axis))
}

fn trace_one(
    field: &Field,
    ray: &Ray,
    index: RefractiveIndex,
    settings: &TraceSettings,
    h: f64,
    hits: &mut Vec<(usize, f64)>,
) -> RayOutcome {
    let mut out = RayOutcome::default();
    let p0 = ray.power;
    let mut power = p0;
    let mut d = scale(ray.direction, 1.0 / norm(ray.direction));
    let Some((mut o, mut c, mut entry)) = enter_box(scale(ray.origin, 1.0 / h), d, field.n) else {
        out.escaped = power;
        return out;
    };
    let floor = settings.min_power_fraction * p0;
    loop {
        let Some(hit) = field.march(o, d, c, entry) else {
            out.escaped += power;
            return out;
        };
        let cos = -dot(d, hit.normal);
        let absorbed = power * fresnel_absorptance(index, cos);
        hits.push((hit.cell, absorbed));
        out.absorbed += absorbed;
        out.hits += 1;
        power -= absorbed;
        // Specular reflection, renormalised against drift.
        let r = sub(d, scale(hit.normal, 2.0 * dot(d, hit.normal)));
        d = scale(r, 1.0 / norm(r));
        o = hit.point;
        c = hit.next;
        entry = None;
        if power < floor || power <= 0.0 {
            out.escaped += power;
            out.truncated += power;
            return out;
        }
        if out.hits >= settings.max_bounces {
            out.escaped += power;
            out.truncated += power;
            out.bounce_limited = true;
            return out;
        }
        if !field.inside(c) {
            out.escaped += power;
            return out;
        }
    }
}

fn check_inputs(
    grid: &Grid,
    alpha: &[f64],
    rays: &[Ray],
    index: RefractiveIndex,
    settings: &TraceSettings,
    deposit: &[f64],
) -> Result<(), OpticsError> {
    let h = grid.cell_size;
    if grid.cells() == 0 || !(h.is_finite() && h > 0.0) {
        return Err(OpticsError::BadGrid { nx: grid.nx, ny: grid.ny, nz: grid.nz, cell_size: h });
    }
    for (what, len) in [("alpha", alpha.len()), ("deposit", deposit.len())] {
        if len != grid.cells() {
            return Err(OpticsError::SizeMismatch { what, expected: grid.cells(), got: len });
        }
    }
    index.check()?;
    settings.check()?;
    for (i, r) in rays.iter().enumerate() {
        if !r.origin.iter().all(|x| x.is_finite()) {
            return Err(OpticsError::InvalidRay { index: i, why: "origin not finite" });
        }
        let l = norm(r.direction);
        if !(l.is_finite() && l > 0.0) {
            return Err(OpticsError::InvalidRay { index: i, why: "direction zero or not finite" });
        }
        if !(r.power.is_finite() && r.power >= 0.0) {
            return Err(OpticsError::InvalidRay { index: i, why: "power negative or not finite" });
        }
    }
    Ok(())
}

/// Trace `rays` through the metal fraction `alpha` of `grid` (1 metal, 0
/// gas), adding the absorbed power of every hit to `deposit[cell]` (W; not
/// cleared first) and returning where the power went (module docs for the
/// model). Deterministic and independent of the thread count.
pub fn trace(
    grid: &Grid,
    alpha: &[f64],
    rays: &[Ray],
    index: RefractiveIndex,
    settings: &TraceSettings,
    deposit: &mut [f64],
) -> Result<TraceLedger, OpticsError> {
    check_inputs(grid, alpha, rays, index, settings, deposit)?;
    let field = Field::new(grid, alpha, settings.tol);
    let h = grid.cell_size;
    let chunks: Vec<ChunkResult> = rays
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut hits = Vec::new();
            let outcomes = chunk.iter().map(|r| trace_one(&field, r, index, settings, h, &mut hits)).collect();
            (outcomes, hits)
        })
        .collect();
    let mut ledger = TraceLedger { rays: rays.len(), ..TraceLedger::default() };
    for (chunk, (outcomes, hits)) in rays.chunks(CHUNK).zip(&chunks) {
        for (r, o) in chunk.iter().zip(outcomes) {
            ledger.emitted_w += r.power;
            ledger.absorbed_w += o.absorbed;
            ledger.escaped_w += o.escaped;
            ledger.truncated_w += o.truncated;
            ledger.hits += o.hits;
            ledger.max_bounces_reached += o.bounce_limited as usize;
        }
        for &(p, w) in hits {
            deposit[p] += w;
        }
    }
    Ok(ledger)
}
