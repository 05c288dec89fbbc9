//! The typed outputs that flow from one stage to the next (docs/design.md#data-flows-one-way):
//! `ParticleBed -> AlphaField -> MeltResult -> SurfaceMesh`, and how they are
//! stored in the run directory.

use crate::geometry::pool::PoolSize;
use crate::mesh::Grid;
use crate::native::thermal::Ledger;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::Path;

/// Deposited powder: sphere centres, radii and velocities (SI).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ParticleBed {
    pub centres: Vec<[f64; 3]>,
    pub radii: Vec<f64>,
    pub velocities: Vec<[f64; 3]>,
}

/// Metal fraction on the melt grid.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaField {
    pub grid: Grid,
    /// One value in [0, 1] per cell.
    pub alpha: Vec<f64>,
    /// Height of the top of the solid (substrate or previous layer), m.
    pub surface_height: f64,
}

/// What a melt stage leaves: the fields the next layer starts from and the
/// metrics people look at.
#[derive(Debug, Clone)]
pub struct MeltResult {
    pub grid: Grid,
    /// T per cell at the end, K.
    pub temperature: Vec<f64>,
    /// Highest T each cell reached, K.
    pub peak_temperature: Vec<f64>,
    pub alpha: Vec<f64>,
    pub summary: MeltSummary,
    /// The flow at the end, when the scene names `flow`.
    pub flow: Option<FlowFields>,
}

/// Cell-centred flow fields at the end of a melt stage.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowFields {
    /// Velocity per cell (mean of the two face values per axis), m/s.
    pub velocity: [Vec<f64>; 3],
    /// Modified pressure p_rgh = p - rho g . x per cell, Pa.
    pub pressure_rgh: Vec<f64>,
}

/// The numbers of a finished melt stage.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MeltSummary {
    pub steps: u64,
    pub dt_s: f64,
    pub end_time_s: f64,
    pub cells: usize,
    pub wall_time_s: f64,
    /// Cells times steps per wall second; with flow the steps are the
    /// coupled sub-steps (each updates every cell), not the stage steps.
    pub cell_updates_per_s: f64,
    pub peak_temperature_k: f64,
    /// Largest melt pool seen (T above the liquidus).
    pub max_melt: PoolSize,
    /// Largest mushy region seen (T above the solidus).
    pub max_mushy: PoolSize,
    /// Cross-section of the track that ever went above the liquidus.
    pub melted_track_width_m: f64,
    pub melted_track_depth_m: f64,
    /// Deepest vapour depression of the history rows (`depression_depth_m`),
    /// m; absent when no row measured it (the OpenFOAM backend).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_depression_depth_m: Option<f64>,
    pub ledger: Ledger,
    /// The metal that evaporated and left (`ledger.evaporated_kg`),
    /// relative to the metal at the stage's start.
    #[serde(default)]
    pub evaporated_metal_rel: f64,
    pub stored_enthalpy_change_j: f64,
    pub energy_balance_error: f64,
    /// `explicit` or `implicit`.
    #[serde(default)]
    pub time_scheme: String,
    /// Newton iterations of the implicit steps since this stage (re)started (0 when explicit).
    #[serde(default)]
    pub newton_iterations: u64,
    /// Conjugate-gradient iterations of the implicit steps since this stage (re)started.
    #[serde(default)]
    pub cg_iterations: u64,
    /// The flow solve, when the scene names `flow` (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow: Option<FlowSummary>,
    /// What the user should know about the physics of this run, each once
    /// (e.g. metal above boiling with `evaporation` off); empty when none.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The ParaView time series (`output.vtk_interval`), when written.
    #[serde(default)]
    pub series: Option<super::series::SeriesStats>,
}

