//! The value model: tokens ([`Value`]), ordered dictionaries ([`Dict`]) and
//! their entries ([`Entry`]).

use super::regex::Regex;

/// Dimension exponents in OpenFOAM's order: mass, length, time,
/// temperature, moles, current, luminous intensity. A five-entry set in a
/// file is read with the last two zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dimensions(pub [f64; 7]);

impl Dimensions {
    /// Dimensionless.
    pub const NONE: Dimensions = Dimensions([0.0; 7]);
}

/// One token (or one bracketed group) of an entry's value.
///
/// Lists are kept in a canonical form so that equal text gives equal values:
/// a list of numbers is [`Value::Scalars`], a non-empty list whose items are
/// all three-number lists is [`Value::Vectors`], any other list (the empty
/// one too) is [`Value::List`]. Build lists with [`Value::list`], which
/// applies these rules. A count before a list (`3(1 2 3)`) is checked and
/// dropped.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number. OpenFOAM labels and scalars are both held as `f64`; integers
    /// are exact up to 2^53 (an integer literal beyond that is kept as a
    /// [`Value::Word`] so that no digit is lost).
    Num(f64),
    /// A bare word: `Gauss`, `uniform`, `List<scalar>`, `div(phi,U)`, `yes`.
    Word(String),
    /// A double-quoted string, without its quotes (`\"` read as `"`).
    Str(String),
    /// A `$name` / `${name}` reference; holds the text after `$` (so
    /// `:a.b` or `{a.b}`). [`super::FoamFile::expand`] replaces those it can
    /// resolve.
    Var(String),
    /// A `#name` directive inside a value (`#calc`, `#eval`, `#codeStream`),
    /// recorded, never executed. Holds the name without `#`.
    Directive(String),
    /// `#{ ... #}` verbatim text (the part between the markers).
    Verbatim(String),
    /// `{ ... }` raw text right after `#eval` (the part between the braces).
    Braced(String),
    /// A numeric dimension set `[0 2 -1 0 0 0 0]`.
    Dims(Dimensions),
    /// A named-unit dimension set `[m^2 s^-1]`: the text between the brackets.
    Units(String),
    /// A punctuation token standing alone: `,` `=` `+` `-` `*` `/` `:`.
    Punct(char),
    /// A list of numbers `(1 2.5 3)`; a vector `(0 0 1)` is one of length 3.
    Scalars(Vec<f64>),
    /// A list of three-number lists `((0 0 0) (1 0 0))`.
    Vectors(Vec<[f64; 3]>),
    /// Any other list: words, mixed items, dictionaries, nested lists.
    List(Vec<Value>),
    /// A `{ ... }` dictionary inside a list or a value (`(walls { type wall; })`).
    Dict(Dict),
}

impl Value {
    /// A list of `items` in canonical form (see [`Value`]).
    pub fn list(items: Vec<Value>) -> Value {
        if items.is_empty() {
            return Value::List(items);
        }
        if items.iter().all(|v| matches!(v, Value::Num(_))) {
            return Value::Scalars(items.iter().filter_map(Value::as_f64).collect());
        }
        if items.iter().all(|v| v.as_vector().is_some()) {
            return Value::Vectors(items.iter().filter_map(Value::as_vector).collect());
        }
        Value::List(items)
    }

    /// The number, if this is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Num(x) => Some(*x),
            _ => None,
        }
    }

    /// The number as an integer, if it is integral and fits.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Num(x) if x.fract() == 0.0 && x.abs() < 9.0e15 => Some(*x as i64),
            _ => None,
        }
    }

    /// The word or string text.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Word(s) | Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// A three-number list as a vector.
    pub fn as_vector(&self) -> Option<[f64; 3]> {
        match self {
            Value::Scalars(v) if v.len() == 3 => Some([v[0], v[1], v[2]]),
            _ => None,
        }
    }

    /// OpenFOAM's switch words (`yes/no`, `on/off`, `true/false`, `y/n`, `none`).
    pub fn as_bool(&self) -> Option<bool> {
        match self.as_str()? {
            "yes" | "on" | "true" | "y" | "t" => Some(true),
            "no" | "off" | "false" | "n" | "f" | "none" => Some(false),
            _ => None,
        }
    }

    /// The dictionary, if this is one.
    pub fn as_dict(&self) -> Option<&Dict> {
        match self {
            Value::Dict(d) => Some(d),
            _ => None,
        }
    }
}

