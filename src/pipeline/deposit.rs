//! The deposit stage: sample the powder, build the loose cloud, let a DEM
//! backend settle it on the floor (plate or STL), measure the bed. The
//! [`DepositPlan`] is backend-neutral: the LIGGGHTS backend and the native
//! DEM start from the same particles, time step and settling rule.

use super::artifacts::ParticleBed;
use super::recoat::{plan_recoat, RecoatPlan};
use crate::engines::liggghts::{self, Floor, LiggghtsCase, LiggghtsError};
use crate::engines::runner::RunControl;
use crate::formats::stl::StlMesh;
use crate::geometry::bed::{self, Contacts, PackingBin, Stats};
use crate::geometry::heightfield;
use crate::geometry::powder::{self, CloudBox, Spheres};
use crate::mesh::triangle::Tri;
use crate::mesh::Grid;
use crate::scene::deposit::{rayleigh_time, FloorSpec, LogNormalParams, PowderSpec, RecoaterSpec};
use crate::scene::schema::TimeStep;
use crate::scene::{Scene, SceneError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Gravity used by both backends, m/s2.
pub const GRAVITY: f64 = 9.81;

/// The floor as geometry.
#[derive(Debug, Clone)]
pub enum FloorGeometry {
    /// The substrate's flat top at `z`, m.
    Plate { z: f64 },
    /// A triangle mesh (m) read from `path` with `scale`.
    Mesh { path: PathBuf, scale: f64, triangles: Vec<Tri> },
}

impl FloorGeometry {
    /// Highest point of the floor, m.
    pub fn top(&self) -> f64 {
        match self {
            FloorGeometry::Plate { z } => *z,
            FloorGeometry::Mesh { triangles, .. } => {
                triangles.iter().flatten().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
            }
        }
    }
    /// Lowest point of the floor, m.
    pub fn bottom(&self) -> f64 {
        match self {
            FloorGeometry::Plate { z } => *z,
            FloorGeometry::Mesh { triangles, .. } => {
                triangles.iter().flatten().map(|p| p[2]).fold(f64::INFINITY, f64::min)
            }
        }
    }
}

/// What both backends need, resolved once from the scene.
#[derive(Debug, Clone)]
pub struct DepositPlan {
    pub layer: u32,
    /// Particle density, kg/m3.
    pub density: f64,
    /// Periodic box edges (the melt grid's x-y extent), m.
    pub lx: f64,
    pub ly: f64,
    pub floor: FloorGeometry,
    pub size_params: LogNormalParams,
    /// The initial loose cloud.
    pub cloud: Spheres,
    /// Bottom and top of the cloud, m.
    pub cloud_range: [f64; 2],
    /// DEM time step, s, and the Rayleigh time of the smallest particle, s.
    pub dt_s: f64,
    pub rayleigh_time_s: f64,
    /// Earliest time the bed may count as settled (the cloud's fall time), s.
    pub min_time_s: f64,
    pub check_steps: u64,
    pub seed: u64,
    /// With `deposit.recoater`: the pile (the cloud above) is spread by the
    /// recoater in its own frame (super::recoat).
    pub recoat: Option<RecoatPlan>,
}

/// The scene's floor: the substrate plate, or the STL of `deposit.floor`
/// read and scaled to m.
pub fn floor_geometry(scene: &Scene) -> Result<FloorGeometry, SceneError> {
    let s = &scene.spec;
    Ok(match &s.deposit.floor {
        FloorSpec::Keyword(_) => FloorGeometry::Plate { z: s.domain.substrate_thickness },
        FloorSpec::Stl { stl, scale } => {
            let path = scene.path.parent().unwrap_or(Path::new(".")).join(stl);
            let mesh = crate::formats::stl::read_stl(&path).map_err(|e| {
                scene.invalid(
                    "deposit.floor.stl",
                    stl,
                    "a readable ASCII or binary STL",
                    format!("{}: {e}", path.display()),
                )
            })?;
            if mesh.triangles.is_empty() {
                return Err(scene.invalid("deposit.floor.stl", stl, "an STL with triangles", "no triangles"));
            }
            let triangles = scaled(&mesh, *scale);
            FloorGeometry::Mesh { path, scale: *scale, triangles }
        }
    })
}

/// Build the plan for the first layer (1-based `layer`) on the scene's own
/// floor: it holds `fill_fraction` of one nominal layer box.
pub fn plan_deposit(scene: &Scene, grid: &Grid, layer: u32) -> Result<DepositPlan, SceneError> {
    let Some(powder) = &scene.spec.powder else {
        return Err(scene.invalid("powder", "(missing)", "a [powder] section", "the deposit stage needs a powder"));
    };
    let ext = grid.extent();
    let nominal = ext[0] * ext[1] * powder.layer_thickness;
    plan_deposit_on(scene, grid, layer, floor_geometry(scene)?, nominal)
}

/// Build the plan for `layer` (1-based) on `floor`, where the powder fills
/// `gap_volume` (m3: the space between the floor and the recoat plane) to
/// `powder.fill_fraction`.
pub fn plan_deposit_on(
    scene: &Scene,
    grid: &Grid,
    layer: u32,
    floor: FloorGeometry,
    gap_volume: f64,
) -> Result<DepositPlan, SceneError> {
    let s = &scene.spec;
    let Some(powder) = &s.powder else {
        return Err(scene.invalid("powder", "(missing)", "a [powder] section", "the deposit stage needs a powder"));
    };
    let d = &s.deposit;
    let ext = grid.extent();
    let (lx, ly) = (ext[0], ext[1]);
    let size_params = powder
        .size_distribution
        .params()
        .map_err(|(field, message)| scene.invalid(field, "(missing or conflicting)", message, message))?;
    let seed = powder.seed.wrapping_add(u64::from(layer - 1).wrapping_mul(7919));
    let dose = d.recoater.as_ref().map_or(1.0, |r| r.dose);
    let target = dose * powder.fill_fraction * gap_volume;
    let diameters = powder::sample_to_volume(&size_params, target, seed);
    if diameters.is_empty() {
        return Err(scene.invalid(
            "powder.fill_fraction",
            powder.fill_fraction,
            "enough for one particle of the distribution",
            "the layer holds no particle",
        ));
    }
    let d_min = diameters.iter().cloned().fold(f64::INFINITY, f64::min);
    let floor_top = floor.top();
    if let Some(spec) = &d.recoater {
        let sizes = Sizes { params: size_params, diameters: &diameters, d_min, seed };
        return plan_recoated(scene, powder, grid, layer, floor, sizes, spec);
    }
    let cloud_box = CloudBox {
        lx,
        ly,
        z_bottom: floor_top + 0.05 * d_min,
        solid_fraction: powder.cloud_fraction,
        gap: 1e-3 * d_min,
    };
    let cloud = powder::loose_cloud(&diameters, &cloud_box, seed).map_err(|e| {
        scene.invalid("powder.cloud_fraction", powder.cloud_fraction, "room for the cloud", e.to_string())
    })?;
    let cloud_top = cloud.centres.iter().zip(&cloud.radii).map(|(c, r)| c[2] + r).fold(floor_top, f64::max);
    let (dt, t_r) = dem_step(scene, d_min)?;
    let fall = cloud_top - floor_top;
    let t_fall = fall_time(fall, d.drop_speed);
    let min_time = (1.2 * t_fall).min(d.max_time);
    let check_steps = (d.check_interval / dt).ceil().max(1.0) as u64;
    Ok(DepositPlan {
        layer,
        density: powder.density,
        lx,
        ly,
        floor,
        size_params,
        cloud,
        cloud_range: [cloud_box.z_bottom, cloud_top],
        dt_s: dt,
        rayleigh_time_s: t_r,
        min_time_s: min_time,
        check_steps,
        seed,
        recoat: None,
    })
}

/// Time to fall `height` (m) from `v0` (m/s, downwards) under gravity, s.
fn fall_time(height: f64, v0: f64) -> f64 {
    (-v0 + (v0 * v0 + 2.0 * GRAVITY * height.max(0.0)).sqrt()) / GRAVITY
}

/// The layer's sampled powder, as `plan_deposit_on` drew it.
struct Sizes<'a> {
    params: LogNormalParams,
    diameters: &'a [f64],
    d_min: f64,
    seed: u64,
}

