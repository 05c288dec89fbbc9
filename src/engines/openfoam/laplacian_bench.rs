//! Timed runs of OpenFOAM's stock `laplacianFoam` solver on a uniform
//! Cartesian box, as the reference point for the native heat-diffusion
//! kernel's cell-updates/s.
//!
//! The case skeleton lives in `case-templates/laplacian-bench/` and is
//! embedded into the binary with `include_str!`, so the benchmark works from
//! any working directory. Each run:
//!
//! 1. writes a fresh case to `<work_dir>/laplacian-bench/`, substituting the
//!    `@NAME@` placeholders of the templates;
//! 2. runs `blockMesh` (timed separately as the mesh time);
//! 3. runs `laplacianFoam` for exactly `steps` implicit-Euler steps of `dt`
//!    and times it from process start to exit (start-up and mesh reading
//!    included; only the final time is written, in binary);
//! 4. checks that the final time directory exists, which proves all steps
//!    ran.
//!
//! Each utility runs through [`crate::engines::runner`] with the OpenFOAM
//! environment of [`super::env`]: its stdout and stderr go to
//! `log.<utility>` in the case directory; the log is kept when the utility
//! fails and the error names it.

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

use super::env::foam_command;
use crate::engines::runner::{self, EngineError, RunControl};

/// Name of the case directory created inside `work_dir`.
const CASE_DIR_NAME: &str = "laplacian-bench";

/// Utility that generates the box mesh.
const BLOCK_MESH: &str = "blockMesh";

/// The solver being benchmarked.
const LAPLACIAN_FOAM: &str = "laplacianFoam";

/// The Debian build uses 32-bit labels ("label=32" in its banner), so cell,
/// face and point counts must fit in an `i32`.
const MAX_LABEL: u128 = i32::MAX as u128;

macro_rules! template {
    ($rel:literal) => {
        ($rel, include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/case-templates/laplacian-bench/", $rel)))
    };
}

/// The case files, as (path relative to the case directory, template text).
const TEMPLATES: &[(&str, &str)] = &[
    template!("system/controlDict"),
    template!("system/fvSchemes"),
    template!("system/fvSolution"),
    template!("system/blockMeshDict"),
    template!("constant/transportProperties"),
    template!("0/T"),
];

/// Result of one timed laplacianFoam run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LaplacianBench {
    /// Number of mesh cells (`nx * ny * nz`).
    pub cells: usize,
    /// Number of time steps laplacianFoam performed.
    pub steps: usize,
    /// laplacianFoam wall time, process start to exit, in seconds.
    pub wall_time_s: f64,
    /// blockMesh wall time, process start to exit, in seconds.
    pub mesh_time_s: f64,
    /// `cells * steps / wall_time_s`.
    pub cell_updates_per_s: f64,
    /// The case directory that was run (logs and final time inside).
    pub case_dir: PathBuf,
}

/// Why a laplacianFoam benchmark run could not be completed.
#[derive(Debug, thiserror::Error)]
pub enum LaplacianBenchError {
    /// A required OpenFOAM utility is not on `PATH`.
    #[error(
        "OpenFOAM utility `{utility}` was not found on PATH \
         (install the Debian package `openfoam`, which puts it in /usr/bin)"
    )]
    NotInstalled {
        /// The missing utility.
        utility: &'static str,
    },

    /// The benchmark parameters cannot describe a valid case.
    #[error("invalid laplacianFoam benchmark parameters: {0}")]
    InvalidInput(String),

    /// Creating, writing or reading a file or directory failed.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The utility could not be started at all.
    #[error("could not start OpenFOAM utility `{utility}` (log: {}): {source}", log_path.display())]
    Spawn {
        /// The utility that failed to start.
        utility: &'static str,
        /// Its (possibly empty) log file.
        log_path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The utility ran but exited unsuccessfully.
    #[error("OpenFOAM utility `{utility}` failed ({status}); see its log {}", log_path.display())]
    Failed {
        /// The utility that failed.
        utility: &'static str,
        /// Its exit status.
        status: ExitStatus,
        /// Its log file (stdout and stderr), kept for inspection.
        log_path: PathBuf,
    },

    /// laplacianFoam exited successfully but did not write the final time,
    /// so not all requested steps ran.
    #[error(
        "`laplacianFoam` exited successfully but wrote no final time directory \
         for t = {end_time:e} s in {}; see its log {}",
        case_dir.display(),
        log_path.display()
    )]
    MissingFinalTime {
        /// The expected final time, `steps * dt`.
        end_time: f64,
        /// The case directory searched.
        case_dir: PathBuf,
        /// laplacianFoam's log file.
        log_path: PathBuf,
    },
}

