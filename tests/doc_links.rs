//! Every `docs/<file>.md#<anchor>` the code, the tests and the README name
//! points at a file of `docs/` and at a heading in it (GitHub's anchor
//! rule: lower case, punctuation dropped, spaces to hyphens).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

/// The anchors of a Markdown file's headings.
fn anchors(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix('#'))
        .map(|h| h.trim_start_matches('#').trim().to_lowercase())
        .map(|h| {
            h.chars()
                .filter(|c| c.is_ascii_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
                .map(|c| if c == ' ' { '-' } else { c })
                .collect()
        })
        .collect()
}

/// Every `docs/NAME.md` or `docs/NAME.md#anchor` in `text`, with its line.
fn links(text: &str) -> Vec<(usize, String, Option<String>)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("docs/") {
            let after = &rest[i + 5..];
            let name: String =
                after.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-').collect();
            let tail = &after[name.len()..];
            if let Some(t) = tail.strip_prefix(".md") {
                let anchor = t.strip_prefix('#').map(|a| {
                    a.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_').collect::<String>()
                });
                out.push((n + 1, name, anchor));
            }
            rest = after;
        }
    }
    out
}

#[test]
fn every_link_into_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut sources = Vec::new();
    files(&root.join("src"), "rs", &mut sources);
    files(&root.join("tests"), "rs", &mut sources);
    sources.push(root.join("README.md"));
    let mut broken = Vec::new();
    let mut checked = 0;
    for f in sources {
        let Ok(text) = std::fs::read_to_string(&f) else { continue };
        for (line, name, anchor) in links(&text) {
            // This file's own examples of the link shape.
            if f.ends_with("doc_links.rs") {
                continue;
            }
            checked += 1;
            let doc = root.join("docs").join(format!("{name}.md"));
            let Ok(body) = std::fs::read_to_string(&doc) else {
                broken.push(format!("{}:{line}: docs/{name}.md does not exist", f.display()));
                continue;
            };
            if let Some(a) = anchor.filter(|a| !a.is_empty()) {
                if !anchors(&body).contains(&a) {
                    broken.push(format!("{}:{line}: docs/{name}.md has no heading #{a}", f.display()));
                }
            }
        }
    }
    assert!(checked >= 20, "only {checked} links found: the scan is not reading the source");
    assert!(broken.is_empty(), "links into docs/ that point at nothing:\n{}", broken.join("\n"));
}

#[test]
fn the_anchor_rule_and_the_link_scan() {
    let a = anchors("# Title\n## Grid convergence (GCI)\n### Appendix A: numbers, and unit fixes\n");
    assert!(a.contains("grid-convergence-gci"), "{a:?}");
    assert!(a.contains("appendix-a-numbers-and-unit-fixes"), "{a:?}");
    let l = links("see docs/physics.md#darcy-damping, and docs/design.md.");
    assert_eq!(l[0], (1, "physics".into(), Some("darcy-damping".into())));
    assert_eq!(l[1], (1, "design".into(), None));
}
