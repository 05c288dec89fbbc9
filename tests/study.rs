//! `slmsim study convergence` and `slmsim study extremes`: the
//! grid-convergence arithmetic against hand calculations and against the
//! formal order of the conduction scheme on a manufactured case, the study
//! end to end on the tiny scene, and the reduced stress matrix (no case may
//! end in a failure).

use slmsim::material::thermal::ThermalLaw;
use slmsim::material::TI64_PAPER;
use slmsim::mesh::Grid;
use slmsim::native::laser::Beam;
use slmsim::native::thermal::{Boundary, SurfaceLosses, ThermalSetup, ThermalSolver};
use slmsim::scene::scan::BeamState;
use slmsim::scene::schema::Deposition;
use slmsim::studies::gci::{three_grid, Behaviour};
use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slmsim"))
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

/// Celik et al. (2008), J. Fluids Eng. 130, 078001, Table 1, column phi = p
/// (the worked example): N1, N2, N3 = 18000, 8000, 4500 cells of a 2-D
/// grid, so r21 = sqrt(18000/8000) = 1.5 and r32 = sqrt(8000/4500) = 1.3333;
/// phi1, phi2, phi3 = 6.063, 5.972, 5.863. By hand:
/// e32 = 5.863 - 5.972 = -0.109, e21 = 5.972 - 6.063 = -0.091, s = +1,
/// ln|e32/e21| = ln 1.19780 = 0.18048; the fixed point
/// p = (0.18048 + ln((1.5^p - 1)/(1.3333^p - 1))) / ln 1.5 settles at
/// p = 1.533 (at p = 1.533: 1.5^p = 1.8614, 1.3333^p = 1.5541,
/// q = ln(0.8614/0.5541) = 0.4412, (0.18048 + 0.4412)/0.405465 = 1.5333);
/// phi_ext = (1.8614 * 6.063 - 5.972)/0.8614 = 6.1686; e_a21 = 0.091/6.063
/// = 1.501 %; GCI_fine21 = 1.25 * 0.01501 / 0.8614 = 2.178 %. The paper
/// prints p = 1.53, phi_ext = 6.1685, e_a = 1.5 %, GCI = 2.2 %.
#[test]
fn gci_matches_celik_worked_example() {
    let h = [1.0 / 18000f64.sqrt(), 1.0 / 8000f64.sqrt(), 1.0 / 4500f64.sqrt()];
    let r = three_grid(h, [6.063, 5.972, 5.863]).expect("valid");
    assert_eq!(r.behaviour, Behaviour::Monotone);
    let p = r.observed_order.expect("order");
    // Tolerances: the hand values above are rounded to 4 figures.
    assert!((p - 1.5333).abs() < 2e-3, "p = {p}");
    let ext = r.extrapolated.expect("extrapolated");
    assert!((ext - 6.1686).abs() < 1e-3, "phi_ext = {ext}");
    assert!((r.approximate_relative_error - 0.015009).abs() < 1e-5, "e_a21 = {}", r.approximate_relative_error);
    let gci = r.gci.expect("gci");
    assert!((gci - 0.02178).abs() < 5e-5, "GCI = {gci}");
}

/// phi(h) = 2 + 0.3 h^1.5 on h = 1, 1.3, 2 (non-constant ratio 1.3, 1.538):
/// the fixed point must recover p = 1.5 and phi_ext = 2 exactly (to
/// round-off), and GCI = 1.25 |phi1 - phi2| / phi1 / (1.3^1.5 - 1), by hand
/// phi1 = 2.3, phi2 = 2 + 0.3 * 1.48223 = 2.444669, |e21| / phi1 =
/// 0.0628996, 1.3^1.5 - 1 = 0.482228, GCI = 0.163044.
#[test]
fn gci_of_a_synthetic_sequence_matches_the_hand_calculation() {
    let f = |h: f64| 2.0 + 0.3 * h.powf(1.5);
    let r = three_grid([1.0, 1.3, 2.0], [f(1.0), f(1.3), f(2.0)]).expect("valid");
    let p = r.observed_order.expect("order");
    assert!((p - 1.5).abs() < 1e-9, "p = {p}");
    assert!((r.extrapolated.expect("ext") - 2.0).abs() < 1e-9);
    assert!((r.gci.expect("gci") - 0.163044).abs() < 1e-5, "GCI = {:?}", r.gci);
    // In the asymptotic range by construction: GCI32 / (r21^p GCI21) = phi2/phi1... close to 1.
    let a = r.asymptotic_ratio.expect("ratio");
    assert!((a - f(1.0) / f(1.3)).abs() < 1e-9, "asymptotic ratio {a}");
}

