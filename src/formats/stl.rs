//! STL triangle meshes: an ASCII writer (for LIGGGHTS `fix mesh/surface` walls) and ASCII and
//! binary readers (for OpenFOAM's isoSurface output).
//!
//! The writer prints vertices with `{:.9e}` (ten significant digits): float32 rounding of a
//! binary STL moved nodes outside a periodic box in LIGGGHTS ("Not all nodes of fix mesh
//! inside simulation box"). Facet normals are recomputed from the vertices, right-handed.
//! A micrometre mesh is written with `scale = 1e-6` to a file in metres, or kept in
//! micrometres and read with LIGGGHTS's `scale 1e-6`.

use crate::mesh::vector::{cross, norm, sub, v3};
use std::io::Write;
use std::path::Path;

/// One triangle: three vertices, counter-clockwise seen from the side the normal points to.
pub type Triangle = [[f64; 3]; 3];

/// A triangle soup.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StlMesh {
    /// The `solid` name (ASCII) or the trimmed 80-byte header (binary).
    pub name: String,
    /// The triangles.
    pub triangles: Vec<Triangle>,
}

/// Why an STL file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StlError {
    /// ASCII syntax error.
    #[error("{file}:{line}: {message}")]
    Syntax {
        /// File label.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What was expected and what was found.
        message: String,
    },
    /// A binary file whose size or header does not fit.
    #[error("{file}: {message}")]
    Binary {
        /// File label.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The mesh cannot be written (non-finite vertex, bad scale or name).
    #[error("cannot write STL: {0}")]
    Invalid(String),
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// The unit normal of a triangle (right-hand rule); zero for a degenerate triangle.
pub fn normal(t: &Triangle) -> [f64; 3] {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    let len = norm(n);
    if len > 0.0 && len.is_finite() {
        (v3(n) / len).into()
    } else {
        [0.0; 3]
    }
}

impl StlMesh {
    /// Write ASCII STL with every coordinate multiplied by `scale` (1 keeps the units).
    pub fn write_ascii(&self, scale: f64, out: &mut impl Write) -> Result<(), StlError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(StlError::Invalid(format!("scale {scale} must be finite and > 0")));
        }
        let name = if self.name.is_empty() { "slmsim" } else { self.name.as_str() };
        if name.chars().any(|c| c.is_whitespace()) {
            return Err(StlError::Invalid(format!("solid name {name:?} must not contain whitespace")));
        }
        use std::fmt::Write as _;
        let mut s = String::with_capacity(64 + 260 * self.triangles.len());
        let _ = writeln!(s, "solid {name}");
        for (k, t) in self.triangles.iter().enumerate() {
            let t: Triangle = t.map(|v| v.map(|c| c * scale));
            if !t.iter().flatten().all(|c| c.is_finite()) {
                return Err(StlError::Invalid(format!("triangle {k} has a non-finite vertex")));
            }
            let n = normal(&t);
            let _ = writeln!(s, "  facet normal {:.9e} {:.9e} {:.9e}\n    outer loop", n[0], n[1], n[2]);
            for v in &t {
                let _ = writeln!(s, "      vertex {:.9e} {:.9e} {:.9e}", v[0], v[1], v[2]);
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        let _ = writeln!(s, "endsolid {name}");
        out.write_all(s.as_bytes())?;
        Ok(())
    }

    /// Write binary STL (float32, little-endian) with coordinates multiplied by `scale`.
    /// Loses precision beyond ~7 digits: prefer ASCII for LIGGGHTS.
    pub fn write_binary(&self, scale: f64, out: &mut impl Write) -> Result<(), StlError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(StlError::Invalid(format!("scale {scale} must be finite and > 0")));
        }
        let count = u32::try_from(self.triangles.len()).map_err(|_| StlError::Invalid("too many triangles".into()))?;
        let mut buf = Vec::with_capacity(84 + 50 * self.triangles.len());
        let mut header = [b' '; 80];
        for (h, b) in header.iter_mut().zip(self.name.bytes().take(80)) {
            *h = b;
        }
        buf.extend_from_slice(&header);
        buf.extend_from_slice(&count.to_le_bytes());
        for t in &self.triangles {
            let t: Triangle = t.map(|v| v.map(|c| c * scale));
            for c in normal(&t).iter().chain(t.iter().flatten()) {
                buf.extend_from_slice(&(*c as f32).to_le_bytes());
            }
            buf.extend_from_slice(&[0, 0]);
        }
        out.write_all(&buf)?;
        Ok(())
    }
}