/// An entry's keyword: a bare word or a quoted one. OpenFOAM treats a quoted
/// keyword as a regular expression (`".*"`, `"(U|k)Final"`); a lookup tries
/// literal keys first, then the patterns from last to first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Key {
    /// `nu`, `div(phi,U)`.
    Word(String),
    /// `"wall.*"`: the text between the quotes.
    Pattern(String),
}

impl Key {
    /// The keyword's text (without quotes).
    pub fn as_str(&self) -> &str {
        match self {
            Key::Word(s) | Key::Pattern(s) => s,
        }
    }

    /// Whether `name` matches: equal text, or a full match of the pattern.
    pub fn matches(&self, name: &str) -> bool {
        match self {
            Key::Word(s) => s == name,
            Key::Pattern(p) => p == name || Regex::new(p).is_some_and(|r| r.is_match(name)),
        }
    }
}

impl From<&str> for Key {
    fn from(s: &str) -> Key {
        Key::Word(s.to_string())
    }
}

/// What a keyed entry holds.
#[derive(Debug, Clone, PartialEq)]
pub enum EntryValue {
    /// `key token token ...;` (possibly no tokens: `key ;`).
    Tokens(Vec<Value>),
    /// `key { ... }`.
    Dict(Dict),
}

impl EntryValue {
    /// The sub-dictionary.
    pub fn as_dict(&self) -> Option<&Dict> {
        match self {
            EntryValue::Dict(d) => Some(d),
            EntryValue::Tokens(_) => None,
        }
    }

    /// The tokens.
    pub fn as_tokens(&self) -> Option<&[Value]> {
        match self {
            EntryValue::Tokens(t) => Some(t),
            EntryValue::Dict(_) => None,
        }
    }

    /// The only token, for one-token values like `nCorrectors 2;`.
    pub fn single(&self) -> Option<&Value> {
        match self.as_tokens()? {
            [v] => Some(v),
            _ => None,
        }
    }
}

/// One entry of a dictionary, in file order.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// `key value;` or `key { ... }`.
    Keyed(Key, EntryValue),
    /// A dictionary-level directive with the values on its line, recorded
    /// and not executed: `#include "file"` is `("include", [Str("file")])`,
    /// `#includeEtc`, `#includeFunc`, `#remove`, `#inputMode`, `#if`...
    Directive(String, Vec<Value>),
    /// A dictionary-level `$name;` (copy the entries of dictionary `name`
    /// here); holds the text after `$`.
    Macro(String),
}

/// Where an entry started in its file (1-based); zero when built in code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Loc {
    /// Line, from 1.
    pub line: u32,
    /// Column in characters, from 1.
    pub col: u32,
}

/// An ordered dictionary: entries keep file order; lookups return the last
/// entry of a key (as OpenFOAM's later-overrides-earlier rule), then try the
/// pattern keys. Equality compares the entries only, not their locations.
#[derive(Debug, Clone, Default)]
pub struct Dict {
    entries: Vec<Entry>,
    locs: Vec<Loc>,
}

impl PartialEq for Dict {
    fn eq(&self, other: &Dict) -> bool {
        self.entries == other.entries
    }
}

impl Dict {
    /// An empty dictionary.
    pub fn new() -> Dict {
        Dict::default()
    }

    /// The entries in order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Number of entries (directives and macros included).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The keyed entries in order, as (key, value).
    pub fn iter(&self) -> impl Iterator<Item = (&Key, &EntryValue)> {
        self.entries.iter().filter_map(|e| match e {
            Entry::Keyed(k, v) => Some((k, v)),
            _ => None,
        })
    }

    /// Append an entry (no replacement).
    pub fn push(&mut self, entry: Entry) {
        self.push_at(entry, Loc::default());
    }

    pub(super) fn push_at(&mut self, entry: Entry, loc: Loc) {
        self.entries.push(entry);
        self.locs.push(loc);
    }

    /// The entries with their locations, consumed.
    pub fn into_parts(self) -> impl Iterator<Item = (Entry, Loc)> {
        let n = self.entries.len();
        self.entries.into_iter().zip(self.locs.into_iter().chain(std::iter::repeat(Loc::default())).take(n))
    }

