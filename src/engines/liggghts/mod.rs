//! LIGGGHTS 3.8.0 as the reference deposition engine: the input is written
//! from `liggghts-templates/` (embedded in the binary, so an installed
//! slmsim needs no source tree), run through the process runner (serial or
//! `mpirun -np N`, line-buffered with `stdbuf -oL -eL`), and the final dump
//! and the log are parsed back. Syntax and pitfalls of this build:
//! docs/engines.md#liggghts.

pub mod input;

use crate::engines::runner::{self, EngineCommand, EngineError, OutputStream, RunControl};
use crate::formats::liggghts::{self, DumpParticle};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use input::{Floor, LiggghtsBlade, LiggghtsCase, TemplateError};

/// File names inside a deposition case directory.
pub const INPUT_FILE: &str = "in.deposit";
pub const DATA_FILE: &str = "particles.data";
pub const DUMP_FILE: &str = "final.dump";
pub const LOG_FILE: &str = "log.liggghts";
pub const FLOOR_FILE: &str = "floor.stl";
pub const BLADE_FILE: &str = "blade.stl";

/// Whether `liggghts` is on PATH.
pub fn liggghts_installed() -> bool {
    runner::is_installed("liggghts")
}

/// Why a LIGGGHTS deposition failed. Each names the stage; engine failures
/// quote LIGGGHTS' own `ERROR` line; the case directory and log are kept.
#[derive(Debug, thiserror::Error)]
pub enum LiggghtsError {
    #[error("{stage}: LIGGGHTS stopped: \"{message}\" (log line {line})\n  {source}")]
    Engine {
        stage: String,
        /// LIGGGHTS' own error text.
        message: String,
        line: usize,
        #[source]
        source: Box<EngineError>,
    },
    #[error("{0}")]
    Run(#[from] Box<EngineError>),
    #[error("{stage}: cannot write the case in {}: {source}", dir.display())]
    Write {
        stage: String,
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{stage}: {0}", stage = .1)]
    Template(#[source] TemplateError, String),
    #[error("{stage}: cannot write the particle data file: {source}")]
    Data {
        stage: String,
        #[source]
        source: liggghts::DataError,
    },
    #[error("{stage}: cannot read the final dump: {source}")]
    Dump {
        stage: String,
        #[source]
        source: liggghts::DumpError,
    },
    #[error(
        "{stage}: {lost} of {written} particles were lost from the domain (ids {ids}); \
         the dump is kept at {}",
        dump.display()
    )]
    Lost { stage: String, written: usize, lost: usize, ids: String, dump: PathBuf },
    #[error(
        "{stage}: not settled after {time_s:e} s (deposit.max_time): the fastest particle moves at \
         {max_speed:e} m/s, above deposit.settle_speed = {settle_speed:e} m/s; the dump is kept at {}",
        dump.display()
    )]
    NotSettled { stage: String, time_s: f64, max_speed: f64, settle_speed: f64, dump: PathBuf },
    #[error("{stage}: the log has no `SLMSIM DONE` line; LIGGGHTS ended early (log {})", log.display())]
    Incomplete { stage: String, log: PathBuf },
}

/// Where a running deposition is (from its `SLMSIM CHECK` lines).
#[derive(Debug, Clone, Copy, Default)]
pub struct DepositProgress {
    pub step: u64,
    /// Simulated time, s.
    pub time_s: f64,
    pub atoms: u64,
    /// Fastest particle, m/s.
    pub max_speed: f64,
    /// Translational kinetic energy, J (NaN when not printed).
    pub kinetic_energy_j: f64,
}

/// How a deposition (either backend) reached its settled state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleStats {
    pub steps: u64,
    /// Particles times steps, summed over the run (particles leave a
    /// recoated layer over its far end as it runs).
    pub particle_steps: u64,
    /// Simulated time, s.
    pub time_s: f64,
    /// Fastest particle at the end, m/s.
    pub max_speed: f64,
    /// Translational kinetic energy at the end, J.
    pub kinetic_energy_j: f64,
    /// Rotational kinetic energy at the end, J.
    pub rotational_energy_j: f64,
    pub wall_time_s: f64,
    /// MPI ranks (LIGGGHTS) or threads (native).
    pub processes: u32,
}

/// What a finished LIGGGHTS deposition leaves.
#[derive(Debug, Clone)]
pub struct LiggghtsRun {
    /// The settled particles, sorted by id.
    pub particles: Vec<DumpParticle>,
    pub stats: SettleStats,
    pub log: PathBuf,
    /// LIGGGHTS' warnings, as printed.
    pub warnings: Vec<String>,
}

