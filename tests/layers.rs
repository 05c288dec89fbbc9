//! The multi-layer loop end to end: three layers deposited (native DEM),
//! melted (native conduction with consolidation), reconstructed and
//! measured; `layers.csv` with one row per layer and track; metal carried
//! over exactly; SIGKILL at several points and `--resume` giving the same
//! final fields bit for bit; a damaged stage folder redone, not trusted.

use slmsim::pipeline::artifacts::read_fields;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slmsim"))
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn run(out: &Path, extra: &[&str]) -> serde_json::Value {
    run_scene("three-layers.toml", out, extra)
}

fn run_scene(name: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let r = bin().args(["run", "--json", "--out"]).arg(out).args(extra).arg(scene(name)).output().expect("runs");
    assert!(r.status.success(), "run failed: {}", String::from_utf8_lossy(&r.stderr));
    serde_json::from_slice(&r.stdout).expect("one JSON value")
}

fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("manifest")).expect("json")
}

fn stage<'a>(m: &'a serde_json::Value, layer: u64, name: &str) -> &'a serde_json::Value {
    m["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .find(|s| s["layer"] == layer && s["stage"] == name)
        .unwrap_or_else(|| panic!("no record of layer {layer} {name}"))
}

/// Layer `layer`'s alpha stage holds the previous layer's end metal as its
/// floor (1e-12) and that floor plus its particles, less what was capped
/// at alpha = 1 or clipped at the box (1e-9).
fn assert_metal_carried(reference: &Path, m: &serde_json::Value, layer: u64) {
    let a = &stage(m, layer, "alpha")["summary"];
    let floor = a["floor_metal_volume_m3"].as_f64().expect("floor metal");
    let total = a["metal_volume_m3"].as_f64().expect("metal");
    let p = &a["particles"];
    let spheres = p["particle_volume_m3"].as_f64().expect("sphere volume");
    let lost = p["capped_volume_m3"].as_f64().expect("capped") + p["clipped_volume_m3"].as_f64().expect("clipped");
    let state = reference.join(format!("layer-{:02}/surface/state.bin", layer - 1));
    let (header, prev) = read_fields(&state).expect("state");
    let prev_alpha = &prev.iter().find(|(n, _)| n == "alpha").expect("alpha").1;
    let h = header["grid"]["cell_size"].as_f64().expect("cell size");
    let prev_metal: f64 = prev_alpha.iter().sum::<f64>() * h.powi(3);
    assert!((floor - prev_metal).abs() < 1e-12 * prev_metal, "layer {layer}: floor {floor} vs carried {prev_metal}");
    let want = floor + spheres - lost;
    assert!((total - want).abs() < 1e-9 * total, "layer {layer}: metal {total} vs {want}");
}

/// Start `name` into `killed` (resuming once it holds a manifest) and
/// SIGKILL it at each fraction of the uninterrupted run's `wall` time;
/// at least one start must still be running when its kill comes.
fn kill_at(killed: &Path, name: &str, wall: f64, fractions: &[f64]) {
    let mut kills = 0;
    for fraction in fractions {
        let mut cmd = bin();
        cmd.args(["run", "--out"]).arg(killed);
        if killed.join("manifest.json").exists() {
            cmd.arg("--resume");
        }
        let mut child = cmd.arg(scene(name)).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("spawns");
        std::thread::sleep(Duration::from_secs_f64(fraction * wall));
        if child.try_wait().expect("wait").is_none() {
            let pid = child.id().to_string();
            assert!(Command::new("kill").args(["-KILL", &pid]).status().expect("kill").success());
            kills += 1;
        }
        let _ = child.wait();
    }
    assert!(kills >= 1, "the run finished before the kills; the test needs a longer scene");
}

