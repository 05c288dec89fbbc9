//! Files a finished melt stage leaves for people: the history CSV, the VTK
//! fields, the summary JSON and the PNG plots.

use super::artifacts::{write_fields, MeltResult};
use super::history::HistoryRow;
use super::melt::MeltRun;
use crate::formats::vtk::ImageData;
use crate::material::thermal::ThermalLaw;
use crate::report::plots::{heat_map, line_plot, Slice};
use crate::scene::scan::ScanPath;
use crate::scene::schema::PhysicsModel;
use crate::scene::Scene;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An output that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct OutputError {
    pub path: PathBuf,
    pub reason: String,
}

fn err(path: &Path, reason: impl ToString) -> OutputError {
    OutputError { path: path.to_path_buf(), reason: reason.to_string() }
}

/// Write everything; returns the files written.
pub fn write_melt_outputs(
    dir: &Path,
    scene: &Scene,
    run: &MeltRun,
    surface_height: f64,
    path: &ScanPath,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut files = Vec::new();
    let r = &run.result;
    // History CSV.
    let csv = dir.join("history.csv");
    let mut buf = Vec::new();
    let rows: Vec<Vec<f64>> = run.history.iter().map(HistoryRow::values).collect();
    crate::formats::csv::write_table(&mut buf, HistoryRow::COLUMNS, &rows).map_err(|e| err(&csv, e))?;
    super::rundir::write_atomic(&csv, &buf).map_err(|e| err(&csv, e))?;
    files.push(csv);
    // Final state (the next layer starts from it).
    let state = dir.join("state.bin");
    let header = serde_json::json!({
        "kind": "melt-state",
        "grid": r.grid,
        "time_s": r.summary.end_time_s,
        "scan_end_time_s": run.scan_end.time_s,
        "scan_end_laser": run.scan_end.laser,
    });
    // The temperature at the end of the scan path too (the convergence
    // study's temperature along the track, the paper's Fig. 7).
    write_fields(
        &state,
        &header,
        &[
            ("temperature", &r.temperature),
            ("peak_temperature", &r.peak_temperature),
            ("alpha", &r.alpha),
            ("scan_end_temperature", &run.scan_end.temperature),
        ],
    )
    .map_err(|e| err(&state, e))?;
    files.push(state);
    // Summary.
    let summary = dir.join("result.json");
    let text = serde_json::to_string_pretty(&r.summary).map_err(|e| err(&summary, e))?;
    super::rundir::write_atomic(&summary, text.as_bytes()).map_err(|e| err(&summary, e))?;
    files.push(summary);
    let law = ThermalLaw::new(&scene.material, scene.spec.physics.has(PhysicsModel::LatentHeat));
    if scene.spec.output.vtk {
        files.push(write_vtk(&dir.join("fields.vtk"), r, &law, &r.temperature, true)?);
        // The flow is kept at the end of the stage only.
        files.push(write_vtk(&dir.join("fields_scan_end.vtk"), r, &law, &run.scan_end.temperature, false)?);
    }
    if scene.spec.output.plots {
        files.extend(write_plots(dir, scene, run, surface_height, path)?);
    }
    Ok(files)
}

fn write_vtk(
    path: &Path,
    r: &MeltResult,
    law: &ThermalLaw,
    temperature: &[f64],
    with_flow: bool,
) -> Result<PathBuf, OutputError> {
    let melt: Vec<f64> = r.alpha.iter().zip(temperature).map(|(&a, &t)| a * law.liquid_fraction(t)).collect();
    let h = r.grid.cell_size;
    let mut fields: Vec<(&str, &[f64])> = vec![
        ("temperature_k", temperature),
        ("alpha", &r.alpha),
        ("melt_fraction", &melt),
        ("peak_temperature_k", &r.peak_temperature),
    ];
    let speed: Vec<f64>;
    if let Some(f) = r.flow.as_ref().filter(|_| with_flow) {
        let [u, v, w] = &f.velocity;
        speed = (0..u.len()).map(|c| (u[c] * u[c] + v[c] * v[c] + w[c] * w[c]).sqrt()).collect();
        fields.extend([
            ("velocity_x_m_s", u.as_slice()),
            ("velocity_y_m_s", v.as_slice()),
            ("velocity_z_m_s", w.as_slice()),
            ("speed_m_s", speed.as_slice()),
            ("pressure_rgh_pa", f.pressure_rgh.as_slice()),
        ]);
    }
    let img = ImageData { cells: [r.grid.nx, r.grid.ny, r.grid.nz], origin: [0.0; 3], spacing: [h; 3], fields };
    let tmp = path.with_extension("partial");
    let written = std::fs::File::create(&tmp).map_err(|e| err(path, e)).and_then(|f| {
        let mut f = std::io::BufWriter::new(f);
        img.write(&mut f).map_err(|e| err(path, e))?;
        f.flush().map_err(|e| err(path, e))
    });
    if let Err(e) = written {
        // A full disk leaves no half file taking the space.
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| err(path, e))?;
    Ok(path.to_path_buf())
}

