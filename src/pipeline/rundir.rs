//! The run directory: one folder per layer and stage, and `manifest.json`
//! recording each completed stage (inputs hash, outputs, wall time). All
//! writes are write-to-temporary-then-rename, so a kill leaves it consistent.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// One completed stage.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StageRecord {
    /// 1-based layer.
    pub layer: u32,
    /// `deposit`, `alpha`, `melt`, `surface`.
    pub stage: String,
    /// `native`, `liggghts`, `openfoam`, or `analytic`.
    pub backend: String,
    /// SHA-256 of everything the stage read.
    pub inputs_hash: String,
    /// Output files, relative to the run directory.
    pub outputs: Vec<String>,
    /// SHA-256 of each output file, in the order of `outputs`; a file that
    /// no longer matches (damaged, truncated, edited) makes the stage run again.
    #[serde(default)]
    pub output_hashes: Vec<String>,
    pub wall_time_s: f64,
    /// Seconds since the Unix epoch.
    pub completed_at_unix_s: u64,
    /// Stage-specific numbers.
    pub summary: serde_json::Value,
}

impl StageRecord {
    /// The record of a stage that has just finished now; the output hashes
    /// are taken by [`RunDir::record`].
    pub fn finished(
        layer: u32,
        stage: &str,
        backend: &str,
        inputs_hash: &str,
        outputs: Vec<String>,
        wall_time_s: f64,
        summary: serde_json::Value,
    ) -> StageRecord {
        let completed_at_unix_s =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        StageRecord {
            layer,
            stage: stage.to_string(),
            backend: backend.to_string(),
            inputs_hash: inputs_hash.to_string(),
            outputs,
            output_hashes: Vec::new(),
            wall_time_s,
            completed_at_unix_s,
            summary,
        }
    }
}

/// `manifest.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct Manifest {
    pub slmsim_version: String,
    pub scene_file: String,
    pub scene_hash: String,
    pub stages: Vec<StageRecord>,
}

/// Run-directory errors name the path.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: manifest is damaged: {reason}", path.display())]
    Manifest { path: PathBuf, reason: String },
    #[error("{} already holds a run; pass --resume to continue it or --out to choose another directory", path.display())]
    Exists { path: PathBuf },
}

/// An open run directory.
#[derive(Debug)]
pub struct RunDir {
    pub root: PathBuf,
    pub manifest: Manifest,
}