/// The plan of a recoated layer: the pile of the sampled diameters in
/// front of the recoater, which starts once the pile has landed.
fn plan_recoated(
    scene: &Scene,
    powder: &PowderSpec,
    grid: &Grid,
    layer: u32,
    floor: FloorGeometry,
    sizes: Sizes,
    spec: &RecoaterSpec,
) -> Result<DepositPlan, SceneError> {
    let d = &scene.spec.deposit;
    let Sizes { params: size_params, diameters, d_min, seed } = sizes;
    let ext = grid.extent();
    let base = super::layer_state::base_height(scene, &floor_geometry(scene)?, grid);
    let z_edge = super::layer_state::recoat_height(scene, base, layer);
    // The dose area and the lip stand at the base, below the solidified
    // surface's edges, so no particle can slip under the STL there.
    let z_base = match &floor {
        FloorGeometry::Plate { z } => *z,
        FloorGeometry::Mesh { .. } => base.min(floor.bottom()),
    };
    let floor_top = floor.top().max(z_base);
    if z_edge <= floor_top {
        return Err(scene.invalid(
            "powder.layer_thickness",
            powder.layer_thickness,
            format!("a recoat plane above the floor's highest point ({floor_top:e} m)"),
            format!("the recoater's edge at {z_edge:e} m would cut into the floor"),
        ));
    }
    let (recoat, cloud) =
        plan_recoat(spec, diameters, ext[0], ext[1], z_base, floor_top, z_edge, powder.cloud_fraction, seed, |h| {
            1.2 * fall_time(h, d.drop_speed)
        })
        .map_err(|e| {
            scene.invalid("powder.cloud_fraction", powder.cloud_fraction, "room for the pile", e.to_string())
        })?;
    let (dt, t_r) = dem_step(scene, d_min)?;
    let cloud_top = cloud.centres.iter().zip(&cloud.radii).map(|(c, r)| c[2] + r).fold(floor_top, f64::max);
    // Settled no earlier than a tenth of the travel after the recoater stops.
    let min_time = (recoat.path.start + 1.1 * recoat.travel_time_s).min(d.max_time);
    Ok(DepositPlan {
        layer,
        density: powder.density,
        lx: ext[0],
        ly: ext[1],
        floor,
        size_params,
        cloud_range: [floor_top + 0.05 * d_min, cloud_top],
        cloud,
        dt_s: dt,
        rayleigh_time_s: t_r,
        min_time_s: min_time,
        check_steps: (d.check_interval / dt).ceil().max(1.0) as u64,
        seed,
        recoat: Some(recoat),
    })
}

