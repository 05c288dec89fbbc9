//! Running an OpenFOAM solver on N processes (`--np N`).
//!
//! With N = 1 the solver simply runs in the case. With N > 1:
//!
//! 1. `system/decomposeParDict` is written (overwriting any there):
//!
//!    ```text
//!    numberOfSubdomains 2;
//!    method          simple;
//!    coeffs
//!    {
//!        n           (2 1 1);
//!    }
//!    ```
//!
//!    The split vector `n` is the caller's choice (default `(N 1 1)`);
//!    its product must be N.
//! 2. `decomposePar -force` (replaces old `processor*` directories), log
//!    `log.decomposePar`;
//! 3. `mpirun [--allow-run-as-root] [--oversubscribe] -np N <solver>
//!    -parallel`, log `log.<solver>`. Open MPI refuses to run as root
//!    without `--allow-run-as-root`, and refuses more ranks than cores
//!    ("not enough slots") without `--oversubscribe`;
//! 4. `reconstructPar` (optionally `-latestTime`), log
//!    `log.reconstructPar`, then a check that the latest time of
//!    `processor0` now exists in the case.
//!
//! Every step runs through [`crate::engines::runner`], so each has its own
//! log, time limit and stage label, and Ctrl-C stops whichever is running.
//! The `processor*` directories are left in place.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::env::{foam_command, foam_env, require, require_with_hint};
use crate::engines::runner::{self, EngineCommand, EngineError, RunControl, RunOutcome};

/// How to install `mpirun` here (Open MPI; the `openfoam` package pulls it
/// in).
pub const MPIRUN_HINT: &str = "apt-get install openmpi-bin";

/// Which times reconstructPar rebuilds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reconstruct {
    /// All time directories of the decomposed case.
    All,
    /// Only the latest (`-latestTime`): the usual choice when only the
    /// final state is read back.
    #[default]
    LatestTime,
    /// Leave the case decomposed.
    Skip,
}

/// When to pass `--oversubscribe` to mpirun.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Oversubscribe {
    /// When N exceeds the physical cores Open MPI counts as slots.
    #[default]
    Auto,
    /// Always.
    Always,
    /// Never (mpirun then refuses N above the core count).
    Never,
}

/// One solver run, serial or parallel.
#[derive(Debug, Clone)]
pub struct SolverRun {
    /// The solver, e.g. `laplacianFoam`, `interIsoFoam`.
    pub solver: String,
    /// The case directory (it holds `system/controlDict`).
    pub case_dir: PathBuf,
    /// Number of processes; 1 runs serially.
    pub np: usize,
    /// The simple decomposition's split `(nx ny nz)`; `None` means
    /// `(np 1 1)`.
    pub split: Option<[usize; 3]>,
    /// Extra solver arguments after `-parallel -case <dir>`.
    pub solver_args: Vec<OsString>,
    /// What reconstructPar rebuilds (parallel runs only).
    pub reconstruct: Reconstruct,
    /// When to oversubscribe (parallel runs only).
    pub oversubscribe: Oversubscribe,
    /// The solver's wall-clock limit.
    pub timeout: Option<Duration>,
    /// decomposePar's and reconstructPar's wall-clock limit.
    pub utility_timeout: Option<Duration>,
    /// Stage prefix for errors, e.g. `layer 1, melt`; each step appends its
    /// program name.
    pub stage: String,
}

impl SolverRun {
    /// `solver` in `case_dir`, serially, reconstructing the latest time
    /// when run in parallel, no time limits, stage label empty.
    pub fn new(solver: impl Into<String>, case_dir: impl Into<PathBuf>) -> Self {
        Self {
            solver: solver.into(),
            case_dir: case_dir.into(),
            np: 1,
            split: None,
            solver_args: Vec::new(),
            reconstruct: Reconstruct::default(),
            oversubscribe: Oversubscribe::default(),
            timeout: None,
            utility_timeout: None,
            stage: String::new(),
        }
    }

    /// Sets the number of processes.
    pub fn np(mut self, np: usize) -> Self {
        self.np = np;
        self
    }

    /// Sets the decomposition split (its product must equal `np`).
    pub fn split(mut self, split: [usize; 3]) -> Self {
        self.split = Some(split);
        self
    }

