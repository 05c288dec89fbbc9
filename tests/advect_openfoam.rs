//! The Appendix B benchmarks on the reference engine at a reduced grid:
//! isoAdvector (interIsoFoam) must beat MULES (interFoam) on the shape
//! error of both Zalesak's disc and the shearing flow, conserve mass to
//! 1e-10 and keep alpha within [-1e-6, 1 + 1e-6].

use slmsim::engines::openfoam::env::openfoam_installed;
use slmsim::engines::runner::RunControl;
use slmsim::studies::advect::{run, AdvectCase, AdvectScheme, AdvectSetup};

#[test]
fn isoadvector_beats_mules_on_both_cases() {
    if !openfoam_installed() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("OpenFOAM is required in CI (scripts/test.sh installs it)");
        }
        println!("skipping: OpenFOAM not installed (apt-get install openfoam)");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let control = RunControl::default();
    for case in [AdvectCase::Zalesak, AdvectCase::Shear] {
        let run = |scheme| {
            let setup = AdvectSetup { case, scheme, grid: 64, np: 1, courant: 0.5 };
            run(&setup, tmp.path(), &control).unwrap_or_else(|e| panic!("{e}"))
        };
        let iso = run(AdvectScheme::Isoadvector);
        let mules = run(AdvectScheme::Mules);
        println!(
            "{:?} 64x64: isoAdvector E {:.4} (mass {:.2e}, alpha [{:.2e}, {:.8}], {:.2} s), MULES E {:.4} (mass {:.2e}, {:.2} s)",
            case, iso.shape_error, iso.mass_change_rel, iso.alpha_min, iso.alpha_max, iso.wall_time_s,
            mules.shape_error, mules.mass_change_rel, mules.wall_time_s
        );
        assert!(
            iso.shape_error < mules.shape_error,
            "{case:?}: isoAdvector E {} >= MULES E {}",
            iso.shape_error,
            mules.shape_error
        );
        assert!(iso.mass_change_rel.abs() < 1e-10, "{case:?}: isoAdvector mass change {:e}", iso.mass_change_rel);
        assert!(iso.alpha_min >= -1e-6 && iso.alpha_max <= 1.0 + 1e-6, "{case:?}: alpha out of bounds");
        assert!(iso.png.as_ref().is_some_and(|p| p.is_file()), "contour PNG missing");
        // The native isoAdvector, same case, grid and Courant number, in the
        // same run: within 1.1 x interIsoFoam's shape error.
        let native = run(AdvectScheme::NativeIsoadvector);
        println!(
            "{:?} 64x64: native isoAdvector E {:.4} ({:.3} s, {:.2e} cell-steps/s), ratio to interIsoFoam {:.3}",
            case,
            native.shape_error,
            native.wall_time_s,
            native.cell_steps_per_s,
            native.shape_error / iso.shape_error
        );
        assert!(
            native.shape_error <= 1.1 * iso.shape_error,
            "{case:?}: native E {} > 1.1 x interIsoFoam E {}",
            native.shape_error,
            iso.shape_error
        );
        assert!(native.mass_change_rel.abs() < 1e-12);
    }
}

/// OpenFOAM is required in CI; elsewhere its absence skips the test (with the reason printed).
fn openfoam_or_skip() -> bool {
    if openfoam_installed() {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("OpenFOAM is required in CI (scripts/test.sh installs it)");
    }
    println!("skipping: OpenFOAM not installed (apt-get install openfoam)");
    false
}

