//! `engines::runner` and `engines::openfoam::{env, parallel}` with real
//! processes: output teed into the log, failures that say what failed and
//! show the log's tail, timeouts and cancellation that stop the whole
//! process group (no `sleep` survives), missing programs with the install
//! command, and a tiny OpenFOAM case run serially and on two processes.
//!
//! The OpenFOAM tests skip, printing why, when OpenFOAM is not installed,
//! unless `CI=true`, where they fail instead.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::ProgressBar;
use slmsim::engines::openfoam::env::{foam_command, openfoam_installed};
use slmsim::engines::openfoam::parallel::{run_solver, time_dirs, Reconstruct, SolverRun};
use slmsim::engines::runner::{
    openfoam_time_progress, run, run_blocking, EngineCommand, EngineError, OutputStream, RunControl, PROGRESS_UNITS,
};

fn sh(script: &str, dir: &Path) -> EngineCommand {
    EngineCommand::new("sh", dir).args(["-c", script])
}

/// Live (non-zombie) processes in process group `pgid`. The container's
/// init does not reap orphans, so killed orphans linger as zombies: those
/// count as gone.
fn live_members(pgid: u32) -> Vec<String> {
    let mut found = Vec::new();
    for entry in fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(stat) = fs::read_to_string(entry.path().join("stat")) else { continue };
        let Some(close) = stat.rfind(')') else { continue };
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        if fields.len() > 2 && fields[0] != "Z" && fields[2] == pgid.to_string() {
            found.push(stat[..close + 1].to_owned());
        }
    }
    found
}

/// The `pgid=<n>` a test script echoed into its log.
fn echoed_pgid(log: &Path) -> u32 {
    let text = fs::read_to_string(log).expect("log");
    let line = text.lines().find_map(|l| l.strip_prefix("pgid=")).unwrap_or_else(|| panic!("no pgid in log: {text}"));
    line.trim().parse().expect("pgid")
}

#[test]
fn success_tees_both_streams_into_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let hook_seen = Arc::clone(&seen);
    let ctl = RunControl::new().on_line(move |stream, line| hook_seen.lock().unwrap().push((stream, line.to_owned())));
    let cmd = sh("echo hello; echo oops >&2; printf 'no newline'", dir.path()).log_name("log.greet");
    let out = run_blocking(&cmd, &ctl).expect("sh succeeds");

    assert!(out.status.success());
    assert_eq!(out.lines, 3);
    assert_eq!(out.log_path, dir.path().join("log.greet"));
    let log = fs::read_to_string(&out.log_path).unwrap();
    for line in ["hello", "oops", "no newline"] {
        assert!(log.lines().any(|l| l == line), "{line:?} missing from log {log:?}");
    }
    let seen = seen.lock().unwrap();
    assert!(seen.contains(&(OutputStream::Stdout, "hello".into())), "{seen:?}");
    assert!(seen.contains(&(OutputStream::Stderr, "oops".into())), "{seen:?}");
    assert!(out.wall_time < Duration::from_secs(5));
}

#[test]
fn working_dir_env_and_pwd_reach_the_program() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = sh("echo \"$SLMSIM_TEST_VAR $PWD\"; pwd -P", dir.path()).env("SLMSIM_TEST_VAR", "x42");
    let out = run_blocking(&cmd, &RunControl::new()).unwrap();
    let log = fs::read_to_string(out.log_path).unwrap();
    let real = fs::canonicalize(dir.path()).unwrap();
    assert!(log.starts_with(&format!("x42 {}\n", dir.path().display())), "{log}");
    assert!(log.contains(&real.display().to_string()), "{log}");
}

