//! `slmsim bench advect`: the paper's Appendix B interface-advection
//! benchmarks on the reference engine. Zalesak's slotted disc in one full
//! solid-body rotation, and Rudman's shearing flow (the reversed vortex
//! `psi = sin^2(pi x) sin^2(pi z) cos(pi t / 8) / pi` over one period T = 8),
//! on an N x N grid of the unit square, with interIsoFoam (isoAdvector) or
//! interFoam (MULES) under the same frozen, prescribed velocity
//! (`frozenFlow yes` and a `setFlow` function object).
//!
//! The third case, `translation`, is OpenFOAM's `discInConstantFlow` idea
//! (tutorials/multiphase/interIsoFoam/discInConstantFlow: a disc carried by a
//! uniform velocity, `frozenFlow`) in the periodic unit box of the native
//! [`Benchmark::Translation`]: disc r 0.15 at (0.5, 0.5), u = (1, 1), one
//! period t = 1, so the exact solution at the end is the start. The box is
//! periodic through `cyclic` patch pairs (case from
//! `case-templates/advect-periodic/`), the velocity is the uniform `0/U`, and
//! `0/alpha.water` holds the native exact cut-cell fractions, so both sides
//! start from the identical field with the identical grid, steps and dt.
//!
//! Metrics, the same for every scheme: shape error
//! `E = sum |alpha_end - alpha_0| V / sum alpha_0 V`, relative mass change,
//! alpha bounds, solver wall time, cell-steps per second.

use crate::engines::openfoam::env::{foam_command, openfoam_installed};
use crate::engines::openfoam::parallel::{run_solver, Reconstruct, SolverRun};
use crate::engines::runner::{EngineError, RunControl};
use crate::formats::foam::{read_vol_field, FieldData};
use crate::native::vof::Benchmark;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The two benchmarks of Appendix B and the periodic translation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum AdvectCase {
    /// Slotted disc (r 0.15 at (0.5, 0.75), slot 0.06 wide to z = 0.85), one rotation about (0.5, 0.5).
    Zalesak,
    /// Disc (r 0.15 at (0.5, 0.75)) in the reversed single vortex, T = 8.
    Shear,
    /// Disc (r 0.15 at (0.5, 0.5)) carried by u = (1, 1) once through the periodic box, t = 1.
    Translation,
}

/// Interface schemes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum AdvectScheme {
    /// interIsoFoam.
    Isoadvector,
    /// interFoam (MULES, semi-implicit with MULESCorr).
    Mules,
    /// The native VOF schemes.
    NativeIsoadvector,
    NativePlic,
}

impl AdvectScheme {
    /// The OpenFOAM solver, for the reference schemes.
    pub fn solver(self) -> Option<&'static str> {
        match self {
            AdvectScheme::Isoadvector => Some("interIsoFoam"),
            AdvectScheme::Mules => Some("interFoam"),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AdvectScheme::Isoadvector => "isoadvector",
            AdvectScheme::Mules => "mules",
            AdvectScheme::NativeIsoadvector => "native-isoadvector",
            AdvectScheme::NativePlic => "native-plic",
        }
    }
}

impl AdvectCase {
    pub fn name(self) -> &'static str {
        match self {
            AdvectCase::Zalesak => "zalesak",
            AdvectCase::Shear => "shear",
            AdvectCase::Translation => "translation",
        }
    }

    /// The native benchmark with the same set-up.
    pub fn benchmark(self) -> Benchmark {
        match self {
            AdvectCase::Zalesak => Benchmark::Zalesak,
            AdvectCase::Shear => Benchmark::ReversedVortex { period: 8.0 },
            AdvectCase::Translation => Benchmark::Translation,
        }
    }

    /// Whether the box is periodic (cyclic patches) rather than closed.
    pub fn periodic(self) -> bool {
        matches!(self, AdvectCase::Translation)
    }

    /// Duration of the benchmark, s.
    pub fn end_time(self) -> f64 {
        match self {
            AdvectCase::Zalesak => 1.0,
            AdvectCase::Shear => 8.0,
            AdvectCase::Translation => 1.0,
        }
    }

    /// Largest speed anywhere in the unit square, m/s (sets dt at a Courant number).
    pub fn max_speed(self) -> f64 {
        match self {
            // omega = 2 pi about the centre: the corners move at 2 pi sqrt(0.5).
            AdvectCase::Zalesak => 2.0 * std::f64::consts::PI * 0.5f64.sqrt(),
            AdvectCase::Shear => 1.0,
            // |(1, 1)|.
            AdvectCase::Translation => std::f64::consts::SQRT_2,
        }
    }

    /// Fixed steps to `end_time` at Courant number `courant` on an `n x n`
    /// grid of the unit box: the native benchmark's rule
    /// (`native::vof::bench::run_benchmark`), so OpenFOAM and the native
    /// schemes take the identical step count and `dt = end_time / steps`.
    pub fn steps(self, n: usize, courant: f64) -> usize {
        let h = 1.0 / n as f64;
        (self.end_time() * self.max_speed() / (courant * h) - 1e-9).ceil().max(1.0) as usize
    }
}

