//! LAMMPS / LIGGGHTS `read_data` files for `atom_style granular`.
//!
//! The `Atoms` line order for `atom_style granular` in LIGGGHTS 3.8.0 is
//!
//! ```text
//! atom-ID atom-type diameter density x y z
//! ```
//!
//! (verified by reading a written file with LIGGGHTS and dumping `id type x y z radius mass`
//! back: radius = diameter / 2 and mass = density * pi d^3 / 6). Values are written with
//! `{:.17e}`, so they read back bit for bit.
//!
//! ```text
//! LIGGGHTS data file written by slmsim
//!
//! 20 atoms
//! 2 atom types
//!
//! 0.00000000000000000e0 1.00000000000000002e-2 xlo xhi
//! ...
//!
//! Atoms
//!
//! 1 1 8.95185850807577508e-4 2.50000000000000000e3 1.00000000000000002e-3 ...
//! ```

use std::io::Write;
use std::path::Path;

/// One granular atom.
#[derive(Debug, Clone, PartialEq)]
pub struct DataParticle {
    /// Atom id, >= 1, unique.
    pub id: u64,
    /// Atom type, 1..=`atom_types`.
    pub kind: u32,
    /// Centre, m.
    pub centre: [f64; 3],
    /// Radius, m (the file stores the diameter).
    pub radius: f64,
    /// Density, kg/m^3.
    pub density: f64,
}

/// The contents of a granular data file.
#[derive(Debug, Clone, PartialEq)]
pub struct DataFile {
    /// First line (a comment LIGGGHTS skips); one line, no newline.
    pub title: String,
    /// `[[xlo, xhi], [ylo, yhi], [zlo, zhi]]`, m.
    pub box_bounds: [[f64; 2]; 3],
    /// Number of atom types (`T atom types`).
    pub atom_types: u32,
    /// The atoms, written in this order.
    pub particles: Vec<DataParticle>,
}

/// Why a data file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The data cannot be written as a valid file.
    #[error("invalid data file contents: {0}")]
    Invalid(String),
    /// The text does not follow the format.
    #[error("{file}:{line}: {message}")]
    Syntax {
        /// File label.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What was expected and what was found.
        message: String,
    },
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl DataFile {
    /// Check what LIGGGHTS would reject or silently drop: ids unique and >= 1, types in
    /// 1..=`atom_types`, positive finite radii and densities, and every centre inside
    /// `lo <= c < hi` (atoms outside a non-periodic box are not assigned to any rank).
    pub fn validate(&self) -> Result<(), DataError> {
        let bad = |m: String| Err(DataError::Invalid(m));
        if self.title.contains('\n') {
            return bad("the title must be one line".into());
        }
        if self.atom_types == 0 {
            return bad("atom_types must be >= 1".into());
        }
        for (a, [lo, hi]) in self.box_bounds.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(format!("box axis {a}: bounds {lo} {hi} must be finite with lo < hi"));
            }
        }
        let mut ids: Vec<u64> = self.particles.iter().map(|p| p.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return bad(format!("atom id {} appears twice", w[0]));
        }
        for p in &self.particles {
            if p.id == 0 {
                return bad("atom ids must be >= 1".into());
            }
            if p.kind == 0 || p.kind > self.atom_types {
                return bad(format!("atom {}: type {} outside 1..={}", p.id, p.kind, self.atom_types));
            }
            if !(p.radius.is_finite() && p.radius > 0.0) {
                return bad(format!("atom {}: radius {} must be finite and > 0", p.id, p.radius));
            }
            if !(p.density.is_finite() && p.density > 0.0) {
                return bad(format!("atom {}: density {} must be finite and > 0", p.id, p.density));
            }
            for (a, c) in p.centre.iter().enumerate() {
                let [lo, hi] = self.box_bounds[a];
                if !(c.is_finite() && *c >= lo && *c < hi) {
                    return bad(format!("atom {}: coordinate {a} = {c} outside the box [{lo}, {hi})", p.id));
                }
            }
        }
        Ok(())
    }

    /// Write the file (after [`DataFile::validate`]).
    pub fn write(&self, out: &mut impl Write) -> Result<(), DataError> {
        self.validate()?;
        let mut s = String::with_capacity(128 + 130 * self.particles.len());
        use std::fmt::Write as _;
        let title = if self.title.is_empty() { "LIGGGHTS data file written by slmsim" } else { &self.title };
        let _ = write!(s, "{title}\n\n{} atoms\n{} atom types\n\n", self.particles.len(), self.atom_types);
        for (a, axis) in ["x", "y", "z"].iter().enumerate() {
            let [lo, hi] = self.box_bounds[a];
            let _ = writeln!(s, "{lo:.17e} {hi:.17e} {axis}lo {axis}hi");
        }
        s.push_str("\nAtoms\n\n");
        for p in &self.particles {
            let [x, y, z] = p.centre;
            let _ = writeln!(
                s,
                "{} {} {:.17e} {:.17e} {x:.17e} {y:.17e} {z:.17e}",
                p.id,
                p.kind,
                2.0 * p.radius,
                p.density
            );
        }
        out.write_all(s.as_bytes())?;
        Ok(())
    }

    /// Write the file to `path`.
    pub fn write_file(&self, path: impl AsRef<Path>) -> Result<(), DataError> {
        let mut buf = Vec::new();
        self.write(&mut buf)?;
        std::fs::write(path, buf)?;
        Ok(())
    }
}