/// The DEM time step and the Rayleigh time of the smallest particle
/// (diameter `d_min`, m), s.
fn dem_step(scene: &Scene, d_min: f64) -> Result<(f64, f64), SceneError> {
    let d = &scene.spec.deposit;
    let density = scene.spec.powder.as_ref().map_or(0.0, |p| p.density);
    let t_r = rayleigh_time(0.5 * d_min, density, d.young_modulus, d.poisson_ratio);
    let dt = match d.dt {
        TimeStep::Fixed(dt) => {
            if dt > t_r {
                return Err(scene.invalid(
                    "deposit.dt",
                    dt,
                    format!("at most the Rayleigh time {t_r:e} s of the smallest particle"),
                    "the DEM step would let contacts blow up",
                ));
            }
            dt
        }
        TimeStep::Keyword(_) => d.rayleigh_fraction * t_r,
    };
    Ok((dt, t_r))
}

/// The LIGGGHTS blade of a recoated plan (its top at `z_top`, m); None for
/// a roller, which the LIGGGHTS case does not write
/// (`pipeline::check_supported` refuses it first).
fn liggghts_blade(rc: &RecoatPlan, z_top: f64) -> Option<liggghts::LiggghtsBlade> {
    match rc.shape {
        crate::native::dem::RecoaterShape::Blade { thickness, z_edge } => Some(liggghts::LiggghtsBlade {
            x_front: rc.path.x0,
            thickness,
            z_edge,
            z_top,
            speed: rc.path.speed,
            start: rc.path.start,
            stop: rc.path.start + rc.travel_time_s,
            x_far: rc.x_far,
        }),
        crate::native::dem::RecoaterShape::Roller { .. } => None,
    }
}

/// What `slmsim check` shows of the deposit stage of layer 1.
#[derive(Debug, Clone, Serialize)]
pub struct DepositCheck {
    pub particles: usize,
    pub smallest_diameter_m: f64,
    pub largest_diameter_m: f64,
    pub cloud_bottom_m: f64,
    pub cloud_top_m: f64,
    pub rayleigh_time_s: f64,
    pub dt_s: f64,
    /// Fall time of the cloud, the earliest settled time, s.
    pub min_time_s: f64,
    /// DEM steps before the bed can count as settled.
    pub min_steps: u64,
    pub floor: String,
    /// The recoater, in words, for a recoated layer.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recoater: Option<String>,
}

/// Columns of the top-height raster along x.
pub const RASTER: usize = 64;

impl DepositPlan {
    /// The top-height raster, [columns along x, rows along y] (square-ish columns).
    pub fn raster(&self) -> [usize; 2] {
        [RASTER, ((RASTER as f64 * self.ly / self.lx).round() as usize).max(4)]
    }