/// One benchmark run.
#[derive(Debug, Clone, Copy)]
pub struct AdvectSetup {
    pub case: AdvectCase,
    pub scheme: AdvectScheme,
    /// Cells per edge.
    pub grid: usize,
    /// MPI ranks (1 = serial).
    pub np: usize,
    /// Courant number at the largest speed.
    pub courant: f64,
}

/// What `slmsim bench advect --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct AdvectResult {
    pub case: String,
    pub scheme: String,
    pub grid: usize,
    pub np: usize,
    pub steps: usize,
    pub dt_s: f64,
    pub shape_error: f64,
    pub mass_change_rel: f64,
    pub alpha_min: f64,
    pub alpha_max: f64,
    /// Solver wall time (setup excluded), s.
    pub wall_time_s: f64,
    pub cell_steps_per_s: f64,
    pub case_dir: PathBuf,
    pub png: Option<PathBuf>,
}

/// Why a benchmark did not produce numbers.
#[derive(Debug, thiserror::Error)]
pub enum AdvectError {
    #[error("bench advect: --scheme {0} is a native scheme; it has no OpenFOAM case")]
    NativeNotYet(&'static str),
    #[error("bench advect: OpenFOAM is not installed; install it with `apt-get install openfoam`")]
    NotInstalled,
    #[error("bench advect: --grid {0} must be between 8 and 4096")]
    Grid(usize),
    #[error("bench advect: --np {0} must be between 1 and 64")]
    Ranks(usize),
    #[error(
        "bench advect: translation with interIsoFoam needs --np 1 (run as 2 x 2 ranks) or an even --np >= 4, not {0}: \
         OpenFOAM v1912's isoAdvector conserves mass across a periodic patch pair only when the pair is split \
         between ranks"
    )]
    PeriodicRanks(usize),
    #[error("bench advect, {case} with {scheme}: {source}")]
    Engine {
        case: &'static str,
        scheme: &'static str,
        #[source]
        source: EngineError,
    },
    #[error("bench advect: {}: {reason}", path.display())]
    Io { path: PathBuf, reason: String },
}

const TEMPLATES: [(&str, &str); 12] = [
    ("system/controlDict", include_str!("../../case-templates/advect/system/controlDict")),
    ("system/fvSchemes", include_str!("../../case-templates/advect/system/fvSchemes")),
    ("system/fvSolution", include_str!("../../case-templates/advect/system/fvSolution")),
    ("system/blockMeshDict", include_str!("../../case-templates/advect/system/blockMeshDict")),
    ("system/setAlphaFieldDict", include_str!("../../case-templates/advect/system/setAlphaFieldDict")),
    ("system/setFieldsDict", include_str!("../../case-templates/advect/system/setFieldsDict")),
    ("constant/transportProperties", include_str!("../../case-templates/advect/constant/transportProperties")),
    ("constant/g", include_str!("../../case-templates/advect/constant/g")),
    ("constant/turbulenceProperties", include_str!("../../case-templates/advect/constant/turbulenceProperties")),
    ("0/U", include_str!("../../case-templates/advect/0/U")),
    ("0/p_rgh", include_str!("../../case-templates/advect/0/p_rgh")),
    ("0/alpha.water", include_str!("../../case-templates/advect/0/alpha.water")),
];