    /// The locations of the entries, in order.
    pub fn locs(&self) -> impl Iterator<Item = Loc> + '_ {
        self.locs.iter().copied().chain(std::iter::repeat(Loc::default())).take(self.entries.len())
    }

    pub(super) fn insert_at(&mut self, key: Key, value: EntryValue, loc: Loc) {
        match self.position_exact(&key) {
            Some(i) => {
                self.entries[i] = Entry::Keyed(key, value);
                if let Some(l) = self.locs.get_mut(i) {
                    *l = loc;
                }
            }
            None => self.push_at(Entry::Keyed(key, value), loc),
        }
    }

    /// Set `key` to `value`: replaces the last entry with this exact key in
    /// place, or appends.
    pub fn insert(&mut self, key: impl Into<Key>, value: EntryValue) {
        let key = key.into();
        match self.position_exact(&key) {
            Some(i) => self.entries[i] = Entry::Keyed(key, value),
            None => self.push(Entry::Keyed(key, value)),
        }
    }

    /// Set `key` to a token sequence.
    pub fn set(&mut self, key: &str, tokens: Vec<Value>) {
        self.insert(key, EntryValue::Tokens(tokens));
    }

    /// Remove every entry with this exact key; returns whether any was there.
    pub fn remove(&mut self, key: &str) -> bool {
        let before = self.entries.len();
        let keep: Vec<bool> =
            self.entries.iter().map(|e| !matches!(e, Entry::Keyed(k, _) if k.as_str() == key)).collect();
        let mut it = keep.iter();
        self.entries.retain(|_| *it.next().unwrap_or(&true));
        let mut it = keep.iter();
        self.locs.retain(|_| *it.next().unwrap_or(&true));
        self.entries.len() != before
    }

    fn position_exact(&self, key: &Key) -> Option<usize> {
        self.entries.iter().rposition(|e| matches!(e, Entry::Keyed(k, _) if k == key))
    }

    fn position(&self, name: &str) -> Option<usize> {
        let literal = self.entries.iter().rposition(|e| matches!(e, Entry::Keyed(k, _) if k.as_str() == name));
        literal.or_else(|| {
            self.entries.iter().rposition(|e| matches!(e, Entry::Keyed(k @ Key::Pattern(_), _) if k.matches(name)))
        })
    }

    /// The value of `key` (literal keys first, then patterns, last first).
    pub fn get(&self, key: &str) -> Option<&EntryValue> {
        match &self.entries[self.position(key)?] {
            Entry::Keyed(_, v) => Some(v),
            _ => None,
        }
    }

    /// Mutable access to the value of `key`.
    pub fn get_mut(&mut self, key: &str) -> Option<&mut EntryValue> {
        let i = self.position(key)?;
        match &mut self.entries[i] {
            Entry::Keyed(_, v) => Some(v),
            _ => None,
        }
    }

    /// Where the entry for `key` started in its file.
    pub fn loc(&self, key: &str) -> Option<Loc> {
        self.position(key).and_then(|i| self.locs.get(i).copied())
    }

    /// The value at a `/`-separated path of sub-dictionaries:
    /// `"PIMPLE/nCorrectors"`, `"boundaryField/walls/type"`.
    pub fn lookup(&self, path: &str) -> Option<&EntryValue> {
        let mut parts = path.split('/').filter(|p| !p.is_empty());
        let mut cur = self.get(parts.next()?)?;
        for p in parts {
            cur = cur.as_dict()?.get(p)?;
        }
        Some(cur)
    }

    /// The sub-dictionary at `path`.
    pub fn dict(&self, path: &str) -> Option<&Dict> {
        self.lookup(path)?.as_dict()
    }

    /// The tokens at `path`.
    pub fn tokens(&self, path: &str) -> Option<&[Value]> {
        self.lookup(path)?.as_tokens()
    }

    /// The single token at `path`.
    pub fn value(&self, path: &str) -> Option<&Value> {
        self.lookup(path)?.single()
    }

    /// The number at `path` (`nCorrectors 2;`).
    pub fn f64(&self, path: &str) -> Option<f64> {
        self.value(path)?.as_f64()
    }

    /// The word or string at `path`.
    pub fn word(&self, path: &str) -> Option<&str> {
        self.value(path)?.as_str()
    }

    /// A dimensioned value at `path`: `nu [0 2 -1 0 0 0 0] 1e-6;` or the
    /// older `nu nu [0 2 -1 0 0 0 0] 1e-6;`.
    pub fn dimensioned(&self, path: &str) -> Option<(Dimensions, f64)> {
        match self.tokens(path)? {
            [Value::Dims(d), Value::Num(x)] | [Value::Word(_), Value::Dims(d), Value::Num(x)] => Some((*d, *x)),
            _ => None,
        }
    }
}
