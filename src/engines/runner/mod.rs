//! The one place where slmsim runs external programs: OpenFOAM utilities
//! and solvers, later LIGGGHTS.
//!
//! A run ([`run`], or [`run_blocking`] from synchronous code):
//!
//! 1. resolves the program on `PATH` ([`EngineError::NotInstalled`] with
//!    the `apt-get install ...` fix when it is missing);
//! 2. creates the log (`log.<program>` in the case directory, truncated);
//! 3. starts the program as the leader of its own process group, stdin
//!    closed, `PWD` set to the working directory, stdout and stderr piped;
//! 4. `tokio::select!`s over: the program's exit, its next output line
//!    (written to the log, kept in a 20-line tail, passed to the
//!    [`RunControl`] hook), the timeout, and the cancellation flag (polled
//!    every 100 ms) or watch channel. Each stream's lines keep their order;
//!    stdout and stderr interleave in the order the runner reads them;
//! 5. on timeout or cancellation sends SIGTERM to the process tree (the
//!    group and its descendants, see `process_tree`), waits the grace
//!    period (5 s by default) for it to exit, then sends SIGKILL;
//! 6. after the leader exits, waits up to [`LEAK_TIMEOUT`] for the pipes to
//!    close (a background child may hold them), then stops what is left,
//!    so no process outlives its run.
//!
//! Because the programs lead their own groups, a terminal's Ctrl-C (SIGINT
//! to the foreground group) does not reach them: slmsim's handler sets the
//! flag and the runner stops them in order. Nothing in the case directory
//! is deleted; the log is always kept. If slmsim itself is killed with
//! SIGKILL, nothing can stop its children (that would need
//! `PR_SET_PDEATHSIG`, i.e. libc); dropping a running [`run`] future does
//! SIGKILL its tree.
//!
//! Unix only (Linux's `/proc` for the process tree).

mod command;
mod error;
mod process_tree;
mod progress;

use std::collections::VecDeque;
use std::ffi::OsStr;
use std::fs::File;
use std::future::Future;
use std::io::{LineWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;

pub use command::{
    find_program, install_hint, EngineCommand, LineHook, OutputStream, RunControl, RunOutcome, DEFAULT_GRACE,
    DEFAULT_POLL_INTERVAL,
};
pub use error::{describe_status, EngineError, RunReport};
pub use progress::{openfoam_time_progress, parse_openfoam_time, value_progress, PROGRESS_UNITS};

use process_tree::{ProcessTree, Signal};

/// How many lines of the log an error quotes.
pub const TAIL_LINES: usize = 20;

/// How long output may stay open after the program exited (a background
/// child holding the pipes) before the rest of its tree is stopped.
pub const LEAK_TIMEOUT: Duration = Duration::from_secs(1);

/// After SIGKILL, how long to wait for the pipes to close before giving
/// up on the rest of the output.
const ABANDON_AFTER_KILL: Duration = Duration::from_secs(2);

/// Lines buffered between the pipe readers and the log writer; a full
/// buffer makes the program wait, as a full pipe would.
const LINE_BUFFER: usize = 1024;

/// Runs `cmd` to its end on the calling thread (see the module docs).
///
/// Builds a current-thread tokio runtime for the run; called from inside a
/// tokio runtime, it runs on a scoped helper thread instead of panicking.
pub fn run_blocking(cmd: &EngineCommand, ctl: &RunControl<'_>) -> Result<RunOutcome, EngineError> {
    block_on(|| run(cmd, ctl))?
}

/// Drives the future that `make` builds to completion on a fresh
/// current-thread runtime (on a scoped thread when the caller is already
/// inside a runtime). For synchronous callers of the async engine APIs.
pub fn block_on<T, F>(make: impl FnOnce() -> F + Send) -> Result<T, EngineError>
where
    T: Send,
    F: Future<Output = T>,
{
    let on_fresh_runtime = move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(EngineError::Runtime)?;
        Ok(rt.block_on(make()))
    };
    if tokio::runtime::Handle::try_current().is_err() {
        return on_fresh_runtime();
    }
    std::thread::scope(|scope| match scope.spawn(on_fresh_runtime).join() {
        Ok(result) => result,
        Err(panic) => std::panic::resume_unwind(panic),
    })
}