    /// The summary `slmsim check` prints.
    pub fn check(&self) -> DepositCheck {
        let d = |f: fn(f64, f64) -> f64, init| self.cloud.radii.iter().fold(init, |a, r| f(a, 2.0 * r));
        DepositCheck {
            particles: self.cloud.radii.len(),
            smallest_diameter_m: d(f64::min, f64::INFINITY),
            largest_diameter_m: d(f64::max, 0.0),
            cloud_bottom_m: self.cloud_range[0],
            cloud_top_m: self.cloud_range[1],
            rayleigh_time_s: self.rayleigh_time_s,
            dt_s: self.dt_s,
            min_time_s: self.min_time_s,
            min_steps: (self.min_time_s / self.dt_s).ceil() as u64,
            recoater: self.recoat.as_ref().map(|rc| {
                let kind = rc.spec.kind.name();
                format!(
                    "{kind} at {} m/s, edge at {:e} m, dose {}: starts at {:e} s (the pile has landed), travels {:e} s; \
                     powder past x = {:e} m (DEM frame) leaves",
                    rc.spec.speed, rc.z_edge, rc.spec.dose, rc.path.start, rc.travel_time_s, rc.x_far
                )
            }),
            floor: match &self.floor {
                FloorGeometry::Plate { z } => format!("plate at z = {z:e} m"),
                FloorGeometry::Mesh { path, triangles, .. } => {
                    format!("{} ({} triangles)", path.display(), triangles.len())
                }
            },
        }
    }
}

fn scaled(mesh: &StlMesh, scale: f64) -> Vec<Tri> {
    mesh.triangles.iter().map(|t| t.map(|p| p.map(|c| c * scale))).collect()
}

/// Numbers of a deposited bed (the same keys for every backend).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BedMetrics {
    pub particles: usize,
    /// Particle volume over the volume between the floor and the mean top, -.
    pub packing_fraction: f64,
    pub mean_top_height_m: f64,
    /// Top height statistics over the raster, m.
    pub top_height_m: Stats,
    /// Mean floor height under the bed, m.
    pub mean_floor_height_m: f64,
    pub coordination_number: f64,
    pub max_overlap_rel: f64,
    /// Deepest penetration of a particle into the floor over its radius (<= 0: none).
    pub max_floor_overlap_rel: f64,
    pub segregation_index: f64,
    /// Particles with a centre below the floor surface.
    pub below_floor: usize,
    pub diameter_m: Stats,
    /// Kolmogorov-Smirnov distance of the deposited sizes to the requested distribution.
    pub size_ks_distance: f64,
}

/// Measure a bed on the plan's box.
pub fn measure_bed(bed: &ParticleBed, plan: &DepositPlan) -> (BedMetrics, Vec<PackingBin>, Vec<f64>) {
    let (lx, ly) = (plan.lx, plan.ly);
    let [nx, ny] = plan.raster();
    let floor_heights = match &plan.floor {
        FloorGeometry::Plate { z } => vec![*z; nx * ny],
        FloorGeometry::Mesh { triangles, .. } => heightfield::mesh_heights(triangles, lx, ly, nx, ny),
    };
    let floor_known: Vec<f64> = floor_heights.iter().cloned().filter(|z| z.is_finite()).collect();
    let mean_floor = bed::stats(&floor_known).mean;
    let tops = bed::top_heights(&bed.centres, &bed.radii, lx, ly, nx, ny, plan.floor.bottom());
    let tops: Vec<f64> =
        tops.iter().zip(&floor_heights).map(|(t, f)| if f.is_finite() { t.max(*f) } else { *t }).collect();
    let top_stats = bed::stats(&tops);
    let volume: f64 = bed.radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
    let thickness = top_stats.mean - mean_floor;
    let packing_fraction = if thickness > 0.0 { volume / (lx * ly * thickness) } else { 0.0 };
    let r_min = bed.radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let Contacts { coordination_number, max_overlap_rel, .. } =
        bed::contacts(&bed.centres, &bed.radii, lx, ly, 1e-3 * r_min);
    let (mut below, mut floor_overlap) = (0usize, f64::NEG_INFINITY);
    for (c, &r) in bed.centres.iter().zip(&bed.radii) {
        let (gap, under) = match &plan.floor {
            FloorGeometry::Plate { z } => (c[2] - z, c[2] < *z),
            FloorGeometry::Mesh { triangles, .. } => {
                let dist = heightfield::distance_to_mesh(*c, triangles);
                let local = heightfield::mesh_height_at(triangles, c[0], c[1]);
                (dist, local.is_some_and(|z| c[2] < z))
            }
        };
        floor_overlap = floor_overlap.max((r - gap) / r);
        below += usize::from(under);
    }
    let diameters: Vec<f64> = bed.radii.iter().map(|r| 2.0 * r).collect();
    let ks = powder::ks_statistic(&diameters, |x| powder::truncated_cdf(&plan.size_params, x));
    let z0 = plan.floor.bottom();
    let z1 = bed.centres.iter().zip(&bed.radii).map(|(c, r)| c[2] + r).fold(z0, f64::max);
    let dz = 0.5 * r_min.max(1e-9);
    let profile = bed::packing_profile(&bed.centres, &bed.radii, lx * ly, z0, z1.max(z0 + dz), dz);
    let metrics = BedMetrics {
        particles: bed.radii.len(),
        packing_fraction,
        mean_top_height_m: top_stats.mean,
        top_height_m: top_stats,
        mean_floor_height_m: mean_floor,
        coordination_number,
        max_overlap_rel,
        max_floor_overlap_rel: floor_overlap,
        segregation_index: bed::segregation_index(&bed.centres, &bed.radii),
        below_floor: below,
        diameter_m: bed::stats(&diameters),
        size_ks_distance: ks,
    };
    (metrics, profile, tops)
}

