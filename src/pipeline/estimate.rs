//! How long a run will take on this machine: each stage's work (cells x
//! steps, particles x DEM steps, implicit steps and their stiffness) times
//! the cost per unit of work that `studies::calibrate` measured on this
//! machine with the real stages and cached ([`Throughput`]).
//!
//! The model, stage by stage (docs/design.md#wall-time-estimate):
//! - deposit: particles x DEM steps x seconds per particle-step; the DEM
//!   steps are the settling time over the DEM step, the settling time the
//!   cloud's fall time times the settle-over-fall ratio of the calibration
//!   bed, at most `deposit.max_time`; layers after the first settle on a
//!   triangle floor, at its own calibrated cost;
//! - alpha: cells x seconds per cell;
//! - melt, conduction: cells x steps x seconds per cell-step (explicit), or
//!   per implicit cell-step at the calibrated stiffness scaled by
//!   `(dt / dt_explicit)^p` (the CG iteration count grows as a power of the
//!   condition number; `p` is fitted from two calibration steps);
//! - melt, flow: the whole domain conducts every step, and the flow is
//!   solved in the active region, whose mean size comes from Rosenthal's
//!   moving point source ([`rosenthal_pool`]) swept along the scan path,
//!   grown by the margin; with `flow.active_region = false` it is the whole
//!   domain; one flow sub-step per explicit step limit (the sub-steps follow the
//!   melt's speed, which only the run finds out);
//! - surface: cells x seconds per cell, plus the dwell's implicit steps;
//! - the reference engines: a start-up time plus their work units at their
//!   own calibrated rate.

use super::deposit::{DepositPlan, FloorGeometry};
use super::plan::{thermal_limit_of, Plan};
use crate::native::optics::fresnel::{fresnel_absorptance, RefractiveIndex};
use crate::scene::schema::{AbsorptionModel, DepositBackend, MeltBackend, PhysicsModel, TimeScheme};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Version of the [`Throughput`] file layout; another version is measured again.
pub const THROUGHPUT_VERSION: u32 = 1;

/// Above this estimate `run` warns before it starts, s (an hour).
pub const WARN_ESTIMATE_S: f64 = 3600.0;

/// What the cached figures were measured on: another machine, thread count
/// or build measures them again.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MachineKey {
    pub host: String,
    pub cpu: String,
    pub threads: usize,
    pub slmsim_version: String,
}

