//! Native DEM of powder deposition: spheres with the contact laws of
//! LIGGGHTS 3.8.0 `pair_style gran model hertz tangential history
//! rolling_friction cdt|epsd` and `fix wall/gran` (formulas and sources in
//! [`contact`]), velocity-Verlet integration as `fix nve/sphere`
//! (solid spheres, I = 2/5 m r^2), periodic in x and y, open in z.
//!
//! Parallel and deterministic: pair forces are computed once per pair of a
//! half neighbour list (each pair slot independently, in parallel), then each
//! particle sums its pair slots, wall contacts, gravity and drag in a fixed
//! order. No atomics and no order-dependent reductions are used, so results
//! are bit-identical for a given input *and independent of the thread count*.
//!
//! Mesh walls are not periodic (as in LIGGGHTS, a mesh is seen where it is):
//! a floor mesh should cover the box [0,lx)x[0,ly).

mod contact;
mod neighbours;
#[cfg(test)]
mod tests;
mod walls;

use crate::mesh::vector::{add, dot, norm, scale, sub};
pub use crate::scene::deposit::rayleigh_time;
pub use crate::scene::deposit::{DragLaw, RollingModel};
use contact::{contact_force, Contact, History, Model};
use neighbours::{min_image, PairList};
use rayon::prelude::*;
use walls::{BinnedMesh, Found, WallState};

/// Parameters of the DEM (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct DemParams {
    /// Young's modulus E, Pa (> 0).
    pub young_modulus: f64,
    /// Poisson's ratio, (-1, 0.5).
    pub poisson_ratio: f64,
    /// Coefficient of restitution e, (0, 1]; e = 1 means no damping.
    pub restitution: f64,
    /// Coulomb friction coefficient mu (>= 0).
    pub friction: f64,
    /// Rolling friction coefficient mu_r (>= 0).
    pub rolling_friction: f64,
    /// Rolling resistance model (`cdt`, `epsd` or off).
    pub rolling_model: RollingModel,
    /// epsd viscous damping (`coefficientRollingViscousDamping`), [0, 1].
    pub rolling_damping: f64,
    /// Particle density, kg/m3.
    pub density: f64,
    /// Gravitational acceleration, m/s2.
    pub gravity: [f64; 3],
    /// Time step, s.
    pub dt: f64,
    /// Neighbour-list skin, m (>= 0); the list is rebuilt when a particle
    /// has moved more than skin/2 since the last build.
    pub skin: f64,
    /// One-way gas drag: (law, gas density kg/m3, gas viscosity Pa s, gas velocity m/s)
    pub drag: Option<(DragLaw, f64, f64, [f64; 3])>,
}

/// A wall (`fix wall/gran`): infinite radius and mass (R* = r, m* = m).
#[derive(Debug, Clone, PartialEq)]
pub enum Wall {
    /// horizontal plane z = z0 (m), particles above it (a particle whose
    /// centre is at or below z0 does not touch it)
    PlaneZ {
        /// Height z0 of the plane, m.
        z: f64,
    },
    /// triangle mesh (m), e.g. an STL floor; contacts with faces, edges and
    /// vertices (two-sided, as LIGGGHTS meshes; not periodic: it should cover
    /// the box). Contacts of one sphere with several triangles whose closest
    /// points coincide (shared edge or vertex) or lie on a closer contact's
    /// triangle (a coplanar neighbour across a seam) are merged into one, so a
    /// sphere on an edge, a vertex or a seam feels the force of a flat face.
    Mesh {
        /// Triangles, vertices in m.
        triangles: Vec<[[f64; 3]; 3]>,
    },
    /// A recoater (blade or roller) moving along +x: a moving wall with the
    /// same contact law, its surface velocity (travel, and the roller's
    /// turn) entering the relative velocity of the contact. Not periodic:
    /// it is seen where it is.
    Recoater { shape: RecoaterShape, path: RecoaterPath },
}

/// The shape of a [`Wall::Recoater`], in the x-z plane (it spans all y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecoaterShape {
    /// A vertical slab `thickness` (m) thick behind its front face, its
    /// lower edge at `z_edge` (m), reaching up without end.
    Blade { thickness: f64, z_edge: f64 },
    /// A cylinder of `radius` (m) along y, its axis at height `z_axis` (m),
    /// turning at `omega` (rad/s) about +y.
    Roller { radius: f64, z_axis: f64, omega: f64 },
}

