//! The melt stage on stock OpenFOAM v1912: `icoReactingMultiphaseInterFoam`
//! with phases gas / liquid / solid and the `laserDTRM` laser (the closest
//! stock match to the native melt model; docs/engines.md#melt-reference).
//!
//! [`case::MeltCase`] writes the case on the native grid's cells;
//! [`run_case`] meshes it and runs the solver through the engine runner
//! (progress from the `Time =` lines, the log kept, the log's last lines in
//! every error); [`results`] reads `T`, the phase fractions, `U` and the
//! absorbed laser power `Q` back from every written time and measures the
//! melt pool with the same code as the native results
//! ([`crate::geometry::pool`]).
//!
//! A run that diverges (the solver stops with a floating point exception,
//! or writes NaN, or a temperature no physical run reaches) is an error
//! quoting the solver's last lines, never a result.

pub mod case;
pub mod results;

use crate::engines::openfoam::env::{foam_command, openfoam_installed};
use crate::engines::runner::{self, EngineError, OutputStream, RunControl};
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

pub use case::MeltCase;
pub use results::{FoamFrame, FoamMeltRun, FrameMetrics};

/// A temperature above which a run is called diverged, K: several times
/// any boiling point; the stock solver has no evaporation cooling, so peak
/// temperatures of 5000-10000 K are seen in honest runs (docs/engines.md#melt-reference-limitations),
/// but not 1e5 K.
pub const DIVERGED_TEMPERATURE_K: f64 = 1.0e5;

/// Why the OpenFOAM melt stage failed.
#[derive(Debug, thiserror::Error)]
pub enum OpenFoamMeltError {
    /// The case cannot be written as asked (2-D grid, bad numbers).
    #[error("OpenFOAM melt case: {0}")]
    InvalidInput(String),
    /// OpenFOAM is not installed here.
    #[error("OpenFOAM melt: OpenFOAM v1912 is not installed (apt-get install openfoam)")]
    NotInstalled,
    /// A utility or the solver failed; the engine error carries the command,
    /// the log path and the log's last lines.
    #[error("{source}")]
    Engine {
        utility: &'static str,
        #[source]
        source: EngineError,
    },
    /// The solver ran to its end but its fields are not a result.
    #[error(
        "OpenFOAM melt: icoReactingMultiphaseInterFoam diverged: {reason}\n  log: {}\n  last lines of the log:\n{}",
        log.display(),
        tail.iter().map(|l| format!("    | {l}")).collect::<Vec<_>>().join("\n")
    )]
    Diverged { reason: String, log: PathBuf, tail: Vec<String> },
    /// A written field could not be read.
    #[error("OpenFOAM melt: reading {}: {reason}", path.display())]
    Field { path: PathBuf, reason: String },
    #[error("OpenFOAM melt: {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl OpenFoamMeltError {
    /// Whether the solver diverged (stopped on a signal such as OpenFOAM's
    /// floating point trap, or wrote non-physical fields). A dictionary error
    /// (an exit code) is not a divergence.
    pub fn is_divergence(&self) -> bool {
        matches!(self, OpenFoamMeltError::Diverged { .. })
    }
}

/// How to run the case.
#[derive(Default)]
pub struct RunSettings<'a> {
    /// Stops the solver cleanly when set.
    pub cancel: Option<&'a AtomicBool>,
    /// Moved from the solver's `Time =` lines.
    pub progress: Option<ProgressBar>,
    /// Wall-clock limit of the solver.
    pub timeout: Option<Duration>,
}

/// Write `case` into `dir`, mesh it, run the solver and read every written
/// time back.
pub fn run_case(case: &MeltCase, dir: &Path, settings: &RunSettings) -> Result<FoamMeltRun, OpenFoamMeltError> {
    if !openfoam_installed() {
        return Err(OpenFoamMeltError::NotInstalled);
    }
    case.write(dir)?;
    let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    let mut ctl = RunControl::new();
    if let Some(c) = settings.cancel {
        ctl = ctl.cancel_flag(c);
    }
    let mesh = foam_command("blockMesh", &dir).stage("OpenFOAM melt, blockMesh");
    runner::run_blocking(&mesh, &ctl).map_err(|source| OpenFoamMeltError::Engine { utility: "blockMesh", source })?;
    let steps = std::sync::Arc::new(AtomicU64::new(0));
    let counter = steps.clone();
    let bar = settings.progress.clone();
    let end = case.end_time_s;
    if let Some(b) = &settings.progress {
        b.set_length(runner::PROGRESS_UNITS);
    }
    let hook = move |_: OutputStream, line: &str| {
        if let Some(t) = runner::parse_openfoam_time(line) {
            counter.fetch_add(1, Ordering::Relaxed);
            if let Some(b) = &bar {
                b.set_position(((t / end).clamp(0.0, 1.0) * runner::PROGRESS_UNITS as f64) as u64);
                b.set_message(format!("OpenFOAM melt: t = {t:.3e} s"));
            }
        }
    };
    let ctl = ctl.on_line(hook);
    let mut solver =
        foam_command("icoReactingMultiphaseInterFoam", &dir).stage("OpenFOAM melt, icoReactingMultiphaseInterFoam");
    if let Some(t) = settings.timeout {
        solver = solver.timeout(t);
    }
    let outcome = runner::run_blocking(&solver, &ctl).map_err(solver_error)?;
    drop(ctl);
    let log = outcome.log_path.clone();
    let steps = steps.load(Ordering::Relaxed);
    results::read_run(case, &dir, &log, steps, outcome.wall_time.as_secs_f64())
}

/// The solver's failure: a crash on a signal (OpenFOAM's floating point
/// trap `sigFpe`, a segmentation fault) is a divergence, reported with the
/// log's last lines; an exit code (a dictionary error) stays an engine error.
fn solver_error(source: EngineError) -> OpenFoamMeltError {
    use std::os::unix::process::ExitStatusExt;
    if let EngineError::Failed { status, report } = &source {
        if let Some(sig) = status.signal() {
            let tail = log_tail(&report.log_path, 30);
            let fpe = tail.iter().any(|l| l.contains("sigFpe"));
            return OpenFoamMeltError::Diverged {
                reason: format!(
                    "the solver stopped on signal {sig}{} ({})",
                    if fpe { ", OpenFOAM's floating point trap (sigFpe)" } else { "" },
                    runner::describe_status(*status)
                ),
                log: report.log_path.clone(),
                tail,
            };
        }
    }
    OpenFoamMeltError::Engine { utility: "icoReactingMultiphaseInterFoam", source }
}

/// The last `n` lines of a log file (empty when it cannot be read).
pub fn log_tail(log: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].iter().map(|s| s.to_string()).collect()
}
