//! The `slmsim` command line: parsing, logging, exit codes; nothing else.

use anyhow::Context;
use clap::{Parser, Subcommand};
use slmsim::pipeline::{self, estimate, plan::Plan, RunOptions};
use slmsim::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A failed allocation names the stage and the size and exits 2, never an
/// abort with a backtrace.
#[global_allocator]
static ALLOCATOR: pipeline::current::ReportingAllocator = pipeline::current::ReportingAllocator;

/// Exit code for bad input (scene file, options).
const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for an internal or engine failure.
const EXIT_FAILURE: u8 = 1;
/// Exit code for an interrupted run (resumable).
const EXIT_INTERRUPTED: u8 = 130;

#[derive(Parser)]
#[command(name = "slmsim", version, about = "Powder-scale simulation of selective laser melting")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a scene and print it resolved, with its derived numbers.
    Check {
        scene: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Measure this machine's throughput again (a few seconds; the
        /// reference engines too where the scene uses them) and cache it.
        #[arg(long)]
        calibrate: bool,
    },
    /// Run a scene: every stage of every layer, into a run directory.
    Run {
        scene: PathBuf,
        /// Run directory (default: runs/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue an interrupted run: completed stages are skipped, a
        /// checkpointed stage restarts from its last checkpoint.
        #[arg(long)]
        resume: bool,
        /// Print the run report as one JSON object.
        #[arg(long)]
        json: bool,
        /// Stop after this stage of the last layer (e.g. `deposit` to settle a
        /// powder bed without melting it).
        #[arg(long, value_enum)]
        until: Option<pipeline::Stage>,
        /// Refuse to start a plan estimated (as `check` prints it) beyond
        /// this wall time on this machine: seconds, or a number with s, min,
        /// h or d; `none` for no limit.
        #[arg(long, default_value = "7d", value_parser = estimate::parse_duration)]
        max_estimate: f64,
        /// Start even when the plan's memory estimate exceeds the memory
        /// this machine has available (swap, or an estimate you know is high).
        #[arg(long)]
        allow_oversubscribe: bool,
    },
    /// What a run in progress or stopped has done: stages, layer, simulated
    /// time, the last history row, the time left, the last error.
    Status {
        /// The run directory (`runs/<scene name>` by default).
        run_dir: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Native against reference engine on the same inputs.
    Compare {
        #[command(subcommand)]
        which: Compare,
    },
    /// Throughput benchmarks.
    Bench {
        #[command(subcommand)]
        which: Bench,
    },
    /// A parameter sweep: one run per case of a base scene with values
    /// changed, run locally (`--jobs`) or as a SLURM job array (`--slurm`),
    /// gathered into sweep.csv, sweep.json and sweep.png.
    Sweep {
        /// The sweep file (base scene, parameter lists; see the README).
        sweep: PathBuf,
        /// Sweep directory (default: runs/sweep-<sweep file name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Cases run at once as local processes (each gets its share of
        /// the cores unless RAYON_NUM_THREADS is set).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Write sweep.sbatch (one array task per case) and submit it with sbatch.
        #[arg(long, conflicts_with = "collect")]
        slurm: bool,
        /// Gather the finished cases' results without running anything.
        #[arg(long)]
        collect: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Published single-track experiments: run each case of a data set on a
    /// bare plate and print measured against simulated width, depth and
    /// length with the mean absolute error per quantity (validation.csv,
    /// validation.json and validation.png per set). Finished cases are not
    /// run again.
    Validate {
        /// A data set: its name (`<sets-dir>/NAME.toml`) or its file;
        /// default every set in the sets directory.
        #[arg(long)]
        set: Option<String>,
        /// Cell size, m (default: the set's).
        #[arg(long)]
        cell_size: Option<f64>,
        /// `conduction` (flat surface, cheap) or `full` (flow, surface
        /// tension, Marangoni, evaporation, recoil).
        #[arg(long, value_enum, default_value = "conduction")]
        model: slmsim::studies::validate::ModelChoice,
        /// `constant` (the set's one absorptivity) or `fresnel` (ray traced,
        /// the material's refractive index; nothing calibrated).
        #[arg(long, value_enum, default_value = "constant")]
        absorption: slmsim::studies::validate::AbsorptionChoice,
        /// Run only the case of this id.
        #[arg(long)]
        only: Option<String>,
        /// Fit the set's one absorptivity to its widths and depths (golden
        /// section, about 12 trials of every case) and report it and the
        /// error left.
        #[arg(long, conflicts_with = "absorption")]
        calibrate: bool,
        /// Where the data sets are.
        #[arg(long, default_value = "validation")]
        sets_dir: PathBuf,
        /// Root of the validation runs (default: runs/validate).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Show a progress bar.
        #[arg(long)]
        progress: bool,
        /// Print one JSON object (`sets`: one report per set).
        #[arg(long)]
        json: bool,
    },
    /// Speed against accuracy: grid convergence and stress cases.
    Study {
        #[command(subcommand)]
        which: Study,
    },
}

#[derive(Subcommand)]
enum Study {
    /// Run a scene at several cell sizes: melt pool metrics, contours, wall
    /// time and memory per grid; observed order, Richardson values and GCI.
    Convergence {
        scene: PathBuf,
        /// Cell sizes, m, comma separated (run coarse to fine).
        #[arg(long, default_value = "2.8e-6,2.4e-6,2.0e-6,1.6e-6")]
        cell_sizes: String,
        /// Time step: a fixed value in s for every grid, or `auto` (the
        /// tightest stability limit times time.safety at each cell size);
        /// default: the scene's own time.dt rule.
        #[arg(long)]
        dt: Option<String>,
        /// Height of the temperature profile along the track, m (default: half the box height).
        #[arg(long)]
        profile_height: Option<f64>,
        /// Study directory (default: runs/study-convergence-<scene name>); a
        /// complete run already there is reused.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Show a progress bar.
        #[arg(long)]
        progress: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The built-in matrix of stress cases: each runs sane, is refused by
    /// the checks naming the limit, or stops itself naming it.
    Extremes {
        /// Only the reduced CI matrix (fewer, smaller cases).
        #[arg(long)]
        reduced: bool,
        /// Only the cases whose name contains this text.
        #[arg(long)]
        only: Option<String>,
        /// Where the case runs go (default: runs/study-extremes).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum Compare {
    /// The native DEM and LIGGGHTS settle the same particles: one table.
    Deposit {
        scene: PathBuf,
        /// Where both beds and the plots go (default: runs/compare-deposit-<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print a JSON array, one object per backend.
        #[arg(long)]
        json: bool,
    },
    /// The native melt solver and OpenFOAM's icoReactingMultiphaseInterFoam
    /// with laserDTRM on the same cells and the same physics subset: one table.
    Melt {
        scene: PathBuf,
        /// Where both runs and the plots go (default: runs/compare-melt-<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print a JSON array, one object per backend.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum Bench {
    /// Appendix B interface advection (Zalesak, shear) and the periodic disc
    /// translation, on OpenFOAM's schemes and the native ones.
    Advect {
        #[arg(long, value_enum)]
        case: slmsim::studies::advect::AdvectCase,
        /// Cells per edge of the unit square.
        #[arg(long, default_value_t = 200)]
        grid: usize,
        #[arg(long, value_enum, default_value = "isoadvector")]
        scheme: slmsim::studies::advect::AdvectScheme,
        /// Run every scheme (OpenFOAM's and the native ones) on the case and
        /// print one table (with --json: one array), with the speed ratio to interIsoFoam.
        #[arg(long)]
        compare: bool,
        /// MPI ranks (decomposePar, mpirun, reconstructPar).
        #[arg(long, default_value_t = 1)]
        np: usize,
        /// Courant number at the largest speed of the flow.
        #[arg(long, default_value_t = 0.5)]
        courant: f64,
        /// Where the cases, the CSV and the PNGs go.
        #[arg(long, default_value = "runs/bench-advect")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Exact particle-to-alpha construction: particles and (cell, particle) pairs per second.
    Alpha {
        /// Box edges in x and y, m.
        #[arg(long, default_value_t = 2.1e-3)]
        size_x: f64,
        #[arg(long, default_value_t = 0.7e-3)]
        size_y: f64,
        /// Powder layer thickness, m.
        #[arg(long, default_value_t = 60.0e-6)]
        layer: f64,
        /// Cell edge, m.
        #[arg(long, default_value_t = 2.0e-6)]
        cell_size: f64,
        /// Repeats (the best wall time is reported).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
    /// Native DEM on a triangle floor against the plate: the scene's layer-1
    /// powder settled on the substrate plate and on a bumpy STL floor of the
    /// same mean height, particle-steps per second and their ratio.
    Deposit {
        /// A scene with a [powder] section.
        scene: PathBuf,
        /// Bump amplitude of the STL floor, m.
        #[arg(long, default_value_t = 4.0e-6)]
        bump: f64,
        /// Settles of each floor, alternating (the fastest is kept).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
    /// Native conduction cell-updates per second against laplacianFoam.
    Conduction {
        /// Cells per edge of the cube grid.
        #[arg(long, default_value_t = 100)]
        n: usize,
        /// Time steps.
        #[arg(long, default_value_t = 100)]
        steps: usize,
        /// Skip the OpenFOAM run.
        #[arg(long)]
        no_openfoam: bool,
        /// Where the OpenFOAM case goes (default: a temporary directory).
        #[arg(long)]
        work_dir: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Native full-physics melt step (thermal two-phase flow): cell-updates
    /// per second and the time per phase.
    Melt {
        /// Cells along x (y and z get half as many each): 160 gives 160 x 80 x 80.
        #[arg(long, default_value_t = 160)]
        n: usize,
        /// Cell edge, m.
        #[arg(long, default_value_t = 2.5e-6)]
        cell_size: f64,
        /// Timed steps.
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Untimed steps first.
        #[arg(long, default_value_t = 3)]
        warmup: usize,
        /// Run the same case again with the flow solved only in the active
        /// region (default margin) and compare: speed-up and result change.
        #[arg(long)]
        active_region: bool,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The worker threads start now, so that a machine or a limit that
    // cannot give them is a plain error here, not a panic in the first
    // parallel loop.
    if let Err(e) = rayon::ThreadPoolBuilder::new().build_global() {
        eprintln!(
            "error: cannot start the worker threads ({e}): the machine, or a limit on the process (ulimit -v or -u, \
             a container), gives too little memory or too few threads; free memory, raise the limit, or set \
             RAYON_NUM_THREADS lower"
        );
        return ExitCode::from(EXIT_BAD_INPUT);
    }
    match cli.command {
        Command::Check { scene, json, calibrate } => check(&scene, json, calibrate),
        Command::Status { run_dir, json } => status(&run_dir, json),
        Command::Run { scene, out, resume, json, until, max_estimate, allow_oversubscribe } => {
            run(&scene, out, resume, json, until, Limits { max_estimate, allow_oversubscribe })
        }
        Command::Compare { which: Compare::Deposit { scene, out, json } } => {
            init_stderr_logging();
            compare_deposit(&scene, out, json)
        }
        Command::Compare { which: Compare::Melt { scene, out, json } } => {
            init_stderr_logging();
            compare_melt(&scene, out, json)
        }
        Command::Bench { which: Bench::Alpha { size_x, size_y, layer, cell_size, repeats, json } } => {
            init_stderr_logging();
            bench_alpha(size_x, size_y, layer, cell_size, repeats, json)
        }
        Command::Bench { which: Bench::Advect { case, grid, scheme, compare, np, courant, out, json } } => {
            init_stderr_logging();
            if compare {
                bench_advect_compare(case, grid, np, courant, &out, json)
            } else {
                bench_advect(case, grid, scheme, np, courant, &out, json)
            }
        }
        Command::Bench { which: Bench::Deposit { scene, bump, repeats, json } } => {
            init_stderr_logging();
            bench_deposit(&scene, bump, repeats, json)
        }
        Command::Bench { which: Bench::Melt { n, cell_size, steps, warmup, active_region, json } } => {
            init_stderr_logging();
            match bench_melt(n, cell_size, steps, warmup, active_region, json) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(EXIT_FAILURE)
                }
            }
        }
        Command::Study { which: Study::Convergence { scene, cell_sizes, dt, profile_height, out, progress, json } } => {
            init_stderr_logging();
            study_convergence(&scene, &cell_sizes, dt.as_deref(), profile_height, out, progress, json)
        }
        Command::Sweep { sweep, out, jobs, slurm, collect, json } => {
            init_stderr_logging();
            sweep_cmd(&sweep, out, jobs, slurm, collect, json)
        }
        Command::Validate { set, cell_size, model, absorption, only, calibrate, sets_dir, out, progress, json } => {
            init_stderr_logging();
            let opts = slmsim::studies::validate::ValidateOptions {
                cell_size,
                model,
                absorption,
                only,
                out: out.unwrap_or_else(|| PathBuf::from("runs/validate")),
                absorptivity: None,
                calibrate,
            };
            validate_cmd(set.as_deref(), &sets_dir, &opts, progress, json)
        }
        Command::Study { which: Study::Extremes { reduced, only, out, json } } => {
            init_stderr_logging();
            study_extremes(reduced, only.as_deref(), out, json)
        }
        Command::Bench { which: Bench::Conduction { n, steps, no_openfoam, work_dir, json } } => {
            init_stderr_logging();
            match bench_conduction(n, steps, no_openfoam, work_dir, json) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(EXIT_FAILURE)
                }
            }
        }
    }
}

fn init_stderr_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("SLMSIM_LOG").unwrap_or_else(|_| "warn".into());
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

fn load(scene: &Path) -> Result<Scene, ExitCode> {
    Scene::load(scene).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(EXIT_BAD_INPUT)
    })
}

fn check(path: &Path, json: bool, calibrate: bool) -> ExitCode {
    let scene = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let plan = match Plan::new(&scene) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    let supported = pipeline::check_supported(&scene).err().map(|e| e.to_string());
    let deposit_plan = if scene.spec.powder.is_some() {
        match pipeline::deposit::plan_deposit(&scene, &plan.grid, 1) {
            Ok(d) => Some(d),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(EXIT_BAD_INPUT);
            }
        }
    } else {
        None
    };
    let deposit = deposit_plan.as_ref().map(pipeline::deposit::DepositPlan::check);
    let estimate = match estimate_for(&scene, &plan, deposit_plan.as_ref(), calibrate) {
        Ok(e) => Some(e),
        Err(e) => {
            eprintln!("warning: no wall-time estimate: {e}");
            None
        }
    };
    if json {
        let v = serde_json::json!({
            "scene_file": path.display().to_string(),
            "scene": scene.spec,
            "material": scene.material,
            "scan_segments": scene.scan.segments.len(),
            "plan": plan,
            "deposit": deposit,
            "estimate": estimate,
            "memory": pipeline::plan::MemoryFit::of(&plan),
            "estimated_wall_time_s": estimate.as_ref().map(|e| e.estimated_wall_time_s),
            "runnable": supported.is_none(),
            "not_runnable_because": supported,
        });
        println!("{v}");
        return ExitCode::SUCCESS;
    }
    print_check(path, &scene, &plan, deposit.as_ref());
    if let Some(e) = &estimate {
        print_estimate(e);
    }
    if let Some(why) = supported {
        println!("\nnote: valid, but this build cannot run it yet: {why}");
    }
    ExitCode::SUCCESS
}

/// `check` as text: the resolved scene and material, the derived numbers
/// and the deposit.
fn print_check(path: &Path, scene: &Scene, plan: &Plan, deposit: Option<&pipeline::deposit::DepositCheck>) {
    println!("# {} — valid", path.display());
    if !scene.spec.title.is_empty() {
        println!("# {}", scene.spec.title);
    }
    println!("\n## Resolved scene");
    match toml::to_string_pretty(&scene.spec) {
        Ok(t) => println!("{t}"),
        Err(e) => println!("(cannot print as TOML: {e})"),
    }
    println!("## Resolved material ({})", scene.material.preset);
    match toml::to_string_pretty(&scene.material) {
        Ok(t) => println!("{t}"),
        Err(e) => println!("(cannot print as TOML: {e})"),
    }
    print_plan(scene, plan);
    if let Some(d) = deposit {
        println!("deposit (layer 1):");
        println!(
            "  particles         {} ({:.1} to {:.1} um), cloud {:e} to {:e} m",
            d.particles,
            d.smallest_diameter_m * 1e6,
            d.largest_diameter_m * 1e6,
            d.cloud_bottom_m,
            d.cloud_top_m
        );
        println!("  floor             {}", d.floor);
        println!(
            "  DEM dt            {:e} s (Rayleigh time of the smallest particle {:e} s)",
            d.dt_s, d.rayleigh_time_s
        );
        match &d.recoater {
            Some(r) => {
                println!("  recoater          {r}");
                println!(
                    "  settled no sooner {:e} s ({} steps: the pile's fall and the travel)",
                    d.min_time_s, d.min_steps
                );
            }
            None => println!("  settled no sooner {:e} s ({} steps: the cloud's fall)", d.min_time_s, d.min_steps),
        }
    }
}

/// The derived numbers of a plan: grid, memory, physics, limits, steps.
fn print_plan(scene: &Scene, plan: &Plan) {
    let g = plan.grid;
    println!("## Derived numbers");
    println!("grid                {} x {} x {} = {} cells of {:e} m", g.nx, g.ny, g.nz, plan.cells, g.cell_size);
    println!(
        "covered box         {:e} x {:e} x {:e} m",
        plan.covered_size_m[0], plan.covered_size_m[1], plan.covered_size_m[2]
    );
    let fit = pipeline::plan::MemoryFit::of(plan);
    match fit.available_bytes {
        Some(a) => println!(
            "memory (native)     {} of {} available now{}",
            pipeline::plan::human_bytes(plan.memory_bytes as f64),
            pipeline::plan::human_bytes(a as f64),
            if fit.fits { "" } else { ": does not fit; `run` refuses it without --allow-oversubscribe" }
        ),
        None => println!(
            "memory (native)     {} (available memory unknown)",
            pipeline::plan::human_bytes(plan.memory_bytes as f64)
        ),
    }
    println!("physics             {}", plan.physics.join(", "));
    let l = &scene.spec.laser;
    if plan.absorption == "fresnel" {
        let [n, k] = scene.material.refractive_index;
        println!(
            "absorption          fresnel: {} rays per step from the top of the box, up to {} bounces, n = {n}, k = {k} \
             (laser.absorptivity and laser.deposition unused)",
            l.rays, l.max_bounces
        );
    } else {
        println!(
            "absorption          constant: {} of the Gaussian flux ({})",
            l.constant_absorptivity(),
            l.deposition.name()
        );
    }
    if let Some(v) = plan.vof_scheme {
        println!(
            "interface           {v} (max Courant {}, surface tolerance {:e})",
            scene.spec.vof.max_courant, scene.spec.vof.surface_tolerance
        );
        let f = &scene.spec.flow;
        if f.active_region {
            println!("flow region         active: the molten metal + {} cells, up to the top", f.active_margin_cells);
        } else {
            println!("flow region         the whole domain (flow.active_region = false)");
        }
        if f.debris_cells > 0.0 {
            println!(
                "debris              fragments under {} cell volumes are removed and booked as spatter",
                f.debris_cells
            );
        } else {
            println!("debris              kept (flow.debris_cells = 0)");
        }
        println!("pressure solve      to a relative residual of {:e} (flow.pressure_tolerance)", f.pressure_tolerance);
        println!(
            "stage step          {} explicit limit(s) with dt = \"auto\", sub-steps within one (flow.stage_limits)",
            f.stage_limits
        );
    }
    println!("scan path           {} segments, ends at {:e} s", scene.scan.segments.len(), plan.scan_end_s);
    println!("end time            {:e} s", plan.end_time_s);
    println!("stability limits:");
    for l in &plan.limits {
        let mark = if l.name == plan.dt_set_by { "  <- sets dt" } else { "" };
        let applies = if l.applies { "applies" } else { "n/a (term off)" };
        println!("  {:<13} {:>12.4e} s  {:<15} {}{}", l.name, l.dt_s, applies, l.formula, mark);
    }
    println!("dt                  {:e} s (set by {})", plan.dt_s, plan.dt_set_by);
    println!("steps               {}", plan.steps);
    println!("laser travel/step   {:.4} beam radii", plan.laser_travel_per_step_radii);
    println!("cell updates        {:.3e}", plan.cell_updates);
}

/// This machine's throughput: the cache when it holds what the scene needs,
/// else measured now (and cached).
fn throughput_for(
    scene: &Scene,
    refresh: bool,
) -> Result<(estimate::Throughput, PathBuf), slmsim::studies::calibrate::CalibrateError> {
    let path = estimate::cache_path();
    let needs = estimate::EngineNeeds::of(scene);
    let cached = if refresh { None } else { estimate::load_cached(&path) };
    if let Some(t) = cached.as_ref().filter(|t| !needs.missing_in(t)) {
        return Ok((t.clone(), path));
    }
    eprintln!("measuring this machine's throughput with the real stages (once; cached in {})", path.display());
    let started = std::time::Instant::now();
    let t = slmsim::studies::calibrate::calibrate(cached, needs)?;
    eprintln!("  measured in {:.1} s", started.elapsed().as_secs_f64());
    for n in &t.engines_not_measured {
        eprintln!("  not measured: {n}");
    }
    if let Err(e) = estimate::store(&path, &t) {
        eprintln!("warning: {}: cannot cache the throughput: {e}", path.display());
    }
    Ok((t, path))
}

fn estimate_for(
    scene: &Scene,
    plan: &Plan,
    deposit: Option<&pipeline::deposit::DepositPlan>,
    refresh: bool,
) -> Result<estimate::Estimate, slmsim::studies::calibrate::CalibrateError> {
    let (t, path) = throughput_for(scene, refresh)?;
    Ok(estimate::estimate(scene, plan, deposit, &t, &path))
}

fn status(dir: &Path, json: bool) -> ExitCode {
    let st = match pipeline::status::status(dir) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    if json {
        println!("{}", serde_json::to_string(&st).unwrap_or_default());
        return ExitCode::SUCCESS;
    }
    println!("run directory {} (scene {}: {})", st.run_dir.display(), st.scene_file, st.title);
    let idle =
        st.log_idle_s.map_or(String::new(), |s| format!("; log last written {} ago", estimate::human_duration(s)));
    println!("state: {}, {} layer(s){idle}", st.state, st.layers);
    for d in &st.stages_done {
        println!(
            "  done: layer {} {:<8} {:<9} {}",
            d.layer,
            d.stage,
            d.backend,
            estimate::human_duration(d.wall_time_s)
        );
    }
    if let Some(u) = &st.under_way {
        let mut line = format!("  next: layer {} {}", u.layer, u.stage);
        if let (Some(t), Some(e)) = (u.simulated_time_s, u.end_time_s) {
            line += &format!(
                ", checkpoint at t = {t:.4e} of {e:.4e} s ({:.0} %), {} steps, {} wall",
                100.0 * u.fraction_done.unwrap_or(0.0),
                u.steps.unwrap_or(0),
                estimate::human_duration(u.wall_time_s.unwrap_or(0.0))
            );
        }
        println!("{line}");
        if let Some(r) = &u.last_history_row {
            println!(
                "  last history row: t = {:.4e} s, laser at ({:.1}, {:.1}) um, peak {:.0} K, melt pool {:.1} x {:.1} x {:.1} um",
                r.time_s,
                r.laser_x_m * 1e6,
                r.laser_y_m * 1e6,
                r.peak_temperature_k,
                r.melt_length_m * 1e6,
                r.melt_width_m * 1e6,
                r.melt_depth_m * 1e6
            );
        }
    }
    println!("wall time so far: {}", estimate::human_duration(st.wall_time_done_s));
    match st.estimated_wall_time_left_s {
        Some(t) => println!("estimated time left on this machine: {}", estimate::human_duration(t)),
        None => println!("estimated time left: unknown (no cached throughput; `slmsim check` measures it)"),
    }
    if let Some(e) = &st.last_error {
        println!("last error in the log: {e}");
    }
    ExitCode::SUCCESS
}

/// What `compare melt` will take: the melt stage on both sides of the
/// matched scene (`None` when a side cannot be estimated).
fn compare_melt_estimate(scene: &Scene) -> Option<String> {
    let (matched, _) = slmsim::studies::compare_melt::matched_scene(scene);
    let foam = slmsim::studies::scene_edit::with_values(&matched, &[("backend.melt", "openfoam".into())]).ok()?;
    let melt = |s: &Scene| {
        let plan = Plan::new(s).ok()?;
        let e = estimate_for(s, &plan, None, false).ok()?;
        e.stages.iter().find(|st| st.stage == "melt").and_then(|st| st.estimated_wall_time_s)
    };
    let native = melt(&matched)?;
    let reference = melt(&foam).map_or("not measured here".to_string(), estimate::human_duration);
    Some(format!(
        "estimated on this machine: native melt {}, OpenFOAM melt {reference}",
        estimate::human_duration(native)
    ))
}

fn print_estimate(e: &estimate::Estimate) {
    println!("## Estimated wall time on this machine");
    for s in &e.stages {
        let each = s.per_layer_s.map_or("not measured here".to_string(), estimate::human_duration);
        let all = s.estimated_wall_time_s.map_or(String::new(), |t| {
            if s.layers > 1 {
                format!("  ({} layers: {})", s.layers, estimate::human_duration(t))
            } else {
                String::new()
            }
        });
        println!("  {:<8} {:<9} {each:>12}{all}   {}", s.stage, s.backend, s.basis);
    }
    let bound = if e.complete { "" } else { " at least (an engine is not measured here)" };
    println!("  total              {:>12}{bound}", estimate::human_duration(e.estimated_wall_time_s));
    println!("  (from {}; `check --calibrate` measures again)", e.throughput_file.display());
}

/// The scene at `path`, refused (exit 2) without a `[powder]` section,
/// which `purpose` ("to compare deposition") needs.
fn load_with_powder(path: &Path, purpose: &str) -> Result<Scene, ExitCode> {
    let scene = load(path)?;
    if scene.spec.powder.is_none() {
        eprintln!("error: {}: powder: (missing): a [powder] section is needed {purpose}", path.display());
        return Err(ExitCode::from(EXIT_BAD_INPUT));
    }
    Ok(scene)
}

fn bench_deposit(path: &Path, bump: f64, repeats: usize, json: bool) -> ExitCode {
    use slmsim::studies::deposit_bench::{deposit_bench, DepositBenchSetup};
    let scene = match load_with_powder(path, "to bench deposition") {
        Ok(s) => s,
        Err(c) => return c,
    };
    let r = match deposit_bench(&scene, DepositBenchSetup { bump_m: bump, repeats }) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return ExitCode::from(EXIT_FAILURE);
        }
    };
    if json {
        println!("{}", serde_json::to_string(&r).unwrap_or_default());
        return ExitCode::SUCCESS;
    }
    println!(
        "native DEM, {} particles, {} threads; STL floor {} triangles ({:.1} um cells, bumps {:.1} um)",
        r.plate.particles,
        r.threads,
        r.stl.triangles,
        r.stl_cell_m * 1e6,
        r.bump_m * 1e6
    );
    for f in [&r.plate, &r.stl] {
        println!(
            "  {:<6} {:>8} steps  {:>8.2} s  {:.3e} particle-steps/s  packing {:.3}  top {:.2} um",
            f.floor,
            f.steps,
            f.wall_time_s,
            f.particle_steps_per_s,
            f.packing_fraction,
            f.mean_top_height_m * 1e6
        );
    }
    println!("  cost per particle-step, STL / plate: {:.2}", r.stl_over_plate_cost);
    ExitCode::SUCCESS
}

