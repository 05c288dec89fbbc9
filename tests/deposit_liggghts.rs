//! Powder deposition with LIGGGHTS through `slmsim run`: a small bed
//! (about 300 particles, softened modulus) on the substrate plate and on a
//! bumpy STL floor, the second layer of a run on slmsim's own reconstructed
//! surface, template insertion, and a failing run that must quote
//! LIGGGHTS' own error line. Real LIGGGHTS runs; skipped (with a reason)
//! only outside CI when LIGGGHTS is not installed.

use serde_json::Value;
use slmsim::formats::liggghts::{last_snapshot, read_data};
use slmsim::formats::stl::StlMesh;
use slmsim::mesh::triangle::triangulate_height_field;
use std::path::{Path, PathBuf};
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

fn scene_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("scenes")
}

fn run(scene: &Path, out: &Path) -> std::process::Output {
    run_with(scene, out, &[])
}

fn run_with(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--json", "--out"])
        .arg(out)
        .args(extra)
        .arg(scene)
        .output()
        .expect("slmsim runs")
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .expect("json")
}

fn stage_summary(manifest: &Value, stage: &str) -> Value {
    manifest["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .find(|s| s["stage"] == stage)
        .unwrap_or_else(|| panic!("no {stage} stage in the manifest"))["summary"]
        .clone()
}

/// The checks every settled bed must pass; returns the deposit summary.
fn check_settled_bed(out: &Path) -> Value {
    let dep = out.join("layer-01").join("deposit");
    let summary = json(&dep.join("deposit.json"));
    let n = summary["particles"].as_u64().expect("particles") as usize;
    println!(
        "{} particles, {} steps, {:.1} s wall, packing {:.3}, top {:.2} um, coordination {:.2}, \
         max overlap {:.2e}, floor overlap {:.2e}, fastest {:.2e} m/s, KE {:.2e} J",
        n,
        summary["steps"],
        summary["wall_time_s"].as_f64().unwrap_or(0.0),
        summary["packing_fraction"].as_f64().unwrap_or(0.0),
        summary["mean_top_height_m"].as_f64().unwrap_or(0.0) * 1e6,
        summary["coordination_number"].as_f64().unwrap_or(0.0),
        summary["max_overlap_rel"].as_f64().unwrap_or(0.0),
        summary["max_floor_overlap_rel"].as_f64().unwrap_or(0.0),
        summary["max_speed_m_per_s"].as_f64().unwrap_or(0.0),
        summary["kinetic_energy_j"].as_f64().unwrap_or(0.0),
    );
    // The dump parsed back matches what was written: count and radii.
    let case = dep.join("liggghts");
    let written = read_data(case.join("particles.data")).expect("data file");
    let dumped = last_snapshot(case.join("final.dump")).expect("dump").particles().expect("particles");
    assert_eq!(dumped.len(), written.particles.len(), "particles lost");
    assert_eq!(n, written.particles.len());
    for (d, w) in dumped.iter().zip(&written.particles) {
        assert_eq!(d.id, w.id);
        assert!((d.radius / w.radius - 1.0).abs() < 1e-11, "id {}: radius {} vs {}", d.id, d.radius, w.radius);
    }
    // Settled: every particle slower than settle_speed, so the kinetic
    // energy is below that of the whole mass at that speed.
    let settle = 2.0e-3;
    let vmax = summary["max_speed_m_per_s"].as_f64().expect("vmax");
    assert!(vmax < settle, "fastest particle {vmax} m/s");
    let mass: f64 =
        written.particles.iter().map(|p| p.density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3)).sum();
    let ke = summary["kinetic_energy_j"].as_f64().expect("ke");
    assert!(ke < 0.5 * mass * settle * settle, "KE {ke} J");
    let max_dumped_speed = dumped
        .iter()
        .map(|p| (p.velocity[0].powi(2) + p.velocity[1].powi(2) + p.velocity[2].powi(2)).sqrt())
        .fold(0.0, f64::max);
    assert!(max_dumped_speed < settle, "dump: fastest {max_dumped_speed}");
    // Nothing below the floor, overlaps below 1 % of the radius.
    assert_eq!(summary["below_floor"], 0);
    assert!(summary["max_floor_overlap_rel"].as_f64().expect("floor overlap") < 0.01);
    assert!(summary["max_overlap_rel"].as_f64().expect("overlap") < 0.01);
    // The sizes still follow the requested log-normal (KS at 1 %).
    let ks = summary["size_ks_distance"].as_f64().expect("ks");
    assert!(ks < 1.628 / (n as f64).sqrt(), "KS distance {ks} for {n} particles");
    // Outputs people open.
    for f in [
        "particles.vtk",
        "particles.vtp",
        "bed.json",
        "packing.csv",
        "sizes.csv",
        "top_heights.csv",
        "size_histogram.png",
    ] {
        assert!(dep.join(f).is_file(), "{f} missing");
    }
    summary
}