/// The numbers of the flow solve of a melt stage (since it (re)started).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct FlowSummary {
    /// Coupled steps taken (stage steps split by the advection limit).
    pub substeps: u64,
    /// Mean pressure-solver iterations per coupled step.
    pub pressure_iterations_per_step: f64,
    /// Largest face speed seen, m/s.
    pub max_speed_m_s: f64,
    /// Mean share of the domain's cells the flow was solved in per coupled
    /// step (1 without an active region; 0 while nothing flowed).
    #[serde(default)]
    pub region_fraction_mean: f64,
    /// Times the active region was rebuilt.
    #[serde(default)]
    pub region_rebuilds: u64,
    /// Metal that left through the open top or was removed as unresolved
    /// debris (spatter), relative to the metal at the start.
    #[serde(default)]
    pub metal_left_rel: f64,
    /// Of `metal_left_rel`, the part removed as unresolved debris
    /// (`flow.debris_cells`).
    #[serde(default)]
    pub debris_removed_rel: f64,
    /// Wall time of the coupled step's phases, summed over the coupled steps
    /// this process ran (a resumed stage counts from the resume), s: where
    /// the stage's time goes.
    #[serde(default)]
    pub phase_wall_s: PhaseWall,
}

/// Wall time per phase of the coupled melt step, s (the native solver's
/// `MeltPhases` and `MomentumPhases` by name; zero for OpenFOAM).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
pub struct PhaseWall {
    /// The interface advance (isoAdvector or PLIC).
    pub interface_s: f64,
    /// Enthalpy advection, conduction, the laser and the losses.
    pub energy_s: f64,
    /// Curvature of the new interface.
    pub curvature_s: f64,
    /// Properties, mass fluxes and the momentum predictor.
    pub predictor_s: f64,
    /// Forces and the projection's assembly.
    pub forces_s: f64,
    /// Pressure set-up and solve.
    pub pressure_s: f64,
    /// Velocity correction and checks.
    pub correction_s: f64,
}

/// A triangulated surface (the solidified top), SI.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// Why an artifact file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ArtifactError {
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a slmsim field file or damaged ({reason})", path.display())]
    Format { path: std::path::PathBuf, reason: String },
    #[error(
        "{}: a {kind} of format version {found} (0: unversioned); this slmsim reads version {expected}. Delete the \
         file to run the stage from its start",
        path.display()
    )]
    Version { path: std::path::PathBuf, kind: &'static str, found: u64, expected: u32 },
}

const MAGIC: &[u8; 8] = b"SLMFLD01";

/// Named f64 arrays as read back from a field file.
pub type NamedFields = Vec<(String, Vec<f64>)>;

/// A JSON header and named f64 arrays, written to a temporary file and
/// renamed into place so a kill never leaves half a file.
pub fn write_fields(path: &Path, header: &serde_json::Value, fields: &[(&str, &[f64])]) -> Result<(), ArtifactError> {
    let io = |source| ArtifactError::Io { path: path.to_path_buf(), source };
    let tmp = path.with_extension("partial");
    if let Err(e) = write_fields_to(&tmp, header, fields) {
        // A full disk leaves no half file taking the space; the file at
        // `path`, if any, is untouched.
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(io)
}

fn write_fields_to(tmp: &Path, header: &serde_json::Value, fields: &[(&str, &[f64])]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(tmp)?);
    let head = serde_json::json!({
        "header": header,
        "fields": fields.iter().map(|(n, v)| serde_json::json!({"name": n, "len": v.len()})).collect::<Vec<_>>(),
    })
    .to_string();
    f.write_all(MAGIC)?;
    f.write_all(&(head.len() as u64).to_le_bytes())?;
    f.write_all(head.as_bytes())?;
    let mut buf = Vec::new();
    for (_, v) in fields {
        buf.clear();
        buf.reserve(v.len() * 8);
        for x in v.iter() {
            buf.extend_from_slice(&x.to_le_bytes());
        }
        f.write_all(&buf)?;
    }
    f.flush()?;
    f.get_ref().sync_all()
}

/// The header [`write_fields`] wrote, without reading the arrays.
pub fn read_header(path: &Path) -> Result<serde_json::Value, ArtifactError> {
    let io = |source| ArtifactError::Io { path: path.to_path_buf(), source };
    let mut f = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
    Ok(read_head(path, &mut f)?["header"].clone())
}

/// The magic, the length and the JSON head (header and field list).
fn read_head(path: &Path, f: &mut impl Read) -> Result<serde_json::Value, ArtifactError> {
    let bad = |reason: &str| ArtifactError::Format { path: path.to_path_buf(), reason: reason.to_string() };
    let mut magic = [0u8; 8];
    f.read_exact(&mut magic).map_err(|_| bad("too short"))?;
    if &magic != MAGIC {
        return Err(bad("wrong magic"));
    }
    let mut len = [0u8; 8];
    f.read_exact(&mut len).map_err(|_| bad("no header length"))?;
    let len = u64::from_le_bytes(len) as usize;
    if len > 1 << 30 {
        return Err(bad("header too long"));
    }
    let mut head = vec![0u8; len];
    f.read_exact(&mut head).map_err(|_| bad("truncated header"))?;
    serde_json::from_slice(&head).map_err(|_| bad("header is not JSON"))
}

