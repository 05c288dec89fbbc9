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
        // same run: within 1.1 x interIsoFoam's shape error (issue 10).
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
