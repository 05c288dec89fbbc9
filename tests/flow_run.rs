//! `slmsim run` with the full melting model: the reduced
//! single-track scene with flow produces a melt pool that moves, a
//! solidified track, a closed energy ledger and conserved metal, and a run
//! killed mid-way resumes (alpha, velocity and pressure from the checkpoint)
//! to the same final state, bit for bit.

mod common;

use slmsim::pipeline::artifacts::read_fields;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slmsim"))
}

fn scene() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/single-track-flow-small.toml")
}

fn field(path: &Path, name: &str) -> Vec<f64> {
    let (_, fields) = read_fields(path).expect("readable");
    fields.into_iter().find(|(n, _)| n == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no {name} in {path:?}"))
}

#[test]
fn flow_track_melts_moves_solidifies_and_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    let r = bin().args(["run", "--json", "--out"]).arg(&reference).arg(scene()).output().expect("runs");
    assert!(r.status.success(), "run failed: {}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON value");
    let melt = &report["melt"][0];
    let flow = &melt["flow"];
    let speed = flow["max_speed_m_s"].as_f64().expect("flow summary");
    let depth = melt["melted_track_depth_m"].as_f64().expect("number");
    let balance = melt["energy_balance_error"].as_f64().expect("number");
    println!(
        "flow track: max |U| {speed:.2} m/s, {} coupled steps, {:.1} pressure iterations/step, track {:.1} x {:.1} um, \
         peak T {:.0} K, balance {balance:.1e}, wall {:.1} s",
        flow["substeps"],
        flow["pressure_iterations_per_step"].as_f64().unwrap_or(f64::NAN),
        1e6 * melt["melted_track_width_m"].as_f64().unwrap_or(f64::NAN),
        1e6 * depth,
        melt["peak_temperature_k"].as_f64().unwrap_or(f64::NAN),
        melt["wall_time_s"].as_f64().unwrap_or(f64::NAN)
    );
    // Melt pools run at 0.1-10 m/s (Marangoni); more than 50 m/s would be an
    // instability, nothing would mean the flow was not solved.
    assert!(speed > 0.1 && speed < 50.0, "max speed {speed} m/s");
    assert!(depth > 2.0 * 8e-6, "the track is {depth} m deep");
    assert!(balance < 1e-8, "energy balance error {balance:e}");
    // Metal conserved from the alpha stage to the end of the melt stage,
    // but for what left as booked spatter (through the open top, or removed
    // as debris and molten strays).
    let a0: f64 = field(&reference.join("layer-01/alpha/alpha.bin"), "alpha").iter().sum();
    let a1: f64 = field(&reference.join("layer-01/melt/state.bin"), "alpha").iter().sum();
    let spatter = flow["metal_left_rel"].as_f64().expect("number");
    let change = (a1 - a0) / a0 + spatter;
    println!("metal: {:.3e} of the start left as spatter; unbooked change {change:.1e}", spatter);
    assert!(change.abs() < 1e-10, "metal volume changed by {change:e} relative beyond the booked spatter");
    let layer: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(reference.join("layer-01/surface/layer.json")).expect("layer.json"),
    )
    .expect("json");
    let width = layer["tracks"][0]["width_mean_m"].as_f64().expect("track width");
    assert!(width > 3.0 * 8e-6, "solidified track {width} m wide");
    // The end state's flow opens in meshio (an independent VTK reader).
    let vtk = reference.join("layer-01/melt/fields.vtk");
    let probe = Command::new("python3")
        .args([
            "-c",
            "import sys, meshio; m = meshio.read(sys.argv[1]); d = m.cell_data; \
             print(' '.join(sorted(d)), max(abs(x) for x in d['speed_m_s'][0].ravel()))",
        ])
        .arg(&vtk)
        .output()
        .expect("python3 runs");
    if probe.status.success() {
        let text = String::from_utf8_lossy(&probe.stdout);
        for name in ["velocity_x_m_s", "velocity_y_m_s", "velocity_z_m_s", "speed_m_s", "pressure_rgh_pa"] {
            assert!(text.contains(name), "{name} missing from fields.vtk: {text}");
        }
        println!("meshio reads fields.vtk: {}", text.trim());
    } else if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("meshio could not read {vtk:?}: {}", String::from_utf8_lossy(&probe.stderr));
    } else {
        println!("skipping the meshio check: {}", String::from_utf8_lossy(&probe.stderr).trim());
    }

    // Killed after its first checkpoint, resumed: the same final fields.
    let out = tmp.path().join("killed");
    let mut child = bin()
        .args(["run", "--out"])
        .arg(&out)
        .arg(scene())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let checkpoint = out.join("layer-01/melt/checkpoint.bin");
    common::wait_for_checkpoint(&mut child, &checkpoint, Duration::from_secs(300));
    std::thread::sleep(Duration::from_millis(200));
    let _ = child.kill();
    let _ = child.wait();
    assert!(!out.join("layer-01/melt/state.bin").exists(), "the run finished before the kill");
    let resumed = bin().args(["run", "--resume", "--out"]).arg(&out).arg(scene()).output().expect("runs");
    assert!(resumed.status.success(), "resume failed: {}", String::from_utf8_lossy(&resumed.stderr));
    for name in ["temperature", "alpha"] {
        let a = field(&reference.join("layer-01/melt/state.bin"), name);
        let b = field(&out.join("layer-01/melt/state.bin"), name);
        assert!(a == b, "{name} after the resume differs from the uninterrupted run");
    }
}