/// A recoater's motion: its front face (blade) or axis (roller) is at `x0`
/// (m) until `start` (s), then moves along +x at `speed` (m/s) until it
/// reaches `stop_x` (m), where it stays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoaterPath {
    pub x0: f64,
    pub speed: f64,
    pub start: f64,
    pub stop_x: f64,
}

impl RecoaterPath {
    /// Position (m) and velocity (m/s) along x at time `t` (s).
    pub fn at(&self, t: f64) -> (f64, f64) {
        let x = self.x0 + self.speed * (t - self.start).max(0.0);
        if x >= self.stop_x {
            (self.stop_x, 0.0)
        } else if t > self.start {
            (x, self.speed)
        } else {
            (self.x0, 0.0)
        }
    }
}

/// Errors of [`DemSystem::new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// A parameter is out of its range or not finite.
    #[error("DEM parameter `{name}` = {value} is invalid: {why}")]
    BadParameter { name: &'static str, value: f64, why: &'static str },
    /// Per-particle inputs of different lengths.
    #[error("DEM input `{what}` has {got} entries, expected {expected}")]
    LengthMismatch { what: &'static str, expected: usize, got: usize },
    /// A particle's diameter exceeds half the periodic box.
    #[error("particle {index}: diameter {diameter} m is wider than half the box ({half_box} m)")]
    ParticleTooWide { index: usize, diameter: f64, half_box: f64 },
    /// A particle input (centre, radius or velocity) is not finite or not positive.
    #[error("particle {index}: {what} is invalid")]
    BadParticle { index: usize, what: &'static str },
    /// A wall has a non-finite coordinate.
    #[error("wall {index} has a non-finite coordinate")]
    BadWall { index: usize },
}

#[derive(Debug)]
enum WallData {
    Plane(f64),
    Mesh(BinnedMesh),
    Recoater(RecoaterShape, RecoaterPath),
}

/// Closest point of the recoater at time `t` to the centre `x`, its
/// distance, and the recoater's surface velocity there; None when the
/// centre is inside it or at least `r` away.
fn recoater_contact(
    shape: &RecoaterShape,
    path: &RecoaterPath,
    t: f64,
    x: [f64; 3],
    r: f64,
) -> Option<([f64; 3], f64, [f64; 3])> {
    let (xf, vx) = path.at(t);
    match *shape {
        RecoaterShape::Blade { thickness, z_edge } => {
            let q = [x[0].clamp(xf - thickness, xf), x[1], x[2].max(z_edge)];
            let d = norm(sub(x, q));
            (d > 0.0 && d < r).then_some((q, d, [vx, 0.0, 0.0]))
        }
        RecoaterShape::Roller { radius, z_axis, omega } => {
            let (dx, dz) = (x[0] - xf, x[2] - z_axis);
            let rho = (dx * dx + dz * dz).sqrt();
            let d = rho - radius;
            if !(d > 0.0 && d < r) {
                return None;
            }
            let (ux, uz) = (dx / rho, dz / rho);
            let q = [xf + radius * ux, x[1], z_axis + radius * uz];
            // v = travel + omega y x (q - c)
            Some((q, d, [vx + omega * radius * uz, 0.0, -omega * radius * ux]))
        }
    }
}

/// The DEM state (structure of arrays) and its stepping.
#[derive(Debug)]
pub struct DemSystem {
    params: DemParams,
    model: Model,
    lx: f64,
    ly: f64,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    w: Vec<[f64; 3]>,
    f: Vec<[f64; 3]>,
    t: Vec<[f64; 3]>,
    r: Vec<f64>,
    m: Vec<f64>,
    inertia: Vec<f64>,
    disp: Vec<[f64; 3]>,
    pairs: PairList,
    pout: Vec<contact::ContactOut>,
    walls: Vec<WallData>,
    cand_start: Vec<u32>,
    cand: Vec<[u32; 2]>,
    wall_state: Vec<WallState>,
    time: f64,
    steps: u64,
    rebuilds: u64,
    contacts: usize,
}

/// Every parameter of `p` and the box sides `lx`, `ly` in its range, or the
/// first one out of it named.
fn check_params(p: &DemParams, lx: f64, ly: f64) -> Result<(), DemError> {
    check("young_modulus", p.young_modulus, p.young_modulus > 0.0, "must be > 0")?;
    check("poisson_ratio", p.poisson_ratio, p.poisson_ratio > -1.0 && p.poisson_ratio < 0.5, "must be in (-1, 0.5)")?;
    check("restitution", p.restitution, p.restitution > 0.0 && p.restitution <= 1.0, "must be in (0, 1]")?;
    check("friction", p.friction, p.friction >= 0.0, "must be >= 0")?;
    check("rolling_friction", p.rolling_friction, p.rolling_friction >= 0.0, "must be >= 0")?;
    check("rolling_damping", p.rolling_damping, (0.0..=1.0).contains(&p.rolling_damping), "must be in [0, 1]")?;
    check("density", p.density, p.density > 0.0, "must be > 0")?;
    check("dt", p.dt, p.dt > 0.0, "must be > 0")?;
    check("skin", p.skin, p.skin >= 0.0, "must be >= 0")?;
    check("lx", lx, lx > 0.0, "must be > 0")?;
    check("ly", ly, ly > 0.0, "must be > 0")?;
    for g in p.gravity {
        check("gravity", g, true, "must be finite")?;
    }
    if let Some((_, rho, mu, u)) = p.drag {
        check("drag gas density", rho, rho >= 0.0, "must be >= 0")?;
        check("drag gas viscosity", mu, mu > 0.0, "must be > 0")?;
        for c in u {
            check("drag gas velocity", c, true, "must be finite")?;
        }
    }
    Ok(())
}

/// The walls checked (finite, positive sizes) and prepared for contact
/// search (`bin_reach`: the mesh bins' reach, m), or the first bad one
/// named by its index.
fn wall_data(walls: Vec<Wall>, bin_reach: f64) -> Result<Vec<WallData>, DemError> {
    let mut wd = Vec::with_capacity(walls.len());
    for (k, w) in walls.into_iter().enumerate() {
        match w {
            Wall::PlaneZ { z } => {
                if !z.is_finite() {
                    return Err(DemError::BadWall { index: k });
                }
                wd.push(WallData::Plane(z));
            }
            Wall::Mesh { triangles } => {
                if !triangles.iter().all(|t| t.iter().all(|&v| finite3(v))) {
                    return Err(DemError::BadWall { index: k });
                }
                wd.push(WallData::Mesh(BinnedMesh::new(triangles, bin_reach)));
            }
            Wall::Recoater { shape, path } => {
                let numbers = match shape {
                    RecoaterShape::Blade { thickness, z_edge } => [thickness, z_edge, 1.0],
                    RecoaterShape::Roller { radius, z_axis, omega } => [radius, z_axis, omega],
                };
                let ok = numbers.iter().chain(&[path.x0, path.speed, path.start, path.stop_x]).all(|v| v.is_finite())
                    && numbers[0] > 0.0
                    && path.speed >= 0.0
                    && path.stop_x >= path.x0;
                if !ok {
                    return Err(DemError::BadWall { index: k });
                }
                wd.push(WallData::Recoater(shape, path));
            }
        }
    }
    Ok(wd)
}

fn check(name: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), DemError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(DemError::BadParameter { name, value, why })
    }
}

