//! VTK XML files in binary appended form, zlib compressed where that makes
//! the file smaller: ImageData (`.vti`) with cell data, PolyData (`.vtp`)
//! for particles (vertices with radius, id and velocity), and the ParaView
//! collection (`.pvd`) that makes a time series of frames. The layout
//! follows the VTK file-format document ("VTK File Formats", XML, the
//! `AppendedData` section and the `vtkZLibDataCompressor` block header);
//! ParaView, VisIt and VTK's own `vtkXMLImageDataReader` read it.
//!
//! Written by hand rather than with a crate: the two writers in Rust
//! (vtkio) target the legacy format or pull a large dependency tree for
//! what is some hundred lines of XML and byte blocks here.

use flate2::write::ZlibEncoder;
use flate2::Compression;
use std::io::Write;

/// A cell field: one value per cell, or three (a vector).
pub enum CellField<'a> {
    Scalar(&'a [f64]),
    Vector([&'a [f64]; 3]),
}

/// A uniform grid with cell fields, ready to write.
pub struct ImageFrame<'a> {
    /// Cells per axis.
    pub cells: [usize; 3],
    /// Lower corner, m.
    pub origin: [f64; 3],
    /// Cell edge per axis, m.
    pub spacing: [f64; 3],
    /// (name, values with x fastest then y then z).
    pub fields: Vec<(&'a str, CellField<'a>)>,
}

/// Why a frame could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VtiError {
    #[error("field {name} has {found} values per component, the grid has {expected} cells")]
    Size { name: String, found: usize, expected: usize },
    #[error("field name {0:?} must be non-empty, without whitespace, quotes or angle brackets")]
    Name(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// One array's bytes, little-endian f64, components interleaved.
fn raw_bytes(field: &CellField<'_>, n: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(n * 8 * if matches!(field, CellField::Vector(_)) { 3 } else { 1 });
    match field {
        CellField::Scalar(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
        CellField::Vector(c) => {
            for i in 0..n {
                for comp in c {
                    out.extend_from_slice(&comp[i].to_le_bytes());
                }
            }
        }
    }
    out
}

/// The appended block of one array: raw, `[bytes: u64] data`; compressed,
/// `[1, size, size, compressed size: u64] zlib(data)` (one block).
fn block(raw: &[u8], compress: bool) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    if compress {
        let mut z = ZlibEncoder::new(Vec::new(), Compression::fast());
        z.write_all(raw)?;
        let packed = z.finish()?;
        for v in [1u64, raw.len() as u64, raw.len() as u64, packed.len() as u64] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&packed);
    } else {
        out.extend_from_slice(&(raw.len() as u64).to_le_bytes());
        out.extend_from_slice(raw);
    }
    Ok(out)
}

impl ImageFrame<'_> {
    fn check(&self) -> Result<usize, VtiError> {
        let n: usize = self.cells.iter().product();
        for (name, f) in &self.fields {
            let bad = |c: char| c.is_whitespace() || matches!(c, '"' | '<' | '>' | '&');
            if name.is_empty() || name.chars().any(bad) {
                return Err(VtiError::Name(name.to_string()));
            }
            let lens: Vec<usize> = match f {
                CellField::Scalar(v) => vec![v.len()],
                CellField::Vector(c) => c.iter().map(|v| v.len()).collect(),
            };
            if let Some(&found) = lens.iter().find(|&&l| l != n) {
                return Err(VtiError::Size { name: name.to_string(), found, expected: n });
            }
        }
        Ok(n)
    }

    /// Write the frame to `out`; returns whether it was compressed (when
    /// zlib makes the appended data at least 10 % smaller).
    pub fn write(&self, out: &mut impl Write) -> Result<bool, VtiError> {
        let n = self.check()?;
        let raws: Vec<Vec<u8>> = self.fields.iter().map(|(_, f)| raw_bytes(f, n)).collect();
        let (blocks, compress) = blocks_of(&raws)?;
        let [nx, ny, nz] = self.cells;
        let [ox, oy, oz] = self.origin;
        let [sx, sy, sz] = self.spacing;
        let mut head = file_head("ImageData", compress);
        head.push_str(&format!(
            "  <ImageData WholeExtent=\"0 {nx} 0 {ny} 0 {nz}\" Origin=\"{ox:e} {oy:e} {oz:e}\" \
             Spacing=\"{sx:e} {sy:e} {sz:e}\">\n    <Piece Extent=\"0 {nx} 0 {ny} 0 {nz}\">\n      <CellData>\n"
        ));
        let mut offset = 0usize;
        for ((name, f), b) in self.fields.iter().zip(&blocks) {
            let comps = if matches!(f, CellField::Vector(_)) { 3 } else { 1 };
            head.push_str(&data_array("Float64", name, comps, offset));
            offset += b.len();
        }
        head.push_str("      </CellData>\n    </Piece>\n  </ImageData>\n");
        write_appended(out, &head, &blocks)?;
        Ok(compress)
    }
}

