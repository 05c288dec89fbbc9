//! Typed access to field files (`volScalarField`, `volVectorField`, and the
//! surface and point fields of the same two types).

use super::value::{Dict, Dimensions, EntryValue, Loc, Value};
use super::write::tokens_text;
use super::{read_bytes, save, write_bytes, Arch, FoamError, FoamFile, Format};
use std::path::Path;

/// The values of a field: `uniform X` or a `nonuniform List<T>`.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldData {
    /// `uniform 300`.
    UniformScalar(f64),
    /// `uniform (0 0 0)`.
    UniformVector([f64; 3]),
    /// `nonuniform List<scalar> N(...)`, one value per cell (face, point).
    Scalars(Vec<f64>),
    /// `nonuniform List<vector> N(...)`.
    Vectors(Vec<[f64; 3]>),
}

impl FieldData {
    /// The number of values; `None` for a uniform field.
    pub fn count(&self) -> Option<usize> {
        match self {
            FieldData::Scalars(v) => Some(v.len()),
            FieldData::Vectors(v) => Some(v.len()),
            _ => None,
        }
    }

    /// Whether the values are vectors.
    pub fn is_vector(&self) -> bool {
        matches!(self, FieldData::UniformVector(_) | FieldData::Vectors(_))
    }

    /// Whether `t` is a field value, and if so whether of vectors.
    pub fn shape(t: &[Value]) -> Option<bool> {
        let empty = |v: &Value| matches!(v, Value::List(l) if l.is_empty());
        match t {
            [Value::Word(u), Value::Num(_)] if u == "uniform" => Some(false),
            [Value::Word(u), v] if u == "uniform" => v.as_vector().map(|_| true),
            [Value::Word(n), Value::Word(ty), list] if n == "nonuniform" => match (ty.as_str(), list) {
                ("List<scalar>", Value::Scalars(_)) => Some(false),
                ("List<vector>", Value::Vectors(_)) => Some(true),
                ("List<scalar>", l) if empty(l) => Some(false),
                ("List<vector>", l) if empty(l) => Some(true),
                _ => None,
            },
            _ => None,
        }
    }

    /// [`FieldData::from_tokens`] without copying the values; gives the
    /// tokens back when they are not a field value.
    pub fn from_token_vec(mut t: Vec<Value>) -> Result<FieldData, Vec<Value>> {
        if FieldData::shape(&t).is_none() {
            return Err(t);
        }
        if !matches!(t.first(), Some(Value::Word(w)) if w == "nonuniform") {
            return FieldData::from_tokens(&t).ok_or(t);
        }
        match t.pop() {
            Some(Value::Scalars(s)) => Ok(FieldData::Scalars(s)),
            Some(Value::Vectors(s)) => Ok(FieldData::Vectors(s)),
            Some(last) => {
                t.push(last);
                FieldData::from_tokens(&t).ok_or(t)
            }
            None => Err(t),
        }
    }

    /// Read `uniform X` / `nonuniform List<T> ...` tokens.
    pub fn from_tokens(t: &[Value]) -> Option<FieldData> {
        let empty = |v: &Value| matches!(v, Value::List(l) if l.is_empty());
        match t {
            [Value::Word(u), Value::Num(x)] if u == "uniform" => Some(FieldData::UniformScalar(*x)),
            [Value::Word(u), v] if u == "uniform" => v.as_vector().map(FieldData::UniformVector),
            [Value::Word(n), Value::Word(ty), list] if n == "nonuniform" => match (ty.as_str(), list) {
                ("List<scalar>", Value::Scalars(s)) => Some(FieldData::Scalars(s.clone())),
                ("List<scalar>", l) if empty(l) => Some(FieldData::Scalars(Vec::new())),
                ("List<vector>", Value::Vectors(s)) => Some(FieldData::Vectors(s.clone())),
                ("List<vector>", l) if empty(l) => Some(FieldData::Vectors(Vec::new())),
                _ => None,
            },
            _ => None,
        }
    }

    /// The tokens that [`FieldData::from_tokens`] reads.
    pub fn to_tokens(&self) -> Vec<Value> {
        let non = |ty: &str, v: Value| vec![Value::Word("nonuniform".into()), Value::Word(ty.into()), v];
        let list = |v: Value, n: usize| if n == 0 { Value::List(Vec::new()) } else { v };
        match self {
            FieldData::UniformScalar(x) => vec![Value::Word("uniform".into()), Value::Num(*x)],
            FieldData::UniformVector(x) => vec![Value::Word("uniform".into()), Value::Scalars(x.to_vec())],
            FieldData::Scalars(s) => non("List<scalar>", list(Value::Scalars(s.clone()), s.len())),
            FieldData::Vectors(s) => non("List<vector>", list(Value::Vectors(s.clone()), s.len())),
        }
    }
}

/// A field file.
#[derive(Debug, Clone, PartialEq)]
pub struct VolField {
    /// The header's class: `volScalarField`, `volVectorField`,
    /// `surfaceScalarField`, `pointVectorField`...
    pub class: String,
    /// The header's object (the field's name), `""` when absent.
    pub object: String,
    /// `dimensions [...]`.
    pub dimensions: Dimensions,
    /// `internalField`.
    pub internal: FieldData,
    /// `boundaryField`, with `$name` references expanded.
    pub boundary: Dict,
}

fn err(file: &Path, loc: Loc, expected: String, found: String) -> FoamError {
    FoamError::Syntax { file: file.to_path_buf(), line: loc.line as usize, col: loc.col as usize, expected, found }
}