/// The alpha stage holds the floor metal plus every particle's volume.
fn check_alpha_volume(out: &Path, expected_floor_m3: f64) {
    let manifest = json(&out.join("manifest.json"));
    let a = stage_summary(&manifest, "alpha");
    let floor = a["floor_metal_volume_m3"].as_f64().expect("floor volume");
    assert!((floor / expected_floor_m3 - 1.0).abs() < 1e-9, "floor metal {floor} vs {expected_floor_m3}");
    let p = &a["particles"];
    let particles = p["particle_volume_m3"].as_f64().expect("particle volume");
    let deposited = p["deposited_volume_m3"].as_f64().expect("deposited");
    let capped = p["capped_volume_m3"].as_f64().expect("capped");
    let clipped = p["clipped_volume_m3"].as_f64().expect("clipped");
    assert!(((deposited + capped + clipped) / particles - 1.0).abs() < 1e-9, "{p}");
    // Soft contacts overlap a little; the capped excess is that overlap, tiny.
    assert!(capped / particles < 1e-3, "capped {capped} of {particles}");
    let metal = a["metal_volume_m3"].as_f64().expect("metal");
    assert!(((metal - floor) / deposited - 1.0).abs() < 1e-9);
    assert!(out.join("layer-01").join("alpha").join("alpha.metal").is_file());
}

#[test]
fn a_bed_settles_on_the_plate_through_slmsim_run() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let o = run(&scene_dir().join("powder-plate.toml"), &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&o.stdout).expect("json report");
    assert_eq!(report["deposit"][0]["backend"], "liggghts");
    check_settled_bed(&out);
    // Plate at 40 um under a 300 x 200 um box (4 um cells cover it exactly).
    check_alpha_volume(&out, 300e-6 * 200e-6 * 40e-6);
    // A second run resumes: nothing is deposited again.
    let o = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["run", "--resume", "--json", "--out"])
        .arg(&out)
        .arg(scene_dir().join("powder-plate.toml"))
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again: Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(again["stages_skipped"].as_array().expect("list").iter().any(|s| s == "layer-01/deposit"), "{again}");
}

/// A bumpy floor (two bumps per side, 8 um high) written in micrometres.
fn bumpy_floor(lx: f64, ly: f64, shift_x: f64) -> (StlMesh, f64) {
    let (lx_um, ly_um) = (lx * 1e6, ly * 1e6);
    let h = |x: f64, y: f64| {
        40.0 + 4.0 * (x / lx_um * 2.0 * std::f64::consts::TAU).sin() * (y / ly_um * std::f64::consts::TAU).cos()
    };
    let mut tris = triangulate_height_field(lx_um, ly_um, 30, 20, h);
    // Exact volume under the triangles (projected area times mean height), m3.
    let volume: f64 = tris
        .iter()
        .map(|t| {
            let a = 0.5 * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]));
            a * (t[0][2] + t[1][2] + t[2][2]) / 3.0
        })
        .sum::<f64>()
        * 1e-18;
    for t in &mut tris {
        for v in t.iter_mut() {
            v[0] += shift_x;
        }
    }
    (StlMesh { name: "floor".into(), triangles: tris }, volume)
}

fn stl_scene(dir: &Path, mesh: &StlMesh) -> PathBuf {
    let mut f = std::fs::File::create(dir.join("floor.stl")).expect("stl");
    mesh.write_ascii(1.0, &mut f).expect("write stl");
    let text = std::fs::read_to_string(scene_dir().join("powder-plate.toml")).expect("scene");
    let text = text.replace("[deposit]\n", "[deposit]\nfloor = { stl = \"floor.stl\", scale = 1.0e-6 }\n");
    let path = dir.join("powder-stl.toml");
    std::fs::write(&path, text).expect("scene");
    path
}

#[test]
fn a_bed_settles_on_a_bumpy_stl_floor() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let (mesh, volume) = bumpy_floor(300e-6, 200e-6, 0.0);
    let scene = stl_scene(tmp.path(), &mesh);
    let out = tmp.path().join("run");
    // Deposit and alpha only: `--until alpha` leaves the melt out.
    let o = run_with(&scene, &out, &["--until", "alpha"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&o.stdout).expect("json report");
    assert_eq!(report["stages_run"], serde_json::json!(["layer-01/deposit", "layer-01/alpha"]));
    let s = check_settled_bed(&out);
    // The metal below the STL is the exact volume under its triangles.
    check_alpha_volume(&out, volume);
    assert!((s["metrics"]["mean_floor_height_m"].as_f64().expect("floor") - 40e-6).abs() < 1e-6);
}