/// Why the runner stopped a program before it ended by itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stop {
    Timeout,
    Cancel,
    /// The leader exited but left processes holding its output.
    Leak,
}

/// SIGKILLs the tree if the run future is dropped before it finished.
struct KillOnDrop {
    tree: ProcessTree,
    armed: bool,
}

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if self.armed {
            // Best effort: nothing more can be done in a destructor.
            let _ = self.tree.signal(Signal::Kill);
        }
    }
}

/// Runs `cmd` to its end (see the module docs); `ctl` cancels it and sees
/// its output.
pub async fn run(cmd: &EngineCommand, ctl: &RunControl<'_>) -> Result<RunOutcome, EngineError> {
    let working_dir = working_dir(cmd)?;
    let exe = resolve_program(cmd, &working_dir)?;

    let log_path = working_dir.join(&cmd.log_name);
    let log_file = File::create(&log_path).map_err(|e| io_error(cmd, "cannot create log file", &log_path, e))?;
    let log = LineWriter::new(log_file);
    let mut report = RunReport {
        stage: cmd.stage.clone(),
        command_line: cmd.command_line(),
        working_dir: working_dir.clone(),
        log_path: log_path.clone(),
        pid: None,
        tail: Vec::new(),
    };
    if ctl.is_cancelled() {
        return Err(EngineError::Cancelled { report: Box::new(report) });
    }

    let mut command = program_command(cmd, &exe, &working_dir);
    let started = Instant::now();
    let mut child = match command.spawn() {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(not_installed(cmd)),
        Err(source) => return Err(EngineError::Spawn { report: Box::new(report), source }),
    };
    // `id()` is `Some` until the child has been waited for.
    let pid = child.id().unwrap_or(0);
    report.pid = Some(pid);
    let mut guard = KillOnDrop { tree: ProcessTree::new(pid), armed: pid != 0 };
    let (mut rx, readers) = spawn_readers(&mut child);

    let mut supervisor = Supervisor::new(cmd, pid, log);
    supervisor.supervise(&mut child, &mut rx, &mut guard.tree, ctl, started, &log_path).await?;
    supervisor.clean_up(&readers, &mut guard, &mut child, started).await;
    supervisor.outcome(report, log_path)
}

/// An [`EngineError::Io`] of `cmd`'s stage.
fn io_error(cmd: &EngineCommand, what: &'static str, path: &Path, source: std::io::Error) -> EngineError {
    EngineError::Io { stage: cmd.stage.clone(), what, path: path.to_path_buf(), source }
}

/// The [`EngineError::NotInstalled`] of `cmd`'s program.
fn not_installed(cmd: &EngineCommand) -> EngineError {
    EngineError::NotInstalled {
        stage: Some(cmd.stage.clone()),
        program: cmd.program.to_string_lossy().into_owned(),
        hint: cmd.install_hint.clone(),
    }
}

/// `cmd`'s working directory, made absolute; it must exist.
fn working_dir(cmd: &EngineCommand) -> Result<PathBuf, EngineError> {
    let working_dir = std::path::absolute(&cmd.working_dir)
        .map_err(|e| io_error(cmd, "bad working directory", &cmd.working_dir, e))?;
    if !working_dir.is_dir() {
        let e = std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory");
        return Err(io_error(cmd, "working directory", &working_dir, e));
    }
    Ok(working_dir)
}

