//! The surface stage of a layer: consolidate the molten powder (when the
//! scene names `consolidation`), reconstruct the solidified alpha = 0.5
//! surface as STL, measure the layer (height map, roughness, tracks, pores,
//! unmelted powder, relative density), cool through the dwell, and hand the
//! state to the next layer in its frame.

use super::artifacts::{AlphaField, ArtifactError, MeltState, ParticleBed};
use super::deposit::{floor_geometry, FloorGeometry};
use super::layer_state::{self, LayerState, FLOOR_FILE, STATE_FILE};
use super::outputs::OutputError;
use super::plan::Plan;
use super::rundir::{write_atomic, RunDir, StageRecord};
use super::{product_hash, PipelineError, RunReport};
use crate::geometry::layer_metrics::{self, HeightMap, ParticleMeltSummary, Roughness, Track, TrackMetrics};
use crate::geometry::pores::{self, PoreReport};
use crate::geometry::surface::{self, Surface, SurfaceOptions};
use crate::material::thermal::{MeltRange, ThermalLaw};
use crate::mesh::triangle::Tri;
use crate::mesh::Grid;
use crate::native::consolidate::{consolidate, ConsolidationReport};
use crate::native::thermal::ImplicitSettings;
use crate::scene::scan::{BeamState, ScanPath};
use crate::scene::schema::{FloorMesh, LayerFrame, PhysicsModel};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Stations along a track are taken from its middle part only: this
/// fraction of its length is skipped at each end (start and end effects).
pub const TRACK_TRIM: f64 = 0.2;

/// Particles count as unmelted below, fully melted above, these fractions
/// of their volume above the liquidus.
pub const UNMELTED_BELOW: f64 = 0.01;
pub const MELTED_ABOVE: f64 = 0.99;

/// What the stage reads.
pub struct SurfaceJob<'a> {
    pub scene: &'a Scene,
    pub plan: &'a Plan,
    pub layer: u32,
    /// Whether no layer follows (no dwell, no hand-over shift).
    pub last: bool,
    pub melt: &'a MeltState,
    /// The alpha this layer's melt started from (its `surface_height` is the previous surface).
    pub alpha: &'a AlphaField,
    /// This layer's particles.
    pub bed: Option<&'a ParticleBed>,
    /// This layer's scan path.
    pub path: &'a ScanPath,
}

/// The numbers of one layer (one entry of `layers.json`, rows of `layers.csv`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LayerSummary {
    pub layer: u32,
    /// Direction of the first track, degrees from +x.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub hatch_angle_deg: f64,
    /// Mean height of the surface this layer was deposited on, m.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub previous_surface_height_m: f64,
    /// Roughness of the solidified top over the scanned area (ISO 25178 names).
    pub roughness: Roughness,
    /// Roughness over the whole box (powder left beside the tracks included).
    pub roughness_box: Roughness,
    pub tracks: Vec<TrackMetrics>,
    pub pores: usize,
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub pore_volume_m3: f64,
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub largest_pore_diameter_m: f64,
    pub particles: usize,
    pub unmelted_particles: usize,
    pub partly_melted_particles: usize,
    pub fully_melted_particles: usize,
    /// Metal volume of the particles that stayed below the liquidus, m3.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub unmelted_volume_m3: f64,
    /// Metal / volume between the previous and the new mean surface height over the scanned area.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub relative_density: f64,
    pub consolidation: Option<ConsolidationReport>,
    pub surface_triangles: usize,
    /// Open edges of the surface away from the four periodic box sides (0 for a clean sheet).
    pub surface_open_edges_inside: usize,
    /// Liquid metal when the surface was taken, `sum alpha f_l(T) V`, m3:
    /// not zero when the melt stage ended before the pool froze (the dwell
    /// that follows is conduction only, so that metal keeps the shape it
    /// had). Summaries written before it was kept read as NaN.
    #[serde(default = "nan", deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub liquid_metal_m3: f64,
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub dwell_time_s: f64,
    /// Energy that left during the dwell (radiation, convection, boundaries), J.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub dwell_energy_out_j: f64,
    /// Metal shifted out at the bottom for the next layer (platform frame), m3.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub metal_left_domain_m3: f64,
    /// Room between this surface and the next recoat plane (next frame), m3.
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub next_gap_volume_m3: f64,
    #[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]
    pub wall_time_s: f64,
}

