//! What to run ([`EngineCommand`]), how to steer it while it runs
//! ([`RunControl`]) and what a successful run leaves ([`RunOutcome`]).

use std::ffi::{OsStr, OsString};
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use tokio::sync::watch;

/// Time between SIGTERM and SIGKILL when a run is stopped, unless the
/// command says otherwise.
pub const DEFAULT_GRACE: Duration = Duration::from_secs(5);

/// How often the cancellation flag is looked at.
pub const DEFAULT_POLL_INTERVAL: Duration = Duration::from_millis(100);

/// One external program to run in a case directory.
///
/// ```no_run
/// use std::time::Duration;
/// use slmsim::engines::runner::{run_blocking, EngineCommand, RunControl};
///
/// let cmd = EngineCommand::new("blockMesh", "/tmp/case")
///     .args(["-case", "/tmp/case"])
///     .env("WM_PROJECT_DIR", "/usr/share/openfoam")
///     .timeout(Duration::from_secs(600))
///     .stage("layer 1, melt, blockMesh");
/// let outcome = run_blocking(&cmd, &RunControl::new())?;
/// println!("{} s, log {}", outcome.wall_time.as_secs_f64(), outcome.log_path.display());
/// # Ok::<(), slmsim::engines::runner::EngineError>(())
/// ```
#[derive(Debug, Clone)]
pub struct EngineCommand {
    /// The program: a name looked up on `PATH` (the one in
    /// [`EngineCommand::env`] if set there), or a path (a relative one is
    /// taken from the working directory).
    pub program: OsString,
    /// Its arguments, in order.
    pub args: Vec<OsString>,
    /// The working directory (the case directory); it must exist. `PWD` is
    /// set to it too, unless [`EngineCommand::env`] sets `PWD`.
    pub working_dir: PathBuf,
    /// Variables added to (or replacing those of) the inherited environment.
    pub env: Vec<(OsString, OsString)>,
    /// The log file name, relative to the working directory (an absolute
    /// path is used as is). Default `log.<program file name>`.
    pub log_name: PathBuf,
    /// Wall-clock limit; `None` runs until the program exits.
    pub timeout: Option<Duration>,
    /// Time between SIGTERM and SIGKILL when the run is stopped.
    pub grace: Duration,
    /// Label for errors, e.g. `layer 1, melt, decomposePar`. Default: the
    /// program name.
    pub stage: String,
    /// How to install the program when it is missing; default from
    /// [`install_hint`].
    pub install_hint: Option<String>,
}

impl EngineCommand {
    /// `program` run in `working_dir`, logging to `log.<program>` there, with
    /// no arguments, no time limit and the default grace period.
    pub fn new(program: impl Into<OsString>, working_dir: impl Into<PathBuf>) -> Self {
        let program = program.into();
        let name = program_name(&program);
        Self {
            log_name: PathBuf::from(format!("log.{name}")),
            stage: name.clone(),
            install_hint: install_hint(&name).map(str::to_owned),
            program,
            args: Vec::new(),
            working_dir: working_dir.into(),
            env: Vec::new(),
            timeout: None,
            grace: DEFAULT_GRACE,
        }
    }

    /// Appends one argument.
    pub fn arg(mut self, arg: impl Into<OsString>) -> Self {
        self.args.push(arg.into());
        self
    }

    /// Appends arguments.
    pub fn args<I, S>(mut self, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<OsString>,
    {
        self.args.extend(args.into_iter().map(Into::into));
        self
    }

    /// Sets one environment variable for the program.
    pub fn env(mut self, key: impl Into<OsString>, value: impl Into<OsString>) -> Self {
        let key = key.into();
        self.env.retain(|(k, _)| *k != key);
        self.env.push((key, value.into()));
        self
    }

    /// Sets the log file name (relative to the working directory).
    pub fn log_name(mut self, name: impl Into<PathBuf>) -> Self {
        self.log_name = name.into();
        self
    }

    /// Sets the wall-clock limit.
    pub fn timeout(mut self, limit: Duration) -> Self {
        self.timeout = Some(limit);
        self
    }

    /// Sets the time between SIGTERM and SIGKILL.
    pub fn grace(mut self, grace: Duration) -> Self {
        self.grace = grace;
        self
    }

    /// Sets the stage label used in errors.
    pub fn stage(mut self, stage: impl Into<String>) -> Self {
        self.stage = stage.into();
        self
    }

    /// Sets the install hint shown when the program is missing.
    pub fn install_hint(mut self, hint: impl Into<String>) -> Self {
        self.install_hint = Some(hint.into());
        self
    }

    /// The log file: [`EngineCommand::log_name`] in the working directory.
    pub fn log_path(&self) -> PathBuf {
        self.working_dir.join(&self.log_name)
    }

    /// The program and its arguments, shell-quoted where needed, as one
    /// line that can be pasted into a shell in the working directory.
    pub fn command_line(&self) -> String {
        std::iter::once(&self.program).chain(&self.args).map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
    }
}

impl fmt::Display for EngineCommand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.command_line())
    }
}

