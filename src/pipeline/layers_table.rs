//! `layers.csv` (one row per layer and track), `layers.json` and
//! `layers.png` at the top of the run directory, rewritten after every
//! layer so a long build can be watched as it grows.

use super::outputs::OutputError;
use super::rundir::write_atomic;
use super::surface_stage::LayerSummary;
use std::path::{Path, PathBuf};

/// Columns of `layers.csv`.
pub const COLUMNS: [&str; 25] = [
    "layer",
    "track",
    "hatch_angle_deg",
    "track_width_m",
    "track_width_std_m",
    "track_height_m",
    "melt_depth_m",
    "track_stations",
    "previous_surface_height_m",
    "mean_surface_height_m",
    "sa_m",
    "sq_m",
    "sz_m",
    "sa_box_m",
    "pores",
    "pore_volume_m3",
    "largest_pore_diameter_m",
    "particles",
    "unmelted_particles",
    "partly_melted_particles",
    "fully_melted_particles",
    "relative_density",
    "metal_left_domain_m3",
    "next_gap_volume_m3",
    "liquid_metal_m3",
];

/// The rows: each layer's numbers repeated on each of its tracks (a layer
/// without tracks gets one row with track 0).
pub fn rows(layers: &[LayerSummary]) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for l in layers {
        let common = |track: usize, t: Option<&crate::geometry::layer_metrics::TrackMetrics>| {
            let nan = f64::NAN;
            vec![
                f64::from(l.layer),
                track as f64,
                l.hatch_angle_deg,
                t.map_or(nan, |t| t.width_mean_m),
                t.map_or(nan, |t| t.width_std_m),
                t.map_or(nan, |t| t.height_m),
                t.map_or(nan, |t| t.depth_m),
                t.map_or(0.0, |t| t.stations as f64),
                l.previous_surface_height_m,
                l.roughness.mean_height_m,
                l.roughness.sa_m,
                l.roughness.sq_m,
                l.roughness.sz_m,
                l.roughness_box.sa_m,
                l.pores as f64,
                l.pore_volume_m3,
                l.largest_pore_diameter_m,
                l.particles as f64,
                l.unmelted_particles as f64,
                l.partly_melted_particles as f64,
                l.fully_melted_particles as f64,
                l.relative_density,
                l.metal_left_domain_m3,
                l.next_gap_volume_m3,
                l.liquid_metal_m3,
            ]
        };
        if l.tracks.is_empty() {
            out.push(common(0, None));
        }
        for (n, t) in l.tracks.iter().enumerate() {
            out.push(common(n + 1, Some(t)));
        }
    }
    out
}

/// Write `layers.csv`, `layers.json` and (with plots) `layers.png` into `root`.
pub fn write(root: &Path, layers: &[LayerSummary], plots: bool) -> Result<Vec<PathBuf>, OutputError> {
    let err = |p: &Path, e: &dyn std::fmt::Display| OutputError { path: p.to_path_buf(), reason: e.to_string() };
    let mut files = Vec::new();
    let csv = root.join("layers.csv");
    let mut buf = Vec::new();
    crate::formats::csv::write_table(&mut buf, &COLUMNS, &rows(layers)).map_err(|e| err(&csv, &e))?;
    write_atomic(&csv, &buf).map_err(|e| err(&csv, &e))?;
    files.push(csv);
    let json = root.join("layers.json");
    let text = serde_json::to_string_pretty(layers).map_err(|e| err(&json, &e))?;
    write_atomic(&json, text.as_bytes()).map_err(|e| err(&json, &e))?;
    files.push(json);
    if plots && !layers.is_empty() {
        let png = root.join("layers.png");
        let x: Vec<f64> = layers.iter().map(|l| f64::from(l.layer)).collect();
        let sa: Vec<f64> = layers.iter().map(|l| l.roughness.sa_m).collect();
        let sq: Vec<f64> = layers.iter().map(|l| l.roughness.sq_m).collect();
        let sa_box: Vec<f64> = layers.iter().map(|l| l.roughness_box.sa_m).collect();
        crate::report::plots::line_plot(
            &png,
            "Roughness of the solidified top per layer",
            &x,
            "layer",
            &[("Sa scanned", &sa), ("Sq scanned", &sq), ("Sa whole box", &sa_box)],
            "roughness [m]",
        )
        .map_err(|e| err(&png, &e))?;
        files.push(png);
    }
    Ok(files)
}
