//! `slmsim status RUN_DIR`: a run stopped in its melt stage reports the
//! completed stages, the stage under way with the simulated time of its
//! checkpoint and the last history row, the time left and the interruption
//! from the log; once resumed to the end it reports `complete`.

mod common;

use common::{slmsim, wait_for_checkpoint};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn status(dir: &Path) -> serde_json::Value {
    let out = slmsim().args(["status", "--json"]).arg(dir).output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON value")
}

#[test]
fn status_of_an_interrupted_then_finished_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("long");
    // The estimate needs the throughput; measure it before the run starts.
    let check = slmsim().arg("check").arg(scene("long.toml")).output().expect("runs");
    assert!(check.status.success());
    let mut child = slmsim()
        .args(["run", "--out"])
        .arg(&out)
        .arg(scene("long.toml"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let checkpoint = out.join("layer-01/melt/checkpoint.bin");
    wait_for_checkpoint(&mut child, &checkpoint, Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(300));
    let sent = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill runs");
    assert!(sent.success());
    let _ = child.wait();
    assert!(!out.join("layer-01/melt/state.bin").exists(), "the run finished before the signal");

    let st = status(&out);
    assert_eq!(st["state"], "incomplete", "{st}");
    let done: Vec<&str> =
        st["stages_done"].as_array().expect("list").iter().filter_map(|s| s["stage"].as_str()).collect();
    assert_eq!(done, ["alpha"], "{st}");
    let u = &st["under_way"];
    assert_eq!(u["layer"], 1);
    assert_eq!(u["stage"], "melt");
    let t = u["simulated_time_s"].as_f64().expect("the checkpoint's time");
    let end = u["end_time_s"].as_f64().expect("end time");
    assert!(t > 0.0 && t < end, "{u}");
    assert!((u["fraction_done"].as_f64().expect("fraction") - t / end).abs() < 1e-12);
    let row = &u["last_history_row"];
    assert!(row["time_s"].as_f64().is_some_and(|r| r <= t) && row["peak_temperature_k"].as_f64().is_some(), "{row}");
    assert!(st["estimated_wall_time_left_s"].as_f64().is_some_and(|s| s > 0.0), "{st}");
    assert!(st["last_error"].as_str().is_some_and(|e| e.contains("interrupted")), "{st}");
    // The text form says the same.
    let text = slmsim().arg("status").arg(&out).output().expect("runs");
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("incomplete") && text.contains("next: layer 1 melt") && text.contains("checkpoint at t"),
        "{text}"
    );

    let resumed = slmsim().args(["run", "--resume", "--out"]).arg(&out).arg(scene("long.toml")).output().expect("runs");
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let st = status(&out);
    assert_eq!(st["state"], "complete", "{st}");
    assert!(st["under_way"].is_null());
    assert_eq!(st["estimated_wall_time_left_s"], 0.0);
    assert_eq!(st["stages_done"].as_array().map(Vec::len), Some(3));
}

#[test]
fn status_of_a_directory_that_is_no_run_names_what_is_missing() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = slmsim().arg("status").arg(tmp.path()).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("manifest.json") && err.contains("run directory"), "{err}");
}
