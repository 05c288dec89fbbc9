//! Recursive-descent parser over the lexemes of `lex.rs`.
//!
//! Counted lists: a count written right before `(` (`3(1 2 3)`), or after a
//! `List<T>` word, must match the number of items; a count followed by a
//! newline and `(` (OpenFOAM's `24\n(` layout) is taken as the list's count
//! when it matches, else as a separate number; a count followed by spaces
//! and `(` is always a separate number (`(0 (1 2 3))`, a table row). `N{v}`
//! is N copies of v.
//!
//! Binary files (`format binary;` in the header): a counted list of a
//! contiguous type is `N(` followed by N raw items and `)`. The item type
//! comes from a `List<T>` word before the count; without one (polyMesh
//! files) from the header's class, else the list is tried as text, then as
//! labels, scalars and vectors in turn, whichever ends on the `)`.

use super::items::{decode, list_len, list_type, number, Acc, Elem};
use super::lex::{is_word_byte, starts_number, Cursor};
use super::value::{Dict, Dimensions, Entry, EntryValue, Key, Loc, Value};
use super::{Arch, FoamError, FoamFile};
use std::path::Path;

/// Deepest nesting of lists and dictionaries accepted.
const MAX_DEPTH: usize = 200;
/// Most items a uniform list `N{v}` may expand to.
const MAX_UNIFORM: usize = 1 << 26;

pub(super) struct Parser<'a> {
    c: Cursor<'a>,
    binary: Option<Arch>,
    hint: Option<Elem>,
    depth: usize,
}

/// Parse a whole file.
pub(super) fn parse_file(src: &[u8], file: &Path) -> Result<FoamFile, FoamError> {
    let mut p = Parser { c: Cursor::new(src, file), binary: None, hint: None, depth: 0 };
    let mut out = FoamFile { header: None, body: Dict::new(), data: Vec::new() };
    let mut first = true;
    loop {
        p.c.skip_ws()?;
        let Some(b) = p.c.peek() else { break };
        if b == b';' {
            p.c.pos += 1;
        } else if b == b'(' || (starts_number(b) && p.number_ahead()) {
            p.value(&mut out.data)?;
        } else if b == b'}' {
            return Err(p.c.err("a keyword or the end of the file"));
        } else {
            p.entry(&mut out.body)?;
            if first && out.data.is_empty() {
                if let Some(Entry::Keyed(Key::Word(k), EntryValue::Dict(h))) = out.body.entries().first() {
                    if k == "FoamFile" {
                        if h.word("format") == Some("binary") {
                            p.binary = Some(h.word("arch").map(Arch::parse).unwrap_or_default());
                        }
                        p.hint = h.word("class").and_then(Elem::from_class);
                        out.header = Some(h.clone());
                        out.body = Dict::new();
                    }
                }
            }
        }
        first = false;
    }
    Ok(out)
}

