//! The melt stage's checkpoint: a field file (`artifacts::write_fields`)
//! whose header is the typed, versioned [`CheckpointHeader`] and whose
//! arrays are the state the stepper needs to continue bit for bit.
//! A checkpoint of another format version is refused with an error that
//! names both versions; one of other inputs is ignored (the stage starts
//! over).

use super::artifacts::{read_fields, write_fields, ArtifactError, PhaseWall};
use super::history::HistoryRow;
use super::melt::{Snapshot, StepPlan};
use crate::mesh::CellBox;
use crate::native::clock::Clock;
use crate::native::melt::{StepInfo, Stepper};
use crate::native::state::State;
use crate::native::thermal::Ledger;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the header's `kind` says.
pub const CHECKPOINT_KIND: &str = "melt-checkpoint";

/// Format version this build writes and reads.
pub const CHECKPOINT_VERSION: u32 = 4;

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
    /// The steps the stage was taking (`None`: written before they were
    /// recorded; the resume takes the scene's).
    #[serde(default)]
    pub step_plan: Option<StepPlan>,
    /// Solver statistics so far (`None`: written before they were recorded).
    #[serde(default)]
    pub totals: Option<Totals>,
}

const VELOCITY: [&str; 3] = ["velocity_x", "velocity_y", "velocity_z"];

impl PhaseWall {
    /// Book one stage step's phase times.
    pub fn add(&mut self, info: &StepInfo) {
        let (p, m) = (info.phases, info.momentum);
        self.interface_s += p.interface_s;
        self.energy_s += p.energy_s;
        self.curvature_s += p.curvature_s;
        self.predictor_s += m.predictor_s;
        self.forces_s += m.forces_s;
        self.pressure_s += m.pressure_s;
        self.correction_s += m.correction_s;
    }
}

/// Solver statistics summed over the stage's steps so far (the summary's;
/// a checkpoint carries them so a resumed stage reports the whole stage).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    pub newton_iterations: u64,
    pub cg_iterations: u64,
    pub pressure_iterations: u64,
    pub substeps: u64,
    pub max_speed_m_s: f64,
    pub region_cells: u64,
}

impl Totals {
    /// Book one stage step.
    pub fn add(&mut self, info: &StepInfo) {
        if let Some(st) = info.implicit {
            self.newton_iterations += st.newton_iterations as u64;
            self.cg_iterations += st.cg_iterations as u64;
        }
        self.pressure_iterations += info.pressure_iterations as u64;
        self.substeps += info.substeps as u64;
        self.region_cells += info.region_cells;
        self.max_speed_m_s = self.max_speed_m_s.max(info.max_speed_m_s);
    }
}

/// One checkpoint: a saved state and the stage's bookkeeping up to it.
pub struct Checkpoint<'a> {
    /// The state (the stage's current one, or the last that passed every
    /// check: [`State`] copies are complete).
    pub state: &'a State,
    /// Whether the metal fraction moves (flow, evaporation) and so is saved;
    /// otherwise the stage's alpha is what it was.
    pub alpha_moves: bool,
    /// The history rows up to the state.
    pub history: &'a [HistoryRow],
    /// Hash of the stage's inputs, time-step controls aside.
    pub inputs_hash: &'a str,
    /// The scan-end snapshot, when taken at or before the state.
    pub scan_end: Option<&'a Snapshot>,
    /// Wall time of the stage so far, s.
    pub wall_time_s: f64,
    /// The steps the stage is taking.
    pub step_plan: StepPlan,
    /// Solver statistics up to the state.
    pub totals: Totals,
}

