//! Recoating with the native DEM through `slmsim run`: a blade spreads a
//! dosed pile over the plate (tests/scenes/recoat-blade.toml). What the
//! spreading must give whatever the powder: every dosed particle is
//! accounted for (the bed, the overflow past the far end, the floor outside
//! the build area); nothing in the bed stands above the blade's edge; the
//! layer covers the whole build area; the bed has settled on the floor.
//! LIGGGHTS spreads the same pile with the same blade within 3 % in packing
//! and mean top height; it refuses a roller, naming the field.

mod common;

use serde_json::Value;
use std::path::Path;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .expect("json")
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no {key} in {v}"))
}

#[test]
fn a_blade_spreads_a_dosed_pile_into_a_layer_under_its_edge() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let o = common::slmsim()
        .args(["run", "--json", "--until", "alpha", "--out"])
        .arg(&out)
        .arg("tests/scenes/recoat-blade.toml")
        .output()
        .expect("slmsim runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.join("layer-01").join("deposit");
    let s = json(&dir.join("deposit.json"));
    let rc = &s["recoat"];
    eprintln!("{rc}");
    eprintln!("packing {}, mean top {} m", s["packing_fraction"], s["mean_top_height_m"]);

    // Accounting: counts exactly, volumes to round-off.
    let count = |k: &str| rc[k].as_u64().unwrap_or_else(|| panic!("no {k}"));
    let dosed = count("dosed_particles");
    let parts = count("bed_particles") + count("excess_particles") + count("outside_particles");
    assert_eq!(dosed, parts, "dosed {dosed}, accounted {parts}");
    let v_dosed = num(rc, "dosed_volume_m3");
    let v_parts = num(rc, "bed_volume_m3") + num(rc, "excess_volume_m3") + num(rc, "outside_volume_m3");
    assert!((v_parts - v_dosed).abs() <= 1e-12 * v_dosed, "volume dosed {v_dosed:e}, accounted {v_parts:e}");
    assert_eq!(s["particles"].as_u64(), Some(count("bed_particles")));

    // The bed under the edge: a particle passes under the blade only with
    // its top below the edge, up to the contact overlap (soft contacts
    // overlap by well under 1 % of a radius, `max_overlap_rel`), and
    // settling under gravity lifts nothing.
    let edge = num(rc, "edge_height_m");
    let bed = json(&dir.join("bed.json"));
    let centres = bed["centres"].as_array().expect("centres");
    let radii: Vec<f64> = bed["radii"].as_array().expect("radii").iter().map(|r| r.as_f64().expect("r")).collect();
    let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut quarters = [0usize; 4];
    let lx = 240.0e-6;
    for (c, r) in centres.iter().zip(&radii) {
        let (x, z) = (c[0].as_f64().expect("x"), c[2].as_f64().expect("z"));
        assert!(z + r <= edge + 0.01 * r_min, "a particle's top at {:e} m above the edge at {edge:e} m", z + r);
        assert!((0.0..lx).contains(&x), "bed particle outside the build area at x = {x:e}");
        quarters[((x / lx * 4.0) as usize).min(3)] += 1;
    }
    // Spread over the whole build area, the far end included.
    assert!(quarters.iter().all(|&q| q > 0), "particles per quarter of the build area along x: {quarters:?}");
    // Settled on the floor.
    assert!(num(&s, "max_speed_m_per_s") <= 2.0e-3, "{}", s["max_speed_m_per_s"]);
    assert_eq!(s["below_floor"].as_u64(), Some(0));
    assert!(num(&s, "max_floor_overlap_rel") < 0.01);
}

