//! The melt stage's ParaView time series (`output.vtk_interval`): a `.vti`
//! frame of the fields every interval of simulated time, in
//! `layer-NN/melt/series/`, and `series.pvd` beside it listing the frames
//! with their times (one collection per layer: open it in ParaView and
//! play). The collection is rewritten (to a temporary name, then renamed)
//! after every frame; a resumed stage keeps the frames up to its
//! checkpoint's time and writes on from there.

use super::melt::next_multiple;
use crate::formats::vti::{read_pvd, write_pvd, CellField, ImageFrame, VtiError};
use crate::native::melt::Stepper;
use std::path::{Path, PathBuf};

/// Why a frame could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SeriesError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Frame { path: PathBuf, source: VtiError },
}

/// What a frame cost, for the log and the run summary.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct SeriesStats {
    pub frames: u64,
    pub bytes: u64,
    pub write_time_s: f64,
}

/// The series of one melt stage.
pub struct Series {
    dir: PathBuf,
    pvd: PathBuf,
    interval: f64,
    next: f64,
    frames: Vec<(f64, String)>,
    pub stats: SeriesStats,
}

impl Series {
    /// The series in `melt_dir`, continuing after `time_s` (0 for a fresh
    /// stage): frames of a previous attempt up to that time are kept, later
    /// ones (written after the checkpoint a resume starts from) dropped.
    pub fn open(melt_dir: &Path, interval: f64, time_s: f64) -> Series {
        let pvd = melt_dir.join("series.pvd");
        let eps = 1e-9 * interval;
        let frames: Vec<(f64, String)> = std::fs::read_to_string(&pvd)
            .map(|t| read_pvd(&t))
            .unwrap_or_default()
            .into_iter()
            .filter(|(t, _)| *t <= time_s + eps && time_s > 0.0)
            .collect();
        let next = if frames.is_empty() { 0.0 } else { next_multiple(time_s, interval, eps) };
        Series { dir: melt_dir.join("series"), pvd, interval, next, stats: SeriesStats::default(), frames }
    }

    /// Write a frame when `time_s` has reached the next frame time (and
    /// always when `last`).
    pub fn maybe_write(&mut self, stepper: &Stepper, time_s: f64, last: bool) -> Result<(), SeriesError> {
        let eps = 1e-9 * self.interval;
        if time_s + eps < self.next && !last {
            return Ok(());
        }
        if last && self.frames.last().is_some_and(|(t, _)| (t - time_s).abs() <= eps) {
            return Ok(());
        }
        let started = std::time::Instant::now();
        let index = self.frames.len();
        let name = format!("frame_{index:06}.vti");
        let path = self.dir.join(&name);
        std::fs::create_dir_all(&self.dir).map_err(|source| SeriesError::Io { path: self.dir.clone(), source })?;
        let bytes = write_frame(stepper, &path)?;
        self.frames.push((time_s, format!("series/{name}")));
        let tmp = self.pvd.with_extension("pvd.partial");
        let io = |source| SeriesError::Io { path: self.pvd.clone(), source };
        let mut text = Vec::new();
        write_pvd(&self.frames, &mut text).map_err(io)?;
        if let Err(e) = std::fs::write(&tmp, &text) {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        std::fs::rename(&tmp, &self.pvd).map_err(io)?;
        self.next = next_multiple(time_s, self.interval, eps);
        self.stats.frames += 1;
        self.stats.bytes += bytes;
        self.stats.write_time_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// The collection file.
    pub fn pvd(&self) -> &Path {
        &self.pvd
    }
}

/// One frame of the stepper's fields at `path`; its size in bytes.
fn write_frame(stepper: &Stepper, path: &Path) -> Result<u64, SeriesError> {
    let s = &stepper.state;
    let g = *s.grid();
    let melt = stepper.melt_fraction();
    let mut fields = vec![
        ("temperature_k", CellField::Scalar(&s.temperature)),
        ("alpha", CellField::Scalar(s.alpha())),
        ("melt_fraction", CellField::Scalar(&melt)),
    ];
    let flow = s.flow.as_ref().map(|f| (f.cell_velocity(&g), &f.pressure));
    if let Some((u, p)) = &flow {
        fields.push(("velocity_m_s", CellField::Vector([&u[0], &u[1], &u[2]])));
        fields.push(("pressure_rgh_pa", CellField::Scalar(p)));
    }
    let h = g.cell_size;
    let frame = ImageFrame { cells: [g.nx, g.ny, g.nz], origin: [0.0; 3], spacing: [h; 3], fields };
    let tmp = path.with_extension("vti.partial");
    let file = std::fs::File::create(&tmp).map_err(|source| SeriesError::Io { path: tmp.clone(), source })?;
    let mut w = std::io::BufWriter::new(file);
    frame.write(&mut w).map_err(|source| SeriesError::Frame { path: path.to_path_buf(), source })?;
    std::io::Write::flush(&mut w).map_err(|source| SeriesError::Io { path: tmp.clone(), source })?;
    drop(w);
    std::fs::rename(&tmp, path).map_err(|source| SeriesError::Io { path: path.to_path_buf(), source })?;
    Ok(std::fs::metadata(path).map_or(0, |m| m.len()))
}
