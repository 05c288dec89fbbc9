//! The derived numbers of a scene: grid, memory, stability limits, time step
//! and step count. `slmsim check` prints them; `slmsim run` follows them.

use crate::material::thermal::ThermalLaw;
use crate::mesh::Grid;
use crate::native::stability::{capillary_limit, thermal_limit, viscous_limit, Limit};
use crate::scene::schema::{AbsorptionModel, EndTime, PhysicsModel, ThermalBoundarySpec, TimeScheme, TimeStep};
use crate::scene::{Scene, SceneError};
use serde::Serialize;

/// Bytes per cell the native conduction stage holds (alpha, |grad alpha|,
/// T, T_next, k, laser source, peak T: seven f64 fields; and the copy of
/// alpha, T and peak T the stage keeps as its last good state: three more).
pub const CONDUCTION_BYTES_PER_CELL: usize = 10 * 8;

/// Extra native memory per cell of the flow solve (face velocities, the
/// predictor's and projection's face arrays, the multigrid hierarchy and CG
/// vectors, the interface scheme's and height functions' buffers, the
/// enthalpy-advection fluxes): about 80 f64 per cell, an estimate; and the
/// state's whole-grid face velocities and p_rgh with their copy in the last
/// good state (eight f64).
pub const FLOW_BYTES_PER_CELL: usize = 640 + 8 * 8;

/// Extra memory of Fresnel absorption, bytes per cell: the traced power
/// per cell (8), and per trace the padded alpha (8) and the plane index (4).
pub const FRESNEL_BYTES_PER_CELL: usize = 8 + 8 + 4;

/// Reference speed for the advection limit before a flow field exists, m/s.
pub const REFERENCE_FLOW_SPEED: f64 = 1.0;

/// The explicit conduction limit of a real metal-fraction field (powder,
/// solidified layers): exact over its cells, over the whole temperature
/// range, s.
pub fn thermal_limit_of(scene: &Scene, grid: &Grid, alpha: &[f64]) -> f64 {
    let s = &scene.spec;
    let m = &scene.material;
    let law = ThermalLaw::new(m, s.physics.has(PhysicsModel::LatentHeat));
    let fixed = |b: ThermalBoundarySpec| matches!(b, ThermalBoundarySpec::Fixed { .. });
    let b = &s.boundary;
    let faces = [fixed(b.sides), fixed(b.sides), fixed(b.sides), fixed(b.sides), fixed(b.bottom), fixed(b.top)];
    let t_lo = s.domain.initial_temperature.min(m.ambient_temperature);
    thermal_limit(grid, alpha, &law, t_lo, law.property_cap, faces)
}

/// Memory this process may still take, bytes: `MemAvailable` of
/// `/proc/meminfo`, lowered to the control group's limit less its usage
/// where one is set (cgroup v2 `memory.max`, v1 `memory.limit_in_bytes`);
/// `None` where neither can be read (not Linux).
pub fn available_memory_bytes() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines().find_map(|l| {
            let rest = l.strip_prefix("MemAvailable:")?;
            let kib: u64 = rest.trim().trim_end_matches("kB").trim().parse().ok()?;
            Some(kib * 1024)
        })
    });
    let read = |p: &str| std::fs::read_to_string(p).ok().and_then(|t| t.trim().parse::<u64>().ok());
    let cgroup = [
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ]
    .iter()
    .find_map(|(limit, usage)| Some(read(limit)?.saturating_sub(read(usage).unwrap_or(0))));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Whether the plan's memory fits what the machine has available now.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MemoryFit {
    /// The plan's native estimate, bytes.
    pub needed_bytes: usize,
    /// What the machine has available ([`available_memory_bytes`]), bytes.
    pub available_bytes: Option<u64>,
    /// `false` when the estimate exceeds what is available.
    pub fits: bool,
}

