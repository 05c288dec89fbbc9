//! Stopping a run: its process group and whatever else it started.
//!
//! Every program is started as the leader of a new process group
//! (`process_group(0)`), so the group id is the leader's pid and every
//! process it forks stays in the group unless it moves itself. Open MPI's
//! `mpirun` moves its ranks out: each rank leads its own group (seen
//! here with Open MPI 4.1.4). So the tree to stop is the group *plus* the
//! descendants of its members, found by walking `/proc/<pid>/stat` parent
//! links. The tree is snapshot when the first signal goes out, because a
//! rank whose `mpirun` died is re-parented and no longer looks like ours;
//! a snapshot entry is only signalled again while its pid still carries the
//! same start time, so a recycled pid is never hit.
//!
//! Signals are sent by running `kill -TERM -- -<pgid> <pid>...` (procps or
//! util-linux `kill`), because the crate has no libc binding; one `kill`
//! process costs about a millisecond. Zombies count as gone.

use std::process::{Command, Stdio};

/// A signal the runner sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Signal {
    /// Ask politely (mpirun forwards it to its ranks).
    Term,
    /// End it.
    Kill,
}

impl Signal {
    fn flag(self) -> &'static str {
        match self {
            Signal::Term => "-TERM",
            Signal::Kill => "-KILL",
        }
    }
}

/// One live process, as `/proc/<pid>/stat` shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Proc {
    pid: u32,
    ppid: u32,
    pgrp: u32,
    /// Start time in clock ticks since boot: with the pid, it names a
    /// process uniquely.
    start: u64,
}

/// Parses the text of `/proc/<pid>/stat`; `None` for zombies and dead
/// processes, or text that does not parse.
fn parse_stat(text: &str) -> Option<Proc> {
    let pid = text.split_whitespace().next()?.parse().ok()?;
    // The command name is in parentheses and may itself contain spaces
    // and parentheses; the fields after the last ')' are plain.
    let rest = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // fields[0] is field 3 of proc(5) (state), so field k is fields[k - 3].
    if matches!(*fields.first()?, "Z" | "X" | "x") {
        return None;
    }
    Some(Proc {
        pid,
        ppid: fields.get(1)?.parse().ok()?,
        pgrp: fields.get(2)?.parse().ok()?,
        start: fields.get(19)?.parse().ok()?,
    })
}

/// All live processes.
fn scan() -> Vec<Proc> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|entry| {
        let entry = entry.ok()?;
        let name = entry.file_name();
        let name = name.to_str()?;
        if !name.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        parse_stat(&std::fs::read_to_string(entry.path().join("stat")).ok()?)
    })
    .collect()
}

/// The processes one run started: its group and their descendants.
#[derive(Debug)]
pub(super) struct ProcessTree {
    pgid: u32,
    known: Vec<Proc>,
}

impl ProcessTree {
    /// The tree of the group led by `pgid`.
    pub(super) fn new(pgid: u32) -> Self {
        Self { pgid, known: Vec::new() }
    }

    /// The live members: processes in the group, snapshot entries that are
    /// still the same processes, and the descendants of either. Updates
    /// the snapshot.
    fn members(&mut self) -> Vec<Proc> {
        let all = scan();
        let mut members: Vec<Proc> =
            all.iter().copied().filter(|p| p.pgrp == self.pgid || self.known.contains(p)).collect();
        loop {
            let before = members.len();
            let children: Vec<Proc> = all
                .iter()
                .copied()
                .filter(|p| !members.contains(p) && members.iter().any(|m| m.pid == p.ppid))
                .collect();
            members.extend(children);
            if members.len() == before {
                break;
            }
        }
        for m in &members {
            if !self.known.contains(m) {
                self.known.push(*m);
            }
        }
        members
    }

    /// Whether any process of the tree is still alive.
    pub(super) fn any_alive(&mut self) -> bool {
        !self.members().is_empty()
    }

    /// Sends `signal` to the group and to every other live member; returns
    /// how many processes were alive to receive it (0: nothing was sent).
    ///
    /// Errs only when `kill` itself cannot be run.
    pub(super) fn signal(&mut self, signal: Signal) -> std::io::Result<usize> {
        let members = self.members();
        if members.is_empty() {
            return Ok(0);
        }
        let mut cmd = Command::new("kill");
        cmd.arg(signal.flag()).arg("--");
        // While a live process is in the group the group id cannot be
        // recycled, so signalling the whole group is safe.
        if members.iter().any(|m| m.pgrp == self.pgid) {
            cmd.arg(format!("-{}", self.pgid));
        }
        cmd.args(members.iter().filter(|m| m.pgrp != self.pgid).map(|m| m.pid.to_string()));
        // `kill` exits non-zero when one target has just exited; that is
        // the outcome wanted, so only a failure to run it counts.
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null()).status()?;
        Ok(members.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_lines_parse_even_with_odd_names() {
        let line = "1234 (odd ) name) S 1 1234 1234 0 -1 4194560 100 0 0 0 0 0 0 0 20 0 1 0 98765 1000 10";
        let p = parse_stat(line).unwrap();
        assert_eq!((p.pid, p.ppid, p.pgrp, p.start), (1234, 1, 1234, 98765));
        let zombie = "77 (sleep) Z 1 70 70 0 -1 4194560 100 0 0 0 0 0 0 0 20 0 1 0 555 0 0";
        assert!(parse_stat(zombie).is_none());
    }

    #[test]
    fn this_process_is_visible() {
        let me = std::process::id();
        assert!(scan().iter().any(|p| p.pid == me));
    }
}
