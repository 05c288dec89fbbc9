//! Runs that stop on a fault and go on: a stop on a bound keeps the state
//! before the failing step and resumes at a smaller step to the end; a full
//! disk (a small tmpfs), a directory that loses its write permission and a
//! file-size limit end in an error naming the fault, leave the manifest and
//! the last checkpoint valid and no half-written file, and `--resume` once
//! the fault is mended gives the final fields of an uninterrupted run, bit
//! for bit.

mod common;

use slmsim::pipeline::artifacts::{read_fields, read_header};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn run(scene: &Path, out: &Path, resume: bool) -> Output {
    let mut c = common::slmsim();
    c.arg("run").arg(scene).arg("--out").arg(out);
    if resume {
        c.arg("--resume");
    }
    c.output().expect("slmsim runs")
}

fn field(path: &Path, name: &str) -> Vec<f64> {
    let (_, fields) = read_fields(path).expect("readable");
    fields.into_iter().find(|(n, _)| n == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no {name} in {path:?}"))
}

/// The final fields of two runs agree bit for bit (melt state and the
/// surface stage's hand-over).
fn assert_same_result(a: &Path, b: &Path) {
    for (file, names) in [
        ("layer-01/melt/state.bin", &["temperature", "peak_temperature", "alpha"][..]),
        ("layer-01/surface/state.bin", &["temperature", "alpha"][..]),
    ] {
        for name in names {
            let (x, y) = (field(&a.join(file), name), field(&b.join(file), name));
            assert_eq!(x.len(), y.len(), "{file} {name}");
            let differ = x.iter().zip(&y).filter(|(p, q)| p.to_bits() != q.to_bits()).count();
            assert_eq!(differ, 0, "{file} {name}: {differ} of {} values differ", x.len());
        }
    }
}

/// No temporary file of an interrupted write is left behind.
fn assert_no_partial_files(dir: &Path) {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("readable").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                assert!(!name.ends_with(".partial"), "half-written file left: {}", p.display());
            }
        }
    }
}

/// The manifest parses and the checkpoint is a whole field file; returns
/// the checkpoint's step count.
fn assert_valid_after_fault(run: &Path) -> u64 {
    let manifest = std::fs::read_to_string(run.join("manifest.json")).expect("manifest kept");
    let m: serde_json::Value = serde_json::from_str(&manifest).expect("manifest parses");
    assert!(m["stages"].as_array().is_some_and(|s| !s.is_empty()), "{m}");
    let checkpoint = run.join("layer-01/melt/checkpoint.bin");
    read_fields(&checkpoint).expect("the checkpoint reads back whole");
    read_header(&checkpoint).expect("header")["steps"].as_u64().expect("steps")
}

fn uid() -> u32 {
    let o = Command::new("id").arg("-u").output().expect("id runs");
    String::from_utf8_lossy(&o.stdout).trim().parse().expect("a uid")
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill").args([sig, &pid.to_string()]).status().expect("kill runs").success();
    assert!(ok, "kill {sig} {pid}");
}

/// Start the flow-box run in `out` (through `wrap`, a command prefix), stop
/// it once its first checkpoint is on disk, apply `fault`, let it go on and
/// return how it ended.
fn fault_mid_run(out: &Path, wrap: &[&str], fault: impl FnOnce()) -> Output {
    let mut c = match wrap.split_first() {
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(env!("CARGO_BIN_EXE_slmsim"));
            c
        }
        None => Command::new(env!("CARGO_BIN_EXE_slmsim")),
    };
    c.env("SLMSIM_CACHE_DIR", common::cache_dir());
    c.arg("run").arg(scene("flow-box.toml")).arg("--out").arg(out);
    let mut child = c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("starts");
    common::wait_for_checkpoint(&mut child, &out.join("layer-01/melt/checkpoint.bin"), Duration::from_secs(60));
    signal(child.id(), "-STOP");
    fault();
    signal(child.id(), "-CONT");
    child.wait_with_output().expect("ends")
}