fn compare_deposit(path: &Path, out: Option<PathBuf>, json: bool) -> ExitCode {
    let scene = match load_with_powder(path, "to compare deposition") {
        Ok(s) => s,
        Err(c) => return c,
    };
    let stem = path.file_stem().map_or("scene".into(), |s| s.to_string_lossy().to_string());
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("compare-deposit-{stem}")));
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    match slmsim::studies::compare_deposit::compare_deposit(&scene, &out, &cancel) {
        Ok(rows) => {
            if json {
                println!("{}", serde_json::to_string(&rows).unwrap_or_default());
            } else {
                println!(
                    "same {} particles, same contact model and dt; outputs in {}",
                    rows[0].particles,
                    out.display()
                );
                println!(
                    "{:<9} {:>9} {:>12} {:>8} {:>11} {:>11} {:>9} {:>10} {:>10} {:>13}",
                    "backend",
                    "packing",
                    "top [um]",
                    "coord",
                    "segregation",
                    "KE [J]",
                    "overlap",
                    "steps",
                    "wall [s]",
                    "particle-st/s"
                );
                for r in &rows {
                    println!(
                        "{:<9} {:>9.4} {:>12.2} {:>8.3} {:>11.4} {:>11.2e} {:>9.2e} {:>10} {:>10.2} {:>13.3e}",
                        r.backend,
                        r.packing_fraction,
                        r.mean_top_height_m * 1e6,
                        r.coordination_number,
                        r.segregation_index,
                        r.kinetic_energy_j,
                        r.max_overlap_rel,
                        r.steps,
                        r.wall_time_s,
                        r.particle_steps_per_s
                    );
                }
                if let [a, b] = rows.as_slice() {
                    println!(
                        "native / liggghts: packing {:+.2} %, top height {:+.2} %, coordination {:+.2} %, speed {:.2}x",
                        100.0 * (a.packing_fraction / b.packing_fraction - 1.0),
                        100.0 * (a.mean_top_height_m / b.mean_top_height_m - 1.0),
                        100.0 * (a.coordination_number / b.coordination_number - 1.0),
                        a.particle_steps_per_s / b.particle_steps_per_s
                    );
                }
                println!("packing profiles: {}", out.join("packing_compare.png").display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

fn compare_melt(path: &Path, out: Option<PathBuf>, json: bool) -> ExitCode {
    let scene = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let stem = path.file_stem().map_or("scene".into(), |s| s.to_string_lossy().to_string());
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("compare-melt-{stem}")));
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst));
    }
    if let Some(line) = compare_melt_estimate(&scene) {
        eprintln!("{line}");
    }
    match slmsim::studies::compare_melt::compare_melt(&scene, &out, &cancel) {
        Ok(c) => {
            if json {
                println!("{}", serde_json::to_string(&c.rows).unwrap_or_default());
                return ExitCode::SUCCESS;
            }
            let r0 = &c.rows[0];
            println!(
                "same {} cells, dt = {:.3e} s; physics {:?} (switched off for both: {:?}); outputs in {}",
                r0.cells,
                r0.dt_s,
                c.models,
                c.dropped_models,
                out.display()
            );
            println!("melt pool (T >= T_l) over time:");
            println!(
                "{:>10} | {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} {:>8}",
                "", "native", "", "", "", "openfoam", "", "", ""
            );
            println!(
                "{:>10} | {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} {:>8}",
                "t [us]", "L [um]", "W [um]", "D [um]", "Tmax [K]", "L [um]", "W [um]", "D [um]", "Tmax [K]"
            );
            if let [a, b] = c.rows.as_slice() {
                // The same instants in both (OpenFOAM names its time directories with
                // its own rounding): the nearest sample within half an interval.
                let gap = a.history.windows(2).map(|w| w[1].time_s - w[0].time_s).fold(f64::INFINITY, f64::min);
                for sa in &a.history {
                    let near = b
                        .history
                        .iter()
                        .min_by(|x, y| (x.time_s - sa.time_s).abs().total_cmp(&(y.time_s - sa.time_s).abs()));
                    let Some(sb) = near.filter(|s| (s.time_s - sa.time_s).abs() < 0.5 * gap) else {
                        continue;
                    };
                    println!(
                        "{:>10.2} | {:>8.1} {:>8.1} {:>8.1} {:>8.0} | {:>8.1} {:>8.1} {:>8.1} {:>8.0}",
                        sa.time_s * 1e6,
                        sa.melt_length_m * 1e6,
                        sa.melt_width_m * 1e6,
                        sa.melt_depth_m * 1e6,
                        sa.peak_temperature_k,
                        sb.melt_length_m * 1e6,
                        sb.melt_width_m * 1e6,
                        sb.melt_depth_m * 1e6,
                        sb.peak_temperature_k
                    );
                }
            }
            println!(
                "{:<9} {:>8} {:>8} {:>8} {:>9} {:>11} {:>11} {:>9} {:>7} {:>9} {:>11}",
                "backend",
                "L [um]",
                "W [um]",
                "D [um]",
                "Tmax [K]",
                "mass chg",
                "E_abs [J]",
                "|U|max",
                "steps",
                "wall [s]",
                "cell-st/s"
            );
            for r in &c.rows {
                println!(
                    "{:<9} {:>8.1} {:>8.1} {:>8.1} {:>9.0} {:>11.3e} {:>11.4e} {:>9.3} {:>7} {:>9.2} {:>11.3e}",
                    r.backend,
                    r.melt_length_m * 1e6,
                    r.melt_width_m * 1e6,
                    r.melt_depth_m * 1e6,
                    r.peak_temperature_k,
                    r.metal_mass_change_rel,
                    r.energy_absorbed_j,
                    r.max_speed_m_s,
                    r.steps,
                    r.wall_time_s,
                    r.cell_steps_per_s
                );
            }
            if let [a, b] = c.rows.as_slice() {
                println!(
                    "openfoam / native: width {:+.1} %, depth {:+.1} %, length {:+.1} %, peak T {:+.1} %, speed {:.2}x",
                    100.0 * (b.melt_width_m / a.melt_width_m - 1.0),
                    100.0 * (b.melt_depth_m / a.melt_depth_m - 1.0),
                    100.0 * (b.melt_length_m / a.melt_length_m - 1.0),
                    100.0 * (b.peak_temperature_k / a.peak_temperature_k - 1.0),
                    b.cell_steps_per_s / a.cell_steps_per_s
                );
            }
            for f in &c.files {
                println!("  {}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

fn bench_alpha(size_x: f64, size_y: f64, layer: f64, cell_size: f64, repeats: usize, json: bool) -> ExitCode {
    for (name, v, hi) in [("--size-x", size_x, 0.1), ("--size-y", size_y, 0.1), ("--layer", layer, 0.01)] {
        if !(v.is_finite() && v > 0.0 && v <= hi) {
            eprintln!("error: {name} = {v}: allowed (0, {hi}] m");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    }
    let cells = size_x * size_y * (layer + 100e-6) / cell_size.powi(3);
    if !(cell_size.is_finite() && cell_size > 0.0 && cells < 1.0e9) {
        eprintln!("error: --cell-size = {cell_size}: allowed > 0 m, with fewer than 1e9 cells ({cells:.2e} asked)");
        return ExitCode::from(EXIT_BAD_INPUT);
    }
    let setup = slmsim::studies::alpha_bench::AlphaBenchSetup {
        size_xy: [size_x, size_y],
        layer_thickness: layer,
        cell_size,
        fill_fraction: 0.5,
        repeats,
    };
    let r = slmsim::studies::alpha_bench::run_alpha_bench(&setup);
    if json {
        println!("{}", serde_json::to_string(&r).unwrap_or_default());
    } else {
        println!("particles                 {}", r.particles);
        println!("cells                     {} ({:.1} um)", r.cells, r.cell_size_m * 1e6);
        println!("threads                   {}", r.threads);
        println!("wall time                 {:.4} s (best of {repeats})", r.wall_time_s);
        println!("particles/s               {:.3e}", r.particles_per_s);
        println!("(cell, particle) pairs/s  {:.3e} ({} pairs)", r.cell_sphere_pairs_per_s, r.cell_sphere_pairs);
        println!("particles x cells/s       {:.3e}", r.particle_cells_per_s);
        println!("metal volume error        {:.2e} (relative)", r.volume_error_rel);
    }
    ExitCode::SUCCESS
}

/// What `run` checks before it starts.
struct Limits {
    /// `--max-estimate`, s.
    max_estimate: f64,
    /// `--allow-oversubscribe`.
    allow_oversubscribe: bool,
}

fn run(
    path: &Path,
    out: Option<PathBuf>,
    resume: bool,
    json: bool,
    until: Option<pipeline::Stage>,
    limits: Limits,
) -> ExitCode {
    let scene = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    // A plan that fails is reported by `run_scene`; without one there is
    // nothing to check here.
    let estimated = match Plan::new(&scene) {
        Ok(plan) => {
            if let Err(code) = refuse_beyond_memory(path, &plan, limits.allow_oversubscribe) {
                return code;
            }
            match refuse_beyond_estimate(path, &scene, &plan, limits.max_estimate) {
                Ok(e) => e,
                Err(code) => return code,
            }
        }
        Err(_) => None,
    };
    let out = out.unwrap_or_else(|| pipeline::default_out(path));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: {}: {e}", out.display());
        return ExitCode::from(EXIT_BAD_INPUT);
    }
    if let Err(e) = init_file_logging(&out) {
        eprintln!("error: {e:#}");
        return ExitCode::from(EXIT_FAILURE);
    }
    if let Some(e) = estimated {
        tracing::info!(estimated_wall_time_s = e, "estimated wall time {}", estimate::human_duration(e));
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        if let Err(e) = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst)) {
            tracing::warn!("no Ctrl-C handler: {e}");
        }
    }
    let bar = melt_progress_bar();
    let mut progress = |layer: u32, p: pipeline::melt::StepProgress| {
        bar.set_prefix(layer.to_string());
        bar.set_length(p.steps);
        bar.set_position(p.step);
        bar.set_message(format!("t = {:.3e} s", p.time_s));
    };
    let result = pipeline::run_scene(
        &scene,
        RunOptions {
            out: out.clone(),
            resume,
            cancel: &cancel,
            progress: &mut progress,
            deposit_bar: Some(bar.clone()),
            until,
        },
    );
    bar.finish_and_clear();
    match result {
        Ok(report) => {
            if json {
                println!("{}", serde_json::to_string(&report).unwrap_or_default());
            } else {
                print_run_report(&report);
            }
            ExitCode::SUCCESS
        }
        Err(e) => run_failed(&e),
    }
}

/// The run's summary as text: stages, per-layer melt and surface figures.
fn print_run_report(report: &pipeline::RunReport) {
    println!("run directory: {}", report.run_dir.display());
    for s in &report.stages_skipped {
        println!("  skipped (complete): {s}");
    }
    for s in &report.stages_run {
        println!("  ran: {s}");
    }
    for (i, m) in report.melt.iter().enumerate() {
        println!(
            "  layer {}: {} steps, {:.2} s wall, {:.3e} cell-updates/s, peak {:.0} K, melt pool up to {:.1} x {:.1} x {:.1} um (L x W x D), energy balance error {:.1e}",
            i + 1,
            m.steps,
            m.wall_time_s,
            m.cell_updates_per_s,
            m.peak_temperature_k,
            m.max_melt.length_m * 1e6,
            m.max_melt.width_m * 1e6,
            m.max_melt.depth_m * 1e6,
            m.energy_balance_error
        );
    }
    for (i, m) in report.melt.iter().enumerate() {
        for w in &m.warnings {
            println!("  layer {} warning: {w}", i + 1);
        }
    }
    for l in &report.layers {
        // A bare plate has no powder: no particle counts and no
        // relative density of a powder layer to report.
        let powder = if l.particles == 0 {
            "no powder".to_string()
        } else {
            format!("{} of {} particles unmelted", l.unmelted_particles, l.particles)
        };
        println!(
            "  layer {} surface: Sa {:.2} um, Sq {:.2} um over the scanned area, {} pores ({:.3e} m3), {powder}, relative density {}",
            l.layer,
            l.roughness.sa_m * 1e6,
            l.roughness.sq_m * 1e6,
            l.pores,
            // + 0.0 prints an empty sum's -0 as 0.
            l.pore_volume_m3 + 0.0,
            or_na(l.relative_density, 3)
        );
    }
    if !report.layers.is_empty() {
        println!("  per layer and track: {}", report.run_dir.join("layers.csv").display());
    }
}

/// Report a failed run (log and stderr, with the storage fault's advice)
/// and the exit code it ends with.
fn run_failed(e: &pipeline::PipelineError) -> ExitCode {
    tracing::error!("{e}");
    eprintln!("error: {e}");
    if let Some(fault) = e.storage_fault() {
        tracing::error!("{fault}");
        eprintln!("  {fault}");
    }
    if e.is_interrupted() {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if e.is_bad_input() {
        ExitCode::from(EXIT_BAD_INPUT)
    } else {
        ExitCode::from(EXIT_FAILURE)
    }
}

/// The melt stage's progress bar (the deposit stage reuses it).
/// The step bar of a study's runs (`{prefix}` names the run), hidden unless `show`.
fn study_progress_bar(show: bool) -> indicatif::ProgressBar {
    let bar = if show { indicatif::ProgressBar::new(0) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} steps  {msg}  ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

fn melt_progress_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("layer {prefix} [{bar:40}] {pos}/{len} steps  {msg}  ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// A number with `digits` decimals, or "n/a" when it is not finite (a
/// quantity that does not apply to this run, such as the relative density
/// of a layer without powder).
fn or_na(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "n/a".into()
    }
}

/// Refuses, naming both numbers and the override, a plan whose memory
/// estimate exceeds what the machine has available now.
fn refuse_beyond_memory(path: &Path, plan: &Plan, allow: bool) -> Result<(), ExitCode> {
    let fit = pipeline::plan::MemoryFit::of(plan);
    let Some(available) = fit.available_bytes else { return Ok(()) };
    if fit.fits {
        return Ok(());
    }
    let (need, have) =
        (pipeline::plan::human_bytes(plan.memory_bytes as f64), pipeline::plan::human_bytes(available as f64));
    if allow {
        eprintln!(
            "warning: {}: the plan needs about {need} and {have} is available; starting (--allow-oversubscribe)",
            path.display()
        );
        return Ok(());
    }
    eprintln!(
        "error: {}: the plan needs about {need} ({} bytes: {} cells) and this machine has {have} ({available} bytes) \
         available now; use larger cells or a smaller domain (mesh.cell_size, domain.size), free memory, or pass \
         --allow-oversubscribe to start anyway",
        path.display(),
        plan.memory_bytes,
        plan.cells
    );
    Err(ExitCode::from(EXIT_BAD_INPUT))
}

/// The run's estimated wall time (`None` when it cannot be made: the
/// deposit plan fails, which `run_scene` reports, or no throughput could be
/// measured); refuses, naming the estimate and the override, beyond
/// `max_estimate` seconds; warns past an hour.
fn refuse_beyond_estimate(path: &Path, scene: &Scene, plan: &Plan, max_estimate: f64) -> Result<Option<f64>, ExitCode> {
    let deposit = match scene.spec.powder {
        Some(_) => match pipeline::deposit::plan_deposit(scene, &plan.grid, 1) {
            Ok(d) => Some(d),
            Err(_) => return Ok(None),
        },
        None => None,
    };
    let e = match estimate_for(scene, plan, deposit.as_ref(), false) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("warning: no wall-time estimate: {e}");
            return Ok(None);
        }
    };
    let total = e.estimated_wall_time_s;
    let largest = e
        .stages
        .iter()
        .filter_map(|s| s.estimated_wall_time_s.map(|t| (t, s)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(String::new(), |(t, s)| {
            format!("; most of it the {} stage, {}: {}", s.stage, estimate::human_duration(t), s.basis)
        });
    if total > max_estimate {
        eprintln!(
            "error: {}: the run is estimated at {} ({total:.3e} s) on this machine{largest}; that is beyond \
             --max-estimate {}. Shorten the plan (time.dt, time.end, mesh.cell_size, domain.size; `slmsim check` \
             prints it), or raise the limit: --max-estimate {:.0}s (or none)",
            path.display(),
            estimate::human_duration(total),
            estimate::human_duration(max_estimate),
            (total * 1.1).ceil()
        );
        return Err(ExitCode::from(EXIT_BAD_INPUT));
    }
    if total > estimate::WARN_ESTIMATE_S {
        eprintln!(
            "warning: {}: the run is estimated at {} on this machine{largest}",
            path.display(),
            estimate::human_duration(total)
        );
    }
    Ok(Some(total))
}

/// Log INFO and above to `<out>/slmsim.log`, warnings also to stderr.
fn init_file_logging(out: &Path) -> anyhow::Result<()> {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;
    let path = out.join("slmsim.log");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("{}", path.display()))?;
    let file_layer = tracing_subscriber::fmt::layer()
        .with_ansi(false)
        .with_writer(std::sync::Mutex::new(file))
        .with_filter(tracing_subscriber::filter::LevelFilter::INFO);
    let stderr_layer = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(tracing_subscriber::filter::LevelFilter::WARN);
    let _ = tracing_subscriber::registry().with(file_layer).with(stderr_layer).try_init();
    Ok(())
}

fn bench_conduction(
    n: usize,
    steps: usize,
    no_openfoam: bool,
    work_dir: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<()> {
    let tmp;
    let dir = match work_dir {
        Some(d) => d,
        None => {
            tmp = std::env::temp_dir().join(format!("slmsim-bench-{}", std::process::id()));
            tmp
        }
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
    let r = slmsim::studies::bench::conduction(n, steps, &dir, no_openfoam);
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!("conduction step, {} cells, {} steps, dt {:e} s, {} threads", r.cells, r.steps, r.dt_s, r.threads);
        for c in &r.native_cases {
            println!(
                "  native {:<16} {:>8.3} s  {:.3e} cell-updates/s",
                c.material, c.wall_time_s, c.cell_updates_per_s
            );
        }
        match (r.laplacianfoam_wall_time_s, r.laplacianfoam_cell_updates_per_s, r.speed_ratio) {
            (Some(w), Some(c), Some(q)) => {
                println!("  laplacianFoam           {w:>8.3} s  {c:.3e} cell-updates/s");
                println!("  speed ratio native/laplacianFoam: {q:.1}x");
            }
            _ => println!("  laplacianFoam skipped: {}", r.laplacianfoam_skipped.as_deref().unwrap_or("?")),
        }
    }
    Ok(())
}

fn bench_melt(n: usize, cell_size: f64, steps: usize, warmup: usize, active: bool, json: bool) -> anyhow::Result<()> {
    use slmsim::studies::melt_bench::{melt, MeltBench, MeltBenchSetup};
    if !(cell_size.is_finite() && cell_size > 0.0) {
        anyhow::bail!("--cell-size must be positive, got {cell_size}");
    }
    let setup = MeltBenchSetup { cells: [n, n / 2, n / 2], cell_size, steps, warmup, ..Default::default() };
    let r = melt(&setup)?;
    let a = if active {
        let region = slmsim::native::flow::active::ActiveRegion::default();
        Some(melt(&MeltBenchSetup { active_region: Some(region), ..setup })?)
    } else {
        None
    };
    let rel = |x: f64, y: f64| (y - x) / x.abs().max(f64::MIN_POSITIVE);
    if json {
        let mut v = serde_json::to_value(&r)?;
        if let (Some(a), Some(o)) = (&a, v.as_object_mut()) {
            let mut av = serde_json::to_value(a)?;
            if let Some(ao) = av.as_object_mut() {
                ao.insert("speedup".into(), (r.wall_time_s / a.wall_time_s).into());
                ao.insert("kinetic_energy_rel_diff".into(), rel(r.kinetic_energy_j, a.kinetic_energy_j).into());
                ao.insert("peak_temperature_rel_diff".into(), rel(r.peak_temperature_k, a.peak_temperature_k).into());
            }
            o.insert("active_region".into(), av);
        }
        println!("{}", serde_json::to_string(&v)?);
        return Ok(());
    }
    let show = |what: &str, r: &MeltBench| {
        println!(
            "melt step (full physics, {what}), {} x {} x {} = {} cells, {} steps, dt {:.3e} s, {} threads",
            setup.cells[0], setup.cells[1], setup.cells[2], r.cells, r.steps, r.dt_s, r.threads
        );
        println!(
            "  wall {:.3} s  {:.3e} cell-updates/s  {:.3e} per core  {:.1} pressure iterations/step",
            r.wall_time_s, r.cell_updates_per_s, r.cell_updates_per_s_per_core, r.pressure_iterations_per_step
        );
        println!(
            "  max speed {:.6e} m/s, kinetic energy {:.12e} J, {} liquid cells, peak T {:.1} K, flow in {:.1} % of the cells",
            r.max_speed_m_s,
            r.kinetic_energy_j,
            r.liquid_cells,
            r.peak_temperature_k,
            100.0 * r.region_fraction_mean
        );
        let p = &r.profile;
        for (name, s) in [
            ("interface (VOF)", p.interface_s),
            ("curvature", p.curvature_s),
            ("thermal", p.thermal_s),
            ("predictor", p.predictor_s),
            ("forces + assembly", p.forces_s),
            ("pressure", p.pressure_s),
            ("other", p.other_s),
        ] {
            println!("  {name:<18} {s:>8.3} s  {:>5.1} %", 100.0 * s / r.wall_time_s);
        }
        let b = &r.bandwidth;
        println!(
            "  memory traffic (estimate) {:.0} B per cell update; STREAM {:.1} GB/s; at that bandwidth {:.3e} per core",
            r.bytes_per_cell_update, r.stream_bandwidth_gb_s, r.bandwidth_bound_cell_updates_per_s_per_core
        );
        for (name, t) in [
            ("interface (VOF)", &b.interface),
            ("curvature", &b.curvature),
            ("thermal", &b.thermal),
            ("predictor", &b.predictor),
            ("forces + assembly", &b.forces),
            ("pressure", &b.pressure),
            ("other", &b.other),
        ] {
            println!(
                "  {name:<18} {:>6.0} B/cell  {:>5.1} GB/s  {:>5.1}x the bandwidth bound",
                t.bytes_per_cell, t.achieved_gb_s, t.times_bound
            );
        }
    };
    show("whole domain", &r);
    if let Some(a) = &a {
        show("active region", a);
        println!(
            "active region: {:.2}x faster; kinetic energy {:+.2e}, peak T {:+.2e} relative to the whole domain",
            r.wall_time_s / a.wall_time_s,
            rel(r.kinetic_energy_j, a.kinetic_energy_j),
            rel(r.peak_temperature_k, a.peak_temperature_k)
        );
    }
    Ok(())
}

fn bench_advect(
    case: slmsim::studies::advect::AdvectCase,
    grid: usize,
    scheme: slmsim::studies::advect::AdvectScheme,
    np: usize,
    courant: f64,
    out: &Path,
    json: bool,
) -> ExitCode {
    use slmsim::studies::advect::{append_csv, run, AdvectError, AdvectSetup};
    let cancel = match bench_advect_prepare(courant, out) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let setup = AdvectSetup { case, scheme, grid, np, courant };
    let bar = indicatif::ProgressBar::new(slmsim::engines::runner::PROGRESS_UNITS);
    let control = slmsim::engines::runner::RunControl::new()
        .cancel_flag(&cancel)
        .on_line(slmsim::engines::runner::openfoam_time_progress(bar.clone(), 0.0, case.end_time()));
    let result = run(&setup, out, &control);
    bar.finish_and_clear();
    match result {
        Ok(r) => {
            if let Err(e) = append_csv(&out.join("advect.csv"), &r) {
                eprintln!("warning: {e}");
            }
            if json {
                println!("{}", serde_json::to_string(&r).unwrap_or_default());
            } else {
                println!(
                    "{} {} {}x{} np {}: E = {:.5}, mass change {:.3e}, alpha in [{:.3e}, {:.9}], {} steps, {:.2} s, {:.3e} cell-steps/s",
                    r.case, r.scheme, r.grid, r.grid, r.np, r.shape_error, r.mass_change_rel, r.alpha_min, r.alpha_max,
                    r.steps, r.wall_time_s, r.cell_steps_per_s
                );
                if let Some(p) = &r.png {
                    println!("contours: {}", p.display());
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                AdvectError::NativeNotYet(_)
                | AdvectError::Grid(_)
                | AdvectError::Ranks(_)
                | AdvectError::PeriodicRanks(_)
                | AdvectError::NotInstalled => ExitCode::from(EXIT_BAD_INPUT),
                _ => ExitCode::from(EXIT_FAILURE),
            }
        }
    }
}

fn bench_advect_compare(
    case: slmsim::studies::advect::AdvectCase,
    grid: usize,
    np: usize,
    courant: f64,
    out: &Path,
    json: bool,
) -> ExitCode {
    use slmsim::studies::advect::{append_csv, run, AdvectScheme, AdvectSetup};
    let cancel = match bench_advect_prepare(courant, out) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let control = slmsim::engines::runner::RunControl::new().cancel_flag(&cancel);
    let schemes =
        [AdvectScheme::Isoadvector, AdvectScheme::Mules, AdvectScheme::NativeIsoadvector, AdvectScheme::NativePlic];
    let mut rows = Vec::new();
    for scheme in schemes {
        let setup = AdvectSetup { case, scheme, grid, np, courant };
        match run(&setup, out, &control) {
            Ok(r) => {
                let _ = append_csv(&out.join("advect.csv"), &r);
                rows.push(r);
            }
            Err(e) => eprintln!("warning: {} skipped: {e}", scheme.name()),
        }
    }
    let reference = rows.iter().find(|r| r.scheme == "isoadvector").map(|r| r.cell_steps_per_s);
    let table: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(r).unwrap_or_default();
            v["speed_ratio_to_interisofoam"] =
                reference.map_or(serde_json::Value::Null, |c| (r.cell_steps_per_s / c).into());
            v
        })
        .collect();
    if json {
        println!("{}", serde_json::Value::Array(table));
    } else {
        println!("{} on {grid} x {grid}, Courant {courant}", case.name());
        println!(
            "{:<20} {:>9} {:>11} {:>12} {:>12} {:>9} {:>13} {:>9}",
            "scheme", "E", "mass", "alpha_min", "alpha_max", "wall s", "cell-steps/s", "speed"
        );
        for (r, v) in rows.iter().zip(&table) {
            println!(
                "{:<20} {:>9.5} {:>11.2e} {:>12.3e} {:>12.9} {:>9.2} {:>13.3e} {:>9}",
                r.scheme,
                r.shape_error,
                r.mass_change_rel,
                r.alpha_min,
                r.alpha_max,
                r.wall_time_s,
                r.cell_steps_per_s,
                v["speed_ratio_to_interisofoam"].as_f64().map_or("-".to_string(), |x| format!("{x:.1}x"))
            );
        }
    }
    if rows.is_empty() {
        ExitCode::from(EXIT_FAILURE)
    } else {
        ExitCode::SUCCESS
    }
}

/// Check the shared options of `bench advect`, create `out`, and install the
/// Ctrl-C flag the engine runner polls.
fn bench_advect_prepare(courant: f64, out: &Path) -> Result<Arc<AtomicBool>, ExitCode> {
    if !(courant > 0.0 && courant <= 1.0) {
        eprintln!("error: --courant {courant} must be in (0, 1]");
        return Err(ExitCode::from(EXIT_BAD_INPUT));
    }
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("error: {}: {e}", out.display());
        return Err(ExitCode::from(EXIT_BAD_INPUT));
    }
    let cancel = Arc::new(AtomicBool::new(false));
    let c = cancel.clone();
    if let Err(e) = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst)) {
        tracing::warn!("no Ctrl-C handler: {e}");
    }
    Ok(cancel)
}