/// The disc in constant flow (OpenFOAM's `discInConstantFlow` idea) in the
/// periodic unit box of the native `Benchmark::Translation`, 64 x 64, both
/// sides in the same run from the identical start (the native exact cut-cell
/// fractions in `0/alpha.water`), grid, steps and dt.
///
/// Measured here (v1912, Courant 0.5 at |u| = sqrt 2, 182 steps): interIsoFoam
/// E 0.02449, native isoAdvector E 0.02485 (ratio 1.015), interFoam (MULES)
/// E 0.361. The native scheme is not below interIsoFoam at this Courant number
/// (32: 0.0366 against 0.0324; 128: 0.0172 against 0.0167), while at Courant
/// 0.25 and 0.1 the two agree within 1.3 %. Step by step at 32 x 32 the two
/// fields agree to 1e-9 after the first step (no bounding needed) and part
/// after the second, the first where both bound (interIsoFoam's unbounded
/// alpha reaches -0.017; native limits 6 cells): the gap comes from how the
/// bounding hands the excess on (`isoAdvection::limitFluxes` against the native
/// flux-form bounding), not from the geometric fluxes; neither side's E moves
/// with its number of bounding passes. So the check here is the issue-10
/// criterion the closed-box cases above use (within 1.1 x interIsoFoam), with
/// the ratio printed. The falling native E on 32, 64, 128 is asserted in
/// `tests/vof_native.rs` (`translated_disc_returns_with_error_falling_with_the_grid`).
#[test]
fn translation_in_the_periodic_box_native_and_interisofoam() {
    use slmsim::formats::foam::{read_vol_field, FieldData};
    use slmsim::native::vof::Benchmark;
    if !openfoam_or_skip() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let control = RunControl::default();
    let n = 64;
    let run = |scheme| {
        let setup = AdvectSetup { case: AdvectCase::Translation, scheme, grid: n, np: 1, courant: 0.5 };
        run(&setup, tmp.path(), &control).unwrap_or_else(|e| panic!("{e}"))
    };
    let iso = run(AdvectScheme::Isoadvector);
    let mules = run(AdvectScheme::Mules);
    let native = run(AdvectScheme::NativeIsoadvector);
    for r in [&iso, &mules, &native] {
        println!(
            "translation {n}x{n} {:<20} np {} E {:.5} mass {:+.2e} alpha [{:+.2e}, 1{:+.2e}] {} steps {:.3} s {:.3e} cell-steps/s",
            r.scheme,
            r.np,
            r.shape_error,
            r.mass_change_rel,
            r.alpha_min,
            r.alpha_max - 1.0,
            r.steps,
            r.wall_time_s,
            r.cell_steps_per_s
        );
    }
    println!("native / interIsoFoam E: {:.4}", native.shape_error / iso.shape_error);
    // The identical set-up on both sides.
    assert_eq!(iso.np, 4, "interIsoFoam runs the periodic box as 2 x 2 ranks");
    for r in [&mules, &native] {
        assert_eq!(r.steps, iso.steps, "{}: steps", r.scheme);
        assert_eq!(r.dt_s.to_bits(), iso.dt_s.to_bits(), "{}: dt", r.scheme);
    }
    let grid = slmsim::mesh::Grid { nx: n, ny: n, nz: 1, cell_size: 1.0 / n as f64 };
    let exact = Benchmark::Translation.setup().2.fractions(&grid);
    for dir in [&iso.case_dir, &mules.case_dir] {
        let field = read_vol_field(&dir.join("0/alpha.water")).unwrap_or_else(|e| panic!("{e}"));
        let FieldData::Scalars(a0) = field.internal else { panic!("{}: alpha is not a list", dir.display()) };
        assert!(
            a0.len() == exact.len() && a0.iter().zip(&exact).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{}: the start is not the native exact field",
            dir.display()
        );
    }
    // Conservation and bounds.
    for r in [&iso, &native] {
        assert!(r.mass_change_rel.abs() < 1e-10, "{}: mass change {:e}", r.scheme, r.mass_change_rel);
        assert!(
            r.alpha_min >= -1e-6 && r.alpha_max <= 1.0 + 1e-6,
            "{}: alpha in [{}, {}]",
            r.scheme,
            r.alpha_min,
            r.alpha_max
        );
    }
    assert!(iso.shape_error < mules.shape_error, "isoAdvector E {} >= MULES E {}", iso.shape_error, mules.shape_error);
    assert!(
        native.shape_error <= 1.1 * iso.shape_error,
        "native E {} > 1.1 x interIsoFoam E {}",
        native.shape_error,
        iso.shape_error
    );
}

/// interIsoFoam's periodic box needs each periodic direction split between
/// ranks: an --np that cannot do that is refused before anything runs.
#[test]
fn translation_refuses_ranks_that_leave_a_serial_cyclic_pair() {
    use slmsim::studies::advect::{decomposition, AdvectError};
    let setup = |scheme, np| AdvectSetup { case: AdvectCase::Translation, scheme, grid: 32, np, courant: 0.5 };
    assert_eq!(decomposition(&setup(AdvectScheme::Isoadvector, 1)).unwrap(), (4, [2, 1, 2]));
    assert_eq!(decomposition(&setup(AdvectScheme::Isoadvector, 6)).unwrap(), (6, [2, 1, 3]));
    assert_eq!(decomposition(&setup(AdvectScheme::Mules, 1)).unwrap(), (1, [1, 1, 1]));
    for np in [2, 3, 5] {
        let tmp = tempfile::tempdir().expect("tmp");
        let e = run(&setup(AdvectScheme::Isoadvector, np), tmp.path(), &RunControl::default()).unwrap_err();
        assert!(matches!(e, AdvectError::PeriodicRanks(k) if k == np), "np {np}: {e}");
    }
    assert!(matches!(decomposition(&setup(AdvectScheme::Isoadvector, 0)), Err(AdvectError::Ranks(0))));
}
