//! What a new user sees first: the README's main job
//! (`scenes/single-track.toml`) reports physical numbers. Its summary has
//! no NaN (a bare plate has no powder: "no powder" and "n/a", `null` in
//! JSON), and a run whose metal passes the boiling temperature with
//! `evaporation` off says so, naming the term to turn on.

use std::path::{Path, PathBuf};
use std::process::Command;

fn main_job() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/single-track.toml")
}

/// `slmsim run` of `scene` into `out`: (text stdout, JSON report).
fn run(scene: &Path, out: &Path) -> (String, serde_json::Value) {
    let text =
        Command::new(env!("CARGO_BIN_EXE_slmsim")).args(["run", "--out"]).arg(out).arg(scene).output().expect("runs");
    assert!(text.status.success(), "run failed: {}", String::from_utf8_lossy(&text.stderr));
    // The same run again, resumed (every stage complete), as JSON.
    let json = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--json", "--resume", "--out"])
        .arg(out)
        .arg(scene)
        .output()
        .expect("runs");
    assert!(json.status.success(), "resume failed: {}", String::from_utf8_lossy(&json.stderr));
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).expect("one JSON value");
    (String::from_utf8_lossy(&text.stdout).into_owned(), report)
}

fn result_json(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("layer-01/melt/result.json")).expect("result.json");
    serde_json::from_str(&text).expect("result.json is JSON")
}

#[test]
fn the_main_job_prints_no_nan_and_runs_the_physics_its_power_needs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("main");
    let (text, report) = run(&main_job(), &out);
    println!("{text}");
    assert!(!text.contains("NaN") && !text.contains("nan"), "the summary prints NaN:\n{text}");
    assert!(text.contains("no powder") && text.contains("relative density n/a"), "{text}");
    assert!(!text.contains("warning"), "the main job warns:\n{text}");
    let layer = &report["layers"][0];
    assert_eq!(layer["particles"], 0);
    assert!(layer["relative_density"].is_null() || layer["relative_density"].is_number());
    let melt = &report["melt"][0];
    assert_eq!(melt["warnings"], serde_json::json!([]), "{melt}");
    let result = result_json(&out);
    assert_eq!(result["warnings"], serde_json::json!([]));
    // Evaporation takes energy out: it is booked.
    let evaporated = melt["ledger"]["evaporated_j"].as_f64().expect("number");
    assert!(evaporated > 0.0, "nothing evaporated at 300 W: {evaporated}");
}

#[test]
fn metal_above_boiling_without_evaporation_is_named_once() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(main_job()).expect("scene");
    let without = text.replace(", \"evaporation\"]", "]");
    assert_ne!(without, text, "the main job names evaporation");
    let scene = tmp.path().join("no-evaporation.toml");
    std::fs::write(&scene, without).expect("write");
    let out = tmp.path().join("run");
    let (text, report) = run(&scene, &out);
    let melt = &report["melt"][0];
    let peak = melt["peak_temperature_k"].as_f64().expect("number");
    // Ti-6Al-4V boils at 3315 K (Mills 2002); 300 W without evaporation
    // drives the surface far above it.
    assert!(peak > 3315.0, "peak {peak} K");
    let warnings = melt["warnings"].as_array().expect("a list");
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    let w = warnings[0].as_str().expect("text");
    assert!(w.contains("boiling temperature 3315 K") && w.contains("\"evaporation\""), "{w}");
    assert_eq!(text.matches("warning:").count(), 1, "{text}");
    assert_eq!(result_json(&out)["warnings"].as_array().map(Vec::len), Some(1));
}
