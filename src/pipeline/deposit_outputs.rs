//! Files a finished deposit stage leaves: the bed (JSON, the next stage's
//! input), particles as VTK for ParaView, packing against height, the top
//! height map and the size histogram against the requested distribution
//! (CSV beside each PNG).

use super::artifacts::ParticleBed;
use super::deposit::{DepositPlan, DepositSummary};
use super::outputs::OutputError;
use super::rundir::write_atomic;
use crate::formats::vti::PointCloud;
use crate::formats::vtk_particles::{write_particles, Dataset, VtkParticle};
use crate::geometry::bed::PackingBin;
use crate::geometry::powder::truncated_cdf;
use crate::report::plots::{heat_map, line_plot, Slice};
use std::path::{Path, PathBuf};

fn err(path: &Path, reason: impl ToString) -> OutputError {
    OutputError { path: path.to_path_buf(), reason: reason.to_string() }
}

/// The bed file the alpha stage reads.
pub const BED_FILE: &str = "bed.json";

/// Save the bed (JSON, 17 significant digits: exact round trip).
pub fn save_bed(path: &Path, bed: &ParticleBed) -> Result<(), OutputError> {
    let text = serde_json::to_string(bed).map_err(|e| err(path, e))?;
    write_atomic(path, text.as_bytes()).map_err(|e| err(path, e))
}

/// Read a bed saved by [`save_bed`].
pub fn load_bed(path: &Path) -> Result<ParticleBed, OutputError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, e))?;
    serde_json::from_str(&text).map_err(|e| err(path, e))
}

/// Write the particles as legacy VTK (POLYDATA vertices with radius, id, velocity).
pub fn write_bed_vtk(path: &Path, bed: &ParticleBed, title: &str) -> Result<(), OutputError> {
    let particles: Vec<VtkParticle> = bed
        .centres
        .iter()
        .zip(&bed.radii)
        .zip(&bed.velocities)
        .enumerate()
        .map(|(i, ((c, r), v))| VtkParticle { id: i as u64 + 1, kind: 1, centre: *c, radius: *r, velocity: *v })
        .collect();
    let mut buf = Vec::new();
    write_particles(&particles, Dataset::PolyData, title, &mut buf).map_err(|e| err(path, e))?;
    write_atomic(path, &buf).map_err(|e| err(path, e))
}

/// Write the particles as VTK XML PolyData (`.vtp`: vertices with radius,
/// id, velocity), the format ParaView's time series and readers prefer.
pub fn write_bed_vtp(path: &Path, bed: &ParticleBed) -> Result<(), OutputError> {
    let cloud = PointCloud { centres: &bed.centres, radii: &bed.radii, velocities: &bed.velocities };
    let mut buf = Vec::new();
    cloud.write(&mut buf).map_err(|e| err(path, e))?;
    write_atomic(path, &buf).map_err(|e| err(path, e))
}

