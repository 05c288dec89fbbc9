//! Range checks on a parsed scene. The first violation is returned with the
//! TOML path, the value and the allowed range.

use super::scan::{ScanPath, Tracks};
use super::schema::*;
use crate::material::Material;
use std::path::{Path, PathBuf};

/// One refused value.
#[derive(Debug)]
pub struct Violation {
    /// TOML path, e.g. `laser.power`.
    pub field: String,
    /// The value as found.
    pub value: String,
    /// The allowed range in words.
    pub allowed: String,
    /// What is wrong.
    pub message: String,
    /// Set when the scan-path file itself failed.
    pub scan_file_error: Option<(PathBuf, Box<dyn std::error::Error + Send + Sync>)>,
}

type Check = Result<(), Box<Violation>>;

fn bad(field: &str, value: impl std::fmt::Display, allowed: &str, message: &str) -> Box<Violation> {
    Box::new(Violation {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
        message: message.to_string(),
        scan_file_error: None,
    })
}

/// `lo < v <= hi`, finite.
fn open_closed(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Check {
    if v.is_finite() && v > lo && v <= hi {
        Ok(())
    } else {
        Err(bad(field, v, &format!("({lo:e}, {hi:e}] {unit}"), "out of range"))
    }
}

/// `lo <= v <= hi`, finite.
fn closed(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Check {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(bad(field, v, &format!("[{lo:e}, {hi:e}] {unit}"), "out of range"))
    }
}

/// `lo <= v <= hi` for a whole number (the allowed range named as
/// `lo to hi`).
fn whole<T: PartialOrd + std::fmt::Display>(field: &str, v: T, lo: T, hi: T, message: &str) -> Check {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(bad(field, v, &format!("{lo} to {hi}"), message))
    }
}

/// Largest box edge accepted, m.
const MAX_DOMAIN: f64 = 0.1;
/// Largest cell count accepted (about 100 GiB of fields).
pub const MAX_CELLS: f64 = 2.0e9;

/// Validate every section; returns the layer-1 scan path.
pub fn validate(s: &SceneFile, m: &Material, base: &Path) -> Result<ScanPath, Box<Violation>> {
    domain(&s.domain)?;
    mesh(&s.mesh, &s.domain)?;
    time(&s.time)?;
    material(m, &s.material, &s.domain)?;
    laser(&s.laser, &s.domain)?;
    if let Some(p) = &s.powder {
        powder(p, &s.domain)?;
    }
    deposit(&s.deposit)?;
    layers(s)?;
    physics(&s.physics)?;
    vof(&s.vof)?;
    flow(&s.flow)?;
    if s.physics.has(PhysicsModel::Flow) && s.time.scheme == TimeScheme::Implicit {
        return Err(bad(
            "time.scheme",
            "implicit",
            "\"explicit\" with \"flow\"",
            "the coupled thermal flow step is explicit",
        ));
    }
    boundary(&s.boundary)?;
    output(&s.output)?;
    let path = scan(&s.scan, &s.laser, &s.domain, base)?;
    rotated_layers(&path, s)?;
    Ok(path)
}