/// The executable of `cmd`'s program ([`EngineError::NotInstalled`] when
/// there is none).
fn resolve_program(cmd: &EngineCommand, working_dir: &Path) -> Result<PathBuf, EngineError> {
    // A relative path is taken from the working directory, as the spawned
    // process would see it; a bare name is looked up on the PATH the
    // program gets.
    let program = match Path::new(&cmd.program) {
        p if p.is_relative() && cmd.program.to_string_lossy().contains('/') => working_dir.join(p).into_os_string(),
        _ => cmd.program.clone(),
    };
    let path_var = cmd.env.iter().rev().find(|(k, _)| k == "PATH").map(|(_, v)| v.as_os_str());
    command::find_program(&program, path_var).ok_or_else(|| not_installed(cmd))
}

/// The process to start: `exe` in `working_dir` with `cmd`'s arguments and
/// environment, stdin closed, stdout and stderr piped, leading its own
/// process group.
fn program_command(cmd: &EngineCommand, exe: &Path, working_dir: &Path) -> tokio::process::Command {
    let mut command = tokio::process::Command::new(exe);
    command
        .arg0(&cmd.program)
        .args(&cmd.args)
        .current_dir(working_dir)
        .env("PWD", working_dir)
        .envs(cmd.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .kill_on_drop(true);
    command
}

/// An output line and the stream it came from.
type Line = (OutputStream, Vec<u8>);

/// Starts a reader on each pipe of `child`; their lines arrive on the
/// returned receiver, which closes when both pipes have.
fn spawn_readers(child: &mut tokio::process::Child) -> (mpsc::Receiver<Line>, Vec<JoinHandle<()>>) {
    let (tx, rx) = mpsc::channel(LINE_BUFFER);
    let mut readers = Vec::new();
    if let Some(out) = child.stdout.take() {
        readers.push(tokio::spawn(forward_lines(out, OutputStream::Stdout, tx.clone())));
    }
    if let Some(err) = child.stderr.take() {
        readers.push(tokio::spawn(forward_lines(err, OutputStream::Stderr, tx.clone())));
    }
    drop(tx);
    (rx, readers)
}

/// What the runner knows of a started program: its log and the tail of
/// its output, its exit, and the stop in progress with its deadlines.
struct Supervisor<'a> {
    cmd: &'a EngineCommand,
    pid: u32,
    log: LineWriter<File>,
    tail: VecDeque<String>,
    lines: u64,
    log_error: Option<std::io::Error>,
    status: Option<ExitStatus>,
    wall_time: Duration,
    output_open: bool,
    stop: Option<Stop>,
    leak_at: Option<Instant>,
    kill_at: Option<Instant>,
    abandon_at: Option<Instant>,
}

impl<'a> Supervisor<'a> {
    fn new(cmd: &'a EngineCommand, pid: u32, log: LineWriter<File>) -> Self {
        Supervisor {
            cmd,
            pid,
            log,
            tail: VecDeque::with_capacity(TAIL_LINES + 1),
            lines: 0,
            log_error: None,
            status: None,
            wall_time: Duration::ZERO,
            output_open: true,
            stop: None,
            leak_at: None,
            kill_at: None,
            abandon_at: None,
        }
    }

    /// `select!`s over the program's exit, its next output line, the
    /// timeout, the cancellation and the scheduled signals until the
    /// program has exited and its output closed, or the output is given up
    /// on after SIGKILL.
    async fn supervise(
        &mut self,
        child: &mut tokio::process::Child,
        rx: &mut mpsc::Receiver<Line>,
        tree: &mut ProcessTree,
        ctl: &RunControl<'_>,
        started: Instant,
        log_path: &Path,
    ) -> Result<(), EngineError> {
        let deadline = self.cmd.timeout.map(|t| started + t);
        let mut watch = ctl.watch();
        let mut ticker = tokio::time::interval(ctl.poll_every());
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);