/// The bed (`bed.json`, the alpha stage's input) and everything people look
/// at; `tops` is the top-height raster of [`super::deposit_run::summarize`].
/// Returns the files written.
pub fn write_deposit_outputs(
    dir: &Path,
    bed: &ParticleBed,
    plan: &DepositPlan,
    summary: &DepositSummary,
    profile: &[PackingBin],
    tops: &[f64],
    plots: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    let bed_file = dir.join(BED_FILE);
    save_bed(&bed_file, bed)?;
    let mut files = vec![bed_file];
    let vtk = dir.join("particles.vtk");
    write_bed_vtk(&vtk, bed, &format!("slmsim layer {} bed", plan.layer))?;
    files.push(vtk);
    let vtp = dir.join("particles.vtp");
    write_bed_vtp(&vtp, bed)?;
    files.push(vtp);
    let initial = dir.join("cloud.vtk");
    let cloud = ParticleBed {
        centres: plan.cloud.centres.clone(),
        radii: plan.cloud.radii.clone(),
        velocities: vec![[0.0; 3]; plan.cloud.radii.len()],
    };
    write_bed_vtk(&initial, &cloud, &format!("slmsim layer {} initial cloud", plan.layer))?;
    files.push(initial);
    let json = dir.join("deposit.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| err(&json, e))?;
    write_atomic(&json, text.as_bytes()).map_err(|e| err(&json, e))?;
    files.push(json);
    // Packing against height.
    let csv = dir.join("packing.csv");
    let rows: Vec<Vec<f64>> = profile.iter().map(|b| vec![b.z_m, b.packing_fraction]).collect();
    files.push(table(&csv, &["z_m", "packing_fraction"], &rows)?);
    // Top heights.
    let [nx, ny] = plan.raster();
    let csv = dir.join("top_heights.csv");
    let rows: Vec<Vec<f64>> = (0..nx * ny)
        .map(|c| {
            let (i, j) = (c % nx, c / nx);
            vec![(i as f64 + 0.5) * plan.lx / nx as f64, (j as f64 + 0.5) * plan.ly / ny as f64, tops[c]]
        })
        .collect();
    files.push(table(&csv, &["x_m", "y_m", "top_height_m"], &rows)?);
    // Sizes: histogram of the deposited bed against the requested distribution.
    let p = &plan.size_params;
    let bins = 20usize;
    let w = (p.max_diameter - p.min_diameter) / bins as f64;
    let mut counts = vec![0.0; bins];
    for r in &bed.radii {
        let k = (((2.0 * r - p.min_diameter) / w).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1.0;
    }
    let n = bed.radii.len().max(1) as f64;
    let centres: Vec<f64> = (0..bins).map(|k| p.min_diameter + (k as f64 + 0.5) * w).collect();
    let observed: Vec<f64> = counts.iter().map(|c| c / n).collect();
    let expected: Vec<f64> = (0..bins)
        .map(|k| {
            let a = p.min_diameter + k as f64 * w;
            truncated_cdf(p, a + w) - truncated_cdf(p, a)
        })
        .collect();
    let csv = dir.join("sizes.csv");
    let rows: Vec<Vec<f64>> = (0..bins).map(|k| vec![centres[k], observed[k], expected[k]]).collect();
    files.push(table(&csv, &["diameter_m", "deposited_fraction", "requested_fraction"], &rows)?);
    if plots {
        let um: Vec<f64> = centres.iter().map(|d| d * 1e6).collect();
        let png = dir.join("size_histogram.png");
        line_plot(
            &png,
            &format!("particle sizes, layer {} ({} particles)", plan.layer, bed.radii.len()),
            &um,
            "diameter [um]",
            &[("deposited", &observed), ("requested log-normal", &expected)],
            "number fraction per bin",
        )
        .map_err(|e| err(&png, e))?;
        files.push(png);
        if profile.len() >= 2 {
            let png = dir.join("packing.png");
            let z: Vec<f64> = profile.iter().map(|b| b.z_m * 1e6).collect();
            let f: Vec<f64> = profile.iter().map(|b| b.packing_fraction).collect();
            line_plot(
                &png,
                "packing fraction against height",
                &z,
                "z [um]",
                &[("packing fraction", &f)],
                "solid fraction",
            )
            .map_err(|e| err(&png, e))?;
            files.push(png);
        }
        let png = dir.join("top_height.png");
        let slice = Slice { values: tops, nx, ny, extent: [0.0, plan.lx, 0.0, plan.ly], axis_labels: ["x", "y"] };
        heat_map(&png, "powder top height [m]", &slice, "z [m]", None, &[]).map_err(|e| err(&png, e))?;
        files.push(png);
    }
    Ok(files)
}

fn table(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<PathBuf, OutputError> {
    let mut buf = Vec::new();
    crate::formats::csv::write_table(&mut buf, header, rows).map_err(|e| err(path, e))?;
    write_atomic(path, &buf).map_err(|e| err(path, e))?;
    Ok(path.to_path_buf())
}