/// The XML declaration and the opening `VTKFile` tag of a `kind` file.
fn file_head(kind: &str, compress: bool) -> String {
    let compressor = if compress { r#" compressor="vtkZLibDataCompressor""# } else { "" };
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\"{compressor}>\n"
    )
}

/// One `DataArray` tag pointing into the appended data.
fn data_array(ty: &str, name: &str, comps: usize, offset: usize) -> String {
    format!(
        "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" \
         offset=\"{offset}\"/>\n"
    )
}

/// `head` (everything up to the dataset's closing tag), then the appended
/// blocks and the file's end.
fn write_appended(out: &mut impl Write, head: &str, blocks: &[Vec<u8>]) -> std::io::Result<()> {
    out.write_all(head.as_bytes())?;
    out.write_all(b"  <AppendedData encoding=\"raw\">\n   _")?;
    for b in blocks {
        out.write_all(b)?;
    }
    out.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
}

/// The appended blocks of `raws`, compressed when that saves at least
/// 10 %: (blocks, whether compressed).
fn blocks_of(raws: &[Vec<u8>]) -> std::io::Result<(Vec<Vec<u8>>, bool)> {
    let packed: Vec<Vec<u8>> = raws.iter().map(|r| block(r, true)).collect::<Result<_, _>>()?;
    let raw_size: usize = raws.iter().map(|r| r.len() + 8).sum();
    if packed.iter().map(Vec::len).sum::<usize>() * 10 < raw_size * 9 {
        return Ok((packed, true));
    }
    Ok((raws.iter().map(|r| block(r, false)).collect::<Result<_, _>>()?, false))
}

/// Particles as VTK XML PolyData: one vertex per particle at its centre,
/// point data `radius` (m), `id` and `velocity` (m/s). In ParaView: Glyph,
/// Sphere, scale by `radius` with factor 2.
pub struct PointCloud<'a> {
    pub centres: &'a [[f64; 3]],
    pub radii: &'a [f64],
    pub velocities: &'a [[f64; 3]],
}

impl PointCloud<'_> {
    /// Write the file to `out`; returns whether it was compressed.
    pub fn write(&self, out: &mut impl Write) -> Result<bool, VtiError> {
        let n = self.centres.len();
        for (name, len) in [("radius", self.radii.len()), ("velocity", self.velocities.len())] {
            if len != n {
                return Err(VtiError::Size { name: name.into(), found: len, expected: n });
            }
        }
        let f64s = |v: &mut dyn Iterator<Item = f64>| v.flat_map(f64::to_le_bytes).collect::<Vec<u8>>();
        let i64s = |v: &mut dyn Iterator<Item = i64>| v.flat_map(i64::to_le_bytes).collect::<Vec<u8>>();
        // (tag, name, type, components, bytes), in the file's order.
        let arrays: Vec<(&str, &str, &str, usize, Vec<u8>)> = vec![
            ("PointData", "radius", "Float64", 1, f64s(&mut self.radii.iter().copied())),
            ("PointData", "id", "Int64", 1, i64s(&mut (1..=n as i64))),
            ("PointData", "velocity", "Float64", 3, f64s(&mut self.velocities.iter().flatten().copied())),
            ("Points", "points", "Float64", 3, f64s(&mut self.centres.iter().flatten().copied())),
            ("Verts", "connectivity", "Int64", 1, i64s(&mut (0..n as i64))),
            ("Verts", "offsets", "Int64", 1, i64s(&mut (1..=n as i64))),
        ];
        let raws: Vec<Vec<u8>> = arrays.iter().map(|a| a.4.clone()).collect();
        let (blocks, compress) = blocks_of(&raws)?;
        let mut head = file_head("PolyData", compress);
        head.push_str(&format!(
            "  <PolyData>\n    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" \
             NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
        ));
        let mut offset = 0usize;
        let mut open: Option<&str> = None;
        for ((tag, name, ty, comps, _), b) in arrays.iter().zip(&blocks) {
            if open != Some(tag) {
                if let Some(t) = open {
                    head.push_str(&format!("      </{t}>\n"));
                }
                let attrs = if *tag == "PointData" { r#" Scalars="radius" Vectors="velocity""# } else { "" };
                head.push_str(&format!("      <{tag}{attrs}>\n"));
                open = Some(tag);
            }
            head.push_str(&data_array(ty, name, *comps, offset));
            offset += b.len();
        }
        if let Some(t) = open {
            head.push_str(&format!("      </{t}>\n"));
        }
        head.push_str("    </Piece>\n  </PolyData>\n");
        write_appended(out, &head, &blocks)?;
        Ok(compress)
    }
}

