//! The plan's memory against the machine's: `check` prints the
//! comparison, `run` refuses a plan that does not fit naming both numbers
//! and the override, and a run let through that cannot get its memory ends
//! in an error naming the stage and the size, not an abort or a backtrace.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tiny() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/tiny.toml")
}

/// The tiny track in a 2 x 1.5 x 0.5 mm box of 1 um cells: 1.5e9 cells, some
/// 80 GiB, more than the machines this runs on have.
fn huge(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(tiny()).expect("scene");
    let text = text
        .replace("size = [300.0e-6, 150.0e-6, 100.0e-6]", "size = [2.0e-3, 1.5e-3, 0.5e-3]")
        .replace("cell_size = 5.0e-6", "cell_size = 1.0e-6");
    assert!(text.contains("1.5e-3") && text.contains("1.0e-6"), "the tiny scene changed");
    let path = dir.join("huge.toml");
    std::fs::write(&path, text).expect("written");
    path
}

fn slmsim(args: &[&str]) -> Command {
    let mut c = common::slmsim();
    c.args(args);
    c
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

#[test]
fn check_compares_the_plan_with_the_memory_available() {
    let out = slmsim(&["check", "--json"]).arg(tiny()).output().expect("runs");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let m = &v["memory"];
    assert_eq!(m["needed_bytes"], v["plan"]["memory_bytes"]);
    let available = m["available_bytes"].as_f64().expect("Linux reports MemAvailable");
    assert!(available > 0.0 && m["fits"] == true, "{m}");
    let plain = slmsim(&["check"]).arg(tiny()).output().expect("runs");
    assert!(text(&plain).contains("available now"), "{}", text(&plain));
}

#[test]
fn a_plan_beyond_the_machine_is_refused_with_both_numbers_and_the_override() {
    let tmp = tempfile::tempdir().expect("tmp");
    let scene = huge(tmp.path());
    let check = slmsim(&["check"]).arg(&scene).output().expect("runs");
    assert!(check.status.success(), "{}", text(&check));
    assert!(text(&check).contains("does not fit"), "{}", text(&check));
    let out = tmp.path().join("run");
    let run = slmsim(&["run", "--out"]).arg(&out).arg(&scene).output().expect("runs");
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(err.contains("huge.toml") && err.contains("GiB") && err.contains("available"), "{err}");
    assert!(err.contains("--allow-oversubscribe"), "the override is not named: {err}");
    assert!(!out.join("manifest.json").exists(), "a refused run started");
}

#[test]
fn memory_that_cannot_be_had_is_an_error_naming_stage_and_size() {
    // Let the plan through, and cap the address space (as a container or a
    // batch system would): the fields cannot be allocated.
    let tmp = tempfile::tempdir().expect("tmp");
    let scene = huge(tmp.path());
    let out = tmp.path().join("run");
    let run = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 8000000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--allow-oversubscribe", "--max-estimate", "none", "--out"])
        .arg(&out)
        .arg(&scene)
        .env("SLMSIM_CACHE_DIR", common::cache_dir())
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("runs");
    let all = text(&run);
    assert_eq!(run.status.code(), Some(2), "{all}");
    assert!(all.contains("stage melt") && all.contains("cannot allocate") && all.contains("bytes"), "{all}");
    assert!(!all.contains("panicked") && !all.contains("backtrace"), "{all}");
}

#[test]
fn under_any_memory_limit_a_run_finishes_or_names_the_stage_and_the_size() {
    // Raise the address-space limit in 2 MB steps from where the binary can
    // barely start to where the tiny run finishes: every run that ends early
    // ends with exit 2 and a line naming what ran out (the worker threads,
    // the plan's fields, or a block inside a stage), never an abort, a
    // panic or a backtrace. Some of the limits fall inside a stage, past the
    // plan's up-front check (the allocator's own message).
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut in_stage, mut finished, mut started) = (0, false, false);
    for limit_kb in (8_000..400_000).step_by(2_000) {
        let out = tmp.path().join(format!("run-{limit_kb}"));
        let run = Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -v {limit_kb} && exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_slmsim"))
            .args(["run", "--out"])
            .arg(&out)
            .arg(tiny())
            .env("SLMSIM_CACHE_DIR", common::cache_dir())
            .env("RUST_BACKTRACE", "1")
            .output()
            .expect("sh runs");
        let all = text(&run);
        if run.status.success() {
            finished = true;
            break;
        }
        let loader = run.status.code() == Some(127) || all.contains("while loading shared libraries");
        if loader || (!started && all.trim().is_empty()) {
            // Below the first limit slmsim speaks at, the loader could not
            // map the binary or its stack.
            continue;
        }
        started = true;
        assert_eq!(run.status.code(), Some(2), "limit {limit_kb} kB: {all}");
        assert!(!all.contains("panicked") && !all.contains("backtrace"), "limit {limit_kb} kB: {all}");
        if all.contains("cannot start the worker threads") {
            continue;
        }
        assert!(all.contains("bytes"), "limit {limit_kb} kB: the size is not named: {all}");
        if all.contains("out of memory: could not allocate") {
            assert!(all.contains(", stage "), "limit {limit_kb} kB: the stage is not named: {all}");
            in_stage += 1;
        } else {
            assert!(all.contains("cannot allocate") || all.contains("available"), "limit {limit_kb} kB: {all}");
        }
    }
    assert!(finished, "the tiny run did not finish under 400 MB");
    assert!(in_stage > 0, "no limit fell inside a stage");
}