/// Native DEM and LIGGGHTS spread the same dosed pile with the same blade
/// (`slmsim compare deposit`): the issue's bounds, packing and mean top
/// height within 3 %, and on both sides every dosed particle accounted for.
/// Real LIGGGHTS runs; skipped with a reason outside CI when it is missing.
#[test]
fn native_and_liggghts_spread_the_same_pile_alike() {
    if !slmsim::engines::liggghts::liggghts_installed() {
        assert!(
            !std::env::var("CI").is_ok_and(|v| v == "true"),
            "LIGGGHTS is required in CI (scripts/test.sh installs it)"
        );
        eprintln!("skipped: LIGGGHTS is not installed");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("compare");
    let o = common::slmsim()
        .args(["compare", "deposit", "--json", "--out"])
        .arg(&out)
        .arg("tests/scenes/recoat-blade.toml")
        .output()
        .expect("slmsim runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Value = serde_json::from_slice(&o.stdout).expect("json rows");
    let (n, l) = (&rows[0], &rows[1]);
    assert_eq!((n["backend"].as_str(), l["backend"].as_str()), (Some("native"), Some("liggghts")));
    let rel = |k: &str| num(n, k) / num(l, k) - 1.0;
    eprintln!("packing {:+.2e}, top {:+.2e}", rel("packing_fraction"), rel("mean_top_height_m"));
    assert!(
        rel("packing_fraction").abs() < 0.03,
        "packing {} against {}",
        n["packing_fraction"],
        l["packing_fraction"]
    );
    assert!(rel("mean_top_height_m").abs() < 0.03, "top {} against {}", n["mean_top_height_m"], l["mean_top_height_m"]);
    for side in ["native", "liggghts"] {
        let s = json(&out.join(side).join("deposit.json"));
        let rc = &s["recoat"];
        let count = |k: &str| rc[k].as_u64().unwrap_or_else(|| panic!("{side}: no {k}"));
        assert_eq!(
            count("dosed_particles"),
            count("bed_particles") + count("excess_particles") + count("outside_particles"),
            "{side}: {rc}"
        );
        assert!(count("excess_particles") > 0, "{side}: nothing went over the far end: {rc}");
    }
}

#[test]
fn the_liggghts_backend_refuses_a_roller_naming_the_field() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string("tests/scenes/recoat-blade.toml")
        .expect("scene")
        .replace("kind = \"blade\"", "kind = \"roller\"")
        + "\n[backend]\ndeposit = \"liggghts\"\n";
    let scene = tmp.path().join("recoat-liggghts.toml");
    std::fs::write(&scene, text).expect("write");
    let o = common::slmsim()
        .args(["run", "--until", "deposit", "--out"])
        .arg(tmp.path().join("run"))
        .arg(&scene)
        .output()
        .expect("slmsim runs");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("deposit.recoater") && err.contains("recoat-liggghts.toml"), "{err}");
}

/// Two recoated layers through the layer loop (tests/scenes/recoat-two-layers.toml):
/// the second is spread over the first layer's STL. On each layer the dosed
/// particles are accounted for, none fell through the floor, none lies
/// below it, every top is under that layer's edge, and the layer table has
/// both layers' metrics.
#[test]
fn two_recoated_layers_run_through_the_layer_loop() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let o = common::slmsim()
        .args(["run", "--json", "--out"])
        .arg(&out)
        .arg("tests/scenes/recoat-two-layers.toml")
        .output()
        .expect("slmsim runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut edges = Vec::new();
    for layer in ["layer-01", "layer-02"] {
        let dir = out.join(layer).join("deposit");
        let s = json(&dir.join("deposit.json"));
        let rc = &s["recoat"];
        eprintln!("{layer}: {rc}");
        let count = |k: &str| rc[k].as_u64().unwrap_or_else(|| panic!("{layer}: no {k}"));
        assert_eq!(
            count("dosed_particles"),
            count("bed_particles") + count("excess_particles") + count("outside_particles"),
            "{layer}"
        );
        assert_eq!(count("fell_through_particles"), 0, "{layer}");
        assert_eq!(s["below_floor"].as_u64(), Some(0), "{layer}");
        assert!(count("bed_particles") > 0, "{layer}: empty layer");
        let edge = num(rc, "edge_height_m");
        let bed = json(&dir.join("bed.json"));
        let radii = bed["radii"].as_array().expect("radii");
        let r_min = radii.iter().map(|r| r.as_f64().expect("r")).fold(f64::INFINITY, f64::min);
        for (c, r) in bed["centres"].as_array().expect("centres").iter().zip(radii) {
            let top = c[2].as_f64().expect("z") + r.as_f64().expect("r");
            assert!(top <= edge + 0.01 * r_min, "{layer}: a top at {top:e} m above the edge {edge:e} m");
        }
        edges.push(edge);
    }
    // The fixed frame: the second edge one layer thickness (60 um) higher.
    assert!((edges[1] - edges[0] - 60.0e-6).abs() < 1e-12, "{edges:?}");
    let table = std::fs::read_to_string(out.join("layers.csv")).expect("layers.csv");
    assert_eq!(table.lines().count(), 3, "{table}");
}
