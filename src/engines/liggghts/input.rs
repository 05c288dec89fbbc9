//! The LIGGGHTS deposition input, rendered from `liggghts-templates/`.
//!
//! Templates hold `{{name}}` placeholders; rendering refuses a placeholder
//! left without a value and a value the template never uses, so template and
//! writer cannot drift apart silently.

use crate::formats::liggghts::{DataFile, DataParticle};
use crate::geometry::powder::Spheres;
use crate::scene::deposit::{DepositSpec, DragLaw, Insertion, RollingModel};
use std::collections::BTreeMap;
use std::path::PathBuf;

const DEPOSIT: &str = include_str!("../../../liggghts-templates/deposit.in");
const PARTICLES_DATA: &str = include_str!("../../../liggghts-templates/particles-data.in");
const PARTICLES_PACK: &str = include_str!("../../../liggghts-templates/particles-pack.in");
const INSERT_PACK: &str = include_str!("../../../liggghts-templates/insert-pack.in");
const FLOOR_PLATE: &str = include_str!("../../../liggghts-templates/floor-plate.in");
const FLOOR_MESH: &str = include_str!("../../../liggghts-templates/floor-mesh.in");
const DRAG_STOKES: &str = include_str!("../../../liggghts-templates/drag-stokes.in");
const DRAG_SN: &str = include_str!("../../../liggghts-templates/drag-schiller-naumann.in");
const RECOAT_BLADE: &str = include_str!("../../../liggghts-templates/recoat-blade.in");