/// The periodic box (`translation`): its own mesh, controlDict (no setFlow)
/// and fields (cyclic patches); schemes, solution and properties shared with
/// the closed box.
const PERIODIC_TEMPLATES: [(&str, &str); 10] = [
    ("system/controlDict", include_str!("../../case-templates/advect-periodic/system/controlDict")),
    ("system/fvSchemes", include_str!("../../case-templates/advect/system/fvSchemes")),
    ("system/fvSolution", include_str!("../../case-templates/advect/system/fvSolution")),
    ("system/blockMeshDict", include_str!("../../case-templates/advect-periodic/system/blockMeshDict")),
    ("constant/transportProperties", include_str!("../../case-templates/advect/constant/transportProperties")),
    ("constant/g", include_str!("../../case-templates/advect/constant/g")),
    ("constant/turbulenceProperties", include_str!("../../case-templates/advect/constant/turbulenceProperties")),
    ("0/U", include_str!("../../case-templates/advect-periodic/0/U")),
    ("0/p_rgh", include_str!("../../case-templates/advect-periodic/0/p_rgh")),
    ("0/alpha.water", include_str!("../../case-templates/advect-periodic/0/alpha.water")),
];

/// isoAdvector's settings (`alpha.water` solver dictionary): tolerances
/// named as interIsoFoam reads them.
const ISOADVECTOR_SETTINGS: &str = "        isoFaceTol      1e-8;
        surfCellTol     1e-8;
        snapTol         0;
        nAlphaBounds    3;
        clip            false;
        nAlphaSubCycles 1;
        cAlpha          1;";

/// MULES settings that work here (docs/engines.md#mules-settings), semi-implicit.
const MULES_SETTINGS: &str = "        nAlphaCorr      2;
        nAlphaSubCycles 1;
        cAlpha          1;
        MULESCorr       yes;
        nLimiterIter    5;
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-8;
        relTol          0;";

fn flow_block(case: AdvectCase) -> &'static str {
    match case {
        // Uniform 0/U and frozenFlow: no function object.
        AdvectCase::Translation => "",
        AdvectCase::Zalesak => {
            "        mode            rotation;
        scale           1;
        omega           6.283185307179586;
        origin          (0.5 0 0.5);
        refDir          (1 0 0);
        axis            (0 1 0);"
        }
        // sin(2 pi (t + 4) / 16) = cos(pi t / 8): the flow reverses at t = 4.
        AdvectCase::Shear => {
            "        mode            vortex2D;
        scale           sine;
        scaleCoeffs { amplitude 1; frequency 0.0625; t0 -4; scale 1; level 0; }
        origin          (0 0 0);
        refDir          (1 0 0);
        axis            (0 1 0);"
        }
    }
}

/// Write the case for `setup` into `dir` (replaced if it exists).
pub fn write_case(dir: &Path, setup: &AdvectSetup, steps: usize, dt: f64) -> Result<(), AdvectError> {
    let io = |path: &Path, e: std::io::Error| AdvectError::Io { path: path.to_path_buf(), reason: e.to_string() };
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| io(dir, e))?;
    }
    let solver = setup.scheme.solver().ok_or(AdvectError::NativeNotYet(setup.scheme.name()))?;
    let slot = match setup.case {
        AdvectCase::Zalesak => {
            "    boxToCell { box (0.47 -1 0) (0.53 1 0.85); fieldValues ( volScalarFieldValue alpha.water 0 ); }"
        }
        AdvectCase::Shear | AdvectCase::Translation => "",
    };
    let alpha = match setup.scheme {
        AdvectScheme::Isoadvector => ISOADVECTOR_SETTINGS,
        _ => MULES_SETTINGS,
    };
    let n = setup.grid.to_string();
    let steps_s = steps.to_string();
    let end = format!("{}", setup.case.end_time());
    let dt_s = format!("{dt:.17e}");
    let (velocity, alpha_internal) = if setup.case.periodic() { periodic_fields(setup)? } else { Default::default() };
    let subs: [(&str, &str); 13] = [
        ("@APPLICATION@", solver),
        ("@END_TIME@", &end),
        ("@DELTA_T@", &dt_s),
        ("@WRITE_STEPS@", &steps_s),
        ("@FLOW@", flow_block(setup.case)),
        ("@ALPHA_SETTINGS@", alpha),
        ("@SLOT@", slot),
        ("@N@", &n),
        ("@RADIUS@", "0.15"),
        ("@CX@", "0.5"),
        ("@CZ@", "0.75"),
        ("@VELOCITY@", &velocity),
        ("@ALPHA_INTERNAL@", &alpha_internal),
    ];
    let templates: &[(&str, &str)] = if setup.case.periodic() { &PERIODIC_TEMPLATES } else { &TEMPLATES };
    crate::engines::openfoam::write_templates(dir, templates, &subs).map_err(|(path, e)| io(&path, e))?;
    // ParaView opens the case through an empty <case>.foam file.
    let foam = dir.join("case.foam");
    std::fs::write(&foam, "").map_err(|e| io(&foam, e))?;
    Ok(())
}