        while self.status.is_none() || self.output_open {
            let running = self.status.is_none() && self.stop.is_none();
            tokio::select! {
                biased;
                waited = child.wait(), if self.status.is_none() => self.exited(waited, started, log_path)?,
                msg = rx.recv(), if self.output_open => match msg {
                    Some((stream, bytes)) => self.line(stream, &bytes, ctl),
                    None => self.output_open = false,
                },
                () = sleep_until(deadline), if running => self.begin_stop(Stop::Timeout, tree),
                _ = ticker.tick(), if running && ctl.has_cancel_flag() => {
                    if ctl.is_cancelled() {
                        self.begin_stop(Stop::Cancel, tree);
                    }
                }
                changed = watch_changed(&mut watch), if running => match changed {
                    Ok(true) => self.begin_stop(Stop::Cancel, tree),
                    Ok(false) => {}
                    // The sender is gone: nobody can cancel through it any more.
                    Err(()) => watch = None,
                },
                () = sleep_until(self.leak_at), if self.stop.is_none() => {
                    tracing::warn!("{}: exited but left processes holding its output; stopping them", self.cmd.stage);
                    self.begin_stop(Stop::Leak, tree);
                }
                () = sleep_until(self.kill_at) => self.kill(tree, child),
                () = sleep_until(self.abandon_at) => {
                    tracing::warn!(
                        "{}: output still open {ABANDON_AFTER_KILL:?} after SIGKILL; giving up on it",
                        self.cmd.stage
                    );
                    break;
                }
            }
        }
        Ok(())
    }

    /// The leader exited: keeps its status and wall time, and schedules the
    /// leak check while its output stays open.
    fn exited(
        &mut self,
        waited: std::io::Result<ExitStatus>,
        started: Instant,
        log_path: &Path,
    ) -> Result<(), EngineError> {
        self.wall_time = started.elapsed();
        match waited {
            Ok(st) => self.status = Some(st),
            Err(e) => {
                // Not expected on Linux; stop the tree rather than hang.
                tracing::warn!("{}: cannot wait for pid {}: {e}", self.cmd.stage, self.pid);
                return Err(io_error(self.cmd, "cannot wait for the program; its log is", log_path, e));
            }
        }
        if self.output_open && self.stop.is_none() {
            self.leak_at = Some(Instant::now() + LEAK_TIMEOUT);
        }
        Ok(())
    }

    /// One output line: written to the log (until a write fails), passed to
    /// the hook, kept in the tail.
    fn line(&mut self, stream: OutputStream, bytes: &[u8], ctl: &RunControl<'_>) {
        self.lines += 1;
        if self.log_error.is_none() {
            if let Err(e) = self.log.write_all(bytes).and_then(|()| self.log.write_all(b"\n")) {
                self.log_error = Some(e);
            }
        }
        let text = String::from_utf8_lossy(bytes);
        ctl.emit(stream, &text);
        if self.tail.len() == TAIL_LINES {
            self.tail.pop_front();
        }
        self.tail.push_back(text.into_owned());
    }

    /// Sends SIGTERM to the tree and schedules the SIGKILL.
    fn begin_stop(&mut self, why: Stop, tree: &mut ProcessTree) {
        self.stop = Some(why);
        if let Err(e) = tree.signal(Signal::Term) {
            tracing::warn!("{}: cannot run `kill` to stop process group {}: {e}", self.cmd.stage, self.pid);
        }
        self.kill_at = Some(Instant::now() + self.cmd.grace);
    }

    /// The grace period is over: SIGKILLs the tree (the leader alone when
    /// `kill` cannot run) and schedules giving up on the output.
    fn kill(&mut self, tree: &mut ProcessTree, child: &mut tokio::process::Child) {
        self.kill_at = None;
        self.abandon_at = Some(Instant::now() + ABANDON_AFTER_KILL);
        if let Err(e) = tree.signal(Signal::Kill) {
            tracing::warn!("{}: cannot run `kill` ({e}); killing pid {} only", self.cmd.stage, self.pid);
            let _ = child.start_kill();
        }
    }

    /// After the supervision: stops the readers, kills what is left of the
    /// tree, disarms `guard`, reaps a leader abandoned after SIGKILL and
    /// flushes the log.
    async fn clean_up(
        &mut self,
        readers: &[JoinHandle<()>],
        guard: &mut KillOnDrop,
        child: &mut tokio::process::Child,
        started: Instant,
    ) {
        for reader in readers {
            reader.abort();
        }
        // Whatever is left (a member that ignored SIGTERM and closed its
        // pipes, or one that outlived a successful leader) goes now.
        if guard.tree.any_alive() {
            if self.stop.is_none() {
                tracing::warn!("{}: exited but left processes running; killing them", self.cmd.stage);
            }
            if let Err(e) = guard.tree.signal(Signal::Kill) {
                tracing::warn!("{}: cannot run `kill` to clean up group {}: {e}", self.cmd.stage, self.pid);
            }
        }
        guard.armed = false;
        if self.status.is_none() {
            // Abandoned after SIGKILL: reap the leader if it is gone by now.
            let _ = child.start_kill();
            self.status =
                tokio::time::timeout(Duration::from_millis(500), child.wait()).await.ok().and_then(Result::ok);
            self.wall_time = started.elapsed();
        }
        if let Err(e) = self.log.flush() {
            self.log_error.get_or_insert(e);
        }
    }

    /// The result of the run: the error of a stop, a failure, a log that
    /// could not be written or a leader that could not be reaped, else the
    /// outcome.
    fn outcome(self, mut report: RunReport, log_path: PathBuf) -> Result<RunOutcome, EngineError> {
        let cmd = self.cmd;
        report.tail = self.tail.into_iter().collect();
        match (self.stop, self.status) {
            (Some(Stop::Timeout), _) => {
                Err(EngineError::TimedOut { timeout: cmd.timeout.unwrap_or_default(), report: Box::new(report) })
            }
            (Some(Stop::Cancel), _) => Err(EngineError::Cancelled { report: Box::new(report) }),
            (_, Some(st)) if !st.success() => Err(EngineError::Failed { status: st, report: Box::new(report) }),
            (_, Some(st)) => match self.log_error {
                Some(e) => Err(io_error(cmd, "cannot write log file", &log_path, e)),
                None => Ok(RunOutcome {
                    status: st,
                    wall_time: self.wall_time,
                    log_path,
                    pid: self.pid,
                    lines: self.lines,
                    command_line: report.command_line,
                }),
            },
            (_, None) => {
                let e = std::io::Error::other("the program could not be reaped after SIGKILL");
                Err(io_error(cmd, "lost track of the program; its log is", &log_path, e))
            }
        }
    }
}