    /// Appends solver arguments.
    pub fn solver_args<I, S>(mut self, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<OsString>,
    {
        self.solver_args.extend(args.into_iter().map(Into::into));
        self
    }

    /// Sets what reconstructPar rebuilds.
    pub fn reconstruct(mut self, reconstruct: Reconstruct) -> Self {
        self.reconstruct = reconstruct;
        self
    }

    /// Sets when to oversubscribe.
    pub fn oversubscribe(mut self, oversubscribe: Oversubscribe) -> Self {
        self.oversubscribe = oversubscribe;
        self
    }

    /// Sets the solver's wall-clock limit.
    pub fn timeout(mut self, limit: Duration) -> Self {
        self.timeout = Some(limit);
        self
    }

    /// Sets decomposePar's and reconstructPar's wall-clock limit.
    pub fn utility_timeout(mut self, limit: Duration) -> Self {
        self.utility_timeout = Some(limit);
        self
    }

    /// Sets the stage prefix.
    pub fn stage(mut self, stage: impl Into<String>) -> Self {
        self.stage = stage.into();
        self
    }

    /// `"<stage>, <program>"`, or the program alone without a stage.
    fn stage_of(&self, program: &str) -> String {
        if self.stage.is_empty() {
            program.to_owned()
        } else {
            format!("{}, {program}", self.stage)
        }
    }

    /// The split actually used, checked against `np`.
    fn checked_split(&self) -> Result<[usize; 3], EngineError> {
        let split = self.split.unwrap_or([self.np, 1, 1]);
        let invalid = |message: String| EngineError::InvalidInput { stage: self.stage_of("decomposePar"), message };
        if self.np == 0 {
            return Err(invalid("the number of processes must be at least 1, got 0".into()));
        }
        let product = split.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
        if product != Some(self.np) {
            let [x, y, z] = split;
            return Err(invalid(format!("split ({x} {y} {z}) does not multiply to {} processes", self.np)));
        }
        Ok(split)
    }
}

/// What a solver run left.
#[derive(Debug, Clone)]
pub struct SolverOutcome {
    /// Number of processes it ran on.
    pub np: usize,
    /// decomposePar's run (parallel only).
    pub decompose: Option<RunOutcome>,
    /// The solver's run (mpirun's, in parallel).
    pub solver: RunOutcome,
    /// reconstructPar's run (parallel, unless skipped).
    pub reconstruct: Option<RunOutcome>,
    /// The latest time directory of the case after the run (of
    /// `processor0` when reconstruction was skipped).
    pub latest_time: Option<PathBuf>,
}

/// The text of a `system/decomposeParDict` for the simple method.
pub fn decompose_par_dict(np: usize, split: [usize; 3]) -> String {
    let [x, y, z] = split;
    let mut text = String::new();
    let _ = write!(
        text,
        "// Written by slmsim (engines::openfoam::parallel).\n\
         FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       dictionary;\n    \
         location    \"system\";\n    object      decomposeParDict;\n}}\n\n\
         numberOfSubdomains {np};\n\nmethod          simple;\n\n\
         coeffs\n{{\n    n           ({x} {y} {z});\n}}\n"
    );
    text
}

/// Writes `system/decomposeParDict` into `case_dir` (see
/// [`decompose_par_dict`]) and returns its path.
pub fn write_decompose_par_dict(case_dir: &Path, np: usize, split: [usize; 3]) -> Result<PathBuf, EngineError> {
    let path = case_dir.join("system").join("decomposeParDict");
    fs::write(&path, decompose_par_dict(np, split)).map_err(|source| EngineError::Io {
        stage: "decomposePar".into(),
        what: "cannot write",
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// The time directories of `dir` (a case or `processor<i>`), as (time,
/// path), sorted by time. Names are read as numbers, the way OpenFOAM
/// writes them (`0`, `0.05`, `5e-08`).
pub fn time_dirs(dir: &Path) -> Result<Vec<(f64, PathBuf)>, EngineError> {
    let io = |source| EngineError::Io { stage: "listing times".into(), what: "cannot read", path: dir.into(), source };
    let mut times = Vec::new();
    for entry in fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let Some(time) = entry.file_name().to_str().and_then(|n| n.parse::<f64>().ok()) else {
            continue;
        };
        if time.is_finite() && entry.path().is_dir() {
            times.push((time, entry.path()));
        }
    }
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(times)
}

/// The latest time directory of `dir`, if it has any.
pub fn latest_time_dir(dir: &Path) -> Result<Option<PathBuf>, EngineError> {
    Ok(time_dirs(dir)?.pop().map(|(_, path)| path))
}

/// The solver step's command: the solver itself when serial, else mpirun
/// with the flags this machine needs.
pub fn solver_command(run: &SolverRun, case_dir: &Path) -> EngineCommand {
    let stage = run.stage_of(&run.solver);
    let mut cmd = if run.np <= 1 {
        foam_command(&run.solver, case_dir)
    } else {
        let mut cmd = EngineCommand::new("mpirun", case_dir).install_hint(MPIRUN_HINT);
        if running_as_root() {
            cmd = cmd.arg("--allow-run-as-root");
        }
        if wants_oversubscribe(run.oversubscribe, run.np) {
            cmd = cmd.arg("--oversubscribe");
        }
        cmd = cmd.arg("-np").arg(run.np.to_string()).arg(&run.solver).arg("-parallel").arg("-case").arg(case_dir);
        // Open MPI hands the local environment to its ranks.
        for (key, value) in foam_env(case_dir) {
            cmd = cmd.env(key, value);
        }
        cmd
    };
    cmd = cmd.args(&run.solver_args).log_name(format!("log.{}", run.solver)).stage(stage);
    if let Some(limit) = run.timeout {
        cmd = cmd.timeout(limit);
    }
    cmd
}

/// Runs `run` (see the module docs) on the calling thread.
pub fn run_solver(run: &SolverRun, ctl: &RunControl<'_>) -> Result<SolverOutcome, EngineError> {
    runner::block_on(|| run_solver_async(run, ctl))?
}

/// Runs `run` (see the module docs). `ctl`'s output hook sees the solver's
/// lines only; its cancellation covers every step.
pub async fn run_solver_async(run: &SolverRun, ctl: &RunControl<'_>) -> Result<SolverOutcome, EngineError> {
    let case_dir = std::path::absolute(&run.case_dir).map_err(|source| EngineError::Io {
        stage: run.stage_of(&run.solver),
        what: "bad case directory",
        path: run.case_dir.clone(),
        source,
    })?;
    let split = run.checked_split()?;
    // Check everything before the first step changes the case.
    let with_stage = |e: EngineError, program: &str| match e {
        EngineError::NotInstalled { program: p, hint, .. } => {
            EngineError::NotInstalled { stage: Some(run.stage_of(program)), program: p, hint }
        }
        other => other,
    };
    require(&run.solver).map_err(|e| with_stage(e, &run.solver))?;
    if run.np <= 1 {
        let solver = runner::run(&solver_command(run, &case_dir), ctl).await?;
        let latest_time = latest_time_dir(&case_dir)?;
        return Ok(SolverOutcome { np: 1, decompose: None, solver, reconstruct: None, latest_time });
    }
    for program in ["decomposePar", "reconstructPar"] {
        require(program).map_err(|e| with_stage(e, program))?;
    }
    require_with_hint("mpirun", MPIRUN_HINT).map_err(|e| with_stage(e, "mpirun"))?;

    let helpers = ctl.without_hook();
    let utility = |name: &str| {
        let cmd = foam_command(name, &case_dir).stage(run.stage_of(name));
        match run.utility_timeout {
            Some(limit) => cmd.timeout(limit),
            None => cmd,
        }
    };

    write_decompose_par_dict(&case_dir, run.np, split).map_err(|e| {
        if let EngineError::Io { what, path, source, .. } = e {
            EngineError::Io { stage: run.stage_of("decomposePar"), what, path, source }
        } else {
            e
        }
    })?;
    let decompose = runner::run(&utility("decomposePar").arg("-force"), &helpers).await?;
    let solver = runner::run(&solver_command(run, &case_dir), ctl).await?;

    let processor0 = case_dir.join("processor0");
    let decomposed_latest = latest_time_dir(&processor0)?;
    let (reconstruct, latest_time) = match run.reconstruct {
        Reconstruct::Skip => (None, decomposed_latest),
        mode => {
            let mut cmd = utility("reconstructPar");
            if mode == Reconstruct::LatestTime {
                cmd = cmd.arg("-latestTime");
            }
            let outcome = runner::run(&cmd, &helpers).await?;
            let expected = decomposed_latest.as_ref().and_then(|p| p.file_name()).map(|name| case_dir.join(name));
            match expected {
                Some(dir) if dir.is_dir() => (Some(outcome), Some(dir)),
                _ => {
                    let name = expected.as_ref().and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned());
                    return Err(EngineError::MissingOutput {
                        stage: run.stage_of("reconstructPar"),
                        missing: match name {
                            Some(n) => format!("the reconstructed time directory {n}"),
                            None => "a time directory in processor0 to reconstruct".into(),
                        },
                        log_path: outcome.log_path,
                    });
                }
            }
        }
    };
    Ok(SolverOutcome { np: run.np, decompose: Some(decompose), solver, reconstruct, latest_time })
}

/// Whether this process runs as root (the owner of `/proc/self` is the
/// effective user).
pub(crate) fn running_as_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0)
}