/// The uniform velocity and the initial alpha of the periodic case, as
/// OpenFOAM entries, from the native benchmark's own set-up
/// ([`Benchmark::setup`]): its (x, y) is OpenFOAM's (x, z), and its cell
/// order (x fastest, then y) is blockMesh's for the `(N 1 N)` block. The
/// fractions are written with Rust's shortest round-trip formatting, so
/// OpenFOAM reads back the very same doubles.
fn periodic_fields(setup: &AdvectSetup) -> Result<(String, String), AdvectError> {
    use crate::native::vof::Flow;
    use std::fmt::Write;
    let (flow, _, shape, _) = setup.case.benchmark().setup();
    let Flow::Translation { velocity: [u, v] } = flow else {
        return Err(AdvectError::Io {
            path: PathBuf::from("case-templates/advect-periodic"),
            reason: format!("{} has no uniform velocity", setup.case.name()),
        });
    };
    let n = setup.grid;
    let grid = crate::mesh::Grid { nx: n, ny: n, nz: 1, cell_size: 1.0 / n as f64 };
    let alpha = shape.fractions(&grid);
    let mut text = format!("nonuniform List<scalar>\n{}\n(\n", alpha.len());
    for a in &alpha {
        // Writing into a String cannot fail.
        let _ = writeln!(text, "{a:e}");
    }
    text.push(')');
    Ok((format!("({u:e} 0 {v:e})"), text))
}