fn out_err(layer: u32, path: &Path, reason: impl ToString) -> PipelineError {
    PipelineError::Output {
        layer,
        stage: "surface",
        source: OutputError { path: path.to_path_buf(), reason: reason.to_string() },
    }
}

/// The tracks (laser-on segments) of a scan path.
pub fn tracks_of(path: &ScanPath) -> Vec<Track> {
    path.segments
        .iter()
        .filter(|s| s.power > 0.0 && s.duration > 0.0)
        .map(|s| Track { from: s.from, to: s.to })
        .collect()
}

/// Columns whose centre lies within `reach` (m) of a track centre line.
pub fn scanned_mask(grid: &Grid, tracks: &[Track], reach: f64) -> Vec<bool> {
    let h = grid.cell_size;
    let mut mask = vec![false; grid.plane()];
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let p = [(i as f64 + 0.5) * h, (j as f64 + 0.5) * h];
            mask[i + grid.nx * j] = tracks.iter().any(|t| segment_distance(p, t.from, t.to) <= reach);
        }
    }
    mask
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let s = if l2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let q = [a[0] + s * d[0] - p[0], a[1] + s * d[1] - p[1]];
    (q[0] * q[0] + q[1] * q[1]).sqrt()
}

/// The floor the next powder settles on: the periodic sheet and any closed
/// metal body above it, without the closed components that face inward
/// (pore walls no particle can reach), simplified to within `max_error` (m).
pub fn floor_surface(s: &Surface, lx: f64, ly: f64, max_error: f64) -> Surface {
    let on_side = |p: &[f64; 3]| {
        let tol = 1e-9 * lx.max(ly);
        p[0].abs() < tol || (p[0] - lx).abs() < tol || p[1].abs() < tol || (p[1] - ly).abs() < tol
    };
    let mut keep: Vec<u32> = Vec::new();
    for comp in s.components() {
        let sheet = comp.iter().any(|&t| s.triangles[t as usize].iter().any(|&v| on_side(&s.vertices[v as usize])));
        let volume: f64 = comp
            .iter()
            .map(|&t| {
                let [a, b, c] = s.triangles[t as usize].map(|v| s.vertices[v as usize]);
                a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0])
            })
            .sum();
        if sheet || volume > 0.0 {
            keep.extend(comp);
        }
    }
    keep.sort_unstable();
    let floor = s.extract(&keep);
    if max_error > 0.0 {
        surface::simplify(&floor, max_error)
    } else {
        floor
    }
}

/// Run the stage (or load it when complete); returns the state for the next
/// layer and its content hash.
pub fn run(
    job: &SurfaceJob,
    dir: &mut RunDir,
    hash: &str,
    report: &mut RunReport,
) -> Result<(LayerState, String), PipelineError> {
    let layer = job.layer;
    let stage_dir = dir.stage_dir(layer, "surface")?;
    if let Some(rec) = dir.completed(layer, "surface", hash) {
        return reuse_completed(rec, layer, &stage_dir, report);
    }
    let t0 = Instant::now();
    let grid = job.melt.grid;
    let mut alpha = job.melt.alpha.clone();
    let mut temperature = job.melt.temperature.clone();
    // 1. Consolidation of the molten powder (conduction-only scenes).
    let consolidation = consolidate_powder(job, &mut alpha, &mut temperature);
    let mut files: Vec<PathBuf> = Vec::new();
    // 2. The solidified surface.
    let liquid_metal_m3 = liquid_metal(job, &alpha, &temperature);
    let solid = write_solid_surface(layer, &grid, &alpha, &stage_dir, &mut files)?;
    // 3. Metrics.
    let metrics = measure_layer(job, &grid, &alpha, &stage_dir, &mut files)?;
    // 4. Dwell: laser off, backward Euler.
    let dwell = if job.last { 0.0 } else { job.scene.spec.layers.dwell_time };
    let dwell_out = if dwell > 0.0 {
        cool_through_dwell(job, &grid, &alpha, &mut temperature, dwell, metrics.roughness.mean_height_m)?
    } else {
        0.0
    };
    // 5. Hand-over in the next layer's frame.
    let (state, handover) = hand_over(job, grid, alpha, temperature, &solid.surface, &stage_dir, &mut files)?;
    let ps = metrics.particles.unwrap_or_default();
    let summary = LayerSummary {
        layer,
        hatch_angle_deg: hatch_angle(job.path),
        previous_surface_height_m: job.alpha.surface_height,
        roughness: metrics.roughness,
        roughness_box: metrics.roughness_box,
        tracks: metrics.tracks,
        pores: metrics.pores.pores.len(),
        pore_volume_m3: metrics.pores.total_volume_m3,
        largest_pore_diameter_m: metrics.pores.pores.iter().map(|p| p.equivalent_diameter_m).fold(0.0, f64::max),
        particles: ps.particles,
        unmelted_particles: ps.unmelted,
        partly_melted_particles: ps.partly_melted,
        fully_melted_particles: ps.fully_melted,
        unmelted_volume_m3: ps.unmelted_volume_m3,
        relative_density: metrics.relative_density,
        consolidation,
        surface_triangles: solid.surface.triangles.len(),
        surface_open_edges_inside: solid.open_inside,
        liquid_metal_m3,
        dwell_time_s: dwell,
        dwell_energy_out_j: dwell_out,
        metal_left_domain_m3: handover.metal_left_m3,
        next_gap_volume_m3: handover.gap_volume_m3,
        wall_time_s: t0.elapsed().as_secs_f64(),
    };
    let product = record_summary(dir, hash, &stage_dir, &summary, files)?;
    report.layers.push(summary);
    report.stages_run.push(format!("layer-{layer:02}/surface"));
    Ok((state, product))
}