/// Read an STL file, ASCII or binary (binary when the size is exactly 84 + 50 n for the
/// triangle count n in the header, since binary headers may also start with `solid`).
pub fn read_stl(path: impl AsRef<Path>) -> Result<StlMesh, StlError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path)?;
    parse_stl(&bytes, &path.display().to_string())
}

/// Parse STL bytes, detecting ASCII or binary.
pub fn parse_stl(bytes: &[u8], file: &str) -> Result<StlMesh, StlError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        if 84 + 50 * n == bytes.len() as u64 {
            return parse_binary(bytes, file);
        }
    }
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    if bytes[start..].starts_with(b"solid") {
        let text = std::str::from_utf8(bytes).map_err(|e| StlError::Binary {
            file: file.to_string(),
            message: format!(
                "starts with `solid` but is not text (byte {}) nor a binary STL of matching size",
                e.valid_up_to()
            ),
        })?;
        return parse_ascii(text, file);
    }
    parse_binary(bytes, file)
}

/// Parse a binary STL.
pub fn parse_binary(bytes: &[u8], file: &str) -> Result<StlMesh, StlError> {
    let err = |message: String| StlError::Binary { file: file.to_string(), message };
    if bytes.len() < 84 {
        return Err(err(format!("{} bytes: a binary STL has at least 84 (80-byte header and a count)", bytes.len())));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    let expected = 84u64 + 50 * n as u64;
    if expected != bytes.len() as u64 {
        return Err(err(format!(
            "the header says {n} triangles ({expected} bytes), the file has {} bytes",
            bytes.len()
        )));
    }
    let f = |o: usize| f64::from(f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]));
    let mut triangles = Vec::with_capacity(n);
    for k in 0..n {
        let o = 84 + 50 * k + 12;
        let mut t = [[0.0; 3]; 3];
        for (v, vert) in t.iter_mut().enumerate() {
            for (c, x) in vert.iter_mut().enumerate() {
                *x = f(o + 12 * v + 4 * c);
            }
        }
        triangles.push(t);
    }
    let name = String::from_utf8_lossy(&bytes[..80]).trim_matches(|c: char| c == '\0' || c.is_whitespace()).to_string();
    Ok(StlMesh { name, triangles })
}

