//! The powder and its deposition: `[powder]` (what is spread) and `[deposit]`
//! (how the DEM spreads it). Both backends (LIGGGHTS and the native DEM) read
//! these same values; keywords follow LIGGGHTS' own names (`hertz`,
//! `tangential history`, `rolling_friction cdt|epsd`).

use super::schema::TimeStep;
use serde::{Deserialize, Serialize};

/// `[powder]`: used by the deposition stage.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PowderSpec {
    /// Powder layer thickness, m. `layer_thickness = 40.0e-6`
    pub layer_thickness: f64,
    /// Particle density, kg/m3. `density = 4430.0`
    #[serde(default = "default_powder_density")]
    pub density: f64,
    /// Log-normal diameters, given by median and `sigma_ln` (or `geometric_std`),
    /// or by `mean_diameter` and `std_diameter`, clipped to [min, max]:
    /// `size_distribution = { median_diameter = 26.0e-6, sigma_ln = 0.3, min_diameter = 10.0e-6, max_diameter = 50.0e-6 }`
    pub size_distribution: LogNormal,
    /// Seed of the size sampler and of the initial cloud; the same seed gives
    /// the same particles on every machine. `seed = 20181`
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Particle volume deposited per layer, as a fraction of the layer box
    /// (domain x-y area times `layer_thickness`), (0, 0.74]. `fill_fraction = 0.5`
    #[serde(default = "default_fill_fraction")]
    pub fill_fraction: f64,
    /// Solid fraction of the loose cloud the particles start from (sets its
    /// height), (0, 0.3]. `cloud_fraction = 0.1`
    #[serde(default = "default_cloud_fraction")]
    pub cloud_fraction: f64,
}

fn default_powder_density() -> f64 {
    4430.0
}
fn default_seed() -> u64 {
    20181
}
fn default_fill_fraction() -> f64 {
    0.5
}
fn default_cloud_fraction() -> f64 {
    0.1
}

/// A log-normal diameter distribution, truncated to [min, max]. Exactly one
/// of three parameterisations: `median_diameter` + `sigma_ln`,
/// `median_diameter` + `geometric_std` (= exp(sigma_ln)), or `mean_diameter`
/// + `std_diameter` (of the untruncated distribution).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct LogNormal {
    /// Median diameter exp(mu), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median_diameter: Option<f64>,
    /// Standard deviation of ln(d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_ln: Option<f64>,
    /// Geometric standard deviation exp(sigma_ln), >= 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometric_std: Option<f64>,
    /// Arithmetic mean diameter, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_diameter: Option<f64>,
    /// Arithmetic standard deviation of the diameter, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std_diameter: Option<f64>,
    /// Smallest diameter kept, m.
    pub min_diameter: f64,
    /// Largest diameter kept, m.
    pub max_diameter: f64,
}

/// The resolved parameters of a truncated log-normal: ln(d) ~ N(mu, sigma).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogNormalParams {
    /// Mean of ln(d / 1 m).
    pub mu: f64,
    /// Standard deviation of ln(d).
    pub sigma: f64,
    /// Smallest diameter kept, m.
    pub min_diameter: f64,
    /// Largest diameter kept, m.
    pub max_diameter: f64,
}

impl LogNormal {
    /// mu and sigma of ln(d), or the name of the field that is missing or
    /// conflicting (validation reports it with the scene's line).
    pub fn params(&self) -> Result<LogNormalParams, (&'static str, &'static str)> {
        let (mu, sigma) = match (self.median_diameter, self.sigma_ln, self.geometric_std, self.mean_diameter) {
            (Some(_), _, _, Some(_)) => {
                return Err((
                    "powder.size_distribution.mean_diameter",
                    "give median_diameter or mean_diameter, not both",
                ))
            }
            (Some(_), Some(_), Some(_), None) => {
                return Err(("powder.size_distribution.geometric_std", "give sigma_ln or geometric_std, not both"))
            }
            (Some(m), Some(s), None, None) => (m.ln(), s),
            (Some(m), None, Some(g), None) => (m.ln(), g.ln()),
            (Some(_), None, None, None) => {
                return Err(("powder.size_distribution.sigma_ln", "sigma_ln or geometric_std is required"))
            }
            (None, _, _, Some(mean)) => {
                if self.sigma_ln.is_some() || self.geometric_std.is_some() {
                    return Err(("powder.size_distribution.sigma_ln", "with mean_diameter give std_diameter instead"));
                }
                let Some(sd) = self.std_diameter else {
                    return Err(("powder.size_distribution.std_diameter", "required with mean_diameter"));
                };
                let s2 = (1.0 + (sd / mean).powi(2)).ln();
                (mean.ln() - 0.5 * s2, s2.sqrt())
            }
            (None, _, _, None) => {
                return Err((
                    "powder.size_distribution.median_diameter",
                    "median_diameter or mean_diameter is required",
                ))
            }
        };
        if self.std_diameter.is_some() && self.mean_diameter.is_none() {
            return Err(("powder.size_distribution.std_diameter", "std_diameter goes with mean_diameter"));
        }
        Ok(LogNormalParams { mu, sigma, min_diameter: self.min_diameter, max_diameter: self.max_diameter })
    }
}

