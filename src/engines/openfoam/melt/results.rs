//! Reading an `icoReactingMultiphaseInterFoam` melt run back: `T`,
//! `alpha.liquid`, `alpha.solid`, `U` and the laser's absorbed power
//! density `Q` (W/m3) of every written time, and the melt-pool measures of
//! each computed by [`crate::geometry::pool`], the code that measures native
//! results (metal = `alpha.solid + alpha.liquid`, the pool = metal at
//! `T >= T_l`).

use super::{log_tail, MeltCase, OpenFoamMeltError, DIVERGED_TEMPERATURE_K};
use crate::formats::foam::{read_vol_field, FieldData};
use crate::geometry::pool::{pool_size, pool_under_beam, PoolSize};
use crate::mesh::vector::norm;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The fields of one written time, cell values in native order.
#[derive(Debug, Clone)]
pub struct FoamFrame {
    pub time_s: f64,
    pub temperature: Vec<f64>,
    pub alpha_liquid: Vec<f64>,
    pub alpha_solid: Vec<f64>,
    pub velocity: Vec<[f64; 3]>,
    /// Absorbed laser power density, W/m3 (zeros when not written).
    pub absorbed: Vec<f64>,
}

impl FoamFrame {
    /// `alpha.solid + alpha.liquid` per cell.
    pub fn metal(&self) -> Vec<f64> {
        self.alpha_solid.iter().zip(&self.alpha_liquid).map(|(s, l)| s + l).collect()
    }
}

/// What one written time measures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FrameMetrics {
    pub time_s: f64,
    pub peak_temperature_k: f64,
    /// Metal at `T >= T_l` (the native definition).
    pub melt: PoolSize,
    /// Metal at `T >= T_s`.
    pub mushy: PoolSize,
    /// `sum (alpha.solid + alpha.liquid) V`, m3.
    pub metal_volume_m3: f64,
    /// `sum alpha.liquid V`, m3.
    pub liquid_volume_m3: f64,
    /// `sum Q V`, W.
    pub absorbed_power_w: f64,
    pub max_speed_m_s: f64,
}

/// A finished run, read back.
#[derive(Debug, Clone)]
pub struct FoamMeltRun {
    pub case_dir: PathBuf,
    pub solver_log: PathBuf,
    /// Solver steps (the `Time =` lines).
    pub steps: u64,
    /// Solver wall time, s (spawn to exit; meshing not counted).
    pub wall_time_s: f64,
    /// Metrics of the initial state and of every written time, in order.
    pub frames: Vec<FrameMetrics>,
    /// The last written time.
    pub last: FoamFrame,
    /// `p_rgh` at the last written time, Pa.
    pub last_pressure_rgh: Vec<f64>,
    /// The first written time at or after the end of the scan path, and T
    /// there.
    pub scan_end: (f64, Vec<f64>),
    /// Largest T of every cell over the written times, K (a sampled
    /// maximum: only written times are seen).
    pub peak_temperature: Vec<f64>,
    /// Absorbed laser energy, J: the trapezoid rule over the written times
    /// of `sum Q V`.
    pub absorbed_energy_j: f64,
    /// (final - initial) / initial metal volume (the density is constant,
    /// so this is the metal mass change).
    pub metal_mass_change_rel: f64,
}