fn read_alpha(path: &Path) -> Result<Vec<f64>, AdvectError> {
    let field =
        read_vol_field(path).map_err(|e| AdvectError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
    match field.internal {
        FieldData::Scalars(v) => Ok(v),
        FieldData::UniformScalar(a) => Err(AdvectError::Io {
            path: path.to_path_buf(),
            reason: format!("alpha is uniform ({a}); expected the disc"),
        }),
        _ => Err(AdvectError::Io { path: path.to_path_buf(), reason: "alpha is not a scalar field".into() }),
    }
}

/// The time directory OpenFOAM wrote for `t` (its name is OpenFOAM's own
/// formatting of the number, so look it up by value).
fn time_dir(case: &Path, t: f64) -> Option<PathBuf> {
    std::fs::read_dir(case).ok()?.filter_map(|e| e.ok()).map(|e| e.path()).find(|p| {
        p.file_name().and_then(|n| n.to_str()).and_then(|n| n.parse::<f64>().ok()).is_some_and(|v| (v - t).abs() < 1e-9)
    })
}

/// Run one benchmark: the native schemes in process, the OpenFOAM ones as
/// cases in `work_dir`.
pub fn run(setup: &AdvectSetup, work_dir: &Path, control: &RunControl<'_>) -> Result<AdvectResult, AdvectError> {
    match setup.scheme {
        AdvectScheme::NativeIsoadvector | AdvectScheme::NativePlic => run_native(setup, work_dir),
        _ => run_openfoam(setup, work_dir, control),
    }
}

/// The native schemes on the same case, grid and Courant number.
pub fn run_native(setup: &AdvectSetup, work_dir: &Path) -> Result<AdvectResult, AdvectError> {
    use crate::native::vof::{run_benchmark, Scheme, Settings};
    if !(8..=4096).contains(&setup.grid) {
        return Err(AdvectError::Grid(setup.grid));
    }
    let scheme = match setup.scheme {
        AdvectScheme::NativePlic => Scheme::Plic,
        _ => Scheme::IsoAdvector,
    };
    let r = run_benchmark(scheme, setup.case.benchmark(), setup.grid, setup.courant, &Settings::default())
        .map_err(|e| AdvectError::Io { path: work_dir.to_path_buf(), reason: e.to_string() })?;
    // The OpenFOAM case takes `AdvectCase::steps`: refuse to compare otherwise.
    let steps = setup.case.steps(setup.grid, setup.courant);
    if r.steps as usize != steps {
        return Err(AdvectError::Io {
            path: work_dir.to_path_buf(),
            reason: format!("native run took {} steps, the OpenFOAM case {steps}", r.steps),
        });
    }
    let dir = work_dir.join(format!("{}-{}-{}", setup.case.name(), setup.scheme.name(), setup.grid));
    std::fs::create_dir_all(&dir).map_err(|e| AdvectError::Io { path: dir.clone(), reason: e.to_string() })?;
    let png = dir.join("contours.png");
    let png = contour_png(&png, setup, &r.alpha_0, &r.alpha_end).ok().map(|_| png);
    Ok(AdvectResult {
        case: setup.case.name().into(),
        scheme: setup.scheme.name().into(),
        grid: setup.grid,
        np: 1,
        steps: r.steps as usize,
        dt_s: setup.case.end_time() / r.steps as f64,
        shape_error: r.shape_error,
        mass_change_rel: r.mass_change_rel,
        alpha_min: r.alpha_min,
        alpha_max: r.alpha_max,
        wall_time_s: r.wall_time_s,
        cell_steps_per_s: r.cell_steps_per_s,
        case_dir: dir,
        png,
    })
}

/// The MPI ranks and the simple decomposition's split `(x y z)` of the
/// OpenFOAM run of `setup`.
///
/// interIsoFoam in the periodic box is the exception. Measured here (v1912,
/// 64 x 64, translation): run serially, the disc gains up to 4 % of its
/// volume while it crosses the `cyclic` pairs and ends 3.5e-4 short, with
/// alpha down to -0.18 before the bounding step; decomposed 2 x 2, so that
/// every periodic pair becomes a `processorCyclic` patch between two ranks,
/// the volume holds to 3e-15. v1912's `isoAdvection::timeIntegratedFlux`
/// computes the geometric flux of a boundary face on its outflow side only,
/// and `syncProcPatches` hands it to the partner face across processor
/// patches only (`Pstream::parRun()`, `processorPolyPatch`): the partner face
/// of a serial `cyclic` pair never gets it. So that case
/// always runs with each periodic direction split: `--np 1` becomes 2 x 2,
/// an even `np >= 4` runs as `2 x 1 x np/2`.
pub fn decomposition(setup: &AdvectSetup) -> Result<(usize, [usize; 3]), AdvectError> {
    if !(1..=64).contains(&setup.np) {
        return Err(AdvectError::Ranks(setup.np));
    }
    if !(setup.case.periodic() && setup.scheme == AdvectScheme::Isoadvector) {
        return Ok((setup.np, [setup.np, 1, 1]));
    }
    match setup.np {
        1 => Ok((4, [2, 1, 2])),
        np if np >= 4 && np % 2 == 0 => Ok((np, [2, 1, np / 2])),
        np => Err(AdvectError::PeriodicRanks(np)),
    }
}

/// Write, run and measure one OpenFOAM benchmark in `work_dir/<case>-<scheme>-<grid>`.
pub fn run_openfoam(
    setup: &AdvectSetup,
    work_dir: &Path,
    control: &RunControl<'_>,
) -> Result<AdvectResult, AdvectError> {
    let Some(solver) = setup.scheme.solver() else {
        return Err(AdvectError::NativeNotYet(setup.scheme.name()));
    };
    if !(8..=4096).contains(&setup.grid) {
        return Err(AdvectError::Grid(setup.grid));
    }
    let (np, split) = decomposition(setup)?;
    if !openfoam_installed() {
        return Err(AdvectError::NotInstalled);
    }
    let (case_name, scheme_name) = (setup.case.name(), setup.scheme.name());
    let engine = |source| AdvectError::Engine { case: case_name, scheme: scheme_name, source };
    let end = setup.case.end_time();
    let steps = setup.case.steps(setup.grid, setup.courant);
    let dt = end / steps as f64;
    let dir = work_dir.join(format!("{case_name}-{scheme_name}-{}-np{np}", setup.grid));
    write_case(&dir, setup, steps, dt)?;
    let stage = format!("bench advect {case_name} {scheme_name}");
    let tool = |program: &str, args: &[&str], log: &str| {
        foam_command(program, &dir).args(args.iter().map(|a| a.to_string())).log_name(log).stage(stage.clone())
    };
    // Mesh, prescribed flow at t = 0, the disc, the slot (the periodic case
    // has its velocity and exact fractions in 0/ already: mesh only).
    let quiet = control.without_hook();
    let mut prepare = vec![tool("blockMesh", &[], "log.blockMesh")];
    if !setup.case.periodic() {
        prepare.push(tool(solver, &["-postProcess", "-time", "0"], "log.setFlow"));
        prepare.push(tool("setAlphaField", &[], "log.setAlphaField"));
        prepare.push(tool("setFields", &[], "log.setFields"));
    }
    for cmd in prepare {
        crate::engines::runner::run_blocking(&cmd, &quiet).map_err(engine)?;
    }
    let run = SolverRun::new(solver, &dir).np(np).split(split).reconstruct(Reconstruct::All).stage(stage);
    let outcome = run_solver(&run, control).map_err(engine)?;
    let wall = outcome.solver.wall_time.as_secs_f64();
    let a0 = read_alpha(&dir.join("0/alpha.water"))?;
    let last = time_dir(&dir, end).ok_or_else(|| AdvectError::Io {
        path: dir.clone(),
        reason: format!("no time directory for t = {end} after the solver ran"),
    })?;
    let a1 = read_alpha(&last.join("alpha.water"))?;
    if a0.len() != a1.len() || a0.len() != setup.grid * setup.grid {
        return Err(AdvectError::Io {
            path: last,
            reason: format!("alpha has {} / {} values for {} cells", a0.len(), a1.len(), setup.grid * setup.grid),
        });
    }
    let m0: f64 = a0.iter().sum();
    let m1: f64 = a1.iter().sum();
    let shape_error = a0.iter().zip(&a1).map(|(x, y)| (x - y).abs()).sum::<f64>() / m0;
    let png = dir.join("contours.png");
    let png = contour_png(&png, setup, &a0, &a1).ok().map(|_| png);
    Ok(AdvectResult {
        case: case_name.into(),
        scheme: scheme_name.into(),
        grid: setup.grid,
        np,
        steps,
        dt_s: dt,
        shape_error,
        mass_change_rel: (m1 - m0) / m0,
        alpha_min: a1.iter().cloned().fold(f64::INFINITY, f64::min),
        alpha_max: a1.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        wall_time_s: wall,
        cell_steps_per_s: (setup.grid * setup.grid) as f64 * steps as f64 / wall.max(1e-12),
        case_dir: dir,
        png,
    })
}

/// The initial and final alpha side by side with their 0.5 contours (the
/// paper's Fig. 12-13), one PNG.
pub fn contour_png(path: &Path, setup: &AdvectSetup, a0: &[f64], a1: &[f64]) -> Result<(), AdvectError> {
    let n = setup.grid;
    let gap = (n / 16).max(2);
    let width = 2 * n + gap;
    let mut both = vec![f64::NAN; width * n];
    for k in 0..n {
        for i in 0..n {
            both[k * width + i] = a0[k * n + i];
            both[k * width + n + gap + i] = a1[k * n + i];
        }
    }
    let slice = crate::report::plots::Slice {
        values: &both,
        nx: width,
        ny: n,
        extent: [0.0, width as f64 / n as f64, 0.0, 1.0],
        axis_labels: ["x (left: t = 0, right: end)", "z"],
    };
    let title = format!(
        "{} with {} on {n} x {n}: alpha and its 0.5 contour, start and end",
        setup.case.name(),
        setup.scheme.name()
    );
    crate::report::plots::heat_map(path, &title, &slice, "alpha", Some(&both), &[0.5])
        .map(|_| ())
        .map_err(|e| AdvectError::Io { path: path.to_path_buf(), reason: e.to_string() })
}

/// Append a CSV row (header when new).
pub fn append_csv(path: &Path, r: &AdvectResult) -> Result<(), AdvectError> {
    use std::io::Write;
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| AdvectError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut text = String::new();
    if new {
        text.push_str(
            "case,scheme,grid,np,steps,dt_s,shape_error,mass_change_rel,alpha_min,alpha_max,wall_time_s,cell_steps_per_s\n",
        );
    }
    text.push_str(&format!(
        "{},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}\n",
        r.case,
        r.scheme,
        r.grid,
        r.np,
        r.steps,
        r.dt_s,
        r.shape_error,
        r.mass_change_rel,
        r.alpha_min,
        r.alpha_max,
        r.wall_time_s,
        r.cell_steps_per_s
    ));
    f.write_all(text.as_bytes()).map_err(|e| AdvectError::Io { path: path.to_path_buf(), reason: e.to_string() })
}