/// Rolling resistance model, LIGGGHTS' `rolling_friction` keyword.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum RollingModel {
    /// Constant directional torque (`rolling_friction cdt`).
    #[default]
    Cdt,
    /// Elastic-plastic spring-dashpot (`rolling_friction epsd`).
    Epsd,
    /// No rolling resistance.
    Off,
}

impl RollingModel {
    /// LIGGGHTS' keyword (`off` for none).
    pub fn keyword(self) -> &'static str {
        match self {
            RollingModel::Cdt => "cdt",
            RollingModel::Epsd => "epsd",
            RollingModel::Off => "off",
        }
    }
}

/// The floor the powder lands on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum FloorSpec {
    /// `floor = "plate"`: the flat top of the substrate.
    Keyword(PlateKeyword),
    /// `floor = { stl = "floor.stl", scale = 1.0e-6 }`: a triangle mesh
    /// (relative to the scene file; `scale` multiplies its coordinates to m).
    Stl {
        stl: String,
        #[serde(default = "unit_scale")]
        scale: f64,
    },
}

fn unit_scale() -> f64 {
    1.0
}

/// The only keyword a floor accepts.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PlateKeyword {
    Plate,
}

impl Default for FloorSpec {
    fn default() -> Self {
        FloorSpec::Keyword(PlateKeyword::Plate)
    }
}

/// How the particles enter the DEM.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Insertion {
    /// The sampled particles themselves, exact continuous sizes (LIGGGHTS `read_data`).
    #[default]
    Exact,
    /// LIGGGHTS inserts them: the log-normal discretised into `size_classes`
    /// templates mixed by number, `fix insert/pack` into the cloud region.
    Pack,
}

/// Drag law of the one-way gas coupling.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DragLaw {
    /// F = 3 pi mu d (u_gas - v).
    Stokes,
    /// Schiller and Naumann (1935): Stokes times (1 + 0.15 Re^0.687), Re < 1000.
    SchillerNaumann,
}

/// `drag = { law = "stokes", gas_velocity = [0.0, 0.0, 0.0] }`: one-way drag
/// of a still or uniformly moving gas (density and viscosity from `[material.gas]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DragSpec {
    pub law: DragLaw,
    /// Gas velocity, m/s.
    #[serde(default)]
    pub gas_velocity: [f64; 3],
}

/// Kind of recoater.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RecoaterKind {
    /// A vertical blade: a slab `thickness` thick, its lower edge at the
    /// layer's recoat plane.
    Blade,
    /// A cylinder of `radius` along y, its lowest line at the recoat plane,
    /// turning at `rotation` rad/s about +y.
    Roller,
}