impl MachineKey {
    /// This machine, this build, the current rayon thread count.
    pub fn here() -> MachineKey {
        let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default();
        let host = read("/proc/sys/kernel/hostname").trim().to_string();
        let cpu = read("/proc/cpuinfo")
            .lines()
            .find_map(|l| l.strip_prefix("model name").map(|r| r.trim_start_matches([' ', '\t', ':']).to_string()))
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        MachineKey {
            host,
            cpu,
            threads: rayon::current_num_threads(),
            slmsim_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// Cost of the native implicit conduction step.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct ImplicitCost {
    /// Seconds per cell-step at `stiffness`.
    pub s_per_cell_step: f64,
    /// dt over the explicit conduction limit at which it was measured.
    pub stiffness: f64,
    /// Exponent of the cost in the stiffness, fitted between two steps.
    pub exponent: f64,
}

impl ImplicitCost {
    /// Seconds per cell-step at `stiffness` (dt over the explicit limit).
    pub fn at(&self, stiffness: f64) -> f64 {
        self.s_per_cell_step * (stiffness.max(1.0) / self.stiffness).powf(self.exponent)
    }
}

/// A reference engine's cost: a fixed start-up (case set-up, mesh,
/// decomposition, the process) plus its work units.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct EngineCost {
    pub startup_s: f64,
    /// Seconds per unit: cell-step (OpenFOAM) or particle-step (LIGGGHTS).
    pub s_per_unit: f64,
}

impl EngineCost {
    pub fn time(&self, units: f64) -> f64 {
        self.startup_s + units * self.s_per_unit
    }
}

/// The per-unit costs of this machine, measured by `studies::calibrate`
/// with the real stages and cached in [`cache_path`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Throughput {
    pub version: u32,
    pub machine: MachineKey,
    /// When the native figures were measured, Unix s.
    pub measured_at_unix_s: u64,
    /// Wall time of the native calibration, s.
    pub calibration_wall_time_s: f64,
    /// Explicit conduction melt stage (laser, latent heat, losses, outputs), s per cell-step.
    pub conduction_s_per_cell_step: f64,
    pub implicit: ImplicitCost,
    /// What the flow adds per cell-step of its region (interface, enthalpy
    /// advection, curvature, momentum, pressure), s.
    pub flow_extra_s_per_cell_step: f64,
    /// Native DEM on a plate, s per particle-step.
    pub dem_s_per_particle_step: f64,
    /// Native DEM on a triangle floor (every layer after the first), s per particle-step.
    pub dem_mesh_floor_s_per_particle_step: f64,
    /// Settling time of the calibration bed over its cloud's fall time.
    pub settle_over_fall: f64,
    /// Alpha stage, s per cell.
    pub alpha_s_per_cell: f64,
    /// Surface stage without a dwell, s per cell.
    pub surface_s_per_cell: f64,
    /// OpenFOAM melt stage, when it was measured.
    #[serde(default)]
    pub openfoam_melt: Option<EngineCost>,
    /// LIGGGHTS deposit stage, when it was measured.
    #[serde(default)]
    pub liggghts_deposit: Option<EngineCost>,
    /// Engines whose measurement was tried and failed here (not installed,
    /// or their run failed), with why: not tried again until `--calibrate`.
    #[serde(default)]
    pub engines_not_measured: Vec<String>,
}

/// Where the figures are cached: `$SLMSIM_CACHE_DIR`, else
/// `$XDG_CACHE_HOME/slmsim`, else `$HOME/.cache/slmsim`, else the
/// system's temporary directory; the file is `throughput.json`.
pub fn cache_path() -> PathBuf {
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    let dir = env("SLMSIM_CACHE_DIR")
        .or_else(|| env("XDG_CACHE_HOME").map(|d| d.join("slmsim")))
        .or_else(|| env("HOME").map(|d| d.join(".cache").join("slmsim")))
        .unwrap_or_else(|| std::env::temp_dir().join("slmsim"));
    dir.join("throughput.json")
}

/// The cached figures when they were measured here, by this build.
pub fn load_cached(path: &Path) -> Option<Throughput> {
    let text = std::fs::read_to_string(path).ok()?;
    let t: Throughput = serde_json::from_str(&text).ok()?;
    (t.version == THROUGHPUT_VERSION && t.machine == MachineKey::here()).then_some(t)
}

/// Write the figures (to a temporary name, then renamed).
pub fn store(path: &Path, t: &Throughput) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = path.with_extension(format!("json.tmp{}", std::process::id()));
    std::fs::write(&tmp, serde_json::to_string_pretty(t).map_err(std::io::Error::other)?)?;
    std::fs::rename(&tmp, path)
}

/// How [`Throughput::engines_not_measured`] names the engines.
pub const OPENFOAM: &str = "OpenFOAM melt";
pub const LIGGGHTS: &str = "LIGGGHTS deposit";

/// Which engine figures a scene's estimate needs beyond the native ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EngineNeeds {
    pub openfoam_melt: bool,
    pub liggghts_deposit: bool,
}