/// A template and its values did not match.
#[derive(Debug, thiserror::Error)]
pub enum TemplateError {
    #[error("template {template}: placeholder {{{{{name}}}}} has no value")]
    Missing { template: &'static str, name: String },
    #[error("template {template}: value `{name}` is not used by the template")]
    Unused { template: &'static str, name: String },
}

/// Fill `{{name}}` placeholders of `text` from `values`.
pub fn render(template: &'static str, text: &str, values: &BTreeMap<&str, String>) -> Result<String, TemplateError> {
    let mut out = String::with_capacity(text.len() + 256);
    let mut used = std::collections::BTreeSet::new();
    let mut rest = text;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let Some(end) = after.find("}}") else {
            out.push_str(&rest[start..]);
            rest = "";
            break;
        };
        let name = &after[..end];
        let value = values.get(name).ok_or_else(|| TemplateError::Missing { template, name: name.to_string() })?;
        used.insert(name.to_string());
        out.push_str(value);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    if let Some(name) = values.keys().find(|k| !used.contains(**k)) {
        return Err(TemplateError::Unused { template, name: name.to_string() });
    }
    Ok(out)
}

/// The floor the powder lands on.
#[derive(Debug, Clone, PartialEq)]
pub enum Floor {
    /// A plane at height `z`, m.
    Plate { z: f64 },
    /// An ASCII STL (any path; copied into the case), coordinates times `scale` in m.
    Mesh { stl: PathBuf, scale: f64 },
}

/// Everything the LIGGGHTS input needs; built by the pipeline from the scene.
#[derive(Debug, Clone)]
pub struct LiggghtsCase {
    /// Label for errors, e.g. `layer 1, deposit (liggghts)`.
    pub stage: String,
    pub title: String,
    pub contact: DepositSpec,
    /// Particle density, kg/m3.
    pub density: f64,
    /// Gas density (kg/m3) and viscosity (Pa s) for the drag laws.
    pub gas_density: f64,
    pub gas_viscosity: f64,
    /// Periodic box edges in x and y, m.
    pub lx: f64,
    pub ly: f64,
    /// Box bottom and (initial) top, m; the top shrink-wraps (`fm`).
    pub zlo: f64,
    pub zhi: f64,
    pub floor: Floor,
    pub insertion: Insertion,
    /// The initial cloud (exact insertion) or the sampled sizes (pack).
    pub particles: Spheres,
    /// Bottom and top of the cloud region, m (pack insertion).
    pub cloud: [f64; 2],
    /// DEM time step, s.
    pub dt: f64,
    /// Steps between settling checks.
    pub check_steps: u64,
    /// Earliest settled time (the cloud's fall time), s.
    pub min_time: f64,
    pub max_time: f64,
    pub settle_speed: f64,
    /// Neighbour skin, m.
    pub skin: f64,
    /// Seed for LIGGGHTS' own random numbers (pack insertion).
    pub seed: u64,
    pub processes: u32,
    /// A recoating blade, or None (the cloud rains onto the floor).
    pub blade: Option<LiggghtsBlade>,
}

/// A recoating blade: the slab `x_front - thickness <= x <= x_front`,
/// `z_edge <= z <= z_top` across the box in y, its front starting at
/// `x_front` (m) and moving along +x at `speed` (m/s) from `start` to
/// `stop` (s). Particles whose centre passes `x_far` (m) are deleted.
#[derive(Debug, Clone, PartialEq)]
pub struct LiggghtsBlade {
    pub x_front: f64,
    pub thickness: f64,
    pub z_edge: f64,
    pub z_top: f64,
    pub speed: f64,
    pub start: f64,
    pub stop: f64,
    pub x_far: f64,
}

impl LiggghtsBlade {
    /// The blade as a closed box of 12 triangles (m), inset by a
    /// thousandth of the box width from the periodic sides in y.
    pub fn triangles(&self, ly: f64) -> Vec<[[f64; 3]; 3]> {
        let (x0, x1) = (self.x_front - self.thickness, self.x_front);
        let (y0, y1) = (1e-3 * ly, (1.0 - 1e-3) * ly);
        let (z0, z1) = (self.z_edge, self.z_top);
        let p = |i: usize| {
            [if i & 1 == 0 { x0 } else { x1 }, if i & 2 == 0 { y0 } else { y1 }, if i & 4 == 0 { z0 } else { z1 }]
        };
        // Two triangles per face, corners numbered by their (x, y, z) bits.
        let faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        faces.iter().flat_map(|f| [[p(f[0]), p(f[1]), p(f[2])], [p(f[0]), p(f[2]), p(f[3])]]).collect()
    }
}

/// Distinct primes above 10000 from a seed (LIGGGHTS wants prime seeds).
pub fn prime_seeds(seed: u64, count: usize) -> Vec<u64> {
    let is_prime = |n: u64| n >= 2 && (2..).take_while(|d| d * d <= n).all(|d| !n.is_multiple_of(d));
    let mut n = 10_007 + (seed % 1_000_000) * 7;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        if is_prime(n) {
            out.push(n);
        }
        n += 1;
    }
    out
}

fn e(v: f64) -> String {
    format!("{v:.12e}")
}

impl LiggghtsCase {
    /// How many particles LIGGGHTS gets.
    pub fn particle_count(&self) -> usize {
        self.particles.radii.len()
    }

    /// The `read_data` file of the exact insertion (ids from 1, type 1).
    pub fn data_file(&self) -> DataFile {
        DataFile {
            title: format!("slmsim powder: {}", self.title.replace('\n', " ")),
            box_bounds: [[0.0, self.lx], [0.0, self.ly], [self.zlo, self.zhi]],
            atom_types: 1,
            particles: self
                .particles
                .centres
                .iter()
                .zip(&self.particles.radii)
                .enumerate()
                .map(|(i, (c, r))| DataParticle {
                    id: i as u64 + 1,
                    kind: 1,
                    centre: *c,
                    radius: *r,
                    density: self.density,
                })
                .collect(),
        }
    }

