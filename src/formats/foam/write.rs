//! The writer: OpenFOAM-style layout that OpenFOAM and [`super::parse_str`]
//! both read back.
//!
//! Numbers: integral values below 1e15 as integers (OpenFOAM refuses `2.0`
//! where it wants a label), others in the shortest form that reads back to
//! the same `f64` (`{:?}`), non-finite ones as `nan`, `inf`, `-inf` (which
//! read back as words). Lists of more than ten numbers (or four vectors)
//! go one item per line after their count, as OpenFOAM writes them. In
//! binary output, a list after a `List<T>` word of a contiguous type and
//! the top-level list of a `labelList`/`faceCompactList`/`vectorField`...
//! file are raw bytes (labels as the header's `arch` says, truncated to
//! integers); a list that does not hold items of that type stays text.
//!
//! Limits: a string whose text ends in a backslash or holds a backslash
//! before a quote cannot be written so that it reads back the same
//! (OpenFOAM has no escape for it).

use super::items::{list_len, list_type, Elem};
use super::value::{Dict, Entry, EntryValue, Key, Value};
use super::{Arch, FoamFile, Format};
use std::io::Write;

/// `f` as text: binary lists are written as text and the header says
/// `format ascii;`.
pub fn write_file(f: &FoamFile) -> String {
    let mut f2;
    let f = if f.format() == Format::Binary {
        f2 = f.clone();
        if let Some(h) = f2.header.as_mut() {
            h.set("format", vec![Value::Word("ascii".into())]);
        }
        &f2
    } else {
        f
    };
    let mut w = W { out: Vec::new(), bin: None, hint: None };
    w.file(f);
    String::from_utf8_lossy(&w.out).into_owned()
}

/// `f` as bytes in the header's format (binary lists when it says
/// `format binary;`).
pub fn write_bytes(f: &FoamFile) -> Vec<u8> {
    let bin = (f.format() == Format::Binary).then(|| f.arch());
    let hint = f.class().and_then(Elem::from_class);
    let mut w = W { out: Vec::new(), bin, hint };
    w.file(f);
    w.out
}

/// Tokens on one line, as in a file (for messages).
pub(super) fn tokens_text(t: &[Value]) -> String {
    let mut w = W { out: Vec::new(), bin: None, hint: None };
    w.tokens(t, 0, true);
    String::from_utf8_lossy(&w.out).into_owned()
}

/// A number as OpenFOAM and this parser read it back.
pub(super) fn fmt_num(x: f64) -> String {
    let mut out = Vec::new();
    push_num(&mut out, x);
    String::from_utf8_lossy(&out).into_owned()
}

/// [`fmt_num`] into a buffer.
fn push_num(out: &mut Vec<u8>, x: f64) {
    let _ = if x.is_nan() {
        out.write_all(b"nan")
    } else if x.is_infinite() {
        out.write_all(if x > 0.0 { b"inf" } else { b"-inf" })
    } else if x.fract() == 0.0 && x.abs() < 1e15 {
        write!(out, "{}", x as i64)
    } else {
        write!(out, "{x:?}")
    };
}

fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\\\""))
}

fn is_list(v: &Value) -> bool {
    matches!(v, Value::Scalars(_) | Value::Vectors(_) | Value::List(_))
}

/// Whether a list is written on one line.
fn small(v: &Value) -> bool {
    match v {
        Value::Scalars(s) => s.len() <= 10,
        Value::Vectors(s) => s.len() <= 4,
        Value::List(items) => {
            items.len() <= 10 && items.iter().all(|i| !matches!(i, Value::Dict(_)) && (!is_list(i) || small(i)))
        }
        _ => true,
    }
}

/// A generic list written over several lines.
fn big_list(v: &Value) -> bool {
    matches!(v, Value::List(_)) && !small(v)
}

/// Whether `v` holds items of type `e` (for binary output).
fn holds(v: &Value, e: Elem) -> bool {
    match (v, e) {
        (Value::List(items), _) if items.is_empty() => true,
        (Value::Scalars(_), Elem::Label | Elem::Scalar) => true,
        (Value::Vectors(_), Elem::Tuple(3)) => true,
        (Value::List(items), Elem::Tuple(k)) => items.iter().all(|i| matches!(i, Value::Scalars(s) if s.len() == k)),
        _ => false,
    }
}

struct W {
    out: Vec<u8>,
    bin: Option<Arch>,
    hint: Option<Elem>,
}

impl W {
    fn s(&mut self, s: &str) {
        self.out.extend_from_slice(s.as_bytes());
    }

    fn indent(&mut self, n: usize) {
        self.out.resize(self.out.len() + n, b' ');
    }