/// true when laplacianFoam and blockMesh are on PATH
pub fn laplacian_foam_available() -> bool {
    find_on_path(LAPLACIAN_FOAM).is_some() && find_on_path(BLOCK_MESH).is_some()
}

/// Writes the case under `work_dir` (created), runs blockMesh (timed separately), then laplacianFoam for exactly `steps` time steps of `dt` seconds, and returns the laplacianFoam wall time (process start to exit).
///
/// The box has `nx * ny * nz` cubic cells of edge `cell_size` metres; the
/// x = 0 face is held at a fixed temperature and all other faces are
/// insulated. `diffusivity` is the thermal diffusivity in m^2/s. The case is
/// written to `<work_dir>/laplacian-bench/`, replacing any earlier case
/// there.
#[allow(clippy::too_many_arguments)] // signature fixed by the benchmark API
pub fn run_laplacian_foam_bench(
    work_dir: &Path,
    nx: usize,
    ny: usize,
    nz: usize,
    cell_size: f64,
    steps: usize,
    dt: f64,
    diffusivity: f64,
) -> Result<LaplacianBench, LaplacianBenchError> {
    let cells = validate(nx, ny, nz, cell_size, steps, dt, diffusivity)?;

    let block_mesh = find_on_path(BLOCK_MESH).ok_or(LaplacianBenchError::NotInstalled { utility: BLOCK_MESH })?;
    let laplacian_foam =
        find_on_path(LAPLACIAN_FOAM).ok_or(LaplacianBenchError::NotInstalled { utility: LAPLACIAN_FOAM })?;

    let case_dir = work_dir.join(CASE_DIR_NAME);
    // Start from an empty case so that a time directory left by an earlier
    // run can never pass for this run's final time.
    if case_dir.exists() {
        fs::remove_dir_all(&case_dir).map_err(|source| io_err(&case_dir, source))?;
    }
    fs::create_dir_all(&case_dir).map_err(|source| io_err(&case_dir, source))?;
    // OpenFOAM resolves relative `-case` paths itself, but logs and error
    // messages are clearer with an absolute path.
    let case_dir = fs::canonicalize(&case_dir).map_err(|source| io_err(&case_dir, source))?;

    let end_time = steps as f64 * dt;
    let params = CaseParams { nx, ny, nz, cell_size, steps, dt, end_time, diffusivity };
    write_case(&case_dir, &params)?;

    let mesh_time_s = run_utility(BLOCK_MESH, &block_mesh, &case_dir)?;
    let wall_time_s = run_utility(LAPLACIAN_FOAM, &laplacian_foam, &case_dir)?;

    if find_time_dir(&case_dir, end_time, dt)?.is_none() {
        return Err(LaplacianBenchError::MissingFinalTime {
            end_time,
            log_path: log_path(&case_dir, LAPLACIAN_FOAM),
            case_dir,
        });
    }

    Ok(LaplacianBench {
        cells,
        steps,
        wall_time_s,
        mesh_time_s,
        cell_updates_per_s: cells as f64 * steps as f64 / wall_time_s,
        case_dir,
    })
}

/// Values substituted into the case templates.
#[derive(Debug, Clone, Copy)]
struct CaseParams {
    nx: usize,
    ny: usize,
    nz: usize,
    cell_size: f64,
    steps: usize,
    dt: f64,
    end_time: f64,
    diffusivity: f64,
}