#[test]
fn three_layers_run_end_to_end_and_resume_after_sigkill_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    let t0 = Instant::now();
    let report = run(&reference, &[]);
    let wall = t0.elapsed().as_secs_f64();
    eprintln!("three-layer run: {wall:.1} s");
    let stages: Vec<&str> = report["stages_run"].as_array().expect("list").iter().filter_map(|s| s.as_str()).collect();
    assert_eq!(stages.len(), 12, "{stages:?}");
    // One row per layer and track.
    let csv = std::fs::read_to_string(reference.join("layers.csv")).expect("layers.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(&header[..4], &["layer", "track", "hatch_angle_deg", "track_width_m"]);
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 6, "{csv}");
    for (n, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (n / 2 + 1) as f64, "layer column");
        assert_eq!(r[1], (n % 2 + 1) as f64, "track column");
    }
    // Hatch rotated by 67 degrees per layer.
    let angle = |layer: usize| rows[2 * layer][2];
    for l in 1..3 {
        let d = (angle(l) - angle(l - 1)).rem_euclid(360.0);
        assert!((d - 67.0).abs() < 1e-6 || (d - 247.0).abs() < 1e-6, "hatch {} -> {}", angle(l - 1), angle(l));
    }
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    for r in &rows {
        let width = r[col("track_width_m")];
        assert!(width > 20e-6 && width < 200e-6, "track width {width}");
        let density = r[col("relative_density")];
        assert!(density > 0.5 && density <= 1.0 + 1e-9, "relative density {density}");
    }
    // Each layer's outputs exist; the surface STL parses and is a clean sheet.
    for layer in 1..=3 {
        let dir = reference.join(format!("layer-{layer:02}/surface"));
        for f in
            ["surface.stl", "floor.stl", "state.bin", "layer.json", "height_map.csv", "height_map.png", "tracks.csv"]
        {
            assert!(dir.join(f).is_file(), "layer {layer}: {f} missing");
        }
        let stl = slmsim::formats::stl::read_stl(dir.join("surface.stl")).expect("stl");
        assert!(stl.triangles.len() > 1000);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("layer.json")).expect("json")).expect("json");
        assert_eq!(summary["surface_open_edges_inside"], 0, "layer {layer}: surface not clean");
        assert!(summary["particles"].as_u64().expect("n") > 20);
    }
    // Metal is carried over exactly: layer n's alpha holds the previous
    // layer's solid plus its particles (less what was capped at alpha = 1).
    let m = manifest(&reference);
    for layer in 2..=3u64 {
        assert_metal_carried(&reference, &m, layer);
    }

    // Kill the run with SIGKILL at several points, resume each time, and
    // compare the final state bit for bit.
    let killed = tmp.path().join("killed");
    let final_state = |out: &Path| std::fs::read(out.join("layer-03/surface/state.bin")).expect("final state");
    kill_at(&killed, "three-layers.toml", wall, &[0.25, 0.6]);
    let resumed = run(&killed, &["--resume"]);
    assert!(!resumed["stages_skipped"].as_array().expect("list").is_empty(), "nothing was kept across the kills");
    assert_eq!(
        final_state(&killed),
        final_state(&reference),
        "resumed after SIGKILL differs from the uninterrupted run"
    );
    assert_eq!(
        std::fs::read_to_string(killed.join("layers.csv")).expect("csv"),
        csv,
        "layers.csv differs after kills and resume"
    );

    // A damaged stage folder is detected and redone, not trusted.
    let melt_state = killed.join("layer-02/melt/state.bin");
    let bytes = std::fs::read(&melt_state).expect("state");
    std::fs::write(&melt_state, &bytes[..bytes.len() / 2]).expect("truncate");
    let redone = run(&killed, &["--resume"]);
    let ran: Vec<&str> = redone["stages_run"].as_array().expect("list").iter().filter_map(|s| s.as_str()).collect();
    assert_eq!(ran, ["layer-02/melt"], "only the damaged stage is redone (its product is identical)");
    assert_eq!(std::fs::read(&melt_state).expect("state"), bytes, "the redone melt stage differs");
    assert_eq!(final_state(&killed), final_state(&reference));
}

