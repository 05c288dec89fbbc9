//! LIGGGHTS / LAMMPS `dump custom` text files.
//!
//! A file holds one or more snapshots, each
//!
//! ```text
//! ITEM: TIMESTEP
//! 40000
//! ITEM: NUMBER OF ATOMS
//! 20
//! ITEM: BOX BOUNDS pp pp fm
//! 0 0.01
//! 0 0.008
//! 0 0.01
//! ITEM: ATOMS id type x y z radius vx vy vz
//! 1 1 1.000000000e-03 1.000000000e-03 4.474406281e-04 4.475929254e-04 0 0 4.3e-15
//! ...
//! ```
//!
//! The columns come in any order (`dump custom d all custom N f vz radius z id ...`), the rows
//! in any order (without `dump_modify sort id`, or from several MPI ranks). A triclinic box is
//! written as `ITEM: BOX BOUNDS xy xz yz pp pp fm` with three numbers per line: the bounding
//! box of the tilted cell and the tilt factors; [`DumpSnapshot::box_bounds`] holds the cell
//! itself (`xlo xhi` etc.), converted back as LAMMPS's `read_dump` does.
//!
//! The parser is line oriented (so errors carry the line number) and reads each line with
//! `nom` combinators.

use nom::bytes::complete::tag;
use nom::character::complete::{space0, space1};
use nom::combinator::rest;
use nom::sequence::preceded;
use nom::{IResult, Parser};
use std::path::Path;

/// One snapshot of a `dump custom` file.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpSnapshot {
    /// The `ITEM: TIMESTEP` value.
    pub timestep: u64,
    /// `[[xlo, xhi], [ylo, yhi], [zlo, zhi]]` of the simulation cell, m (for a triclinic box the
    /// cell, not the bounding box the file stores).
    pub box_bounds: [[f64; 2]; 3],
    /// Tilt factors `[xy, xz, yz]` of a triclinic box; `None` for an orthogonal one.
    pub tilt: Option<[f64; 3]>,
    /// The boundary flags after `BOX BOUNDS`, e.g. `["pp", "pp", "fm"]` (empty in old files).
    pub boundary_flags: Vec<String>,
    /// Column names after `ITEM: ATOMS`, in file order.
    pub columns: Vec<String>,
    /// One row per atom, values in `columns` order, in file order.
    pub rows: Vec<Vec<f64>>,
}

/// One particle read from a snapshot, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpParticle {
    /// Atom id (`id` column).
    pub id: u64,
    /// Atom type (`type` column, 1 when absent).
    pub kind: u32,
    /// Centre, m (from `x y z`, `xu yu zu` or the scaled `xs ys zs`).
    pub centre: [f64; 3],
    /// Radius, m (`radius`, or half of `diameter`).
    pub radius: f64,
    /// Velocity, m/s (`vx vy vz`, 0 when absent).
    pub velocity: [f64; 3],
}

/// Why a dump file or snapshot could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DumpError {
    /// The file could not be opened or read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The path as given.
        file: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text does not follow the dump format.
    #[error("{file}:{line}: {message}")]
    Syntax {
        /// File label (path or the label given to [`parse_dump`]).
        file: String,
        /// 1-based line number (the line after the last one for an unexpected end of file).
        line: usize,
        /// What was expected and what was found.
        message: String,
    },
    /// A snapshot parsed but cannot be turned into particles.
    #[error("snapshot at timestep {timestep}: {message}")]
    Particles {
        /// The snapshot's timestep.
        timestep: u64,
        /// What is missing or invalid (names the row, 1-based within the snapshot).
        message: String,
    },
}

impl DumpSnapshot {
    /// Index of the column named `name` (exact, case-sensitive), if present.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of column `name`, one per row, if the column is present.
    pub fn column_values(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.column(name)?;
        Some(self.rows.iter().map(|r| r.get(i).copied().unwrap_or(f64::NAN)).collect())
    }

    /// Map scaled (fractional) coordinates to a position: `x = xlo + xs lx + ys xy + zs xz`,
    /// `y = ylo + ys ly + zs yz`, `z = zlo + zs lz`.
    pub fn unscale(&self, s: [f64; 3]) -> [f64; 3] {
        let b = &self.box_bounds;
        let [xy, xz, yz] = self.tilt.unwrap_or([0.0; 3]);
        let l = [b[0][1] - b[0][0], b[1][1] - b[1][0], b[2][1] - b[2][0]];
        [b[0][0] + s[0] * l[0] + s[1] * xy + s[2] * xz, b[1][0] + s[1] * l[1] + s[2] * yz, b[2][0] + s[2] * l[2]]
    }