impl EngineNeeds {
    /// The engines the scene's backends name.
    pub fn of(scene: &Scene) -> EngineNeeds {
        let b = &scene.spec.backend;
        EngineNeeds {
            openfoam_melt: b.melt == MeltBackend::Openfoam,
            liggghts_deposit: scene.spec.powder.is_some() && b.deposit == DepositBackend::Liggghts,
        }
    }
    /// Whether `t` lacks a figure these needs ask for and has not tried it.
    pub fn missing_in(&self, t: &Throughput) -> bool {
        let tried = |name: &str| t.engines_not_measured.iter().any(|n| n.starts_with(name));
        (self.openfoam_melt && t.openfoam_melt.is_none() && !tried(OPENFOAM))
            || (self.liggghts_deposit && t.liggghts_deposit.is_none() && !tried(LIGGGHTS))
    }
}

/// One stage's estimate over all layers.
#[derive(Debug, Clone, Serialize)]
pub struct StageEstimate {
    /// `deposit`, `alpha`, `melt` or `surface`.
    pub stage: &'static str,
    pub backend: &'static str,
    /// Layers this stage runs in.
    pub layers: u32,
    /// One layer, s (`None`: the engine's cost is not measured here).
    pub per_layer_s: Option<f64>,
    /// All layers, s.
    pub estimated_wall_time_s: Option<f64>,
    /// The work the figure is made of, in words.
    pub basis: String,
}

impl StageEstimate {
    /// The same `per_layer_s` in each of `layers` layers.
    fn each(stage: &'static str, backend: &'static str, layers: u32, per: Option<f64>, basis: String) -> StageEstimate {
        StageEstimate {
            stage,
            backend,
            layers,
            per_layer_s: per,
            estimated_wall_time_s: per.map(|p| p * f64::from(layers)),
            basis,
        }
    }
}

/// A run's estimate.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    pub stages: Vec<StageEstimate>,
    /// Sum over the stages that have a figure, s.
    pub estimated_wall_time_s: f64,
    /// False when a stage has no figure (its engine is not measured here):
    /// the total is then a lower bound.
    pub complete: bool,
    /// Mean share of the domain in the flow's active region (flow scenes).
    pub flow_region_fraction: Option<f64>,
    /// The cached figures used.
    pub throughput_file: PathBuf,
}

/// Melt-pool extents of Rosenthal's moving point source on a semi-infinite
/// body (Rosenthal 1946; the thick-plate solution
/// `T - T0 = q / (2 pi k R) exp(-v (R + xi) / (2 kappa))`), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoolExtent {
    /// From the source back to the isotherm's tail.
    pub behind_m: f64,
    /// From the source forward to the isotherm's front.
    pub ahead_m: f64,
    /// Half the widest width; the depth is the same for a point source.
    pub half_width_m: f64,
}