fn cancel_flag() -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    let c = cancel.clone();
    if let Err(e) = ctrlc::set_handler(move || c.store(true, Ordering::SeqCst)) {
        tracing::warn!("no Ctrl-C handler: {e}");
    }
    cancel
}

fn study_convergence(
    path: &Path,
    cell_sizes: &str,
    dt: Option<&str>,
    profile_height: Option<f64>,
    out: Option<PathBuf>,
    show_progress: bool,
    json: bool,
) -> ExitCode {
    use slmsim::studies::convergence::{run_study, ConvergenceSetup};
    let scene = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let (cell_sizes, dt) = match convergence_args(&scene, cell_sizes, dt, profile_height) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let stem = path.file_stem().map_or("scene".into(), |s| s.to_string_lossy().to_string());
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("study-convergence-{stem}")));
    let cancel = cancel_flag();
    let bar = study_progress_bar(show_progress);
    let n = cell_sizes.len();
    let mut progress = |k: usize, h: f64, p: pipeline::melt::StepProgress| {
        bar.set_prefix(format!("grid {}/{n} ({:.2} um)", k + 1, h * 1e6));
        bar.set_length(p.steps);
        bar.set_position(p.step);
        bar.set_message(format!("t = {:.3e} s", p.time_s));
    };
    let setup = ConvergenceSetup { cell_sizes, dt, out: out.clone(), profile_height };
    let result = run_study(&scene, &setup, &cancel, &mut progress);
    bar.finish_and_clear();
    let report = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(if e.is_interrupted() {
                EXIT_INTERRUPTED
            } else if e.is_bad_input() {
                EXIT_BAD_INPUT
            } else {
                EXIT_FAILURE
            });
        }
    };
    if json {
        println!("{}", serde_json::to_string(&report).unwrap_or_default());
        return ExitCode::SUCCESS;
    }
    println!("convergence study of {} in {}", report.scene, out.display());
    print_convergence_runs(&report.runs);
    match &report.summary {
        None => println!("fewer than three grids: no observed order"),
        Some(s) => print_convergence_summary(s),
    }
    for f in &report.files {
        println!("  {}", f.display());
    }
    ExitCode::SUCCESS
}

