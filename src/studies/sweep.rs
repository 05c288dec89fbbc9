//! Parameter sweeps: a base scene and lists of values for any of its keys
//! become one case scene and one run directory per case under one sweep
//! directory; the cases run as separate `slmsim run` processes (locally,
//! `--jobs` at a time, or as the tasks of a SLURM job array) and their
//! results are gathered into `sweep.csv`, `sweep.json` and `sweep.png`.
//! The file format and the directory layout are in the README
//! ("Parameter sweeps").
//!
//! A case is done when its report (`cases/case-NNN.report.json`, the
//! `run --json` output, renamed into place only after the run succeeded)
//! exists for the same case scene; everything else runs again with
//! `--resume`, so a sweep killed at any point continues case by case and a
//! case killed inside a stage continues from that stage's checkpoint.

use super::scene_edit::{with_values, SetValue};
use crate::pipeline::rundir::write_atomic;
use crate::report::plots::line_plot;
use crate::scene::{Scene, SceneError};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What can go wrong with a sweep, naming the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{file}: {field}: {message}")]
    Invalid { file: PathBuf, field: String, message: String },
    #[error("{file}: case {case} ({values}): {source}")]
    Case { file: PathBuf, case: String, values: String, source: Box<SceneError> },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
}

/// How the parameter lists combine into cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Combine {
    /// Every combination; the last parameter varies fastest.
    Product,
    /// The i-th values of every list together (the lists are equally long).
    Zip,
}

/// One value of a parameter list.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Value {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

impl Value {
    fn set_value(&self) -> SetValue {
        match self {
            Value::Int(i) => SetValue::Int(*i),
            Value::Float(x) => SetValue::Float(*x),
            Value::Str(s) => SetValue::Str(s.clone()),
            Value::Bool(b) => SetValue::Bool(*b),
        }
    }

    /// The value as a number (strings and booleans have none).
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(x) => Some(*x),
            _ => None,
        }
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{x:e}"),
            Value::Str(s) => write!(f, "{s}"),
            Value::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// `[slurm]`: the job array's resources.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlurmSpec {
    /// `--partition`, when given.
    pub partition: Option<String>,
    /// `--cpus-per-task` (default 2).
    pub cpus_per_task: u32,
    /// The time limit is this factor times the largest case estimate (default 2).
    pub time_factor: f64,
    /// The memory request is this factor times the largest case plan (default 1.5).
    pub memory_factor: f64,
    /// Further `#SBATCH` lines, verbatim (`--account=...`).
    pub extra: Vec<String>,
}

impl Default for SlurmSpec {
    fn default() -> SlurmSpec {
        SlurmSpec { partition: None, cpus_per_task: 2, time_factor: 2.0, memory_factor: 1.5, extra: Vec::new() }
    }
}

/// A sweep file, read and checked.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file.
    pub path: PathBuf,
    /// Its text (copied into the sweep directory).
    pub source: String,
    pub title: String,
    /// The base scene, loaded.
    pub base: Scene,
    pub combine: Combine,
    /// Dotted scene keys and their values, in file order.
    pub parameters: Vec<(String, Vec<Value>)>,
    /// The plot's x parameter and y metrics.
    pub plot_x: String,
    pub plot_y: Vec<String>,
    pub slurm: SlurmSpec,
}

/// One case: its name and the value of each parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    pub name: String,
    pub values: Vec<(String, Value)>,
    /// The case scene's text.
    #[serde(skip)]
    pub source: String,
}

impl Case {
    /// `key = value, ...` for messages.
    pub fn label(&self) -> String {
        self.values.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
    }
}

/// Metrics of a row, in `sweep.csv` order: (column, where in the run report).
pub const METRICS: [&str; 19] = [
    "peak_temperature_k",
    "melt_length_m",
    "melt_width_m",
    "melt_depth_m",
    "melted_track_width_m",
    "melted_track_depth_m",
    "energy_balance_error",
    "track_width_m",
    "track_height_m",
    "track_depth_m",
    "sa_m",
    "sq_m",
    "sz_m",
    "pores",
    "largest_pore_diameter_m",
    "unmelted_particles",
    "relative_density",
    "liquid_metal_m3",
    "wall_time_s",
];

