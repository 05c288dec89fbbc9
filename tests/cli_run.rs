//! `slmsim run` end to end: the run directory and its files, refusal to
//! overwrite, `--resume` skipping complete stages, and a run killed mid-way
//! (SIGTERM and SIGKILL) completing with `--resume` to the same final state,
//! bit for bit, as an uninterrupted run.

mod common;

use slmsim::pipeline::artifacts::read_fields;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slmsim"))
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn final_temperature(run: &Path) -> Vec<f64> {
    let (_, fields) = read_fields(&run.join("layer-01/melt/state.bin")).expect("state.bin");
    fields.into_iter().find(|(n, _)| n == "temperature").map(|(_, v)| v).expect("temperature field")
}

#[test]
fn run_writes_the_run_directory_and_resume_skips_complete_stages() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("tiny");
    let r = bin().args(["run", "--json", "--out"]).arg(&out).arg(scene("tiny.toml")).output().expect("runs");
    assert!(r.status.success(), "run failed: {}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON value");
    assert_eq!(report["stages_run"], serde_json::json!(["layer-01/alpha", "layer-01/melt", "layer-01/surface"]));
    let melt = &report["melt"][0];
    assert!(melt["energy_balance_error"].as_f64().expect("number") < 1e-8);
    assert!(melt["max_melt"]["depth_m"].as_f64().expect("number") > 0.0, "the tiny scene melts the substrate");
    for f in [
        "manifest.json",
        "scene.toml",
        "slmsim.log",
        "layer-01/alpha/alpha.bin",
        "layer-01/melt/history.csv",
        "layer-01/melt/fields.vtk",
        "layer-01/melt/fields_scan_end.vtk",
        "layer-01/melt/top.png",
        "layer-01/melt/section.png",
        "layer-01/melt/track_section.png",
        "layer-01/melt/pool.png",
        "layer-01/melt/result.json",
        "layer-01/melt/state.bin",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(!out.join("layer-01/melt/checkpoint.bin").exists(), "checkpoint left behind after completion");
    let png = std::fs::read(out.join("layer-01/melt/top.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // The CSV has the documented header and one row per history interval.
    let csv = std::fs::read_to_string(out.join("layer-01/melt/history.csv")).expect("csv");
    let header = csv.lines().next().expect("header");
    assert!(header.starts_with(
        "time_s,laser_x_m,laser_y_m,laser_power_w,peak_temperature_k,melt_length_m,melt_width_m,melt_depth_m"
    ));
    assert!(csv.lines().count() > 20);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("manifest")).expect("json");
    let stages = manifest["stages"].as_array().expect("stages");
    assert_eq!(stages.len(), 3);
    assert!(stages
        .iter()
        .all(|s| s["inputs_hash"].as_str().is_some_and(|h| h.len() == 64) && s["wall_time_s"].as_f64().is_some()));
    // Without --resume an existing run is not touched.
    let again = bin().args(["run", "--out"]).arg(&out).arg(scene("tiny.toml")).output().expect("runs");
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    // With --resume every stage is complete and skipped.
    let resumed =
        bin().args(["run", "--json", "--resume", "--out"]).arg(&out).arg(scene("tiny.toml")).output().expect("runs");
    assert!(resumed.status.success());
    let report: serde_json::Value = serde_json::from_slice(&resumed.stdout).expect("json");
    assert_eq!(report["stages_run"], serde_json::json!([]));
    assert_eq!(report["stages_skipped"], serde_json::json!(["layer-01/alpha", "layer-01/melt", "layer-01/surface"]));
}

/// Start a run, wait for its first checkpoint, deliver `signal`, then resume.
fn interrupted_then_resumed(signal: &str, out: &Path) -> Option<i32> {
    let mut child = bin()
        .args(["run", "--out"])
        .arg(out)
        .arg(scene("long.toml"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let checkpoint = out.join("layer-01/melt/checkpoint.bin");
    common::wait_for_checkpoint(&mut child, &checkpoint, Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(300));
    let pid = child.id().to_string();
    let sent = Command::new("kill").args([signal, &pid]).status().expect("kill runs");
    assert!(sent.success());
    let status = child.wait().expect("waits");
    assert!(
        !out.join("layer-01/melt/state.bin").exists(),
        "the run finished before the signal; make tests/scenes/long.toml longer"
    );
    let resumed = bin().args(["run", "--resume", "--out"]).arg(out).arg(scene("long.toml")).output().expect("runs");
    assert!(resumed.status.success(), "resume failed: {}", String::from_utf8_lossy(&resumed.stderr));
    let log = std::fs::read_to_string(out.join("slmsim.log")).expect("log");
    assert!(log.contains("resuming melt stage from step"), "the resumed run did not start from the checkpoint");
    status.code()
}

#[test]
fn killed_runs_resume_to_the_same_result() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    let r = bin().args(["run", "--out"]).arg(&reference).arg(scene("long.toml")).output().expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let expected = final_temperature(&reference);

    // SIGTERM: the handler writes a checkpoint and exits 130.
    let term = tmp.path().join("term");
    let code = interrupted_then_resumed("-TERM", &term);
    assert_eq!(code, Some(130), "SIGTERM should stop the run cleanly with exit code 130");
    assert_eq!(final_temperature(&term), expected, "resumed after SIGTERM differs from the uninterrupted run");

    // SIGKILL: nothing runs at the kill; the last periodic checkpoint is used.
    let kill = tmp.path().join("kill");
    let code = interrupted_then_resumed("-KILL", &kill);
    assert_eq!(code, None, "killed by a signal");
    assert_eq!(final_temperature(&kill), expected, "resumed after SIGKILL differs from the uninterrupted run");
    let csv_ref = std::fs::read_to_string(reference.join("layer-01/melt/history.csv")).expect("csv");
    let csv_kill = std::fs::read_to_string(kill.join("layer-01/melt/history.csv")).expect("csv");
    assert_eq!(csv_ref.lines().count(), csv_kill.lines().count(), "history rows lost or doubled across the kill");
}