/// Read what [`write_fields`] wrote: the header and the arrays by name.
pub fn read_fields(path: &Path) -> Result<(serde_json::Value, NamedFields), ArtifactError> {
    let io = |source| ArtifactError::Io { path: path.to_path_buf(), source };
    let bad = |reason: &str| ArtifactError::Format { path: path.to_path_buf(), reason: reason.to_string() };
    let mut f = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
    let head = read_head(path, &mut f)?;
    let mut out = Vec::new();
    let list = head["fields"].as_array().ok_or_else(|| bad("no field list"))?;
    for entry in list {
        let name = entry["name"].as_str().ok_or_else(|| bad("field without name"))?.to_string();
        let n = entry["len"].as_u64().ok_or_else(|| bad("field without length"))? as usize;
        let mut bytes = vec![0u8; n * 8];
        f.read_exact(&mut bytes).map_err(|_| bad("truncated field data"))?;
        let v = bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
        out.push((name, v));
    }
    Ok((head["header"].clone(), out))
}

impl AlphaField {
    pub fn save(&self, path: &Path) -> Result<(), ArtifactError> {
        let header = serde_json::json!({"kind": "alpha", "grid": self.grid, "surface_height": self.surface_height});
        write_fields(path, &header, &[("alpha", &self.alpha)])
    }

    pub fn load(path: &Path) -> Result<AlphaField, ArtifactError> {
        let bad = |reason: &str| ArtifactError::Format { path: path.to_path_buf(), reason: reason.to_string() };
        let (header, mut fields) = read_fields(path)?;
        let grid: Grid = serde_json::from_value(header["grid"].clone()).map_err(|_| bad("no grid"))?;
        let surface_height = header["surface_height"].as_f64().ok_or_else(|| bad("no surface height"))?;
        let alpha = fields.pop().filter(|(n, _)| n == "alpha").map(|(_, v)| v).ok_or_else(|| bad("no alpha"))?;
        if alpha.len() != grid.cells() {
            return Err(bad("alpha size does not match the grid"));
        }
        Ok(AlphaField { grid, alpha, surface_height })
    }
}

/// The fields a finished melt stage leaves (`melt/state.bin`), what the
/// surface stage reads.
#[derive(Debug, Clone, PartialEq)]
pub struct MeltState {
    pub grid: Grid,
    /// K per cell at the end of the stage.
    pub temperature: Vec<f64>,
    /// Highest T each cell reached, K.
    pub peak_temperature: Vec<f64>,
    pub alpha: Vec<f64>,
}

impl MeltState {
    /// Read `state.bin` as the melt outputs write it.
    pub fn load(path: &Path) -> Result<MeltState, ArtifactError> {
        let bad = |reason: &str| ArtifactError::Format { path: path.to_path_buf(), reason: reason.to_string() };
        let (header, fields) = read_fields(path)?;
        let grid: Grid = serde_json::from_value(header["grid"].clone()).map_err(|_| bad("no grid"))?;
        let get = |name: &str| {
            fields
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| v.clone())
                .filter(|v| v.len() == grid.cells())
                .ok_or_else(|| bad(&format!("no {name} field of the grid's size")))
        };
        Ok(MeltState {
            grid,
            temperature: get("temperature")?,
            peak_temperature: get("peak_temperature")?,
            alpha: get("alpha")?,
        })
    }
}

#[cfg(test)]
mod json_round_trip {
    /// Checkpoints and stage headers carry times and heights as JSON
    /// numbers; resume is bit for bit only if every f64 reads back exactly
    /// (serde_json's `float_roundtrip`).
    #[test]
    fn every_f64_survives_json() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let text = serde_json::to_string(&v).expect("json");
            let back: f64 = serde_json::from_str(&text).expect("parse");
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} -> {text} -> {back:e}");
        }
    }
}