#[test]
fn a_stop_on_a_bound_keeps_the_state_before_the_failing_step_and_resumes_at_a_smaller_step() {
    // The flow box at a fixed 2.5e-7 s with the speed bound at 2 m/s: the
    // gas over the forming pool speeds up smoothly and passes 2 m/s some 20
    // steps in (|U| 2.07 m/s), a crossing that round-off does not move. (A
    // real blow-up at the 300 m/s default, e.g. 1000 W without
    // evaporation, happens or not with the last bits of the physics: a
    // chaotic boiling gas, no test case.) Resumed at 1.5e-7 s with the
    // default bound, the kept state runs on to the end.
    let tmp = tempfile::tempdir().expect("tmp");
    let base = std::fs::read_to_string(scene("flow-box.toml")).expect("scene");
    assert!(base.contains("dt = \"auto\"") && !base.contains("[flow]"), "the flow box changed");
    let hard = format!("{}\n[flow]\nmax_speed = 2.0\n", base.replace("dt = \"auto\"", "dt = 2.5e-7"));
    let path = tmp.path().join("hard.toml");
    std::fs::write(&path, &hard).expect("written");
    let out = tmp.path().join("run");
    let first = run(&path, &out, false);
    let msg = text(&first);
    assert_eq!(first.status.code(), Some(1), "{msg}");
    assert!(msg.contains("exceeds the sane bound 2 m/s"), "{msg}");
    let number_after = |key: &str| -> u64 {
        let at = msg.find(key).unwrap_or_else(|| panic!("no {key:?} in {msg}")) + key.len();
        msg[at..].chars().take_while(char::is_ascii_digit).collect::<String>().parse().expect("a number")
    };
    let failed = number_after("melt stage, step ");
    let kept = number_after("the last state that passed every check (step ");
    assert_eq!(kept + 1, failed, "the state kept is the one before the failing step: {msg}");
    assert!(kept > 0, "the bound is passed during the run, not at its start: {msg}");
    assert!(msg.contains("lower time.dt") && msg.contains("--resume") && msg.contains("flow.max_speed"), "{msg}");
    let checkpoint = out.join("layer-01/melt/checkpoint.bin");
    let header = read_header(&checkpoint).expect("checkpoint written");
    assert_eq!(header["steps"].as_u64(), Some(kept));
    let t_kept = header["time_s"].as_f64().expect("time");
    // The plan splits the stage (scan 51.2 us + 10 us cooling) into equal
    // steps no longer than the one asked for.
    let end: f64 = 51.2e-6 + 10.0e-6;
    let dt = end / (end / 2.5e-7).ceil();
    assert!((t_kept - kept as f64 * dt).abs() < 1e-9 * t_kept, "t = {t_kept}, not {kept} x {dt}");
    assert!(header["history"].as_array().is_some_and(|h| h.iter().all(|r| r["time_s"].as_f64() <= Some(t_kept))));
    // The state kept is within every bound.
    for name in ["velocity_x", "velocity_y", "velocity_z"] {
        let top = field(&checkpoint, name).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(top <= 2.0, "{name}: {top} m/s in the kept state");
    }
    assert!(field(&checkpoint, "temperature").iter().all(|t| t.is_finite() && *t < 5.0e4));
    // Resumed as it is, it is the same state: the same step fails the same
    // way, to the digit.
    let again = run(&path, &out, true);
    let again_msg = text(&again);
    assert_eq!(again.status.code(), Some(1), "{again_msg}");
    let bound = |m: &str| {
        m.split("melt stage, step ").nth(1).and_then(|s| s.split("; the checkpoint").next()).map(str::to_owned)
    };
    assert!(bound(&msg).is_some() && bound(&msg) == bound(&again_msg), "{msg}\n{again_msg}");
    // At a smaller step, with the default bound, it goes on from there to
    // the end.
    std::fs::write(&path, base.replace("dt = \"auto\"", "dt = 1.5e-7")).expect("written");
    let resumed = run(&path, &out, true);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert!(text(&resumed).contains("skipped (complete): layer-01/alpha"), "{}", text(&resumed));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("layer-01/melt/result.json")).expect("melt result"))
            .expect("JSON");
    let remaining = ((end - t_kept) / 1.5e-7 - 1e-9).ceil() as u64;
    assert_eq!(result["steps"].as_u64(), Some(kept + remaining), "{result}");
    let t_end = result["end_time_s"].as_f64().expect("end time");
    assert!((t_end - end).abs() < 1e-9 * end, "ends at {t_end}, not {end}");
    assert!(result["dt_s"].as_f64().is_some_and(|dt| dt <= 1.5e-7), "{result}");
    let log = std::fs::read_to_string(out.join("slmsim.log")).expect("log");
    assert!(log.contains("time.dt changed since the run started"), "{log}");
    assert!(log.contains("flow.max_speed changed since the run started"), "{log}");
}