fn field(path: &Path, name: &str) -> Vec<f64> {
    let (_, fields) = read_fields(path).expect("readable");
    fields.into_iter().find(|(n, _)| n == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no {name} in {path:?}"))
}

/// Two layers with the full melting model: the second layer's powder
/// lands on the first layer's flowed and frozen track, its pool melts back
/// into it, the metal is booked through both layers (spatter and vapour
/// included) and a run killed inside either melt stage resumes to the same
/// bits.
#[test]
fn two_layers_with_flow_run_end_to_end_and_resume_after_sigkill_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    let t0 = Instant::now();
    let report = run_scene("two-layers-flow.toml", &reference, &[]);
    let wall = t0.elapsed().as_secs_f64();
    let stages = report["stages_run"].as_array().expect("list");
    assert_eq!(stages.len(), 8, "{stages:?}");
    let m = manifest(&reference);
    let cell = 8e-6f64;
    let cell_kg = slmsim::material::TI64_LITERATURE.density * cell.powi(3);
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"));
    let layers: Vec<serde_json::Value> = (1..=2)
        .map(|l| {
            let path = reference.join(format!("layer-{l:02}/surface/layer.json"));
            serde_json::from_str(&std::fs::read_to_string(path).expect("layer.json")).expect("json")
        })
        .collect();
    for layer in 1..=2u64 {
        let melt = &stage(&m, layer, "melt")["summary"];
        let flow = &melt["flow"];
        assert!(flow.is_object(), "layer {layer}: the melt stage did not run the flow");
        let speed = num(&flow["max_speed_m_s"]);
        assert!(speed > 0.1 && speed < 300.0, "layer {layer}: max speed {speed} m/s");
        assert!(num(&melt["energy_balance_error"]) < 1e-8, "layer {layer}: energy balance");
        // Metal from this layer's alpha stage to the end of its melt, less
        // the booked spatter and vapour.
        let dir = reference.join(format!("layer-{layer:02}"));
        let a0: f64 = field(&dir.join("alpha/alpha.bin"), "alpha").iter().sum();
        let a1: f64 = field(&dir.join("melt/state.bin"), "alpha").iter().sum();
        let spatter = num(&flow["metal_left_rel"]) * a0;
        let vapour = num(&melt["ledger"]["evaporated_kg"]) / cell_kg;
        let closure = (a1 + spatter + vapour) / a0 - 1.0;
        assert!(closure.abs() < 1e-10, "layer {layer}: metal closure {closure:e}");
        eprintln!(
            "layer {layer}: max |U| {speed:.2} m/s, peak {:.0} K, track {:.1} um wide, {:.1} um deep, spatter {:.2e}, \
             vapour {:.2e} of the metal, liquid left {:.2} cells",
            num(&melt["peak_temperature_k"]),
            1e6 * num(&layers[layer as usize - 1]["tracks"][0]["width_mean_m"]),
            1e6 * num(&layers[layer as usize - 1]["tracks"][0]["depth_m"]),
            spatter / a0,
            vapour / a0,
            num(&layers[layer as usize - 1]["liquid_metal_m3"]) / cell.powi(3)
        );
    }
    // The first layer froze under the flow before its surface was taken:
    // the second layer's powder lands on a solid track.
    let liquid = num(&layers[0]["liquid_metal_m3"]);
    assert!(liquid < 1e-3 * cell.powi(3), "layer 1 handed over {liquid:e} m3 of liquid metal");
    // The second layer's floor is the first layer's end state, exactly,
    // and its metal that floor plus the new particles.
    assert_metal_carried(&reference, &m, 2);
    // The second track is turned by 90 degrees and melts back into the first
    // layer (its pool reaches more than a cell below the surface it was
    // deposited on): the layers bond.
    let d = (num(&layers[1]["hatch_angle_deg"]) - num(&layers[0]["hatch_angle_deg"])).rem_euclid(360.0);
    assert!((d - 90.0).abs() < 1e-9, "hatch turned by {d}");
    let depth = num(&layers[1]["tracks"][0]["depth_m"]);
    assert!(depth > cell, "layer 2 melted {depth:e} m into layer 1");

    // SIGKILL inside the first and inside the second melt stage, resume.
    let killed = tmp.path().join("killed");
    let final_state = |out: &Path| std::fs::read(out.join("layer-02/surface/state.bin")).expect("final state");
    kill_at(&killed, "two-layers-flow.toml", wall, &[0.2, 0.7]);
    let resumed = run_scene("two-layers-flow.toml", &killed, &["--resume"]);
    assert!(!resumed["stages_skipped"].as_array().expect("list").is_empty(), "nothing was kept across the kills");
    assert_eq!(final_state(&killed), final_state(&reference), "resumed after SIGKILL differs");
    for f in ["layers.csv", "layer-02/melt/state.bin"] {
        assert_eq!(
            std::fs::read(killed.join(f)).expect("killed"),
            std::fs::read(reference.join(f)).expect("reference"),
            "{f} differs after kills and resume"
        );
    }
}

