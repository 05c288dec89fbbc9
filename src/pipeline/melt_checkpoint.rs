//! The melt stage's checkpoint: a field file (`artifacts::write_fields`)
//! whose header is the typed, versioned [`CheckpointHeader`] and whose
//! arrays are the state the stepper needs to continue bit for bit.
//! A checkpoint of another format version is refused with an error that
//! names both versions; one of other inputs is ignored (the stage starts
//! over).

use super::artifacts::{read_fields, write_fields, ArtifactError};
use super::history::HistoryRow;
use super::melt::Snapshot;
use crate::mesh::CellBox;
use crate::native::melt::Stepper;
use crate::native::thermal::Ledger;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the header's `kind` says.
pub const CHECKPOINT_KIND: &str = "melt-checkpoint";

/// Format version this build writes and reads.
pub const CHECKPOINT_VERSION: u32 = 2;

/// The scan-end snapshot's scalars (its temperature is an array).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScanEndHeader {
    /// When the scan path ended, s.
    pub time_s: f64,
    /// Beam centre then, m.
    pub laser: [f64; 2],
}

/// The flow's scalars (its fields are arrays).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowHeader {
    /// The cells the flow is solved in (`None`: nothing flows).
    pub region: Option<CellBox>,
    /// Metal that left the box as spatter or debris, cell volumes.
    pub metal_left: f64,
    /// Of that, removed as debris, cell volumes.
    pub debris_removed: f64,
}

/// The checkpoint header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    /// Always [`CHECKPOINT_KIND`].
    pub kind: String,
    /// [`CHECKPOINT_VERSION`] of the build that wrote it.
    pub version: u32,
    /// Hash of everything the stage reads.
    pub inputs_hash: String,
    /// Simulated time, s.
    pub time_s: f64,
    /// Stage steps taken.
    pub steps: u64,
    /// The energy ledger so far.
    pub ledger: Ledger,
    /// Enthalpy at the stage's start, J.
    pub initial_enthalpy_j: f64,
    /// The history rows so far.
    pub history: Vec<HistoryRow>,
    /// Wall time of the stage so far, s.
    pub wall_time_s: f64,
    /// The scan-end snapshot, once taken.
    pub scan_end: Option<ScanEndHeader>,
    /// The flow, when on.
    pub flow: Option<FlowHeader>,
}

const VELOCITY: [&str; 3] = ["velocity_x", "velocity_y", "velocity_z"];

/// Save the solver state and the history so far (atomic).
pub fn write_checkpoint(
    path: &Path,
    stepper: &Stepper,
    history: &[HistoryRow],
    inputs_hash: &str,
    scan_end: Option<&Snapshot>,
    wall: f64,
) -> Result<(), ArtifactError> {
    let solver = stepper.solver();
    let header = CheckpointHeader {
        kind: CHECKPOINT_KIND.into(),
        version: CHECKPOINT_VERSION,
        inputs_hash: inputs_hash.into(),
        time_s: solver.time,
        steps: solver.steps,
        ledger: solver.ledger,
        initial_enthalpy_j: solver.initial_enthalpy_j(),
        history: history.to_vec(),
        wall_time_s: wall,
        scan_end: scan_end.map(|s| ScanEndHeader { time_s: s.time_s, laser: s.laser }),
        flow: stepper.flow().map(|f| FlowHeader {
            region: f.region(),
            metal_left: f.metal_left,
            debris_removed: f.debris_removed,
        }),
    };
    let header = serde_json::to_value(&header)
        .map_err(|e| ArtifactError::Format { path: path.to_path_buf(), reason: format!("header: {e}") })?;
    let mut fields: Vec<(&str, &[f64])> =
        vec![("temperature", solver.temperature()), ("peak_temperature", solver.peak_temperature())];
    if let Some(s) = scan_end {
        fields.push(("scan_end_temperature", &s.temperature));
    }
    let saved_flow = stepper.flow().map(|f| (f.velocity_full(), f.pressure_full()));
    if let Some((velocity, pressure)) = &saved_flow {
        // The interface moved: alpha, the face velocities and p_rgh resume
        // (whole grid, zero outside the flow's region, which the header holds).
        fields.push(("alpha", solver.alpha()));
        for (name, v) in VELOCITY.into_iter().zip(velocity) {
            fields.push((name, v));
        }
        fields.push(("pressure_rgh", pressure));
    }
    write_fields(path, &header, &fields)
}

