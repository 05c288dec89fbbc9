//! OpenFOAM files: a pure reader and writer (no processes).
//!
//! Reads what OpenFOAM v1912 writes and what people write for it:
//! the `FoamFile { ... }` header; dictionaries with nested `{ }`; entries
//! `key value...;` whose values are words, numbers, quoted strings, lists
//! `( )` (counted `3(1 2 3)`, typed `List<scalar> 3(...)`, uniform `3{0}`),
//! vectors `(1 2 3)`, dimension sets `[0 2 -1 0 0 0 0]` (or `[m^2 s^-1]`),
//! `$macro` references (expanded on request by [`FoamFile::expand`]),
//! `#include`-style directives and `#calc`/`#eval`/`#codeStream` values
//! (recorded, never executed), `#{ ... #}` verbatim text, `//` and `/* */`
//! comments, quoted regular-expression keys; the bare lists of polyMesh
//! files; `format binary;` files and gzip-compressed ones.
//!
//! Binary layout (checked against OpenFOAM v1912's own output): the header
//! and every dictionary, word and non-numeric list are text; a list of a
//! contiguous type (labels, scalars, vectors, tensors) is written as its
//! count in text, a newline, `(`, the items as raw bytes with no separator
//! and `)`, e.g. `internalField   nonuniform List<scalar> \n24\n(` + 24 x 8
//! bytes + `);`. The header's `arch "LSB;label=32;scalar=64"` gives the byte
//! order and the label and scalar widths. polyMesh/faces (class
//! `faceCompactList`) is two such label lists, the offsets and the labels.
//! v1912 writes no compressed binary files ("Disabled binary format
//! compression"): `writeCompression on;` gives gzip-compressed *text* files
//! named `*.gz`.
//!
//! Entry points: [`parse_str`], [`parse_bytes`], [`read_file`],
//! [`write_file`], [`write_bytes`], [`write_path`], and for fields
//! [`read_vol_field`], [`parse_vol_field`], [`write_vol_field`].

mod expand;
mod field;
mod items;
mod lex;
mod parse;
mod regex;
mod value;
mod write;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_prop;

pub use field::{parse_vol_field, read_vol_field, write_vol_field, FieldData, VolField};
pub use regex::Regex;
pub use value::{Dict, Dimensions, Entry, EntryValue, Key, Loc, Value};
pub use write::{write_bytes, write_file};

use std::io::Read;
use std::path::{Path, PathBuf};

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FoamError {
    /// The text is not what OpenFOAM reads, at `file:line:col` (1-based,
    /// columns in characters).
    #[error("{}:{line}:{col}: expected {expected}, found {found}", file.display())]
    Syntax {
        /// The file as named by the caller.
        file: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        col: usize,
        /// What should have been there.
        expected: String,
        /// What was there.
        found: String,
    },
    /// The file could not be read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Text or binary lists (the header's `format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `format ascii;`
    Ascii,
    /// `format binary;`
    Binary,
}

/// Byte order and widths of binary items, from the header's `arch`
/// (`"LSB;label=32;scalar=64"`, which is also the default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arch {
    /// `MSB`: most significant byte first.
    pub big_endian: bool,
    /// 4 or 8.
    pub label_bytes: usize,
    /// 4 or 8.
    pub scalar_bytes: usize,
}

impl Default for Arch {
    fn default() -> Arch {
        Arch { big_endian: false, label_bytes: 4, scalar_bytes: 8 }
    }
}

impl Arch {
    /// Read an `arch` string; unknown parts keep the defaults.
    pub fn parse(s: &str) -> Arch {
        let mut a = Arch::default();
        for part in s.split(';').map(str::trim) {
            match part {
                "MSB" => a.big_endian = true,
                "LSB" => a.big_endian = false,
                "label=64" => a.label_bytes = 8,
                "label=32" => a.label_bytes = 4,
                "scalar=32" => a.scalar_bytes = 4,
                "scalar=64" => a.scalar_bytes = 8,
                _ => {}
            }
        }
        a
    }

    /// The `arch` string.
    pub fn to_header(self) -> String {
        format!(
            "{};label={};scalar={}",
            if self.big_endian { "MSB" } else { "LSB" },
            self.label_bytes * 8,
            self.scalar_bytes * 8
        )
    }
}