/// One `SLMSIM CHECK step S time T atoms N vmax V [ke K]` line.
pub fn parse_check_line(line: &str) -> Option<DepositProgress> {
    let rest = line.trim().strip_prefix("SLMSIM CHECK ")?;
    let w: Vec<&str> = rest.split_whitespace().collect();
    let (head, ke) = match w.as_slice() {
        [head @ .., "ke", k] => (head, k.parse().ok()?),
        all => (all, f64::NAN),
    };
    match head {
        ["step", s, "time", t, "atoms", a, "vmax", v] => Some(DepositProgress {
            step: s.parse::<f64>().ok()? as u64,
            time_s: t.parse().ok()?,
            atoms: a.parse::<f64>().ok()? as u64,
            max_speed: v.parse().ok()?,
            kinetic_energy_j: ke,
        }),
        _ => None,
    }
}

/// Particles times steps over the `SLMSIM CHECK` lines of a log: each
/// check's atom count times the steps since the previous check.
fn particle_steps(text: &str) -> u64 {
    let mut last = 0u64;
    let mut sum = 0u64;
    for p in text.lines().filter_map(parse_check_line) {
        sum += p.atoms * p.step.saturating_sub(last);
        last = p.step;
    }
    sum
}

/// Write the case into `dir` (created if needed): `in.deposit`, the
/// particle data file or the insertion templates, the floor STL copy.
pub fn write_case(dir: &Path, case: &LiggghtsCase) -> Result<PathBuf, LiggghtsError> {
    let stage = case.stage.clone();
    let io = |source| LiggghtsError::Write { stage: stage.clone(), dir: dir.to_path_buf(), source };
    std::fs::create_dir_all(dir).map_err(io)?;
    if let Floor::Mesh { stl, .. } = &case.floor {
        std::fs::copy(stl, dir.join(FLOOR_FILE)).map_err(io)?;
    }
    if let Some(b) = &case.blade {
        let mesh = crate::formats::stl::StlMesh { name: "blade".into(), triangles: b.triangles(case.ly) };
        let mut buf = Vec::new();
        mesh.write_ascii(1.0, &mut buf).map_err(|e| io(std::io::Error::other(e.to_string())))?;
        std::fs::write(dir.join(BLADE_FILE), buf).map_err(io)?;
    }
    if case.insertion == crate::scene::deposit::Insertion::Exact {
        case.data_file()
            .write_file(dir.join(DATA_FILE))
            .map_err(|source| LiggghtsError::Data { stage: stage.clone(), source })?;
    }
    let text = case.render().map_err(|e| LiggghtsError::Template(e, stage.clone()))?;
    let path = dir.join(INPUT_FILE);
    std::fs::write(&path, text).map_err(io)?;
    Ok(path)
}