impl CaseParams {
    /// (placeholder, replacement) pairs for the templates.
    fn substitutions(&self) -> Vec<(&'static str, String)> {
        vec![
            ("@NX@", self.nx.to_string()),
            ("@NY@", self.ny.to_string()),
            ("@NZ@", self.nz.to_string()),
            ("@LX@", foam_real(self.nx as f64 * self.cell_size)),
            ("@LY@", foam_real(self.ny as f64 * self.cell_size)),
            ("@LZ@", foam_real(self.nz as f64 * self.cell_size)),
            ("@DT@", foam_real(self.dt)),
            ("@END_TIME@", foam_real(self.end_time)),
            // Writing every `steps` steps writes the final time only.
            ("@WRITE_INTERVAL@", self.steps.to_string()),
            ("@DIFFUSIVITY@", foam_real(self.diffusivity)),
        ]
    }
}

/// Checks the parameters and returns the cell count.
fn validate(
    nx: usize,
    ny: usize,
    nz: usize,
    cell_size: f64,
    steps: usize,
    dt: f64,
    diffusivity: f64,
) -> Result<usize, LaplacianBenchError> {
    let invalid = |msg: String| Err(LaplacianBenchError::InvalidInput(msg));
    if nx == 0 || ny == 0 || nz == 0 {
        return invalid(format!("mesh must have at least one cell per direction, got {nx}x{ny}x{nz}"));
    }
    if steps == 0 {
        return invalid("steps must be at least 1".into());
    }
    for (name, value) in [("cell_size", cell_size), ("dt", dt), ("diffusivity", diffusivity)] {
        if !(value.is_finite() && value > 0.0) {
            return invalid(format!("{name} must be positive and finite, got {value}"));
        }
    }
    let (x, y, z) = (nx as u128, ny as u128, nz as u128);
    let cells = x * y * z;
    let points = (x + 1) * (y + 1) * (z + 1);
    let faces = (x + 1) * y * z + x * (y + 1) * z + x * y * (z + 1);
    if cells.max(points).max(faces) > MAX_LABEL {
        return invalid(format!(
            "{nx}x{ny}x{nz} mesh has {faces} faces, more than the 32-bit labels of this OpenFOAM build allow"
        ));
    }
    Ok(cells as usize)
}

/// Formats a real number for an OpenFOAM dictionary: Rust's shortest
/// round-trip exponent form (`2e-6`, `1.0000000000000002e-6`), which
/// OpenFOAM's number parser reads back exactly.
fn foam_real(value: f64) -> String {
    format!("{value:e}")
}

/// Replaces all placeholders in `template`; errors if one is left over.
fn render(rel: &str, template: &str, subs: &[(&'static str, String)]) -> Result<String, LaplacianBenchError> {
    let mut text = template.to_owned();
    for (key, value) in subs {
        text = text.replace(key, value);
    }
    if let Some(left) = leftover_placeholder(&text) {
        return Err(LaplacianBenchError::InvalidInput(format!("case template {rel} has unknown placeholder {left}")));
    }
    Ok(text)
}

/// The first `@NAME@` (upper-case letters, digits, `_`) left in `text`.
fn leftover_placeholder(text: &str) -> Option<&str> {
    let bytes = text.as_bytes();
    let mut start = 0;
    while let Some(off) = text[start..].find('@') {
        let open = start + off;
        let name_len = bytes[open + 1..]
            .iter()
            .take_while(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || **b == b'_')
            .count();
        let close = open + 1 + name_len;
        if name_len > 0 && bytes.get(close) == Some(&b'@') {
            return Some(&text[open..=close]);
        }
        start = open + 1;
    }
    None
}

/// Writes all case files into `case_dir`.
fn write_case(case_dir: &Path, params: &CaseParams) -> Result<(), LaplacianBenchError> {
    let subs = params.substitutions();
    for (rel, template) in TEMPLATES {
        let text = render(rel, template, &subs)?;
        let path = case_dir.join(rel);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|source| io_err(parent, source))?;
        }
        fs::write(&path, text).map_err(|source| io_err(&path, source))?;
    }
    Ok(())
}

/// `log.<utility>` in the case directory.
fn log_path(case_dir: &Path, utility: &str) -> PathBuf {
    case_dir.join(format!("log.{utility}"))
}

