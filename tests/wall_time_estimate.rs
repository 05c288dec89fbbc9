//! `check` says how long a run will take on this machine and `run` refuses
//! a plan beyond `--max-estimate`: the estimate's JSON keys, the refusal of
//! an absurd time step naming the estimate and the override, and the
//! cached throughput it comes from. (How close the estimate lands is a
//! measurement, in the README, not a test: timings are not asserted.)

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn slmsim(args: &[&str], scene: &Path) -> Output {
    common::slmsim().args(args).arg(scene).output().expect("slmsim runs")
}

#[test]
fn check_json_carries_an_estimate_per_stage() {
    let out = slmsim(&["check", "--json"], &scene("tiny.toml"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON value");
    let total = v["estimated_wall_time_s"].as_f64().expect("estimated_wall_time_s is a number");
    let stages = v["estimate"]["stages"].as_array().expect("estimate.stages");
    let names: Vec<&str> = stages.iter().filter_map(|s| s["stage"].as_str()).collect();
    assert_eq!(names, ["alpha", "melt", "surface"], "a bare-plate scene runs these stages");
    let mut sum = 0.0;
    for s in stages {
        let t = s["estimated_wall_time_s"].as_f64().expect("each stage has estimated_wall_time_s");
        assert!(t.is_finite() && t >= 0.0, "{s}");
        assert!(s["basis"].as_str().is_some_and(|b| !b.is_empty()), "{s}");
        sum += t;
    }
    assert!(total > 0.0 && (total - sum).abs() <= 1e-9 * total, "total {total} is not the sum {sum}");
    assert_eq!(v["estimate"]["complete"], true);
    // The figures came from the cache it names, measured on this machine.
    let file = v["estimate"]["throughput_file"].as_str().expect("throughput_file");
    assert_eq!(Path::new(file), common::cache_dir().join("throughput.json"));
    let cached: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(file).expect("cache written")).expect("cache is JSON");
    for key in ["conduction_s_per_cell_step", "flow_extra_s_per_cell_step", "dem_s_per_particle_step"] {
        assert!(cached[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {}", cached[key]);
    }
    // The text form prints the section too.
    let text = slmsim(&["check"], &scene("tiny.toml"));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("## Estimated wall time on this machine") && text.contains("total"), "{text}");
}

#[test]
fn an_absurd_time_step_passes_check_and_is_refused_by_run_naming_estimate_and_override() {
    let absurd = scene("absurd-dt.toml");
    let check = slmsim(&["check", "--json"], &absurd);
    assert!(check.status.success(), "check refuses a stable step: {}", String::from_utf8_lossy(&check.stderr));
    let v: serde_json::Value = serde_json::from_slice(&check.stdout).expect("JSON");
    let steps = v["plan"]["steps"].as_f64().expect("steps");
    assert!(steps > 1e15, "the plan has {steps} steps");
    let total = v["estimated_wall_time_s"].as_f64().expect("estimate");
    assert!(total > 7.0 * 86400.0, "2e16 steps estimated at {total} s");

    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("absurd");
    let run = common::slmsim().args(["run", "--out"]).arg(&out).arg(&absurd).output().expect("runs");
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "run was not refused as bad input: {err}");
    assert!(err.contains("absurd-dt.toml") && err.contains("estimated at"), "{err}");
    assert!(err.contains("--max-estimate"), "the override is not named: {err}");
    assert!(err.contains("time.dt"), "what to shorten is not named: {err}");
    assert!(!out.join("manifest.json").exists(), "a refused run started");
}

#[test]
fn max_estimate_is_the_limit_run_applies() {
    // The tiny track takes seconds: a limit of a millisecond refuses it,
    // a malformed limit is refused by the argument parser.
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("tiny");
    let run = |limit: &str| {
        common::slmsim()
            .args(["run", "--max-estimate", limit, "--out"])
            .arg(&out)
            .arg(scene("tiny.toml"))
            .output()
            .expect("runs")
    };
    let refused = run("1e-3");
    assert_eq!(refused.status.code(), Some(2), "{}", String::from_utf8_lossy(&refused.stderr));
    let bad = run("3 weeks");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown unit"), "{}", String::from_utf8_lossy(&bad.stderr));
    let ran = run("1h");
    assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    assert!(out.join("manifest.json").exists());
}

#[test]
fn a_run_estimated_past_an_hour_warns_before_it_starts() {
    use std::io::{BufRead, BufReader};
    // The tiny track at dt = 1e-11 s: 1.6e7 steps of 36,000 cells, hours.
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(scene("tiny.toml")).expect("scene");
    let long = tmp.path().join("hours.toml");
    std::fs::write(&long, text.replace("[time]\n", "[time]\ndt = 1.0e-11\n")).expect("written");
    let mut child = common::slmsim()
        .args(["run", "--out"])
        .arg(tmp.path().join("hours"))
        .arg(&long)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("starts");
    let stderr = child.stderr.take().expect("stderr");
    // Read stderr on a thread; give up after two minutes whatever it says.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("warning") && line.contains("estimated at") {
                let _ = tx.send(line);
                return;
            }
        }
    });
    let warned = rx.recv_timeout(std::time::Duration::from_secs(120)).ok();
    let _ = child.kill();
    let _ = child.wait();
    let line = warned.expect("no warning before the run started");
    assert!(line.contains("hours.toml") && (line.contains(" h") || line.contains("days")), "{line}");
}