    fn file(&mut self, f: &FoamFile) {
        self.s("// Written by slmsim (formats::foam).\n\n");
        if let Some(h) = &f.header {
            self.s("FoamFile\n{\n");
            self.entries(h, 4, false);
            self.s("}\n\n");
        }
        let first_is_foamfile = matches!(f.body.entries().first(),
            Some(Entry::Keyed(Key::Word(k), EntryValue::Dict(_))) if k == "FoamFile");
        if f.header.is_none() && first_is_foamfile {
            // An entry named FoamFile that is not the header (something stood
            // before it): a `;` first keeps it from being read as the header.
            self.s(";\n");
        }
        self.entries(&f.body, 0, true);
        let mut prev: Option<&Value> = None;
        for v in &f.data {
            if !f.body.is_empty() || prev.is_some() {
                self.s(if prev.is_some_and(|p| matches!(p, Value::Num(_))) && is_list(v) { " " } else { "\n" });
            }
            match (self.bin, self.hint) {
                (Some(arch), Some(e)) if is_list(v) && holds(v, e) => self.binary(v, e, arch),
                _ => self.value(v, 0, false),
            }
            prev = Some(v);
        }
        if !f.data.is_empty() {
            self.s("\n");
        }
    }

    fn entries(&mut self, d: &Dict, ind: usize, spaced: bool) {
        for (k, e) in d.entries().iter().enumerate() {
            if spaced && k > 0 {
                self.s("\n");
            }
            self.entry(e, ind);
        }
    }

    fn key(&mut self, k: &Key) -> usize {
        let text = match k {
            Key::Word(w) => w.clone(),
            Key::Pattern(p) => quote(p),
        };
        self.s(&text);
        text.chars().count()
    }

    fn entry(&mut self, e: &Entry, ind: usize) {
        self.indent(ind);
        match e {
            Entry::Keyed(k, EntryValue::Tokens(t)) => {
                let n = self.key(k);
                if let Some(first) = t.first() {
                    if big_list(first) {
                        self.s("\n");
                        self.indent(ind);
                    } else {
                        self.indent(16usize.saturating_sub(n).max(1));
                    }
                    self.tokens(t, ind, false);
                }
                self.s(";\n");
            }
            Entry::Keyed(k, EntryValue::Dict(d)) => {
                self.key(k);
                self.s("\n");
                self.block(d, ind);
                self.s("\n");
            }
            Entry::Directive(name, args) => {
                self.s("#");
                self.s(name);
                if !args.is_empty() {
                    self.s(" ");
                    self.tokens(args, ind, true);
                }
                self.s("\n");
            }
            Entry::Macro(name) => {
                self.s("$");
                self.s(name);
                self.s(";\n");
            }
        }
    }

    /// An entry on one line (inside a dictionary written on one line); a
    /// directive ends with `;` since no newline ends its values.
    fn entry_inline(&mut self, e: &Entry) {
        match e {
            Entry::Keyed(k, EntryValue::Tokens(t)) => {
                self.key(k);
                if !t.is_empty() {
                    self.s(" ");
                    self.tokens(t, 0, true);
                }
                self.s(";");
            }
            Entry::Keyed(k, EntryValue::Dict(d)) => {
                self.key(k);
                self.s(" ");
                self.value(&Value::Dict(d.clone()), 0, true);
            }
            Entry::Directive(name, args) => {
                self.s("#");
                self.s(name);
                if !args.is_empty() {
                    self.s(" ");
                    self.tokens(args, 0, true);
                }
                self.s(";");
            }
            Entry::Macro(name) => {
                self.s("$");
                self.s(name);
                self.s(";");
            }
        }
    }

    /// `{ entries }` on its own lines at `ind` (no newline after `}`).
    fn block(&mut self, d: &Dict, ind: usize) {
        self.indent(ind);
        self.s("{\n");
        self.entries(d, ind + 4, false);
        self.indent(ind);
        self.s("}");
    }

    fn tokens(&mut self, t: &[Value], ind: usize, inline: bool) {
        let mut prev: Option<&Value> = None;
        for v in t {
            if let Some(p) = prev {
                if !inline && big_list(v) && !matches!(p, Value::Num(_)) {
                    self.s("\n");
                    self.indent(ind);
                } else {
                    self.s(" ");
                }
            }
            let prefixed = prev.and_then(list_type);
            let typed = prefixed.and_then(Elem::from_type);
            match (self.bin, typed) {
                (Some(arch), Some(e)) if !inline && is_list(v) && holds(v, e) => self.binary(v, e, arch),
                _ => {
                    let counted_inline = matches!(v, Value::List(_)) || inline || small(v);
                    if prefixed.is_some() && is_list(v) && counted_inline {
                        self.s(&list_len(v).to_string());
                    }
                    self.value(v, ind, inline)
                }
            }
            prev = Some(v);
        }
    }

