//! The melt stage's ParaView time series (`output.vtk_interval`), read back
//! by an independent reader, VTK's own `vtkXMLImageDataReader` (Python
//! `vtk`): one frame per interval with T, alpha and melt fraction (and U,
//! p_rgh with flow), the collection's times in order, the last frame equal
//! to the stage's final fields (`fields.vtk`, read by meshio), and a run
//! killed and resumed writing the same frames, byte for byte, as one that
//! was not.

mod common;

use common::{slmsim, wait_for_checkpoint};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(name)
}

fn python_has(module: &str) -> bool {
    Command::new("python3").args(["-c", &format!("import {module}")]).output().is_ok_and(|o| o.status.success())
}

fn readers_available() -> bool {
    if python_has("vtk") && python_has("meshio") {
        return true;
    }
    assert!(
        !std::env::var("CI").is_ok_and(|v| v == "true"),
        "python3 with vtk and meshio is required in CI (scripts/test.sh installs them)"
    );
    println!("skipping: python3 with vtk and meshio not installed (pip install vtk meshio)");
    false
}

/// `scene` with a time series every `interval` s, written into `dir`.
fn with_series(name: &str, interval: f64, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(scene(name)).expect("scene");
    assert!(text.contains("[output]\n"), "{name} has no [output] table");
    let path = dir.join(name);
    std::fs::write(&path, text.replace("[output]\n", &format!("[output]\nvtk_interval = {interval:e}\n")))
        .expect("written");
    path
}

const READ: &str = r#"
import json, sys, vtk, meshio, numpy as np
import xml.etree.ElementTree as ET
from vtk.util.numpy_support import vtk_to_numpy
melt = sys.argv[1]
frames = []
for ds in ET.parse(melt + "/series.pvd").getroot().iter("DataSet"):
    r = vtk.vtkXMLImageDataReader()
    r.SetFileName(melt + "/" + ds.get("file"))
    r.Update()
    img = r.GetOutput()
    cd = img.GetCellData()
    names = [cd.GetArrayName(i) for i in range(cd.GetNumberOfArrays())]
    arrays = {n: vtk_to_numpy(cd.GetArray(n)) for n in names}
    frames.append({
        "time": float(ds.get("timestep")),
        "cells": int(img.GetNumberOfCells()),
        "dims": list(img.GetDimensions()),
        "spacing": list(img.GetSpacing()),
        "names": names,
        "t_max": float(arrays["temperature_k"].max()),
        "alpha_range": [float(arrays["alpha"].min()), float(arrays["alpha"].max())],
    })
    last = arrays
final = meshio.read(melt + "/fields.vtk").cell_data
diff = float(np.max(np.abs(final["temperature_k"][0].ravel() - last["temperature_k"])))
print(json.dumps({"frames": frames, "last_vs_final_t": diff}))
"#;