/// Which pipe a line of output came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputStream {
    /// The program's standard output.
    Stdout,
    /// The program's standard error.
    Stderr,
}

/// A per-line hook: called with every line of output (without its line
/// ending), in the order the runner reads them, after the line is in the
/// log. Used to drive progress bars from `Time = ...` or thermo lines.
pub type LineHook<'a> = Box<dyn FnMut(OutputStream, &str) + Send + 'a>;

/// How a run is steered from outside while it runs: cancellation and an
/// output hook. One `RunControl` can serve many runs.
///
/// ```no_run
/// use std::sync::atomic::AtomicBool;
/// use slmsim::engines::runner::RunControl;
///
/// let cancel = AtomicBool::new(false); // set by the ctrlc handler
/// let ctl = RunControl::new().cancel_flag(&cancel).on_line(|_, line| println!("{line}"));
/// ```
pub struct RunControl<'a> {
    cancel_flag: Option<&'a AtomicBool>,
    cancel_watch: Option<watch::Receiver<bool>>,
    poll_interval: Duration,
    on_line: Option<Mutex<LineHook<'a>>>,
}

impl Default for RunControl<'_> {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Debug for RunControl<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RunControl")
            .field("cancel_flag", &self.cancel_flag)
            .field("cancel_watch", &self.cancel_watch.is_some())
            .field("poll_interval", &self.poll_interval)
            .field("on_line", &self.on_line.is_some())
            .finish()
    }
}

impl<'a> RunControl<'a> {
    /// No cancellation, no hook.
    pub fn new() -> Self {
        Self { cancel_flag: None, cancel_watch: None, poll_interval: DEFAULT_POLL_INTERVAL, on_line: None }
    }

    /// Cancels the run when `flag` becomes true (the binary's Ctrl-C flag,
    /// an `Arc<AtomicBool>` derefs to it). Polled every
    /// [`RunControl::poll_interval`].
    pub fn cancel_flag(mut self, flag: &'a AtomicBool) -> Self {
        self.cancel_flag = Some(flag);
        self
    }

    /// Cancels the run when the watched value becomes true (for async
    /// callers that signal with a `tokio::sync::watch` channel).
    pub fn cancel_watch(mut self, rx: watch::Receiver<bool>) -> Self {
        self.cancel_watch = Some(rx);
        self
    }

    /// How often the cancellation flag is polled (default 100 ms).
    pub fn poll_interval(mut self, every: Duration) -> Self {
        self.poll_interval = every.max(Duration::from_millis(1));
        self
    }

    /// Calls `hook` with every output line (see [`LineHook`]).
    pub fn on_line(mut self, hook: impl FnMut(OutputStream, &str) + Send + 'a) -> Self {
        self.on_line = Some(Mutex::new(Box::new(hook)));
        self
    }

    /// The same cancellation sources without the output hook: for the
    /// helper steps (decomposePar, reconstructPar) around a solver whose
    /// output drives a progress bar.
    pub fn without_hook(&self) -> RunControl<'a> {
        RunControl {
            cancel_flag: self.cancel_flag,
            cancel_watch: self.cancel_watch.clone(),
            poll_interval: self.poll_interval,
            on_line: None,
        }
    }

    /// True when cancellation has been requested.
    pub fn is_cancelled(&self) -> bool {
        self.cancel_flag.is_some_and(|f| f.load(Ordering::SeqCst))
            || self.cancel_watch.as_ref().is_some_and(|rx| *rx.borrow())
    }

    pub(super) fn poll_every(&self) -> Duration {
        self.poll_interval
    }

    pub(super) fn has_cancel_flag(&self) -> bool {
        self.cancel_flag.is_some()
    }

    pub(super) fn watch(&self) -> Option<watch::Receiver<bool>> {
        self.cancel_watch.clone()
    }

    /// Calls the hook, if any. A hook that panicked earlier poisons the
    /// lock; it is then simply called again.
    pub(super) fn emit(&self, stream: OutputStream, line: &str) {
        if let Some(hook) = &self.on_line {
            let mut hook = hook.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            hook(stream, line);
        }
    }
}

/// What a successful run leaves.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The exit status (always a success here).
    pub status: ExitStatus,
    /// Wall time from spawn to the program's exit.
    pub wall_time: Duration,
    /// The log holding stdout and stderr.
    pub log_path: PathBuf,
    /// The process id of the group leader (also its process group id).
    pub pid: u32,
    /// How many lines of output the log received.
    pub lines: u64,
    /// The command line that was run.
    pub command_line: String,
}

/// The file name of `program` (`/usr/bin/blockMesh` -> `blockMesh`).
pub(super) fn program_name(program: &OsStr) -> String {
    Path::new(program).file_name().unwrap_or(program).to_string_lossy().into_owned()
}