fn finite3(a: [f64; 3]) -> bool {
    a.iter().all(|c| c.is_finite())
}

impl DemSystem {
    /// A system of spheres with `centres` (m, wrapped into [0,lx)x[0,ly)),
    /// `radii` (m), `velocities` (m/s), zero angular velocities, in a box
    /// periodic in x (length `lx`, m) and y (`ly`, m), with `walls`.
    pub fn new(
        params: DemParams,
        lx: f64,
        ly: f64,
        centres: &[[f64; 3]],
        radii: &[f64],
        velocities: &[[f64; 3]],
        walls: Vec<Wall>,
    ) -> Result<Self, DemError> {
        let p = &params;
        check_params(p, lx, ly)?;
        let n = centres.len();
        if radii.len() != n {
            return Err(DemError::LengthMismatch { what: "radii", expected: n, got: radii.len() });
        }
        if velocities.len() != n {
            return Err(DemError::LengthMismatch { what: "velocities", expected: n, got: velocities.len() });
        }
        let half_box = 0.5 * lx.min(ly);
        for i in 0..n {
            if !(radii[i] > 0.0 && radii[i].is_finite()) {
                return Err(DemError::BadParticle { index: i, what: "radius" });
            }
            if !finite3(centres[i]) {
                return Err(DemError::BadParticle { index: i, what: "centre" });
            }
            if !finite3(velocities[i]) {
                return Err(DemError::BadParticle { index: i, what: "velocity" });
            }
            if 2.0 * radii[i] > half_box {
                return Err(DemError::ParticleTooWide { index: i, diameter: 2.0 * radii[i], half_box });
            }
        }
        let rmax = radii.iter().copied().fold(0.0, f64::max);
        let wd = wall_data(walls, 2.0 * rmax + p.skin)?;
        let model = Model::new(p);
        let x: Vec<[f64; 3]> = centres.iter().map(|&c| wrap(c, lx, ly)).collect();
        let m: Vec<f64> = radii.iter().map(|&r| p.density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r).collect();
        let inertia: Vec<f64> = m.iter().zip(radii).map(|(&m, &r)| 0.4 * m * r * r).collect();
        let mut s = DemSystem {
            model,
            lx,
            ly,
            v: velocities.to_vec(),
            w: vec![[0.0; 3]; n],
            f: vec![[0.0; 3]; n],
            t: vec![[0.0; 3]; n],
            r: radii.to_vec(),
            m,
            inertia,
            disp: vec![[0.0; 3]; n],
            pairs: PairList::default(),
            pout: Vec::new(),
            walls: wd,
            cand_start: vec![0; n + 1],
            cand: Vec::new(),
            wall_state: vec![WallState::default(); n],
            time: 0.0,
            steps: 0,
            rebuilds: 0,
            contacts: 0,
            x,
            params,
        };
        s.rebuild();
        s.forces(None, 0.0);
        Ok(s)
    }

