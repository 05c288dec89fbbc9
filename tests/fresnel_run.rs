//! `laser.absorption = "fresnel"` end to end on the tiny bare-plate track:
//! the rays land on a flat surface at near-normal incidence, so the traced
//! absorptance is the normal-incidence Fresnel value of the material's
//! index, the energy not absorbed is booked as escaped, and the run agrees
//! with the constant-absorptivity model at that same value.

mod common;

use slmsim::native::optics::{fresnel_absorptance, RefractiveIndex};
use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

/// Run `text` as a scene; the melt stage's result.json.
fn run(dir: &Path, name: &str, text: &str) -> serde_json::Value {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("scene written");
    let out = dir.join(name);
    let r = common::slmsim().args(["run", "--json", "--out"]).arg(&out).arg(&path).output().expect("runs");
    assert!(r.status.success(), "{name}: {}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(out.join("layer-01/melt/result.json")).expect("result.json");
    serde_json::from_str(&text).expect("JSON")
}

fn number(v: &serde_json::Value, path: &[&str]) -> f64 {
    path.iter().fold(v, |v, k| &v[*k]).as_f64().unwrap_or_else(|| panic!("no number at {path:?} in {v}"))
}

#[test]
fn a_flat_plate_absorbs_the_normal_incidence_fresnel_value_and_books_the_rest_as_escaped() {
    let tmp = tempfile::tempdir().expect("tmp");
    let base = std::fs::read_to_string(scene("tiny.toml")).expect("tiny scene");
    assert!(base.contains("absorptivity = 0.5") && base.contains("ti64-literature"), "the tiny scene changed");
    // The preset's index (Ordal et al. 1988, titanium at 1.07 um).
    let index = RefractiveIndex { n: 3.47, k: 3.32 };
    let a0 = fresnel_absorptance(index, 1.0);
    let traced = run(
        tmp.path(),
        "fresnel",
        &base.replace("absorptivity = 0.5", "absorptivity = 0.5\nabsorption = \"fresnel\"\nrays = 20000"),
    );
    let constant = run(tmp.path(), "constant", &base.replace("absorptivity = 0.5", &format!("absorptivity = {a0}")));
    let absorbed = number(&traced, &["ledger", "absorbed_j"]);
    let escaped = number(&traced, &["ledger", "escaped_j"]);
    assert!(absorbed > 0.0 && escaped > 0.0, "{traced}");
    // The rays of the caustic lean by less than lambda / (pi R0) = 0.011
    // rad; A(theta) - A(0) is of order theta^2 / 10 there: 2e-5 bounds it.
    let share = absorbed / (absorbed + escaped);
    assert!((share - a0).abs() < 2e-5 * a0, "absorbed share {share}, Fresnel A(0) {a0}");
    // The constant model at eta = A(0) absorbs the same energy: its
    // midpoint sum of a Gaussian 6 cells wide is exact to far below 1e-5.
    let same = number(&constant, &["ledger", "absorbed_j"]);
    assert!((absorbed - same).abs() < 1e-5 * same, "traced {absorbed} J, constant {same} J");
    assert_eq!(number(&constant, &["ledger", "escaped_j"]), 0.0);
    for r in [&traced, &constant] {
        assert!(number(r, &["energy_balance_error"]) < 1e-9, "{r}");
    }
    // The same heat in the same cells up to the rays' sampling: about 350
    // rays per cell and step under the beam's centre (5 % noise per step),
    // averaged over the ~170 steps the beam takes to pass a cell: 2 % of
    // the rise is five times that.
    let t0 = 393.15; // the scene's initial temperature (the default)
    let (pt, pc) = (number(&traced, &["peak_temperature_k"]), number(&constant, &["peak_temperature_k"]));
    assert!((pt - pc).abs() < 0.02 * (pc - t0), "peak T traced {pt} K, constant {pc} K");
}

#[test]
fn check_names_the_absorption_model_and_the_openfoam_backend_refuses_fresnel() {
    let tmp = tempfile::tempdir().expect("tmp");
    let base = std::fs::read_to_string(scene("tiny.toml")).expect("tiny scene");
    let fresnel = base.replace("absorptivity = 0.5", "absorptivity = 0.5\nabsorption = \"fresnel\"");
    let path = tmp.path().join("fresnel.toml");
    std::fs::write(&path, &fresnel).expect("written");
    let out = common::slmsim().arg("check").arg(&path).output().expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("absorption          fresnel: 20000 rays"), "{text}");
    let json = common::slmsim().args(["check", "--json"]).arg(&path).output().expect("runs");
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    assert_eq!(v["plan"]["absorption"], "fresnel", "{v}");
    let foam = tmp.path().join("foam.toml");
    std::fs::write(&foam, format!("{fresnel}\n[backend]\nmelt = \"openfoam\"\n")).expect("written");
    let json = common::slmsim().args(["check", "--json"]).arg(&foam).output().expect("runs");
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    assert_eq!(v["runnable"], false, "{v}");
    assert!(v["not_runnable_because"].as_str().is_some_and(|s| s.contains("laser.absorption")), "{v}");
}
