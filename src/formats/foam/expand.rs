//! `$name` expansion against the file's own entries (see
//! [`super::FoamFile::expand`]).
//!
//! The dictionaries are rebuilt entry by entry, in file order, on a stack
//! of the dictionaries being built; a reference is resolved against that
//! stack, so it sees the (already expanded) entries before it, in its own
//! dictionary and the enclosing ones, as OpenFOAM's reading does.

use super::value::{Dict, Entry, EntryValue, Value};

pub(super) fn expand(body: &mut Dict) -> Vec<String> {
    let src = std::mem::take(body);
    let mut ex = Ex { stack: vec![Dict::new()], unresolved: Vec::new() };
    ex.entries(src);
    *body = ex.stack.pop().unwrap_or_default();
    ex.unresolved
}

struct Ex {
    stack: Vec<Dict>,
    unresolved: Vec<String>,
}

/// `name` in `d`: literally, or as `a.b` descending into `a`.
fn dotted<'d>(d: &'d Dict, name: &str) -> Option<&'d EntryValue> {
    if let Some(v) = d.get(name) {
        return Some(v);
    }
    for (i, _) in name.match_indices('.') {
        if let Some(EntryValue::Dict(sub)) = d.get(&name[..i]) {
            if let Some(v) = dotted(sub, &name[i + 1..]) {
                return Some(v);
            }
        }
    }
    None
}

/// A `/`-separated path from `d`.
fn slashed<'d>(d: &'d Dict, path: &str) -> Option<&'d EntryValue> {
    d.lookup(path)
}

impl Ex {
    fn top(&mut self) -> &mut Dict {
        if self.stack.is_empty() {
            self.stack.push(Dict::new());
        }
        let n = self.stack.len() - 1;
        &mut self.stack[n]
    }

    fn entries(&mut self, src: Dict) {
        for (e, loc) in src.into_parts() {
            match e {
                Entry::Keyed(k, EntryValue::Dict(d)) => {
                    let d = self.sub(d);
                    self.top().insert_at(k, EntryValue::Dict(d), loc);
                }
                Entry::Keyed(k, EntryValue::Tokens(t)) => {
                    let v = self.tokens(t);
                    self.top().insert_at(k, v, loc);
                }
                Entry::Macro(name) => match self.resolve(&name) {
                    Some(EntryValue::Dict(d)) => {
                        for (e, l) in d.into_parts() {
                            match e {
                                Entry::Keyed(k, v) => self.top().insert_at(k, v, l),
                                other => self.top().push_at(other, l),
                            }
                        }
                    }
                    _ => {
                        self.unresolved.push(name.clone());
                        self.top().push_at(Entry::Macro(name), loc);
                    }
                },
                Entry::Directive(..) => self.top().push_at(e, loc),
            }
        }
    }

    fn sub(&mut self, d: Dict) -> Dict {
        self.stack.push(Dict::new());
        self.entries(d);
        self.stack.pop().unwrap_or_default()
    }

    fn tokens(&mut self, t: Vec<Value>) -> EntryValue {
        if let [Value::Var(name)] = t.as_slice() {
            if let Some(EntryValue::Dict(d)) = self.resolve(name) {
                return EntryValue::Dict(d);
            }
        }
        EntryValue::Tokens(self.values(t))
    }

    fn values(&mut self, t: Vec<Value>) -> Vec<Value> {
        let mut out = Vec::with_capacity(t.len());
        for v in t {
            match v {
                Value::Var(name) => match self.resolve(&name) {
                    Some(EntryValue::Tokens(r)) => out.extend(r),
                    Some(EntryValue::Dict(d)) => out.push(Value::Dict(d)),
                    None => {
                        self.unresolved.push(name.clone());
                        out.push(Value::Var(name));
                    }
                },
                Value::List(items) => {
                    let items = self.values(items);
                    out.push(Value::list(items));
                }
                Value::Dict(d) => {
                    let d = self.sub(d);
                    out.push(Value::Dict(d));
                }
                other => out.push(other),
            }
        }
        out
    }

    /// What `$name` stands for (`name` is the text after `$`).
    fn resolve(&self, name: &str) -> Option<EntryValue> {
        let name = name.strip_prefix('{').and_then(|n| n.strip_suffix('}')).unwrap_or(name);
        if name.is_empty() || name.contains(":-") {
            return None;
        }
        let top = self.stack.len().checked_sub(1)?;
        let found = if let Some(rest) = name.strip_prefix('/') {
            slashed(&self.stack[0], rest)
        } else if let Some(rest) = name.strip_prefix(':') {
            dotted(&self.stack[0], rest)
        } else if name.starts_with('.') {
            let dots = name.bytes().take_while(|&c| c == b'.').count();
            let level = top.saturating_sub(dots - 1);
            let rest = &name[dots..];
            (0..=level).rev().find_map(|l| dotted(&self.stack[l], rest))
        } else if name.contains('/') {
            (0..=top).rev().find_map(|l| slashed(&self.stack[l], name))
        } else {
            (0..=top).rev().find_map(|l| dotted(&self.stack[l], name))
        };
        found.cloned()
    }
}