/// OpenFOAM programs slmsim uses or may use that do not end in `Foam` and
/// do not start with `foam`.
const OPENFOAM_UTILITIES: &[&str] = &[
    "blockMesh",
    "checkMesh",
    "createPatch",
    "decomposePar",
    "extrudeMesh",
    "mapFields",
    "mirrorMesh",
    "postProcess",
    "reconstructPar",
    "reconstructParMesh",
    "redistributePar",
    "refineMesh",
    "renumberMesh",
    "setAlphaField",
    "setFields",
    "snappyHexMesh",
    "surfaceFeatureExtract",
    "topoSet",
    "transformPoints",
];

/// How to install a known external program on Debian: `apt-get install
/// openfoam` for OpenFOAM utilities and solvers (`*Foam`, `foam*` and the
/// usual utilities), `apt-get install liggghts` for LIGGGHTS, `apt-get
/// install openmpi-bin` for `mpirun`; `None` for anything else.
pub fn install_hint(program: &str) -> Option<&'static str> {
    let name = program_name(OsStr::new(program));
    if name == "liggghts" || name.starts_with("liggghts") || name.starts_with("lmp_") {
        Some("apt-get install liggghts")
    } else if name == "mpirun" || name == "mpiexec" || name == "orterun" {
        Some("apt-get install openmpi-bin")
    } else if name.ends_with("Foam") || name.starts_with("foam") || OPENFOAM_UTILITIES.contains(&name.as_str()) {
        Some("apt-get install openfoam")
    } else {
        None
    }
}

/// The executable `program` would run as: a path containing `/` is taken as
/// is, a bare name is looked up in the directories of `path_var` (the
/// `PATH` the program will see). `None` when there is no such executable
/// file.
pub fn find_program(program: &OsStr, path_var: Option<&OsStr>) -> Option<PathBuf> {
    let as_path = Path::new(program);
    if program.to_string_lossy().contains('/') {
        return is_executable(as_path).then(|| as_path.to_path_buf());
    }
    let owned;
    let path_var = match path_var {
        Some(p) => p,
        None => {
            owned = std::env::var_os("PATH")?;
            owned.as_os_str()
        }
    };
    std::env::split_paths(path_var).map(|dir| dir.join(program)).find(|candidate| is_executable(candidate))
}

/// A regular file with an execute bit.
fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// POSIX-shell quoting: plain words stay as they are, anything else goes
/// in single quotes.
pub(super) fn shell_quote(arg: &OsStr) -> String {
    let s = arg.to_string_lossy();
    let plain = !s.is_empty()
        && s.chars().all(|c| {
            c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.' | '/' | ':' | '=' | '+' | ',' | '@' | '%')
        });
    if plain {
        s.into_owned()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_line_quotes_what_a_shell_would_split() {
        let cmd = EngineCommand::new("sh", "/tmp").args(["-c", "echo boom; exit 3"]);
        assert_eq!(cmd.command_line(), "sh -c 'echo boom; exit 3'");
        let cmd = EngineCommand::new("echo", "/tmp").args(["it's", "", "a=b"]);
        assert_eq!(cmd.command_line(), r"echo 'it'\''s' '' a=b");
    }

    #[test]
    fn defaults_follow_the_program_name() {
        let cmd = EngineCommand::new("/usr/bin/blockMesh", "/case");
        assert_eq!(cmd.log_path(), PathBuf::from("/case/log.blockMesh"));
        assert_eq!(cmd.stage, "blockMesh");
        assert_eq!(cmd.install_hint.as_deref(), Some("apt-get install openfoam"));
        assert_eq!(cmd.grace, DEFAULT_GRACE);
    }

    #[test]
    fn hints_for_known_engines() {
        assert_eq!(install_hint("interIsoFoam"), Some("apt-get install openfoam"));
        assert_eq!(install_hint("foamToVTK"), Some("apt-get install openfoam"));
        assert_eq!(install_hint("setAlphaField"), Some("apt-get install openfoam"));
        assert_eq!(install_hint("liggghts"), Some("apt-get install liggghts"));
        assert_eq!(install_hint("mpirun"), Some("apt-get install openmpi-bin"));
        assert_eq!(install_hint("sh"), None);
    }

    #[test]
    fn env_replaces_earlier_values() {
        let cmd = EngineCommand::new("x", "/").env("A", "1").env("A", "2");
        assert_eq!(cmd.env, vec![(OsString::from("A"), OsString::from("2"))]);
    }

    #[test]
    fn program_lookup() {
        assert!(find_program(OsStr::new("sh"), None).is_some());
        assert!(find_program(OsStr::new("/bin/sh"), None).is_some());
        assert!(find_program(OsStr::new("surely-not-a-program-slmsim"), None).is_none());
        assert!(find_program(OsStr::new("sh"), Some(OsStr::new("/nonexistent"))).is_none());
    }
}