/// Hex SHA-256 of the parts, each length-prefixed.
pub fn hash_parts(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Hex SHA-256 of a file's bytes.
pub fn file_hash(path: &Path) -> Result<String, std::io::Error> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    std::io::copy(&mut f, &mut h)?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The scene keys that set only how finely the melt stage steps, or when
/// it stops (the speed bound), not what it computes. A run resumed after
/// one of them changed keeps its complete stages and goes on from its
/// checkpoint at the new step (as a stop on a bound advises).
pub const STEP_CONTROLS: [&str; 4] = ["time.dt", "time.safety", "vof.max_courant", "flow.max_speed"];

/// Hash of a scene's source with the step controls left out (a source that
/// does not parse hashes as written).
pub fn scene_inputs_hash(source: &str) -> String {
    let Ok(mut table) = source.parse::<toml::Table>() else { return hash_parts(&[source.as_bytes()]) };
    for key in STEP_CONTROLS {
        let (section, name) = key.split_once('.').unwrap_or(("", key));
        if let Some(toml::Value::Table(t)) = table.get_mut(section) {
            t.remove(name);
            // A section that held only step controls is no section.
            if t.is_empty() {
                table.remove(section);
            }
        }
    }
    match toml::to_string(&table) {
        Ok(text) => hash_parts(&[b"scene without step controls", text.as_bytes()]),
        Err(_) => hash_parts(&[source.as_bytes()]),
    }
}

/// The step controls as a scene's source writes them (`None`: not given).
pub fn step_controls(source: &str) -> Vec<(&'static str, Option<String>)> {
    let table = source.parse::<toml::Table>().unwrap_or_default();
    STEP_CONTROLS
        .iter()
        .map(|&key| {
            let (section, name) = key.split_once('.').unwrap_or(("", key));
            (key, table.get(section).and_then(|t| t.get(name)).map(ToString::to_string))
        })
        .collect()
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let io = |source| RunDirError::Io { path: path.to_path_buf(), source };
    let tmp = path.with_extension("partial");
    if let Err(e) = std::fs::write(&tmp, bytes) {
        // A full disk leaves no half file taking the space.
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(io)
}

impl RunDir {
    /// Open (or create) `root`. An existing run is refused unless `resume`.
    pub fn open(root: &Path, scene_file: &Path, scene_hash: &str, resume: bool) -> Result<RunDir, RunDirError> {
        let manifest_path = root.join("manifest.json");
        let io = |source| RunDirError::Io { path: root.to_path_buf(), source };
        if manifest_path.exists() {
            if !resume {
                return Err(RunDirError::Exists { path: root.to_path_buf() });
            }
            let text = std::fs::read_to_string(&manifest_path)
                .map_err(|source| RunDirError::Io { path: manifest_path.clone(), source })?;
            let mut manifest: Manifest = serde_json::from_str(&text)
                .map_err(|e| RunDirError::Manifest { path: manifest_path.clone(), reason: e.to_string() })?;
            manifest.scene_hash = scene_hash.to_string();
            return Ok(RunDir { root: root.to_path_buf(), manifest });
        }
        std::fs::create_dir_all(root).map_err(io)?;
        let manifest = Manifest {
            slmsim_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_file: scene_file.display().to_string(),
            scene_hash: scene_hash.to_string(),
            stages: Vec::new(),
        };
        let dir = RunDir { root: root.to_path_buf(), manifest };
        dir.save()?;
        Ok(dir)
    }

    /// The folder of one layer's stage (`layer-01/melt`), created.
    pub fn stage_dir(&self, layer: u32, stage: &str) -> Result<PathBuf, RunDirError> {
        let p = self.root.join(format!("layer-{layer:02}")).join(stage);
        std::fs::create_dir_all(&p).map_err(|source| RunDirError::Io { path: p.clone(), source })?;
        Ok(p)
    }

    /// The record of a stage whose inputs match and whose outputs all exist
    /// with the content they were recorded with. A stage whose folder was
    /// damaged is reported (warning) and counts as not done.
    pub fn completed(&self, layer: u32, stage: &str, inputs_hash: &str) -> Option<&StageRecord> {
        let rec = self.manifest.stages.iter().find(|r| r.layer == layer && r.stage == stage)?;
        if rec.inputs_hash != inputs_hash {
            return None;
        }
        if rec.output_hashes.len() != rec.outputs.len() {
            tracing::warn!(layer, stage, "manifest record without output hashes; running the stage again");
            return None;
        }
        for (o, want) in rec.outputs.iter().zip(&rec.output_hashes) {
            match file_hash(&self.root.join(o)) {
                Ok(h) if &h == want => {}
                Ok(_) => {
                    tracing::warn!(layer, stage, file = %o, "output changed since it was recorded; running the stage again");
                    return None;
                }
                Err(_) => {
                    tracing::warn!(layer, stage, file = %o, "output missing; running the stage again");
                    return None;
                }
            }
        }
        Some(rec)
    }

    /// Record a completed stage (replacing an older record of it) and save;
    /// the outputs' content hashes are taken now. Returns the stored record.
    pub fn record(&mut self, mut rec: StageRecord) -> Result<&StageRecord, RunDirError> {
        rec.output_hashes = rec
            .outputs
            .iter()
            .map(|o| {
                let p = self.root.join(o);
                file_hash(&p).map_err(|source| RunDirError::Io { path: p, source })
            })
            .collect::<Result<_, _>>()?;
        self.manifest.stages.retain(|r| !(r.layer == rec.layer && r.stage == rec.stage));
        self.manifest.stages.push(rec);
        self.save()?;
        Ok(&self.manifest.stages[self.manifest.stages.len() - 1])
    }

    /// Path relative to the root, as stored in the manifest.
    pub fn relative(&self, p: &Path) -> String {
        p.strip_prefix(&self.root).unwrap_or(p).display().to_string()
    }

    fn save(&self) -> Result<(), RunDirError> {
        let path = self.root.join("manifest.json");
        let text = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| RunDirError::Manifest { path: path.clone(), reason: e.to_string() })?;
        write_atomic(&path, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::scene_inputs_hash;

    #[test]
    fn step_controls_leave_the_inputs_hash_and_physics_does_not() {
        let base = "[time]\ncool_down = 1e-5\n[laser]\npower = 100.0\n";
        let stepped = "[time]\ncool_down = 1e-5\ndt = 2e-7\n[laser]\npower = 100.0\n[flow]\nmax_speed = 2.0\n";
        assert_eq!(scene_inputs_hash(base), scene_inputs_hash(stepped));
        let physics = "[time]\ncool_down = 1e-5\n[laser]\npower = 100.0\n[flow]\ndebris_cells = 2.0\n";
        assert_ne!(scene_inputs_hash(base), scene_inputs_hash(physics));
        assert_ne!(scene_inputs_hash(base), scene_inputs_hash(&base.replace("100.0", "200.0")));
    }
}