/// The default y metrics of `sweep.png`.
const DEFAULT_PLOT_Y: [&str; 2] = ["melted_track_width_m", "melted_track_depth_m"];

fn invalid(file: &Path, field: &str, message: impl Into<String>) -> SweepError {
    SweepError::Invalid { file: file.to_path_buf(), field: field.to_string(), message: message.into() }
}

impl Sweep {
    /// Read and check `path`: the base scene loads, every list holds values
    /// of one kind, zipped lists are equally long, and every case scene
    /// passes the scene's own validation (the first refusal names the case).
    pub fn load(path: &Path) -> Result<Sweep, SweepError> {
        let source =
            std::fs::read_to_string(path).map_err(|source| SweepError::Io { path: path.to_path_buf(), source })?;
        let doc: toml_edit::DocumentMut = source
            .parse()
            .map_err(|e: toml_edit::TomlError| invalid(path, "(file)", e.to_string().trim_end().replace('\n', " ")))?;
        for (key, _) in doc.iter() {
            if !["title", "scene", "combine", "parameters", "plot", "slurm"].contains(&key) {
                return Err(invalid(
                    path,
                    key,
                    "unknown key (allowed: title, scene, combine, parameters, plot, slurm)",
                ));
            }
        }
        let scene_rel = doc
            .get("scene")
            .and_then(|v| v.as_str())
            .ok_or_else(|| invalid(path, "scene", "required: the base scene file, relative to the sweep file"))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base = Scene::load(&dir.join(scene_rel)).map_err(|e| invalid(path, "scene", e.to_string()))?;
        let combine = match doc.get("combine").map(|v| v.as_str()) {
            None | Some(Some("product")) => Combine::Product,
            Some(Some("zip")) => Combine::Zip,
            _ => return Err(invalid(path, "combine", "\"product\" (default) or \"zip\"")),
        };
        let parameters = read_parameters(path, doc.get("parameters"))?;
        let title = doc.get("title").and_then(|v| v.as_str()).unwrap_or(&base.spec.title).to_string();
        let (plot_x, plot_y) = read_plot(path, doc.get("plot"), &parameters)?;
        let slurm = read_slurm(path, doc.get("slurm"))?;
        let sweep = Sweep { path: path.to_path_buf(), source, title, base, combine, parameters, plot_x, plot_y, slurm };
        sweep.cases()?;
        Ok(sweep)
    }

    /// The cases, each with its scene validated.
    pub fn cases(&self) -> Result<Vec<Case>, SweepError> {
        let combos = combinations(&self.path, self.combine, &self.parameters)?;
        let width = combos.len().to_string().len().max(3);
        combos
            .into_iter()
            .enumerate()
            .map(|(i, values)| {
                let name = format!("case-{:0width$}", i + 1);
                let mut sets: Vec<(&str, SetValue)> = values.iter().map(|(k, v)| (k.as_str(), v.set_value())).collect();
                // A relative scan-path file resolves against the base scene's directory.
                let path_file =
                    self.absolute_path_file().filter(|_| !values.iter().any(|(k, _)| k == "scan.path_file"));
                if let Some(p) = &path_file {
                    sets.push(("scan.path_file", SetValue::Str(p.clone())));
                }
                let edited = with_values(&self.base, &sets);
                let case = Case { name, values: values.clone(), source: String::new() };
                let scene = edited.map_err(|source| SweepError::Case {
                    file: self.path.clone(),
                    case: case.name.clone(),
                    values: case.label(),
                    source: Box::new(source),
                })?;
                Ok(Case { source: scene.source, ..case })
            })
            .collect()
    }

    fn absolute_path_file(&self) -> Option<String> {
        let rel = self.base.spec.scan.path_file.as_ref()?;
        let p = Path::new(rel);
        if p.is_absolute() {
            return None;
        }
        let dir = self.base.path.parent().unwrap_or(Path::new("."));
        let abs = std::path::absolute(dir.join(p)).ok()?;
        Some(abs.to_string_lossy().into_owned())
    }
}

