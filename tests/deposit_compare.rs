//! The native DEM against LIGGGHTS on the same ~300-particle bed (same
//! initial particles, contact parameters and time step): packing fraction
//! and mean top height within 3 %, coordination number within 10 %
//! (`slmsim compare deposit`). And the native backend through `slmsim run`.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("scenes").join(name)
}

#[test]
fn native_and_liggghts_agree_on_the_same_bed() {
    if !slmsim::engines::liggghts::liggghts_installed() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("LIGGGHTS is required in CI (scripts/test.sh installs it)");
        }
        println!("skipping: LIGGGHTS not installed (apt-get install liggghts)");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("compare");
    let o = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["compare", "deposit", "--json", "--out"])
        .arg(&out)
        .arg(scene("powder-plate.toml"))
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<Value> = serde_json::from_slice(&o.stdout).expect("json array");
    let by = |b: &str| rows.iter().find(|r| r["backend"] == b).unwrap_or_else(|| panic!("no {b} row")).clone();
    let (n, l) = (by("native"), by("liggghts"));
    for key in [
        "backend",
        "particles",
        "packing_fraction",
        "mean_top_height_m",
        "coordination_number",
        "wall_time_s",
        "particle_steps_per_s",
    ] {
        assert!(!n[key].is_null() && !l[key].is_null(), "key {key} missing");
    }
    assert_eq!(n["particles"], l["particles"]);
    let f = |r: &Value, k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    let rel = |k: &str| f(&n, k) / f(&l, k) - 1.0;
    println!(
        "packing {:.4} vs {:.4} ({:+.2} %), top {:.2} vs {:.2} um ({:+.2} %), coordination {:.3} vs {:.3} ({:+.2} %), \
         particle-steps/s {:.3e} vs {:.3e} ({:.2}x)",
        f(&n, "packing_fraction"),
        f(&l, "packing_fraction"),
        100.0 * rel("packing_fraction"),
        f(&n, "mean_top_height_m") * 1e6,
        f(&l, "mean_top_height_m") * 1e6,
        100.0 * rel("mean_top_height_m"),
        f(&n, "coordination_number"),
        f(&l, "coordination_number"),
        100.0 * rel("coordination_number"),
        f(&n, "particle_steps_per_s"),
        f(&l, "particle_steps_per_s"),
        f(&n, "particle_steps_per_s") / f(&l, "particle_steps_per_s"),
    );
    assert!(
        rel("packing_fraction").abs() < 0.03,
        "packing fraction differs by {:.2} %",
        100.0 * rel("packing_fraction")
    );
    assert!(rel("mean_top_height_m").abs() < 0.03, "top height differs by {:.2} %", 100.0 * rel("mean_top_height_m"));
    assert!(
        rel("coordination_number").abs() < 0.10,
        "coordination differs by {:.2} %",
        100.0 * rel("coordination_number")
    );
    assert!(out.join("packing_compare.png").is_file());
}

#[test]
fn the_native_backend_runs_the_whole_layer() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(scene("powder-plate.toml")).expect("scene");
    let text = text.replace("deposit = \"liggghts\"", "deposit = \"native\"");
    let path = tmp.path().join("powder-native.toml");
    std::fs::write(&path, text).expect("scene");
    let out = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--json", "--out"])
        .arg(&out)
        .arg(&path)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&o.stdout).expect("json");
    let d = &report["deposit"][0];
    assert_eq!(d["backend"], "native");
    assert_eq!(d["below_floor"], 0);
    assert!(d["max_speed_m_per_s"].as_f64().expect("vmax") < 2.0e-3);
    assert!(d["max_overlap_rel"].as_f64().expect("overlap") < 0.01);
    assert!(d["max_floor_overlap_rel"].as_f64().expect("floor overlap") < 0.01);
    assert_eq!(report["stages_run"].as_array().map(|a| a.len()), Some(4), "{report}");
    let bed: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("layer-01/deposit/bed.json")).expect("bed"))
            .expect("json");
    assert_eq!(bed["radii"].as_array().map(|a| a.len() as u64), d["particles"].as_u64());
}