/// What a checkpoint restores besides the stepper's state.
pub struct Restored {
    pub history: Vec<HistoryRow>,
    pub scan_end: Option<Snapshot>,
    pub wall: f64,
}

/// The header of a checkpoint file, checked for kind and version.
fn read_header(path: &Path, raw: serde_json::Value) -> Result<CheckpointHeader, ArtifactError> {
    let bad = |r: String| ArtifactError::Format { path: path.to_path_buf(), reason: r };
    if raw["kind"].as_str() != Some(CHECKPOINT_KIND) {
        return Err(bad(format!("kind {} is not {CHECKPOINT_KIND}", raw["kind"])));
    }
    let found = raw["version"].as_u64().unwrap_or(0);
    if found != u64::from(CHECKPOINT_VERSION) {
        return Err(ArtifactError::Version {
            path: path.to_path_buf(),
            kind: CHECKPOINT_KIND,
            found,
            expected: CHECKPOINT_VERSION,
        });
    }
    serde_json::from_value(raw).map_err(|e| bad(format!("header: {e}")))
}

/// How far a melt stage got, from its checkpoint's header alone (the
/// fields are not read).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Progress {
    pub time_s: f64,
    pub steps: u64,
    /// Wall time of the stage up to the checkpoint, s.
    pub wall_time_s: f64,
    /// The last history row written.
    pub last_row: Option<HistoryRow>,
}

/// The progress recorded in the checkpoint at `path`.
pub fn read_progress(path: &Path) -> Result<Progress, ArtifactError> {
    let h = read_header(path, super::artifacts::read_header(path)?)?;
    Ok(Progress { time_s: h.time_s, steps: h.steps, wall_time_s: h.wall_time_s, last_row: h.history.last().cloned() })
}