#[test]
fn failure_names_stage_command_status_log_and_tail() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("keep.me"), "case file").unwrap();
    let cmd = sh("for i in $(seq 1 30); do echo line$i; done; echo boom; exit 3", dir.path())
        .stage("layer 1, melt, decomposePar");
    let err = run_blocking(&cmd, &RunControl::new()).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    let EngineError::Failed { status, report } = &err else { panic!("expected Failed, got {err:?}") };
    assert_eq!(status.code(), Some(3));
    assert!(msg.starts_with("layer 1, melt, decomposePar: failed with exit code 3"), "{msg}");
    assert!(msg.contains("sh -c 'for i in $(seq 1 30); do echo line$i; done; echo boom; exit 3'"), "{msg}");
    assert!(msg.contains(&dir.path().join("log.sh").display().to_string()), "{msg}");
    assert!(msg.contains("boom"), "{msg}");
    // The tail is the last 20 lines: line12 ..= line30 and boom.
    assert_eq!(report.tail.len(), 20);
    assert_eq!(report.tail.first().map(String::as_str), Some("line12"));
    assert!(!msg.contains("line11\n"), "{msg}");
    // The log and the rest of the case are kept.
    assert!(fs::read_to_string(dir.path().join("log.sh")).unwrap().contains("boom"));
    assert!(dir.path().join("keep.me").is_file());
}

#[test]
fn a_signal_death_is_reported_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let err = run_blocking(&sh("echo dying; kill -SEGV $$", dir.path()), &RunControl::new()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("failed with signal 11 (SIGSEGV)") && msg.contains("dying"), "{msg}");
}

#[test]
fn timeout_kills_the_whole_group() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = sh("echo pgid=$$; sleep 30 & sleep 30", dir.path()).timeout(Duration::from_secs(1));
    let start = Instant::now();
    let err = run_blocking(&cmd, &RunControl::new()).unwrap_err();
    let elapsed = start.elapsed();
    println!("timeout (SIGTERM honoured) took {elapsed:?}");
    assert!(matches!(err, EngineError::TimedOut { .. }), "{err:?}");
    assert!(err.to_string().contains("timed out after 1 s"), "{err}");
    assert!(elapsed < Duration::from_secs(4), "took {elapsed:?}");
    let pgid = echoed_pgid(&dir.path().join("log.sh"));
    assert_eq!(err.report().and_then(|r| r.pid), Some(pgid));
    assert_eq!(live_members(pgid), Vec::<String>::new(), "processes of group {pgid} survived");
}

#[test]
fn timeout_escalates_to_sigkill_after_the_grace_period() {
    let dir = tempfile::tempdir().unwrap();
    // An ignored SIGTERM is inherited by the sleeps, so only SIGKILL works.
    let cmd = sh("trap '' TERM; echo pgid=$$; sleep 30 & sleep 30", dir.path())
        .timeout(Duration::from_millis(500))
        .grace(Duration::from_secs(1));
    let start = Instant::now();
    let err = run_blocking(&cmd, &RunControl::new()).unwrap_err();
    let elapsed = start.elapsed();
    println!("timeout (SIGTERM ignored, 1 s grace) took {elapsed:?}");
    assert!(matches!(err, EngineError::TimedOut { .. }), "{err:?}");
    assert!(elapsed >= Duration::from_millis(1400) && elapsed < Duration::from_secs(5), "took {elapsed:?}");
    let pgid = echoed_pgid(&dir.path().join("log.sh"));
    assert_eq!(live_members(pgid), Vec::<String>::new(), "processes of group {pgid} survived");
}

#[test]
fn cancel_flag_stops_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let setter = Arc::clone(&flag);
    let ctrl_c = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        setter.store(true, Ordering::SeqCst);
    });
    let cmd = sh("echo pgid=$$; sleep 30 & sleep 30", dir.path());
    let start = Instant::now();
    let err = run_blocking(&cmd, &RunControl::new().cancel_flag(&flag)).unwrap_err();
    let elapsed = start.elapsed();
    ctrl_c.join().unwrap();
    println!("cancel took {elapsed:?}");
    assert!(matches!(err, EngineError::Cancelled { .. }), "{err:?}");
    assert!(err.to_string().starts_with("sh: cancelled"), "{err}");
    assert!(elapsed < Duration::from_secs(3), "took {elapsed:?}");
    assert_eq!(live_members(echoed_pgid(&dir.path().join("log.sh"))), Vec::<String>::new());

    // An already-set flag starts nothing.
    let err = run_blocking(&sh("echo never", dir.path()), &RunControl::new().cancel_flag(&flag)).unwrap_err();
    assert!(matches!(err, EngineError::Cancelled { .. }), "{err:?}");
}