    /// The particles of this snapshot, sorted by id.
    ///
    /// Needs `id`, a position (`x y z`, else `xu yu zu`, else scaled `xs ys zs`) and `radius` or
    /// `diameter`; `type` defaults to 1 and `vx vy vz` to 0. Ids must be unique positive
    /// integers, types non-negative integers, centres finite and radii finite and positive.
    pub fn particles(&self) -> Result<Vec<DumpParticle>, DumpError> {
        let err = |message: String| DumpError::Particles { timestep: self.timestep, message };
        let id =
            self.column("id").ok_or_else(|| err(format!("no `id` column (columns: {})", self.columns.join(" "))))?;
        let kind = self.column("type");
        let pos = [["x", "y", "z"], ["xu", "yu", "zu"], ["xs", "ys", "zs"]]
            .iter()
            .enumerate()
            .find_map(|(k, names)| {
                let idx: Option<Vec<usize>> = names.iter().map(|n| self.column(n)).collect();
                idx.map(|v| (k == 2, [v[0], v[1], v[2]]))
            })
            .ok_or_else(|| {
                err(format!(
                    "no position columns `x y z`, `xu yu zu` or `xs ys zs` (columns: {})",
                    self.columns.join(" ")
                ))
            })?;
        let (size, size_factor) = match (self.column("radius"), self.column("diameter")) {
            (Some(r), _) => (r, 1.0),
            (None, Some(d)) => (d, 0.5),
            (None, None) => {
                return Err(err(format!("no `radius` or `diameter` column (columns: {})", self.columns.join(" "))))
            }
        };
        let vel = [self.column("vx"), self.column("vy"), self.column("vz")];
        let mut out = Vec::with_capacity(self.rows.len());
        for (r, row) in self.rows.iter().enumerate() {
            let at = |i: usize| -> Result<f64, DumpError> {
                row.get(i)
                    .copied()
                    .ok_or_else(|| err(format!("row {} has {} values, column {} is missing", r + 1, row.len(), i + 1)))
            };
            let idv = at(id)?;
            if !(idv.is_finite() && idv >= 1.0 && idv.fract() == 0.0 && idv < 2f64.powi(53)) {
                return Err(err(format!("row {}: id {idv} is not a positive integer", r + 1)));
            }
            let kindv = match kind {
                Some(k) => {
                    let t = at(k)?;
                    if !(t.is_finite() && t >= 0.0 && t.fract() == 0.0 && t <= f64::from(u32::MAX)) {
                        return Err(err(format!("row {}: type {t} is not a non-negative integer", r + 1)));
                    }
                    t as u32
                }
                None => 1,
            };
            let raw = [at(pos.1[0])?, at(pos.1[1])?, at(pos.1[2])?];
            let centre = if pos.0 { self.unscale(raw) } else { raw };
            if !centre.iter().all(|c| c.is_finite()) {
                return Err(err(format!("row {} (id {idv}): centre {centre:?} is not finite", r + 1)));
            }
            let radius = at(size)? * size_factor;
            if !(radius.is_finite() && radius > 0.0) {
                return Err(err(format!("row {} (id {idv}): radius {radius} must be finite and > 0", r + 1)));
            }
            let mut velocity = [0.0; 3];
            for (a, c) in vel.iter().enumerate() {
                if let Some(c) = c {
                    velocity[a] = at(*c)?;
                }
            }
            out.push(DumpParticle { id: idv as u64, kind: kindv, centre, radius, velocity });
        }
        out.sort_by_key(|p| p.id);
        if let Some(w) = out.windows(2).find(|w| w[0].id == w[1].id) {
            return Err(err(format!("id {} appears more than once", w[0].id)));
        }
        Ok(out)
    }
}

/// Read every snapshot of a dump file.
pub fn read_dump(path: impl AsRef<Path>) -> Result<Vec<DumpSnapshot>, DumpError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| DumpError::Io { file: file.clone(), source })?;
    parse_dump(&text, &file)
}

/// Read the last snapshot of a dump file (the whole file is checked).
pub fn last_snapshot(path: impl AsRef<Path>) -> Result<DumpSnapshot, DumpError> {
    let path = path.as_ref();
    let mut all = read_dump(path)?;
    // parse_dump never returns an empty list, but stay total.
    all.pop().ok_or_else(|| DumpError::Syntax {
        file: path.display().to_string(),
        line: 1,
        message: "no snapshot in file".into(),
    })
}

/// An `ITEM:` line: the words after `ITEM:`.
fn item_line(input: &str) -> IResult<&str, &str> {
    preceded((space0, tag("ITEM:"), space0), rest).parse(input)
}