impl MemoryFit {
    /// The plan's estimate against this machine now.
    pub fn of(plan: &Plan) -> MemoryFit {
        let available = available_memory_bytes();
        MemoryFit {
            needed_bytes: plan.memory_bytes,
            available_bytes: available,
            fits: available.is_none_or(|a| plan.memory_bytes as u64 <= a),
        }
    }
}

/// Bytes in binary units: "17.1 MiB", "32.8 GiB".
pub fn human_bytes(b: f64) -> String {
    const GIB: f64 = 1024.0 * 1024.0 * 1024.0;
    if b >= 0.1 * GIB {
        format!("{:.1} GiB", b / GIB)
    } else {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    }
}

/// A scene's derived numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    pub grid: Grid,
    pub cells: usize,
    /// Box actually covered by whole cells, m.
    pub covered_size_m: [f64; 3],
    /// Native memory estimate of the melt stage, bytes.
    pub memory_bytes: usize,
    pub limits: Vec<Limit>,
    /// The time step used, s.
    pub dt_s: f64,
    /// Which limit set it (`fixed` for a fixed dt).
    pub dt_set_by: String,
    /// End of the melt stage, s.
    pub end_time_s: f64,
    /// End of the scan path, s.
    pub scan_end_s: f64,
    pub steps: u64,
    /// Beam travel per step over the beam radius.
    pub laser_travel_per_step_radii: f64,
    /// Cell updates the melt stage will do per layer.
    pub cell_updates: f64,
    /// Physics terms named, in scene order.
    pub physics: Vec<&'static str>,
    /// How the laser is absorbed: `"constant"` or `"fresnel"`.
    pub absorption: &'static str,
    /// The interface advection scheme (`vof.scheme`) when `flow` is on;
    /// `None` for a conduction-only scene, which advects nothing.
    pub vof_scheme: Option<&'static str>,
}