#[test]
fn cancel_watch_stops_an_async_run() {
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let (tx, rx) = tokio::sync::watch::channel(false);
    let ctl = RunControl::new().cancel_watch(rx);
    let cmd = sh("sleep 30", dir.path());
    let start = Instant::now();
    let err = rt.block_on(async {
        tokio::spawn(async move {
            tokio::time::sleep(Duration::from_millis(200)).await;
            let _ = tx.send(true);
        });
        run(&cmd, &ctl).await
    });
    assert!(matches!(err, Err(EngineError::Cancelled { .. })), "{err:?}");
    assert!(start.elapsed() < Duration::from_secs(3));
    // run_blocking from inside a runtime works too (on a helper thread).
    let out = rt.block_on(async { run_blocking(&sh("echo inner", dir.path()), &RunControl::new()) });
    assert!(out.is_ok(), "{out:?}");
}

#[test]
fn a_background_child_holding_the_output_is_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let out = run_blocking(&sh("echo pgid=$$; sleep 30 &", dir.path()), &RunControl::new()).expect("sh exits 0");
    let elapsed = start.elapsed();
    println!("leaked child stopped after {elapsed:?}");
    assert!(out.status.success());
    assert!(elapsed < Duration::from_secs(4), "took {elapsed:?}");
    assert_eq!(live_members(echoed_pgid(&out.log_path)), Vec::<String>::new());
}

#[test]
fn missing_programs_name_the_install_command() {
    let dir = tempfile::tempdir().unwrap();
    let err =
        run_blocking(&EngineCommand::new("noSuchSolverFoam", dir.path()).stage("layer 3, melt"), &RunControl::new())
            .unwrap_err();
    assert_eq!(
        err.to_string(),
        "layer 3, melt: `noSuchSolverFoam` is not installed (not found on PATH); \
         install it with `apt-get install openfoam`"
    );
    // LIGGGHTS is installed here, so hide it behind an empty PATH.
    let cmd = EngineCommand::new("liggghts", dir.path()).env("PATH", dir.path());
    let err = run_blocking(&cmd, &RunControl::new()).unwrap_err();
    assert!(matches!(err, EngineError::NotInstalled { .. }), "{err:?}");
    assert!(
        err.to_string().contains("`liggghts` is not installed") && err.to_string().contains("apt-get install liggghts")
    );
    let err = run_blocking(&EngineCommand::new("no-such-tool-slmsim", dir.path()), &RunControl::new()).unwrap_err();
    assert_eq!(err.to_string(), "no-such-tool-slmsim: `no-such-tool-slmsim` is not installed (not found on PATH)");
    // Nothing was started, so no log was created.
    assert!(!dir.path().join("log.no-such-tool-slmsim").exists());
}

#[test]
fn a_relative_program_path_is_taken_from_the_working_dir() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("hello.sh");
    fs::write(&script, "#!/bin/sh\necho from-script\n").unwrap();
    fs::set_permissions(&script, fs::Permissions::from_mode(0o755)).unwrap();
    let out = run_blocking(&EngineCommand::new("./hello.sh", dir.path()), &RunControl::new()).unwrap();
    assert_eq!(out.log_path, dir.path().join("log.hello.sh"));
    assert_eq!(fs::read_to_string(&out.log_path).unwrap(), "from-script\n");
}