/// Save a checkpoint (atomic: the previous file stays whole until the new
/// one is complete on disk).
pub fn write_checkpoint(path: &Path, c: &Checkpoint) -> Result<(), ArtifactError> {
    let state = c.state;
    // A snapshot taken after the state (it belongs to a step that failed) is
    // taken again on resume.
    let scan_end = c.scan_end.filter(|s| s.time_s <= state.time());
    let header = CheckpointHeader {
        kind: CHECKPOINT_KIND.into(),
        version: CHECKPOINT_VERSION,
        inputs_hash: c.inputs_hash.into(),
        time_s: state.time(),
        steps: state.steps(),
        ledger: state.ledger,
        initial_enthalpy_j: state.initial_enthalpy_j,
        history: c.history.iter().filter(|r| r.time_s <= state.time()).cloned().collect(),
        wall_time_s: c.wall_time_s,
        scan_end: scan_end.map(|s| ScanEndHeader { time_s: s.time_s, laser: s.laser }),
        flow: state.flow.as_ref().map(|f| FlowHeader {
            region: f.region,
            metal_left: f.metal_left,
            debris_removed: f.debris_removed,
        }),
        step_plan: Some(c.step_plan),
        totals: Some(c.totals),
    };
    let header = serde_json::to_value(&header)
        .map_err(|e| ArtifactError::Format { path: path.to_path_buf(), reason: format!("header: {e}") })?;
    let mut fields: Vec<(&str, &[f64])> = vec![("temperature", &state.temperature), ("peak_temperature", &state.peak)];
    if let Some(s) = scan_end {
        fields.push(("scan_end_temperature", &s.temperature));
    }
    if c.alpha_moves {
        // The interface moved (flow, evaporation): alpha resumes.
        fields.push(("alpha", state.alpha()));
    }
    if let Some(f) = &state.flow {
        // The face velocities and p_rgh resume (whole grid, zero outside
        // the flow's region, which the header holds).
        for (name, v) in VELOCITY.into_iter().zip(&f.velocity) {
            fields.push((name, v));
        }
        fields.push(("pressure_rgh", &f.pressure));
    }
    write_fields(path, &header, &fields)
}

/// What a checkpoint restores besides the stepper's state.
pub struct Restored {
    pub history: Vec<HistoryRow>,
    pub scan_end: Option<Snapshot>,
    pub wall: f64,
    pub totals: Totals,
}

/// Where a checkpoint of these inputs left the stage (its header alone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumePoint {
    pub time_s: f64,
    pub steps: u64,
    /// The steps the stage was taking (`None`: not recorded).
    pub step_plan: Option<StepPlan>,
}