/// The cell sizes and the time-step choice of `study convergence`, with
/// `--profile-height` checked against the box; a refusal is printed and
/// returned as the exit code.
fn convergence_args(
    scene: &Scene,
    cell_sizes: &str,
    dt: Option<&str>,
    profile_height: Option<f64>,
) -> Result<(Vec<f64>, slmsim::studies::convergence::DtChoice), ExitCode> {
    use slmsim::studies::convergence::{parse_cell_sizes, DtChoice};
    let bad = |msg: String| {
        eprintln!("error: {msg}");
        ExitCode::from(EXIT_BAD_INPUT)
    };
    let cell_sizes = match parse_cell_sizes(cell_sizes) {
        Ok(v) => v,
        Err(e) => return Err(bad(e.to_string())),
    };
    let dt = match dt {
        None => DtChoice::Scene,
        Some("auto") => DtChoice::Auto,
        Some(t) => match t.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v <= 1e-3 => DtChoice::Fixed(v),
            _ => return Err(bad(format!("--dt = {t}: allowed (0, 1e-3] s or \"auto\""))),
        },
    };
    if let Some(z) = profile_height {
        let top = scene.spec.domain.size[2];
        if !(z.is_finite() && (0.0..=top).contains(&z)) {
            return Err(bad(format!("--profile-height = {z}: allowed [0, {top:e}] m (inside the box)")));
        }
    }
    Ok((cell_sizes, dt))
}