impl Parser<'_> {
    fn loc(&self, pos: usize) -> Loc {
        let (l, c) = self.c.line_col(pos);
        Loc { line: l as u32, col: c as u32 }
    }

    /// One level deeper, for the bracket at `open`.
    fn enter(&mut self, open: usize) -> Result<(), FoamError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let found = self.c.describe(open);
            return Err(self.c.err_at(open, format!("lists and dictionaries nested at most {MAX_DEPTH} deep"), found));
        }
        Ok(())
    }

    /// Whether the number-like run at the cursor is a number.
    fn number_ahead(&self) -> bool {
        let rest = self.c.rest();
        let n = rest.iter().take_while(|&&c| is_word_byte(c)).count();
        std::str::from_utf8(&rest[..n]).ok().and_then(number).is_some()
    }

    /// Entries up to the `}` that closes the `{` at `open` (or to the end of
    /// the file when `open` is `None`).
    fn dict_body(&mut self, open: Option<usize>) -> Result<Dict, FoamError> {
        self.enter(open.unwrap_or(self.c.pos))?;
        let mut d = Dict::new();
        loop {
            self.c.skip_ws()?;
            match (self.c.peek(), open) {
                (None, Some(o)) => {
                    return Err(self.c.err(format!("`}}` to close the dictionary opened at {}", self.c.at(o))))
                }
                (None, None) => break,
                (Some(b'}'), Some(_)) => {
                    self.c.pos += 1;
                    break;
                }
                (Some(b';'), _) => self.c.pos += 1,
                _ => self.entry(&mut d)?,
            }
        }
        self.depth -= 1;
        Ok(d)
    }

    /// One dictionary entry at the cursor.
    fn entry(&mut self, d: &mut Dict) -> Result<(), FoamError> {
        let start = self.c.pos;
        let loc = self.loc(start);
        let key = match self.c.peek() {
            Some(b'"') => Key::Pattern(self.c.string()?),
            Some(b'$') => {
                let name = self.var_name()?;
                self.c.skip_ws()?;
                if self.c.peek() == Some(b';') {
                    self.c.pos += 1;
                }
                d.push_at(Entry::Macro(name), loc);
                return Ok(());
            }
            Some(b'#') if self.c.peek_at(1) != Some(b'{') => {
                self.c.pos += 1;
                let name = self.c.word(false)?;
                if name.is_empty() {
                    return Err(self.c.err("a directive name after `#`"));
                }
                let args = self.directive_args(name)?;
                d.push_at(Entry::Directive(name.to_string(), args), loc);
                return Ok(());
            }
            Some(b) if is_word_byte(b) && b != b'#' => {
                if starts_number(b) && self.number_ahead() {
                    return Err(self.c.err("a keyword"));
                }
                Key::Word(self.c.word(false)?.to_string())
            }
            _ => return Err(self.c.err("a keyword")),
        };
        self.c.skip_ws()?;
        if self.c.peek() == Some(b'{') {
            let open = self.c.pos;
            self.c.pos += 1;
            let sub = self.dict_body(Some(open))?;
            d.push_at(Entry::Keyed(key, EntryValue::Dict(sub)), loc);
            return Ok(());
        }
        let mut tokens = Vec::new();
        loop {
            self.c.skip_ws()?;
            match self.c.peek() {
                Some(b';') => {
                    self.c.pos += 1;
                    break;
                }
                None | Some(b'}' | b')' | b']') => {
                    return Err(self.c.err(format!("`;` after the value of `{}`", key.as_str())));
                }
                _ => self.value(&mut tokens)?,
            }
        }
        d.push_at(Entry::Keyed(key, EntryValue::Tokens(tokens)), loc);
        Ok(())
    }

    /// The values on a directive's line, up to the newline, a `;` (taken) or
    /// a `}` (left).
    fn directive_args(&mut self, name: &str) -> Result<Vec<Value>, FoamError> {
        let mut args = Vec::new();
        loop {
            let gap = self.c.skip_ws()?;
            if gap.newline {
                break;
            }
            match self.c.peek() {
                None | Some(b'}') => break,
                Some(b';') => {
                    self.c.pos += 1;
                    break;
                }
                Some(b')' | b']') => return Err(self.c.err(format!("the end of the line after `#{name}`"))),
                _ => self.value(&mut args)?,
            }
        }
        Ok(args)
    }

    /// `$name` or `${name}` at the cursor; returns the text after `$`.
    fn var_name(&mut self) -> Result<String, FoamError> {
        self.c.pos += 1;
        if self.c.peek() == Some(b'{') {
            return Ok(format!("{{{}}}", self.c.braced()?));
        }
        let name = self.c.var_word()?;
        if name.is_empty() {
            return Err(self.c.err("a variable name after `$`"));
        }
        Ok(name.to_string())
    }

    /// One value at the cursor, pushed onto `out` (two values when a number
    /// turns out not to be the count of the list after it).
    fn value(&mut self, out: &mut Vec<Value>) -> Result<(), FoamError> {
        let start = self.c.pos;
        let Some(b) = self.c.peek() else { return Err(self.c.err("a value")) };
        let v = match b {
            b'"' => Value::Str(self.c.string()?),
            b'$' => Value::Var(self.var_name()?),
            b'#' if self.c.peek_at(1) == Some(b'{') => Value::Verbatim(self.c.verbatim()?.to_string()),
            b'#' => {
                self.c.pos += 1;
                let name = self.c.word(false)?;
                if name.is_empty() {
                    return Err(self.c.err("a directive name after `#`"));
                }
                out.push(Value::Directive(name.to_string()));
                if name == "eval" {
                    let after = self.c.pos;
                    self.c.skip_ws()?;
                    if self.c.peek() == Some(b'{') {
                        out.push(Value::Braced(self.c.braced()?.to_string()));
                    } else {
                        self.c.pos = after;
                    }
                }
                return Ok(());
            }
            b'(' => {
                let prefix = out.last().and_then(list_type).map(Elem::from_type);
                self.list(prefix.flatten())?
            }
            b'[' => self.dims()?,
            b'{' => {
                self.c.pos += 1;
                Value::Dict(self.dict_body(Some(start))?)
            }
            b'+' | b'-' | b'.' | b'0'..=b'9' => {
                let run = self.c.word(true)?;
                match number(run) {
                    Some(x) => return self.after_number(out, x, start),
                    None if run.len() == 1 => Value::Punct(char::from(b)),
                    None => Value::Word(run.to_string()),
                }
            }
            b':' | b',' | b'=' | b'*' | b'/' => {
                self.c.pos += 1;
                Value::Punct(char::from(b))
            }
            _ if is_word_byte(b) => {
                let w = self.c.word(false)?;
                match number(w) {
                    Some(x) => Value::Num(x),
                    None => Value::Word(w.to_string()),
                }
            }
            _ => return Err(self.c.err("a value")),
        };
        out.push(v);
        Ok(())
    }

    /// After the number `x` (read from `start`): a counted list, a uniform
    /// list, or just the number.
    fn after_number(&mut self, out: &mut Vec<Value>, x: f64, start: usize) -> Result<(), FoamError> {
        let after = self.c.pos;
        let count = (x >= 0.0 && x.fract() == 0.0 && x < 1e15).then_some(x as usize);
        let gap = self.c.skip_ws()?;
        let prefix = out.last().and_then(list_type).map(Elem::from_type);
        match (self.c.peek(), count) {
            (Some(b'('), Some(n)) if gap.len == 0 || gap.newline || prefix.is_some() => {
                let strict = gap.len == 0 || prefix.is_some();
                let open = self.c.pos;
                let list = self.counted(n, prefix, open)?;
                let len = list_len(&list);
                if len == n {
                    out.push(list);
                } else if strict {
                    return Err(self.c.err_at(
                        self.c.pos - 1,
                        format!("{n} items in the list opened at {} (its count)", self.c.at(open)),
                        format!("`)` after {len}"),
                    ));
                } else {
                    out.push(Value::Num(x));
                    out.push(list);
                }
            }
            (Some(b'{'), Some(n)) if gap.len == 0 => {
                if n > MAX_UNIFORM {
                    return Err(self.c.err_at(
                        start,
                        format!("at most {MAX_UNIFORM} items in `N{{value}}`"),
                        n.to_string(),
                    ));
                }
                let open = self.c.pos;
                self.enter(open)?;
                self.c.pos += 1;
                let mut one = Vec::new();
                self.c.skip_ws()?;
                if !matches!(self.c.peek(), Some(b'}') | None) {
                    self.value(&mut one)?;
                }
                self.c.skip_ws()?;
                if self.c.peek() != Some(b'}') || one.len() != 1 {
                    let what = format!("one value and `}}` in the uniform list opened at {}", self.c.at(open));
                    return Err(self.c.err(what));
                }
                self.c.pos += 1;
                self.depth -= 1;
                let item = one.remove(0);
                if let Some(Some(e)) = prefix {
                    if !e.accepts(&item) {
                        return Err(self.c.err_at(
                            open + 1,
                            format!("a {} in List<{}>", e.name(), e.name()),
                            "another value",
                        ));
                    }
                }
                out.push(Value::list(vec![item; n]));
            }
            _ => {
                self.c.pos = after;
                out.push(Value::Num(x));
            }
        }
        Ok(())
    }

    /// The end of a binary list of `n` items of type `e` opened at `open`,
    /// if the byte there is its `)`.
    fn binary_fits(&self, open: usize, n: usize, e: Elem, arch: Arch) -> Option<usize> {
        let close = n.checked_mul(e.bytes(arch))?.checked_add(open + 1)?;
        (self.c.src.get(close) == Some(&b')')).then_some(close)
    }

    fn take_binary(&mut self, open: usize, close: usize, n: usize, e: Elem, arch: Arch) -> Value {
        self.c.pos = close + 1;
        decode(&self.c.src[open + 1..close], n, e, arch)
    }

    /// A list with count `n` at the cursor (on its `(`); `prefix` is
    /// `Some(item type)` after a `List<T>` word.
    fn counted(&mut self, n: usize, prefix: Option<Option<Elem>>, open: usize) -> Result<Value, FoamError> {
        let Some(arch) = self.binary.filter(|_| n > 0) else { return self.list(prefix.flatten()) };
        match prefix {
            Some(Some(e)) => {
                return match self.binary_fits(open, n, e, arch) {
                    Some(close) => Ok(self.take_binary(open, close, n, e, arch)),
                    None => {
                        let at = (open + 1).saturating_add(n.saturating_mul(e.bytes(arch))).min(self.c.src.len());
                        Err(self.c.err_at(
                            at,
                            format!("`)` after {n} binary {} items ({} bytes each)", e.name(), e.bytes(arch)),
                            self.c.describe(at),
                        ))
                    }
                };
            }
            Some(None) => return self.list(None),
            None => {}
        }
        let hint = if self.depth == 0 { self.hint } else { None };
        if let Some(e) = hint {
            if let Some(close) = self.binary_fits(open, n, e, arch) {
                return Ok(self.take_binary(open, close, n, e, arch));
            }
        }
        let (save, depth) = (self.c.pos, self.depth);
        match self.list(None) {
            Ok(v) if list_len(&v) == n => return Ok(v),
            _ => (self.c.pos, self.depth) = (save, depth),
        }
        for e in [Elem::Label, Elem::Scalar, Elem::Tuple(3)] {
            if let Some(close) = self.binary_fits(open, n, e, arch) {
                return Ok(self.take_binary(open, close, n, e, arch));
            }
        }
        Err(self.c.err_at(
            open,
            format!("a list of {n} items (text, or binary labels, scalars or vectors ending on `)`)"),
            self.c.describe(open + 1),
        ))
    }

    /// A text list at the cursor (on its `(`), items checked against `elem`.
    fn list(&mut self, elem: Option<Elem>) -> Result<Value, FoamError> {
        let open = self.c.pos;
        self.enter(open)?;
        self.c.pos += 1;
        let mut acc = Acc::Nums(Vec::new());
        let mut tmp = Vec::with_capacity(2);
        loop {
            self.c.skip_ws()?;
            match self.c.peek() {
                Some(b')') => {
                    self.c.pos += 1;
                    break;
                }
                None | Some(b';' | b'}' | b']') => {
                    return Err(self.c.err(format!("`)` to close the list opened at {}", self.c.at(open))));
                }
                Some(b'(') if matches!(elem, None | Some(Elem::Tuple(3))) && self.fast_vector(&mut acc) => {}
                Some(b)
                    if starts_number(b)
                        && !matches!(elem, Some(Elem::Tuple(_)))
                        && self.fast_number(&mut acc, elem) => {}
                _ => {
                    let item = self.c.pos;
                    self.value(&mut tmp)?;
                    for v in tmp.drain(..) {
                        if let Some(e) = elem {
                            if !e.accepts(&v) {
                                return Err(self.c.err_at(
                                    item,
                                    format!("a {} in List<{}>", e.name(), e.name()),
                                    self.c.describe(item),
                                ));
                            }
                        }
                        acc.push(v);
                    }
                }
            }
        }
        self.depth -= 1;
        Ok(acc.finish())
    }

    /// A number item not followed by `(`/`{` (so not a count), taken into
    /// `acc` directly; false, with nothing taken, for anything else.
    fn fast_number(&mut self, acc: &mut Acc, elem: Option<Elem>) -> bool {
        let src = self.c.src;
        let start = self.c.pos;
        let mut i = start;
        while src.get(i).is_some_and(|&c| is_word_byte(c)) {
            i += 1;
        }
        let end = i;
        while src.get(i).is_some_and(|&c| matches!(c, b' ' | b'\t' | b'\n' | b'\r')) {
            i += 1;
        }
        if matches!(src.get(i), Some(b'(' | b'{' | b'/')) {
            return false;
        }
        let Some(x) = std::str::from_utf8(&src[start..end]).ok().and_then(number) else { return false };
        if elem == Some(Elem::Label) && x.fract() != 0.0 {
            return false;
        }
        self.c.pos = i;
        acc.push(Value::Num(x));
        true
    }

    /// A plain `(x y z)` on one line at the cursor, taken into `acc`
    /// without the general machinery (the common case of vector fields);
    /// false, with nothing taken, for anything else.
    fn fast_vector(&mut self, acc: &mut Acc) -> bool {
        let src = self.c.src;
        let mut i = self.c.pos + 1;
        let mut v = [0.0; 3];
        for slot in &mut v {
            while src.get(i).is_some_and(|&c| c == b' ' || c == b'\t') {
                i += 1;
            }
            let start = i;
            while src.get(i).is_some_and(|&c| is_word_byte(c)) {
                i += 1;
            }
            match std::str::from_utf8(&src[start..i]).ok().and_then(number) {
                Some(x) => *slot = x,
                None => return false,
            }
        }
        while src.get(i).is_some_and(|&c| c == b' ' || c == b'\t') {
            i += 1;
        }
        if src.get(i) != Some(&b')') {
            return false;
        }
        self.c.pos = i + 1;
        acc.push_vec(v);
        true
    }

    /// `[0 2 -1 0 0 0 0]` or `[m^2 s^-1]` at the cursor.
    fn dims(&mut self) -> Result<Value, FoamError> {
        let open = self.c.pos;
        let rest = &self.c.src[open + 1..];
        let Some(k) = rest.iter().position(|&c| matches!(c, b']' | b'[' | b';' | b'{' | b'}')) else {
            self.c.pos = self.c.src.len();
            return Err(self.c.err(format!("`]` to close the dimensions opened at {}", self.c.at(open))));
        };
        let close = open + 1 + k;
        if self.c.src[close] != b']' {
            self.c.pos = close;
            return Err(self.c.err(format!("`]` to close the dimensions opened at {}", self.c.at(open))));
        }
        let text = std::str::from_utf8(&rest[..k])
            .map_err(|_| self.c.err_at(open, "UTF-8 text in the dimensions", "other bytes"))?;
        self.c.pos = close + 1;
        let parts: Vec<&str> = text.split_whitespace().collect();
        let nums: Vec<f64> = parts.iter().filter_map(|p| number(p)).collect();
        if nums.len() == parts.len() {
            if nums.len() != 5 && nums.len() != 7 {
                return Err(self.c.err_at(
                    open,
                    "5 or 7 dimension exponents",
                    format!("{} in `[{}]`", nums.len(), text.trim()),
                ));
            }
            let mut d = [0.0; 7];
            d[..nums.len()].copy_from_slice(&nums);
            return Ok(Value::Dims(Dimensions(d)));
        }
        if parts.is_empty() {
            return Err(self.c.err_at(open, "5 or 7 dimension exponents", "`[]`"));
        }
        Ok(Value::Units(parts.join(" ")))
    }
}
