//! LIGGGHTS deposits the second layer on the floor STL slmsim reconstructed
//! from the first: the file LIGGGHTS read is slmsim's, every particle rests
//! on it (none below, contact overlaps tiny, the bed settled).
//!
//! Runs only with LIGGGHTS installed; in CI (CI=true) a missing LIGGGHTS is
//! a failure.

use std::path::PathBuf;
use std::process::Command;

fn liggghts_or_skip() -> bool {
    if slmsim::engines::liggghts::liggghts_installed() {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("LIGGGHTS is required in CI (scripts/test.sh installs it)");
    }
    println!("skipping: LIGGGHTS not installed (apt-get install liggghts)");
    false
}

#[test]
fn liggghts_settles_the_second_layer_on_the_slmsim_surface() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/three-layers.toml");
    let text = std::fs::read_to_string(base).expect("scene");
    let text =
        text.replace("count = 3", "count = 2").replace("[physics]", "[backend]\ndeposit = \"liggghts\"\n\n[physics]");
    let scene = tmp.path().join("two-layers-liggghts.toml");
    std::fs::write(&scene, text).expect("scene");
    let out = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--json", "--out"])
        .arg(&out)
        .arg(&scene)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let d = &report["deposit"][1];
    assert_eq!(d["backend"], "liggghts");
    assert_eq!(d["layer"], 2);
    // LIGGGHTS read slmsim's floor STL, byte for byte.
    let ours = std::fs::read(out.join("layer-01/surface/floor.stl")).expect("floor.stl");
    let used = std::fs::read(out.join("layer-02/deposit/liggghts/floor.stl")).expect("LIGGGHTS' copy");
    assert_eq!(ours, used);
    let stl = slmsim::formats::stl::read_stl(out.join("layer-01/surface/floor.stl")).expect("parses");
    assert!(stl.triangles.len() > 1000);
    // The particles rest on it.
    assert_eq!(d["below_floor"], 0, "{d}");
    assert!(d["max_floor_overlap_rel"].as_f64().expect("overlap") < 0.01, "{d}");
    assert!(d["max_overlap_rel"].as_f64().expect("overlap") < 0.01, "{d}");
    assert!(d["max_speed_m_per_s"].as_f64().expect("speed") < 5.0e-3, "{d}");
    assert!(d["particles"].as_u64().expect("n") > 100, "{d}");
    // And the loop went on: the second layer melted and was measured.
    let csv = std::fs::read_to_string(out.join("layers.csv")).expect("layers.csv");
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
}