#[test]
fn missing_working_dir_is_an_io_error() {
    let err = run_blocking(&EngineCommand::new("true", "/nonexistent/slmsim/case"), &RunControl::new()).unwrap_err();
    assert!(matches!(err, EngineError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("/nonexistent/slmsim/case"), "{err}");
}

/// Live (non-zombie) process `pid`.
fn alive(pid: u32) -> bool {
    fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rfind(')').map(|i| s[i + 1..].split_whitespace().next() != Some("Z")))
        .unwrap_or(false)
}

/// Open MPI puts each rank in a process group of its own, so killing
/// mpirun's group alone would orphan the ranks. With no grace period
/// mpirun dies before it can forward SIGTERM; the runner's snapshot of the
/// process tree must still reach the ranks.
#[test]
fn timeout_stops_mpirun_ranks_outside_the_group() {
    if slmsim::engines::runner::find_program("mpirun".as_ref(), None).is_none() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "mpirun is not installed");
        println!("skipping: mpirun is not installed (apt-get install openmpi-bin)");
        return;
    }
    for grace in [Duration::ZERO, Duration::from_secs(5)] {
        let dir = tempfile::tempdir().unwrap();
        let cmd = EngineCommand::new("mpirun", dir.path())
            .args(["--allow-run-as-root", "--oversubscribe", "-np", "2", "sh", "-c", "echo rank=$$; exec sleep 30"])
            .timeout(Duration::from_secs(2))
            .grace(grace);
        let start = Instant::now();
        let err = run_blocking(&cmd, &RunControl::new()).unwrap_err();
        let elapsed = start.elapsed();
        println!("mpirun timeout with grace {grace:?} took {elapsed:?}");
        assert!(matches!(err, EngineError::TimedOut { .. }), "{err}");
        let log = fs::read_to_string(dir.path().join("log.mpirun")).unwrap();
        let ranks: Vec<u32> = log.lines().filter_map(|l| l.strip_prefix("rank=")?.trim().parse().ok()).collect();
        assert_eq!(ranks.len(), 2, "{log}");
        let survivors: Vec<u32> = ranks.into_iter().filter(|&pid| alive(pid)).collect();
        assert!(survivors.is_empty(), "ranks {survivors:?} survived (grace {grace:?}); log:\n{log}");
        assert!(elapsed < Duration::from_secs(9), "took {elapsed:?}");
    }
}

// ---------------------------------------------------------------- OpenFOAM

/// Whether to run the OpenFOAM tests: yes when installed; otherwise skip
/// with a reason, or fail under `CI=true`.
fn openfoam_or_skip(test: &str) -> bool {
    if openfoam_installed() {
        return true;
    }
    let reason = "OpenFOAM is not installed (no blockMesh on PATH or no $WM_PROJECT_DIR/etc/controlDict); \
                  apt-get install openfoam";
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{test}: {reason}");
    println!("skipping {test}: {reason}");
    false
}

const HEADER: &str = "FoamFile { version 2.0; format ascii; class dictionary; object dict; }\n";