impl Plan {
    /// Derive the plan; refuses a fixed dt above an applicable stability limit.
    pub fn new(scene: &Scene) -> Result<Plan, SceneError> {
        let s = &scene.spec;
        let grid = Grid::covering(s.domain.size, s.mesh.cell_size);
        let h = grid.cell_size;
        let m = &scene.material;
        let physics = &s.physics;
        let law = ThermalLaw::new(m, physics.has(PhysicsModel::LatentHeat));
        let mut limits = Vec::new();
        // Thermal: exact over a 3 x 3 column of the flat-substrate alpha
        // (every column of a flat substrate is alike).
        let column = Grid { nx: 3, ny: 3, nz: grid.nz, cell_size: h };
        let alpha = crate::geometry::substrate_alpha(&column, s.domain.substrate_thickness);
        let fixed = |b: ThermalBoundarySpec| matches!(b, ThermalBoundarySpec::Fixed { .. });
        let b = &s.boundary;
        let faces = [fixed(b.sides), fixed(b.sides), fixed(b.sides), fixed(b.sides), fixed(b.bottom), fixed(b.top)];
        let t_lo = s.domain.initial_temperature.min(m.ambient_temperature);
        // The centre column of the 3 x 3 block sees the same alpha on all four
        // sides (an interior column); the edge columns carry the side faces,
        // which add 2 k_c when held at a fixed temperature.
        let dt_thermal = thermal_limit(&column, &alpha, &law, t_lo, law.property_cap, faces);
        limits.push(Limit {
            name: "thermal",
            dt_s: dt_thermal,
            applies: physics.has(PhysicsModel::Conduction) && s.time.scheme == TimeScheme::Explicit,
            formula: if s.time.scheme == TimeScheme::Explicit && s.powder.is_none() {
                "min over cells of H'(T) h^2 / sum_faces k_f (explicit conduction)".into()
            } else if s.time.scheme == TimeScheme::Explicit {
                "min over cells of H'(T) h^2 / sum_faces k_f on the substrate; each melt stage re-checks its real \
                 powder field and shortens dt where it needs"
                    .into()
            } else {
                "none: time.scheme = \"implicit\" is unconditionally stable".into()
            },
        });
        let speed = scene.scan.max_speed();
        let travel = s.time.laser_travel_fraction * s.laser.radius / speed.max(1e-300);
        limits.push(Limit {
            name: "laser_travel",
            dt_s: travel,
            applies: speed > 0.0 && scene.scan.max_power() > 0.0,
            formula: format!("{} R0 / v_max", s.time.laser_travel_fraction),
        });
        let flow = physics.has(PhysicsModel::Flow);
        let fresnel = s.laser.absorption == AbsorptionModel::Fresnel;
        limits.push(Limit {
            name: "capillary",
            dt_s: capillary_limit(m.density, m.gas.density, m.surface_tension, h),
            applies: flow && physics.has(PhysicsModel::SurfaceTension),
            formula: "sqrt(rho_avg h^3 / (2 pi sigma_l)) (Brackbill)".into(),
        });
        limits.push(Limit {
            name: "viscous",
            dt_s: viscous_limit(m.gas.density, m.gas.viscosity, h).min(viscous_limit(m.density, m.liquid_viscosity, h)),
            applies: flow,
            formula: "min(rho h^2 / (6 mu)) over gas and liquid metal".into(),
        });
        limits.push(Limit {
            name: "advection",
            dt_s: s.vof.max_courant * h / REFERENCE_FLOW_SPEED,
            applies: flow,
            formula: format!(
                "vof.max_courant ({}) h / |U| at |U| = {REFERENCE_FLOW_SPEED} m/s (checked against the real |U| each \
                 step)",
                s.vof.max_courant
            ),
        });
        let tightest =
            limits.iter().filter(|l| l.applies).min_by(|a, b| a.dt_s.total_cmp(&b.dt_s)).cloned().ok_or_else(|| {
                scene.invalid("physics.models", "(none)", "a model that sets a time step", "nothing limits dt")
            })?;
        let (dt, set_by) = match s.time.dt {
            TimeStep::Fixed(dt) => {
                // The tightest limit it breaks is the one named.
                if let Some(l) = limits
                    .iter()
                    .filter(|l| l.applies && l.name != "laser_travel" && dt > l.dt_s)
                    .min_by(|a, b| a.dt_s.total_cmp(&b.dt_s))
                {
                    return Err(scene.invalid(
                        "time.dt",
                        format!("{dt:e}"),
                        format!("(0, {:e}] s (the {} stability limit), or \"auto\"", l.dt_s, l.name),
                        format!("exceeds the {} limit {:e} s ({})", l.name, l.dt_s, l.formula),
                    ));
                }
                (dt, "fixed".to_string())
            }
            TimeStep::Keyword(_) => (s.time.safety * tightest.dt_s, tightest.name.to_string()),
        };
        let scan_end = scene.scan.end_time();
        let end = match s.time.end {
            EndTime::Fixed(e) => e,
            EndTime::Keyword(_) => scan_end + s.time.cool_down,
        };
        let steps = (end / dt).ceil().max(1.0) as u64;
        let dt = end / steps as f64;
        let cells = grid.cells();
        Ok(Plan {
            grid,
            cells,
            covered_size_m: grid.extent(),
            memory_bytes: cells
                * (CONDUCTION_BYTES_PER_CELL
                    + if flow { FLOW_BYTES_PER_CELL } else { 0 }
                    + if fresnel { FRESNEL_BYTES_PER_CELL } else { 0 }),
            limits,
            dt_s: dt,
            dt_set_by: set_by,
            end_time_s: end,
            scan_end_s: scan_end,
            steps,
            laser_travel_per_step_radii: speed * dt / s.laser.radius,
            cell_updates: cells as f64 * steps as f64,
            physics: physics.models.iter().map(|m| m.name()).collect(),
            absorption: if fresnel { "fresnel" } else { "constant" },
            vof_scheme: flow.then(|| s.vof.scheme.name()),
        })
    }
}