fn shown(t: &[Value]) -> String {
    let mut s = tokens_text(t);
    if s.chars().count() > 40 {
        s = s.chars().take(40).collect::<String>() + "...";
    }
    format!("`{s}`")
}

impl VolField {
    /// The field in a parsed file (`$name` references expanded). `file`
    /// names it in errors, `eof` is where a missing entry is reported.
    pub fn from_file(mut f: FoamFile, file: &Path, eof: Loc) -> Result<VolField, FoamError> {
        let Some(class) = f.class().map(str::to_string) else {
            return Err(err(
                file,
                Loc { line: 1, col: 1 },
                "a `FoamFile` header with the field's class".into(),
                "none".into(),
            ));
        };
        let vector = class.contains("Vector");
        if !vector && !class.contains("Scalar") {
            let at = f.header.as_ref().and_then(|h| h.loc("class")).unwrap_or_default();
            return Err(err(file, at, "a scalar or vector field class".into(), format!("`{class}`")));
        }
        let kind = if vector { "vector" } else { "scalar" };
        f.expand();
        let body = &mut f.body;
        let missing = |key: &str, what: &str| err(file, eof, format!("`{key}` {what}"), "end of file".into());
        let expected =
            |key: &str| format!("`uniform <{kind}>` or `nonuniform List<{kind}> N(...)` in `{key}` of a {class}");
        let dimensions = match body.get("dimensions") {
            Some(EntryValue::Tokens(t)) => match t.as_slice() {
                [Value::Dims(d)] => *d,
                _ => {
                    let at = body.loc("dimensions").unwrap_or_default();
                    return Err(err(file, at, "a dimension set `[0 0 0 0 0 0 0]` in `dimensions`".into(), shown(t)));
                }
            },
            Some(EntryValue::Dict(_)) => {
                let at = body.loc("dimensions").unwrap_or_default();
                return Err(err(file, at, "a dimension set in `dimensions`".into(), "a dictionary".into()));
            }
            None => return Err(missing("dimensions", "entry")),
        };
        let at = body.loc("internalField").unwrap_or_default();
        let internal = match body.get_mut("internalField") {
            Some(EntryValue::Tokens(t)) => match FieldData::from_token_vec(std::mem::take(t)) {
                Ok(fd) if fd.is_vector() == vector => fd,
                Ok(fd) => return Err(err(file, at, expected("internalField"), shown(&fd.to_tokens()))),
                Err(t) => return Err(err(file, at, expected("internalField"), shown(&t))),
            },
            Some(EntryValue::Dict(_)) => return Err(err(file, at, expected("internalField"), "a dictionary".into())),
            None => return Err(missing("internalField", "entry")),
        };
        let at = body.loc("boundaryField").unwrap_or_default();
        let boundary = match body.get_mut("boundaryField") {
            Some(EntryValue::Dict(d)) => std::mem::take(d),
            Some(EntryValue::Tokens(_)) => {
                return Err(err(file, at, "a `boundaryField` dictionary".into(), "a value".into()));
            }
            None => return Err(missing("boundaryField", "dictionary")),
        };
        for (_, patch) in boundary.iter() {
            if let EntryValue::Dict(p) = patch {
                match p.get("value") {
                    Some(EntryValue::Tokens(t)) if FieldData::shape(t) == Some(vector) => {}
                    Some(v) => {
                        let at = p.loc("value").unwrap_or_default();
                        let found = v.as_tokens().map_or_else(|| "a dictionary".to_string(), shown);
                        return Err(err(file, at, expected("value"), found));
                    }
                    None => {}
                }
            }
        }
        let object = f.header.as_ref().and_then(|h| h.word("object")).unwrap_or_default().to_string();
        Ok(VolField { class, object, dimensions, internal, boundary })
    }

    /// The file that holds this field, in `format`.
    pub fn to_file(&self, format: Format) -> FoamFile {
        let mut f = FoamFile::new(&self.class, &self.object);
        if let Some(h) = f.header.as_mut() {
            if format == Format::Binary {
                h.set("format", vec![Value::Word("binary".into())]);
                h.set("arch", vec![Value::Str(Arch::default().to_header())]);
            }
        }
        f.body.set("dimensions", vec![Value::Dims(self.dimensions)]);
        f.body.set("internalField", self.internal.to_tokens());
        f.body.insert("boundaryField", EntryValue::Dict(self.boundary.clone()));
        f
    }

    /// The number of values of the internal field (`None` when uniform).
    pub fn count(&self) -> Option<usize> {
        self.internal.count()
    }
}

/// Parse a field file's bytes (text or binary).
pub fn parse_vol_field(bytes: &[u8], file: &Path) -> Result<VolField, FoamError> {
    let f = super::parse_bytes(bytes, file)?;
    let line = 1 + bytes.iter().filter(|&&c| c == b'\n').count();
    let start = bytes.iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1);
    let col = 1 + bytes[start..].iter().filter(|&&c| (c & 0xC0) != 0x80).count();
    VolField::from_file(f, file, Loc { line: line as u32, col: col as u32 })
}

/// Read a field file (text, binary or gzip-compressed; `path.gz` when
/// `path` is missing).
pub fn read_vol_field(path: &Path) -> Result<VolField, FoamError> {
    parse_vol_field(&read_bytes(path)?, path)
}

/// Write a field file as text (`ascii`) or binary; gzip-compressed when
/// `path` ends in `.gz`.
pub fn write_vol_field(path: &Path, field: &VolField, ascii: bool) -> Result<(), FoamError> {
    let f = field.to_file(if ascii { Format::Ascii } else { Format::Binary });
    save(path, &write_bytes(&f))
}