/// What the deposit stage reports (manifest summary, `--json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DepositSummary {
    pub backend: String,
    pub layer: u32,
    pub particles: usize,
    pub dt_s: f64,
    pub rayleigh_time_s: f64,
    pub young_modulus_pa: f64,
    pub steps: u64,
    pub simulated_time_s: f64,
    pub max_speed_m_per_s: f64,
    pub kinetic_energy_j: f64,
    pub rotational_energy_j: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    pub processes: u32,
    pub packing_fraction: f64,
    pub mean_top_height_m: f64,
    pub coordination_number: f64,
    pub max_overlap_rel: f64,
    pub max_floor_overlap_rel: f64,
    pub segregation_index: f64,
    pub below_floor: usize,
    pub size_ks_distance: f64,
    /// Where the dosed powder went, for a recoated layer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recoat: Option<super::recoat::RecoatSummary>,
    pub metrics: BedMetrics,
}

/// Run LIGGGHTS on the plan in `case_dir`; returns the settled bed.
pub fn run_liggghts(
    scene: &Scene,
    plan: &DepositPlan,
    case_dir: &Path,
    cancel: &AtomicBool,
    progress: impl FnMut(liggghts::DepositProgress) + Send,
) -> Result<(ParticleBed, liggghts::LiggghtsRun), LiggghtsError> {
    let s = &scene.spec;
    let material = &scene.material;
    let d_max = plan.cloud.radii.iter().cloned().fold(0.0, f64::max) * 2.0;
    let d_min = plan.cloud.radii.iter().cloned().fold(f64::INFINITY, f64::min) * 2.0;
    let floor = match &plan.floor {
        FloorGeometry::Plate { z } => Floor::Plate { z: *z },
        FloorGeometry::Mesh { path, scale, .. } => Floor::Mesh { stl: path.clone(), scale: *scale },
    };
    let case = LiggghtsCase {
        stage: format!("layer {}, deposit (liggghts)", plan.layer),
        title: s.title.clone(),
        contact: s.deposit.clone(),
        density: plan.density,
        gas_density: material.gas.density,
        gas_viscosity: material.gas.viscosity,
        lx: plan.recoat.as_ref().map_or(plan.lx, |rc| rc.dem_lx),
        ly: plan.ly,
        zlo: plan.floor.bottom() - d_max,
        zhi: plan.cloud_range[1] + d_max,
        floor,
        insertion: s.deposit.insertion,
        particles: plan.cloud.clone(),
        cloud: plan.cloud_range,
        dt: plan.dt_s,
        check_steps: plan.check_steps,
        min_time: plan.min_time_s,
        max_time: s.deposit.max_time,
        settle_speed: s.deposit.settle_speed,
        skin: 0.5 * d_min,
        seed: plan.seed,
        processes: s.deposit.processes,
        blade: plan.recoat.as_ref().and_then(|rc| liggghts_blade(rc, plan.cloud_range[1] + 0.5 * d_max)),
    };
    liggghts::write_case(case_dir, &case)?;
    let run = liggghts::run_case(case_dir, &case, RunControl::new().cancel_flag(cancel), None, progress)?;
    let bed = ParticleBed {
        centres: run.particles.iter().map(|p| p.centre).collect(),
        radii: run.particles.iter().map(|p| p.radius).collect(),
        velocities: run.particles.iter().map(|p| p.velocity).collect(),
    };
    Ok((bed, run))
}
