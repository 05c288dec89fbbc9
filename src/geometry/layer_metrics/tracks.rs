//! Width, height and melt depth of laser tracks, measured on cross-sections.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{height_map, sample_periodic};
use crate::mesh::Grid;

/// Iso value of the surface the track metrics use (metal fraction).
pub const TRACK_ISO: f64 = 0.5;
/// Spacing of the stations along a track, in cells.
pub const STATION_STEP_CELLS: f64 = 1.0;
/// Sampling step along a cross-section, in cells.
pub const WIDTH_STEP_CELLS: f64 = 0.25;

/// One laser track: the beam centre line from `from` to `to` (x, y), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Start of the centre line (x, y), m.
    pub from: [f64; 2],
    /// End of the centre line (x, y), m.
    pub to: [f64; 2],
}

/// What [`track_metrics`] measured on one track. Lengths in m; NaN where
/// nothing could be measured (no station, or no station melted at its centre
/// for `depth_m`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackMetrics {
    /// Length of the centre line, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub length_m: f64,
    /// Cross-sections measured.
    pub stations: usize,
    /// Mean melted width over the stations (gaps count as 0), m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub width_mean_m: f64,
    /// Population standard deviation of the width over the stations, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub width_std_m: f64,
    /// Mean over the stations of (mean surface height within ±width/4 of the
    /// centre line) minus the reference height, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub height_m: f64,
    /// Mean over the stations melted at the centre of (reference height
    /// minus the bottom of the melted run below the centre-line column), m;
    /// negative when the melt stayed above the reference surface.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub depth_m: f64,
    /// Stations whose centre-line point was not melted (width 0).
    pub gap_stations: usize,
    /// Stations whose melted run did not end within half the box (the
    /// width is then a lower bound: half the smaller box side each way).
    pub saturated_stations: usize,
    /// Stations that contributed to `depth_m`.
    pub depth_stations: usize,
}

/// Surface maps shared by all tracks of a layer (per column).
struct SurfaceMaps {
    /// Surface height, m.
    height: Vec<f64>,
    /// Peak temperature of the topmost metal cell, K (0 where no metal).
    surface_t: Vec<f64>,
    /// Bottom of the melted run below the topmost metal cell, m.
    melt_bottom: Vec<Option<f64>>,
}

fn surface_maps(grid: &Grid, alpha: &[f64], peak: &[f64], liquidus: f64) -> SurfaceMaps {
    let map = height_map(grid, alpha, TRACK_ISO);
    let (nx, h) = (grid.nx, grid.cell_size);
    let cols: Vec<(f64, Option<f64>)> = map
        .top_cell
        .par_iter()
        .enumerate()
        .map(|(c, top)| {
            let Some(top) = *top else { return (0.0, None) };
            let (i, j) = (c % nx, c / nx);
            let t = |k: usize| peak[grid.index(i, j, k)];
            let raw = t(top);
            let ts = if raw.is_nan() { 0.0 } else { raw.clamp(-f64::MAX, f64::MAX) };
            if !reached(ts, liquidus) {
                return (ts, None);
            }
            let mut k = top;
            while k > 0 && t(k - 1) >= liquidus {
                k -= 1;
            }
            let bottom = if k == 0 {
                0.0
            } else {
                let (above, below) = (t(k), t(k - 1));
                let frac = (above - liquidus) / (above - below);
                (k as f64 + 0.5) * h - h * if frac.is_finite() { frac.clamp(0.0, 1.0) } else { 0.5 }
            };
            (ts, Some(bottom))
        })
        .collect();
    SurfaceMaps {
        height: map.heights,
        surface_t: cols.iter().map(|c| c.0).collect(),
        melt_bottom: cols.iter().map(|c| c.1).collect(),
    }
}

/// Whether a peak temperature `t` reached `threshold` (false for NaN).
#[inline]
fn reached(t: f64, threshold: f64) -> bool {
    t >= threshold
}

/// One cross-section's numbers.
struct Station {
    width: f64,
    height: f64,
    depth: Option<f64>,
    gap: bool,
    saturated: bool,
}

/// Width, height and melt depth of each track of a layer.
///
/// * Surface: [`height_map`](super::height_map) with iso [`TRACK_ISO`]; the
///   column's *topmost metal cell* is the cell at or just below that crossing,
///   and the column is *melted* when that cell's peak temperature reached
///   `liquidus` (K). `peak_temperature` (K, one per cell) should hold this
///   layer's peaks only.
/// * Stations: the part of the centre line between `trim` and `1 - trim` of
///   its length (`trim` clamped into [0, 0.5], NaN as 0) is cut into
///   `n = max(1, round(length / (STATION_STEP_CELLS h)))` equal pieces, one
///   station at the middle of each. A track of zero or non-finite length
///   gives no station.
/// * Width at a station: along the unit normal of the track (any angle),
///   the surface peak temperature map (one value per column) is sampled
///   bilinearly, periodic in x and y, every `WIDTH_STEP_CELLS h` from the
///   centre-line point outward on both sides; each side ends at the first
///   sample below the liquidus, the edge placed by linear interpolation
///   between that sample and the previous one. The width is the sum of the
///   two sides: the contiguous melted run that contains the centre line.
///   When the centre-line point itself is below the liquidus the station is
///   a gap (width 0, counted in the width statistics). A run that has not
///   ended after half the smaller box side is cut there (`saturated`).
///   Melted neighbouring tracks that touch this one are part of the run, so
///   with overlapping hatches pass a peak-temperature field of the single
///   track to get its own width.
/// * Height at a station: the mean of the height map sampled (bilinear)
///   every `WIDTH_STEP_CELLS h` over ±width/4 about the centre line (at the
///   centre line alone for a gap), minus `reference_height` (m), normally
///   the previous layer's mean surface height.
/// * Melt depth at a station melted at its centre: in the column nearest the
///   centre-line point, the melted run going down from the topmost metal
///   cell through cells whose peak temperature reached the liquidus; its
///   bottom is interpolated linearly in peak temperature between the lowest
///   melted cell centre and the centre below (0 when the run reaches the
///   floor). Depth = `reference_height` minus that bottom.
///
/// Tracks are measured in parallel (one thread per track, stations in
/// order): the result does not depend on the thread count.
///
/// # Panics
///
/// When `alpha` or `peak_temperature` does not hold one value per cell.
pub fn track_metrics(
    grid: &Grid,
    alpha: &[f64],
    peak_temperature: &[f64],
    liquidus: f64,
    tracks: &[Track],
    reference_height: f64,
    trim: f64,
) -> Vec<TrackMetrics> {
    assert_eq!(alpha.len(), grid.cells(), "track_metrics: one alpha value per cell");
    assert_eq!(peak_temperature.len(), grid.cells(), "track_metrics: one peak temperature per cell");
    let maps = surface_maps(grid, alpha, peak_temperature, liquidus);
    let trim = if trim.is_nan() { 0.0 } else { trim.clamp(0.0, 0.5) };
    tracks.par_iter().map(|t| one_track(grid, &maps, liquidus, t, reference_height, trim)).collect()
}