/// The error of a state file of the stage.
fn art_err(layer: u32) -> impl Fn(ArtifactError) -> PipelineError {
    move |source| PipelineError::Artifact { layer, stage: "surface", source }
}

/// A completed stage: its summary goes into `report`, its carried state is
/// loaded from `stage_dir`.
fn reuse_completed(
    rec: &StageRecord,
    layer: u32,
    stage_dir: &Path,
    report: &mut RunReport,
) -> Result<(LayerState, String), PipelineError> {
    if let Ok(s) = serde_json::from_value(rec.summary.clone()) {
        report.layers.push(s);
    }
    let product = surface_product(rec);
    report.stages_skipped.push(format!("layer-{layer:02}/surface"));
    Ok((LayerState::load(stage_dir).map_err(art_err(layer))?, product))
}

/// Consolidates the molten powder of `alpha` and `temperature` when the
/// scene names `consolidation`, and logs what it did.
fn consolidate_powder(job: &SurfaceJob, alpha: &mut [f64], temperature: &mut [f64]) -> Option<ConsolidationReport> {
    let layer = job.layer;
    let scene = job.scene;
    let grid = job.melt.grid;
    let m = &scene.material;
    let law = ThermalLaw::new(m, scene.spec.physics.has(PhysicsModel::LatentHeat));
    let peak = &job.melt.peak_temperature;
    let consolidation = scene
        .spec
        .physics
        .has(PhysicsModel::Consolidation)
        .then(|| consolidate(&grid, alpha, temperature, peak, &law, m.liquidus));
    if let Some(c) = &consolidation {
        tracing::info!(
            layer,
            columns = c.columns_melted,
            metal_moved_m3 = c.metal_moved_m3,
            enthalpy_change_j = c.enthalpy_change_j,
            "consolidation"
        );
    }
    consolidation
}

fn nan() -> f64 {
    f64::NAN
}

/// The liquid metal of the melt stage's end state, `sum alpha f_l(T) V`
/// (m3, the energy equation's liquid fraction); warns when more than one
/// cell of it is left, since the surface taken from it is not yet frozen.
fn liquid_metal(job: &SurfaceJob, alpha: &[f64], temperature: &[f64]) -> f64 {
    let m = &job.scene.material;
    let range = MeltRange::new(m.solidus, m.liquidus);
    let cell = job.melt.grid.cell_size.powi(3);
    let liquid: f64 = alpha.iter().zip(temperature).map(|(a, &t)| a * range.liquid_fraction(t)).sum::<f64>() * cell;
    if liquid > cell && !job.last {
        tracing::warn!(
            layer = job.layer,
            liquid_metal_m3 = liquid,
            cells = liquid / cell,
            "the melt stage ended with the pool still liquid: the next layer lands on the shape it had then \
             (the dwell is conduction only); a longer time.cool_down lets it freeze under the flow"
        );
    }
    liquid
}

