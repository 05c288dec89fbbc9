//! Errors of the engine runner: each one says which stage failed, what was
//! run, where its log is and what the log said last.

use std::fmt;
use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::Duration;

/// What a failed, timed-out or cancelled run leaves for the reader of the
/// error: enough to reproduce the command by hand and to see why it stopped
/// without opening the log.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The stage label, e.g. `layer 1, melt, decomposePar`.
    pub stage: String,
    /// The full command line, shell-quoted so that it can be pasted.
    pub command_line: String,
    /// The working directory the command ran in (the case directory).
    pub working_dir: PathBuf,
    /// The log file holding the command's stdout and stderr; it is kept.
    pub log_path: PathBuf,
    /// The process id of the group leader (also the process group id), when
    /// the program was started.
    pub pid: Option<u32>,
    /// The last lines of the log (at most [`super::TAIL_LINES`]).
    pub tail: Vec<String>,
}

impl fmt::Display for RunReport {
    /// The indented block that follows an error's first line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "\n  command: {}", self.command_line)?;
        write!(f, "\n  working directory: {}", self.working_dir.display())?;
        write!(f, "\n  log: {}", self.log_path.display())?;
        if self.tail.is_empty() {
            write!(f, "\n  (the log is empty)")?;
        } else {
            write!(f, "\n  last {} lines of the log:", self.tail.len())?;
            for line in &self.tail {
                write!(f, "\n    | {line}")?;
            }
        }
        Ok(())
    }
}

/// Why an external program (an OpenFOAM utility or solver, LIGGGHTS, ...)
/// could not be run to a successful end.
///
/// The large variants box their [`RunReport`] so that `Result<_,
/// EngineError>` stays small.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The program is not on `PATH` (or the given path is not an executable
    /// file). Nothing was started and no log was created.
    #[error("{}", not_installed_message(stage.as_deref(), program, hint.as_deref()))]
    NotInstalled {
        /// The stage that needed it, when known.
        stage: Option<String>,
        /// The program as it was asked for.
        program: String,
        /// How to install it, e.g. `apt-get install openfoam`.
        hint: Option<String>,
    },

    /// The program exists but could not be started (permissions, resources).
    #[error("{}: could not start `{}`: {source}{report}", report.stage, report.command_line)]
    Spawn {
        /// What was being run.
        report: Box<RunReport>,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The program ran and exited unsuccessfully.
    #[error("{}: failed with {}{report}", report.stage, describe_status(*status))]
    Failed {
        /// Its exit status (an exit code, or the signal that ended it).
        status: ExitStatus,
        /// What was run, its log and the log's last lines.
        report: Box<RunReport>,
    },

    /// The program ran past its time limit and its process group was
    /// terminated.
    #[error("{}: timed out after {} and was terminated{report}", report.stage, describe_duration(*timeout))]
    TimedOut {
        /// The time limit.
        timeout: Duration,
        /// What was run, its log and the log's last lines.
        report: Box<RunReport>,
    },

    /// The run was cancelled (Ctrl-C) and its process group was terminated.
    #[error("{}: cancelled{report}", report.stage)]
    Cancelled {
        /// What was run, its log and the log's last lines.
        report: Box<RunReport>,
    },

    /// A file or directory the run needs could not be created, read or
    /// written (the working directory, the log, a case dictionary).
    #[error("{stage}: {what} {}: {source}", path.display())]
    Io {
        /// The stage concerned.
        stage: String,
        /// What the path is, e.g. `cannot create log file`.
        what: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The tokio runtime that drives the processes could not be built.
    #[error("cannot start the async runtime for external programs: {0}")]
    Runtime(#[source] std::io::Error),

    /// The request cannot describe a valid run (e.g. a decomposition whose
    /// split does not multiply to the number of processes).
    #[error("{stage}: {message}")]
    InvalidInput {
        /// The stage concerned.
        stage: String,
        /// What was expected and what was found.
        message: String,
    },

    /// The program exited successfully but did not write what it should
    /// have (e.g. reconstructPar wrote no final time directory).
    #[error("{stage}: exited successfully but {missing} is missing; see its log {}", log_path.display())]
    MissingOutput {
        /// The stage concerned.
        stage: String,
        /// What is missing, e.g. `the reconstructed time directory 0.05`.
        missing: String,
        /// The log of the program that should have written it.
        log_path: PathBuf,
    },
}

impl EngineError {
    /// The report of a run that was started (or about to be), if any.
    pub fn report(&self) -> Option<&RunReport> {
        match self {
            Self::Spawn { report, .. }
            | Self::Failed { report, .. }
            | Self::TimedOut { report, .. }
            | Self::Cancelled { report } => Some(report),
            _ => None,
        }
    }

    /// The log file of the run the error is about, if there is one.
    pub fn log_path(&self) -> Option<&std::path::Path> {
        match self {
            Self::MissingOutput { log_path, .. } => Some(log_path),
            other => other.report().map(|r| r.log_path.as_path()),
        }
    }
}

fn not_installed_message(stage: Option<&str>, program: &str, hint: Option<&str>) -> String {
    let mut msg = String::new();
    if let Some(stage) = stage {
        msg.push_str(stage);
        msg.push_str(": ");
    }
    if program.contains('/') {
        msg.push_str(&format!("`{program}` is not installed (no executable file there)"));
    } else {
        msg.push_str(&format!("`{program}` is not installed (not found on PATH)"));
    }
    if let Some(hint) = hint {
        msg.push_str(&format!("; install it with `{hint}`"));
    }
    msg
}

/// `exit code 3`, or `signal 9 (SIGKILL)` for a process a signal ended.
pub fn describe_status(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = status.code() {
        return format!("exit code {code}");
    }
    match status.signal() {
        Some(sig) => match signal_name(sig) {
            Some(name) => format!("signal {sig} ({name})"),
            None => format!("signal {sig}"),
        },
        None => format!("{status}"),
    }
}

/// Linux names of the signals a crashed or killed engine usually shows.
fn signal_name(sig: i32) -> Option<&'static str> {
    Some(match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => return None,
    })
}

/// `1 s`, `2.5 s`, `300 ms`.
fn describe_duration(d: Duration) -> String {
    if d < Duration::from_secs(1) {
        format!("{} ms", d.as_millis())
    } else {
        format!("{} s", d.as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    #[test]
    fn statuses_read_as_codes_or_signals() {
        assert_eq!(describe_status(ExitStatus::from_raw(3 << 8)), "exit code 3");
        assert_eq!(describe_status(ExitStatus::from_raw(9)), "signal 9 (SIGKILL)");
        assert_eq!(describe_status(ExitStatus::from_raw(64)), "signal 64");
    }

    #[test]
    fn not_installed_names_program_and_fix() {
        let e = EngineError::NotInstalled {
            stage: Some("layer 1, melt".into()),
            program: "blockMesh".into(),
            hint: Some("apt-get install openfoam".into()),
        };
        assert_eq!(
            e.to_string(),
            "layer 1, melt: `blockMesh` is not installed (not found on PATH); \
             install it with `apt-get install openfoam`"
        );
    }

    #[test]
    fn error_stays_small() {
        // Result<_, EngineError> is returned everywhere; keep it cheap.
        assert!(std::mem::size_of::<EngineError>() <= 96, "{}", std::mem::size_of::<EngineError>());
    }
}