    /// The whole input file.
    pub fn render(&self) -> Result<String, TemplateError> {
        let c = &self.contact;
        let rolling_pair = match c.rolling_model {
            RollingModel::Off => String::new(),
            m => format!("rolling_friction {}", m.keyword()),
        };
        let seeds = prime_seeds(self.seed, 3);
        let drop_velocity = e(-c.drop_speed);
        let particles = self.render_particles(&drop_velocity)?;
        let insert = match self.insertion {
            Insertion::Exact => String::new(),
            Insertion::Pack => self.render_insert_pack(&seeds, &drop_velocity)?,
        };
        let floor = self.render_floor(&rolling_pair)?;
        let drag = self.render_drag()?;
        let (recoater, per_check) = match &self.blade {
            None => (String::new(), String::new()),
            Some(b) => (
                render(
                    "recoat-blade.in",
                    RECOAT_BLADE,
                    &BTreeMap::from([
                        ("blade_stl", super::BLADE_FILE.to_string()),
                        ("rolling_pair", rolling_pair.clone()),
                        ("speed", e(b.speed)),
                        ("start", e(b.start)),
                        ("stop", e(b.stop)),
                        ("x_far", e(b.x_far)),
                    ]),
                )?,
                "delete_atoms    region overflow compress no".to_string(),
            ),
        };
        let hard = if c.young_modulus > 1.0e9 { "hard_particles   yes" } else { "" };
        let values = BTreeMap::from([
            ("title", self.title.replace('\n', " ")),
            ("rolling_model", c.rolling_model.keyword().to_string()),
            ("particles", particles),
            ("skin", e(self.skin)),
            ("hard_particles", hard.to_string()),
            ("young_per_type", e(c.young_modulus)),
            ("poisson_per_type", format!("{}", c.poisson_ratio)),
            ("types", "1".to_string()),
            ("restitution_matrix", format!("{}", c.restitution)),
            ("friction_matrix", format!("{}", c.friction)),
            ("rolling_matrix", format!("{}", c.rolling_friction)),
            ("rolling_pair", rolling_pair),
            ("rolling_damping", rolling_damping(c)),
            ("dt", e(self.dt)),
            ("floor", floor),
            ("recoater", recoater),
            ("per_check", per_check),
            ("drag", drag),
            ("insert", insert),
            ("thermo_every", self.check_steps.max(1).to_string()),
            ("check_steps", self.check_steps.max(1).to_string()),
            ("max_time", e(self.max_time)),
            ("settle_speed", e(self.settle_speed)),
            ("min_time", e(self.min_time)),
            ("dump_file", super::DUMP_FILE.to_string()),
        ]);
        render("deposit.in", DEPOSIT, &values)
    }

    /// The particle definition: the data file read in (exact insertion) or
    /// the empty region the pack fills.
    fn render_particles(&self, drop_velocity: &str) -> Result<String, TemplateError> {
        match self.insertion {
            Insertion::Exact => render(
                "particles-data.in",
                PARTICLES_DATA,
                &BTreeMap::from([
                    ("data_file", super::DATA_FILE.to_string()),
                    ("drop_velocity", drop_velocity.to_string()),
                ]),
            ),
            Insertion::Pack => render(
                "particles-pack.in",
                PARTICLES_PACK,
                &BTreeMap::from([
                    ("lx", e(self.lx)),
                    ("ly", e(self.ly)),
                    ("zlo", e(self.zlo)),
                    ("zhi", e(self.zhi)),
                    ("types", "1".to_string()),
                ]),
            ),
        }
    }

