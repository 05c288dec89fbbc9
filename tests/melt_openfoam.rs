//! The melt stage on stock OpenFOAM (icoReactingMultiphaseInterFoam
//! with laserDTRM) against the native solver on a small bare-plate single
//! track (`scenes/compare-melt-small.toml`: 28 x 20 x 12 cells of 8 um, 96 um
//! of track, conduction + latent heat + flow + sigma(T) + Darcy).
//!
//! Tolerance on the melt-pool width and depth: 15 %. What still differs
//! (see `engines::openfoam::melt::case`): the reference absorbs about 5 %
//! less energy (its rays cover a disc of 1.5 R0 and miss where the disc
//! leaves the box); for a conduction-dominated pool width and depth go
//! roughly with the square root of the absorbed energy (Rosenthal), about
//! 3 %. Lee melting at T_l against the native mushy zone of 50 K shifts the
//! T_l isotherm by a fraction of a cell (8 um on a ~40 um depth is 20 %
//! per cell, the isotherm is interpolated inside the cell). The solid's
//! power-law C(T), k(T) fits deviate by up to a few % from the quadratics.
//! Together well under 15 %; a larger gap is a real disagreement.
//! The reference's metal mass must change by less than 0.5 % (closed lid).

use slmsim::engines::openfoam::env::openfoam_installed;
use slmsim::engines::openfoam::melt::{self, MeltCase, RunSettings};
use slmsim::scene::Scene;
use slmsim::studies::compare_melt::compare_melt;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

fn have_openfoam() -> bool {
    if openfoam_installed() {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("OpenFOAM is required in CI (scripts/test.sh installs it)");
    }
    println!("skipping: OpenFOAM not installed (apt-get install openfoam)");
    false
}

fn scene() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/compare-melt-small.toml")).expect("scene")
}

#[test]
fn reference_and_native_pools_agree_on_a_bare_plate_track() {
    if !have_openfoam() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let t0 = Instant::now();
    let c = compare_melt(&scene(), tmp.path(), &AtomicBool::new(false)).unwrap_or_else(|e| panic!("{e}"));
    let [native, foam] = c.rows.as_slice() else { panic!("two rows expected") };
    for r in [native, foam] {
        println!(
            "{:<9} L {:.1} um W {:.1} um D {:.1} um Tmax {:.0} K mass {:.2e} E {:.3e} J wall {:.2} s {:.3e} cell-steps/s",
            r.backend,
            r.melt_length_m * 1e6,
            r.melt_width_m * 1e6,
            r.melt_depth_m * 1e6,
            r.peak_temperature_k,
            r.metal_mass_change_rel,
            r.energy_absorbed_j,
            r.wall_time_s,
            r.cell_steps_per_s
        );
    }
    println!("total {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(foam.backend, "openfoam");
    assert_eq!(native.steps, foam.steps, "same time step, same number of steps");
    // A pool that is there, not clipped by the box (width < box width).
    assert!(native.melt_depth_m > 2.0 * 8e-6 && native.melt_width_m < 150e-6, "{native:?}");
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(
        rel(foam.melt_width_m, native.melt_width_m) < 0.15,
        "width {} vs {}",
        foam.melt_width_m,
        native.melt_width_m
    );
    assert!(
        rel(foam.melt_depth_m, native.melt_depth_m) < 0.15,
        "depth {} vs {}",
        foam.melt_depth_m,
        native.melt_depth_m
    );
    assert!(foam.metal_mass_change_rel.abs() < 5e-3, "reference metal mass change {}", foam.metal_mass_change_rel);
    // The energy books: both absorb most of eta P t (75 W x 76.8 us).
    let input = 0.5 * 150.0 * 96e-6 / 1.25;
    for r in [native, foam] {
        assert!(
            r.energy_absorbed_j > 0.85 * input && r.energy_absorbed_j <= 1.001 * input,
            "{}: {}",
            r.backend,
            r.energy_absorbed_j
        );
    }
    for f in &c.files {
        assert!(f.is_file(), "{} missing", f.display());
    }
}

#[test]
fn a_far_too_large_time_step_is_reported_as_divergence() {
    if !have_openfoam() {
        return;
    }
    let s = scene();
    let plan = slmsim::pipeline::plan::Plan::new(&s).expect("plan");
    let g = plan.grid;
    let metal = slmsim::geometry::substrate_alpha(&g, s.spec.domain.substrate_thickness);
    // 1e-5 s: 30x the native step, the beam crosses 12 um per step.
    let case = MeltCase::from_scene(&s, g, metal, &s.scan_for_layer(0), 1e-5, 1e-4);
    let tmp = tempfile::tempdir().expect("tmp");
    let err = melt::run_case(&case, tmp.path(), &RunSettings::default()).expect_err("a far too large step must fail");
    let msg = err.to_string();
    println!("{msg}");
    assert!(err.is_divergence(), "{msg}");
    assert!(msg.contains("diverged") && msg.contains("last lines of the log"), "{msg}");
}

#[test]
fn the_pipeline_runs_its_melt_stage_on_openfoam() {
    if !have_openfoam() {
        return;
    }
    let mut s = scene();
    s.spec.backend.melt = slmsim::scene::schema::MeltBackend::Openfoam;
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let cancel = AtomicBool::new(false);
    let mut seen = 0u64;
    let mut progress = |_: u32, p: slmsim::pipeline::melt::StepProgress| seen = seen.max(p.step);
    let report = slmsim::pipeline::run_scene(
        &s,
        slmsim::pipeline::RunOptions {
            out: out.clone(),
            resume: false,
            cancel: &cancel,
            progress: &mut progress,
            deposit_bar: None,
            until: None,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let plan = slmsim::pipeline::plan::Plan::new(&s).expect("plan");
    let m = &report.melt[0];
    println!("pipeline on OpenFOAM: {} steps, melt pool {:?}, {:.1} s", m.steps, m.max_melt, m.wall_time_s);
    assert_eq!(m.steps, plan.steps);
    assert_eq!(seen, plan.steps);
    assert!(m.max_melt.depth_m > 2.0 * 8e-6 && m.max_melt.width_m > 50e-6, "{:?}", m.max_melt);
    assert!(m.ledger.absorbed_j > 0.0);
    let melt = out.join("layer-01/melt");
    for f in ["state.bin", "history.csv", "result.json", "openfoam/case/log.icoReactingMultiphaseInterFoam"] {
        assert!(melt.join(f).is_file(), "{f} missing");
    }
    assert_eq!(report.layers.len(), 1, "the surface stage ran on the reference's fields");
}
