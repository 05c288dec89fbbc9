//! The VTK writer read back by an independent reader (Python's meshio):
//! dimensions, cell count, field names and every value.

use slmsim::formats::vtk::ImageData;
use std::process::Command;

fn meshio_available() -> bool {
    Command::new("python3").args(["-c", "import meshio"]).output().is_ok_and(|o| o.status.success())
}

#[test]
fn meshio_reads_back_dimensions_and_values() {
    if !meshio_available() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("meshio is required in CI (scripts/test.sh installs it)");
        }
        println!("skipping: python3 with meshio not installed (pip install meshio)");
        return;
    }
    let (nx, ny, nz) = (7usize, 5usize, 3usize);
    let h = 2.0e-6;
    let origin = [1.0e-6, -3.0e-6, 0.5e-6];
    // A field whose value encodes the cell centre, so cell order is checked too.
    let centre = |i: usize, j: usize, k: usize| {
        [origin[0] + (i as f64 + 0.5) * h, origin[1] + (j as f64 + 0.5) * h, origin[2] + (k as f64 + 0.5) * h]
    };
    let mut code = Vec::new();
    let mut alpha = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = centre(i, j, k);
                code.push(1.0e6 * c[0] + 1.0e9 * c[1] + 1.0e12 * c[2]);
                alpha.push((i + j + k) as f64 / 10.0);
            }
        }
    }
    let img =
        ImageData { cells: [nx, ny, nz], origin, spacing: [h; 3], fields: vec![("code", &code), ("alpha", &alpha)] };
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("f.vtk");
    let mut f = std::fs::File::create(&path).expect("create");
    img.write(&mut f).expect("write");
    drop(f);
    let script = r#"
import json, sys, meshio, numpy as np
m = meshio.read(sys.argv[1])
hexes = [b for b in m.cells if b.type == "hexahedron"]
conn = hexes[0].data
centres = m.points[conn].mean(axis=1)
out = {
    "points": int(len(m.points)),
    "cells": int(len(conn)),
    "names": sorted(m.cell_data.keys()),
    "bounds": [m.points.min(axis=0).tolist(), m.points.max(axis=0).tolist()],
    "code_err": float(np.max(np.abs(m.cell_data["code"][0].ravel() - (1e6 * centres[:, 0] + 1e9 * centres[:, 1] + 1e12 * centres[:, 2])))),
    "alpha": m.cell_data["alpha"][0].ravel().tolist(),
}
print(json.dumps(out))
"#;
    let out = Command::new("python3").arg("-c").arg(script).arg(&path).output().expect("python runs");
    assert!(out.status.success(), "meshio failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["points"], (nx + 1) * (ny + 1) * (nz + 1));
    assert_eq!(v["cells"], nx * ny * nz);
    assert_eq!(v["names"], serde_json::json!(["alpha", "code"]));
    let lo: Vec<f64> = serde_json::from_value(v["bounds"][0].clone()).expect("bounds");
    let hi: Vec<f64> = serde_json::from_value(v["bounds"][1].clone()).expect("bounds");
    for a in 0..3 {
        let n = [nx, ny, nz][a] as f64;
        assert!((lo[a] - origin[a]).abs() < 1e-15 && (hi[a] - (origin[a] + n * h)).abs() < 1e-15);
    }
    // Cell centres recomputed by meshio match the values the cells carry:
    // order and geometry agree (tolerance: the code's own round-off).
    assert!(v["code_err"].as_f64().expect("number") < 1e-6, "cell order or geometry differs: {}", v["code_err"]);
    let back: Vec<f64> = serde_json::from_value(v["alpha"].clone()).expect("alpha");
    assert_eq!(back, alpha, "values must round-trip exactly (binary doubles)");
}