/// The `[parameters]` table: dotted keys (quoted, or nested tables) to
/// non-empty arrays of one kind of value.
fn read_parameters(file: &Path, item: Option<&toml_edit::Item>) -> Result<Vec<(String, Vec<Value>)>, SweepError> {
    let table = item
        .and_then(|i| i.as_table_like())
        .ok_or_else(|| invalid(file, "parameters", "required: a table of scene keys to lists of values"))?;
    let mut out = Vec::new();
    flatten(file, "", table, &mut out)?;
    if out.is_empty() {
        return Err(invalid(file, "parameters", "at least one scene key with a list of values"));
    }
    Ok(out)
}

fn flatten(
    file: &Path,
    prefix: &str,
    table: &dyn toml_edit::TableLike,
    out: &mut Vec<(String, Vec<Value>)>,
) -> Result<(), SweepError> {
    for (k, v) in table.iter() {
        let key = if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
        if let Some(t) = v.as_table_like() {
            flatten(file, &key, t, out)?;
            continue;
        }
        let field = format!("parameters.\"{key}\"");
        let arr = v.as_array().ok_or_else(|| invalid(file, &field, "a list of values, e.g. [150.0, 200.0]"))?;
        let values: Vec<Value> = arr
            .iter()
            .map(|x| match x {
                toml_edit::Value::Integer(i) => Ok(Value::Int(*i.value())),
                toml_edit::Value::Float(f) => Ok(Value::Float(*f.value())),
                toml_edit::Value::String(s) => Ok(Value::Str(s.value().clone())),
                toml_edit::Value::Boolean(b) => Ok(Value::Bool(*b.value())),
                _ => Err(invalid(file, &field, "numbers, strings or booleans")),
            })
            .collect::<Result<_, _>>()?;
        if values.is_empty() {
            return Err(invalid(file, &field, "at least one value"));
        }
        let kind = |v: &Value| match v {
            Value::Int(_) | Value::Float(_) => 0,
            Value::Str(_) => 1,
            Value::Bool(_) => 2,
        };
        if values.iter().any(|v| kind(v) != kind(&values[0])) {
            return Err(invalid(file, &field, "values of one kind (numbers, strings or booleans)"));
        }
        if values.iter().any(|v| matches!(v, Value::Str(s) if s.contains([',', '"', '\n']))) {
            return Err(invalid(
                file,
                &field,
                "strings without commas, quotes or line breaks (they go into sweep.csv)",
            ));
        }
        out.push((key, values));
    }
    Ok(())
}

fn combinations(
    file: &Path,
    combine: Combine,
    parameters: &[(String, Vec<Value>)],
) -> Result<Vec<Vec<(String, Value)>>, SweepError> {
    match combine {
        Combine::Zip => {
            let n = parameters[0].1.len();
            if let Some((k, v)) = parameters.iter().find(|(_, v)| v.len() != n) {
                return Err(invalid(
                    file,
                    &format!("parameters.\"{k}\""),
                    format!(
                        "{} values; with combine = \"zip\" every list has {n} (as \"{}\")",
                        v.len(),
                        parameters[0].0
                    ),
                ));
            }
            Ok((0..n).map(|i| parameters.iter().map(|(k, v)| (k.clone(), v[i].clone())).collect()).collect())
        }
        Combine::Product => {
            let mut out: Vec<Vec<(String, Value)>> = vec![Vec::new()];
            for (k, vals) in parameters {
                out = out
                    .into_iter()
                    .flat_map(|c| {
                        vals.iter().map(move |v| {
                            let mut c = c.clone();
                            c.push((k.clone(), v.clone()));
                            c
                        })
                    })
                    .collect();
            }
            if out.len() > 10_000 {
                return Err(invalid(file, "parameters", format!("{} cases; at most 10000", out.len())));
            }
            Ok(out)
        }
    }
}