fn one_track(grid: &Grid, maps: &SurfaceMaps, liquidus: f64, track: &Track, reference: f64, trim: f64) -> TrackMetrics {
    let h = grid.cell_size;
    let d = [track.to[0] - track.from[0], track.to[1] - track.from[1]];
    let length = d[0].hypot(d[1]);
    let mut out = TrackMetrics {
        length_m: length,
        stations: 0,
        width_mean_m: f64::NAN,
        width_std_m: f64::NAN,
        height_m: f64::NAN,
        depth_m: f64::NAN,
        gap_stations: 0,
        saturated_stations: 0,
        depth_stations: 0,
    };
    if !(length > 0.0 && length.is_finite() && h > 0.0 && grid.plane() > 0) {
        return out;
    }
    let middle = (1.0 - 2.0 * trim) * length;
    let n = ((middle / (STATION_STEP_CELLS * h)).round() as usize).max(1);
    let tangent = [d[0] / length, d[1] / length];
    let normal = [-tangent[1], tangent[0]];
    let stations: Vec<Station> = (0..n)
        .map(|m| {
            let s = trim + (1.0 - 2.0 * trim) * (m as f64 + 0.5) / n as f64;
            let p = [track.from[0] + s * d[0], track.from[1] + s * d[1]];
            station(grid, maps, liquidus, p, normal, reference)
        })
        .collect();
    let count = stations.len() as f64;
    let mean_w = stations.iter().map(|s| s.width).sum::<f64>() / count;
    let var_w = stations.iter().map(|s| (s.width - mean_w).powi(2)).sum::<f64>() / count;
    let depths: Vec<f64> = stations.iter().filter_map(|s| s.depth).collect();
    out.stations = stations.len();
    out.width_mean_m = mean_w;
    out.width_std_m = var_w.sqrt();
    out.height_m = stations.iter().map(|s| s.height).sum::<f64>() / count;
    out.depth_stations = depths.len();
    if !depths.is_empty() {
        out.depth_m = depths.iter().sum::<f64>() / depths.len() as f64;
    }
    out.gap_stations = stations.iter().filter(|s| s.gap).count();
    out.saturated_stations = stations.iter().filter(|s| s.saturated).count();
    out
}

fn station(grid: &Grid, maps: &SurfaceMaps, liquidus: f64, p: [f64; 2], normal: [f64; 2], reference: f64) -> Station {
    let (nx, ny, h) = (grid.nx, grid.ny, grid.cell_size);
    let at = |values: &[f64], u: f64| sample_periodic(values, nx, ny, h, p[0] + u * normal[0], p[1] + u * normal[1]);
    let temp = |u: f64| at(&maps.surface_t, u);
    let step = WIDTH_STEP_CELLS * h;
    let centre_t = temp(0.0);
    if !reached(centre_t, liquidus) {
        return Station {
            width: 0.0,
            height: at(&maps.height, 0.0) - reference,
            depth: None,
            gap: true,
            saturated: false,
        };
    }
    let max_steps = ((0.5 * nx.min(ny) as f64 * h / step).ceil() as usize).max(1);
    let mut saturated = false;
    let mut side = |sign: f64| -> f64 {
        let mut prev = centre_t;
        for m in 1..=max_steps {
            let v = temp(sign * m as f64 * step);
            if !reached(v, liquidus) {
                let frac = if prev - v > 0.0 && v.is_finite() { (prev - liquidus) / (prev - v) } else { 0.0 };
                return (m as f64 - 1.0 + frac.clamp(0.0, 1.0)) * step;
            }
            prev = v;
        }
        saturated = true;
        max_steps as f64 * step
    };
    let width = side(1.0) + side(-1.0);
    let half = 0.25 * width;
    let samples = ((2.0 * half / step).ceil() as usize).max(1);
    let height =
        (0..samples).map(|q| at(&maps.height, -half + 2.0 * half * (q as f64 + 0.5) / samples as f64)).sum::<f64>()
            / samples as f64
            - reference;
    let ci = ((p[0] / h).floor() as i64).rem_euclid(nx as i64) as usize;
    let cj = ((p[1] / h).floor() as i64).rem_euclid(ny as i64) as usize;
    let depth = maps.melt_bottom[ci + nx * cj].map(|z| reference - z);
    Station { width, height, depth, gap: false, saturated }
}
