//! `slmsim study extremes`: a built-in matrix of stress cases around small
//! base scenes (laser power 50 to 1000 W, speed 0.1 to 5 m/s, cells down to
//! 1 um, surface tension up to 3 N/m, solid/liquid viscosity ratio up to
//! 1e10, metal/gas density ratio to 1e4, time steps at and beyond each
//! stability limit). Each case ends in one of three verdicts, anything else
//! is a failure:
//!
//! - `ok`: it ran, and stayed sane: every temperature finite and below
//!   [`TEMPERATURE_CEILING_K`] (5e4 K, the solver's own sanity bound: several
//!   times the boiling point of any alloy; the `evaporation` term, which the
//!   cases leave off as the paper does, would cap T near titanium's boiling
//!   point of 3560 K, so a peak above
//!   [`BOILING_K`] is noted as outside the model's validity), the metal volume
//!   conserved within [`METAL_TOLERANCE`], the energy ledger closed within
//!   [`ENERGY_TOLERANCE`], no NaN in T or alpha;
//! - `refused`: validation or `check` (the plan's stability limits) refused
//!   the scene, naming the field and the limit;
//! - `stopped`: the run stopped itself naming the bound it broke (velocity,
//!   temperature or its NaN, sub-step count, metal volume with flow).
//!
//! `fail`: any other error, or a run that finished with NaN or beyond a
//! bound (a silent blow-up).

use super::scene_edit::{with_values, SetValue};
use crate::native::melt::TEMPERATURE_CEILING_K;
use crate::pipeline::artifacts::{read_fields, AlphaField, MeltSummary};
use crate::pipeline::melt::MeltError;
use crate::pipeline::plan::Plan;
use crate::pipeline::{self, PipelineError, RunOptions, Stage};
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Titanium's boiling point, K: a peak above it is outside the model
/// without the `evaporation` term (which the cases leave off, as the paper
/// does), though numerically sane.
pub const BOILING_K: f64 = 3560.0;

/// Largest relative change of the metal volume of an `ok` run (the native
/// flow conserves it to ~1e-12; the open top could let metal out).
pub const METAL_TOLERANCE: f64 = 1e-8;

/// Largest relative energy-balance error of an `ok` run (the ledger closes
/// to ~1e-12 in the conduction tests, ~1e-9 with flow).
pub const ENERGY_TOLERANCE: f64 = 1e-6;

/// Conduction base: 300 x 150 x 100 um, 5 um cells (36,000), 150 W, 1.25 m/s.
pub const CONDUCTION_BASE: &str = r#"
title = "extremes: conduction base"
[domain]
size = [300.0e-6, 150.0e-6, 100.0e-6]
substrate_thickness = 80.0e-6
[mesh]
cell_size = 5.0e-6
[time]
cool_down = 10.0e-6
[material]
preset = "ti64-literature"
[laser]
power = 150.0
radius = 30.0e-6
absorptivity = 0.5
[scan]
start = [75.0e-6, 75.0e-6]
track_length = 150.0e-6
speed = 1.25
[output]
history_interval = 5.0e-6
checkpoint_interval = 1.0
vtk = false
plots = false
"#;

/// A small box for the finest cells: 60 x 40 x 30 um, 2 um cells, 20 W, 10 um beam.
pub const FINE_BASE: &str = r#"
title = "extremes: fine-cell base"
[domain]
size = [60.0e-6, 40.0e-6, 30.0e-6]
substrate_thickness = 20.0e-6
[mesh]
cell_size = 2.0e-6
[time]
cool_down = 4.0e-6
[material]
preset = "ti64-literature"
[laser]
power = 20.0
radius = 10.0e-6
absorptivity = 0.5
[scan]
start = [20.0e-6, 20.0e-6]
track_length = 20.0e-6
speed = 1.25
[output]
history_interval = 2.0e-6
checkpoint_interval = 1.0
vtk = false
plots = false
"#;

/// Flow base: 192 x 128 x 96 um, 8 um cells (4,608), every momentum term on, 100 W.
pub const FLOW_BASE: &str = r#"
title = "extremes: flow base"
[domain]
size = [192.0e-6, 128.0e-6, 96.0e-6]
substrate_thickness = 64.0e-6
initial_temperature = 393.15
[mesh]
cell_size = 8.0e-6
[time]
dt = "auto"
cool_down = 10.0e-6
[material]
preset = "ti64-literature"
[laser]
power = 100.0
radius = 30.0e-6
absorptivity = 0.5
deposition = "first_hit"
[scan]
start = [64.0e-6, 64.0e-6]
track_length = 64.0e-6
speed = 1.25
[physics]
models = ["conduction", "latent_heat", "radiation", "convection", "flow", "surface_tension", "marangoni", "darcy", "buoyancy"]
[boundary]
bottom = { fixed_temperature = 393.15 }
[output]
history_interval = 4.0e-6
checkpoint_interval = 1.0
vtk = false
plots = false
"#;

