//! `slmsim sweep` on the local path: three cases of the tiny track at three
//! laser powers run as processes two at a time, gathered into sweep.csv,
//! sweep.json and sweep.png; a sweep killed (SIGKILL to its whole process
//! group) while its second case runs continues case by case: the finished
//! case is not run again and the table comes out the same. The same sweep
//! as a SLURM job array on the single-node SLURM that
//! `scripts/slurm-local.sh` starts (skipped, saying why, where none runs).

mod common;

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

fn sweep_file(dir: &Path) -> PathBuf {
    let base = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/tiny.toml");
    let text = format!(
        "scene = \"{}\"\ntitle = \"tiny track against power\"\n[parameters]\n\"laser.power\" = [100.0, 150.0, 200.0]\n\
         \"time.cool_down\" = [80.0e-6]\n[slurm]\ncpus_per_task = 1\n",
        base.display()
    );
    let path = dir.join("power.toml");
    std::fs::write(&path, text).expect("sweep file");
    path
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let r = common::slmsim().args(["sweep", "--json", "--out"]).arg(out).args(extra).arg(file).output().expect("runs");
    assert!(r.status.success(), "sweep failed: {}", String::from_utf8_lossy(&r.stderr));
    serde_json::from_slice(&r.stdout).expect("one JSON value")
}

/// The rows of sweep.csv as (header, rows of cells).
fn table(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let mut lines = text.lines().map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    let header = lines.next().expect("header");
    (header, lines.collect())
}

#[test]
fn a_local_sweep_runs_its_cases_and_resumes_case_by_case_after_a_kill() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = sweep_file(tmp.path());
    let reference = tmp.path().join("reference");
    let report = sweep(&file, &reference, &["--jobs", "2"]);
    assert_eq!((report["cases"].as_u64(), report["done"].as_u64()), (Some(3), Some(3)), "{report}");
    let (header, rows) = table(&reference);
    assert_eq!(&header[..4], ["case", "status", "laser.power", "time.cool_down"]);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let num = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().expect("number");
    assert_eq!(rows.len(), 3);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], format!("case-{:03}", i + 1));
        assert_eq!(r[1], "done");
        assert_eq!(num(r, "laser.power"), [100.0, 150.0, 200.0][i]);
    }
    // More power, a hotter and wider pool (the runs differ as the scenes do).
    for w in rows.windows(2) {
        assert!(num(&w[1], "peak_temperature_k") > num(&w[0], "peak_temperature_k"));
        assert!(num(&w[1], "melted_track_width_m") > num(&w[0], "melted_track_width_m"));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reference.join("sweep.json")).expect("json")).expect("json");
    assert_eq!(json["rows"][2]["laser.power"].as_f64(), Some(200.0));
    // The CSV carries ten significant digits, the JSON every bit.
    let peak = json["rows"][2]["peak_temperature_k"].as_f64().expect("peak");
    assert!((peak / num(&rows[2], "peak_temperature_k") - 1.0).abs() < 1e-9, "{peak}");
    let png = std::fs::read(reference.join("sweep.png")).expect("sweep.png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // Kill the whole sweep (its processes too) once the second case runs.
    let killed = tmp.path().join("killed");
    let mut child = common::slmsim()
        .args(["sweep", "--jobs", "1", "--out"])
        .arg(&killed)
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("spawns");
    let second = killed.join("cases/case-002.log");
    let start = Instant::now();
    while !second.exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "the second case never started");
        assert!(child.try_wait().expect("wait").is_none(), "the sweep ended before its second case started");
        std::thread::sleep(Duration::from_millis(5));
    }
    let group = format!("-{}", child.id());
    assert!(std::process::Command::new("kill").args(["-KILL", "--", &group]).status().expect("kill").success());
    let _ = child.wait();
    let first = killed.join("cases/case-001.report.json");
    let before = std::fs::read(&first).expect("the first case finished");
    assert!(!killed.join("cases/case-002.report.json").exists(), "the second case finished before the kill");
    let collected = sweep(&file, &killed, &["--collect"]);
    assert_eq!(collected["done"].as_u64(), Some(1), "{collected}");
    let resumed = sweep(&file, &killed, &[]);
    assert_eq!(resumed["done"].as_u64(), Some(3), "{resumed}");
    assert_eq!(std::fs::read(&first).expect("report"), before, "the finished case ran again");
    // The same table, but for the wall times.
    let (_, again) = table(&killed);
    let wall = col("wall_time_s");
    for (a, b) in again.iter().zip(&rows) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if i != wall {
                assert_eq!(x, y, "{} differs after the kill: {x} against {y}", header[i]);
            }
        }
    }
}