/// A 16 x 4 x 1 box, 1 mm cells, hot patch at x = 0, ten steps of 1 ms,
/// ASCII output written at the end only.
fn write_tiny_case(dir: &Path) {
    let files = [
        (
            "system/controlDict",
            "application laplacianFoam; startFrom startTime; startTime 0; stopAt endTime; endTime 0.01;\n\
             deltaT 0.001; writeControl timeStep; writeInterval 10; purgeWrite 0; writeFormat ascii;\n\
             writePrecision 12; writeCompression off; timeFormat general; timePrecision 6; runTimeModifiable false;\n",
        ),
        (
            "system/fvSchemes",
            "ddtSchemes { default Euler; } gradSchemes { default Gauss linear; } divSchemes { default none; }\n\
             laplacianSchemes { default Gauss linear corrected; } interpolationSchemes { default linear; }\n\
             snGradSchemes { default corrected; }\n",
        ),
        (
            "system/fvSolution",
            "solvers { T { solver PCG; preconditioner DIC; tolerance 1e-12; relTol 0; } }\n\
             SIMPLE { nNonOrthogonalCorrectors 0; }\n",
        ),
        (
            "system/blockMeshDict",
            "scale 0.001;\nvertices ((0 0 0) (16 0 0) (16 4 0) (0 4 0) (0 0 1) (16 0 1) (16 4 1) (0 4 1));\n\
             blocks (hex (0 1 2 3 4 5 6 7) (16 4 1) simpleGrading (1 1 1));\nedges ();\n\
             boundary ( hot { type wall; faces ((0 4 7 3)); }\n\
             walls { type wall; faces ((1 2 6 5) (0 1 5 4) (3 7 6 2) (0 3 2 1) (4 5 6 7)); } );\n\
             mergePatchPairs ();\n",
        ),
        ("constant/transportProperties", "DT DT [0 2 -1 0 0 0 0] 1e-4;\n"),
    ];
    for (rel, body) in files {
        let path = dir.join(rel);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, format!("{HEADER}{body}")).unwrap();
    }
    let t = "FoamFile { version 2.0; format ascii; class volScalarField; object T; }\n\
             dimensions [0 0 0 1 0 0 0];\ninternalField uniform 300;\n\
             boundaryField { hot { type fixedValue; value uniform 1600; } walls { type zeroGradient; } }\n";
    fs::create_dir_all(dir.join("0")).unwrap();
    fs::write(dir.join("0/T"), t).unwrap();
}

/// The internal field of an ASCII `T` file.
fn internal_field(path: &Path) -> Vec<f64> {
    let text = fs::read_to_string(path).unwrap();
    let start = text.find("internalField").expect("internalField");
    let body = &text[start..];
    let open = body.find('(').expect("nonuniform list");
    let close = body.find(')').expect("list end");
    body[open + 1..close].split_whitespace().map(|v| v.parse().expect("number")).collect()
}

fn mesh(case: &Path, stage: &str) {
    let out = run_blocking(&foam_command("blockMesh", case).stage(stage), &RunControl::new())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(out.log_path.ends_with("log.blockMesh"));
    assert!(case.join("constant/polyMesh/owner").is_file());
}

#[test]
fn openfoam_block_mesh_through_the_runner() {
    if !openfoam_or_skip("openfoam_block_mesh_through_the_runner") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    write_tiny_case(dir.path());
    let start = Instant::now();
    mesh(dir.path(), "tiny, blockMesh");
    println!("blockMesh took {:?}", start.elapsed());
    let log = fs::read_to_string(dir.path().join("log.blockMesh")).unwrap();
    assert!(log.contains("End"), "{log}");
    assert!(!log.contains("PWD is not the cwd"), "{log}");

    // A failing utility: the OpenFOAM fatal error is in the error's tail.
    fs::remove_file(dir.path().join("system/blockMeshDict")).unwrap();
    let err =
        run_blocking(&foam_command("blockMesh", dir.path()).stage("tiny, blockMesh"), &RunControl::new()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("tiny, blockMesh: failed with exit code 1"), "{msg}");
    assert!(msg.contains("FOAM FATAL"), "{msg}");
}