/// The table of the study's runs, one line per grid.
fn print_convergence_runs(runs: &[slmsim::studies::convergence::ConvergenceRun]) {
    println!(
        "{:>8} {:>10} {:>9} {:>7} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9} {:>9} {:>10} {:>9} {:>9}",
        "h [um]",
        "dt [s]",
        "cells",
        "steps",
        "L [um]",
        "W [um]",
        "D [um]",
        "peak [K]",
        "trkW [um]",
        "trkD [um]",
        "wall [s]",
        "cell-up/s",
        "RSS [MiB]",
        "plan [MiB]"
    );
    let mib = |b: f64| b / (1024.0 * 1024.0);
    for r in runs {
        println!(
            "{:>8.3} {:>10.3e} {:>9} {:>7} {:>9.2} {:>9.2} {:>9.2} {:>8.0} {:>9.2} {:>9.2} {:>9.2} {:>10.3e} {:>9} {:>9.1}{}",
            r.cell_size_m * 1e6,
            r.dt_s,
            r.cells,
            r.steps,
            r.melt_length_m * 1e6,
            r.melt_width_m * 1e6,
            r.melt_depth_m * 1e6,
            r.peak_temperature_k,
            r.track_width_m * 1e6,
            r.track_depth_m * 1e6,
            r.wall_time_s,
            r.cell_updates_per_s,
            r.peak_rss_bytes.map_or("-".to_string(), |b| format!("{:.1}", mib(b as f64))),
            mib(r.planned_memory_bytes as f64),
            if r.reused { "  (reused)" } else { "" }
        );
    }
}