/// Runs `utility -case <case_dir>` through the engine runner, stdout and
/// stderr to `log.<utility>`; returns its wall time in seconds (spawn to
/// exit).
fn run_utility(utility: &'static str, exe: &Path, case_dir: &Path) -> Result<f64, LaplacianBenchError> {
    let mut cmd = foam_command(utility, case_dir).stage(format!("laplacianFoam benchmark, {utility}"));
    cmd.program = exe.as_os_str().to_owned();
    match runner::run_blocking(&cmd, &RunControl::new()) {
        Ok(outcome) => Ok(outcome.wall_time.as_secs_f64()),
        Err(e) => Err(bench_error(utility, &cmd.log_path(), e)),
    }
}

/// The benchmark's error for an engine error of `utility`.
fn bench_error(utility: &'static str, log: &Path, e: EngineError) -> LaplacianBenchError {
    match e {
        EngineError::NotInstalled { .. } => LaplacianBenchError::NotInstalled { utility },
        EngineError::Failed { status, report } => {
            // The tail of the log goes to the tracing output; the error
            // keeps its fields and names the log.
            tracing::warn!("{}", EngineError::Failed { status, report: report.clone() });
            LaplacianBenchError::Failed { utility, status, log_path: report.log_path }
        }
        EngineError::Spawn { report, source } => {
            LaplacianBenchError::Spawn { utility, log_path: report.log_path, source }
        }
        EngineError::Io { path, source, .. } => LaplacianBenchError::Io { path, source },
        // No time limit and no cancellation are set, so only a runtime that
        // cannot start is left; keep its whole message.
        other => LaplacianBenchError::Io { path: log.to_path_buf(), source: std::io::Error::other(other.to_string()) },
    }
}

/// The time directory of `case_dir` whose numeric name is within half a
/// step of `time`, if it exists and holds the written `T` field.
///
/// Directory names are matched numerically rather than predicted, because
/// OpenFOAM names them with its own precision and format (`1e-06`).
fn find_time_dir(case_dir: &Path, time: f64, dt: f64) -> Result<Option<PathBuf>, LaplacianBenchError> {
    let entries = fs::read_dir(case_dir).map_err(|source| io_err(case_dir, source))?;
    for entry in entries {
        let entry = entry.map_err(|source| io_err(case_dir, source))?;
        let Some(name) = entry.file_name().to_str().map(str::to_owned) else {
            continue;
        };
        let Ok(t) = name.parse::<f64>() else {
            continue;
        };
        let path = entry.path();
        if (t - time).abs() <= 0.5 * dt && path.join("T").is_file() {
            return Ok(Some(path));
        }
    }
    Ok(None)
}

/// First executable file called `name` in the directories of `PATH`.
fn find_on_path(name: &str) -> Option<PathBuf> {
    runner::find_program(OsStr::new(name), None)
}