fn read_plot(
    file: &Path,
    item: Option<&toml_edit::Item>,
    parameters: &[(String, Vec<Value>)],
) -> Result<(String, Vec<String>), SweepError> {
    let numeric = |k: &str| parameters.iter().any(|(p, v)| p == k && v[0].number().is_some());
    let first_numeric = parameters.iter().find(|(_, v)| v[0].number().is_some()).map(|(k, _)| k.clone());
    let table = item.and_then(|i| i.as_table_like());
    let x = match table.and_then(|t| t.get("x")) {
        Some(v) => {
            let x = v.as_str().ok_or_else(|| invalid(file, "plot.x", "a parameter name"))?;
            if !numeric(x) {
                return Err(invalid(file, "plot.x", format!("\"{x}\" is not a numeric parameter of this sweep")));
            }
            x.to_string()
        }
        None => first_numeric.unwrap_or_default(),
    };
    let y = match table.and_then(|t| t.get("y")) {
        Some(v) => {
            let arr = v.as_array().ok_or_else(|| invalid(file, "plot.y", "a list of metric names"))?;
            let names: Vec<String> = arr.iter().filter_map(|s| s.as_str().map(str::to_string)).collect();
            if names.is_empty() || names.len() != arr.len() {
                return Err(invalid(file, "plot.y", "a non-empty list of metric names"));
            }
            if let Some(bad) = names.iter().find(|n| !METRICS.contains(&n.as_str())) {
                return Err(invalid(
                    file,
                    "plot.y",
                    format!("\"{bad}\" is not a metric (allowed: {})", METRICS.join(", ")),
                ));
            }
            names
        }
        None => DEFAULT_PLOT_Y.iter().map(|s| s.to_string()).collect(),
    };
    Ok((x, y))
}

fn read_slurm(file: &Path, item: Option<&toml_edit::Item>) -> Result<SlurmSpec, SweepError> {
    let mut s = SlurmSpec::default();
    let Some(t) = item.and_then(|i| i.as_table_like()) else {
        return Ok(s);
    };
    for (k, v) in t.iter() {
        let field = format!("slurm.{k}");
        match k {
            "partition" => s.partition = Some(v.as_str().ok_or_else(|| invalid(file, &field, "a string"))?.to_string()),
            "cpus_per_task" => {
                let n = v.as_integer().filter(|n| (1..=1024).contains(n));
                s.cpus_per_task = n.ok_or_else(|| invalid(file, &field, "an integer in [1, 1024]"))? as u32;
            }
            "time_factor" | "memory_factor" => {
                let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
                let x = x
                    .filter(|x| (1.0..=100.0).contains(x))
                    .ok_or_else(|| invalid(file, &field, "a number in [1, 100]"))?;
                if k == "time_factor" {
                    s.time_factor = x;
                } else {
                    s.memory_factor = x;
                }
            }
            "extra" => {
                let arr = v.as_array().ok_or_else(|| invalid(file, &field, "a list of sbatch options"))?;
                s.extra = arr.iter().filter_map(|x| x.as_str().map(str::to_string)).collect();
                if s.extra.len() != arr.len() || s.extra.iter().any(|o| !o.starts_with("--") || o.contains('\n')) {
                    return Err(invalid(file, &field, "strings that start with -- (one sbatch option each)"));
                }
            }
            _ => {
                return Err(invalid(
                    file,
                    &field,
                    "unknown key (allowed: partition, cpus_per_task, time_factor, memory_factor, extra)",
                ))
            }
        }
    }
    Ok(s)
}

/// The files of one sweep directory.
#[derive(Debug, Clone)]
pub struct SweepDir {
    pub root: PathBuf,
}

impl SweepDir {
    pub fn case_scene(&self, case: &Case) -> PathBuf {
        self.root.join("cases").join(format!("{}.toml", case.name))
    }
    pub fn case_report(&self, case: &Case) -> PathBuf {
        self.root.join("cases").join(format!("{}.report.json", case.name))
    }
    /// Where a running case's report goes until the run succeeds (left
    /// behind by a case that was killed).
    pub fn case_partial_report(&self, case: &Case) -> PathBuf {
        self.root.join("cases").join(format!("{}.report.json.partial", case.name))
    }
    pub fn case_log(&self, case: &Case) -> PathBuf {
        self.root.join("cases").join(format!("{}.log", case.name))
    }
    pub fn case_run(&self, case: &Case) -> PathBuf {
        self.root.join(&case.name)
    }