/// `BOX BOUNDS` followed by optional `xy xz yz` and boundary flags.
fn box_item(input: &str) -> IResult<&str, &str> {
    preceded((tag("BOX"), space1, tag("BOUNDS")), rest).parse(input)
}

/// `ATOMS` followed by the column names.
fn atoms_item(input: &str) -> IResult<&str, &str> {
    preceded(tag("ATOMS"), rest).parse(input)
}

/// The lines of the text with their 1-based numbers, and the number a missing line would have.
struct Lines<'a> {
    lines: Vec<&'a str>,
    next: usize,
    file: &'a str,
}

impl<'a> Lines<'a> {
    fn error(&self, line: usize, message: impl Into<String>) -> DumpError {
        DumpError::Syntax { file: self.file.to_string(), line, message: message.into() }
    }

    /// The next line and its number, or an end-of-file error saying what was expected.
    fn take(&mut self, expected: &str) -> Result<(usize, &'a str), DumpError> {
        match self.lines.get(self.next) {
            Some(l) => {
                self.next += 1;
                Ok((self.next, l))
            }
            None => Err(self.error(self.next + 1, format!("unexpected end of file: expected {expected}"))),
        }
    }

    fn peek(&self) -> Option<&'a str> {
        self.lines.get(self.next).copied()
    }

    /// Skip blank lines; true when only blank lines were left.
    fn at_end(&mut self) -> bool {
        while self.peek().is_some_and(|l| l.trim().is_empty()) {
            self.next += 1;
        }
        self.peek().is_none()
    }

    /// The next line, which must be `ITEM: <what>...`; returns the words after `ITEM:`.
    fn item(&mut self, what: &str) -> Result<(usize, &'a str), DumpError> {
        let (n, l) = self.take(&format!("`ITEM: {what}`"))?;
        match item_line(l) {
            Ok((_, words)) => Ok((n, words.trim())),
            Err(_) => Err(self.error(n, format!("expected `ITEM: {what}`, found `{}`", clip(l)))),
        }
    }

    /// The next line as a single unsigned integer.
    fn integer(&mut self, what: &str) -> Result<u64, DumpError> {
        let (n, l) = self.take(what)?;
        let t = l.trim();
        t.parse::<u64>()
            .map_err(|_| self.error(n, format!("expected {what} (a non-negative integer), found `{}`", clip(t))))
    }

    /// The next line as `count` numbers.
    fn numbers(&mut self, what: &str, count: usize) -> Result<(usize, Vec<f64>), DumpError> {
        let (n, l) = self.take(what)?;
        if l.trim_start().starts_with("ITEM:") {
            return Err(self.error(n, format!("expected {what}, found `{}`", clip(l))));
        }
        let v = numbers(l).map_err(|w| self.error(n, format!("expected {what}: `{}` is not a number", clip(w))))?;
        if v.len() != count {
            return Err(self.error(n, format!("expected {what}: {count} numbers, found {}", v.len())));
        }
        Ok((n, v))
    }
}

/// All whitespace-separated words of a line as numbers, or the first word that is not one.
fn numbers(line: &str) -> Result<Vec<f64>, &str> {
    line.split_whitespace().map(|w| w.parse::<f64>().map_err(|_| w)).collect()
}

/// At most 60 characters of a line for an error message.
fn clip(s: &str) -> String {
    let t = s.trim();
    match t.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &t[..i]),
        None => t.to_string(),
    }
}

/// Parse the text of a dump file; `file` labels errors. At least one snapshot is required.
pub fn parse_dump(text: &str, file: &str) -> Result<Vec<DumpSnapshot>, DumpError> {
    let mut lines = Lines { lines: text.lines().collect(), next: 0, file };
    if lines.at_end() {
        return Err(lines.error(1, "empty file: expected `ITEM: TIMESTEP`"));
    }
    let mut out = Vec::new();
    while !lines.at_end() {
        out.push(snapshot(&mut lines)?);
    }
    Ok(out)
}

