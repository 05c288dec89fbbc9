//! Lexemes on bytes (nom parsers) and a cursor that knows where it is.
//!
//! The input is bytes, not text, because binary files carry raw numbers
//! inside `( )`; only the parser decides when to read those (see
//! `parse.rs`). Everything else is ASCII or UTF-8 text.

use nom::bytes::complete::{tag, take_until, take_while, take_while1};
use nom::combinator::recognize;
use nom::sequence::preceded;
use nom::{IResult, Parser};

use super::FoamError;
use std::path::Path;

/// Whitespace as OpenFOAM reads it.
pub(super) fn is_ws(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

/// A byte that may be part of a word (parentheses are handled apart).
pub(super) fn is_word_byte(c: u8) -> bool {
    c > b' ' && c != 0x7f && !matches!(c, b'"' | b'\'' | b';' | b'{' | b'}' | b'[' | b']' | b'/' | b'(' | b')')
}

/// A byte that starts a number-like token.
pub(super) fn starts_number(c: u8) -> bool {
    c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.')
}

fn spaces(i: &[u8]) -> IResult<&[u8], &[u8]> {
    take_while1(is_ws).parse(i)
}

fn line_comment(i: &[u8]) -> IResult<&[u8], &[u8]> {
    recognize(preceded(tag("//"), take_while(|c| c != b'\n'))).parse(i)
}

fn block_comment(i: &[u8]) -> IResult<&[u8], &[u8]> {
    recognize((tag("/*"), take_until("*/"), tag("*/"))).parse(i)
}

fn verbatim(i: &[u8]) -> IResult<&[u8], &[u8]> {
    let (i, _) = tag("#{").parse(i)?;
    let (i, body) = take_until("#}").parse(i)?;
    let (i, _) = tag("#}").parse(i)?;
    Ok((i, body))
}

/// A word run from the start of `i`: word bytes with balanced parentheses
/// (`div(phi,U)`). A number-like token stops at `(` (`3(1 2 3)`). Returns
/// the length and the depth of unclosed `(` at the end.
fn word_len(i: &[u8], numeric: bool, slash: bool) -> (usize, usize) {
    let mut depth = 0usize;
    for (k, &c) in i.iter().enumerate() {
        match c {
            b'/' if slash && !matches!(i.get(k + 1), Some(b'/' | b'*')) => {}
            b'(' if !numeric => depth += 1,
            b')' if depth > 0 => depth -= 1,
            _ if is_word_byte(c) => {}
            _ => return (k, depth),
        }
    }
    (i.len(), depth)
}

/// The cursor over one file's bytes.
pub(super) struct Cursor<'a> {
    pub src: &'a [u8],
    pub pos: usize,
    pub file: &'a Path,
    /// (byte, its line, start of that line) of the last location asked
    /// for: locations are asked for in file order, so counting on from
    /// there keeps it linear.
    seen: std::cell::Cell<(usize, usize, usize)>,
}

/// What `skip_ws` saw.
pub(super) struct Gap {
    /// Bytes skipped.
    pub len: usize,
    /// Whether a newline was among them.
    pub newline: bool,
}