/// The amplitude of a cosine mode decaying in an adiabatic bar, computed by
/// the native explicit conduction step (`ThermalSolver::step`), cell size
/// L / n, dt = 0.05 h^2 / a (dt shrinks with h^2, so the first-order time
/// error is O(h^2) too).
fn decayed_amplitude(n: usize) -> f64 {
    let length = 100e-6;
    let h = length / n as f64;
    let m = TI64_PAPER; // constant k and C: a = k / (rho C)
    let a = m.conductivity[0] / (m.density * m.specific_heat[0]);
    let grid = Grid { nx: n, ny: 1, nz: 1, cell_size: h };
    let x = |i: usize| (i as f64 + 0.5) * h;
    let k = std::f64::consts::PI / length;
    let temperature: Vec<f64> = (0..n).map(|i| 1000.0 + 100.0 * (k * x(i)).cos()).collect();
    let setup = ThermalSetup {
        grid,
        alpha: vec![1.0; n],
        temperature,
        law: ThermalLaw::new(&m, false),
        beam: Beam {
            radius: 1e-5,
            absorptivity: 0.0,
            wavelength: 1.07e-6,
            focus_height: 0.0,
            deposition: Deposition::FirstHit,
        },
        losses: SurfaceLosses {
            emissivity: 0.0,
            convection_coefficient: 0.0,
            ambient_temperature: 300.0,
            evaporation: None,
        },
        boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
    };
    let mut s = ThermalSolver::new(setup).expect("setup");
    let t_end = 0.5 / (a * k * k);
    let steps = (t_end / (0.05 * h * h / a)).ceil() as usize;
    let dt = t_end / steps as f64;
    let off = BeamState { position: [0.0, 0.0], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    for _ in 0..steps {
        s.step(dt, &off).expect("step");
    }
    let t = s.temperature();
    (0..n).map(|i| (t[i] - 1000.0) * (k * x(i)).cos()).sum::<f64>() * 2.0 / n as f64
}

/// Manufactured case: the explicit conduction scheme is second order in
/// space (central differences; the cell-centred cosine is an eigenvector of
/// the discrete Laplacian with eigenvalue (pi/L)^2 (1 - (pi h / L)^2 / 12 +
/// ...)) and first order in time with dt ~ h^2, so the decayed amplitude
/// converges at p = 2. The study's three-grid order on n = 24, 32, 48
/// (ratios 1.5 and 1.333) must be within 0.3 of 2, and the Richardson value
/// closer to the exact 100 exp(-0.5) than the finest grid.
#[test]
fn observed_order_matches_the_conduction_schemes_formal_order() {
    let exact = 100.0 * (-0.5f64).exp();
    let ns = [48usize, 32, 24];
    let amp: Vec<f64> = ns.iter().map(|&n| decayed_amplitude(n)).collect();
    let h: Vec<f64> = ns.iter().map(|&n| 100e-6 / n as f64).collect();
    let r = three_grid([h[0], h[1], h[2]], [amp[0], amp[1], amp[2]]).expect("valid");
    let p = r.observed_order.expect("an order");
    println!("amplitudes {amp:?}, exact {exact}, observed order {p:.3}, GCI {:?}", r.gci);
    assert_eq!(r.behaviour, Behaviour::Monotone);
    assert!((p - 2.0).abs() < 0.3, "observed order {p:.3}, formal 2");
    let ext = r.extrapolated.expect("extrapolated");
    assert!((ext - exact).abs() < (amp[0] - exact).abs(), "Richardson {ext} not closer to {exact} than {}", amp[0]);
}

/// A NaN in the temperature field is a blow-up: `f64::max` would skip it.
#[test]
fn temperature_bounds_see_nan() {
    use slmsim::native::melt::temperature_out_of_bounds;
    assert!(temperature_out_of_bounds(&[400.0, 2000.0]).is_none());
    assert!(temperature_out_of_bounds(&[400.0, f64::NAN]).is_some_and(|m| m.contains("not finite")));
    assert!(temperature_out_of_bounds(&[400.0, 6.0e4]).is_some_and(|m| m.contains("sane bound")));
}

#[test]
fn convergence_study_on_the_tiny_scene() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("study");
    let args = |o: &std::path::Path| {
        let mut c = bin();
        c.args(["study", "convergence", "--json", "--cell-sizes", "10e-6,7.5e-6,5e-6", "--out"])
            .arg(o)
            .arg(scene("tiny.toml"));
        c
    };
    let r = args(&out).output().expect("runs");
    assert!(r.status.success(), "study failed: {}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON value");
    let runs = v["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 3);
    for run in runs {
        for key in [
            "cell_size_m",
            "dt_s",
            "melt_length_m",
            "melt_width_m",
            "melt_depth_m",
            "peak_temperature_k",
            "wall_time_s",
        ] {
            let x = run[key].as_f64().unwrap_or(f64::NAN);
            assert!(x.is_finite() && x > 0.0, "{key} = {}", run[key]);
        }
        assert_eq!(run["reused"], false);
    }
    // Coarse to fine; the scene's rule (dt = "auto", explicit conduction)
    // scales dt as h^2: 10 um to 5 um is 4x (within the step-count rounding).
    let dt: Vec<f64> = runs.iter().map(|r| r["dt_s"].as_f64().unwrap_or(0.0)).collect();
    assert!((dt[0] / dt[2] - 4.0).abs() < 0.05, "dt {dt:?}");
    let s = &v["summary"];
    for m in ["melt_length_m", "melt_width_m", "melt_depth_m", "peak_temperature_k"] {
        assert!(s["observed_order"].get(m).is_some(), "observed_order.{m} missing");
        assert!(s["gci"].get(m).is_some(), "gci.{m} missing");
    }
    for f in ["convergence.csv", "convergence.json", "contours.png", "trade.png", "temperature_profile.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("convergence.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 4, "header and three rows");
    // A second study in the same directory reuses the complete runs.
    let again = args(&out).output().expect("runs");
    assert!(again.status.success());
    let w: serde_json::Value = serde_json::from_slice(&again.stdout).expect("json");
    assert!(w["runs"].as_array().expect("runs").iter().all(|r| r["reused"] == true));
    assert_eq!(w["runs"][2]["melt_depth_m"], v["runs"][2]["melt_depth_m"]);
    // ... and reports the memory it measured when it ran.
    assert_eq!(w["runs"][2]["peak_rss_bytes"], v["runs"][2]["peak_rss_bytes"]);
}

#[test]
fn convergence_study_refuses_bad_options_naming_the_limit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let run = |extra: &[&str]| {
        bin().args(["study", "convergence", "--out"]).arg(tmp.path()).args(extra).arg(scene("tiny.toml")).output()
    };
    let one = run(&["--cell-sizes", "5e-6"]).expect("runs");
    assert_eq!(one.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&one.stderr).contains("--cell-sizes"));
    let junk = run(&["--cell-sizes", "5e-6,abc"]).expect("runs");
    assert_eq!(junk.status.code(), Some(2));
    // A fixed dt above the 5 um grid's thermal limit (1.6e-7 s) is refused
    // before anything runs, naming the field and the limit.
    let dt = run(&["--cell-sizes", "10e-6,5e-6", "--dt", "5e-7"]).expect("runs");
    assert_eq!(dt.status.code(), Some(2));
    let e = String::from_utf8_lossy(&dt.stderr);
    assert!(e.contains("time.dt") && e.contains("thermal"), "{e}");
    assert!(!tmp.path().join("h-10um").exists(), "a coarse run started before the refusal");
}