/// Evaporated metal leaves with flow on (tests/scenes/evaporating-flow.toml:
/// the reduced track at 250 W with evaporation, past boiling): the metal at
/// the end of the melt stage, the evaporated mass and the spatter add up to
/// the metal of the alpha stage to 1e-10 (the interface scheme conserves to
/// about 1e-12; the rest is the sum over the cells), every evaporating cell
/// found metal to leave from, the summary's `evaporated_metal_rel` is that
/// mass over the metal at the start, and the energy ledger, now booking the
/// enthalpy the vapour carried off, still closes.
#[test]
fn evaporated_metal_leaves_the_flow_and_the_books_balance() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/evaporating-flow.toml");
    let r = bin().args(["run", "--json", "--out"]).arg(&out).arg(&scene).output().expect("runs");
    assert!(r.status.success(), "run failed: {}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON value");
    let melt = &report["melt"][0];
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"));
    let l = &melt["ledger"];
    let (kg, unremoved) = (num(&l["evaporated_kg"]), num(&l["evaporation_unremoved_kg"]));
    let a0: f64 = field(&out.join("layer-01/alpha/alpha.bin"), "alpha").iter().sum();
    let a1: f64 = field(&out.join("layer-01/melt/state.bin"), "alpha").iter().sum();
    // The scene's preset (ti64-literature) and 8 um cells.
    let cell_kg = slmsim::material::TI64_LITERATURE.density * 8e-6f64.powi(3);
    let spatter = num(&melt["flow"]["metal_left_rel"]) * a0;
    let closure = (a1 + spatter + kg / cell_kg) / a0 - 1.0;
    let balance = num(&melt["energy_balance_error"]);
    println!(
        "evaporating track: peak {:.0} K, evaporated {kg:.4e} kg ({:.3} % of the metal), unremoved {unremoved:.1e} kg, \
         vapour enthalpy {:.3e} J beside {:.3e} J of vaporisation heat; metal closure {closure:.1e}, energy balance \
         {balance:.1e}",
        num(&melt["peak_temperature_k"]),
        100.0 * num(&melt["evaporated_metal_rel"]),
        num(&l["vapour_enthalpy_j"]),
        num(&l["evaporated_j"])
    );
    assert!(num(&melt["peak_temperature_k"]) > 3315.0, "the surface should pass boiling");
    assert!(kg > 0.0, "nothing evaporated");
    assert!(closure.abs() < 1e-10, "metal + evaporated + spatter differs from the start by {closure:e}");
    assert!(((kg / cell_kg) / a0 / num(&melt["evaporated_metal_rel"]) - 1.0).abs() < 1e-12);
    assert!(unremoved.abs() < 1e-9 * kg, "{unremoved:e} kg found no metal to leave from");
    assert!(num(&l["vapour_enthalpy_j"]) > 0.0);
    assert!(balance < 1e-8, "energy balance error {balance:e}");
    // The history carries the evaporated mass.
    let csv = std::fs::read_to_string(out.join("layer-01/melt/history.csv")).expect("history.csv");
    let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
    let col = header.iter().position(|c| *c == "evaporated_kg").expect("an evaporated_kg column");
    let last: f64 = csv.lines().last().expect("rows").split(',').nth(col).expect("value").parse().expect("number");
    // (The CSV holds 10 significant digits.)
    assert!(last > 0.0 && last <= kg * (1.0 + 1e-9), "history's last evaporated_kg {last:e} against {kg:e}");
}