#[test]
fn a_full_disk_mid_run_leaves_a_valid_checkpoint_and_resume_finishes_the_same() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    assert!(run(&scene("flow-box.toml"), &reference, false).status.success());
    // A 16 MiB tmpfs: the run's files fit; a filler takes the rest while
    // the run is stopped after its first checkpoint.
    let mnt = tmp.path().join("mnt");
    std::fs::create_dir_all(&mnt).expect("mount point");
    let mount = Command::new("mount").args(["-t", "tmpfs", "-o", "size=16m", "tmpfs"]).arg(&mnt).output();
    if !mount.as_ref().is_ok_and(|o| o.status.success()) {
        eprintln!(
            "skipped: cannot mount a tmpfs here (needs root with CAP_SYS_ADMIN): {:?}; the file-size-limit test covers \
             the same path",
            mount.map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        );
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
    let _guard = Unmount(mnt.clone());
    let out = mnt.join("run");
    let filler = mnt.join("filler");
    let ended = fault_mid_run(&out, &[], || {
        use std::io::Write;
        let mut f = std::fs::File::create(&filler).expect("filler");
        let block = vec![0u8; 1 << 16];
        while f.write_all(&block).is_ok() {}
        let _ = f.sync_all();
    });
    let msg = text(&ended);
    assert_eq!(ended.status.code(), Some(1), "{msg}");
    assert!(msg.contains("No space left on device") && msg.contains("the disk is full"), "{msg}");
    assert!(msg.contains("checkpoint.bin"), "the next checkpoint is the write that fails: {msg}");
    assert!(msg.contains("--resume"), "{msg}");
    assert_no_partial_files(&out);
    let steps = assert_valid_after_fault(&out);
    assert!(steps > 0, "the first checkpoint stays");
    std::fs::remove_file(&filler).expect("space freed");
    let resumed = run(&scene("flow-box.toml"), &out, true);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert_same_result(&reference, &out);
}

#[test]
fn a_run_directory_that_loses_write_permission_keeps_its_checkpoint_and_resumes_the_same() {
    let tmp = tempfile::tempdir().expect("tmp");
    let reference = tmp.path().join("reference");
    assert!(run(&scene("flow-box.toml"), &reference, false).status.success());
    // Root passes every permission check through CAP_DAC_OVERRIDE; the run
    // goes without it, as a user's process would.
    let wrap: &[&str] = if uid() == 0 {
        if Command::new("setpriv").arg("--version").output().is_err() {
            eprintln!("skipped: running as root and setpriv (util-linux) is missing to drop CAP_DAC_OVERRIDE");
            return;
        }
        &["setpriv", "--inh-caps=-all", "--bounding-set=-dac_override,-dac_read_search"]
    } else {
        &[]
    };
    let out = tmp.path().join("run");
    let melt = out.join("layer-01/melt");
    let mode = |m: u32| {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&melt, std::fs::Permissions::from_mode(m)).expect("chmod");
    };
    let ended = fault_mid_run(&out, wrap, || mode(0o555));
    let msg = text(&ended);
    mode(0o755);
    assert_eq!(ended.status.code(), Some(1), "{msg}");
    assert!(msg.contains("Permission denied") && msg.contains("write permission is missing"), "{msg}");
    assert_no_partial_files(&out);
    assert!(assert_valid_after_fault(&out) > 0);
    let resumed = run(&scene("flow-box.toml"), &out, true);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert_same_result(&reference, &out);
}

#[test]
fn a_file_size_limit_on_the_melt_outputs_keeps_the_finished_stage_as_its_checkpoint() {
    // The tiny conduction track: its checkpoints (T, peak T and the scan-end
    // T of 36,000 cells, 0.86 MB) fit under a 1 MB file-size limit, its
    // final state.bin (four fields, 1.15 MB) does not. The failed write ends
    // the run after the stage's last step: the checkpoint holds the finished
    // stage and the resume only writes the outputs.
    if Command::new("prlimit").arg("--version").output().is_err() {
        eprintln!("skipped: prlimit (util-linux) is missing");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let tiny = scene("tiny.toml");
    let reference = tmp.path().join("reference");
    assert!(run(&tiny, &reference, false).status.success());
    let out = tmp.path().join("run");
    // SIGXFSZ ignored (as the shell leaves it for the exec): the write that
    // passes the limit fails with EFBIG instead of killing the process.
    let script = format!(
        "trap '' XFSZ; exec prlimit --fsize=1000000 '{}' run '{}' --out '{}'",
        env!("CARGO_BIN_EXE_slmsim"),
        tiny.display(),
        out.display()
    );
    let limited =
        Command::new("sh").arg("-c").arg(script).env("SLMSIM_CACHE_DIR", common::cache_dir()).output().expect("sh");
    let msg = text(&limited);
    assert_eq!(limited.status.code(), Some(1), "{msg}");
    assert!(msg.contains("File too large") && msg.contains("a file-size limit was reached"), "{msg}");
    assert!(msg.contains("state.bin"), "the melt outputs are the first file past the limit: {msg}");
    assert_no_partial_files(&out);
    let plan = common::slmsim().args(["check", "--json"]).arg(&tiny).output().expect("check");
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).expect("JSON");
    assert_eq!(Some(assert_valid_after_fault(&out)), plan["plan"]["steps"].as_u64(), "the finished stage is kept");
    let resumed = run(&tiny, &out, true);
    assert!(resumed.status.success(), "{}", text(&resumed));
    let log = std::fs::read_to_string(out.join("slmsim.log")).expect("log");
    assert!(log.contains("resuming melt stage from step"), "{log}");
    assert_same_result(&reference, &out);
}
