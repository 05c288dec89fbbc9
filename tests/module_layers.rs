//! The crate's import rule (docs/design.md, "What each module may import"):
//! every top-level module names only the modules of the layers below it.
//! The test reads the source and fails on any `crate::<module>` path (a
//! `use`, a qualified call or a doc link) that runs against the table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Module -> the modules it may name. The order is the layering: a module
/// may name only modules listed before it (mesh and material first).
const ALLOWED: &[(&str, &[&str])] = &[
    ("mesh", &[]),
    ("material", &[]),
    ("formats", &["mesh"]),
    ("scene", &["mesh", "material", "formats"]),
    ("geometry", &["mesh", "material", "formats", "scene"]),
    ("native", &["mesh", "material", "scene"]),
    ("engines", &["mesh", "material", "formats", "scene", "geometry"]),
    ("report", &["mesh", "material", "formats", "scene", "geometry"]),
    ("pipeline", &["mesh", "material", "formats", "scene", "geometry", "native", "engines", "report"]),
    ("studies", &["mesh", "material", "formats", "scene", "geometry", "native", "engines", "report", "pipeline"]),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `crate::<name>` in `text`, with its line number.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            let before = rest[..i].chars().last();
            let after = &rest[i + "crate::".len()..];
            let name: String = after.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            // `slmsim_crate::x` or `$crate::` are not this crate's paths.
            if !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') && !name.is_empty() {
                found.push((n + 1, name));
            }
            rest = after;
        }
    }
    found
}

#[test]
fn every_module_imports_only_the_layers_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let table: BTreeMap<&str, &[&str]> = ALLOWED.iter().copied().collect();
    let mut broken = Vec::new();
    let mut checked = 0usize;
    for (module, allowed) in ALLOWED {
        let mut files = Vec::new();
        rust_files(&src.join(module), &mut files);
        let single = src.join(format!("{module}.rs"));
        if single.is_file() {
            files.push(single);
        }
        assert!(!files.is_empty(), "module {module} has no source under {}", src.display());
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            for (line, name) in crate_paths(&text) {
                checked += 1;
                if name == *module || !table.contains_key(name.as_str()) {
                    continue;
                }
                if !allowed.contains(&name.as_str()) {
                    broken.push(format!("{}:{line}: {module} names crate::{name}", f.display()));
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} crate:: paths found: the scan is not reading the source");
    assert!(broken.is_empty(), "imports against the layering:\n{}", broken.join("\n"));
}

#[test]
fn the_scan_finds_a_forbidden_path() {
    // The scanner itself: a path inside a comment or a doc link counts, a
    // path of another crate does not.
    let text =
        "use crate::native::Grid;\n/// see [`crate::pipeline::run`]\nlet x = $crate::mesh::y; foo_crate::scene::z;";
    let names: Vec<String> = crate_paths(text).into_iter().map(|(_, n)| n).collect();
    assert_eq!(names, ["native", "pipeline"]);
}
