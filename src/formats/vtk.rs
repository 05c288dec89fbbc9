//! Legacy VTK image data (`DATASET STRUCTURED_POINTS`, binary, big-endian)
//! with cell data: ParaView, VisIt and meshio read it.

use std::io::Write;

/// A uniform grid with scalar cell fields, ready to write.
pub struct ImageData<'a> {
    /// Cells per axis.
    pub cells: [usize; 3],
    /// Lower corner, m.
    pub origin: [f64; 3],
    /// Cell edge per axis, m.
    pub spacing: [f64; 3],
    /// (name, values with x fastest then y then z).
    pub fields: Vec<(&'a str, &'a [f64])>,
}

/// Why a VTK file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("field {name} has {found} values, the grid has {expected} cells")]
    Size { name: String, found: usize, expected: usize },
    #[error("field name {0:?} must be non-empty without whitespace")]
    Name(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl ImageData<'_> {
    /// Write the file to `out`.
    pub fn write(&self, out: &mut impl Write) -> Result<(), VtkError> {
        let n: usize = self.cells.iter().product();
        for (name, v) in &self.fields {
            if v.len() != n {
                return Err(VtkError::Size { name: name.to_string(), found: v.len(), expected: n });
            }
            if name.is_empty() || name.chars().any(char::is_whitespace) {
                return Err(VtkError::Name(name.to_string()));
            }
        }
        let [nx, ny, nz] = self.cells;
        write!(
            out,
            "# vtk DataFile Version 3.0\nslmsim fields\nBINARY\nDATASET STRUCTURED_POINTS\n\
             DIMENSIONS {} {} {}\nORIGIN {:e} {:e} {:e}\nSPACING {:e} {:e} {:e}\nCELL_DATA {}\n",
            nx + 1,
            ny + 1,
            nz + 1,
            self.origin[0],
            self.origin[1],
            self.origin[2],
            self.spacing[0],
            self.spacing[1],
            self.spacing[2],
            n
        )?;
        let mut buf = Vec::with_capacity(8 * n);
        for (name, v) in &self.fields {
            write!(out, "SCALARS {name} double 1\nLOOKUP_TABLE default\n")?;
            buf.clear();
            for x in v.iter() {
                buf.extend_from_slice(&x.to_be_bytes());
            }
            out.write_all(&buf)?;
            out.write_all(b"\n")?;
        }
        Ok(())
    }
}