/// The observed order, Richardson value, GCI and asymptotic ratio per
/// metric of the finest three grids.
fn print_convergence_summary(s: &slmsim::studies::convergence::Summary) {
    use slmsim::studies::convergence::METRICS;
    println!("finest three grids (r21 = {:.3}, r32 = {:.3}):", s.r21.unwrap_or(f64::NAN), s.r32.unwrap_or(f64::NAN));
    println!(
        "{:<20} {:>8} {:>14} {:>9} {:>10} {:>14}",
        "metric", "order p", "Richardson", "GCI [%]", "asym.", "behaviour"
    );
    let f = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
    for m in METRICS {
        let b = s.behaviour.get(m).map_or("-".into(), |b| format!("{b:?}").to_lowercase());
        println!(
            "{:<20} {:>8} {:>14} {:>9} {:>10} {:>14}",
            m,
            f(s.observed_order.get(m).copied().flatten(), 2),
            s.extrapolated.get(m).copied().flatten().map_or("-".into(), |x| format!("{x:.5e}")),
            f(s.gci.get(m).copied().flatten().map(|g| g * 100.0), 2),
            f(s.asymptotic_ratio.get(m).copied().flatten(), 3),
            b
        );
    }
}

fn study_extremes(reduced: bool, only: Option<&str>, out: Option<PathBuf>, json: bool) -> ExitCode {
    use slmsim::studies::extremes::{run_matrix, Verdict};
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join("study-extremes"));
    let cancel = cancel_flag();
    let mut each = |r: &slmsim::studies::extremes::CaseRow| {
        if !json {
            eprintln!("  {:<40} {:?}", r.case, r.verdict);
        }
    };
    let report = match run_matrix(&out, reduced, only, &cancel, &mut each) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    if json {
        println!("{}", serde_json::to_string(&report).unwrap_or_default());
    } else {
        println!(
            "sanity: T finite and below {:e} K (peak above {} K noted: no evaporation), metal volume within {:e}, \
             energy balance within {:e}, no NaN",
            report.temperature_ceiling_k, report.boiling_k, report.metal_tolerance, report.energy_tolerance
        );
        println!(
            "{:<36} {:<8} {:>8} {:>10} {:>12} {:>7} {:>9} {:>9} {:>10} {:>10} {:>8} {:>7}  reason",
            "case",
            "verdict",
            "cells",
            "dt [s]",
            "set by",
            "steps",
            "peak [K]",
            "|U| m/s",
            "metal",
            "energy",
            "D [um]",
            "wall s"
        );
        let f = |v: Option<f64>, w: usize, p: usize| v.map_or(format!("{:>w$}", "-"), |x| format!("{x:>w$.p$e}"));
        for r in &report.rows {
            println!(
                "{:<36} {:<8} {:>8} {} {:>12} {:>7} {:>9} {} {} {} {:>8} {:>7.2}  {}",
                r.case,
                format!("{:?}", r.verdict).to_lowercase(),
                r.cells.map_or("-".into(), |c| c.to_string()),
                f(r.dt_s, 10, 2),
                r.dt_set_by.as_deref().unwrap_or("-"),
                r.steps.map_or("-".into(), |c| c.to_string()),
                r.peak_temperature_k.map_or("-".into(), |t| format!("{t:.0}")),
                f(r.max_speed_m_s, 9, 2),
                f(r.metal_volume_change_rel, 10, 1),
                f(r.energy_balance_error, 10, 1),
                r.melt_depth_m.map_or("-".into(), |d| format!("{:.1}", d * 1e6)),
                r.wall_time_s,
                r.reason
            );
        }
        println!("table: {}", out.join("extremes.json").display());
    }
    if report.rows.iter().any(|r| r.verdict == Verdict::Fail) {
        ExitCode::from(EXIT_FAILURE)
    } else {
        ExitCode::SUCCESS
    }
}