/// Every layer's scan path (rotated by `scan.rotation_per_layer_deg` per
/// layer about the box centre) must stay inside the box.
fn rotated_layers(path: &ScanPath, s: &SceneFile) -> Check {
    let d = &s.domain;
    let step = s.scan.rotation_per_layer_deg;
    if step == 0.0 {
        return Ok(());
    }
    let tol = 1e-9;
    for layer in 1..s.layers.count {
        let angle = (step * f64::from(layer)).to_radians();
        let rotated = path.rotated(angle, [0.5 * d.size[0], 0.5 * d.size[1]]);
        for seg in rotated.segments.iter().filter(|g| g.power > 0.0) {
            for p in [seg.from, seg.to] {
                if p[0] < -tol || p[1] < -tol || p[0] > d.size[0] + tol || p[1] > d.size[1] + tol {
                    return Err(bad(
                        "scan.rotation_per_layer_deg",
                        step,
                        &format!(
                            "an angle that keeps every layer's tracks inside [0, {:e}] x [0, {:e}] m",
                            d.size[0], d.size[1]
                        ),
                        &format!(
                            "layer {} (rotated {:.1} deg) puts the beam at ({:e}, {:e}) m, outside the box",
                            layer + 1,
                            step * f64::from(layer),
                            p[0],
                            p[1]
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

fn domain(d: &Domain) -> Check {
    for (i, v) in d.size.iter().enumerate() {
        open_closed(&format!("domain.size[{i}]"), *v, 0.0, MAX_DOMAIN, "m")?;
    }
    let z = d.size[2];
    if !(d.substrate_thickness.is_finite() && d.substrate_thickness >= 0.0 && d.substrate_thickness < z) {
        return Err(bad(
            "domain.substrate_thickness",
            d.substrate_thickness,
            &format!("[0, {z:e}) m (below the box height domain.size[2])"),
            "out of range",
        ));
    }
    open_closed("domain.initial_temperature", d.initial_temperature, 0.0, 5000.0, "K")
}

fn mesh(m: &Mesh, d: &Domain) -> Check {
    let smallest = d.size.iter().cloned().fold(f64::INFINITY, f64::min);
    open_closed("mesh.cell_size", m.cell_size, 1.0e-8, smallest / 2.0, "m (at least 2 cells along every edge)")?;
    let cells: f64 = d.size.iter().map(|l| (l / m.cell_size).round().max(1.0)).product();
    if cells > MAX_CELLS {
        return Err(bad(
            "mesh.cell_size",
            m.cell_size,
            &format!("a size giving at most {MAX_CELLS:e} cells"),
            &format!("gives {cells:e} cells"),
        ));
    }
    Ok(())
}

fn time(t: &Time) -> Check {
    if let TimeStep::Fixed(dt) = t.dt {
        open_closed("time.dt", dt, 0.0, 1.0e-3, "s, or \"auto\"")?;
    }
    open_closed("time.safety", t.safety, 0.0, 1.0, "")?;
    if let EndTime::Fixed(e) = t.end {
        open_closed("time.end", e, 0.0, 10.0, "s, or \"scan_end\"")?;
    }
    closed("time.cool_down", t.cool_down, 0.0, 10.0, "s")?;
    open_closed("time.laser_travel_fraction", t.laser_travel_fraction, 0.0, 10.0, "beam radii per step")
}

fn material(m: &Material, spec: &MaterialSpec, d: &Domain) -> Check {
    open_closed("material.density", m.density, 0.0, 1.0e5, "kg/m3")?;
    let [n, k] = m.refractive_index;
    if !(n.is_finite() && n > 0.0 && n <= 100.0 && k.is_finite() && (0.0..=100.0).contains(&k)) {
        return Err(bad(
            "material.refractive_index",
            format!("[{n}, {k}]"),
            "n in (0, 100], k in [0, 100]",
            "not a physical index",
        ));
    }
    open_closed("material.solidus", m.solidus, 0.0, 1.0e4, "K")?;
    if !(m.liquidus.is_finite() && m.liquidus > m.solidus && m.liquidus <= 1.0e4) {
        return Err(bad(
            "material.liquidus",
            m.liquidus,
            &format!("({:e}, 1e4] K (above material.solidus)", m.solidus),
            "out of range",
        ));
    }
    // C(T) and k(T) must stay positive over every temperature the run can reach.
    let (t_lo, t_hi) = (d.initial_temperature.min(m.ambient_temperature).min(300.0), 2.0 * m.liquidus);
    let which = if spec.specific_heat.is_some() { "material.specific_heat" } else { "material.preset" };
    for (name, field, coeffs) in [
        ("specific heat", which, m.specific_heat),
        (
            "conductivity",
            if spec.conductivity.is_some() { "material.conductivity" } else { "material.preset" },
            m.conductivity,
        ),
    ] {
        if !coeffs.iter().all(|c| c.is_finite()) {
            return Err(bad(field, format!("{coeffs:?}"), "finite coefficients", "not finite"));
        }
        for i in 0..=100 {
            let t = t_lo + (t_hi - t_lo) * i as f64 / 100.0;
            let v = coeffs[0] + t * (coeffs[1] + t * coeffs[2]);
            if v <= 0.0 {
                return Err(bad(
                    field,
                    format!("{coeffs:?}"),
                    &format!("coefficients with c0 + c1 T + c2 T^2 > 0 for T in [{t_lo}, {t_hi}] K"),
                    &format!("{name} is {v:e} at {t:.1} K"),
                ));
            }
        }
    }
    open_closed("material.liquid_viscosity", m.liquid_viscosity, 0.0, 1.0e3, "Pa s")?;
    closed(
        "material.solid_viscosity",
        m.solid_viscosity,
        m.liquid_viscosity,
        1.0e12,
        "Pa s (at least material.liquid_viscosity)",
    )?;
    closed("material.surface_tension", m.surface_tension, 0.0, 10.0, "N/m")?;
    closed("material.surface_tension_gradient", m.surface_tension_gradient, -1.0e-2, 1.0e-2, "N/(m K)")?;
    closed("material.latent_heat", m.latent_heat, 0.0, 1.0e7, "J/kg")?;
    closed("material.emissivity", m.emissivity, 0.0, 1.0, "")?;
    closed("material.convection_coefficient", m.convection_coefficient, 0.0, 1.0e6, "W/(m2 K)")?;
    open_closed("material.ambient_temperature", m.ambient_temperature, 0.0, 1.0e4, "K")?;
    closed("material.darcy_constant", m.darcy_constant, 0.0, 1.0e14, "kg/(m3 s)")?;
    open_closed(
        "material.boiling_temperature",
        m.boiling_temperature,
        m.liquidus,
        1.0e4,
        "K (above material.liquidus)",
    )?;
    open_closed("material.vaporization_heat", m.vaporization_heat, 0.0, 1.0e8, "J/kg")?;
    open_closed("material.molar_mass", m.molar_mass, 0.0, 1.0, "kg/mol")?;
    open_closed("material.ambient_pressure", m.ambient_pressure, 0.0, 1.0e8, "Pa")?;
    open_closed("material.gas.density", m.gas.density, 0.0, 1.0e3, "kg/m3")?;
    open_closed("material.gas.specific_heat", m.gas.specific_heat, 0.0, 1.0e5, "J/(kg K)")?;
    open_closed("material.gas.conductivity", m.gas.conductivity, 0.0, 1.0e3, "W/(m K)")?;
    open_closed("material.gas.viscosity", m.gas.viscosity, 0.0, 1.0, "Pa s")
}

fn laser(l: &LaserSpec, d: &Domain) -> Check {
    closed("laser.power", l.power, 0.0, 1.0e5, "W")?;
    open_closed("laser.radius", l.radius, 0.0, 1.0e-2, "m")?;
    match (l.absorptivity, l.absorption) {
        (Some(eta), _) => closed("laser.absorptivity", eta, 0.0, 1.0, "")?,
        (None, AbsorptionModel::Constant) => {
            return Err(bad(
                "laser.absorptivity",
                "missing",
                "0 to 1",
                "required with absorption = \"constant\" (the default); \"fresnel\" needs none",
            ))
        }
        (None, AbsorptionModel::Fresnel) => {}
    }
    open_closed("laser.wavelength", l.wavelength, 0.0, 1.0e-4, "m")?;
    if let Some(z) = l.focus_height {
        let h = d.size[2];
        closed("laser.focus_height", z, -10.0 * h, 10.0 * h, "m (within 10 box heights of the box)")?;
    }
    whole("laser.rays", l.rays, 100, 10_000_000, "out of range")?;
    whole("laser.max_bounces", l.max_bounces, 1, 1000, "out of range")
}

fn powder(p: &PowderSpec, d: &Domain) -> Check {
    let room = d.size[2] - d.substrate_thickness;
    open_closed("powder.layer_thickness", p.layer_thickness, 0.0, room, "m (the room above the substrate)")?;
    open_closed("powder.density", p.density, 0.0, 1.0e5, "kg/m3")?;
    open_closed("powder.fill_fraction", p.fill_fraction, 0.0, 0.74, "(particle volume over the layer box)")?;
    open_closed("powder.cloud_fraction", p.cloud_fraction, 0.0, 0.3, "(solid fraction of the initial cloud)")?;
    let s = &p.size_distribution;
    open_closed("powder.size_distribution.min_diameter", s.min_diameter, 0.0, 1.0e-3, "m")?;
    if !(s.max_diameter.is_finite() && s.max_diameter > s.min_diameter && s.max_diameter <= 1.0e-3) {
        return Err(bad(
            "powder.size_distribution.max_diameter",
            s.max_diameter,
            &format!("({:e}, 1e-3] m (above min_diameter)", s.min_diameter),
            "out of range",
        ));
    }
    let side = d.size[0].min(d.size[1]);
    if s.max_diameter >= side {
        return Err(bad(
            "powder.size_distribution.max_diameter",
            s.max_diameter,
            &format!("below the smaller box side {side:e} m (periodic images)"),
            "a particle wider than the periodic box",
        ));
    }
    let between = "m (between min_diameter and max_diameter)";
    if let Some(m) = s.median_diameter {
        closed("powder.size_distribution.median_diameter", m, s.min_diameter, s.max_diameter, between)?;
    }
    if let Some(m) = s.mean_diameter {
        closed("powder.size_distribution.mean_diameter", m, s.min_diameter, s.max_diameter, between)?;
    }
    if let Some(v) = s.sigma_ln {
        closed("powder.size_distribution.sigma_ln", v, 0.0, 2.0, "")?;
    }
    if let Some(v) = s.geometric_std {
        closed("powder.size_distribution.geometric_std", v, 1.0, 2.0f64.exp(), "")?;
    }
    if let Some(v) = s.std_diameter {
        closed("powder.size_distribution.std_diameter", v, 0.0, 1.0e-3, "m")?;
    }
    let params = s.params().map_err(|(field, message)| bad(field, "(missing or conflicting)", message, message))?;
    // The truncation window must keep a usable share of the distribution.
    let cdf = |x: f64| 0.5 * (1.0 + libm::erf((x.ln() - params.mu) / (params.sigma.max(1e-300) * 2f64.sqrt())));
    if params.sigma > 0.0 && cdf(s.max_diameter) - cdf(s.min_diameter) < 1e-3 {
        return Err(bad(
            "powder.size_distribution.min_diameter",
            s.min_diameter,
            "a [min, max] window holding at least 0.1 % of the distribution",
            "the clipped range keeps almost no particles",
        ));
    }
    Ok(())
}

fn deposit(p: &DepositSpec) -> Check {
    open_closed("deposit.young_modulus", p.young_modulus, 1.0e3, 1.0e13, "Pa")?;
    open_closed("deposit.poisson_ratio", p.poisson_ratio, -1.0, 0.5, "")?;
    open_closed("deposit.restitution", p.restitution, 0.0, 1.0, "")?;
    closed("deposit.friction", p.friction, 0.0, 10.0, "")?;
    closed("deposit.rolling_friction", p.rolling_friction, 0.0, 10.0, "")?;
    closed("deposit.rolling_damping", p.rolling_damping, 0.0, 1.0, "")?;
    closed("deposit.size_classes", p.size_classes as f64, 1.0, 64.0, "classes")?;
    if let TimeStep::Fixed(dt) = p.dt {
        open_closed("deposit.dt", dt, 0.0, 1.0e-3, "s")?;
    }
    open_closed("deposit.rayleigh_fraction", p.rayleigh_fraction, 0.0, 1.0, "")?;
    open_closed("deposit.settle_speed", p.settle_speed, 0.0, 10.0, "m/s")?;
    open_closed("deposit.max_time", p.max_time, 0.0, 100.0, "s")?;
    open_closed("deposit.check_interval", p.check_interval, 0.0, p.max_time, "s (up to max_time)")?;
    closed("deposit.drop_speed", p.drop_speed, 0.0, 100.0, "m/s")?;
    closed("deposit.processes", p.processes as f64, 1.0, 1024.0, "MPI processes")?;
    if let FloorSpec::Stl { stl, scale } = &p.floor {
        if stl.trim().is_empty() {
            return Err(bad("deposit.floor.stl", "\"\"", "a file name", "empty"));
        }
        open_closed("deposit.floor.scale", *scale, 0.0, 1.0e3, "(factor to m)")?;
    }
    if let Some(d) = &p.drag {
        for (i, v) in d.gas_velocity.iter().enumerate() {
            closed(&format!("deposit.drag.gas_velocity[{i}]"), *v, -100.0, 100.0, "m/s")?;
        }
    }
    if let Some(r) = &p.recoater {
        open_closed("deposit.recoater.speed", r.speed, 0.0, 10.0, "m/s")?;
        closed("deposit.recoater.dose", r.dose, 1.0, 20.0, "(dosed over the gap's powder)")?;
        open_closed("deposit.recoater.thickness", r.thickness, 0.0, MAX_DOMAIN, "m")?;
        open_closed("deposit.recoater.radius", r.radius, 0.0, MAX_DOMAIN, "m")?;
        closed("deposit.recoater.rotation", r.rotation, -1.0e5, 1.0e5, "rad/s")?;
    }
    Ok(())
}

/// Headroom the fixed frame keeps above the last recoat plane, in layer
/// thicknesses (room for the loose cloud to fall from and for powder peaks).
pub const FIXED_FRAME_HEADROOM_LAYERS: f64 = 0.5;

fn layers(s: &SceneFile) -> Check {
    let l = &s.layers;
    closed("layers.count", l.count as f64, 1.0, 1000.0, "layers")?;
    closed("layers.dwell_time", l.dwell_time, 0.0, 10.0, "s")?;
    closed("layers.dwell_steps", l.dwell_steps as f64, 1.0, 1.0e5, "steps")?;
    closed("layers.floor_tolerance_cells", l.floor_tolerance_cells, 0.0, 2.0, "cells")?;
    let Some(p) = &s.powder else {
        if l.count > 1 {
            return Err(bad(
                "layers.count",
                l.count,
                "1 without a [powder] section",
                "a layer loop deposits powder on each layer; add [powder]",
            ));
        }
        return Ok(());
    };
    let h = s.mesh.cell_size;
    let z = s.domain.size[2];
    match l.frame {
        // One layer needs no room for the ones after it.
        LayerFrame::Fixed if l.count == 1 => {}
        LayerFrame::Fixed => {
            let need =
                s.domain.substrate_thickness + (l.count as f64 + FIXED_FRAME_HEADROOM_LAYERS) * p.layer_thickness;
            if need > z * (1.0 + 1e-9) {
                return Err(bad(
                    "domain.size[2]",
                    z,
                    &format!(
                        "at least substrate_thickness + (layers.count + {FIXED_FRAME_HEADROOM_LAYERS}) x \
                         powder.layer_thickness = {need:e} m with layers.frame = \"fixed\""
                    ),
                    "the box cannot hold every layer; make it taller or use layers.frame = \"platform\"",
                ));
            }
        }
        LayerFrame::Platform => {
            let cells = p.layer_thickness / h;
            if (cells - cells.round()).abs() > 1e-6 * cells.max(1.0) || cells.round() < 1.0 {
                return Err(bad(
                    "powder.layer_thickness",
                    p.layer_thickness,
                    &format!("a whole number of cells (mesh.cell_size = {h:e} m) with layers.frame = \"platform\""),
                    &format!("is {cells:.4} cells; the fields shift by whole cells"),
                ));
            }
            let need = s.domain.substrate_thickness + (1.0 + FIXED_FRAME_HEADROOM_LAYERS) * p.layer_thickness;
            if need > z * (1.0 + 1e-9) || s.domain.substrate_thickness < p.layer_thickness {
                return Err(bad(
                    "domain.substrate_thickness",
                    s.domain.substrate_thickness,
                    &format!(
                        "at least powder.layer_thickness ({:e} m), with substrate + 1.5 layers below the box top ({z:e} m)",
                        p.layer_thickness
                    ),
                    "the platform frame shifts one layer of solid out at the bottom per layer",
                ));
            }
        }
    }
    Ok(())
}

fn physics(p: &Physics) -> Check {
    let names: Vec<&str> = p.models.iter().map(|m| m.name()).collect();
    for (i, m) in p.models.iter().enumerate() {
        if p.models[..i].contains(m) {
            return Err(bad(&format!("physics.models[{i}]"), m.name(), "each model named once", "named twice"));
        }
    }
    if p.models.is_empty() {
        return Err(bad("physics.models", "[]", "at least \"conduction\"", "no model named"));
    }
    let thermal =
        [PhysicsModel::LatentHeat, PhysicsModel::Radiation, PhysicsModel::Convection, PhysicsModel::Evaporation];
    if !p.has(PhysicsModel::Conduction) && p.models.iter().any(|m| thermal.contains(m)) {
        return Err(bad(
            "physics.models",
            format!("{names:?}"),
            "\"conduction\" whenever a thermal term is named",
            "thermal terms need the energy equation",
        ));
    }
    if p.has(PhysicsModel::Consolidation) && p.has(PhysicsModel::Flow) {
        return Err(bad(
            "physics.models",
            format!("{names:?}"),
            "\"consolidation\" or \"flow\", not both",
            "the flow solve moves the molten metal itself",
        ));
    }
    if p.has(PhysicsModel::Consolidation) && !p.has(PhysicsModel::Conduction) {
        return Err(bad(
            "physics.models",
            format!("{names:?}"),
            "\"conduction\" with \"consolidation\"",
            "consolidation acts on the molten region the energy equation finds",
        ));
    }
    let needs_flow = [
        PhysicsModel::SurfaceTension,
        PhysicsModel::Marangoni,
        PhysicsModel::Darcy,
        PhysicsModel::Buoyancy,
        PhysicsModel::Recoil,
    ];
    if !p.has(PhysicsModel::Flow) {
        if let Some((i, m)) = p.models.iter().enumerate().find(|(_, m)| needs_flow.contains(m)) {
            return Err(bad(
                &format!("physics.models[{i}]"),
                m.name(),
                "\"flow\" named as well",
                "a momentum term needs the flow solve",
            ));
        }
    }
    Ok(())
}

fn vof(v: &Vof) -> Check {
    open_closed("vof.max_courant", v.max_courant, 0.0, 1.0, "")?;
    open_closed("vof.surface_tolerance", v.surface_tolerance, 0.0, 1.0e-3, "")
}

fn flow(f: &FlowSpec) -> Check {
    whole(
        "flow.active_margin_cells",
        f.active_margin_cells,
        2,
        64,
        "the height-function stencil needs 2 cells; more than 64 is the whole domain",
    )?;
    whole(
        "flow.stage_limits",
        f.stage_limits,
        1,
        64,
        "a stage step spans a whole number of explicit limits; past 64 the region and the bounds are checked too seldom",
    )?;
    closed("flow.debris_cells", f.debris_cells, 0.0, 64.0, "cell volumes")?;
    // Above the sound speed of any gas here the incompressible model has
    // no meaning; 1e4 m/s leaves room for a bound set wide on purpose.
    open_closed("flow.max_speed", f.max_speed, 0.0, 1.0e4, "m/s")?;
    // Below 1e-14 the residual is at the round-off of the sums; above 1e-3
    // the corrected velocity keeps a tenth of a percent of the predictor's
    // divergence, which the interface step turns into metal out of bounds.
    closed("flow.pressure_tolerance", f.pressure_tolerance, 1.0e-14, 1.0e-3, "")
}

fn boundary(b: &BoundarySpec) -> Check {
    for (name, spec) in [("boundary.bottom", b.bottom), ("boundary.top", b.top), ("boundary.sides", b.sides)] {
        if let ThermalBoundarySpec::Fixed { fixed_temperature } = spec {
            open_closed(&format!("{name}.fixed_temperature"), fixed_temperature, 0.0, 1.0e4, "K")?;
        }
    }
    Ok(())
}

fn output(o: &Output) -> Check {
    open_closed("output.history_interval", o.history_interval, 0.0, 10.0, "s")?;
    open_closed("output.checkpoint_interval", o.checkpoint_interval, 0.0, 1.0e3, "s")?;
    if o.vtk_interval != 0.0 {
        open_closed("output.vtk_interval", o.vtk_interval, 0.0, 1.0e3, "s (or 0 for no time series)")?;
    }
    Ok(())
}

fn scan(s: &ScanSpec, l: &LaserSpec, d: &Domain, base: &Path) -> Result<ScanPath, Box<Violation>> {
    let path = if let Some(file) = &s.path_file {
        for (field, set) in [
            ("scan.start", s.start.is_some()),
            ("scan.track_length", s.track_length.is_some()),
            ("scan.speed", s.speed.is_some()),
        ] {
            if set {
                return Err(bad(
                    field,
                    "(set)",
                    "left out when scan.path_file is given",
                    "conflicts with scan.path_file",
                ));
            }
        }
        let full = base.join(file);
        let text = std::fs::read_to_string(&full).map_err(|e| {
            Box::new(Violation {
                scan_file_error: Some((full.clone(), Box::new(e))),
                ..*bad("scan.path_file", file, "a readable file", "cannot read")
            })
        })?;
        let segments = crate::formats::scanpath::parse_scan_path(&text).map_err(|e| {
            Box::new(Violation {
                scan_file_error: Some((full.clone(), Box::new(e))),
                ..*bad("scan.path_file", file, "a valid scan path", "cannot parse")
            })
        })?;
        ScanPath { segments }
    } else {
        let start =
            s.start.ok_or_else(|| bad("scan.start", "(missing)", "[x, y] in m", "required without scan.path_file"))?;
        let length = s
            .track_length
            .ok_or_else(|| bad("scan.track_length", "(missing)", "> 0 m", "required without scan.path_file"))?;
        let speed =
            s.speed.ok_or_else(|| bad("scan.speed", "(missing)", "(0, 100] m/s", "required without scan.path_file"))?;
        closed("scan.start[0]", start[0], 0.0, d.size[0], "m (inside the box)")?;
        closed("scan.start[1]", start[1], 0.0, d.size[1], "m (inside the box)")?;
        open_closed("scan.track_length", length, 0.0, MAX_DOMAIN, "m")?;
        open_closed("scan.speed", speed, 0.0, 100.0, "m/s")?;
        closed("scan.tracks", s.tracks as f64, 1.0, 10000.0, "tracks")?;
        closed("scan.direction_deg", s.direction_deg, -360.0, 360.0, "degrees")?;
        if s.tracks > 1 {
            open_closed("scan.hatch_spacing", s.hatch_spacing, 0.0, MAX_DOMAIN, "m (more than one track)")?;
        } else {
            closed("scan.hatch_spacing", s.hatch_spacing, 0.0, MAX_DOMAIN, "m")?;
        }
        ScanPath::from_tracks(&Tracks {
            start,
            direction: s.direction_deg.to_radians(),
            length,
            hatch: s.hatch_spacing,
            count: s.tracks,
            serpentine: s.pattern == ScanPattern::Serpentine,
            speed,
            power: l.power,
        })
    };
    closed("scan.rotation_per_layer_deg", s.rotation_per_layer_deg, -360.0, 360.0, "degrees")?;
    // Every lit point must lie inside the box (a small tolerance for rounding).
    let tol = 1e-9;
    for (i, seg) in path.segments.iter().enumerate() {
        if seg.power <= 0.0 {
            continue;
        }
        for p in [seg.from, seg.to] {
            if p[0] < -tol || p[1] < -tol || p[0] > d.size[0] + tol || p[1] > d.size[1] + tol {
                let field = if s.path_file.is_some() { "scan.path_file" } else { "scan.tracks" };
                return Err(bad(
                    field,
                    format!("segment {} at ({:e}, {:e}) m", i + 1, p[0], p[1]),
                    &format!("points inside [0, {:e}] x [0, {:e}] m", d.size[0], d.size[1]),
                    "the beam leaves the domain",
                ));
            }
        }
    }
    Ok(path)
}