/// The platform frame: the box moves with the recoater, so after layer 1 the
/// fields shift down by one layer thickness (the bottom slab's metal is
/// booked as leaving), the second layer's surface sits near the first
/// one's instead of a layer higher, and the metal carried over is exactly
/// the shifted solid.
#[test]
fn the_platform_frame_shifts_the_build_down_one_layer() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(scene("three-layers.toml")).expect("scene");
    let text = text.replace("count = 3", "count = 2\nframe = \"platform\"");
    let path = tmp.path().join("platform.toml");
    std::fs::write(&path, text).expect("scene");
    let out = tmp.path().join("run");
    let r = bin().args(["run", "--json", "--out"]).arg(&out).arg(&path).output().expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).expect("json");
    let l1 = &report["layers"][0];
    let l2 = &report["layers"][1];
    let h: f64 = 5.0e-6;
    let (nx, ny, t) = (48.0, 32.0, 30.0e-6);
    // Layer 1's bottom 6 planes were solid substrate: exactly that metal left.
    let left = l1["metal_left_domain_m3"].as_f64().expect("left");
    let slab = nx * ny * h * h * t;
    assert!((left - slab).abs() < 1e-12 * slab, "metal left {left} vs the bottom slab {slab}");
    assert_eq!(l2["metal_left_domain_m3"], 0.0, "the last layer is not shifted");
    // The second layer was deposited on the shifted surface: it starts one
    // layer thickness below where layer 1's surface ended.
    let top1 = l1["roughness_box"]["mean_height_m"].as_f64().expect("h1");
    let prev2 = l2["previous_surface_height_m"].as_f64().expect("h2");
    assert!((top1 - t - prev2).abs() < 0.5 * h, "layer 2 starts at {prev2}, layer 1 ended at {top1}");
    let top2 = l2["roughness_box"]["mean_height_m"].as_f64().expect("h2");
    assert!((top2 - top1).abs() < t, "the surface stays in the box: {top1} -> {top2}");
    // The alpha of layer 2 holds the shifted solid exactly.
    let m = manifest(&out);
    let a = &stage(&m, 2, "alpha")["summary"];
    let (header, fields) = read_fields(&out.join("layer-01/surface/state.bin")).expect("state");
    let alpha = &fields.iter().find(|(n, _)| n == "alpha").expect("alpha").1;
    let cell = header["grid"]["cell_size"].as_f64().expect("h");
    let carried: f64 = alpha.iter().sum::<f64>() * cell.powi(3);
    let floor = a["floor_metal_volume_m3"].as_f64().expect("floor");
    assert!((floor - carried).abs() < 1e-12 * carried);
}