/// Run the case in `dir` on `processes` MPI ranks (1 = serial) and parse the
/// result back. `progress` is called on every settling check.
pub fn run_case<'a>(
    dir: &Path,
    case: &LiggghtsCase,
    ctl: RunControl<'a>,
    timeout: Option<Duration>,
    mut progress: impl FnMut(DepositProgress) + Send + 'a,
) -> Result<LiggghtsRun, LiggghtsError> {
    let stage = case.stage.clone();
    let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    let np = case.processes.max(1);
    let liggghts_args = ["-in", INPUT_FILE, "-log", LOG_FILE];
    let cmd = if !liggghts_installed() {
        // Name LIGGGHTS, not a wrapper, when it is missing: the runner reports it with the hint.
        EngineCommand::new("liggghts", &dir).install_hint("apt-get install liggghts")
    } else if np > 1 {
        let mut c = EngineCommand::new("mpirun", &dir).install_hint("apt-get install openmpi-bin");
        if crate::engines::openfoam::parallel::running_as_root() {
            c = c.arg("--allow-run-as-root");
        }
        if crate::engines::openfoam::parallel::wants_oversubscribe(Default::default(), np as usize) {
            c = c.arg("--oversubscribe");
        }
        c.arg("-np").arg(np.to_string()).args(["stdbuf", "-oL", "-eL", "liggghts"]).args(liggghts_args)
    } else if runner::is_installed("stdbuf") {
        EngineCommand::new("stdbuf", &dir).args(["-oL", "-eL", "liggghts"]).args(liggghts_args)
    } else {
        EngineCommand::new("liggghts", &dir).args(liggghts_args)
    };
    let mut cmd = cmd.log_name("stdout.liggghts").stage(stage.clone());
    if let Some(t) = timeout {
        cmd = cmd.timeout(t);
    }
    let ctl = ctl.on_line(move |_s: OutputStream, line: &str| {
        if let Some(p) = parse_check_line(line) {
            progress(p);
        }
    });
    let t0 = Instant::now();
    let outcome = runner::run_blocking(&cmd, &ctl);
    let wall = t0.elapsed().as_secs_f64();
    let stdout_log = dir.join("stdout.liggghts");
    let log_path = dir.join(LOG_FILE);
    // LIGGGHTS sometimes prints stray non-UTF-8 bytes after an error (an
    // uninitialised buffer): read lossily so the error line is still found.
    let read_lossy = |p: &Path| std::fs::read(p).map(|b| String::from_utf8_lossy(&b).into_owned());
    let text = read_lossy(&log_path).or_else(|_| read_lossy(&stdout_log)).unwrap_or_default();
    let log = liggghts::log::parse_log(&text);
    if let Err(e) = outcome {
        // Quote LIGGGHTS' own error line when it printed one (the -log file
        // or, under MPI, stdout may hold it).
        let stdout_text = read_lossy(&stdout_log).unwrap_or_default();
        let err = log.error.clone().or_else(|| liggghts::log::parse_log(&stdout_text).error);
        return Err(match err {
            Some(found) if !matches!(e, EngineError::Cancelled { .. }) => LiggghtsError::Engine {
                stage,
                message: found.message.replace('\n', " "),
                line: found.line,
                source: Box::new(e),
            },
            _ => LiggghtsError::Run(Box::new(e)),
        });
    }
    if !text.lines().any(|l| l.trim() == "SLMSIM DONE") {
        return Err(LiggghtsError::Incomplete { stage, log: log_path });
    }
    let dump = dir.join(DUMP_FILE);
    let snapshot =
        liggghts::dump::last_snapshot(&dump).map_err(|source| LiggghtsError::Dump { stage: stage.clone(), source })?;
    let particles = snapshot.particles().map_err(|source| LiggghtsError::Dump { stage: stage.clone(), source })?;
    let written = case.particle_count();
    // With a blade, missing ids went over the far end (deleted on purpose).
    if particles.len() < written && case.blade.is_none() {
        let mut present: Vec<u64> = particles.iter().map(|p| p.id).collect();
        present.sort_unstable();
        let missing: Vec<String> = (1..=written as u64)
            .filter(|id| present.binary_search(id).is_err())
            .take(20)
            .map(|id| id.to_string())
            .collect();
        return Err(LiggghtsError::Lost {
            stage,
            written,
            lost: written - particles.len(),
            ids: missing.join(", "),
            dump,
        });
    }
    let last_check = text.lines().rev().find_map(parse_check_line).unwrap_or_default();
    let settled = text.lines().any(|l| l.trim_start().starts_with("SLMSIM SETTLED"));
    if !settled {
        return Err(LiggghtsError::NotSettled {
            stage,
            time_s: last_check.time_s,
            max_speed: last_check.max_speed,
            settle_speed: case.settle_speed,
            dump,
        });
    }
    Ok(LiggghtsRun {
        particles,
        stats: SettleStats {
            steps: last_check.step,
            particle_steps: particle_steps(&text),
            time_s: last_check.time_s,
            max_speed: last_check.max_speed,
            kinetic_energy_j: log.last_value("KinEng").unwrap_or(f64::NAN),
            rotational_energy_j: log.last_value("rke").unwrap_or(f64::NAN),
            wall_time_s: wall,
            processes: np,
        },
        log: log_path,
        warnings: log.warnings.iter().map(|w| w.message.clone()).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_lines_parse_and_others_do_not() {
        let p = parse_check_line("SLMSIM CHECK step 186000 time 0.0186 atoms 60 vmax 0.000812097914869149")
            .expect("a check line");
        assert_eq!((p.step, p.atoms), (186000, 60));
        assert!((p.time_s - 0.0186).abs() < 1e-15 && (p.max_speed - 8.12097914869149e-4).abs() < 1e-18);
        assert!(p.kinetic_energy_j.is_nan());
        let q = parse_check_line("SLMSIM CHECK step 10 time 1e-6 atoms 5 vmax 0.5 ke 1.5e-12").expect("with ke");
        assert_eq!(q.kinetic_energy_j, 1.5e-12);
        assert!(parse_check_line("print \"SLMSIM CHECK step ${stp} time\"").is_none());
        assert!(parse_check_line("SLMSIM CHECK step x time 1 atoms 2 vmax 3").is_none());
    }

    #[test]
    fn particle_steps_sum_each_checks_atoms_over_its_steps() {
        let log = "SLMSIM CHECK step 100 time 1e-6 atoms 50 vmax 0.5\nother line\n\
                   SLMSIM CHECK step 300 time 3e-6 atoms 40 vmax 0.1 ke 1e-12\n";
        assert_eq!(particle_steps(log), 100 * 50 + 200 * 40);
    }
}