    fn binary(&mut self, v: &Value, e: Elem, arch: Arch) {
        let n = list_len(v);
        if n == 0 {
            self.s("0()");
            return;
        }
        self.s(&format!("\n{n}\n("));
        let mut flat: Vec<f64> = Vec::new();
        match v {
            Value::Scalars(s) => flat.extend_from_slice(s),
            Value::Vectors(s) => flat.extend(s.iter().flatten()),
            Value::List(items) => {
                for i in items {
                    if let Value::Scalars(s) = i {
                        flat.extend_from_slice(s);
                    }
                }
            }
            _ => {}
        }
        self.out.reserve(flat.len() * 8);
        for x in flat {
            let mut b: Vec<u8> = match (e, arch.label_bytes, arch.scalar_bytes) {
                (Elem::Label, 4, _) => (x as i32).to_le_bytes().to_vec(),
                (Elem::Label, _, _) => (x as i64).to_le_bytes().to_vec(),
                (_, _, 4) => (x as f32).to_le_bytes().to_vec(),
                _ => x.to_le_bytes().to_vec(),
            };
            if arch.big_endian {
                b.reverse();
            }
            self.out.extend_from_slice(&b);
        }
        self.s(")");
    }

    fn value(&mut self, v: &Value, ind: usize, inline: bool) {
        match v {
            Value::Num(x) => self.s(&fmt_num(*x)),
            Value::Word(w) => self.s(w),
            Value::Str(s) => self.s(&quote(s)),
            Value::Var(n) => {
                self.s("$");
                self.s(n);
            }
            Value::Directive(n) => {
                self.s("#");
                self.s(n);
            }
            Value::Verbatim(t) => {
                self.s("#{");
                self.s(t);
                self.s("#}");
            }
            Value::Braced(t) => {
                self.s("{");
                self.s(t);
                self.s("}");
            }
            Value::Dims(d) => {
                let parts: Vec<String> = d.0.iter().map(|x| fmt_num(*x)).collect();
                self.s(&format!("[{}]", parts.join(" ")));
            }
            Value::Units(u) => self.s(&format!("[{u}]")),
            Value::Punct(c) => self.s(&c.to_string()),
            Value::Dict(d) if inline => {
                self.s("{");
                for e in d.entries() {
                    self.s(" ");
                    self.entry_inline(e);
                }
                self.s(" }");
            }
            Value::Dict(d) => {
                self.s("\n");
                self.block(d, ind);
            }
            Value::Scalars(s) if inline || small(v) => {
                let parts: Vec<String> = s.iter().map(|x| fmt_num(*x)).collect();
                self.s(&format!("({})", parts.join(" ")));
            }
            Value::Vectors(s) if inline || small(v) => {
                let parts: Vec<String> =
                    s.iter().map(|x| format!("({} {} {})", fmt_num(x[0]), fmt_num(x[1]), fmt_num(x[2]))).collect();
                self.s(&format!("({})", parts.join(" ")));
            }
            Value::List(items) if inline || small(v) => {
                self.s("(");
                let mut p: Option<&Value> = None;
                for i in items {
                    if p.is_some() {
                        self.s(" ");
                    }
                    self.value(i, ind, true);
                    p = Some(i);
                }
                self.s(")");
            }
            Value::Scalars(s) => {
                self.s(&format!("\n{}\n(\n", s.len()));
                for x in s {
                    push_num(&mut self.out, *x);
                    self.out.push(b'\n');
                }
                self.s(")");
            }
            Value::Vectors(s) => {
                self.s(&format!("\n{}\n(\n", s.len()));
                for x in s {
                    self.out.push(b'(');
                    push_num(&mut self.out, x[0]);
                    self.out.push(b' ');
                    push_num(&mut self.out, x[1]);
                    self.out.push(b' ');
                    push_num(&mut self.out, x[2]);
                    self.out.extend_from_slice(b")\n");
                }
                self.s(")");
            }
            Value::List(items) => {
                self.s("(\n");
                let mut p: Option<&Value> = None;
                for i in items {
                    if p.is_some_and(|p| matches!(p, Value::Num(_))) && is_list(i) {
                        self.s(" ");
                    } else {
                        if p.is_some() {
                            self.s("\n");
                        }
                        if !matches!(i, Value::Dict(_)) {
                            self.indent(ind + 4);
                        }
                    }
                    match i {
                        Value::Dict(d) => self.block(d, ind + 4),
                        _ => self.value(i, ind + 4, false),
                    }
                    p = Some(i);
                }
                self.s("\n");
                self.indent(ind);
                self.s(")");
            }
        }
    }
}