/// Restore `stepper` from the checkpoint at `path` when there is one of
/// these inputs; `None` when there is none or it belongs to other inputs.
pub fn read_checkpoint(
    path: &Path,
    stepper: &mut Stepper,
    inputs_hash: &str,
) -> Result<Option<Restored>, ArtifactError> {
    if !path.is_file() {
        return Ok(None);
    }
    let (raw, fields) = read_fields(path)?;
    let h = read_header(path, raw)?;
    if h.inputs_hash != inputs_hash {
        tracing::warn!("checkpoint {} belongs to other inputs; starting over", path.display());
        return Ok(None);
    }
    let bad = |r: &str| ArtifactError::Format { path: path.to_path_buf(), reason: r.to_string() };
    let get = |name: &str| fields.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone());
    let t = get("temperature").ok_or_else(|| bad("no temperature"))?;
    let p = get("peak_temperature").ok_or_else(|| bad("no peak temperature"))?;
    if let Some(f) = stepper.flow_mut() {
        let saved = h.flow.ok_or_else(|| bad("no flow header (flow checkpoint)"))?;
        let a = get("alpha").ok_or_else(|| bad("no alpha (flow checkpoint)"))?;
        f.thermal.set_alpha(&a).map_err(|e| bad(&e.to_string()))?;
        let mut velocity: [Vec<f64>; 3] = Default::default();
        for (v, name) in velocity.iter_mut().zip(VELOCITY) {
            *v = get(name).ok_or_else(|| bad(&format!("no {name}")))?;
        }
        let pressure = get("pressure_rgh").ok_or_else(|| bad("no pressure_rgh"))?;
        f.restore_flow(saved.region, &velocity, &pressure).map_err(|e| bad(&e.to_string()))?;
        f.metal_left = saved.metal_left;
        f.debris_removed = saved.debris_removed;
    }
    let solver = stepper.solver_mut();
    solver.restore(t, p, h.time_s, h.steps, h.ledger, h.initial_enthalpy_j).map_err(|e| bad(&e.to_string()))?;
    let scan_end = match (get("scan_end_temperature"), h.scan_end) {
        (Some(temperature), Some(s)) => Some(Snapshot { time_s: s.time_s, laser: s.laser, temperature }),
        _ => None,
    };
    Ok(Some(Restored { history: h.history, scan_end, wall: h.wall_time_s }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> CheckpointHeader {
        let row = HistoryRow {
            time_s: 1e-6,
            laser_x_m: 1e-4,
            laser_y_m: 2e-4,
            laser_power_w: 150.0,
            peak_temperature_k: 2500.0,
            melt_length_m: 1e-5,
            melt_width_m: 2e-5,
            melt_depth_m: 3e-6,
            mushy_length_m: 2e-5,
            mushy_width_m: 3e-5,
            mushy_depth_m: 4e-6,
            absorbed_energy_j: 1e-4,
            stored_enthalpy_change_j: 9e-5,
            latent_enthalpy_j: 1e-6,
            radiated_j: 1e-9,
            convected_j: 1e-10,
            boundary_in_j: 0.0,
            evaporated_j: 0.1 + 0.2,
            energy_balance_error: 1e-14,
            step: 12.0,
            wall_time_s: 0.5,
        };
        CheckpointHeader {
            kind: CHECKPOINT_KIND.into(),
            version: CHECKPOINT_VERSION,
            inputs_hash: "abc".into(),
            time_s: 1e-6,
            steps: 12,
            ledger: Ledger::default(),
            initial_enthalpy_j: 1.0 / 3.0,
            history: vec![row],
            wall_time_s: 0.5,
            scan_end: Some(ScanEndHeader { time_s: 1e-6, laser: [1e-4, 2e-4] }),
            flow: Some(FlowHeader { region: None, metal_left: 0.25, debris_removed: 0.125 }),
        }
    }

    #[test]
    fn the_header_round_trips_bit_for_bit_through_the_field_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("checkpoint.bin");
        let h = header();
        let json = serde_json::to_value(&h).expect("serialise");
        write_fields(&path, &json, &[("temperature", &[300.0, 1.0 / 7.0])]).expect("write");
        let (raw, fields) = read_fields(&path).expect("read");
        let back = read_header(&path, raw).expect("header of this version");
        assert_eq!(back, h);
        assert_eq!(fields[0].1[1].to_bits(), (1.0f64 / 7.0).to_bits());
    }

    #[test]
    fn a_checkpoint_of_another_version_is_refused_naming_both_versions() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("checkpoint.bin");
        for (version, found) in [(Some(CHECKPOINT_VERSION + 1), u64::from(CHECKPOINT_VERSION + 1)), (None, 0)] {
            let mut json = serde_json::to_value(header()).expect("serialise");
            match version {
                Some(v) => json["version"] = v.into(),
                None => {
                    json.as_object_mut().map(|o| o.remove("version"));
                }
            }
            write_fields(&path, &json, &[]).expect("write");
            let (raw, _) = read_fields(&path).expect("read");
            let e = read_header(&path, raw).expect_err("another version");
            assert!(matches!(e, ArtifactError::Version { found: f, expected: CHECKPOINT_VERSION, .. } if f == found));
            let text = e.to_string();
            assert!(text.contains(&format!("version {found}")) && text.contains(&format!("{CHECKPOINT_VERSION}")));
            assert!(text.contains("checkpoint.bin") && text.contains("Delete the file"), "{text}");
        }
    }

    #[test]
    fn a_file_of_another_kind_is_not_read_as_a_checkpoint() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("state.bin");
        write_fields(&path, &serde_json::json!({"kind": "melt-state", "version": CHECKPOINT_VERSION}), &[])
            .expect("write");
        let (raw, _) = read_fields(&path).expect("read");
        let e = read_header(&path, raw).expect_err("other kind");
        assert!(e.to_string().contains("melt-state"), "{e}");
    }
}