/// A parsed file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FoamFile {
    /// The `FoamFile { ... }` header, if the file starts with one.
    pub header: Option<Dict>,
    /// The entries after the header.
    pub body: Dict,
    /// Values standing outside any entry, in order: the bare lists of
    /// polyMesh files (`points`, `owner`, `faces`'s two lists, `boundary`).
    pub data: Vec<Value>,
}

impl FoamFile {
    /// A file with a header of `class` and `object` (format ascii).
    pub fn new(class: &str, object: &str) -> FoamFile {
        let mut h = Dict::new();
        h.set("version", vec![Value::Num(2.0)]);
        h.set("format", vec![Value::Word("ascii".into())]);
        h.set("class", vec![Value::Word(class.into())]);
        h.set("object", vec![Value::Word(object.into())]);
        FoamFile { header: Some(h), body: Dict::new(), data: Vec::new() }
    }

    /// The header's `format` (ascii when absent).
    pub fn format(&self) -> Format {
        match self.header.as_ref().and_then(|h| h.word("format")) {
            Some("binary") => Format::Binary,
            _ => Format::Ascii,
        }
    }

    /// The header's `arch` (the default when absent).
    pub fn arch(&self) -> Arch {
        self.header.as_ref().and_then(|h| h.word("arch")).map(Arch::parse).unwrap_or_default()
    }

    /// The header's `class`.
    pub fn class(&self) -> Option<&str> {
        self.header.as_ref()?.word("class")
    }

    /// Replace the `$name` references that resolve against this file's own
    /// entries, as OpenFOAM does on reading: a reference sees the entries
    /// before it in its dictionary and the enclosing ones; `$a.b` and
    /// `$a/b` descend into `a`, `$:a.b` and `${/a/b}` start from the top,
    /// `$..a` goes up one level. A dictionary-level `$name;` copies the
    /// entries of dictionary `name` in place. References that do not resolve
    /// (to other files, the environment, or later entries) are left as they
    /// are; their names are returned.
    pub fn expand(&mut self) -> Vec<String> {
        expand::expand(&mut self.body)
    }
}

/// Parse file text. `file` names the file in error messages only.
pub fn parse_str(text: &str, file: &Path) -> Result<FoamFile, FoamError> {
    parse::parse_file(text.as_bytes(), file)
}

/// Parse file bytes, text or binary (not compressed; see [`read_file`]).
pub fn parse_bytes(bytes: &[u8], file: &Path) -> Result<FoamFile, FoamError> {
    parse::parse_file(bytes, file)
}

/// The bytes of `path`, decompressed when gzip-compressed (by name `*.gz`
/// or by content). If `path` is missing but `path.gz` exists, that is read,
/// as OpenFOAM does.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, FoamError> {
    let io = |source| FoamError::Io { file: path.to_path_buf(), source };
    let raw = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let mut gz = path.as_os_str().to_owned();
            gz.push(".gz");
            std::fs::read(Path::new(&gz)).map_err(|_| io(e))?
        }
        Err(e) => return Err(io(e)),
    };
    if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::new();
        flate2::read::MultiGzDecoder::new(&raw[..]).read_to_end(&mut out).map_err(io)?;
        Ok(out)
    } else {
        Ok(raw)
    }
}

/// Read and parse a file (text, binary or gzip-compressed).
pub fn read_file(path: &Path) -> Result<FoamFile, FoamError> {
    parse_bytes(&read_bytes(path)?, path)
}

/// Write `f` to `path` as [`write_bytes`] does, gzip-compressed when `path`
/// ends in `.gz`.
pub fn write_path(path: &Path, f: &FoamFile) -> Result<(), FoamError> {
    save(path, &write_bytes(f))
}

/// Write `bytes` to `path`, compressed when it ends in `.gz`.
pub(crate) fn save(path: &Path, bytes: &[u8]) -> Result<(), FoamError> {
    use std::io::Write;
    let io = |source| FoamError::Io { file: path.to_path_buf(), source };
    if path.extension().is_some_and(|e| e == "gz") {
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        enc.write_all(bytes).map_err(io)?;
        std::fs::write(path, enc.finish().map_err(io)?).map_err(io)
    } else {
        std::fs::write(path, bytes).map_err(io)
    }
}