/// Parse an ASCII STL (one or more `solid ... endsolid` blocks, concatenated). The stored
/// normals are ignored; [`normal`] recomputes them.
pub fn parse_ascii(text: &str, file: &str) -> Result<StlMesh, StlError> {
    let err = |line: usize, message: String| StlError::Syntax { file: file.to_string(), line, message };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let mut next = |what: &str| -> Result<(usize, &str), StlError> {
        lines.next().ok_or_else(|| err(text.lines().count() + 1, format!("unexpected end of file: expected {what}")))
    };
    let (mut n, mut l) = next("`solid <name>`")?;
    if !(l == "solid" || l.starts_with("solid ")) {
        return Err(err(n, format!("expected `solid <name>`, found `{l}`")));
    }
    let name = l["solid".len()..].trim().to_string();
    let mut triangles = Vec::new();
    loop {
        (n, l) = next("`facet normal` or `endsolid`")?;
        if l == "endsolid" || l.starts_with("endsolid ") {
            // Another solid may follow (OpenFOAM writes one per patch).
            match next("") {
                Err(_) => break,
                Ok((m, s)) if s == "solid" || s.starts_with("solid ") => {
                    let _ = m;
                    continue;
                }
                Ok((m, s)) => return Err(err(m, format!("expected `solid` or the end of the file, found `{s}`"))),
            }
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() != 5 || w[0] != "facet" || w[1] != "normal" {
            return Err(err(n, format!("expected `facet normal nx ny nz`, found `{l}`")));
        }
        (n, l) = next("`outer loop`")?;
        if l.split_whitespace().collect::<Vec<_>>() != ["outer", "loop"] {
            return Err(err(n, format!("expected `outer loop`, found `{l}`")));
        }
        let mut t = [[0.0; 3]; 3];
        for v in t.iter_mut() {
            (n, l) = next("`vertex x y z`")?;
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() != 4 || w[0] != "vertex" {
                return Err(err(n, format!("expected `vertex x y z`, found `{l}`")));
            }
            for (c, s) in v.iter_mut().zip(&w[1..]) {
                *c = s.parse::<f64>().map_err(|_| err(n, format!("vertex coordinate `{s}` is not a number")))?;
            }
        }
        (n, l) = next("`endloop`")?;
        if l != "endloop" {
            return Err(err(n, format!("expected `endloop` after three vertices, found `{l}`")));
        }
        (n, l) = next("`endfacet`")?;
        if l != "endfacet" {
            return Err(err(n, format!("expected `endfacet`, found `{l}`")));
        }
        triangles.push(t);
    }
    Ok(StlMesh { name, triangles })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> StlMesh {
        StlMesh {
            name: "blade".into(),
            triangles: vec![
                [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                [[1.0 / 3.0, 2.0 / 7.0, 5.5], [-12.25, 0.125, 1e-3], [3.0, -2.0, 700.0]],
            ],
        }
    }

    #[test]
    fn normal_is_right_handed_unit() {
        assert_eq!(normal(&mesh().triangles[0]), [0.0, 0.0, 1.0]);
        assert_eq!(normal(&[[0.0; 3]; 3]), [0.0; 3]);
    }

    #[test]
    fn ascii_round_trip_with_scale() {
        let m = mesh();
        let mut buf = Vec::new();
        m.write_ascii(1e-6, &mut buf).expect("write");
        let text = String::from_utf8(buf).expect("utf8");
        assert!(text.contains("facet normal 0.000000000e0 0.000000000e0 1.000000000e0"), "{text}");
        let back = parse_stl(text.as_bytes(), "a").expect("read");
        assert_eq!(back.name, "blade");
        for (a, b) in back.triangles.iter().flatten().flatten().zip(m.triangles.iter().flatten().flatten()) {
            assert!((a / 1e-6 - b).abs() <= 1e-9 * b.abs().max(1e-300), "{a} vs {b}");
        }
    }

    #[test]
    fn binary_round_trip_is_float32() {
        let m = mesh();
        let mut buf = Vec::new();
        m.write_binary(1.0, &mut buf).expect("write");
        assert_eq!(buf.len(), 84 + 50 * 2);
        let back = parse_stl(&buf, "b").expect("read");
        for (a, b) in back.triangles.iter().flatten().flatten().zip(m.triangles.iter().flatten().flatten()) {
            assert_eq!(*a, f64::from(*b as f32));
        }
        assert!(parse_stl(&buf[..buf.len() - 1], "b").is_err());
    }

    #[test]
    fn ascii_errors_have_line_numbers() {
        let t = "solid s\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 one 0\n";
        match parse_ascii(t, "x.stl") {
            Err(StlError::Syntax { line: 6, message, .. }) => assert!(message.contains("`one`")),
            other => panic!("{other:?}"),
        }
        let t = "solid s\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n";
        assert!(parse_ascii(t, "x").unwrap_err().to_string().contains("end of file"));
        assert!(parse_stl(b"", "e").is_err());
    }
}