/// Whether mpirun needs `--oversubscribe` for `np` ranks.
pub(crate) fn wants_oversubscribe(mode: Oversubscribe, np: usize) -> bool {
    match mode {
        Oversubscribe::Always => true,
        Oversubscribe::Never => false,
        Oversubscribe::Auto => np > mpi_slots(),
    }
}

/// The slots Open MPI sees by default: physical cores (distinct `physical
/// id` / `core id` pairs of /proc/cpuinfo), at most the CPUs this process
/// may use.
fn mpi_slots() -> usize {
    let usable = std::thread::available_parallelism().map_or(1, |n| n.get());
    let Ok(cpuinfo) = fs::read_to_string("/proc/cpuinfo") else {
        return usable;
    };
    let mut cores = std::collections::BTreeSet::new();
    let mut physical = "";
    for line in cpuinfo.lines() {
        let Some((key, value)) = line.split_once(':') else {
            continue;
        };
        match key.trim() {
            "physical id" => physical = value.trim(),
            "core id" => {
                cores.insert((physical.to_owned(), value.trim().to_owned()));
            }
            _ => {}
        }
    }
    if cores.is_empty() {
        usable
    } else {
        cores.len().min(usable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dict_has_count_method_and_split() {
        let text = decompose_par_dict(4, [2, 2, 1]);
        assert!(text.contains("numberOfSubdomains 4;"), "{text}");
        assert!(text.contains("method          simple;"), "{text}");
        assert!(text.contains("n           (2 2 1);"), "{text}");
    }

    #[test]
    fn split_must_multiply_to_np() {
        assert_eq!(SolverRun::new("x", "/c").np(3).checked_split().unwrap(), [3, 1, 1]);
        assert_eq!(SolverRun::new("x", "/c").np(4).split([2, 2, 1]).checked_split().unwrap(), [2, 2, 1]);
        let err = SolverRun::new("x", "/c").np(4).split([3, 1, 1]).stage("layer 2").checked_split().unwrap_err();
        assert!(err.to_string().starts_with("layer 2, decomposePar: split (3 1 1)"), "{err}");
        assert!(SolverRun::new("x", "/c").np(0).checked_split().is_err());
    }

    #[test]
    fn mpirun_command_line() {
        let run = SolverRun::new("laplacianFoam", "/c").np(64).stage("bench").oversubscribe(Oversubscribe::Auto);
        let cmd = solver_command(&run, Path::new("/c"));
        let line = cmd.command_line();
        assert!(line.starts_with("mpirun "), "{line}");
        assert!(line.contains("--oversubscribe") || mpi_slots() >= 64, "{line}");
        assert!(line.ends_with("-np 64 laplacianFoam -parallel -case /c"), "{line}");
        assert_eq!(cmd.log_path(), PathBuf::from("/c/log.laplacianFoam"));
        assert_eq!(cmd.stage, "bench, laplacianFoam");
        let serial = solver_command(&SolverRun::new("laplacianFoam", "/c"), Path::new("/c"));
        assert_eq!(serial.command_line(), "laplacianFoam -case /c");
        assert!(!wants_oversubscribe(Oversubscribe::Never, 1000));
        assert!(wants_oversubscribe(Oversubscribe::Always, 1));
        assert!(mpi_slots() >= 1);
    }
}