/// The solidified alpha = 0.5 surface and its open edges away from the four
/// periodic box sides.
struct SolidSurface {
    surface: Surface,
    open_inside: usize,
}

/// Reconstructs the solidified surface of `alpha` and writes it to
/// `surface.stl` (added to `files`).
fn write_solid_surface(
    layer: u32,
    grid: &Grid,
    alpha: &[f64],
    stage_dir: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<SolidSurface, PipelineError> {
    let h = grid.cell_size;
    let surf = surface::isosurface(grid, alpha, &SurfaceOptions::floor())
        .map_err(|e| out_err(layer, stage_dir, format!("surface reconstruction: {e}")))?;
    let ext = grid.extent();
    let open_inside = surf.edge_report_excluding_box(ext[0], ext[1]).boundary_edges;
    let stl = stage_dir.join("surface.stl");
    // Zero-area triangles (a cube face whose corners average exactly to the
    // iso value) carry no geometry; readers that check angles refuse them.
    let area_floor = 1e-12 * h * h;
    let triangles: Vec<Tri> = (0..surf.triangles.len())
        .filter(|&t| {
            let [x, y, z] = surf.area_vector(t);
            0.5 * (x * x + y * y + z * z).sqrt() > area_floor
        })
        .map(|t| surf.triangle(t))
        .collect();
    write_stl(&stl, triangles, layer)?;
    files.push(stl);
    Ok(SolidSurface { surface: surf, open_inside })
}

/// The measurements of the solidified layer that go into its summary.
struct LayerMetrics {
    roughness: Roughness,
    roughness_box: Roughness,
    tracks: Vec<TrackMetrics>,
    pores: PoreReport,
    particles: Option<ParticleMeltSummary>,
    relative_density: f64,
}

/// Measures the solidified layer (height map, roughness, tracks, pores,
/// particles, relative density) and writes the tables, and the height-map
/// plot when the scene asks for plots (added to `files`).
fn measure_layer(
    job: &SurfaceJob,
    grid: &Grid,
    alpha: &[f64],
    stage_dir: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<LayerMetrics, PipelineError> {
    let layer = job.layer;
    let scene = job.scene;
    let m = &scene.material;
    let peak = &job.melt.peak_temperature;
    let heights = layer_metrics::height_map(grid, alpha, 0.5);
    let tracks = tracks_of(job.path);
    let hatch = scene.spec.scan.hatch_spacing;
    let reach = (0.5 * hatch).max(scene.spec.laser.radius);
    let mask = scanned_mask(grid, &tracks, reach);
    let roughness = layer_metrics::roughness_masked(&heights, &mask);
    let roughness_box = layer_metrics::roughness_masked(&heights, &vec![true; grid.plane()]);
    let reference = job.alpha.surface_height;
    let track_metrics = layer_metrics::track_metrics(grid, alpha, peak, m.liquidus, &tracks, reference, TRACK_TRIM);
    let pore_report =
        pores::find_pores(grid, alpha, 0.5).map_err(|e| out_err(layer, stage_dir, format!("pore search: {e}")))?;
    let (fractions, particles) = match job.bed {
        Some(b) => {
            let f = layer_metrics::particle_melt_fractions(grid, &b.centres, &b.radii, peak, m.liquidus);
            let s = layer_metrics::summarize_particles(&f, &b.radii, UNMELTED_BELOW, MELTED_ABOVE);
            (f, Some(s))
        }
        None => (Vec::new(), None),
    };
    let relative_density =
        layer_metrics::relative_density_masked(grid, alpha, &mask, reference, roughness.mean_height_m);
    files.extend(write_metrics(stage_dir, layer, grid, &heights, &track_metrics, &pore_report, job.bed, &fractions)?);
    if scene.spec.output.plots {
        files.push(height_map_png(stage_dir, layer, grid, &heights, job.path)?);
    }
    Ok(LayerMetrics {
        roughness,
        roughness_box,
        tracks: track_metrics,
        pores: pore_report,
        particles,
        relative_density,
    })
}

/// Cools the layer through a dwell of `dwell` s (laser off, backward Euler
/// in `layers.dwell_steps` steps) from `temperature`, which it replaces by
/// the end temperature; returns the energy that left, J.
fn cool_through_dwell(
    job: &SurfaceJob,
    grid: &Grid,
    alpha: &[f64],
    temperature: &mut Vec<f64>,
    dwell: f64,
    surface_height: f64,
) -> Result<f64, PipelineError> {
    let layer = job.layer;
    let scene = job.scene;
    let layers = &scene.spec.layers;
    let field = AlphaField { grid: *grid, alpha: alpha.to_vec(), surface_height };
    let mut solver = super::melt::build_solver(scene, &field, Some(temperature.as_slice()))
        .map_err(|source| PipelineError::Melt { layer, source: source.into() })?;
    let off = BeamState { position: [0.0, 0.0], power: 0.0, direction: [1.0, 0.0], speed: 0.0 };
    let dt = dwell / f64::from(layers.dwell_steps);
    let settings = ImplicitSettings::default();
    let before = solver.state.ledger;
    let mut done = 0.0;
    let mut step = dt;
    // A step whose Newton iteration fails (it leaves the state as it
    // was) is retried in halves; the step grows back after a success.
    while done < dwell * (1.0 - 1e-12) {
        let try_dt = step.min(dwell - done);
        match solver.step_implicit(try_dt, &off, &settings) {
            Ok(_) => {
                done += try_dt;
                step = (2.0 * step).min(dt);
            }
            Err(e) if try_dt > dt * 1e-6 => {
                tracing::debug!(layer, dt_s = try_dt, "dwell step retried in halves: {e}");
                step = 0.5 * try_dt;
            }
            Err(e) => return Err(PipelineError::Melt { layer, source: e.into() }),
        }
    }
    let spent = solver.state.ledger.since(before);
    let dwell_out = -spent.net_in_j();
    *temperature = solver.temperature().to_vec();
    Ok(dwell_out)
}

/// What the hand-over to the next layer measured.
struct HandOver {
    /// Metal shifted out at the bottom (platform frame), m3.
    metal_left_m3: f64,
    /// Room between the surface and the next recoat plane, m3.
    gap_volume_m3: f64,
}

/// Hands the fields to the next layer in its frame: shifts them down
/// (platform frame), builds the floor the next powder settles on, saves the
/// state (added to `files`) and returns it as read back from the files.
fn hand_over(
    job: &SurfaceJob,
    grid: Grid,
    mut alpha: Vec<f64>,
    mut temperature: Vec<f64>,
    surf: &Surface,
    stage_dir: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(LayerState, HandOver), PipelineError> {
    let layer = job.layer;
    let scene = job.scene;
    let mut metal_left = 0.0;
    let cells = metal_left_cells(scene, &grid, job.last);
    if cells > 0 {
        metal_left = layer_state::shift_down(&grid, &mut alpha, cells, 0.0) * grid.cell_volume();
        layer_state::shift_down(&grid, &mut temperature, cells, scene.spec.domain.initial_temperature);
    }
    let next_heights = layer_metrics::height_map(&grid, &alpha, 0.5);
    let floor = next_floor(scene, &grid, surf, &next_heights, cells);
    tracing::info!(layer, triangles = surf.triangles.len(), floor_triangles = floor.len(), "surface reconstructed");
    let known: Vec<f64> = next_heights.heights.iter().cloned().filter(|z| z.is_finite()).collect();
    let surface_height = if known.is_empty() { 0.0 } else { known.iter().sum::<f64>() / known.len() as f64 };
    let scene_floor = floor_geometry(scene)?;
    let base = layer_state::base_height(scene, &scene_floor, &grid);
    let z_next = layer_state::recoat_height(scene, base, layer + 1);
    let gap = layer_state::gap_volume(&grid, &next_heights.heights, z_next);
    let state = LayerState {
        grid,
        alpha,
        temperature,
        surface_height,
        gap_volume_m3: gap,
        floor: FloorGeometry::Mesh { path: stage_dir.join(FLOOR_FILE), scale: 1.0, triangles: floor },
    };
    files.extend(state.save(stage_dir).map_err(art_err(layer))?);
    // Hand over what the files hold (the STL keeps 9 digits), exactly what a
    // resumed run reads back, so both continue from the same floor.
    let state = LayerState::load(stage_dir).map_err(art_err(layer))?;
    Ok((state, HandOver { metal_left_m3: metal_left, gap_volume_m3: gap }))
}

/// The floor mesh of the next layer (`layers.floor_mesh`): the next height
/// map triangulated, or the floor surface of `surf` moved down by the
/// `cells` the fields moved.
fn next_floor(scene: &Scene, grid: &Grid, surf: &Surface, next_heights: &HeightMap, cells: usize) -> Vec<Tri> {
    let layers = &scene.spec.layers;
    let ext = grid.extent();
    let h = grid.cell_size;
    match layers.floor_mesh {
        FloorMesh::HeightMap => {
            crate::mesh::triangle::triangulate_height_field(ext[0], ext[1], grid.nx, grid.ny, |x, y| {
                next_heights.sample(x, y)
            })
        }
        FloorMesh::Isosurface => {
            let mesh = floor_surface(surf, ext[0], ext[1], layers.floor_tolerance_cells * h).to_triangles();
            let dz = cells as f64 * h;
            if dz > 0.0 {
                layer_state::shift_triangles(&mesh, dz)
            } else {
                mesh
            }
        }
    }
}

/// Writes `layer.json` (added to `files`), logs the layer and records the
/// finished stage; returns its product hash.
fn record_summary(
    dir: &mut RunDir,
    hash: &str,
    stage_dir: &Path,
    summary: &LayerSummary,
    mut files: Vec<PathBuf>,
) -> Result<String, PipelineError> {
    let layer = summary.layer;
    let json = stage_dir.join("layer.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| out_err(layer, &json, e))?;
    write_atomic(&json, text.as_bytes()).map_err(|e| out_err(layer, &json, e))?;
    files.push(json);
    tracing::info!(
        layer,
        sa_m = summary.roughness.sa_m,
        pores = summary.pores,
        unmelted = summary.unmelted_particles,
        relative_density = summary.relative_density,
        "surface stage done"
    );
    let rec = StageRecord::finished(
        layer,
        "surface",
        "native",
        hash,
        files.iter().map(|f| dir.relative(f)).collect(),
        summary.wall_time_s,
        serde_json::to_value(summary).unwrap_or_default(),
    );
    Ok(surface_product(dir.record(rec)?))
}
/// Cells the fields move down before the next layer (platform frame).
fn metal_left_cells(scene: &Scene, grid: &Grid, last: bool) -> usize {
    if last || scene.spec.layers.frame != LayerFrame::Platform {
        return 0;
    }
    let t = scene.spec.powder.as_ref().map_or(0.0, |p| p.layer_thickness);
    (t / grid.cell_size).round() as usize
}

/// What the next layer builds on: the carried state and its floor.
fn surface_product(rec: &StageRecord) -> String {
    format!("{}{}", product_hash(rec, STATE_FILE), product_hash(rec, FLOOR_FILE))
}

fn hatch_angle(path: &ScanPath) -> f64 {
    path.segments
        .iter()
        .find(|s| s.power > 0.0 && s.duration > 0.0)
        .map_or(0.0, |s| (s.to[1] - s.from[1]).atan2(s.to[0] - s.from[0]).to_degrees())
}

fn write_stl(path: &Path, triangles: Vec<Tri>, layer: u32) -> Result<(), PipelineError> {
    let mesh = crate::formats::stl::StlMesh { name: format!("slmsim_layer_{layer:02}"), triangles };
    let mut buf = Vec::new();
    mesh.write_ascii(1.0, &mut buf).map_err(|e| out_err(layer, path, e))?;
    write_atomic(path, &buf).map_err(|e| out_err(layer, path, e))
}

#[allow(clippy::too_many_arguments)]
fn write_metrics(
    dir: &Path,
    layer: u32,
    grid: &Grid,
    heights: &HeightMap,
    tracks: &[TrackMetrics],
    pores: &PoreReport,
    bed: Option<&ParticleBed>,
    fractions: &[f64],
) -> Result<Vec<PathBuf>, PipelineError> {
    let h = grid.cell_size;
    let mut files = Vec::new();
    let mut table = |name: &str, columns: &[&str], rows: Vec<Vec<f64>>| -> Result<(), PipelineError> {
        let path = dir.join(name);
        let mut buf = Vec::new();
        crate::formats::csv::write_table(&mut buf, columns, &rows).map_err(|e| out_err(layer, &path, e))?;
        write_atomic(&path, &buf).map_err(|e| out_err(layer, &path, e))?;
        files.push(path);
        Ok(())
    };
    let rows = (0..grid.ny)
        .flat_map(|j| (0..grid.nx).map(move |i| (i, j)))
        .map(|(i, j)| vec![(i as f64 + 0.5) * h, (j as f64 + 0.5) * h, heights.heights[i + grid.nx * j]])
        .collect();
    table("height_map.csv", &["x_m", "y_m", "height_m"], rows)?;
    let rows = tracks
        .iter()
        .enumerate()
        .map(|(n, t)| vec![(n + 1) as f64, t.width_mean_m, t.width_std_m, t.height_m, t.depth_m, t.stations as f64])
        .collect();
    table("tracks.csv", &["track", "width_m", "width_std_m", "height_m", "melt_depth_m", "stations"], rows)?;
    let rows = pores
        .pores
        .iter()
        .map(|p| vec![p.volume_m3, p.equivalent_diameter_m, p.centroid_m[0], p.centroid_m[1], p.centroid_m[2]])
        .collect();
    table("pores.csv", &["volume_m3", "equivalent_diameter_m", "x_m", "y_m", "z_m"], rows)?;
    if let Some(b) = bed {
        let rows = b
            .centres
            .iter()
            .zip(&b.radii)
            .zip(fractions)
            .enumerate()
            .map(|(n, ((c, r), f))| vec![n as f64, 2.0 * r, c[0], c[1], c[2], *f])
            .collect();
        table("particles.csv", &["particle", "diameter_m", "x_m", "y_m", "z_m", "melted_fraction"], rows)?;
    }
    Ok(files)
}

fn height_map_png(
    dir: &Path,
    layer: u32,
    grid: &Grid,
    heights: &HeightMap,
    path: &ScanPath,
) -> Result<PathBuf, PipelineError> {
    let ext = grid.extent();
    let p = dir.join("height_map.png");
    let tracks = tracks_of(path).len();
    crate::report::plots::heat_map(
        &p,
        &format!("Layer {layer}: height of the solidified top ({tracks} tracks, hatch {:.0} deg)", hatch_angle(path)),
        &crate::report::plots::Slice {
            values: &heights.heights,
            nx: grid.nx,
            ny: grid.ny,
            extent: [0.0, ext[0], 0.0, ext[1]],
            axis_labels: ["x", "y"],
        },
        "height [m]",
        None,
        &[],
    )
    .map_err(|e| out_err(layer, &p, e))?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scanned_area_is_the_band_around_the_tracks() {
        let grid = Grid { nx: 20, ny: 10, nz: 2, cell_size: 1.0 };
        let tracks = [Track { from: [5.0, 5.0], to: [15.0, 5.0] }];
        let mask = scanned_mask(&grid, &tracks, 2.0);
        // Columns with centres within 2 of the segment: y in {3.5, 4.5, 5.5, 6.5} for x in [5, 15],
        // plus the rounded ends.
        assert!(mask[10 + 20 * 4] && mask[10 + 20 * 6] && !mask[10 + 20 * 2] && !mask[10 + 20 * 8]);
        assert!(!mask[2 + 20 * 5] && mask[4 + 20 * 5] && mask[16 + 20 * 5] && !mask[18 + 20 * 5]);
        let count = mask.iter().filter(|&&m| m).count();
        assert_eq!(count, 4 * 10 + 2 * 2 * 3, "band plus the two rounded ends");
    }

    #[test]
    fn the_floor_keeps_the_sheet_and_solid_bodies_and_drops_pore_walls() {
        use crate::geometry::alpha::add_spheres;
        let grid = Grid { nx: 24, ny: 20, nz: 24, cell_size: 1.0 };
        let mut alpha = crate::geometry::substrate_alpha(&grid, 10.3);
        // A pore inside the substrate, a particle floating above it.
        let mut hole = vec![0.0; grid.cells()];
        add_spheres(&grid, &[[12.2, 9.7, 5.1]], &[3.2], &mut hole);
        for (a, h) in alpha.iter_mut().zip(&hole) {
            *a -= h;
        }
        add_spheres(&grid, &[[8.3, 8.1, 17.2]], &[3.1], &mut alpha);
        let s = surface::isosurface(&grid, &alpha, &SurfaceOptions::floor()).expect("surface");
        assert_eq!(s.components().len(), 3, "sheet, pore wall, particle");
        let floor = floor_surface(&s, 24.0, 20.0, 0.0);
        assert_eq!(floor.components().len(), 2, "sheet and particle");
        assert!(floor.triangles.len() < s.triangles.len());
    }
}