fn io_err(path: &Path, source: std::io::Error) -> LaplacianBenchError {
    LaplacianBenchError::Io { path: path.to_path_buf(), source }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CELL: f64 = 2e-6;
    const DT: f64 = 1e-8;
    const DIFFUSIVITY: f64 = 4.3e-6;

    #[test]
    fn tiny_case_runs_all_steps() {
        if !laplacian_foam_available() {
            println!("skipping: laplacianFoam not installed");
            return;
        }
        let work = tempfile::tempdir().expect("temp dir");
        let steps = 5;
        let bench = run_laplacian_foam_bench(work.path(), 8, 8, 8, CELL, steps, DT, DIFFUSIVITY)
            .unwrap_or_else(|e| panic!("laplacianFoam bench failed: {e}"));

        assert_eq!(bench.cells, 512);
        assert_eq!(bench.steps, steps);
        assert!(bench.wall_time_s > 0.0 && bench.mesh_time_s > 0.0);
        assert!(bench.cell_updates_per_s.is_finite() && bench.cell_updates_per_s > 0.0);
        assert!(bench.case_dir.starts_with(fs::canonicalize(work.path()).unwrap()));

        let final_dir = find_time_dir(&bench.case_dir, steps as f64 * DT, DT).unwrap().expect("final time directory");
        assert!(final_dir.join("T").is_file());
        // Only the final time is written: no intermediate time directories.
        let intermediate = find_time_dir(&bench.case_dir, (steps - 1) as f64 * DT, DT).unwrap();
        assert!(intermediate.is_none(), "unexpected time dir {intermediate:?}");
        assert!(log_path(&bench.case_dir, BLOCK_MESH).is_file());
        assert!(log_path(&bench.case_dir, LAPLACIAN_FOAM).is_file());
    }

    /// The reference measurement: 100^3 cells, 100 steps. Run with
    /// `cargo test --release --lib engines::openfoam -- --ignored --nocapture`;
    /// the case (with its logs) is kept in `$TMPDIR/slmsim-laplacian-bench-100`.
    #[test]
    #[ignore = "takes tens of seconds; run explicitly for the benchmark numbers"]
    fn bench_100_cubed() {
        if !laplacian_foam_available() {
            println!("skipping: laplacianFoam not installed");
            return;
        }
        let work = std::env::temp_dir().join("slmsim-laplacian-bench-100");
        let bench = run_laplacian_foam_bench(&work, 100, 100, 100, CELL, 100, DT, DIFFUSIVITY)
            .unwrap_or_else(|e| panic!("laplacianFoam bench failed: {e}"));
        println!("{}", serde_json::to_string_pretty(&bench).unwrap());
        assert_eq!(bench.cells, 1_000_000);
    }

    #[test]
    fn failed_utility_keeps_log_and_names_it() {
        if !laplacian_foam_available() {
            println!("skipping: laplacianFoam not installed");
            return;
        }
        // An empty case directory: blockMesh finds no blockMeshDict.
        let work = tempfile::tempdir().expect("temp dir");
        let exe = find_on_path(BLOCK_MESH).unwrap();
        let err = run_utility(BLOCK_MESH, &exe, work.path()).unwrap_err();
        let log = log_path(work.path(), BLOCK_MESH);
        match &err {
            LaplacianBenchError::Failed { utility, log_path, .. } => {
                assert_eq!(*utility, BLOCK_MESH);
                assert_eq!(log_path, &log);
            }
            other => panic!("expected Failed, got {other:?}"),
        }
        let msg = err.to_string();
        assert!(msg.contains("blockMesh") && msg.contains(&log.display().to_string()), "{msg}");
        assert!(fs::metadata(&log).unwrap().len() > 0, "log should hold blockMesh's output");
    }

    #[test]
    fn templates_render_without_leftover_placeholders() {
        let params = CaseParams {
            nx: 3,
            ny: 4,
            nz: 5,
            // Exactly representable products keep the expected text exact.
            cell_size: 0.5,
            steps: 7,
            dt: DT,
            end_time: 7.0 * DT,
            diffusivity: DIFFUSIVITY,
        };
        let subs = params.substitutions();
        for (rel, template) in TEMPLATES {
            let text = render(rel, template, &subs).unwrap();
            assert!(leftover_placeholder(&text).is_none(), "{rel}");
        }
        let mesh = render("blockMeshDict", TEMPLATES[3].1, &subs).unwrap();
        assert!(mesh.contains("(3 4 5)"), "{mesh}");
        assert!(mesh.contains("(1.5e0   2e0   2.5e0)"), "{mesh}");
        let control = render("controlDict", TEMPLATES[0].1, &subs).unwrap();
        assert!(control.contains("writeInterval   7;"), "{control}");
    }

    #[test]
    fn placeholder_scan_and_validation() {
        assert_eq!(leftover_placeholder("a @X_1@ b"), Some("@X_1@"));
        assert_eq!(leftover_placeholder("mail a@b.c @ @@"), None);
        assert!(render("f", "x @NOPE@", &[]).is_err());
        assert!(validate(0, 1, 1, CELL, 1, DT, DIFFUSIVITY).is_err());
        assert!(validate(1, 1, 1, CELL, 0, DT, DIFFUSIVITY).is_err());
        assert!(validate(1, 1, 1, -CELL, 1, DT, DIFFUSIVITY).is_err());
        assert!(validate(1, 1, 1, CELL, 1, f64::NAN, DIFFUSIVITY).is_err());
        assert!(validate(2000, 2000, 2000, CELL, 1, DT, DIFFUSIVITY).is_err());
        assert_eq!(validate(8, 8, 8, CELL, 5, DT, DIFFUSIVITY).unwrap(), 512);
    }
}