fn snapshot(lines: &mut Lines<'_>) -> Result<DumpSnapshot, DumpError> {
    let (n, w) = lines.item("TIMESTEP")?;
    if w != "TIMESTEP" {
        return Err(lines.error(n, format!("expected `ITEM: TIMESTEP`, found `ITEM: {}`", clip(w))));
    }
    let timestep = lines.integer("the timestep")?;
    // Newer LAMMPS may add `ITEM: UNITS` / `ITEM: TIME` (dump_modify units/time yes).
    let (mut n, mut w) = lines.item("NUMBER OF ATOMS")?;
    while w == "UNITS" || w == "TIME" {
        lines.take(&format!("the {w} value"))?;
        (n, w) = lines.item("NUMBER OF ATOMS")?;
    }
    if w != "NUMBER OF ATOMS" {
        return Err(lines.error(n, format!("expected `ITEM: NUMBER OF ATOMS`, found `ITEM: {}`", clip(w))));
    }
    let count = lines.integer("the number of atoms")?;
    let (n, w) = lines.item("BOX BOUNDS")?;
    let Ok((_, flags)) = box_item(w) else {
        return Err(lines.error(n, format!("expected `ITEM: BOX BOUNDS`, found `ITEM: {}`", clip(w))));
    };
    let mut words: Vec<&str> = flags.split_whitespace().collect();
    let triclinic = words.len() >= 3 && words[..3] == ["xy", "xz", "yz"];
    if triclinic {
        words.drain(..3);
    }
    let boundary_flags: Vec<String> = words.iter().map(|s| s.to_string()).collect();
    let per_line = if triclinic { 3 } else { 2 };
    let mut raw = [[0.0; 3]; 3];
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let what = if triclinic {
            format!("the {axis} bounds `{axis}lo_bound {axis}hi_bound tilt`")
        } else {
            format!("the {axis} bounds `{axis}lo {axis}hi`")
        };
        let (_, v) = lines.numbers(&what, per_line)?;
        raw[a][..per_line].copy_from_slice(&v);
    }
    let (box_bounds, tilt) = if triclinic {
        let (xy, xz, yz) = (raw[0][2], raw[1][2], raw[2][2]);
        let xlo = raw[0][0] - 0f64.min(xy).min(xz).min(xy + xz);
        let xhi = raw[0][1] - 0f64.max(xy).max(xz).max(xy + xz);
        let ylo = raw[1][0] - 0f64.min(yz);
        let yhi = raw[1][1] - 0f64.max(yz);
        ([[xlo, xhi], [ylo, yhi], [raw[2][0], raw[2][1]]], Some([xy, xz, yz]))
    } else {
        ([[raw[0][0], raw[0][1]], [raw[1][0], raw[1][1]], [raw[2][0], raw[2][1]]], None)
    };
    let (n, w) = lines.item("ATOMS")?;
    let Ok((_, cols)) = atoms_item(w) else {
        return Err(lines.error(n, format!("expected `ITEM: ATOMS <columns>`, found `ITEM: {}`", clip(w))));
    };
    let columns: Vec<String> = cols.split_whitespace().map(str::to_string).collect();
    if columns.is_empty() {
        return Err(lines.error(n, "`ITEM: ATOMS` names no columns"));
    }
    for (i, c) in columns.iter().enumerate() {
        if columns[..i].contains(c) {
            return Err(lines.error(n, format!("column `{c}` appears twice")));
        }
    }
    let mut rows = Vec::with_capacity(usize::try_from(count).unwrap_or(0).min(1 << 24));
    for r in 0..count {
        let Some(l) = lines.peek() else {
            return Err(lines.error(
                lines.next + 1,
                format!(
                    "truncated snapshot (timestep {timestep}): NUMBER OF ATOMS says {count}, file ends after {r} rows"
                ),
            ));
        };
        if l.trim_start().starts_with("ITEM:") {
            return Err(lines.error(
                lines.next + 1,
                format!("NUMBER OF ATOMS says {count} (timestep {timestep}), found {r} rows before `{}`", clip(l)),
            ));
        }
        let what = format!("atom row {} of {count} with {} values", r + 1, columns.len());
        let last = lines.next + 1 == lines.lines.len();
        let (_, v) = lines.numbers(&what, columns.len()).map_err(|e| match e {
            DumpError::Syntax { file, line, message } if last => DumpError::Syntax {
                file,
                line,
                message: format!("{message} (last line of the file: truncated snapshot?)"),
            },
            e => e,
        })?;
        rows.push(v);
    }
    // After the rows only the next snapshot (or the end) may follow.
    while lines.peek().is_some_and(|l| l.trim().is_empty()) {
        lines.next += 1;
    }
    if let Some(l) = lines.peek() {
        if !l.trim_start().starts_with("ITEM:") {
            return Err(lines.error(
                lines.next + 1,
                format!("more atom rows than NUMBER OF ATOMS ({count}, timestep {timestep}): `{}`", clip(l)),
            ));
        }
    }
    Ok(DumpSnapshot { timestep, box_bounds, tilt, boundary_flags, columns, rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp fm\n0 1\n0 2\n0 3\n\
ITEM: ATOMS z id radius x y\n0.3 2 0.05 0.1 0.2\n0.6 1 0.1 0.4 0.5\n\
ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp fm\n0 1\n0 2\n0 3\nITEM: ATOMS id x y z diameter vz\n7 1 1 1 0.5 -2\n";

    fn syntax_line(e: DumpError) -> (usize, String) {
        match e {
            DumpError::Syntax { line, message, .. } => (line, message),
            other => panic!("expected a syntax error, got {other}"),
        }
    }

    #[test]
    fn two_snapshots_any_order() {
        let s = parse_dump(TWO, "t").expect("parses");
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].boundary_flags, ["pp", "pp", "fm"]);
        assert_eq!(s[0].column("radius"), Some(2));
        let p = s[0].particles().expect("particles");
        assert_eq!(p[0], DumpParticle { id: 1, kind: 1, centre: [0.4, 0.5, 0.6], radius: 0.1, velocity: [0.0; 3] });
        assert_eq!(p[1].id, 2);
        let q = s[1].particles().expect("particles");
        assert_eq!((q[0].radius, q[0].velocity, s[1].timestep), (0.25, [0.0, 0.0, -2.0], 100));
    }

    #[test]
    fn triclinic_box_and_scaled_coordinates() {
        // Written by LIGGGHTS 3.8.0 for `region prism 0 0.01 0 0.008 0 0.01 0.002 0 0`.
        let t = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp fm\n0 0.012 0.002\n\
0 0.008 0\n0 0.01 0\nITEM: ATOMS id type xs ys zs radius\n1 1 0.4 0.5 0.5 0.0005\n";
        let s = parse_dump(t, "tri").expect("parses");
        assert_eq!(s[0].box_bounds, [[0.0, 0.01], [0.0, 0.008], [0.0, 0.01]]);
        assert_eq!(s[0].tilt, Some([0.002, 0.0, 0.0]));
        let p = s[0].particles().expect("particles");
        for (a, b) in p[0].centre.iter().zip([0.005, 0.004, 0.005]) {
            assert!((a - b).abs() < 1e-15, "{:?}", p[0].centre);
        }
    }

    #[test]
    fn errors_name_line_and_expectation() {
        let (l, m) = syntax_line(parse_dump("", "e").unwrap_err());
        assert_eq!(l, 1);
        assert!(m.contains("empty"));
        let bad = TWO.replace("0.6 1 0.1 0.4 0.5", "0.6 1 0.1 0.4");
        let (l, m) = syntax_line(parse_dump(&bad, "e").unwrap_err());
        assert_eq!(l, 11);
        assert!(m.contains("5 numbers, found 4"), "{m}");
        let bad = TWO.replace("0.6 1 0.1 0.4 0.5", "0.6 1 abc 0.4 0.5");
        let (l, m) = syntax_line(parse_dump(&bad, "e").unwrap_err());
        assert_eq!(l, 11);
        assert!(m.contains("`abc` is not a number"), "{m}");
        let bad = TWO.replacen("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\n3", 1);
        let (l, m) = syntax_line(parse_dump(&bad, "e").unwrap_err());
        assert_eq!(l, 12);
        assert!(m.contains("found 2 rows"), "{m}");
        let bad = TWO.replacen("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\n1", 1);
        let (l, m) = syntax_line(parse_dump(&bad, "e").unwrap_err());
        assert_eq!(l, 11);
        assert!(m.contains("more atom rows"), "{m}");
        let truncated = &TWO[..TWO.len() - 10];
        let (_, m) = syntax_line(parse_dump(truncated, "e").unwrap_err());
        assert!(m.contains("6 numbers, found 3") && m.contains("truncated"), "{m}");
        let cut = TWO.trim_end_matches("7 1 1 1 0.5 -2\n");
        let (l, m) = syntax_line(parse_dump(cut, "e").unwrap_err());
        assert_eq!(l, 21);
        assert!(m.contains("truncated"), "{m}");
    }

    #[test]
    fn missing_columns_are_named() {
        let s = parse_dump(&TWO.replace("z id radius", "z id r"), "m").expect("parses");
        let e = s[0].particles().unwrap_err().to_string();
        assert!(e.contains("`radius` or `diameter`"), "{e}");
        let s = parse_dump(&TWO.replace("z id radius", "z ident radius"), "m").expect("parses");
        assert!(s[0].particles().unwrap_err().to_string().contains("no `id`"));
        let s = parse_dump(&TWO.replace("z id radius x y", "q id radius x y"), "m").expect("parses");
        assert!(s[0].particles().unwrap_err().to_string().contains("position"));
    }
}
