//! Finding where a TOML path (`laser.power`, `domain.size[2]`) sits in the
//! scene text, for error messages.

/// 1-based line and column of a byte offset.
pub fn offset_to_line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// The dotted TOML path of the `key = value` line at byte `offset`, from
/// the nearest `[table]` header above it (for syntax errors such as a
/// duplicate key, which the parser reports without a path).
pub fn path_at_offset(source: &str, offset: usize) -> Option<String> {
    let offset = offset.min(source.len());
    let line_start = source[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = source[line_start..].lines().next().unwrap_or("");
    let key = line.split('=').next()?.trim();
    if key.is_empty() || line.trim_start().starts_with('[') || !line.contains('=') {
        return None;
    }
    let table = source[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !key.is_empty() {
            out.push(Step::Key(key));
        }
        for idx in rest.split('[').filter(|s| !s.is_empty()) {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                out.push(Step::Index(i));
            }
        }
    }
    out
}

/// Line and column of the item at `path`, or of its deepest existing parent;
/// (1, 1) when nothing matches (a missing top-level section).
pub fn line_col_of(source: &str, path: &str) -> (usize, usize) {
    let Ok(doc) = toml_edit::Document::parse(source.to_string()) else {
        return (1, 1);
    };
    let mut span: Option<std::ops::Range<usize>> = None;
    let mut item: Option<&toml_edit::Item> = None;
    let mut value: Option<&toml_edit::Value> = None;
    let table = doc.as_table();
    for step in steps(path) {
        match step {
            Step::Key(k) => {
                let next_item = match (item, value) {
                    (None, None) => table.get(k),
                    (Some(it), _) => it.as_table_like().and_then(|t| t.get(k)),
                    (None, Some(_)) => None,
                };
                if let Some(it) = next_item {
                    if let Some(s) = it.span().or_else(|| table_key_span(table, k)) {
                        span = Some(s);
                    }
                    item = Some(it);
                    value = None;
                    continue;
                }
                let next_val = value.and_then(|v| v.as_inline_table()).and_then(|t| t.get(k));
                match next_val {
                    Some(v) => {
                        if let Some(s) = v.span() {
                            span = Some(s);
                        }
                        value = Some(v);
                        item = None;
                    }
                    None => break,
                }
            }
            Step::Index(i) => {
                let arr = match (item, value) {
                    (Some(it), _) => it.as_array(),
                    (None, Some(v)) => v.as_array(),
                    _ => None,
                };
                match arr.and_then(|a| a.get(i)) {
                    Some(v) => {
                        if let Some(s) = v.span() {
                            span = Some(s);
                        }
                        value = Some(v);
                        item = None;
                    }
                    None => break,
                }
            }
        }
    }
    match span {
        Some(s) => offset_to_line_col(source, s.start),
        None => (1, 1),
    }
}

fn table_key_span(table: &toml_edit::Table, key: &str) -> Option<std::ops::Range<usize>> {
    table.key(key).and_then(|k| k.span())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_values_and_array_elements() {
        let src = "[domain]\nsize = [1.0, 2.0, 3.0]\n\n[laser]\npower = -5.0\nx = { a = 1 }\n";
        assert_eq!(line_col_of(src, "laser.power"), (5, 9));
        assert_eq!(line_col_of(src, "domain.size[2]"), (2, 19));
        assert_eq!(line_col_of(src, "laser.x.a"), (6, 11));
        // A missing leaf falls back to its parent.
        assert_eq!(line_col_of(src, "laser.radius").0, 4);
    }
}