/// `recoater = { kind = "blade", speed = 0.1 }`: powder dosed in front of a
/// recoater that spreads it along +x over the floor, its lower edge (or the
/// roller's lowest line) at the layer's recoat plane (one layer thickness
/// above the base), so `powder.layer_thickness` is the gap. Excess powder
/// leaves over the far side and is counted.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecoaterSpec {
    pub kind: RecoaterKind,
    /// Travel speed along +x, m/s. `speed = 0.1`
    pub speed: f64,
    /// Dosed powder over what the layer's gap holds at
    /// `powder.fill_fraction`. `dose = 2.0`
    #[serde(default = "default_dose")]
    pub dose: f64,
    /// Blade thickness along x, m. `thickness = 50.0e-6`
    #[serde(default = "default_blade_thickness")]
    pub thickness: f64,
    /// Roller radius, m. `radius = 100.0e-6`
    #[serde(default = "default_roller_radius")]
    pub radius: f64,
    /// Roller angular velocity about +y, rad/s. Positive is the sense of a
    /// wheel rolling forward (its lowest line moves along -x, at the travel
    /// speed when rotation = speed / radius); spreading rollers
    /// counter-rotate: negative. `rotation = 0.0`
    #[serde(default)]
    pub rotation: f64,
}

impl RecoaterKind {
    /// The scene's word for it.
    pub fn name(self) -> &'static str {
        match self {
            RecoaterKind::Blade => "blade",
            RecoaterKind::Roller => "roller",
        }
    }
}

fn default_dose() -> f64 {
    2.0
}
fn default_blade_thickness() -> f64 {
    50.0e-6
}
fn default_roller_radius() -> f64 {
    100.0e-6
}

/// `[deposit]`: contact model and settling of the DEM (both backends).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DepositSpec {
    /// Young's modulus, Pa. Default 1.2e11 (the paper's Ti-6Al-4V; LIGGGHTS
    /// gets `hard_particles yes`). A softened value such as 1.0e7 buys a
    /// ~100x larger time step at the cost of larger overlaps: a speed/accuracy
    /// trade the user makes explicitly. `young_modulus = 1.2e11`
    #[serde(default = "default_young")]
    pub young_modulus: f64,
    /// Poisson's ratio. `poisson_ratio = 0.34`
    #[serde(default = "default_poisson")]
    pub poisson_ratio: f64,
    /// Coefficient of restitution, particle-particle and particle-wall. `restitution = 0.3`
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    /// Coulomb friction coefficient. `friction = 0.5`
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Rolling friction coefficient (not given in the paper). `rolling_friction = 0.1`
    #[serde(default = "default_rolling")]
    pub rolling_friction: f64,
    /// `rolling_model = "cdt"` (default), `"epsd"` or `"off"`.
    #[serde(default)]
    pub rolling_model: RollingModel,
    /// Viscous damping of the `epsd` rolling spring (LIGGGHTS'
    /// `coefficientRollingViscousDamping`), [0, 1]. `rolling_damping = 0.3`
    #[serde(default = "default_rolling_damping")]
    pub rolling_damping: f64,
    /// `floor = "plate"` (default) or `{ stl = "floor.stl", scale = 1.0e-6 }`.
    #[serde(default)]
    pub floor: FloorSpec,
    /// `insertion = "exact"` (default: our particles, `read_data`) or `"pack"`.
    #[serde(default)]
    pub insertion: Insertion,
    /// Number of size classes when `insertion = "pack"`, [1, 64]. `size_classes = 8`
    #[serde(default = "default_classes")]
    pub size_classes: u32,
    /// DEM time step: `"auto"` (a fraction of the Rayleigh time of the
    /// smallest particle) or seconds. `dt = "auto"`
    #[serde(default = "default_dt")]
    pub dt: TimeStep,
    /// Fraction of the Rayleigh time used by `dt = "auto"`, (0, 1]. `rayleigh_fraction = 0.1`
    #[serde(default = "default_rayleigh_fraction")]
    pub rayleigh_fraction: f64,
    /// Settled when every particle is slower than this, m/s. `settle_speed = 1.0e-3`
    #[serde(default = "default_settle_speed")]
    pub settle_speed: f64,
    /// Simulated time between settling checks, s. `check_interval = 2.0e-4`
    #[serde(default = "default_check_interval")]
    pub check_interval: f64,
    /// Longest simulated deposition time, s; not settled by then is an error. `max_time = 0.1`
    #[serde(default = "default_max_time")]
    pub max_time: f64,
    /// Initial downward speed of the cloud, m/s. `drop_speed = 0.0`
    #[serde(default)]
    pub drop_speed: f64,
    /// MPI processes for LIGGGHTS (1 = serial). `processes = 1`
    #[serde(default = "default_processes")]
    pub processes: u32,
    /// Optional one-way gas drag.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drag: Option<DragSpec>,
    /// Optional recoater; without it the powder rains onto the floor from
    /// a loose cloud.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recoater: Option<RecoaterSpec>,
}

