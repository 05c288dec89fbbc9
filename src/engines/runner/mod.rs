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
use std::path::Path;
use std::process::{ExitStatus, Stdio};
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::sync::{mpsc, watch};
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
    let stage = cmd.stage.clone();
    let io_err = |what: &'static str, path: &Path, source| EngineError::Io {
        stage: stage.clone(),
        what,
        path: path.to_path_buf(),
        source,
    };

    let working_dir =
        std::path::absolute(&cmd.working_dir).map_err(|e| io_err("bad working directory", &cmd.working_dir, e))?;
    if !working_dir.is_dir() {
        let e = std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory");
        return Err(io_err("working directory", &working_dir, e));
    }
    let not_installed = || EngineError::NotInstalled {
        stage: Some(stage.clone()),
        program: cmd.program.to_string_lossy().into_owned(),
        hint: cmd.install_hint.clone(),
    };
    // A relative path is taken from the working directory, as the spawned
    // process would see it; a bare name is looked up on the PATH the
    // program gets.
    let program = match Path::new(&cmd.program) {
        p if p.is_relative() && cmd.program.to_string_lossy().contains('/') => working_dir.join(p).into_os_string(),
        _ => cmd.program.clone(),
    };
    let path_var = cmd.env.iter().rev().find(|(k, _)| k == "PATH").map(|(_, v)| v.as_os_str());
    let exe = command::find_program(&program, path_var).ok_or_else(not_installed)?;

    let log_path = working_dir.join(&cmd.log_name);
    let log_file = File::create(&log_path).map_err(|e| io_err("cannot create log file", &log_path, e))?;
    let mut log = LineWriter::new(log_file);
    let mut report = RunReport {
        stage: stage.clone(),
        command_line: cmd.command_line(),
        working_dir: working_dir.clone(),
        log_path: log_path.clone(),
        pid: None,
        tail: Vec::new(),
    };
    if ctl.is_cancelled() {
        return Err(EngineError::Cancelled { report: Box::new(report) });
    }

    let mut command = tokio::process::Command::new(&exe);
    command
        .arg0(&cmd.program)
        .args(&cmd.args)
        .current_dir(&working_dir)
        .env("PWD", &working_dir)
        .envs(cmd.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .kill_on_drop(true);

    let started = Instant::now();
    let mut child = match command.spawn() {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(not_installed()),
        Err(source) => return Err(EngineError::Spawn { report: Box::new(report), source }),
    };
    // `id()` is `Some` until the child has been waited for.
    let pid = child.id().unwrap_or(0);
    report.pid = Some(pid);
    let mut guard = KillOnDrop { tree: ProcessTree::new(pid), armed: pid != 0 };

    let (tx, mut rx) = mpsc::channel(LINE_BUFFER);
    let mut readers = Vec::new();
    if let Some(out) = child.stdout.take() {
        readers.push(tokio::spawn(forward_lines(out, OutputStream::Stdout, tx.clone())));
    }
    if let Some(err) = child.stderr.take() {
        readers.push(tokio::spawn(forward_lines(err, OutputStream::Stderr, tx.clone())));
    }
    drop(tx);

    let deadline = cmd.timeout.map(|t| started + t);
    let mut watch = ctl.watch();
    let mut ticker = tokio::time::interval(ctl.poll_every());
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);

    let mut tail: VecDeque<String> = VecDeque::with_capacity(TAIL_LINES + 1);
    let mut lines = 0u64;
    let mut log_error: Option<std::io::Error> = None;
    let mut status: Option<ExitStatus> = None;
    let mut wall_time = Duration::ZERO;
    let mut output_open = true;
    let mut stop: Option<Stop> = None;
    let mut leak_at: Option<Instant> = None;
    let mut kill_at: Option<Instant> = None;
    let mut abandon_at: Option<Instant> = None;

    // Sends SIGTERM to the tree and schedules the SIGKILL.
    let begin_stop = |why: Stop, tree: &mut ProcessTree, stop: &mut Option<Stop>, kill_at: &mut Option<Instant>| {
        *stop = Some(why);
        if let Err(e) = tree.signal(Signal::Term) {
            tracing::warn!("{stage}: cannot run `kill` to stop process group {pid}: {e}");
        }
        *kill_at = Some(Instant::now() + cmd.grace);
    };

    while status.is_none() || output_open {
        let running = status.is_none() && stop.is_none();
        tokio::select! {
            biased;
            waited = child.wait(), if status.is_none() => {
                wall_time = started.elapsed();
                match waited {
                    Ok(st) => status = Some(st),
                    Err(e) => {
                        // Not expected on Linux; stop the tree rather than hang.
                        tracing::warn!("{}: cannot wait for pid {pid}: {e}", cmd.stage);
                        return Err(io_err("cannot wait for the program; its log is", &log_path, e));
                    }
                }
                if output_open && stop.is_none() {
                    leak_at = Some(Instant::now() + LEAK_TIMEOUT);
                }
            }
            msg = rx.recv(), if output_open => match msg {
                Some((stream, bytes)) => {
                    lines += 1;
                    if log_error.is_none() {
                        if let Err(e) = log.write_all(&bytes).and_then(|()| log.write_all(b"\n")) {
                            log_error = Some(e);
                        }
                    }
                    let text = String::from_utf8_lossy(&bytes);
                    ctl.emit(stream, &text);
                    if tail.len() == TAIL_LINES {
                        tail.pop_front();
                    }
                    tail.push_back(text.into_owned());
                }
                None => output_open = false,
            },
            () = sleep_until(deadline), if running => {
                begin_stop(Stop::Timeout, &mut guard.tree, &mut stop, &mut kill_at);
            }
            _ = ticker.tick(), if running && ctl.has_cancel_flag() => {
                if ctl.is_cancelled() {
                    begin_stop(Stop::Cancel, &mut guard.tree, &mut stop, &mut kill_at);
                }
            }
            changed = watch_changed(&mut watch), if running => match changed {
                Ok(true) => begin_stop(Stop::Cancel, &mut guard.tree, &mut stop, &mut kill_at),
                Ok(false) => {}
                // The sender is gone: nobody can cancel through it any more.
                Err(()) => watch = None,
            },
            () = sleep_until(leak_at), if stop.is_none() => {
                tracing::warn!("{}: exited but left processes holding its output; stopping them", cmd.stage);
                begin_stop(Stop::Leak, &mut guard.tree, &mut stop, &mut kill_at);
            }
            () = sleep_until(kill_at) => {
                kill_at = None;
                abandon_at = Some(Instant::now() + ABANDON_AFTER_KILL);
                if let Err(e) = guard.tree.signal(Signal::Kill) {
                    tracing::warn!("{}: cannot run `kill` ({e}); killing pid {pid} only", cmd.stage);
                    let _ = child.start_kill();
                }
            }
            () = sleep_until(abandon_at) => {
                tracing::warn!("{}: output still open {ABANDON_AFTER_KILL:?} after SIGKILL; giving up on it", cmd.stage);
                break;
            }
        }
    }
    for reader in &readers {
        reader.abort();
    }
    // Whatever is left (a member that ignored SIGTERM and closed its
    // pipes, or one that outlived a successful leader) goes now.
    if guard.tree.any_alive() {
        if stop.is_none() {
            tracing::warn!("{}: exited but left processes running; killing them", cmd.stage);
        }
        if let Err(e) = guard.tree.signal(Signal::Kill) {
            tracing::warn!("{}: cannot run `kill` to clean up group {pid}: {e}", cmd.stage);
        }
    }
    guard.armed = false;
    if status.is_none() {
        // Abandoned after SIGKILL: reap the leader if it is gone by now.
        let _ = child.start_kill();
        status = tokio::time::timeout(Duration::from_millis(500), child.wait()).await.ok().and_then(Result::ok);
        wall_time = started.elapsed();
    }
    if let Err(e) = log.flush() {
        log_error.get_or_insert(e);
    }
    report.tail = tail.into_iter().collect();

    match (stop, status) {
        (Some(Stop::Timeout), _) => {
            Err(EngineError::TimedOut { timeout: cmd.timeout.unwrap_or_default(), report: Box::new(report) })
        }
        (Some(Stop::Cancel), _) => Err(EngineError::Cancelled { report: Box::new(report) }),
        (_, Some(st)) if !st.success() => Err(EngineError::Failed { status: st, report: Box::new(report) }),
        (_, Some(st)) => match log_error {
            Some(e) => Err(io_err("cannot write log file", &log_path, e)),
            None => Ok(RunOutcome { status: st, wall_time, log_path, pid, lines, command_line: report.command_line }),
        },
        (_, None) => {
            let e = std::io::Error::other("the program could not be reaped after SIGKILL");
            Err(io_err("lost track of the program; its log is", &log_path, e))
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