fn write_plots(
    dir: &Path,
    scene: &Scene,
    run: &MeltRun,
    surface_height: f64,
    path: &ScanPath,
) -> Result<Vec<PathBuf>, OutputError> {
    let r = &run.result;
    let g = r.grid;
    let h = g.cell_size;
    let m = &scene.material;
    let levels = [m.solidus, m.liquidus];
    let t = &run.scan_end.temperature;
    let mut files = Vec::new();
    // Top view: the highest metal plane under the surface.
    let k_top = (((surface_height / h) - 0.5).floor().max(0.0) as usize).min(g.nz - 1);
    let top: Vec<f64> = (0..g.plane()).map(|c| t[c + k_top * g.plane()]).collect();
    let ext = g.extent();
    let p = dir.join("top.png");
    heat_map(
        &p,
        &format!(
            "T at z = {:.1} um, t = {:.1} us (end of scan); solidus and liquidus contours",
            (k_top as f64 + 0.5) * h * 1e6,
            run.scan_end.time_s * 1e6
        ),
        &Slice { values: &top, nx: g.nx, ny: g.ny, extent: [0.0, ext[0], 0.0, ext[1]], axis_labels: ["x", "y"] },
        "T [K]",
        Some(&top),
        &levels,
    )
    .map_err(|e| err(&p, e))?;
    files.push(p);
    // Longitudinal section through the beam at the end of the scan.
    let j = ((run.scan_end.laser[1] / h).floor().max(0.0) as usize).min(g.ny - 1);
    let sec: Vec<f64> =
        (0..g.nz).flat_map(|k| (0..g.nx).map(move |i| (i, k))).map(|(i, k)| t[g.index(i, j, k)]).collect();
    let p = dir.join("section.png");
    heat_map(
        &p,
        &format!("T in the x-z plane y = {:.1} um at the end of the scan", (j as f64 + 0.5) * h * 1e6),
        &Slice { values: &sec, nx: g.nx, ny: g.nz, extent: [0.0, ext[0], 0.0, ext[2]], axis_labels: ["x", "z"] },
        "T [K]",
        Some(&sec),
        &levels,
    )
    .map_err(|e| err(&p, e))?;
    files.push(p);
    // Cross-section of the melted track: peak T ever in the y-z plane at mid-track.
    let first = path.segments.iter().find(|s| s.power > 0.0 && s.duration > 0.0);
    let xm = first.map_or(0.5 * ext[0], |s| 0.5 * (s.from[0] + s.to[0]));
    let i = ((xm / h).floor().max(0.0) as usize).min(g.nx - 1);
    let cross: Vec<f64> = (0..g.nz)
        .flat_map(|k| (0..g.ny).map(move |j| (j, k)))
        .map(|(j, k)| {
            let c = g.index(i, j, k);
            if r.alpha[c] >= 0.5 {
                r.peak_temperature[c]
            } else {
                f64::NAN
            }
        })
        .collect();
    let p = dir.join("track_section.png");
    heat_map(
        &p,
        &format!(
            "Peak T ever in the y-z plane x = {:.1} um; liquidus contour = melted track",
            (i as f64 + 0.5) * h * 1e6
        ),
        &Slice { values: &cross, nx: g.ny, ny: g.nz, extent: [0.0, ext[1], 0.0, ext[2]], axis_labels: ["y", "z"] },
        "peak T [K]",
        Some(&cross),
        &[m.liquidus],
    )
    .map_err(|e| err(&p, e))?;
    files.push(p);
    // Melt-pool size against time.
    let col = |f: fn(&HistoryRow) -> f64| run.history.iter().map(f).collect::<Vec<f64>>();
    let time = col(|r| r.time_s);
    let (l, w, d) = (col(|r| r.melt_length_m), col(|r| r.melt_width_m), col(|r| r.melt_depth_m));
    let p = dir.join("pool.png");
    line_plot(
        &p,
        "Melt pool (T above liquidus)",
        &time,
        "t [s]",
        &[("length", &l), ("width", &w), ("depth", &d)],
        "size [m]",
    )
    .map_err(|e| err(&p, e))?;
    files.push(p);
    Ok(files)
}