impl<'a> Cursor<'a> {
    pub fn new(src: &'a [u8], file: &'a Path) -> Cursor<'a> {
        Cursor { src, pos: 0, file, seen: std::cell::Cell::new((0, 1, 0)) }
    }

    pub fn rest(&self) -> &'a [u8] {
        &self.src[self.pos.min(self.src.len())..]
    }

    pub fn peek(&self) -> Option<u8> {
        self.src.get(self.pos).copied()
    }

    pub fn peek_at(&self, k: usize) -> Option<u8> {
        self.src.get(self.pos + k).copied()
    }

    fn advance_to(&mut self, rest: &[u8]) {
        self.pos = self.src.len() - rest.len();
    }

    /// Line and column (1-based, column in characters) of byte `pos`.
    pub fn line_col(&self, pos: usize) -> (usize, usize) {
        let pos = pos.min(self.src.len());
        let (mut from, mut line, mut start) = self.seen.get();
        if pos < from {
            (from, line, start) = (0, 1, 0);
        }
        let part = &self.src[from..pos];
        line += part.iter().filter(|&&c| c == b'\n').count();
        if let Some(p) = part.iter().rposition(|&c| c == b'\n') {
            start = from + p + 1;
        }
        self.seen.set((pos, line, start));
        let col = 1 + self.src[start..pos].iter().filter(|&&c| (c & 0xC0) != 0x80).count();
        (line, col)
    }

    /// A syntax error at byte `pos`.
    pub fn err_at(&self, pos: usize, expected: impl Into<String>, found: impl Into<String>) -> FoamError {
        let (line, col) = self.line_col(pos);
        FoamError::Syntax { file: self.file.to_path_buf(), line, col, expected: expected.into(), found: found.into() }
    }

    /// A syntax error at the cursor, naming what is there.
    pub fn err(&self, expected: impl Into<String>) -> FoamError {
        self.err_at(self.pos, expected, self.describe(self.pos))
    }

    /// A short description of what stands at `pos`, for messages.
    pub fn describe(&self, pos: usize) -> String {
        let rest = &self.src[pos.min(self.src.len())..];
        let Some(&c) = rest.first() else { return "end of file".to_string() };
        match c {
            b' ' | b'\t' => return "a space".to_string(),
            b'\n' | b'\r' => return "the end of the line".to_string(),
            b'(' | b')' | b'{' | b'}' | b'[' | b']' | b';' => return format!("`{}`", char::from(c)),
            _ => {}
        }
        if !(c.is_ascii_graphic() || c >= 0x80) {
            return format!("byte 0x{c:02x}");
        }
        let (mut n, _) = word_len(rest, false, false);
        if n == 0 {
            n = if c >= 0x80 { rest.iter().take_while(|&&b| b >= 0x80).count().min(4) } else { 1 };
        }
        let n = n.min(24);
        match std::str::from_utf8(&rest[..n]) {
            Ok(s) => format!("`{s}`"),
            Err(_) => format!("byte 0x{c:02x}"),
        }
    }

    /// Skip whitespace and comments.
    pub fn skip_ws(&mut self) -> Result<Gap, FoamError> {
        let start = self.pos;
        let mut newline = false;
        loop {
            let rest = self.rest();
            if let Ok((r, s)) = spaces(rest) {
                newline |= s.contains(&b'\n');
                self.advance_to(r);
            } else if let Ok((r, _)) = line_comment(rest) {
                self.advance_to(r);
            } else if rest.starts_with(b"/*") {
                match block_comment(rest) {
                    Ok((r, s)) => {
                        newline |= s.contains(&b'\n');
                        self.advance_to(r);
                    }
                    Err(_) => {
                        return Err(self.err_at(self.src.len(), "`*/` to close the comment", "end of file"));
                    }
                }
            } else {
                return Ok(Gap { len: self.pos - start, newline });
            }
        }
    }

    fn text(&self, start: usize, end: usize) -> Result<&'a str, FoamError> {
        std::str::from_utf8(&self.src[start..end]).map_err(|e| {
            let at = start + e.valid_up_to();
            self.err_at(at, "UTF-8 text", format!("byte 0x{:02x}", self.src[at]))
        })
    }

    /// A word (or number-like) run at the cursor; errors on unclosed `(`.
    pub fn word(&mut self, numeric: bool) -> Result<&'a str, FoamError> {
        self.run(numeric, false)
    }

    /// A variable name after `$`: a word that may hold `/` (`$/a/b`).
    pub fn var_word(&mut self) -> Result<&'a str, FoamError> {
        self.run(false, true)
    }

    fn run(&mut self, numeric: bool, slash: bool) -> Result<&'a str, FoamError> {
        let start = self.pos;
        let (n, depth) = word_len(self.rest(), numeric, slash);
        if depth > 0 {
            return Err(self.err_at(start + n, "`)` to close the `(` in a word", self.describe(start + n)));
        }
        self.pos += n;
        self.text(start, start + n)
    }

    /// A `"..."` string at the cursor (which is on the opening quote).
    /// Backslash rules follow OpenFOAM: `\"` is a quote, a backslash before a
    /// newline continues the line, every other backslash is kept.
    pub fn string(&mut self) -> Result<String, FoamError> {
        let open = self.pos;
        let body = &self.src[open + 1..];
        let mut out: Vec<u8> = Vec::new();
        let mut escaped = false;
        for (k, &c) in body.iter().enumerate() {
            match c {
                b'"' if !escaped => {
                    if let Err(e) = std::str::from_utf8(&body[..k]) {
                        let at = open + 1 + e.valid_up_to();
                        return Err(self.err_at(
                            at,
                            "UTF-8 text in the string",
                            format!("byte 0x{:02x}", self.src[at]),
                        ));
                    }
                    self.pos = open + 1 + k + 1;
                    // Only ASCII backslashes were dropped: still UTF-8.
                    return Ok(String::from_utf8_lossy(&out).into_owned());
                }
                b'"' | b'\n' if escaped => {
                    out.pop();
                    out.push(c);
                    escaped = false;
                }
                b'\\' => {
                    escaped = !escaped;
                    out.push(c);
                }
                _ => {
                    escaped = false;
                    out.push(c);
                }
            }
        }
        Err(self.err_at(self.src.len(), format!("`\"` to close the string opened at {}", self.at(open)), "end of file"))
    }

    /// `#{ ... #}` at the cursor.
    pub fn verbatim(&mut self) -> Result<&'a str, FoamError> {
        let open = self.pos;
        match verbatim(self.rest()) {
            Ok((r, body)) => {
                let start = open + 2;
                self.advance_to(r);
                self.text(start, start + body.len())
            }
            Err(_) => Err(self.err_at(
                self.src.len(),
                format!("`#}}` to close the verbatim text opened at {}", self.at(open)),
                "end of file",
            )),
        }
    }

    /// Raw text between balanced `{ }` at the cursor (on the `{`).
    pub fn braced(&mut self) -> Result<&'a str, FoamError> {
        let open = self.pos;
        let mut depth = 0usize;
        for (k, &c) in self.src[open..].iter().enumerate() {
            match c {
                b'{' => depth += 1,
                b'}' => {
                    depth -= 1;
                    if depth == 0 {
                        self.pos = open + k + 1;
                        return self.text(open + 1, open + k);
                    }
                }
                _ => {}
            }
        }
        Err(self.err_at(self.src.len(), format!("`}}` to close the `{{` opened at {}", self.at(open)), "end of file"))
    }

    /// `line:col` of `pos`, for messages.
    pub fn at(&self, pos: usize) -> String {
        let (l, c) = self.line_col(pos);
        format!("{l}:{c}")
    }
}