/// Read a granular data file from disk.
pub fn read_data(path: impl AsRef<Path>) -> Result<DataFile, DataError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path)?;
    parse_data(&text, &path.display().to_string())
}

/// Parse a granular data file (the subset LIGGGHTS needs: `atoms`, `atom types`, the three
/// box lines, and the `Atoms` section with 7 values, or 10 with image flags, per line).
/// Other header lines (`xy xz yz`, `bonds`, ...) are errors; sections after `Atoms` are ignored.
/// `#` starts a comment.
pub fn parse_data(text: &str, file: &str) -> Result<DataFile, DataError> {
    let err = |line: usize, message: String| DataError::Syntax { file: file.to_string(), line, message };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let title = lines.next().map(|(_, l)| l.trim().to_string()).ok_or_else(|| err(1, "empty file".into()))?;
    let (mut atoms, mut types) = (None, None);
    let mut bounds: [Option<[f64; 2]>; 3] = [None; 3];
    let mut section_line = None;
    for (n, raw) in lines.by_ref() {
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w[0] == "Atoms" {
            section_line = Some(n);
            break;
        }
        let int = |s: &str| s.parse::<u64>().map_err(|_| err(n, format!("expected an integer, found `{s}`")));
        let num = |s: &str| s.parse::<f64>().map_err(|_| err(n, format!("expected a number, found `{s}`")));
        match &w[1..] {
            ["atoms"] => atoms = Some(int(w[0])?),
            ["atom", "types"] => {
                types = Some(u32::try_from(int(w[0])?).map_err(|_| err(n, "too many atom types".into()))?)
            }
            [hi, lo_name, hi_name] if lo_name.len() == 3 && lo_name.ends_with("lo") && hi_name.ends_with("hi") => {
                let a = match *lo_name {
                    "xlo" => 0,
                    "ylo" => 1,
                    "zlo" => 2,
                    _ => return Err(err(n, format!("unknown header line `{l}`"))),
                };
                bounds[a] = Some([num(w[0])?, num(hi)?]);
            }
            _ => {
                return Err(err(
                    n,
                    format!("unsupported header line `{l}` (expected atoms, atom types, box bounds or Atoms)"),
                ))
            }
        }
    }
    let section_line = section_line.ok_or_else(|| err(text.lines().count() + 1, "no `Atoms` section".into()))?;
    let atoms = atoms.ok_or_else(|| err(section_line, "the header has no `N atoms` line".into()))?;
    let atom_types = types.ok_or_else(|| err(section_line, "the header has no `T atom types` line".into()))?;
    let mut box_bounds = [[0.0; 2]; 3];
    for (a, b) in bounds.iter().enumerate() {
        box_bounds[a] =
            b.ok_or_else(|| err(section_line, format!("the header has no `{0}lo {0}hi` line", ["x", "y", "z"][a])))?;
    }
    let mut particles = Vec::new();
    let mut last = section_line;
    for (n, raw) in lines {
        last = n;
        if particles.len() as u64 == atoms {
            break;
        }
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() != 7 && w.len() != 10 {
            return Err(err(
                n,
                format!("expected `id type diameter density x y z` (7 values), found {} values", w.len()),
            ));
        }
        let id = w[0].parse::<u64>().map_err(|_| err(n, format!("atom id `{}` is not an integer", w[0])))?;
        let kind = w[1].parse::<u32>().map_err(|_| err(n, format!("atom type `{}` is not an integer", w[1])))?;
        let mut v = [0.0; 5];
        for (k, s) in w[2..7].iter().enumerate() {
            v[k] = s.parse::<f64>().map_err(|_| err(n, format!("`{s}` is not a number")))?;
        }
        particles.push(DataParticle { id, kind, centre: [v[2], v[3], v[4]], radius: v[0] / 2.0, density: v[1] });
    }
    if (particles.len() as u64) < atoms {
        return Err(err(last + 1, format!("the header says {atoms} atoms, the Atoms section has {}", particles.len())));
    }
    Ok(DataFile { title, box_bounds, atom_types, particles })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> DataFile {
        DataFile {
            title: String::new(),
            box_bounds: [[0.0, 1e-3], [-1e-4, 2e-4], [0.0, 3e-4]],
            atom_types: 2,
            particles: vec![
                DataParticle { id: 3, kind: 2, centre: [1.0 / 3.0 * 1e-3, 0.0, 1e-4], radius: 8.6e-6, density: 4430.0 },
                DataParticle { id: 1, kind: 1, centre: [1e-9, 1.9e-4, 2.5e-4], radius: 1.0 / 7.0 * 1e-5, density: 1.0 },
            ],
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let d = sample();
        let mut buf = Vec::new();
        d.write(&mut buf).expect("write");
        let text = String::from_utf8(buf).expect("utf8");
        assert!(text.contains("2 atoms\n2 atom types\n"), "{text}");
        let mut back = parse_data(&text, "t").expect("parse");
        back.title = String::new();
        assert_eq!(back, d);
    }

    #[test]
    fn invalid_contents_are_refused() {
        let mut d = sample();
        d.particles[0].kind = 3;
        assert!(d.write(&mut Vec::new()).unwrap_err().to_string().contains("type 3"));
        let mut d = sample();
        d.particles[1].id = 3;
        assert!(d.validate().unwrap_err().to_string().contains("twice"));
        let mut d = sample();
        d.particles[1].centre[2] = 3e-4;
        assert!(d.validate().unwrap_err().to_string().contains("outside the box"));
    }

    #[test]
    fn reader_errors_have_lines() {
        let mut buf = Vec::new();
        sample().write(&mut buf).expect("write");
        let text = String::from_utf8(buf).expect("utf8");
        let short = text.replace("2 atoms", "3 atoms");
        let e = parse_data(&short, "f").unwrap_err().to_string();
        assert!(e.contains("says 3 atoms") && e.starts_with("f:"), "{e}");
        let bad = text.replace("4.43000000000000000e3", "x");
        let e = parse_data(&bad, "f").unwrap_err().to_string();
        assert!(e.starts_with("f:12:") && e.contains("`x`"), "{e}");
    }
}