/// `slmsim sweep`: prepare the cases, run them (locally or through SLURM)
/// or only gather them, and write the sweep's table and plot.
fn sweep_cmd(file: &Path, out: Option<PathBuf>, jobs: usize, slurm: bool, collect: bool, json: bool) -> ExitCode {
    use slmsim::studies::sweep::{self, Sweep, SweepDir};
    let fail = |e: &dyn std::fmt::Display, code: u8| {
        eprintln!("error: {e}");
        ExitCode::from(code)
    };
    let sw = match Sweep::load(file) {
        Ok(s) => s,
        Err(e) => return fail(&e, EXIT_BAD_INPUT),
    };
    if jobs == 0 {
        return fail(&"--jobs: at least 1", EXIT_BAD_INPUT);
    }
    let cases = match sw.cases() {
        Ok(c) => c,
        Err(e) => return fail(&e, EXIT_BAD_INPUT),
    };
    let stem = file.file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    let dir = SweepDir { root: out.unwrap_or_else(|| PathBuf::from("runs").join(format!("sweep-{stem}"))) };
    if let Err(e) = dir.prepare(&sw, &cases) {
        return fail(&e, EXIT_FAILURE);
    }
    let mut submitted = None;
    if slurm {
        match submit_sweep(&dir, &sw, &cases) {
            Ok(id) => submitted = Some(id),
            Err(e) => return fail(&e, EXIT_FAILURE),
        }
    } else if !collect {
        run_sweep_locally(&dir, &cases, jobs);
    }
    let rows = match sweep::collect(&dir, &cases) {
        Ok(r) => r,
        Err(e) => return fail(&e, EXIT_FAILURE),
    };
    let files = match sweep::write_outputs(&dir, &sw, &rows) {
        Ok(f) => f,
        Err(e) => return fail(&e, EXIT_FAILURE),
    };
    let count = |s: &str| rows.iter().filter(|r| r.status == s).count();
    let (done, failed) = (count("done"), count("failed"));
    let pending = count("pending") + count("interrupted");
    if json {
        let v = serde_json::json!({
            "sweep_dir": dir.root,
            "cases": rows.len(),
            "done": done,
            "failed": failed,
            "pending": pending,
            "slurm_job_id": submitted,
            "files": files,
        });
        println!("{v}");
    } else {
        println!("{}: {} cases, {done} done, {failed} failed, {pending} pending", dir.root.display(), rows.len());
        if let Some(id) = &submitted {
            println!("submitted SLURM job {id}; gather with: slmsim sweep {} --collect", file.display());
        }
        for f in &files {
            println!("  {}", f.display());
        }
    }
    if failed > 0 {
        for r in rows.iter().filter(|r| r.status == "failed") {
            eprintln!(
                "case {} failed; its log: {}",
                r.case,
                dir.root.join("cases").join(format!("{}.log", r.case)).display()
            );
        }
        return ExitCode::from(EXIT_FAILURE);
    }
    ExitCode::SUCCESS
}