/// The time directories of `case_dir` holding `T`, sorted by time
/// (the `0` directory included).
pub fn time_dirs(case_dir: &Path) -> Result<Vec<(f64, PathBuf)>, OpenFoamMeltError> {
    let io = |source| OpenFoamMeltError::Io { path: case_dir.to_path_buf(), source };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(case_dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let Some(name) = entry.file_name().to_str().map(str::to_owned) else { continue };
        let Ok(t) = name.parse::<f64>() else { continue };
        if entry.path().join("T").is_file() {
            out.push((t, entry.path()));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

fn scalars(dir: &Path, name: &str, n: usize, required: bool) -> Result<Vec<f64>, OpenFoamMeltError> {
    let path = dir.join(name);
    if !required && !path.is_file() {
        return Ok(vec![0.0; n]);
    }
    let f =
        read_vol_field(&path).map_err(|e| OpenFoamMeltError::Field { path: path.clone(), reason: e.to_string() })?;
    let bad = |reason: String| OpenFoamMeltError::Field { path: path.clone(), reason };
    match f.internal {
        FieldData::UniformScalar(v) => Ok(vec![v; n]),
        FieldData::Scalars(v) if v.len() == n => Ok(v),
        FieldData::Scalars(v) => Err(bad(format!("{} values for {n} cells", v.len()))),
        _ => Err(bad("not a scalar field".into())),
    }
}

fn vectors(dir: &Path, name: &str, n: usize) -> Result<Vec<[f64; 3]>, OpenFoamMeltError> {
    let path = dir.join(name);
    let f =
        read_vol_field(&path).map_err(|e| OpenFoamMeltError::Field { path: path.clone(), reason: e.to_string() })?;
    let bad = |reason: String| OpenFoamMeltError::Field { path: path.clone(), reason };
    match f.internal {
        FieldData::UniformVector(v) => Ok(vec![v; n]),
        FieldData::Vectors(v) if v.len() == n => Ok(v),
        FieldData::Vectors(v) => Err(bad(format!("{} values for {n} cells", v.len()))),
        _ => Err(bad("not a vector field".into())),
    }
}

/// The fields written at `dir` (a time directory of a case on `n` cells).
pub fn read_frame(time_s: f64, dir: &Path, n: usize) -> Result<FoamFrame, OpenFoamMeltError> {
    Ok(FoamFrame {
        time_s,
        temperature: scalars(dir, "T", n, true)?,
        alpha_liquid: scalars(dir, "alpha.liquid", n, true)?,
        alpha_solid: scalars(dir, "alpha.solid", n, true)?,
        velocity: vectors(dir, "U", n)?,
        absorbed: scalars(dir, "Q", n, false)?,
    })
}

/// The measures of one frame of `case`.
pub fn measure(case: &MeltCase, frame: &FoamFrame) -> FrameMetrics {
    let g = &case.grid;
    let v = g.cell_volume();
    let m = &case.material;
    let metal = frame.metal();
    let direction = case.path.segments.iter().find(|s| s.duration > 0.0 && s.power > 0.0).map_or([1.0, 0.0], |s| {
        let d = [s.to[0] - s.from[0], s.to[1] - s.from[1]];
        let l = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-300);
        [d[0] / l, d[1] / l]
    });
    let surface = surface_height(case);
    // The same measure as the native side: the pool under the beam's spot.
    let beam = case.path.beam_at(frame.time_s).position;
    let r0 = case.beam_radius;
    let melt = pool_size(pool_under_beam(g, &frame.temperature, &metal, m.liquidus, beam, r0), direction, surface);
    let mushy = pool_size(pool_under_beam(g, &frame.temperature, &metal, m.solidus, beam, r0), direction, surface);
    FrameMetrics {
        time_s: frame.time_s,
        peak_temperature_k: frame.temperature.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        melt,
        mushy,
        metal_volume_m3: metal.iter().sum::<f64>() * v,
        liquid_volume_m3: frame.alpha_liquid.iter().sum::<f64>() * v,
        absorbed_power_w: frame.absorbed.iter().sum::<f64>() * v,
        max_speed_m_s: frame.velocity.iter().map(|&u| norm(u)).fold(0.0, f64::max),
    }
}

/// The initial metal surface height, m: the metal volume per unit plan area.
pub fn surface_height(case: &MeltCase) -> f64 {
    let g = &case.grid;
    let e = g.extent();
    case.metal.iter().sum::<f64>() * g.cell_volume() / (e[0] * e[1])
}

/// Read every written time of a finished run; a run whose fields are not
/// finite or exceed [`DIVERGED_TEMPERATURE_K`] is [`OpenFoamMeltError::Diverged`].
pub fn read_run(
    case: &MeltCase,
    case_dir: &Path,
    log: &Path,
    steps: u64,
    wall_time_s: f64,
) -> Result<FoamMeltRun, OpenFoamMeltError> {
    let n = case.grid.cells();
    let dirs = time_dirs(case_dir)?;
    let diverged =
        |reason: String| OpenFoamMeltError::Diverged { reason, log: log.to_path_buf(), tail: log_tail(log, 20) };
    let text = std::fs::read_to_string(log).unwrap_or_default();
    if let Some(line) = text.lines().find(|l| l.starts_with("min/max(T)") && l.to_ascii_lowercase().contains("nan")) {
        return Err(diverged(format!("the solver's log reports `{}`", line.trim())));
    }
    let reached = dirs.last().map_or(0.0, |d| d.0);
    if reached < case.end_time_s - 0.5 * case.dt_s {
        return Err(diverged(format!(
            "the solver exited at t = {reached:e} s, before the end time {:e} s",
            case.end_time_s
        )));
    }
    let mut frames = Vec::new();
    let mut peak = vec![case.initial_temperature; n];
    let mut last = None;
    let scan_end_t = case.path.end_time().min(case.end_time_s) - 0.5 * case.dt_s;
    let mut scan_end: Option<(f64, Vec<f64>)> = None;
    for (t, d) in &dirs {
        let frame = read_frame(*t, d, n)?;
        if scan_end.is_none() && *t >= scan_end_t {
            scan_end = Some((*t, frame.temperature.clone()));
        }
        if let Some(c) = frame.temperature.iter().position(|v| !v.is_finite() || *v > DIVERGED_TEMPERATURE_K) {
            return Err(diverged(format!("T = {} K in cell {c} at t = {t:e} s", frame.temperature[c])));
        }
        if let Some(c) = frame.metal().iter().position(|v| !v.is_finite()) {
            return Err(diverged(format!("non-finite metal fraction in cell {c} at t = {t:e} s")));
        }
        for (p, v) in peak.iter_mut().zip(&frame.temperature) {
            *p = p.max(*v);
        }
        frames.push(measure(case, &frame));
        last = Some(frame);
    }
    let last: FoamFrame = last.ok_or_else(|| diverged("no time was written".into()))?;
    let last_dir = dirs.last().map(|d| d.1.clone()).unwrap_or_default();
    let last_pressure_rgh = scalars(&last_dir, "p_rgh", n, false)?;
    let scan_end = scan_end.unwrap_or_else(|| (last.time_s, last.temperature.clone()));
    let absorbed_energy_j = frames
        .windows(2)
        .map(|w| 0.5 * (w[0].absorbed_power_w + w[1].absorbed_power_w) * (w[1].time_s - w[0].time_s))
        .sum();
    let v0 = frames.first().map_or(0.0, |f| f.metal_volume_m3);
    let v1 = frames.last().map_or(0.0, |f| f.metal_volume_m3);
    Ok(FoamMeltRun {
        case_dir: case_dir.to_path_buf(),
        solver_log: log.to_path_buf(),
        steps,
        wall_time_s,
        frames,
        last,
        last_pressure_rgh,
        scan_end,
        peak_temperature: peak,
        absorbed_energy_j,
        metal_mass_change_rel: if v0 > 0.0 { (v1 - v0) / v0 } else { 0.0 },
    })
}
