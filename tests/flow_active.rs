//! The flow's active region ("model only what a scene requires"):
//! the reduced single-track scene run with the flow solved in the whole
//! domain and in the active region (the default) gives the same track.
//!
//! Tolerances: the flow at 8 um cells is sensitive to small perturbations.
//! Raising the initial temperature by 0.01 K, whole domain both times,
//! moved the largest pool length by 2.8 %, the peak temperature by 1.9 %,
//! the track width by 0.07 % and its depth by 0.05 % (and the largest speed
//! from 10.0 to 8.2 m/s, which is why it is not compared). The active
//! region (6-cell margin, 87 % of the cells on average in so small a box)
//! moved them by 6.4 %, 0.5 %, 0.15 % and 0.0 %. The bounds are about
//! twice what the perturbation alone does, the pool length's wider (it is
//! read from a 4 us history, and its tail is the temperature's). Metal and
//! energy are held to the same bounds as every flow run.

use std::path::PathBuf;
use std::process::Command;

fn run(dir: &std::path::Path, extra: &str) -> serde_json::Value {
    let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/single-track-flow-small.toml");
    let text = std::fs::read_to_string(&base).expect("scene") + extra;
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).expect("write scene");
    let out = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--json", "--out"])
        .arg(dir.join("run"))
        .arg(&scene)
        .output()
        .expect("runs");
    assert!(out.status.success(), "run failed: {}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON value");
    report["melt"][0].clone()
}

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64().unwrap_or_else(|| panic!("no number at {path:?} in {v}"))
}

#[test]
fn the_active_region_gives_the_whole_domain_track_for_less_work() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (whole_dir, active_dir) = (tmp.path().join("whole"), tmp.path().join("active"));
    std::fs::create_dir_all(&whole_dir).expect("dir");
    std::fs::create_dir_all(&active_dir).expect("dir");
    let whole = run(&whole_dir, "\n[flow]\nactive_region = false\n");
    let active = run(&active_dir, "");
    assert_eq!(num(&whole, &["flow", "region_fraction_mean"]), 1.0);
    let fraction = num(&active, &["flow", "region_fraction_mean"]);
    let rebuilds = num(&active, &["flow", "region_rebuilds"]);
    println!(
        "active region: {:.1} % of the cells on average, {rebuilds} rebuilds; wall {:.1} s against {:.1} s",
        100.0 * fraction,
        num(&active, &["wall_time_s"]),
        num(&whole, &["wall_time_s"])
    );
    assert!(fraction < 1.0 && fraction > 0.0, "region fraction {fraction}");
    assert!(rebuilds >= 2.0, "the region never followed the pool ({rebuilds} rebuilds)");
    for (key, tol) in [
        (&["melted_track_width_m"][..], 0.02),
        (&["melted_track_depth_m"][..], 0.02),
        (&["max_melt", "width_m"][..], 0.02),
        (&["max_melt", "depth_m"][..], 0.02),
        (&["max_melt", "length_m"][..], 0.12),
        (&["peak_temperature_k"][..], 0.03),
    ] {
        let (w, a) = (num(&whole, key), num(&active, key));
        let rel = (a - w) / w;
        println!("{key:?}: whole {w:.5e}, active {a:.5e}, {:+.2} %", 100.0 * rel);
        assert!(rel.abs() < tol, "{key:?} differs by {:.2} % (bound {} %)", 100.0 * rel, 100.0 * tol);
    }
    for m in [&whole, &active] {
        let balance = num(m, &["energy_balance_error"]);
        assert!(balance < 1e-8, "energy balance error {balance:e}");
    }
}