#[test]
fn sbatch_missing_is_an_error_that_names_the_script() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("slurm");
    let r = common::slmsim()
        .args(["sweep", "--slurm", "--out"])
        .arg(&out)
        .arg(&file)
        .env("PATH", "/nonexistent")
        .output()
        .expect("runs");
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("sbatch") && err.contains("sweep.sbatch"), "{err}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).expect("script written");
    assert!(script.contains("#SBATCH --array=1-3"), "{script}");
}

/// Why no SLURM can take a job here, or `None` when one can.
fn no_slurm() -> Option<String> {
    let sinfo = match std::process::Command::new("sinfo").args(["-h", "-o", "%T"]).output() {
        Ok(o) => o,
        Err(e) => return Some(format!("sinfo: {e} (install slurm-wlm, or run scripts/slurm-local.sh as root)")),
    };
    let states = String::from_utf8_lossy(&sinfo.stdout).to_string();
    if !sinfo.status.success() || !states.lines().any(|s| ["idle", "mixed", "allocated"].contains(&s.trim())) {
        return Some(format!(
            "no SLURM node is up (sinfo: {}{}); scripts/slurm-local.sh starts one",
            states.trim(),
            String::from_utf8_lossy(&sinfo.stderr).trim()
        ));
    }
    None
}

#[test]
fn a_slurm_sweep_runs_as_a_job_array_and_is_collected() {
    if let Some(reason) = no_slurm() {
        eprintln!("skipped: {reason}");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("slurm");
    let submitted = sweep(&file, &out, &["--slurm"]);
    let id = submitted["slurm_job_id"].as_str().expect("job id").to_string();
    assert!(!id.is_empty() && id.chars().all(|c| c.is_ascii_digit()), "job id {id:?}");
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("slurm.json")).expect("slurm.json")).expect("json");
    assert_eq!(record["job_id"].as_str(), Some(id.as_str()));
    let start = Instant::now();
    loop {
        let q = std::process::Command::new("squeue").args(["-h", "-j", &id]).output().expect("squeue");
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(600), "job {id} still queued or running after 10 min");
        std::thread::sleep(Duration::from_millis(500));
    }
    let collected = sweep(&file, &out, &["--collect"]);
    assert_eq!(collected["done"].as_u64(), Some(3), "{collected}");
    // Each case ran as its own array task.
    for task in 1..=3 {
        assert!(out.join(format!("cases/slurm-{id}_{task}.out")).is_file(), "task {task} left no SLURM output");
    }
    let (header, rows) = table(&out);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let peaks: Vec<f64> = rows.iter().map(|r| r[col("peak_temperature_k")].parse().expect("number")).collect();
    assert!(peaks.windows(2).all(|w| w[1] > w[0]), "peak T against power: {peaks:?}");
}

#[test]
fn the_shipped_studies_load_with_every_case_valid() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).expect("studies/") {
        let path = e.expect("entry").path();
        if path.extension().is_some_and(|x| x == "toml") {
            let s = slmsim::studies::sweep::Sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let cases = s.cases().expect("cases");
            assert!(cases.len() >= 3, "{}: {} cases", path.display(), cases.len());
            n += 1;
        }
    }
    assert!(n >= 2, "no sweep files in studies/");
}