/// Run the unfinished cases as `slmsim run` processes, `jobs` at a time;
/// a case's report is renamed into place only when its run succeeded, its
/// log (stderr) is kept either way.
fn run_sweep_locally(dir: &slmsim::studies::sweep::SweepDir, cases: &[slmsim::studies::sweep::Case], jobs: usize) {
    let todo: Vec<&slmsim::studies::sweep::Case> = cases.iter().filter(|c| !dir.is_done(c)).collect();
    let bar = indicatif::ProgressBar::new(cases.len() as u64);
    bar.set_position((cases.len() - todo.len()) as u64);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| (cores / jobs).max(1).to_string());
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("slmsim"));
    let mut queue = todo.into_iter();
    let mut running: Vec<(&slmsim::studies::sweep::Case, std::process::Child)> = Vec::new();
    loop {
        while running.len() < jobs {
            let Some(c) = queue.next() else { break };
            match spawn_case(dir, c, &exe, &threads) {
                Ok(child) => {
                    tracing::info!(case = %c.name, values = %c.label(), "case starts");
                    running.push((c, child));
                }
                Err(e) => tracing::error!(case = %c.name, "cannot start: {e}"),
            }
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        running.retain_mut(|(c, child)| match child.try_wait() {
            Ok(None) => true,
            Ok(Some(status)) => {
                finish_case(dir, c, status.success());
                bar.inc(1);
                false
            }
            Err(e) => {
                tracing::error!(case = %c.name, "lost its process: {e}");
                false
            }
        });
    }
    bar.finish_and_clear();
}

fn spawn_case(
    dir: &slmsim::studies::sweep::SweepDir,
    c: &slmsim::studies::sweep::Case,
    exe: &Path,
    threads: &str,
) -> std::io::Result<std::process::Child> {
    let partial = dir.case_partial_report(c);
    let stdout = std::fs::File::create(&partial)?;
    let stderr = std::fs::File::create(dir.case_log(c))?;
    let run_dir = dir.case_run(c);
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["run", "--json", "--out"]).arg(&run_dir);
    if run_dir.join("manifest.json").exists() {
        cmd.arg("--resume");
    }
    cmd.arg(dir.case_scene(c)).env("RAYON_NUM_THREADS", threads).stdout(stdout).stderr(stderr).spawn()
}

fn finish_case(dir: &slmsim::studies::sweep::SweepDir, c: &slmsim::studies::sweep::Case, success: bool) {
    let partial = dir.case_partial_report(c);
    if success {
        if let Err(e) = std::fs::rename(&partial, dir.case_report(c)) {
            tracing::error!(case = %c.name, "cannot keep its report: {e}");
        }
        tracing::info!(case = %c.name, "case done");
    } else {
        let _ = std::fs::remove_file(&partial);
        tracing::warn!(case = %c.name, log = %dir.case_log(c).display(), "case failed");
    }
}

/// Write `sweep.sbatch` with resources from the cases' plans (memory) and
/// this machine's wall-time estimates, and submit it; returns the job id.
fn submit_sweep(
    dir: &slmsim::studies::sweep::SweepDir,
    sw: &slmsim::studies::sweep::Sweep,
    cases: &[slmsim::studies::sweep::Case],
) -> anyhow::Result<String> {
    use anyhow::Context;
    let mut memory = 0usize;
    let mut time_s: f64 = 0.0;
    for c in cases {
        let scene = Scene::from_str_at(&c.source, &dir.case_scene(c))?;
        let plan = Plan::new(&scene)?;
        memory = memory.max(plan.memory_bytes);
        let deposit = match scene.spec.powder {
            Some(_) => Some(pipeline::deposit::plan_deposit(&scene, &plan.grid, 1)?),
            None => None,
        };
        let e = estimate_for(&scene, &plan, deposit.as_ref(), false)
            .with_context(|| format!("{}: no wall-time estimate for the job's time limit", c.name))?;
        time_s = time_s.max(e.estimated_wall_time_s);
    }
    let resources = slmsim::studies::sweep::Resources {
        // The plan counts the fields; the process itself (code, threads,
        // buffers of the writers) takes about 256 MiB more.
        memory_mib: (sw.slurm.memory_factor * memory as f64 / 1048576.0).ceil() as u64 + 256,
        time_s: (sw.slurm.time_factor * time_s).max(600.0),
    };
    let exe = std::env::current_exe().context("the slmsim binary's path")?;
    let script = dir.root.join("sweep.sbatch");
    let text = slmsim::studies::sweep::sbatch_script(dir, sw, cases, &exe, resources);
    std::fs::write(&script, text).with_context(|| script.display().to_string())?;
    let out = std::process::Command::new("sbatch").arg("--parsable").arg(&script).output().map_err(|e| {
        anyhow::anyhow!(
            "sbatch: {e}: the job script is {}; submit it with `sbatch {0}` where SLURM runs",
            script.display()
        )
    })?;
    if !out.status.success() {
        anyhow::bail!("sbatch refused {}: {}", script.display(), String::from_utf8_lossy(&out.stderr).trim());
    }
    let id = String::from_utf8_lossy(&out.stdout).trim().split(';').next().unwrap_or("").to_string();
    let record = serde_json::json!({ "job_id": id, "script": script, "resources": resources, "cases": cases.len() });
    std::fs::write(dir.root.join("slurm.json"), record.to_string()).context("slurm.json")?;
    Ok(id)
}

/// `slmsim validate`: every chosen set, one table each.
fn validate_cmd(
    set: Option<&str>,
    sets_dir: &Path,
    opts: &slmsim::studies::validate::ValidateOptions,
    show_progress: bool,
    json: bool,
) -> ExitCode {
    use slmsim::studies::validate::validate_set;
    use slmsim::studies::validation_set::ValidationSet;
    if let Some(h) = opts.cell_size {
        if !(h.is_finite() && (1e-7..=1e-4).contains(&h)) {
            eprintln!("error: --cell-size {h}: outside the allowed range [1e-7, 1e-4] m");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    }
    let sets = match set {
        Some(name) => ValidationSet::find(name, sets_dir).map(|s| vec![s]),
        None => ValidationSet::in_dir(sets_dir),
    };
    let sets = match sets {
        Ok(s) if s.is_empty() => {
            eprintln!("error: {}: no data set (*.toml) there", sets_dir.display());
            return ExitCode::from(EXIT_BAD_INPUT);
        }
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    let cancel = cancel_flag();
    let bar = study_progress_bar(show_progress);
    let mut reports = Vec::new();
    for s in &sets {
        let name = s.name.clone();
        let mut progress = |case: &str, p: pipeline::melt::StepProgress| {
            bar.set_prefix(format!("{name} case {case}"));
            bar.set_length(p.steps);
            bar.set_position(p.step);
            bar.set_message(format!("t = {:.3e} s", p.time_s));
        };
        match validate_set(s, opts, &cancel, &mut progress) {
            Ok(r) => reports.push(r),
            Err(e) => {
                bar.finish_and_clear();
                eprintln!("error: {e}");
                return ExitCode::from(if e.is_interrupted() {
                    EXIT_INTERRUPTED
                } else if e.is_bad_input() {
                    EXIT_BAD_INPUT
                } else {
                    EXIT_FAILURE
                });
            }
        }
    }
    bar.finish_and_clear();
    if json {
        println!("{}", serde_json::json!({ "sets": reports }));
        return ExitCode::SUCCESS;
    }
    for r in &reports {
        print_validation(r);
    }
    ExitCode::SUCCESS
}

fn print_validation(r: &slmsim::studies::validate::ValidationReport) {
    let um = |v: f64| format!("{:.1}", v * 1e6);
    let pct = |v: f64| format!("{:+.1}%", v * 100.0);
    println!("{} ({})", r.title, r.set);
    println!("  {}", r.citation);
    let absorption = match (r.absorptivity, &r.absorptivity_source) {
        (Some(a), Some(src)) => format!("constant absorptivity {a} for every case ({src})"),
        _ => "Fresnel ray tracing (nothing calibrated)".to_string(),
    };
    if let Some(c) = &r.calibration {
        let trials: Vec<String> =
            c.evaluations.iter().map(|t| format!("{:.4} -> {:.4}", t.absorptivity, t.objective)).collect();
        println!("  calibration (absorptivity -> mean squared relative error): {}", trials.join(", "));
    }
    println!(
        "  model {}, {}, material {}, {:.2} um cells; measured +- {}",
        r.model.name(),
        absorption,
        r.material,
        r.cell_size_m * 1e6,
        r.uncertainty
    );
    println!(
        "  {:<6} {:>6} {:>6} {:>6} | {:>14} {:>7} {:>7} | {:>14} {:>7} {:>7} | {:>7} {:>7} {:>7} | {:>8}",
        "case",
        "P W",
        "v m/s",
        "spot",
        "width meas um",
        "sim",
        "error",
        "depth meas um",
        "sim",
        "error",
        "length",
        "sim",
        "error",
        "wall s"
    );
    for c in &r.rows {
        println!(
            "  {:<6} {:>6} {:>6} {:>6} | {:>8} +- {:>3} {:>7} {:>7} | {:>8} +- {:>3} {:>7} {:>7} | {:>7} {:>7} {:>7} | {:>8.1}{}",
            c.id,
            c.power_w,
            c.speed_m_s,
            um(c.spot_diameter_m),
            um(c.measured_width_m),
            um(c.width_uncertainty_m),
            um(c.simulated_width_m),
            pct(c.width_error),
            um(c.measured_depth_m),
            um(c.depth_uncertainty_m),
            um(c.simulated_depth_m),
            pct(c.depth_error),
            c.measured_length_m.map_or("-".into(), um),
            um(c.simulated_length_m),
            c.length_error.map_or("-".into(), pct),
            c.wall_time_s,
            if c.reused { " (done before)" } else { "" }
        );
    }
    let s = &r.summary;
    println!(
        "  mean absolute error: width {:.1}% ({} um), depth {:.1}% ({} um){}",
        s.mean_abs_width_error * 100.0,
        um(s.mean_abs_width_error_m),
        s.mean_abs_depth_error * 100.0,
        um(s.mean_abs_depth_error_m),
        match (s.mean_abs_length_error, s.mean_abs_length_error_m) {
            (Some(e), Some(m)) => format!(", length {:.1}% ({} um)", e * 100.0, um(m)),
            _ => String::new(),
        }
    );
    for f in &r.files {
        println!("  {}", f.display());
    }
}