    /// Write the sweep file's copy and every case scene. A case whose
    /// scene changed since the last time loses its report (its run
    /// directory stays; `--resume` redoes what the change touched).
    pub fn prepare(&self, sweep: &Sweep, cases: &[Case]) -> Result<(), SweepError> {
        fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
            move |source| SweepError::Io { path: path.to_path_buf(), source }
        }
        let dir = self.root.join("cases");
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let out = |path: &Path, bytes: &[u8]| {
            write_atomic(path, bytes)
                .map_err(|e| SweepError::Output { path: path.to_path_buf(), message: e.to_string() })
        };
        out(&self.root.join("sweep.toml"), sweep.source.as_bytes())?;
        for c in cases {
            let scene = self.case_scene(c);
            if std::fs::read_to_string(&scene).ok().as_deref() != Some(c.source.as_str()) {
                let report = self.case_report(c);
                if report.exists() {
                    std::fs::remove_file(&report).map_err(io(&report))?;
                }
                out(&scene, c.source.as_bytes())?;
            }
        }
        Ok(())
    }

    /// Whether the case has its report.
    pub fn is_done(&self, case: &Case) -> bool {
        self.case_report(case).is_file()
    }
}

/// One row of `sweep.csv` / `sweep.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub case: String,
    /// `done`, `interrupted` (killed while it ran), `failed` (its run
    /// ended in an error: a log but no report) or `pending`.
    pub status: String,
    pub values: Vec<(String, Value)>,
    /// [`METRICS`] in order (NaN where the run has none: null in JSON).
    pub metrics: Vec<(String, f64)>,
}

/// The metrics of a `run --json` report: the last melt stage and the last
/// layer's first track.
pub fn metrics_of(report: &serde_json::Value) -> Vec<(String, f64)> {
    let melt = report["melt"].as_array().and_then(|a| a.last()).cloned().unwrap_or_default();
    let layer = report["layers"].as_array().and_then(|a| a.last()).cloned().unwrap_or_default();
    let track = &layer["tracks"][0];
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let values = [
        num(&melt["peak_temperature_k"]),
        num(&melt["max_melt"]["length_m"]),
        num(&melt["max_melt"]["width_m"]),
        num(&melt["max_melt"]["depth_m"]),
        num(&melt["melted_track_width_m"]),
        num(&melt["melted_track_depth_m"]),
        num(&melt["energy_balance_error"]),
        num(&track["width_mean_m"]),
        num(&track["height_m"]),
        num(&track["depth_m"]),
        num(&layer["roughness"]["sa_m"]),
        num(&layer["roughness"]["sq_m"]),
        num(&layer["roughness"]["sz_m"]),
        num(&layer["pores"]),
        num(&layer["largest_pore_diameter_m"]),
        num(&layer["unmelted_particles"]),
        num(&layer["relative_density"]),
        num(&layer["liquid_metal_m3"]),
        num(&report["wall_time_s"]),
    ];
    METRICS.iter().zip(values).map(|(k, v)| (k.to_string(), v)).collect()
}

/// The rows of every case, from the reports present.
pub fn collect(dir: &SweepDir, cases: &[Case]) -> Result<Vec<Row>, SweepError> {
    cases
        .iter()
        .map(|c| {
            let report = dir.case_report(c);
            let (status, metrics) = if report.is_file() {
                let text = std::fs::read_to_string(&report)
                    .map_err(|source| SweepError::Io { path: report.clone(), source })?;
                let v: serde_json::Value = serde_json::from_str(&text)
                    .map_err(|e| SweepError::Output { path: report.clone(), message: e.to_string() })?;
                ("done", metrics_of(&v))
            } else {
                let status = if dir.case_partial_report(c).is_file() {
                    "interrupted"
                } else if dir.case_log(c).is_file() {
                    "failed"
                } else {
                    "pending"
                };
                (status, METRICS.iter().map(|k| (k.to_string(), f64::NAN)).collect())
            };
            Ok(Row { case: c.name.clone(), status: status.into(), values: c.values.clone(), metrics })
        })
        .collect()
}