    /// The pack insertion: one particle template per size class of the
    /// sampled diameters, weighted, inserted in the cloud region.
    fn render_insert_pack(&self, seeds: &[u64], drop_velocity: &str) -> Result<String, TemplateError> {
        let c = &self.contact;
        let diameters: Vec<f64> = self.particles.radii.iter().map(|r| 2.0 * r).collect();
        let classes = crate::geometry::powder::size_classes(&diameters, c.size_classes as usize);
        let template_seeds = prime_seeds(self.seed.wrapping_add(101), classes.len());
        let templates: Vec<String> = classes
            .iter()
            .zip(&template_seeds)
            .enumerate()
            .map(|(i, ((d, _), s))| {
                format!(
                    "fix             pts{} all particletemplate/sphere {s} atom_type 1 density constant {} \
                     radius constant {} volume_limit 1e-18",
                    i + 1,
                    e(self.density),
                    e(0.5 * d)
                )
            })
            .collect();
        let weights: Vec<String> =
            classes.iter().enumerate().map(|(i, (_, w))| format!("pts{} {w:.12}", i + 1)).collect();
        render(
            "insert-pack.in",
            INSERT_PACK,
            &BTreeMap::from([
                ("classes", classes.len().to_string()),
                ("templates", templates.join("\n")),
                ("seed_distribution", seeds[0].to_string()),
                ("template_weights", weights.join(" ")),
                ("lx", e(self.lx)),
                ("ly", e(self.ly)),
                ("cloud_bottom", e(self.cloud[0])),
                ("cloud_top", e(self.cloud[1])),
                ("seed_insert", seeds[1].to_string()),
                ("drop_velocity", drop_velocity.to_string()),
                ("count", self.particle_count().to_string()),
            ]),
        )
    }

    /// The floor: a plane wall or the STL mesh.
    fn render_floor(&self, rolling_pair: &str) -> Result<String, TemplateError> {
        match &self.floor {
            Floor::Plate { z } => render(
                "floor-plate.in",
                FLOOR_PLATE,
                &BTreeMap::from([("rolling_pair", rolling_pair.to_string()), ("floor_z", e(*z))]),
            ),
            Floor::Mesh { scale, .. } => render(
                "floor-mesh.in",
                FLOOR_MESH,
                &BTreeMap::from([
                    ("rolling_pair", rolling_pair.to_string()),
                    ("floor_stl", super::FLOOR_FILE.to_string()),
                    ("floor_scale", e(*scale)),
                ]),
            ),
        }
    }

    /// The gas drag on the particles (empty without drag).
    fn render_drag(&self) -> Result<String, TemplateError> {
        let Some(d) = &self.contact.drag else {
            return Ok(String::new());
        };
        let mut v = BTreeMap::from([
            ("density", e(self.density)),
            ("gas_viscosity", e(self.gas_viscosity)),
            ("gas_ux", e(d.gas_velocity[0])),
            ("gas_uy", e(d.gas_velocity[1])),
            ("gas_uz", e(d.gas_velocity[2])),
        ]);
        match d.law {
            DragLaw::Stokes => render("drag-stokes.in", DRAG_STOKES, &v),
            DragLaw::SchillerNaumann => {
                v.insert("gas_density", e(self.gas_density));
                render("drag-schiller-naumann.in", DRAG_SN, &v)
            }
        }
    }
}

/// The rolling viscous damping coefficient (EPSD rolling model only; empty
/// otherwise).
fn rolling_damping(c: &DepositSpec) -> String {
    if c.rolling_model == RollingModel::Epsd {
        format!(
            "fix             m6 all property/global coefficientRollingViscousDamping peratomtypepair 1 {}",
            c.rolling_damping
        )
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_refuses_missing_and_unused_values() {
        let v = BTreeMap::from([("a", "1".to_string())]);
        assert_eq!(render("t", "x {{a}} y", &v).expect("ok"), "x 1 y");
        assert!(matches!(render("t", "{{a}} {{b}}", &v), Err(TemplateError::Missing { .. })));
        let w = BTreeMap::from([("a", "1".to_string()), ("c", "2".to_string())]);
        assert!(matches!(render("t", "{{a}}", &w), Err(TemplateError::Unused { .. })));
    }

    #[test]
    fn prime_seeds_are_distinct_primes_above_10000() {
        let s = prime_seeds(42, 5);
        assert_eq!(s.len(), 5);
        for (i, p) in s.iter().enumerate() {
            assert!(*p > 10_000 && (2..*p).take_while(|d| d * d <= *p).all(|d| !p.is_multiple_of(d)));
            assert!(!s[..i].contains(p));
        }
    }
}