/// A ParaView collection: one `DataSet` per (time, file relative to the
/// collection's folder).
pub fn write_pvd(frames: &[(f64, String)], out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "<?xml version=\"1.0\"?>")?;
    writeln!(out, "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">")?;
    writeln!(out, "  <Collection>")?;
    for (t, file) in frames {
        writeln!(out, "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{file}\"/>")?;
    }
    writeln!(out, "  </Collection>")?;
    writeln!(out, "</VTKFile>")
}

/// The (time, file) entries of a collection [`write_pvd`] wrote.
pub fn read_pvd(text: &str) -> Vec<(f64, String)> {
    let attr = |line: &str, key: &str| {
        let start = line.find(&format!("{key}=\""))? + key.len() + 2;
        let end = line[start..].find('"')? + start;
        Some(line[start..end].to_string())
    };
    text.lines()
        .filter(|l| l.contains("<DataSet"))
        .filter_map(|l| Some((attr(l, "timestep")?.parse().ok()?, attr(l, "file")?)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_names_its_arrays_and_offsets_and_ends_well_formed() {
        let n = 4 * 3 * 2;
        let t: Vec<f64> = (0..n).map(|i| 300.0 + i as f64).collect();
        let z = vec![0.0; n];
        let frame = ImageFrame {
            cells: [4, 3, 2],
            origin: [0.0; 3],
            spacing: [1e-6; 3],
            fields: vec![("temperature_k", CellField::Scalar(&t)), ("velocity_m_s", CellField::Vector([&z, &z, &z]))],
        };
        let mut buf = Vec::new();
        let compressed = frame.write(&mut buf).expect("written");
        let text = String::from_utf8_lossy(&buf);
        assert!(text.contains(r#"WholeExtent="0 4 0 3 0 2""#), "{text}");
        assert!(text.contains(r#"Name="velocity_m_s" NumberOfComponents="3""#));
        assert!(text.ends_with("</VTKFile>\n"));
        // Raw: 8 + 24*8 for T, then the vector at that offset.
        if !compressed {
            assert!(text.contains(r#"offset="200""#), "{text}");
        }
    }

    #[test]
    fn a_wrong_length_or_name_is_refused() {
        let v = vec![1.0; 5];
        let bad = ImageFrame {
            cells: [2, 2, 2],
            origin: [0.0; 3],
            spacing: [1.0; 3],
            fields: vec![("t", CellField::Scalar(&v))],
        };
        assert!(matches!(bad.write(&mut Vec::new()), Err(VtiError::Size { found: 5, expected: 8, .. })));
        let w = vec![1.0; 8];
        let bad = ImageFrame {
            cells: [2, 2, 2],
            origin: [0.0; 3],
            spacing: [1.0; 3],
            fields: vec![("a b", CellField::Scalar(&w))],
        };
        assert!(matches!(bad.write(&mut Vec::new()), Err(VtiError::Name(_))));
    }

    #[test]
    fn a_collection_reads_back() {
        let frames =
            vec![(0.0, "series/frame_000000.vti".to_string()), (2.5e-6, "series/frame_000001.vti".to_string())];
        let mut buf = Vec::new();
        write_pvd(&frames, &mut buf).expect("written");
        assert_eq!(read_pvd(&String::from_utf8_lossy(&buf)), frames);
    }
}
