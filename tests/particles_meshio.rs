//! The particle VTK writer read back by independent readers: Python's meshio (the
//! UNSTRUCTURED_GRID variant; meshio 5 has no POLYDATA reader) and ParaView's own VTK reader via
//! `pvpython` (the POLYDATA variant). Points, vertex cells and every point-data value.
//!
//! meshio missing: skip with a printed reason, fail under CI=true. pvpython missing: skip with a
//! printed reason (ParaView is not part of the CI image).

use slmsim::formats::vtk_particles::{write_particles, Dataset, VtkParticle};
use std::process::Command;

fn particles() -> Vec<VtkParticle> {
    (0..37u32)
        .map(|i| {
            let f = (f64::from(i) * 0.618_033_988_749_895).fract();
            VtkParticle {
                id: u64::from(1000 + 3 * i),
                kind: 1 + i % 3,
                centre: [1e-5 * f64::from(i), 2.5e-5 * f, -3.0e-6 + 1.0e-7 * f64::from(i * i)],
                radius: 8.6e-6 * (0.5 + f),
                velocity: [f - 0.5, 1.0 / (1.0 + f64::from(i)), -9.81 * f],
            }
        })
        .collect()
}

const SCRIPT: &str = r#"
import json, sys
import numpy as np
def bits(a):
    # Exact doubles as integers (JSON float parsing may round in the last bit).
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64).tolist()
out = {}
if sys.argv[2] == "meshio":
    import meshio
    m = meshio.read(sys.argv[1])
    out["points"] = bits(m.points)
    out["cells"] = [[b.type, b.data.ravel().tolist()] for b in m.cells]
    out["radius"] = bits(m.point_data["radius"].ravel())
    out["id"] = m.point_data["id"].ravel().tolist()
    out["type"] = m.point_data["type"].ravel().tolist()
    out["velocity"] = bits(m.point_data["velocity"])
else:
    from vtkmodules.vtkIOLegacy import vtkPolyDataReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
    r = vtkPolyDataReader()
    r.SetFileName(sys.argv[1])
    r.ReadAllScalarsOn()
    r.ReadAllVectorsOn()
    r.Update()
    d = r.GetOutput()
    out["points"] = bits(vtk_to_numpy(d.GetPoints().GetData()))
    conn = vtk_to_numpy(d.GetVerts().GetConnectivityArray()).tolist()
    out["cells"] = [["vertex", conn]]
    pd = d.GetPointData()
    for name in ["radius", "id", "type", "velocity"]:
        a = vtk_to_numpy(pd.GetArray(name))
        out[name] = bits(a) if name in ("radius", "velocity") else a.tolist()
print(json.dumps(out))
"#;

fn check(reader: &str, dataset: Dataset) {
    let p = particles();
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("p.vtk");
    let mut f = std::fs::File::create(&path).expect("create");
    write_particles(&p, dataset, "test particles", &mut f).expect("write");
    drop(f);
    let prog = if reader == "meshio" { "python3" } else { "pvpython" };
    let out = Command::new(prog).arg("-c").arg(SCRIPT).arg(&path).arg(reader).output().expect("python runs");
    assert!(out.status.success(), "{reader} failed: {}", String::from_utf8_lossy(&out.stderr));
    // pvpython may print banners: take the last line.
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = stdout.lines().last().expect("output");
    let v: serde_json::Value = serde_json::from_str(json).expect("json");
    let bits3 = |x: &[[f64; 3]]| x.iter().map(|c| c.map(f64::to_bits)).collect::<Vec<_>>();
    let points: Vec<[u64; 3]> = serde_json::from_value(v["points"].clone()).expect("points");
    let centres: Vec<[f64; 3]> = p.iter().map(|q| q.centre).collect();
    assert_eq!(points, bits3(&centres), "{reader}: points must be exact doubles");
    let cells: Vec<(String, Vec<i64>)> = serde_json::from_value(v["cells"].clone()).expect("cells");
    assert_eq!(cells.len(), 1);
    assert_eq!(cells[0].0, "vertex");
    assert_eq!(cells[0].1, (0..p.len() as i64).collect::<Vec<_>>(), "{reader}: one vertex per point, in order");
    let radius: Vec<u64> = serde_json::from_value(v["radius"].clone()).expect("radius");
    assert_eq!(radius, p.iter().map(|q| q.radius.to_bits()).collect::<Vec<_>>());
    let id: Vec<i64> = serde_json::from_value(v["id"].clone()).expect("id");
    assert_eq!(id, p.iter().map(|q| q.id as i64).collect::<Vec<_>>());
    let kind: Vec<i64> = serde_json::from_value(v["type"].clone()).expect("type");
    assert_eq!(kind, p.iter().map(|q| i64::from(q.kind)).collect::<Vec<_>>());
    let vel: Vec<[u64; 3]> = serde_json::from_value(v["velocity"].clone()).expect("velocity");
    let velocities: Vec<[f64; 3]> = p.iter().map(|q| q.velocity).collect();
    assert_eq!(vel, bits3(&velocities));
}

#[test]
fn meshio_reads_back_particles() {
    let ok = Command::new("python3").args(["-c", "import meshio"]).output().is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("meshio is required in CI (scripts/test.sh installs it)");
        }
        println!("skipping: python3 with meshio not installed (pip install meshio)");
        return;
    }
    check("meshio", Dataset::UnstructuredGrid);
}

#[test]
fn paraview_reads_back_polydata_particles() {
    let ok = Command::new("pvpython")
        .args(["-c", "from vtkmodules.vtkIOLegacy import vtkPolyDataReader"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("skipping: pvpython (ParaView) not installed");
        return;
    }
    check("vtk", Dataset::PolyData);
}