/// Which base a case starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    Conduction,
    Fine,
    Flow,
}

impl Base {
    fn source(self) -> &'static str {
        match self {
            Base::Conduction => CONDUCTION_BASE,
            Base::Fine => FINE_BASE,
            Base::Flow => FLOW_BASE,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Base::Conduction => "conduction",
            Base::Fine => "fine",
            Base::Flow => "flow",
        }
    }
}

/// One stress case: values set on a base, and optionally a fixed time step
/// at `dt_factor` times the tightest stability limit of the case.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub base: Base,
    pub sets: Vec<(&'static str, SetValue)>,
    pub dt_factor: Option<f64>,
    /// In the reduced (CI) matrix.
    pub reduced: bool,
}

fn case(name: &str, base: Base, sets: Vec<(&'static str, SetValue)>, reduced: bool) -> Case {
    Case { name: name.to_string(), base, sets, dt_factor: None, reduced }
}

fn dt_case(name: &str, base: Base, factor: f64, sets: Vec<(&'static str, SetValue)>, reduced: bool) -> Case {
    Case { name: name.to_string(), base, sets, dt_factor: Some(factor), reduced }
}

/// The built-in matrix, the reduced (CI) cases flagged.
pub fn matrix() -> Vec<Case> {
    use Base::*;
    let f = SetValue::Float;
    // Viscosity ratio mu_s / mu_l of ti64-literature (mu_l = 4e-3 Pa s).
    let mu_l = crate::material::TI64_LITERATURE.liquid_viscosity;
    let rho = crate::material::TI64_LITERATURE.density;
    vec![
        case("conduction/base", Conduction, vec![], true),
        case("conduction/power-50W", Conduction, vec![("laser.power", f(50.0))], false),
        case("conduction/power-1000W", Conduction, vec![("laser.power", f(1000.0))], true),
        case(
            "conduction/speed-0.1m/s",
            Conduction,
            vec![("scan.speed", f(0.1)), ("scan.track_length", f(40.0e-6))],
            false,
        ),
        case("conduction/speed-5m/s", Conduction, vec![("scan.speed", f(5.0))], false),
        dt_case("conduction/dt-at-thermal-limit", Conduction, 1.0, vec![], true),
        dt_case("conduction/dt-1.5x-thermal-limit", Conduction, 1.5, vec![], true),
        case(
            "conduction/implicit-dt-50x-thermal",
            Conduction,
            vec![("time.scheme", SetValue::Str("implicit".into()))],
            false,
        ),
        case("conduction/cells-0.1um-too-many", Conduction, vec![("mesh.cell_size", f(0.1e-6))], true),
        case("fine/cells-2um", Fine, vec![], false),
        case("fine/cells-1um", Fine, vec![("mesh.cell_size", f(1.0e-6))], false),
        case("flow/base", Flow, vec![], true),
        case("flow/power-50W", Flow, vec![("laser.power", f(50.0))], false),
        case("flow/power-1000W", Flow, vec![("laser.power", f(1000.0))], true),
        case("flow/speed-0.1m/s", Flow, vec![("scan.speed", f(0.1)), ("scan.track_length", f(24.0e-6))], false),
        case("flow/speed-5m/s", Flow, vec![("scan.speed", f(5.0))], false),
        case("flow/cells-4um", Flow, vec![("mesh.cell_size", f(4.0e-6))], false),
        case("flow/surface-tension-3N/m", Flow, vec![("material.surface_tension", f(3.0))], false),
        case("flow/viscosity-ratio-1e10", Flow, vec![("material.solid_viscosity", f(1.0e10 * mu_l))], false),
        case("flow/viscosity-ratio-1e15", Flow, vec![("material.solid_viscosity", f(1.0e15 * mu_l))], true),
        case("flow/density-ratio-1e4", Flow, vec![("material.gas.density", f(rho / 1.0e4))], false),
        case("flow/density-ratio-1e5", Flow, vec![("material.gas.density", f(rho / 1.0e5))], false),
        dt_case("flow/dt-at-limit", Flow, 1.0, vec![], false),
        dt_case("flow/dt-1.5x-limit", Flow, 1.5, vec![], true),
        case("flow/implicit", Flow, vec![("time.scheme", SetValue::Str("implicit".into()))], true),
        case("flow/courant-2", Flow, vec![("vof.max_courant", f(2.0))], false),
    ]
}

/// A case's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Ok,
    Refused,
    Stopped,
    Fail,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct CaseRow {
    pub case: String,
    pub base: Base,
    pub verdict: Verdict,
    /// The refusal, the bound that stopped the run, the failure, or notes.
    pub reason: String,
    pub cells: Option<usize>,
    pub dt_s: Option<f64>,
    pub dt_set_by: Option<String>,
    pub steps: Option<u64>,
    pub peak_temperature_k: Option<f64>,
    pub max_speed_m_s: Option<f64>,
    /// Metal volume change not booked as spatter, relative.
    pub metal_volume_change_rel: Option<f64>,
    /// Metal booked as spatter (through the open top or removed as
    /// unresolved debris), relative.
    pub spatter_rel: Option<f64>,
    pub energy_balance_error: Option<f64>,
    pub melt_depth_m: Option<f64>,
    pub wall_time_s: f64,
}

/// The study's table and where the runs went.
#[derive(Debug, Clone, Serialize)]
pub struct ExtremesReport {
    pub out: PathBuf,
    pub temperature_ceiling_k: f64,
    pub boiling_k: f64,
    pub metal_tolerance: f64,
    pub energy_tolerance: f64,
    pub rows: Vec<CaseRow>,
    /// Cases ending in `fail`.
    pub failures: usize,
}

/// Why the study itself could not run (a case's problems go in its row).
#[derive(Debug, thiserror::Error)]
pub enum ExtremesError {
    #[error("{path}: {reason}")]
    Output { path: PathBuf, reason: String },
    #[error("no case matches {0:?}")]
    NoCase(String),
}

fn row(c: &Case, verdict: Verdict, reason: String) -> CaseRow {
    CaseRow {
        case: c.name.clone(),
        base: c.base,
        verdict,
        reason,
        cells: None,
        dt_s: None,
        dt_set_by: None,
        steps: None,
        peak_temperature_k: None,
        max_speed_m_s: None,
        metal_volume_change_rel: None,
        spatter_rel: None,
        energy_balance_error: None,
        melt_depth_m: None,
        wall_time_s: 0.0,
    }
}

/// The case's scene (base with its values; a `dt_factor` case gets a fixed
/// dt at that multiple of its tightest applicable limit, laser travel aside).
fn case_scene(c: &Case) -> Result<Scene, String> {
    let path = PathBuf::from(format!("builtin-{}.toml", c.base.name()));
    let base = Scene::from_str_at(c.base.source(), &path).map_err(|e| format!("base scene: {e}"))?;
    let mut sets = c.sets.clone();
    let mut scene = with_values(&base, &sets).map_err(|e| e.to_string())?;
    if let Some(factor) = c.dt_factor {
        let plan = Plan::new(&scene).map_err(|e| e.to_string())?;
        let limit = plan
            .limits
            .iter()
            .filter(|l| l.applies && l.name != "laser_travel")
            .map(|l| l.dt_s)
            .fold(f64::INFINITY, f64::min);
        sets.push(("time.dt", SetValue::Float(factor * limit)));
        scene = with_values(&base, &sets).map_err(|e| e.to_string())?;
    }
    if c.sets.iter().any(|(k, v)| *k == "time.scheme" && *v == SetValue::Str("implicit".into())) {
        // 50 times the explicit thermal limit (the implicit step is bounded
        // by the laser travel only).
        let plan = Plan::new(&base).map_err(|e| e.to_string())?;
        let thermal = plan.limits.iter().find(|l| l.name == "thermal").map_or(plan.dt_s, |l| l.dt_s);
        sets.push(("time.dt", SetValue::Float(50.0 * thermal)));
        scene = with_values(&base, &sets).map_err(|e| e.to_string())?;
    }
    Ok(scene)
}

fn metal_volume(alpha: &[f64]) -> f64 {
    alpha.iter().sum()
}

/// Run one case into `dir` and judge it.
pub fn run_case(c: &Case, dir: &Path, cancel: &AtomicBool) -> CaseRow {
    let t0 = std::time::Instant::now();
    let (scene, plan) = match prepare_case(c, dir) {
        Ok(v) => v,
        Err(reason) => return row(c, Verdict::Refused, reason),
    };
    let mut r = row(c, Verdict::Fail, String::new());
    r.cells = Some(plan.cells);
    r.dt_s = Some(plan.dt_s);
    r.dt_set_by = Some(plan.dt_set_by.clone());
    let result = run_to_melt(&scene, dir, cancel);
    r.wall_time_s = t0.elapsed().as_secs_f64();
    let report = match result {
        Ok(rep) => rep,
        Err(e) => {
            let msg = e.to_string();
            r.verdict = error_verdict(&e);
            r.reason = msg;
            return r;
        }
    };
    let Some(m) = report.melt.first() else {
        r.reason = "no melt stage ran".into();
        return r;
    };
    r.steps = Some(m.steps);
    r.dt_s = Some(m.dt_s);
    r.peak_temperature_k = Some(m.peak_temperature_k);
    r.energy_balance_error = Some(m.energy_balance_error);
    r.max_speed_m_s = m.flow.map(|f| f.max_speed_m_s);
    r.melt_depth_m = Some(m.max_melt.depth_m);
    judge(&mut r, m, dir, plan.cells);
    r
}

/// The case's scene and plan, or why validation, the plan or the
/// pipeline's support check refused it; an earlier study's run in `dir` is
/// removed.
fn prepare_case(c: &Case, dir: &Path) -> Result<(Scene, Plan), String> {
    let scene = case_scene(c)?;
    let plan = Plan::new(&scene).map_err(|e| e.to_string())?;
    if let Err(e) = pipeline::check_supported(&scene) {
        return Err(e.to_string());
    }
    if dir.join("manifest.json").is_file() {
        // A run of an earlier study in this directory: start it again.
        let _ = std::fs::remove_dir_all(dir);
    }
    Ok((scene, plan))
}

/// Runs `scene` into `dir` up to its first melt stage.
fn run_to_melt(scene: &Scene, dir: &Path, cancel: &AtomicBool) -> Result<pipeline::RunReport, PipelineError> {
    let mut progress = |_: u32, _: crate::pipeline::melt::StepProgress| {};
    pipeline::run_scene(
        scene,
        RunOptions {
            out: dir.to_path_buf(),
            resume: false,
            cancel,
            progress: &mut progress,
            deposit_bar: None,
            until: Some(Stage::Melt),
        },
    )
}

/// The verdict of a run that ended in `e`: `stopped` where it named the
/// bound it broke, `refused` for a refused time step or input, else `fail`.
fn error_verdict(e: &PipelineError) -> Verdict {
    match e {
        PipelineError::Melt { source: MeltError::Unbounded { .. }, .. } => Verdict::Stopped,
        PipelineError::Melt { source: MeltError::TimeStep { .. }, .. } => Verdict::Refused,
        e if e.is_bad_input() => Verdict::Refused,
        _ => Verdict::Fail,
    }
}

/// Judges a finished run by its end state in `dir` (`cells` cells): `ok`
/// with notes when it stayed sane, else `fail` naming every problem.
fn judge(r: &mut CaseRow, m: &MeltSummary, dir: &Path, cells: usize) {
    let state = dir.join("layer-01/melt/state.bin");
    let fields = match read_fields(&state) {
        Ok((_, f)) => f,
        Err(e) => {
            r.reason = format!("cannot read the end state: {e}");
            return;
        }
    };
    let get = |n: &str| fields.iter().find(|(k, _)| k == n).map(|(_, v)| v.as_slice()).unwrap_or(&[]);
    let (t, peak, alpha) = (get("temperature"), get("peak_temperature"), get("alpha"));
    let alpha0 = AlphaField::load(&dir.join("layer-01/alpha/alpha.bin")).map(|a| metal_volume(&a.alpha));
    let mut problems = end_state_problems(m, cells, t, peak, alpha);
    problems.extend(metal_problem(r, m, alpha0, alpha));
    if m.energy_balance_error.is_nan() || m.energy_balance_error.abs() > ENERGY_TOLERANCE {
        problems.push(format!(
            "energy balance error {:.3e} beyond the tolerance {ENERGY_TOLERANCE:e}",
            m.energy_balance_error
        ));
    }
    if problems.is_empty() {
        r.verdict = Verdict::Ok;
        r.reason = ok_notes(m);
    } else {
        r.verdict = Verdict::Fail;
        r.reason = problems.join("; ");
    }
}

/// What is wrong with the end fields: a length other than `cells`,
/// non-finite cells, a peak temperature beyond the ceiling.
fn end_state_problems(m: &MeltSummary, cells: usize, t: &[f64], peak: &[f64], alpha: &[f64]) -> Vec<String> {
    let mut problems = Vec::new();
    let nan = |v: &[f64]| v.iter().filter(|x| !x.is_finite()).count();
    if t.len() != cells || alpha.len() != cells {
        problems.push("end state does not match the grid".to_string());
    }
    for (name, v) in [("temperature", t), ("peak temperature", peak), ("alpha", alpha)] {
        let k = nan(v);
        if k > 0 {
            problems.push(format!("{k} cells of {name} not finite"));
        }
    }
    let peak_t = peak.iter().cloned().filter(|x| x.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    if !(m.peak_temperature_k.is_finite() && peak_t <= TEMPERATURE_CEILING_K) {
        problems.push(format!("peak T {:.0} K beyond the ceiling {TEMPERATURE_CEILING_K} K", m.peak_temperature_k));
    }
    problems
}

/// Books the metal volume change and the spatter of the run in `r` (from
/// the initial metal volume `alpha0` and the end `alpha`); the problem, if
/// the change beyond the booked spatter exceeds [`METAL_TOLERANCE`] or the
/// initial volume is missing.
fn metal_problem(
    r: &mut CaseRow,
    m: &MeltSummary,
    alpha0: Result<f64, impl std::fmt::Display>,
    alpha: &[f64],
) -> Option<String> {
    match alpha0 {
        Ok(a0) if a0 > 0.0 => {
            // Spatter through the open top, removed debris
            // (flow.metal_left_rel) and evaporated metal are booked; only an
            // unbooked change is a failure.
            let booked = m.flow.map_or(0.0, |f| f.metal_left_rel) + m.evaporated_metal_rel;
            let change = (metal_volume(alpha) - a0) / a0 + booked;
            r.metal_volume_change_rel = Some(change);
            r.spatter_rel = m.flow.map(|f| f.metal_left_rel);
            if change.is_nan() || change.abs() > METAL_TOLERANCE {
                return Some(format!(
                    "metal volume changed by {change:.3e} beyond the booked spatter and evaporation {booked:.3e} (tolerance \
                     {METAL_TOLERANCE:e})"
                ));
            }
            None
        }
        Ok(_) => Some("no metal at the start".into()),
        Err(e) => Some(format!("cannot read the initial alpha: {e}")),
    }
}

/// The notes of an `ok` run: a peak above the boiling point, no melting,
/// metal left as spatter.
fn ok_notes(m: &MeltSummary) -> String {
    let mut notes = Vec::new();
    if m.peak_temperature_k > BOILING_K {
        notes.push(format!(
            "peak T above the boiling point ({BOILING_K} K): outside the model without `evaporation`, numerically sane"
        ));
    }
    if m.max_melt.depth_m <= 0.0 {
        notes.push("no melting".into());
    }
    if let Some(f) = m.flow.filter(|f| f.metal_left_rel > 0.0) {
        notes.push(format!(
            "{:.2} % of the metal left as spatter (booked; {:.2} % through the open top, {:.2} % removed as \
             unresolved debris)",
            100.0 * f.metal_left_rel,
            100.0 * (f.metal_left_rel - f.debris_removed_rel),
            100.0 * f.debris_removed_rel
        ));
    }
    notes.join("; ")
}

/// Run the matrix (or its reduced part, or the cases whose name contains
/// `only`) into `out/<case name>`; `each` sees every row as it is done.
pub fn run_matrix(
    out: &Path,
    reduced: bool,
    only: Option<&str>,
    cancel: &AtomicBool,
    each: &mut dyn FnMut(&CaseRow),
) -> Result<ExtremesReport, ExtremesError> {
    let cases: Vec<Case> = matrix()
        .into_iter()
        .filter(|c| !reduced || c.reduced)
        .filter(|c| only.is_none_or(|o| c.name.contains(o)))
        .collect();
    if cases.is_empty() {
        return Err(ExtremesError::NoCase(only.unwrap_or_default().to_string()));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| ExtremesError::Output { path: out.to_path_buf(), reason: e.to_string() })?;
    let mut rows = Vec::new();
    for c in &cases {
        let dir = out.join(c.name.replace('/', "_"));
        tracing::info!(case = %c.name, "extremes case");
        let r = run_case(c, &dir, cancel);
        each(&r);
        rows.push(r);
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
    }
    let failures = rows.iter().filter(|r| r.verdict == Verdict::Fail).count();
    let report = ExtremesReport {
        out: out.to_path_buf(),
        temperature_ceiling_k: TEMPERATURE_CEILING_K,
        boiling_k: BOILING_K,
        metal_tolerance: METAL_TOLERANCE,
        energy_tolerance: ENERGY_TOLERANCE,
        rows,
        failures,
    };
    let json = out.join("extremes.json");
    let text = serde_json::to_string_pretty(&report)
        .map_err(|e| ExtremesError::Output { path: json.clone(), reason: e.to_string() })?;
    crate::pipeline::rundir::write_atomic(&json, text.as_bytes())
        .map_err(|e| ExtremesError::Output { path: json.clone(), reason: e.to_string() })?;
    Ok(report)
}