    fn rebuild(&mut self) {
        let skin = self.params.skin;
        self.pairs = neighbours::rebuild(&self.pairs, &self.x, &self.r, self.lx, self.ly, skin);
        // slots are renumbered: clear all outputs (a slot apart is not rewritten)
        self.pout.clear();
        self.pout.resize(self.pairs.slots.len(), contact::ContactOut::default());
        let meshes: Vec<(u32, &BinnedMesh)> = self
            .walls
            .iter()
            .enumerate()
            .filter_map(|(k, w)| if let WallData::Mesh(m) = w { Some((k as u32, m)) } else { None })
            .collect();
        if meshes.is_empty() {
            self.cand_start = vec![0; self.x.len() + 1];
            self.cand.clear();
        } else {
            // Meshes stand still and the list is rebuilt before any particle
            // has moved more than skin/2 (`step`), so a triangle farther than
            // r + skin/2 now cannot touch the particle before the next
            // rebuild; the margin covers the rounding of the summed
            // displacement. (Pairs need the whole skin: both ends move.)
            let extra = 0.5 * skin * (1.0 + 1e-6);
            (self.cand_start, self.cand) = walls::candidates(&meshes, &self.x, &self.r, extra);
        }
        self.disp.par_iter_mut().for_each(|d| *d = [0.0; 3]);
        self.rebuilds += 1;
    }