fn read_series(melt: &Path) -> serde_json::Value {
    let out = Command::new("python3").args(["-c", READ]).arg(melt).output().expect("python3 runs");
    assert!(out.status.success(), "reader failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn a_series_reads_back_in_vtk_with_its_times_and_the_final_fields() {
    if !readers_available() {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let s = with_series("tiny.toml", 2.0e-5, tmp.path());
    let out = tmp.path().join("run");
    let run = slmsim().args(["run", "--json", "--out"]).arg(&out).arg(&s).output().expect("runs");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).expect("JSON");
    let end = report["melt"][0]["end_time_s"].as_f64().expect("end time");
    let v = read_series(&out.join("layer-01/melt"));
    let frames = v["frames"].as_array().expect("frames");
    // A frame at 0, one every 2e-5 s, and the end: floor(end / 2e-5) + 2 at most.
    let expected = (end / 2.0e-5).floor() as usize + 1;
    assert!(frames.len() == expected || frames.len() == expected + 1, "{} frames for end {end}", frames.len());
    let times: Vec<f64> = frames.iter().map(|f| f["time"].as_f64().expect("time")).collect();
    assert_eq!(times[0], 0.0);
    assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
    assert!((times[times.len() - 1] - end).abs() < 1e-9 * end, "the last frame is not at the end: {times:?}");
    for f in frames {
        assert_eq!(f["cells"], 60 * 30 * 20, "{f}");
        assert_eq!(f["dims"], serde_json::json!([61, 31, 21]), "points = cells + 1 per axis");
        assert_eq!(f["names"], serde_json::json!(["temperature_k", "alpha", "melt_fraction"]), "{f}");
        let a = &f["alpha_range"];
        assert!(a[0].as_f64() >= Some(0.0) && a[1].as_f64() <= Some(1.0), "{a}");
    }
    // The laser heats: the peak rises from the first frame.
    assert!(frames[0]["t_max"].as_f64() < frames[1]["t_max"].as_f64());
    // The last frame is the final state, as the legacy writer wrote it.
    assert_eq!(v["last_vs_final_t"].as_f64(), Some(0.0), "{v}");
    let series = &report["melt"][0]["series"];
    assert_eq!(series["frames"].as_u64(), Some(frames.len() as u64), "{series}");
    assert!(series["bytes"].as_u64().is_some_and(|b| b > 0));
}

#[test]
fn a_killed_and_resumed_run_writes_the_same_frames() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = with_series("long.toml", 1.0e-5, tmp.path());
    let whole = tmp.path().join("whole");
    let run = slmsim().args(["run", "--out"]).arg(&whole).arg(&s).output().expect("runs");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let broken = tmp.path().join("broken");
    let mut child = slmsim()
        .args(["run", "--out"])
        .arg(&broken)
        .arg(&s)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawns");
    let checkpoint = broken.join("layer-01/melt/checkpoint.bin");
    wait_for_checkpoint(&mut child, &checkpoint, Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(400));
    let _ = child.kill();
    let _ = child.wait();
    assert!(!broken.join("layer-01/melt/state.bin").exists(), "the run finished before the kill");
    let resumed = slmsim().args(["run", "--resume", "--out"]).arg(&broken).arg(&s).output().expect("runs");
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let read = |d: &Path| std::fs::read_to_string(d.join("layer-01/melt/series.pvd")).expect("series.pvd");
    assert_eq!(read(&whole), read(&broken), "the collections differ");
    let frames = slmsim::formats::vti::read_pvd(&read(&whole));
    assert!(frames.len() > 3);
    for (_, file) in &frames {
        let a = std::fs::read(whole.join("layer-01/melt").join(file)).expect("frame");
        let b = std::fs::read(broken.join("layer-01/melt").join(file)).expect("frame");
        assert!(a == b, "{file} differs after the kill and resume");
    }
}

#[test]
fn particles_as_vtp_read_back_in_vtk_point_for_point() {
    if !readers_available() {
        return;
    }
    let n = 257;
    let centres: Vec<[f64; 3]> =
        (0..n).map(|i| [i as f64 * 1e-6, (i % 7) as f64 * 2e-6, (i % 3) as f64 * 3e-6]).collect();
    let radii: Vec<f64> = (0..n).map(|i| 5e-6 + (i % 11) as f64 * 1e-7).collect();
    let velocities: Vec<[f64; 3]> = (0..n).map(|i| [0.0, -(i as f64) * 1e-4, 1e-3]).collect();
    let cloud = slmsim::formats::vti::PointCloud { centres: &centres, radii: &radii, velocities: &velocities };
    let tmp = tempfile::tempdir().expect("tmp");
    let path = tmp.path().join("p.vtp");
    let mut buf = Vec::new();
    cloud.write(&mut buf).expect("written");
    std::fs::write(&path, buf).expect("saved");
    let script = r#"
import json, sys, vtk
from vtk.util.numpy_support import vtk_to_numpy
r = vtk.vtkXMLPolyDataReader()
r.SetFileName(sys.argv[1])
r.Update()
o = r.GetOutput()
pd = o.GetPointData()
print(json.dumps({
    "points": vtk_to_numpy(o.GetPoints().GetData()).tolist(),
    "verts": int(o.GetNumberOfVerts()),
    "radius": vtk_to_numpy(pd.GetArray("radius")).tolist(),
    "id": vtk_to_numpy(pd.GetArray("id")).tolist(),
    "velocity": vtk_to_numpy(pd.GetArray("velocity")).tolist(),
}))
"#;
    let out = Command::new("python3").args(["-c", script]).arg(&path).output().expect("python3 runs");
    assert!(out.status.success(), "reader failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["verts"], n);
    let as_f64 = |x: &serde_json::Value| x.as_f64().expect("number");
    for i in 0..n {
        for d in 0..3 {
            assert_eq!(as_f64(&v["points"][i][d]), centres[i][d], "point {i}");
            assert_eq!(as_f64(&v["velocity"][i][d]), velocities[i][d], "velocity {i}");
        }
        assert_eq!(as_f64(&v["radius"][i]), radii[i]);
        assert_eq!(v["id"][i], i + 1);
    }
}