#[test]
fn an_stl_outside_the_box_fails_quoting_liggghts() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let (mesh, _) = bumpy_floor(300e-6, 200e-6, 1000.0);
    let scene = stl_scene(tmp.path(), &mesh);
    let out = tmp.path().join("run");
    let o = run(&scene, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("layer 1, deposit (liggghts)"), "stage not named: {err}");
    assert!(err.contains("LIGGGHTS stopped: \"Mesh (id floor)"), "LIGGGHTS' error not quoted: {err}");
    // The logs are kept.
    assert!(out.join("layer-01/deposit/liggghts/log.liggghts").is_file());
}

/// The CI scene on a smaller box (about 170 particles) with extra `[deposit]` lines.
fn small_scene(dir: &Path, name: &str, deposit_lines: &str) -> PathBuf {
    let text = std::fs::read_to_string(scene_dir().join("powder-plate.toml")).expect("scene");
    let text = text
        .replace("size = [300.0e-6, 200.0e-6, 120.0e-6]", "size = [200.0e-6, 148.0e-6, 120.0e-6]")
        .replace("[deposit]\n", &format!("[deposit]\n{deposit_lines}"));
    let scene = dir.join(name);
    std::fs::write(&scene, text).expect("scene");
    scene
}

#[test]
fn template_insertion_inserts_the_sampled_number_of_particles() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let scene = small_scene(tmp.path(), "pack.toml", "insertion = \"pack\"\nsize_classes = 6\n");
    let out = tmp.path().join("run");
    let o = run(&scene, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dep = out.join("layer-01/deposit");
    let summary = json(&dep.join("deposit.json"));
    let cloud = std::fs::read_to_string(dep.join("liggghts/in.deposit")).expect("input");
    let asked: usize = cloud
        .split("particles_in_region ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("particles_in_region");
    assert_eq!(summary["particles"].as_u64(), Some(asked as u64));
    // Six size classes: the radii take at most six distinct values.
    let dumped = last_snapshot(dep.join("liggghts/final.dump")).expect("dump").particles().expect("particles");
    let mut radii: Vec<f64> = dumped.iter().map(|p| p.radius).collect();
    radii.sort_by(f64::total_cmp);
    radii.dedup_by(|a, b| (*a / *b - 1.0).abs() < 1e-9);
    assert!(radii.len() <= 6 && radii.len() >= 4, "{} distinct radii", radii.len());
    assert_eq!(summary["below_floor"], 0);
    assert!(summary["max_speed_m_per_s"].as_f64().expect("vmax") < 2.0e-3);
}

#[test]
fn mpi_run_with_epsd_rolling_settles_the_bed() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let scene = small_scene(tmp.path(), "mpi.toml", "processes = 2\nrolling_model = \"epsd\"\nrolling_damping = 0.3\n");
    let out = tmp.path().join("run");
    let o = run_with(&scene, &out, &["--until", "deposit"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = check_settled_bed(&out);
    assert_eq!(s["processes"], 2);
    let input = std::fs::read_to_string(out.join("layer-01/deposit/liggghts/in.deposit")).expect("input");
    assert!(input.contains("rolling_friction epsd") && input.contains("coefficientRollingViscousDamping"));
}

/// One 20 um particle falling from rest in still gas with a drag law:
/// LIGGGHTS' velocity after three relaxation times against the solution
/// of m dv/dt = -m g + F_drag(v) (closed form for Stokes, RK4 otherwise).
fn falling_particle(law: slmsim::scene::deposit::DragLaw) -> (f64, f64) {
    use slmsim::engines::liggghts::{run_case, Floor, LiggghtsCase, LiggghtsError};
    use slmsim::scene::deposit::{DepositSpec, DragSpec, Insertion};
    let tmp = tempfile::tempdir().expect("tmp");
    let (d, rho, mu, rho_g, g) = (20e-6f64, 4430.0, 2.2e-5, 1.6, 9.81);
    let tau = rho * d * d / (18.0 * mu);
    let dt = 1e-7;
    let contact = DepositSpec {
        young_modulus: 1e7,
        drag: Some(DragSpec { law, gas_velocity: [0.0; 3] }),
        ..DepositSpec::default()
    };
    let check_steps = (0.25 * tau / dt).round() as u64;
    let case = LiggghtsCase {
        stage: "drag check".into(),
        title: "one falling particle".into(),
        contact,
        density: rho,
        gas_density: rho_g,
        gas_viscosity: mu,
        lx: 200e-6,
        ly: 200e-6,
        zlo: 0.0,
        zhi: 2e-3,
        floor: Floor::Plate { z: 0.0 },
        insertion: Insertion::Exact,
        particles: slmsim::geometry::powder::Spheres { centres: vec![[1e-4, 1e-4, 1.9e-3]], radii: vec![0.5 * d] },
        cloud: [0.0, 2e-3],
        dt,
        check_steps,
        min_time: 1.0,
        max_time: 3.0 * tau,
        settle_speed: 1e-9,
        skin: 5e-6,
        seed: 1,
        processes: 1,
        blade: None,
    };
    let dir = tmp.path().join("case");
    slmsim::engines::liggghts::write_case(&dir, &case).expect("case");
    // It never settles (min_time is long): the run ends at max_time, keeping its dump.
    let t = match run_case(&dir, &case, Default::default(), None, |_| {}) {
        Err(LiggghtsError::NotSettled { time_s, .. }) => time_s,
        other => panic!("expected an unsettled end, got {other:?}"),
    };
    let p = &last_snapshot(dir.join("final.dump")).expect("dump").particles().expect("particle")[0];
    let m = rho * std::f64::consts::PI / 6.0 * d.powi(3);
    let accel = |v: f64| {
        let re = rho_g * v.abs() * d / mu;
        let f = match law {
            slmsim::scene::deposit::DragLaw::Stokes => 1.0,
            slmsim::scene::deposit::DragLaw::SchillerNaumann => 1.0 + 0.15 * re.powf(0.687),
        };
        -g - 3.0 * std::f64::consts::PI * mu * d * f * v / m
    };
    let n = 20_000;
    let h = t / n as f64;
    let mut v = 0.0;
    for _ in 0..n {
        let k1 = accel(v);
        let k2 = accel(v + 0.5 * h * k1);
        let k3 = accel(v + 0.5 * h * k2);
        let k4 = accel(v + h * k3);
        v += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    if law == slmsim::scene::deposit::DragLaw::Stokes {
        let exact = -g * tau * (1.0 - (-t / tau).exp());
        assert!((v / exact - 1.0).abs() < 1e-9, "RK4 {v} vs closed form {exact}");
    }
    (p.velocity[2], v)
}

#[test]
fn stokes_and_schiller_naumann_drag_match_the_equation_of_motion() {
    if !liggghts_or_skip() {
        return;
    }
    for law in [slmsim::scene::deposit::DragLaw::Stokes, slmsim::scene::deposit::DragLaw::SchillerNaumann] {
        let (liggghts, expected) = falling_particle(law);
        println!("{law:?}: LIGGGHTS v_z = {liggghts:.6e} m/s, equation of motion {expected:.6e} m/s");
        assert!((liggghts / expected - 1.0).abs() < 1e-4, "{law:?}: {liggghts} vs {expected}");
    }
}

#[test]
fn native_and_liggghts_agree_on_a_bumpy_stl_floor() {
    if !liggghts_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let (mesh, _) = bumpy_floor(300e-6, 200e-6, 0.0);
    let scene = stl_scene(tmp.path(), &mesh);
    let out = tmp.path().join("compare");
    let o = Command::new(env!("CARGO_BIN_EXE_slmsim"))
        .args(["compare", "deposit", "--json", "--out"])
        .arg(&out)
        .arg(&scene)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<Value> = serde_json::from_slice(&o.stdout).expect("json array");
    let f = |b: &str, k: &str| {
        rows.iter().find(|r| r["backend"] == b).and_then(|r| r[k].as_f64()).unwrap_or_else(|| panic!("{b} {k}"))
    };
    for (k, tol) in [("packing_fraction", 0.03), ("mean_top_height_m", 0.03), ("coordination_number", 0.10)] {
        let rel = f("native", k) / f("liggghts", k) - 1.0;
        println!(
            "STL floor {k}: native {:.5e}, liggghts {:.5e} ({:+.2} %)",
            f("native", k),
            f("liggghts", k),
            100.0 * rel
        );
        assert!(rel.abs() < tol, "{k} differs by {:.2} %", 100.0 * rel);
    }
    for b in ["native", "liggghts"] {
        let s = json(&out.join(b).join("deposit.json"));
        assert_eq!(s["below_floor"], 0, "{b}");
        assert!(s["max_floor_overlap_rel"].as_f64().expect("floor overlap") < 0.01, "{b}");
        assert!(s["max_speed_m_per_s"].as_f64().expect("vmax") < 2.0e-3, "{b}");
    }
}

/// LIGGGHTS deposits the second layer on the floor STL slmsim reconstructed
/// from the first: the file LIGGGHTS read is slmsim's, every particle rests
/// on it (none below, contact overlaps tiny, the bed settled).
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