    /// Forces and torques of the current state; with `kick = Some(h)`, also
    /// the closing half kick `v += h f/m`, `w += h T/I` (fused, one pass).
    fn forces(&mut self, kick: Option<f64>, time: f64) {
        let (lx, ly) = (self.lx, self.ly);
        let model = self.model;
        let (x, r, m, inertia) = (&self.x, &self.r, &self.m, &self.inertia);
        let (v, w) = (&self.v, &self.w);
        // 1. pair slots, independently (a slot that was and stays apart is
        // not written: its output is already zero)
        self.contacts = self
            .pairs
            .slots
            .par_iter_mut()
            .zip(self.pout.par_iter_mut())
            .with_min_len(256)
            .map(|(s, out)| {
                let (i, j) = (s.i as usize, s.j as usize);
                let d = min_image(x[i], x[j], lx, ly);
                let rsum = r[i] + r[j];
                let d2 = dot(d, d);
                if d2 >= rsum * rsum || d2 == 0.0 {
                    if s.touch {
                        s.hist = History::default();
                        s.touch = false;
                        *out = contact::ContactOut::default();
                    }
                    return 0usize;
                }
                let dist = d2.sqrt();
                let c = Contact {
                    en: scale(d, 1.0 / dist),
                    dist,
                    deltan: rsum - dist,
                    reff: r[i] * r[j] / rsum,
                    meff: m[i] * m[j] / (m[i] + m[j]),
                    vr: sub(v[i], v[j]),
                    wi: w[i],
                    wj: w[j],
                    radi: r[i],
                    radj: r[j],
                    mi: m[i],
                    mj: m[j],
                    is_wall: false,
                };
                s.touch = true;
                *out = contact_force(&model, &c, &mut s.hist);
                1
            })
            .sum();
        // 2. per particle, in a fixed order
        let pairs = &self.pairs;
        let pout = &self.pout;
        let walls = &self.walls;
        let (cand_start, cand) = (&self.cand_start, &self.cand);
        let params = &self.params;
        self.f
            .par_iter_mut()
            .zip(self.t.par_iter_mut())
            .zip(self.wall_state.par_iter_mut())
            .zip(self.v.par_iter_mut())
            .zip(self.w.par_iter_mut())
            .enumerate()
            .with_min_len(64)
            .for_each(|(i, ((((fi, ti), ws), vi), wi))| {
                let mut f = scale(params.gravity, m[i]);
                let mut t = [0.0; 3];
                for o in &pout[pairs.row[i] as usize..pairs.row[i + 1] as usize] {
                    f = add(f, o.f);
                    t = add(t, o.ti);
                }
                for &k in &pairs.jslots[pairs.jrow[i] as usize..pairs.jrow[i + 1] as usize] {
                    let o = &pout[k as usize];
                    f = sub(f, o.f);
                    t = add(t, o.tj);
                }
                if !walls.is_empty() {
                    let (wf, wt) = wall_forces(
                        &model,
                        walls,
                        &cand[cand_start[i] as usize..cand_start[i + 1] as usize],
                        ws,
                        WallBody { x: x[i], v: *vi, w: *wi, r: r[i], m: m[i] },
                        time,
                    );
                    f = add(f, wf);
                    t = add(t, wt);
                }
                if let Some((law, rho, mu, u)) = params.drag {
                    let rel = sub(u, *vi);
                    let dd = 2.0 * r[i];
                    let mut c = 3.0 * std::f64::consts::PI * mu * dd;
                    if law == DragLaw::SchillerNaumann {
                        let re = rho * norm(rel) * dd / mu;
                        c *= 1.0 + 0.15 * re.powf(0.687);
                    }
                    f = add(f, scale(rel, c));
                }
                *fi = f;
                *ti = t;
                if let Some(h) = kick {
                    kick_one(vi, wi, f, t, h / m[i], h / inertia[i]);
                }
            });
    }