fn default_young() -> f64 {
    1.2e11
}
fn default_poisson() -> f64 {
    0.34
}
fn default_restitution() -> f64 {
    0.3
}
fn default_friction() -> f64 {
    0.5
}
fn default_rolling() -> f64 {
    0.1
}
fn default_rolling_damping() -> f64 {
    0.3
}
fn default_classes() -> u32 {
    8
}
fn default_dt() -> TimeStep {
    TimeStep::Keyword(super::schema::AutoKeyword::Auto)
}
fn default_rayleigh_fraction() -> f64 {
    0.1
}
fn default_settle_speed() -> f64 {
    1.0e-3
}
fn default_check_interval() -> f64 {
    2.0e-4
}
fn default_max_time() -> f64 {
    0.1
}
fn default_processes() -> u32 {
    1
}

impl Default for DepositSpec {
    fn default() -> Self {
        DepositSpec {
            young_modulus: default_young(),
            poisson_ratio: default_poisson(),
            restitution: default_restitution(),
            friction: default_friction(),
            rolling_friction: default_rolling(),
            rolling_model: RollingModel::default(),
            rolling_damping: default_rolling_damping(),
            floor: FloorSpec::default(),
            insertion: Insertion::default(),
            size_classes: default_classes(),
            dt: default_dt(),
            rayleigh_fraction: default_rayleigh_fraction(),
            settle_speed: default_settle_speed(),
            check_interval: default_check_interval(),
            max_time: default_max_time(),
            drop_speed: 0.0,
            processes: default_processes(),
            drag: None,
            recoater: None,
        }
    }
}

/// Rayleigh time step of a sphere, s (docs/verification.md#dem-contact):
/// `t_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766)`, `G = E / (2 (1 + nu))`.
pub fn rayleigh_time(radius: f64, density: f64, young_modulus: f64, poisson_ratio: f64) -> f64 {
    let shear = young_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * radius * (density / shear).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_std_give_the_same_log_normal_as_median_and_sigma() {
        let (mu, sigma) = ((26.0e-6f64).ln(), 0.3f64);
        let mean = (mu + 0.5 * sigma * sigma).exp();
        let sd = mean * ((sigma * sigma).exp() - 1.0).sqrt();
        let d = LogNormal {
            mean_diameter: Some(mean),
            std_diameter: Some(sd),
            min_diameter: 1e-6,
            max_diameter: 1e-4,
            ..Default::default()
        };
        let p = d.params().expect("valid");
        assert!((p.mu - mu).abs() < 1e-12 && (p.sigma - sigma).abs() < 1e-12, "{p:?}");
        let g = LogNormal {
            median_diameter: Some(26.0e-6),
            geometric_std: Some(sigma.exp()),
            min_diameter: 1e-6,
            max_diameter: 1e-4,
            ..Default::default()
        };
        let q = g.params().expect("valid");
        assert!((q.mu - mu).abs() < 1e-12 && (q.sigma - sigma).abs() < 1e-12);
    }

    #[test]
    fn conflicting_parameterisations_are_refused() {
        let d = LogNormal {
            median_diameter: Some(2e-5),
            mean_diameter: Some(2e-5),
            std_diameter: Some(1e-6),
            min_diameter: 1e-6,
            max_diameter: 1e-4,
            ..Default::default()
        };
        assert_eq!(d.params().unwrap_err().0, "powder.size_distribution.mean_diameter");
        let e = LogNormal { median_diameter: Some(2e-5), min_diameter: 1e-6, max_diameter: 1e-4, ..Default::default() };
        assert_eq!(e.params().unwrap_err().0, "powder.size_distribution.sigma_ln");
    }

    #[test]
    fn rayleigh_time_matches_the_reference_engines_note() {
        // docs/engines.md#time-step-and-stiffness: ~9e-9 s at 120 GPa for an 8.6 um Ti particle.
        let t = rayleigh_time(8.6e-6, 4430.0, 1.2e11, 0.34);
        assert!((8.0e-9..1.0e-8).contains(&t), "{t}");
    }
}