/// The isotherm `T0 + rise_k` of absorbed power `q` (W) moving at `v`
/// (m/s) through a body of conductivity `k` and diffusivity `kappa`.
pub fn rosenthal_pool(q: f64, v: f64, k: f64, kappa: f64, rise_k: f64) -> PoolExtent {
    let behind = q / (2.0 * std::f64::consts::PI * k * rise_k);
    if !(behind.is_finite() && behind > 0.0) {
        return PoolExtent { behind_m: 0.0, ahead_m: 0.0, half_width_m: 0.0 };
    }
    let rise = |xi: f64, r: f64| q / (2.0 * std::f64::consts::PI * k * r) * (-v * (r + xi) / (2.0 * kappa)).exp();
    // Bisection for the root in (lo, hi) of a function positive at lo.
    let root = |f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64| {
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let ahead = root(&|x: f64| rise(x, x) - rise_k, 1e-12 * behind, behind);
    let mut half_width = 0.0_f64;
    for n in 1..200 {
        let xi = ahead - (ahead + behind) * n as f64 / 200.0;
        let r = |y: f64| (xi * xi + y * y).sqrt().max(1e-300);
        if rise(xi, r(0.0)) > rise_k {
            half_width = half_width.max(root(&|y: f64| rise(xi, r(y)) - rise_k, 0.0, behind));
        }
    }
    PoolExtent { behind_m: behind, ahead_m: ahead, half_width_m: half_width }
}

/// `a + b T + c T^2`.
fn poly(p: [f64; 3], t: f64) -> f64 {
    p[0] + p[1] * t + p[2] * t * t
}

/// The scene's pool by [`rosenthal_pool`] at the full absorbed peak power,
/// the scan's top speed, the properties at the mean of the start and the
/// solidus temperature, up to the solidus.
pub fn scene_pool(scene: &Scene) -> PoolExtent {
    let m = &scene.material;
    let t0 = scene.spec.domain.initial_temperature;
    let t_mid = 0.5 * (t0 + m.solidus);
    let k = poly(m.conductivity, t_mid);
    let kappa = k / (m.density * poly(m.specific_heat, t_mid));
    let q = absorbed_share(scene) * scene.scan.max_power();
    rosenthal_pool(q, scene.scan.max_speed(), k, kappa, m.solidus - t0)
}

/// The share of the beam the estimates take as absorbed: the constant
/// model's absorptivity, or with ray tracing the flat plate's Fresnel
/// absorptance at normal incidence (a depression absorbs more by multiple
/// reflections, so this is a floor).
fn absorbed_share(scene: &Scene) -> f64 {
    match scene.spec.laser.absorption {
        AbsorptionModel::Constant => scene.spec.laser.constant_absorptivity(),
        AbsorptionModel::Fresnel => {
            let [n, k] = scene.material.refractive_index;
            RefractiveIndex::new(n, k).map_or(0.0, |index| fresnel_absorptance(index, 1.0))
        }
    }
}

/// Mean share of the domain's cells in the flow's active region over the
/// melt stage: at each of 256 instants the box around the beam positions
/// of the last `behind / v` seconds (the molten tail), grown by the pool's
/// half-width, the margin and one margin of rebuild slack, from the pool's
/// bottom up to the top; zero when nothing has been molten for that long.
pub fn flow_region_fraction(scene: &Scene, plan: &Plan, pool: PoolExtent) -> f64 {
    let s = &scene.spec;
    if !s.flow.active_region {
        return 1.0;
    }
    let g = plan.grid;
    let h = g.cell_size;
    let ext = g.extent();
    let grow = pool.half_width_m.max(pool.ahead_m) + 2.0 * s.flow.active_margin_cells as f64 * h;
    let speed = scene.scan.max_speed();
    let tail = if speed > 0.0 { pool.behind_m / speed } else { plan.end_time_s };
    let surface = s.domain.substrate_thickness + s.powder.as_ref().map_or(0.0, |p| p.layer_thickness);
    let bottom = (surface - pool.half_width_m - s.flow.active_margin_cells as f64 * h).max(0.0);
    let z_share = ((ext[2] - bottom) / ext[2]).clamp(0.0, 1.0);
    const SAMPLES: usize = 256;
    let mut total = 0.0;
    for n in 0..SAMPLES {
        let t = plan.end_time_s * (n as f64 + 0.5) / SAMPLES as f64;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for m in 0..=32 {
            let tm = t - tail * m as f64 / 32.0;
            if tm < 0.0 {
                break;
            }
            let b = scene.scan.beam_at(tm);
            if b.power > 0.0 {
                for d in 0..2 {
                    lo[d] = lo[d].min(b.position[d]);
                    hi[d] = hi[d].max(b.position[d]);
                }
            }
        }
        if lo[0] > hi[0] {
            continue;
        }
        let share = |d: usize| ((hi[d] + grow).min(ext[d]) - (lo[d] - grow).max(0.0)).max(0.0) / ext[d];
        total += share(0) * share(1) * z_share;
    }
    total / SAMPLES as f64
}

/// Melt steps of a powder layer: the melt stage shortens an explicit step
/// that the powder's partly filled cells cannot take
/// (`pipeline::melt::stage_time_step`); the estimate puts the loose cloud's
/// spheres on the plate (the same particles, before they settle) and
/// takes that field's limit.
fn powder_steps(scene: &Scene, plan: &Plan, deposit: &DepositPlan) -> u64 {
    let s = &scene.spec;
    let explicit = s.time.scheme == TimeScheme::Explicit && s.physics.has(PhysicsModel::Conduction);
    let FloorGeometry::Plate { z } = deposit.floor else { return plan.steps };
    if !explicit || matches!(s.time.dt, crate::scene::schema::TimeStep::Fixed(_)) {
        return plan.steps;
    }
    let mut alpha = crate::geometry::substrate_alpha(&plan.grid, z);
    crate::geometry::alpha::add_spheres(&plan.grid, &deposit.cloud.centres, &deposit.cloud.radii, &mut alpha);
    for a in &mut alpha {
        *a = a.min(1.0);
    }
    let dt = s.time.safety * thermal_limit_of(scene, &plan.grid, &alpha);
    if plan.dt_s <= dt {
        return plan.steps;
    }
    (plan.end_time_s / dt).ceil().max(1.0) as u64
}

/// Estimate every stage of `scene`'s run from `plan` (and the first
/// layer's deposit plan, for a powder scene) with the figures `t`.
pub fn estimate(
    scene: &Scene,
    plan: &Plan,
    deposit: Option<&DepositPlan>,
    t: &Throughput,
    throughput_file: &Path,
) -> Estimate {
    let s = &scene.spec;
    let layers = s.layers.count;
    let cells = plan.cells as f64;
    let melt_steps = deposit.map_or(plan.steps, |d| powder_steps(scene, plan, d));
    let deposit = deposit.map(DepositPlan::check);
    let deposit = deposit.as_ref();
    let mut stages = Vec::new();
    if let Some(d) = deposit {
        let ratio = t.settle_over_fall;
        let settle = (d.min_time_s * ratio).min(s.deposit.max_time.max(d.min_time_s));
        let steps = (settle / d.dt_s).ceil();
        let units = d.particles as f64 * steps;
        let on_mesh = d.floor.starts_with("stl");
        let basis = format!(
            "{} particles x {steps:.3e} DEM steps (settled near {settle:.3e} s: fall time x {ratio:.2}){}",
            d.particles,
            if layers > 1 { "; layers after the first on the last layer's STL" } else { "" }
        );
        match s.backend.deposit {
            DepositBackend::Native => {
                let plate = if on_mesh { t.dem_mesh_floor_s_per_particle_step } else { t.dem_s_per_particle_step };
                let first = units * plate;
                let later = units * t.dem_mesh_floor_s_per_particle_step;
                let mut e = StageEstimate::each("deposit", "native", layers, Some(first), basis);
                e.estimated_wall_time_s = Some(first + later * f64::from(layers - 1));
                stages.push(e);
            }
            DepositBackend::Liggghts => {
                let per = t.liggghts_deposit.map(|c| c.time(units));
                stages.push(StageEstimate::each("deposit", "liggghts", layers, per, basis));
            }
        }
    }
    stages.push(StageEstimate::each(
        "alpha",
        "analytic",
        layers,
        Some(cells * t.alpha_s_per_cell),
        format!("{} cells", plan.cells),
    ));
    let work = cells * melt_steps as f64;
    let flow = s.physics.has(PhysicsModel::Flow);
    let thermal_limit = plan.limits.iter().find(|l| l.name == "thermal").map_or(plan.dt_s, |l| l.dt_s);
    let mut region = None;
    match s.backend.melt {
        MeltBackend::Openfoam => {
            let basis = format!("{} cells x {melt_steps} steps on OpenFOAM", plan.cells);
            stages.push(StageEstimate::each("melt", "openfoam", layers, t.openfoam_melt.map(|c| c.time(work)), basis));
        }
        MeltBackend::Native if s.time.scheme == TimeScheme::Implicit => {
            let stiffness = plan.dt_s / thermal_limit;
            let basis = format!(
                "{} cells x {melt_steps} implicit steps at dt {stiffness:.3e} x the explicit limit",
                plan.cells
            );
            stages.push(StageEstimate::each("melt", "native", layers, Some(work * t.implicit.at(stiffness)), basis));
        }
        MeltBackend::Native if flow => {
            let share = flow_region_fraction(scene, plan, scene_pool(scene));
            region = Some(share);
            let secs = work * (t.conduction_s_per_cell_step + share * t.flow_extra_s_per_cell_step);
            let basis = format!(
                "{} cells x {melt_steps} steps, the flow in {:.1} % of them (active region, Rosenthal pool), one sub-step per step",
                plan.cells,
                100.0 * share
            );
            stages.push(StageEstimate::each("melt", "native", layers, Some(secs), basis));
        }
        MeltBackend::Native => {
            let basis = format!("{} cells x {melt_steps} explicit steps", plan.cells);
            stages.push(StageEstimate::each(
                "melt",
                "native",
                layers,
                Some(work * t.conduction_s_per_cell_step),
                basis,
            ));
        }
    }
    let surface = cells * t.surface_s_per_cell;
    let l = &s.layers;
    if layers > 1 && l.dwell_time > 0.0 && l.dwell_steps > 0 {
        let stiffness = l.dwell_time / f64::from(l.dwell_steps) / thermal_limit;
        let dwell = cells * f64::from(l.dwell_steps) * t.implicit.at(stiffness);
        let basis = format!(
            "{} cells, and a dwell of {} implicit steps at {stiffness:.3e} x the explicit limit between layers",
            plan.cells, l.dwell_steps
        );
        // The last layer has no dwell.
        let total = surface * f64::from(layers) + dwell * f64::from(layers - 1);
        let mut e = StageEstimate::each("surface", "native", layers, Some(surface + dwell), basis);
        e.estimated_wall_time_s = Some(total);
        stages.push(e);
    } else {
        stages.push(StageEstimate::each("surface", "native", layers, Some(surface), format!("{} cells", plan.cells)));
    }
    let estimated_wall_time_s = stages.iter().filter_map(|s| s.estimated_wall_time_s).sum();
    let complete = stages.iter().all(|s| s.estimated_wall_time_s.is_some());
    Estimate {
        stages,
        estimated_wall_time_s,
        complete,
        flow_region_fraction: region,
        throughput_file: throughput_file.to_path_buf(),
    }
}

/// A duration in words: "42 s", "3.5 min", "2.1 h", "4.0 days".
pub fn human_duration(s: f64) -> String {
    if !s.is_finite() {
        return format!("{s} s");
    }
    if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 3.0 * 86400.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s < 3.0 * 365.25 * 86400.0 {
        format!("{:.1} days", s / 86400.0)
    } else {
        format!("{:.2e} years", s / (365.25 * 86400.0))
    }
}

/// A duration as `run --max-estimate` takes it: seconds, or a number with
/// `s`, `min`, `h` or `d`; `none` is no limit (infinite).
pub fn parse_duration(text: &str) -> Result<f64, String> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("none") {
        return Ok(f64::INFINITY);
    }
    let split = t.find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E').unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let scale = match unit.trim() {
        "" | "s" => 1.0,
        "min" => 60.0,
        "h" => 3600.0,
        "d" => 86400.0,
        u => return Err(format!("unknown unit {u:?}: allowed s, min, h, d (or `none`)")),
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v * scale),
        _ => Err(format!("{text:?}: a positive number of seconds, or with s, min, h or d (e.g. 7d), or `none`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosenthal_tail_is_the_closed_form_and_the_pool_is_longer_than_wide() {
        // Ti-6Al-4V-like: k 18 W/m/K, kappa 6e-6 m2/s, 75 W, 1.25 m/s, 1500 K rise.
        let p = rosenthal_pool(75.0, 1.25, 18.0, 6e-6, 1500.0);
        let behind = 75.0 / (2.0 * std::f64::consts::PI * 18.0 * 1500.0);
        assert!((p.behind_m - behind).abs() < 1e-12 * behind);
        // On the front the isotherm satisfies the solution itself.
        let front = 75.0 / (2.0 * std::f64::consts::PI * 18.0 * p.ahead_m) * (-1.25 * p.ahead_m / 6e-6).exp();
        assert!((front - 1500.0).abs() < 1e-6 * 1500.0, "front rise {front}");
        assert!(p.ahead_m < p.half_width_m && p.half_width_m < p.behind_m, "{p:?}");
    }

    #[test]
    fn a_resting_source_melts_a_hemisphere() {
        let p = rosenthal_pool(50.0, 0.0, 20.0, 5e-6, 1000.0);
        let r = 50.0 / (2.0 * std::f64::consts::PI * 20.0 * 1000.0);
        for v in [p.behind_m, p.ahead_m, p.half_width_m] {
            assert!((v - r).abs() < 2e-2 * r, "{p:?} against radius {r}");
        }
    }

    #[test]
    fn implicit_cost_scales_with_the_fitted_power() {
        let c = ImplicitCost { s_per_cell_step: 1e-7, stiffness: 100.0, exponent: 0.5 };
        assert!((c.at(400.0) - 2e-7).abs() < 1e-20);
        assert!((c.at(0.1) - 1e-8).abs() < 1e-20, "below the explicit limit it costs as at 1");
    }

    #[test]
    fn max_estimate_takes_seconds_units_and_none() {
        assert_eq!(parse_duration("7d"), Ok(7.0 * 86400.0));
        assert_eq!(parse_duration("90"), Ok(90.0));
        assert_eq!(parse_duration("1.5h"), Ok(5400.0));
        assert_eq!(parse_duration("2e3 s"), Ok(2000.0));
        assert_eq!(parse_duration("10min"), Ok(600.0));
        assert_eq!(parse_duration("none"), Ok(f64::INFINITY));
        for bad in ["", "-1", "0", "3 weeks", "h", "nan"] {
            assert!(parse_duration(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn a_cache_from_another_machine_or_layout_is_not_used() {
        let dir = std::env::temp_dir().join(format!("slmsim-estimate-test-{}", std::process::id()));
        let path = dir.join("throughput.json");
        let mut t = Throughput {
            version: THROUGHPUT_VERSION,
            machine: MachineKey::here(),
            measured_at_unix_s: 0,
            calibration_wall_time_s: 1.0,
            conduction_s_per_cell_step: 1e-8,
            implicit: ImplicitCost { s_per_cell_step: 1e-6, stiffness: 100.0, exponent: 0.5 },
            flow_extra_s_per_cell_step: 1e-6,
            dem_s_per_particle_step: 1e-7,
            dem_mesh_floor_s_per_particle_step: 5e-7,
            settle_over_fall: 3.0,
            alpha_s_per_cell: 1e-7,
            surface_s_per_cell: 1e-6,
            openfoam_melt: None,
            liggghts_deposit: None,
            engines_not_measured: Vec::new(),
        };
        store(&path, &t).expect("stored");
        assert!(load_cached(&path).is_some(), "this machine's own file is used");
        t.machine.host.push_str("-elsewhere");
        store(&path, &t).expect("stored");
        assert!(load_cached(&path).is_none(), "another host's figures are used");
        t.machine = MachineKey::here();
        t.version += 1;
        store(&path, &t).expect("stored");
        assert!(load_cached(&path).is_none(), "another layout is used");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn durations_read_in_the_unit_that_fits() {
        assert_eq!(human_duration(42.0), "42.0 s");
        assert_eq!(human_duration(600.0), "10.0 min");
        assert_eq!(human_duration(3.0 * 3600.0), "3.0 h");
        assert_eq!(human_duration(10.0 * 86400.0), "10.0 days");
    }
}