#[test]
fn openfoam_laplacian_serial_and_on_two_processes() {
    if !openfoam_or_skip("openfoam_laplacian_serial_and_on_two_processes") {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let cases: Vec<PathBuf> = ["serial", "np2"].iter().map(|n| root.path().join(n)).collect();
    for case in &cases {
        fs::create_dir_all(case).unwrap();
        write_tiny_case(case);
        mesh(case, "tiny, blockMesh");
    }

    let bar = ProgressBar::hidden();
    let ctl = RunControl::new().on_line(openfoam_time_progress(bar.clone(), 0.0, 0.01));
    let start = Instant::now();
    let serial = run_solver(&SolverRun::new("laplacianFoam", &cases[0]).stage("tiny serial"), &ctl)
        .unwrap_or_else(|e| panic!("{e}"));
    println!("serial laplacianFoam took {:?} (solver {:?})", start.elapsed(), serial.solver.wall_time);
    assert_eq!(bar.position(), PROGRESS_UNITS, "the Time = lines should reach endTime");
    assert!(serial.decompose.is_none() && serial.reconstruct.is_none());

    let bar = ProgressBar::hidden();
    let ctl = RunControl::new().on_line(openfoam_time_progress(bar.clone(), 0.0, 0.01));
    let start = Instant::now();
    let run = SolverRun::new("laplacianFoam", &cases[1]).np(2).reconstruct(Reconstruct::LatestTime).stage("tiny np2");
    let parallel = run_solver(&run, &ctl).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "np=2 laplacianFoam took {:?} (decomposePar {:?}, mpirun {:?}, reconstructPar {:?})",
        start.elapsed(),
        parallel.decompose.as_ref().map(|o| o.wall_time),
        parallel.solver.wall_time,
        parallel.reconstruct.as_ref().map(|o| o.wall_time)
    );
    assert_eq!(bar.position(), PROGRESS_UNITS, "the master's Time = lines should reach endTime");
    println!("mpirun command: {}", parallel.solver.command_line);

    for log in ["log.decomposePar", "log.laplacianFoam", "log.reconstructPar"] {
        assert!(cases[1].join(log).is_file(), "{log} missing");
    }
    assert!(cases[1].join("processor0").is_dir() && cases[1].join("processor1").is_dir());

    // Both runs end at t = 0.01, and both wrote T there.
    let final_dir = |case: &Path| {
        let times = time_dirs(case).unwrap();
        let (t, dir) = times.last().cloned().expect("a time directory");
        assert!((t - 0.01).abs() < 1e-12, "latest time {t} in {}", case.display());
        dir
    };
    let serial_t = final_dir(&cases[0]).join("T");
    let parallel_t = final_dir(&cases[1]).join("T");
    assert!(serial_t.is_file() && parallel_t.is_file());
    assert_eq!(parallel.latest_time.as_deref(), parallel_t.parent());

    // Same physics, same converged answer: the PCG tolerance is 1e-12, so
    // the decomposed solve (block-wise DIC) agrees far below 1e-6 K.
    let (a, b) = (internal_field(&serial_t), internal_field(&parallel_t));
    assert_eq!(a.len(), 64);
    assert_eq!(b.len(), 64);
    let max_diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    println!("max |T_serial - T_np2| = {max_diff:e} K");
    assert!(max_diff < 1e-6, "serial and parallel T differ by {max_diff}");
    assert!(a.iter().all(|t| (300.0..=1600.0).contains(t)), "T out of bounds: {a:?}");
}

/// More ranks than cores: Open MPI refuses ("not enough slots") unless
/// `--oversubscribe`, which `Oversubscribe::Auto` adds.
#[test]
fn openfoam_more_ranks_than_cores_oversubscribes() {
    if !openfoam_or_skip("openfoam_more_ranks_than_cores_oversubscribes") {
        return;
    }
    let np = std::thread::available_parallelism().map_or(1, |n| n.get()) + 1;
    if np > 16 {
        println!("skipping: {np} ranks do not fit the 16-cell-long test box");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    write_tiny_case(dir.path());
    mesh(dir.path(), "tiny, blockMesh");
    let start = Instant::now();
    let out = run_solver(&SolverRun::new("laplacianFoam", dir.path()).np(np), &RunControl::new())
        .unwrap_or_else(|e| panic!("{e}"));
    println!("np={np} laplacianFoam took {:?}: {}", start.elapsed(), out.solver.command_line);
    assert!(out.solver.command_line.contains("--oversubscribe"), "{}", out.solver.command_line);
    assert!(out.latest_time.is_some_and(|t| t.join("T").is_file()));
}