    /// One velocity-Verlet step (`fix nve/sphere`): half kick, drift, neighbour
    /// rebuild when any particle has moved more than skin/2, forces, half kick.
    pub fn step(&mut self) {
        let dt = self.params.dt;
        let h = 0.5 * dt;
        let (lx, ly) = (self.lx, self.ly);
        let (m, inertia) = (&self.m, &self.inertia);
        let (f, t) = (&self.f, &self.t);
        let maxd2 = self
            .x
            .par_iter_mut()
            .zip(self.v.par_iter_mut())
            .zip(self.w.par_iter_mut())
            .zip(self.disp.par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .map(|(i, (((x, v), w), d))| {
                kick_one(v, w, f[i], t[i], h / m[i], h / inertia[i]);
                let dx = scale(*v, dt);
                let moved = add(*x, dx);
                *x = wrap(moved, lx, ly);
                *d = add(*d, dx);
                // A wrap through a periodic side moves the particle away from
                // the mesh candidates found for it (meshes are not periodic).
                let wrapped = if *x != moved { 1.0 } else { 0.0 };
                (dot(*d, *d), wrapped)
            })
            .reduce(|| (0.0f64, 0.0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        let (maxd2, wrapped) = maxd2;
        let has_mesh = self.walls.iter().any(|w| matches!(w, WallData::Mesh(_)));
        let half_skin = 0.5 * self.params.skin;
        if maxd2 > half_skin * half_skin || (has_mesh && wrapped > 0.0) {
            self.rebuild();
        }
        // Positions are now those of the end of the step.
        self.forces(Some(h), (self.steps + 1) as f64 * dt);
        self.steps += 1;
        self.time = self.steps as f64 * dt;
    }

    /// Keep only the particles whose `keep` entry is true (in their order),
    /// with their velocities, spins and contact histories; the neighbour
    /// list is rebuilt. Returns how many were removed. `keep` shorter than
    /// the particle count keeps the rest.
    pub fn retain(&mut self, keep: &[bool]) -> usize {
        let n = self.x.len();
        let kept = |i: usize| keep.get(i).copied().unwrap_or(true);
        let mut map = vec![u32::MAX; n];
        let mut next = 0u32;
        for (i, m) in map.iter_mut().enumerate() {
            if kept(i) {
                *m = next;
                next += 1;
            }
        }
        let removed = n - next as usize;
        if removed == 0 {
            return 0;
        }
        fn compact<T: Copy>(v: &mut Vec<T>, map: &[u32]) {
            let mut w = 0;
            for i in 0..v.len() {
                if map[i] != u32::MAX {
                    v[w] = v[i];
                    w += 1;
                }
            }
            v.truncate(w);
        }
        compact(&mut self.x, &map);
        compact(&mut self.v, &map);
        compact(&mut self.w, &map);
        compact(&mut self.f, &map);
        compact(&mut self.t, &map);
        compact(&mut self.r, &map);
        compact(&mut self.m, &map);
        compact(&mut self.inertia, &map);
        compact(&mut self.disp, &map);
        compact(&mut self.wall_state, &map);
        // The old pairs of kept particles, renumbered: the map is
        // increasing, so i < j and each row's order by j survive, and the
        // rebuild carries their histories over.
        let mut row = vec![0u32];
        let mut slots = Vec::with_capacity(self.pairs.slots.len());
        for i in 0..n {
            if map[i] == u32::MAX {
                continue;
            }
            for sl in &self.pairs.slots[self.pairs.row[i] as usize..self.pairs.row[i + 1] as usize] {
                let j = map[sl.j as usize];
                if j != u32::MAX {
                    slots.push(neighbours::PairSlot { i: map[i], j, ..*sl });
                }
            }
            row.push(slots.len() as u32);
        }
        self.pairs = PairList { slots, row, ..Default::default() };
        self.rebuild();
        removed
    }

    /// `steps` steps.
    pub fn run(&mut self, steps: u64) {
        // On a pool thread the parallel loops of each step are handed out
        // without waking a thread from outside the pool per loop (which
        // dominates the step of a bed of a few hundred particles).
        rayon::scope(|_| {
            for _ in 0..steps {
                self.step();
            }
        });
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Particle centres, m, wrapped into [0,lx)x[0,ly) in x and y.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.x
    }
    /// Particle velocities, m/s.
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.v
    }
    /// Particle angular velocities, rad/s.
    pub fn angular_velocities(&self) -> &[[f64; 3]] {
        &self.w
    }
    /// Particle radii, m.
    pub fn radii(&self) -> &[f64] {
        &self.r
    }
    /// Particle masses, kg.
    pub fn masses(&self) -> &[f64] {
        &self.m
    }
    /// Forces on the particles from the last force evaluation, N.
    pub fn forces_now(&self) -> &[[f64; 3]] {
        &self.f
    }
    /// Translational kinetic energy, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.v.iter().zip(&self.m).map(|(v, m)| 0.5 * m * dot(*v, *v)).sum()
    }
    /// Rotational kinetic energy, J.
    pub fn rotational_energy(&self) -> f64 {
        self.w.iter().zip(&self.inertia).map(|(w, i)| 0.5 * i * dot(*w, *w)).sum()
    }
    /// Largest particle speed, m/s.
    pub fn max_speed(&self) -> f64 {
        self.v.iter().map(|v| dot(*v, *v)).fold(0.0, f64::max).sqrt()
    }
    /// Particle-particle contacts (overlapping pairs) at the last force evaluation.
    pub fn contact_pairs(&self) -> usize {
        self.contacts
    }
    /// Neighbour-list builds so far (including the initial one).
    pub fn neighbour_rebuilds(&self) -> u64 {
        self.rebuilds
    }
    /// Largest particle-particle overlap now, m.
    pub fn max_overlap(&self) -> f64 {
        self.pairs
            .slots
            .iter()
            .map(|s| {
                let (i, j) = (s.i as usize, s.j as usize);
                let d = min_image(self.x[i], self.x[j], self.lx, self.ly);
                self.r[i] + self.r[j] - norm(d)
            })
            .fold(0.0, f64::max)
    }
    /// The parameters.
    pub fn params(&self) -> &DemParams {
        &self.params
    }
}

#[inline]
fn kick_one(v: &mut [f64; 3], w: &mut [f64; 3], f: [f64; 3], t: [f64; 3], hm: f64, hi: f64) {
    *v = add(*v, scale(f, hm));
    *w = add(*w, scale(t, hi));
}

#[inline]
fn wrap(p: [f64; 3], lx: f64, ly: f64) -> [f64; 3] {
    let w = |a: f64, l: f64| {
        if (0.0..l).contains(&a) {
            a
        } else {
            let b = a - l * (a / l).floor();
            if b >= l || b < 0.0 {
                0.0
            } else {
                b
            }
        }
    };
    [w(p[0], lx), w(p[1], ly), p[2]]
}

/// The particle a wall acts on.
struct WallBody {
    x: [f64; 3],
    v: [f64; 3],
    w: [f64; 3],
    r: f64,
    m: f64,
}

/// Whether no wall can touch the particle and it has no wall contact to
/// forget (the common case of a particle in the bulk).
fn no_wall_near(walls: &[WallData], cand: &[[u32; 2]], ws: &WallState, p: &WallBody, time: f64) -> bool {
    cand.is_empty()
        && ws.n == 0
        && !walls.iter().any(|w| match w {
            WallData::Plane(z0) => p.x[2] - z0 < p.r,
            WallData::Mesh(_) => false,
            WallData::Recoater(shape, path) => recoater_contact(shape, path, time, p.x, p.r).is_some(),
        })
}

/// Forces (N) and torques (N m) of all walls at `time` (s) on one
/// particle, updating its wall-contact histories.
fn wall_forces(
    model: &Model,
    walls: &[WallData],
    cand: &[[u32; 2]],
    ws: &mut WallState,
    p: WallBody,
    time: f64,
) -> ([f64; 3], [f64; 3]) {
    if no_wall_near(walls, cand, ws, &p, time) {
        return ([0.0; 3], [0.0; 3]);
    }
    let WallBody { x, v, w, r, m } = p;
    const CAP: usize = 12;
    let mut buf = [Found::default(); CAP];
    let mut nf = 0;
    let mut ci = 0;
    for (k, wall) in walls.iter().enumerate() {
        match wall {
            WallData::Plane(z0) => {
                let d = x[2] - z0;
                if d > 0.0 && d < r && nf < CAP {
                    buf[nf] = Found { wall: k as u32, tri: 0, point: [x[0], x[1], *z0], dist: d, vel: [0.0; 3] };
                    nf += 1;
                }
            }
            WallData::Recoater(shape, path) => {
                if let Some((q, d, vel)) = recoater_contact(shape, path, time, x, r) {
                    if nf < CAP {
                        buf[nf] = Found { wall: k as u32, tri: 0, point: q, dist: d, vel };
                        nf += 1;
                    }
                }
            }
            WallData::Mesh(mesh) => {
                let first = nf;
                while ci < cand.len() && cand[ci][0] == k as u32 {
                    let tri = cand[ci][1];
                    ci += 1;
                    let Some((q, d)) = walls::tri_contact(mesh, tri, x, r) else {
                        continue;
                    };
                    if d < r && d > 0.0 && nf < CAP {
                        buf[nf] = Found { wall: k as u32, tri, point: q, dist: d, vel: [0.0; 3] };
                        nf += 1;
                    }
                }
                if nf > first + 1 {
                    let kept = walls::merge_mesh_contacts(mesh, &mut buf[first..nf], 1e-8 * r);
                    nf = first + kept;
                }
            }
        }
    }
    if nf == 0 && ws.n == 0 {
        return ([0.0; 3], [0.0; 3]);
    }
    if nf > walls::MAX_WALL_CONTACTS {
        buf[..nf].sort_unstable_by(|a, b| a.dist.total_cmp(&b.dist).then(a.wall.cmp(&b.wall)).then(a.tri.cmp(&b.tri)));
    }
    let mut st = walls::match_histories(ws, &buf[..nf], r);
    let mut f = [0.0; 3];
    let mut t = [0.0; 3];
    for c in st.c[..st.n as usize].iter_mut() {
        let d = sub(x, c.point);
        let dist = norm(d);
        let ct = Contact {
            en: scale(d, 1.0 / dist),
            dist,
            deltan: r - dist,
            reff: r,
            meff: m,
            vr: sub(v, c.vel),
            wi: w,
            wj: [0.0; 3],
            radi: r,
            radj: 0.0,
            mi: m,
            mj: 0.0,
            is_wall: true,
        };
        let o = contact_force(model, &ct, &mut c.hist);
        f = add(f, o.f);
        t = add(t, o.ti);
    }
    *ws = st;
    (f, t)
}