/// Reads `pipe` line by line and sends each line (without `\n` or `\r\n`)
/// to the log writer; stops at end of file, on a read error, or when the
/// writer is gone.
async fn forward_lines(pipe: impl AsyncRead + Unpin, stream: OutputStream, tx: mpsc::Sender<(OutputStream, Vec<u8>)>) {
    let mut reader = BufReader::new(pipe);
    loop {
        let mut line = Vec::new();
        match reader.read_until(b'\n', &mut line).await {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        if line.last() == Some(&b'\n') {
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
        }
        if tx.send((stream, line)).await.is_err() {
            return;
        }
    }
}

/// Sleeps until `at`, or forever when there is no such time.
async fn sleep_until(at: Option<Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// The next value of the cancellation channel; `Err` when its sender is
/// gone, pending forever when there is no channel.
async fn watch_changed(rx: &mut Option<watch::Receiver<bool>>) -> Result<bool, ()> {
    match rx {
        Some(rx) => match rx.changed().await {
            Ok(()) => Ok(*rx.borrow_and_update()),
            Err(_) => Err(()),
        },
        None => std::future::pending().await,
    }
}

/// `true` when `program` can be found the way [`run`] would find it.
pub fn is_installed(program: impl AsRef<OsStr>) -> bool {
    find_program(program.as_ref(), None).is_some()
}
