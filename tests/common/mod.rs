//! What several integration tests share: the binary with the suite's own
//! throughput cache, and waiting for a started run's first checkpoint.
#![allow(dead_code)] // each test crate uses its own part

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The tests share one measured throughput, apart from the user's own.
pub fn cache_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("slmsim-cache")
}

/// The slmsim binary, with the tests' throughput cache.
pub fn slmsim() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_slmsim"));
    c.env("SLMSIM_CACHE_DIR", cache_dir());
    c
}

/// Wait until `checkpoint` exists while `child` runs; panics (killing the
/// child) after `limit`, or when the child ends first.
pub fn wait_for_checkpoint(child: &mut Child, checkpoint: &Path, limit: Duration) {
    let start = Instant::now();
    while !checkpoint.exists() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("no checkpoint after {} s", limit.as_secs());
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("run ended before its first checkpoint: {status}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