/// The resume point of the checkpoint at `path` when there is one of these
/// inputs (`None`: no file, or one of other inputs, which
/// [`read_checkpoint`] reports).
pub fn resume_point(path: &Path, inputs_hash: &str) -> Result<Option<ResumePoint>, ArtifactError> {
    if !path.is_file() {
        return Ok(None);
    }
    let h = read_header(path, super::artifacts::read_header(path)?)?;
    Ok((h.inputs_hash == inputs_hash).then_some(ResumePoint {
        time_s: h.time_s,
        steps: h.steps,
        step_plan: h.step_plan,
    }))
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
    let alpha = get("alpha");
    if alpha.is_none() && stepper.alpha_moves() {
        return Err(bad("no alpha (the flow or evaporation moves it)"));
    }
    let mut state = stepper.state.clone();
    if let Some(a) = &alpha {
        state.set_alpha(a).map_err(|e| bad(&e.to_string()))?;
    }
    if let Some(f) = state.flow.as_mut() {
        let saved = h.flow.ok_or_else(|| bad("no flow header (flow checkpoint)"))?;
        for (v, name) in f.velocity.iter_mut().zip(VELOCITY) {
            *v = get(name).ok_or_else(|| bad(&format!("no {name}")))?;
        }
        f.pressure = get("pressure_rgh").ok_or_else(|| bad("no pressure_rgh"))?;
        f.region = saved.region;
        f.metal_left = saved.metal_left;
        f.debris_removed = saved.debris_removed;
    }
    let cells = state.grid().cells();
    if t.len() != cells || p.len() != cells {
        return Err(bad("checkpoint size does not match the grid"));
    }
    state.temperature = t;
    state.peak = p;
    state.clock = Clock::at(h.time_s, h.steps);
    state.ledger = h.ledger;
    state.initial_enthalpy_j = h.initial_enthalpy_j;
    stepper.resume(state).map_err(|e| bad(&e.to_string()))?;
    let scan_end = match (get("scan_end_temperature"), h.scan_end) {
        (Some(temperature), Some(s)) => Some(Snapshot { time_s: s.time_s, laser: s.laser, temperature }),
        _ => None,
    };
    Ok(Some(Restored { history: h.history, scan_end, wall: h.wall_time_s, totals: h.totals.unwrap_or_default() }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::native::thermal::ThermalSolver;
    use crate::scene::scan::BeamState;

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
            evaporated_kg: 1e-12,
            depression_depth_m: 5e-6,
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
            step_plan: Some(StepPlan { scene_dt_s: 1.0 / 3.0e7, dt_s: 1.0 / 3.1e7, steps: 40 }),
            totals: Some(Totals { substeps: 13, max_speed_m_s: 0.7, ..Totals::default() }),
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

    /// A conduction solver on a 12 x 8 x 10 plate of 4 um cells under a
    /// 150 W spot, with evaporation: its metal fraction changes.
    fn evaporating_plate() -> ThermalSolver {
        use crate::material::thermal::ThermalLaw;
        use crate::native::laser::Beam;
        use crate::native::thermal::{Boundary, SurfaceLosses, ThermalSetup};
        let m = crate::material::TI64_LITERATURE;
        let grid = crate::mesh::Grid { nx: 12, ny: 8, nz: 10, cell_size: 4e-6 };
        let setup = ThermalSetup {
            grid,
            alpha: crate::geometry::substrate_alpha(&grid, 26e-6),
            temperature: vec![3000.0; grid.cells()],
            law: ThermalLaw::new(&m, true),
            beam: Beam {
                radius: 12e-6,
                absorptivity: 0.5,
                wavelength: 1.07e-6,
                focus_height: 26e-6,
                deposition: crate::scene::schema::Deposition::FirstHit,
            },
            losses: SurfaceLosses {
                emissivity: 0.0,
                convection_coefficient: 0.0,
                ambient_temperature: 300.0,
                evaporation: Some(m.vapour()),
            },
            boundaries: std::array::from_fn(|_| Boundary::Adiabatic),
        };
        ThermalSolver::new(setup).expect("setup")
    }

    /// Evaporation moves the metal fraction without flow, so a conduction
    /// checkpoint carries alpha: resumed from it, the stage goes on to the
    /// same bits as one that never stopped (and without alpha in the file
    /// the resume is refused, not silently wrong).
    #[test]
    fn a_conduction_stage_with_evaporation_resumes_its_metal_fraction_bit_for_bit() {
        let beam = BeamState { position: [24e-6, 16e-6], power: 150.0, direction: [1.0, 0.0], speed: 0.0 };
        let dt = 2e-8;
        let mut run = Stepper::conduction(evaporating_plate());
        let step = |s: &mut Stepper| {
            s.energy.step(&mut s.state, dt, &beam).expect("stable");
        };
        for _ in 0..40 {
            step(&mut run);
        }
        let start_alpha: f64 = evaporating_plate().alpha().iter().sum();
        assert!(run.state.alpha().iter().sum::<f64>() < start_alpha, "nothing evaporated");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("checkpoint.bin");
        let plan = StepPlan { scene_dt_s: dt, dt_s: dt, steps: 80 };
        let state = run.state.clone();
        let c = Checkpoint {
            state: &state,
            alpha_moves: true,
            history: &[],
            inputs_hash: "h",
            scan_end: None,
            wall_time_s: 0.0,
            step_plan: plan,
            totals: Totals::default(),
        };
        write_checkpoint(&path, &c).expect("write");
        for _ in 0..40 {
            step(&mut run);
        }
        let mut resumed = Stepper::conduction(evaporating_plate());
        read_checkpoint(&path, &mut resumed, "h").expect("read").expect("these inputs");
        for _ in 0..40 {
            step(&mut resumed);
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(resumed.state.alpha()), bits(run.state.alpha()));
        assert_eq!(bits(&resumed.state.temperature), bits(&run.state.temperature));
        assert_eq!(resumed.state.ledger, run.state.ledger);
        // A conduction checkpoint without alpha cannot resume an evaporating stage.
        let (raw, fields) = read_fields(&path).expect("read");
        let kept: Vec<(&str, &[f64])> =
            fields.iter().filter(|(n, _)| n != "alpha").map(|(n, v)| (n.as_str(), v.as_slice())).collect();
        write_fields(&path, &raw, &kept).expect("write");
        let mut fresh = Stepper::conduction(evaporating_plate());
        let e = read_checkpoint(&path, &mut fresh, "h").err().expect("refused");
        assert!(e.to_string().contains("no alpha"), "{e}");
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