/// The reduced matrix (CI): every case is ok, refused or stopped; none fails.
#[test]
fn extremes_reduced_matrix_has_no_failure() {
    let tmp = tempfile::tempdir().expect("tmp");
    let r = bin().args(["study", "extremes", "--reduced", "--json", "--out"]).arg(tmp.path()).output().expect("runs");
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON value");
    let rows = v["rows"].as_array().expect("rows");
    assert!(rows.len() >= 8, "{} cases", rows.len());
    for row in rows {
        let verdict = row["verdict"].as_str().unwrap_or("?");
        assert!(["ok", "refused", "stopped"].contains(&verdict), "{}: {verdict}: {}", row["case"], row["reason"]);
        if verdict == "ok" {
            let peak = row["peak_temperature_k"].as_f64().unwrap_or(f64::NAN);
            assert!(peak.is_finite() && peak < 5.0e4, "{}: peak {peak}", row["case"]);
        }
    }
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let find = |name: &str| rows.iter().find(|r| r["case"] == name).unwrap_or_else(|| panic!("{name} missing"));
    assert_eq!(find("conduction/base")["verdict"], "ok");
    assert_eq!(find("flow/base")["verdict"], "ok");
    let dt = find("conduction/dt-1.5x-thermal-limit");
    assert_eq!(dt["verdict"], "refused");
    assert!(dt["reason"].as_str().unwrap_or("").contains("thermal"));
    // The flow's tightest limit at 8 um is the capillary one, and it is named.
    let dt = find("flow/dt-1.5x-limit");
    assert_eq!(dt["verdict"], "refused");
    assert!(dt["reason"].as_str().unwrap_or("").contains("capillary"), "{}", dt["reason"]);
    // 1000 W melts the whole flow box and, with no evaporation to cap T,
    // drives the metal out of its open top: it either stops on a named
    // bound (the speed ceiling, or the metal volume beyond the booked
    // spatter), or, since unresolved debris is removed (which calmed the
    // gas that once hit the speed ceiling), finishes with the metal that
    // left booked as spatter (14.3 %, 0.1 % of it debris) and no unbooked
    // loss: never with metal silently missing (it once finished with 16 %
    // gone, before the bounds).
    let hot = find("flow/power-1000W");
    let why = hot["reason"].as_str().unwrap_or("");
    match hot["verdict"].as_str() {
        Some("stopped") => assert!(why.contains("sane bound") || why.contains("metal volume"), "{why}"),
        Some("ok") => {
            let spatter = hot["spatter_rel"].as_f64().unwrap_or(0.0);
            let unbooked = hot["metal_volume_change_rel"].as_f64().unwrap_or(f64::NAN);
            assert!(spatter > 0.01 && why.contains("spatter (booked"), "{spatter}: {why}");
            assert!(unbooked.abs() <= 1e-8, "unbooked metal change {unbooked}");
        }
        v => panic!("flow/power-1000W: {v:?}: {why}"),
    }
    let mu = find("flow/viscosity-ratio-1e15");
    assert!(mu["reason"].as_str().unwrap_or("").contains("material.solid_viscosity"));
}
