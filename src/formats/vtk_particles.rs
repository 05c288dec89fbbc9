//! Particles as legacy VTK (binary, big-endian): `POINTS` at the centres, one vertex cell per
//! point, and point data `radius`, `id`, `type` (scalars) and `velocity` (vector). In ParaView:
//! Glyph filter, glyph type Sphere, scale array `radius`, scale factor 2 (the sphere source has
//! diameter 1), scale mode scalar.
//!
//! Two datasets carry the same content: [`Dataset::PolyData`] (`DATASET POLYDATA` with
//! `VERTICES`, what ParaView expects for point clouds) and [`Dataset::UnstructuredGrid`]
//! (`VTK_VERTEX` cells), which meshio 5 also reads (it has no POLYDATA reader).

use std::io::Write;

/// Which legacy VTK dataset to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dataset {
    /// `DATASET POLYDATA` with `VERTICES`.
    #[default]
    PolyData,
    /// `DATASET UNSTRUCTURED_GRID` with `CELL_TYPES` 1 (vertex).
    UnstructuredGrid,
}

/// One particle to write, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct VtkParticle {
    /// Id, written as a 32-bit `int` (LIGGGHTS ids are 32-bit): must be <= 2^31 - 1.
    pub id: u64,
    /// Type, written as `int`: must be <= 2^31 - 1.
    pub kind: u32,
    /// Centre, m.
    pub centre: [f64; 3],
    /// Radius, m.
    pub radius: f64,
    /// Velocity, m/s.
    pub velocity: [f64; 3],
}

impl From<&crate::formats::liggghts::DumpParticle> for VtkParticle {
    fn from(p: &crate::formats::liggghts::DumpParticle) -> Self {
        VtkParticle { id: p.id, kind: p.kind, centre: p.centre, radius: p.radius, velocity: p.velocity }
    }
}

/// Why particles could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VtkParticlesError {
    /// An id or type does not fit a VTK `int`.
    #[error("particle {index}: {what} {value} does not fit a 32-bit VTK int")]
    Range {
        /// Position in the input slice.
        index: usize,
        /// `id` or `type`.
        what: &'static str,
        /// The value.
        value: u64,
    },
    /// The title is more than one line or longer than 255 characters.
    #[error("title must be one line of at most 255 characters")]
    Title,
    /// Writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Write `particles` as a legacy VTK file to `out`.
pub fn write_particles(
    particles: &[VtkParticle],
    dataset: Dataset,
    title: &str,
    out: &mut impl Write,
) -> Result<(), VtkParticlesError> {
    if title.contains('\n') || title.len() > 255 {
        return Err(VtkParticlesError::Title);
    }
    let int = |index: usize, what: &'static str, value: u64| {
        i32::try_from(value).map_err(|_| VtkParticlesError::Range { index, what, value })
    };
    let mut ids = Vec::with_capacity(particles.len());
    let mut kinds = Vec::with_capacity(particles.len());
    for (i, p) in particles.iter().enumerate() {
        ids.push(int(i, "id", p.id)?);
        kinds.push(int(i, "type", u64::from(p.kind))?);
    }
    let n = particles.len();
    let title = if title.is_empty() { "slmsim particles" } else { title };
    let mut buf: Vec<u8> = Vec::with_capacity(512 + 80 * n);
    let kind = match dataset {
        Dataset::PolyData => "POLYDATA",
        Dataset::UnstructuredGrid => "UNSTRUCTURED_GRID",
    };
    write!(buf, "# vtk DataFile Version 3.0\n{title}\nBINARY\nDATASET {kind}\nPOINTS {n} double\n")?;
    for p in particles {
        for c in p.centre {
            buf.extend_from_slice(&c.to_be_bytes());
        }
    }
    let cells = match dataset {
        Dataset::PolyData => "VERTICES",
        Dataset::UnstructuredGrid => "CELLS",
    };
    write!(buf, "\n{cells} {n} {}\n", 2 * n)?;
    for i in 0..n {
        buf.extend_from_slice(&1i32.to_be_bytes());
        // n <= i32::MAX is implied by the id check only for distinct ids; check the index too.
        let i = i32::try_from(i).map_err(|_| VtkParticlesError::Range { index: i, what: "index", value: i as u64 })?;
        buf.extend_from_slice(&i.to_be_bytes());
    }
    if dataset == Dataset::UnstructuredGrid {
        write!(buf, "\nCELL_TYPES {n}\n")?;
        for _ in 0..n {
            buf.extend_from_slice(&1i32.to_be_bytes());
        }
    }
    write!(buf, "\nPOINT_DATA {n}\nSCALARS radius double 1\nLOOKUP_TABLE default\n")?;
    for p in particles {
        buf.extend_from_slice(&p.radius.to_be_bytes());
    }
    write!(buf, "\nSCALARS id int 1\nLOOKUP_TABLE default\n")?;
    for v in &ids {
        buf.extend_from_slice(&v.to_be_bytes());
    }
    write!(buf, "\nSCALARS type int 1\nLOOKUP_TABLE default\n")?;
    for v in &kinds {
        buf.extend_from_slice(&v.to_be_bytes());
    }
    write!(buf, "\nVECTORS velocity double\n")?;
    for p in particles {
        for c in p.velocity {
            buf.extend_from_slice(&c.to_be_bytes());
        }
    }
    buf.push(b'\n');
    out.write_all(&buf)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
        hay.windows(needle.len()).position(|w| w == needle)
    }

    #[test]
    fn layout_is_big_endian_with_all_sections() {
        let p = vec![
            VtkParticle { id: 5, kind: 2, centre: [1.0, 2.0, 3.0], radius: 0.5, velocity: [0.0, 0.0, -1.0] },
            VtkParticle { id: 9, kind: 1, centre: [4.0, 5.0, 6.0], radius: 0.25, velocity: [1.0, 0.0, 0.0] },
        ];
        let mut buf = Vec::new();
        write_particles(&p, Dataset::PolyData, "", &mut buf).expect("write");
        let at = find(&buf, b"POINTS 2 double\n").expect("points") + 16;
        assert_eq!(buf[at..at + 8], 1.0f64.to_be_bytes());
        assert!(find(&buf, b"VERTICES 2 4\n").is_some());
        let at = find(&buf, b"SCALARS id int 1\nLOOKUP_TABLE default\n").expect("id") + 38;
        assert_eq!(buf[at..at + 4], 5i32.to_be_bytes());
        assert!(find(&buf, b"VECTORS velocity double\n").is_some());
        assert!(find(&buf, b"CELL_TYPES").is_none());
        let mut u = Vec::new();
        write_particles(&p, Dataset::UnstructuredGrid, "t", &mut u).expect("write");
        assert!(find(&u, b"CELLS 2 4\n").is_some() && find(&u, b"CELL_TYPES 2\n").is_some());
    }

    #[test]
    fn ids_beyond_int_are_refused() {
        let p = [VtkParticle { id: 1 << 31, kind: 1, centre: [0.0; 3], radius: 1.0, velocity: [0.0; 3] }];
        assert!(matches!(
            write_particles(&p, Dataset::PolyData, "", &mut Vec::new()),
            Err(VtkParticlesError::Range { what: "id", .. })
        ));
    }
}