/// `sweep.csv`: case, status, the parameters, the metrics.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::new();
    if let Some(r) = rows.first() {
        let mut head = vec!["case".to_string(), "status".to_string()];
        head.extend(r.values.iter().map(|(k, _)| k.clone()));
        head.extend(r.metrics.iter().map(|(k, _)| k.clone()));
        s.push_str(&head.join(","));
        s.push('\n');
    }
    for r in rows {
        let mut cells = vec![r.case.clone(), r.status.clone()];
        cells.extend(r.values.iter().map(|(_, v)| match v {
            Value::Float(x) => format!("{x:.9e}"),
            other => other.to_string(),
        }));
        cells.extend(r.metrics.iter().map(|(_, x)| format!("{x:.9e}")));
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// Write `sweep.csv`, `sweep.json` and (with a numeric x parameter and a
/// finished case) `sweep.png`; returns the files written.
pub fn write_outputs(dir: &SweepDir, sweep: &Sweep, rows: &[Row]) -> Result<Vec<PathBuf>, SweepError> {
    let out = |path: PathBuf, bytes: &[u8]| {
        write_atomic(&path, bytes).map_err(|e| SweepError::Output { path: path.clone(), message: e.to_string() })?;
        Ok::<_, SweepError>(path)
    };
    let mut files = vec![out(dir.root.join("sweep.csv"), csv(rows).as_bytes())?];
    let json = serde_json::json!({
        "title": sweep.title,
        "base_scene": sweep.base.path,
        "combine": sweep.combine,
        "rows": rows.iter().map(|r| {
            let mut o = serde_json::Map::new();
            o.insert("case".into(), r.case.clone().into());
            o.insert("status".into(), r.status.clone().into());
            for (k, v) in &r.values {
                o.insert(k.clone(), serde_json::to_value(v).unwrap_or_default());
            }
            for (k, v) in &r.metrics {
                o.insert(k.clone(), serde_json::Number::from_f64(*v).map_or(serde_json::Value::Null, Into::into));
            }
            serde_json::Value::Object(o)
        }).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&json).unwrap_or_default();
    files.push(out(dir.root.join("sweep.json"), text.as_bytes())?);
    if let Some(png) = plot(dir, sweep, rows)? {
        files.push(png);
    }
    Ok(files)
}

/// `sweep.png`: each y metric against the x parameter, one line per value
/// of the other parameters; `None` when no finished case has a number.
fn plot(dir: &SweepDir, sweep: &Sweep, rows: &[Row]) -> Result<Option<PathBuf>, SweepError> {
    let done: Vec<&Row> = rows.iter().filter(|r| r.status == "done").collect();
    if sweep.plot_x.is_empty() || done.is_empty() {
        return Ok(None);
    }
    let x_of = |r: &Row| r.values.iter().find(|(k, _)| *k == sweep.plot_x).and_then(|(_, v)| v.number());
    // The lines are told apart by the other parameters that vary.
    let varies = |k: &str| sweep.parameters.iter().any(|(p, v)| p == k && v.len() > 1);
    let others = |r: &Row| {
        r.values
            .iter()
            .filter(|(k, _)| *k != sweep.plot_x && varies(k))
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut xs: Vec<f64> = done.iter().filter_map(|r| x_of(r)).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut groups: Vec<String> = done.iter().map(|r| others(r)).collect();
    groups.sort();
    groups.dedup();
    let mut series: Vec<(String, Vec<f64>)> = Vec::new();
    for y in &sweep.plot_y {
        for g in &groups {
            let line: Vec<f64> = xs
                .iter()
                .map(|x| {
                    done.iter()
                        .find(|r| x_of(r) == Some(*x) && others(r) == *g)
                        .and_then(|r| r.metrics.iter().find(|(k, _)| k == y).map(|(_, v)| *v))
                        .unwrap_or(f64::NAN)
                })
                .collect();
            let name = if g.is_empty() { y.clone() } else { format!("{y} ({g})") };
            series.push((name, line));
        }
    }
    let refs: Vec<(&str, &[f64])> = series.iter().map(|(n, v)| (n.as_str(), v.as_slice())).collect();
    let path = dir.root.join("sweep.png");
    let y_label = if sweep.plot_y.iter().all(|y| y.ends_with("_m")) { "m" } else { "value" };
    line_plot(&path, &sweep.title, &xs, &sweep.plot_x, &refs, y_label)
        .map_err(|e| SweepError::Output { path: path.clone(), message: e.to_string() })?;
    Ok(Some(path))
}

/// The resources of the SLURM job array.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Resources {
    /// Memory per task, MiB (the plan's fields times the factor, plus the process).
    pub memory_mib: u64,
    /// Time limit per task, s.
    pub time_s: f64,
}

/// `sweep.sbatch`: one array task per case; each runs `slmsim run` on its
/// case scene with `--resume` and renames its report into place only when
/// the run succeeded. `exe` is the slmsim binary the tasks run.
pub fn sbatch_script(dir: &SweepDir, sweep: &Sweep, cases: &[Case], exe: &Path, r: Resources) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let root = abs(&dir.root);
    let minutes = (r.time_s / 60.0).ceil().max(1.0) as u64;
    let mut s = String::from("#!/bin/bash\n");
    let name: String = sweep.title.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '-').take(40).collect();
    s += &format!("#SBATCH --job-name=slmsim-{name}\n");
    s += &format!("#SBATCH --array=1-{}\n", cases.len());
    s += "#SBATCH --ntasks=1\n";
    s += &format!("#SBATCH --cpus-per-task={}\n", sweep.slurm.cpus_per_task);
    s += &format!("#SBATCH --mem={}M\n", r.memory_mib.max(64));
    s += &format!("#SBATCH --time={}:{:02}:00\n", minutes / 60, minutes % 60);
    s += &format!("#SBATCH --output={}/cases/slurm-%A_%a.out\n", root.display());
    if let Some(p) = &sweep.slurm.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    for e in &sweep.slurm.extra {
        s += &format!("#SBATCH {e}\n");
    }
    let width = cases.first().map_or(3, |c| c.name.len() - "case-".len());
    s += "set -u\n";
    s += &format!("case=$(printf 'case-%0{width}d' \"$SLURM_ARRAY_TASK_ID\")\n");
    s += &format!("dir='{}'\n", root.display());
    s += "export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n";
    s += "if [ -f \"$dir/cases/$case.report.json\" ]; then echo \"$case: done\"; exit 0; fi\n";
    s += &format!(
        "srun --ntasks=1 '{}' run --resume --json --out \"$dir/$case\" \"$dir/cases/$case.toml\" \\\n    \
         > \"$dir/cases/$case.report.json.partial\" 2> \"$dir/cases/$case.log\" \\\n  \
         && mv \"$dir/cases/$case.report.json.partial\" \"$dir/cases/$case.report.json\"\n",
        abs(exe).display()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn base(dir: &Path) -> PathBuf {
        let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/tiny.toml");
        write(dir, "base.toml", &std::fs::read_to_string(src).unwrap())
    }

    #[test]
    fn product_and_zip_make_the_cases_in_order_with_their_scenes_edited() {
        let tmp = tempfile::tempdir().unwrap();
        base(tmp.path());
        let f = write(
            tmp.path(),
            "s.toml",
            "scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0, 60.0]\nscan.speed = [0.5, 1.0, 1.5]\n",
        );
        let s = Sweep::load(&f).unwrap();
        let cases = s.cases().unwrap();
        assert_eq!(cases.len(), 6);
        assert_eq!(cases[1].label(), "laser.power = 4e1, scan.speed = 1e0");
        assert_eq!(cases[5].name, "case-006");
        let scene = Scene::from_str_at(&cases[4].source, &f).unwrap();
        assert_eq!((scene.spec.laser.power, scene.spec.scan.speed), (60.0, Some(1.0)));
        assert_eq!(s.plot_x, "laser.power");
        let z = write(
            tmp.path(),
            "z.toml",
            "scene = \"base.toml\"\ncombine = \"zip\"\n[parameters]\n\"laser.power\" = [40.0, 60.0]\n\"scan.speed\" = [0.5, 1.0]\n",
        );
        let cases = Sweep::load(&z).unwrap().cases().unwrap();
        assert_eq!(
            cases.iter().map(Case::label).collect::<Vec<_>>(),
            ["laser.power = 4e1, scan.speed = 5e-1", "laser.power = 6e1, scan.speed = 1e0"]
        );
    }

    #[test]
    fn a_relative_scan_path_file_still_resolves_from_the_case_scene() {
        // The case scenes live in the sweep directory, not beside the base.
        let tmp = tempfile::tempdir().unwrap();
        let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/scan-path-file.toml");
        let f = write(
            tmp.path(),
            "s.toml",
            &format!("scene = \"{}\"\n[parameters]\n\"laser.radius\" = [30.0e-6, 40.0e-6]\n", base.display()),
        );
        let s = Sweep::load(&f).unwrap();
        for c in s.cases().unwrap() {
            let elsewhere = tmp.path().join("cases").join(format!("{}.toml", c.name));
            let scene = Scene::from_str_at(&c.source, &elsewhere).unwrap();
            let p = scene.spec.scan.path_file.clone().expect("path file");
            assert!(Path::new(&p).is_absolute() && Path::new(&p).is_file(), "{p}");
        }
    }

    #[test]
    fn bad_sweeps_name_the_file_and_the_field() {
        let tmp = tempfile::tempdir().unwrap();
        base(tmp.path());
        for (text, field) in [
            ("[parameters]\n\"laser.power\" = [1.0]\n", "scene"),
            ("scene = \"base.toml\"\n", "parameters"),
            ("scene = \"base.toml\"\n[parameters]\n\"laser.power\" = 40.0\n", "parameters.\"laser.power\""),
            ("scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0, \"x\"]\n", "parameters.\"laser.power\""),
            (
                "scene = \"base.toml\"\ncombine = \"zip\"\n[parameters]\na.b = [1.0]\nc.d = [1.0, 2.0]\n",
                "parameters.\"c.d\"",
            ),
            ("scene = \"base.toml\"\ncombine = \"all\"\n[parameters]\n\"laser.power\" = [40.0]\n", "combine"),
            ("scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0]\n[plot]\ny = [\"speed\"]\n", "plot.y"),
            (
                "scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0]\n[slurm]\ncpus_per_task = 0\n",
                "slurm.cpus_per_task",
            ),
            ("scene = \"base.toml\"\nscenes = 1\n", "scenes"),
        ] {
            let f = write(tmp.path(), "bad.toml", text);
            let e = Sweep::load(&f).expect_err(text).to_string();
            assert!(e.contains("bad.toml") && e.contains(&format!(": {field}:")), "{text}: {e}");
        }
        // A value the scene refuses names the case and the scene's field.
        let f = write(tmp.path(), "bad.toml", "scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0, -1.0]\n");
        let e = Sweep::load(&f).expect_err("negative power").to_string();
        assert!(e.contains("case-002") && e.contains("laser.power = -1e0") && e.contains("laser.power"), "{e}");
    }

    #[test]
    fn the_job_array_script_runs_one_case_per_task_and_keeps_only_finished_reports() {
        let tmp = tempfile::tempdir().unwrap();
        base(tmp.path());
        let f = write(
            tmp.path(),
            "s.toml",
            "scene = \"base.toml\"\n[parameters]\n\"laser.power\" = [40.0, 50.0, 60.0]\n[slurm]\npartition = \"short\"\nextra = [\"--account=am\"]\n",
        );
        let s = Sweep::load(&f).unwrap();
        let cases = s.cases().unwrap();
        let dir = SweepDir { root: tmp.path().join("out") };
        let text =
            sbatch_script(&dir, &s, &cases, Path::new("/opt/slmsim"), Resources { memory_mib: 300, time_s: 3700.0 });
        for want in [
            "#SBATCH --array=1-3\n",
            "#SBATCH --mem=300M\n",
            "#SBATCH --time=1:02:00\n",
            "#SBATCH --partition=short\n",
            "#SBATCH --account=am\n",
            "printf 'case-%03d'",
            "'/opt/slmsim' run --resume --json",
            "&& mv \"$dir/cases/$case.report.json.partial\" \"$dir/cases/$case.report.json\"",
        ] {
            assert!(text.contains(want), "{want} not in\n{text}");
        }
    }
}
