//! The bad-scene corpus: every file in tests/bad-scenes is refused by
//! `slmsim check` with exit code 2 and a message that names the field (its
//! `# expect-field:` line) and the location, never with a panic.

use std::path::PathBuf;
use std::process::Command;

fn corpus() -> Vec<(PathBuf, String, Option<String>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad-scenes");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .expect("tests/bad-scenes exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("readable");
            let grab = |tag: &str| text.lines().find_map(|l| l.strip_prefix(tag).map(|s| s.trim().to_string()));
            let field = grab("# expect-field:").unwrap_or_else(|| panic!("{} has no expect-field line", p.display()));
            (p, field, grab("# expect-text:"))
        })
        .collect();
    out.sort();
    out
}

#[test]
fn corpus_has_at_least_thirty_files() {
    assert!(corpus().len() >= 30, "only {} bad scenes", corpus().len());
}

#[test]
fn every_bad_scene_is_refused_by_the_library_naming_the_field() {
    for (path, field, text) in corpus() {
        let err = match slmsim::scene::Scene::load(&path) {
            Err(e) => e.to_string(),
            Ok(scene) => match slmsim::pipeline::plan::Plan::new(&scene) {
                Err(e) => e.to_string(),
                // A scene with powder is also checked by the deposit plan
                // (Rayleigh time step, STL floor), as `slmsim check` does.
                Ok(plan) if scene.spec.powder.is_some() => {
                    match slmsim::pipeline::deposit::plan_deposit(&scene, &plan.grid, 1) {
                        Err(e) => e.to_string(),
                        Ok(_) => panic!("{} was accepted", path.display()),
                    }
                }
                Ok(_) => panic!("{} was accepted", path.display()),
            },
        };
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        assert!(err.contains(name), "{}: message does not name the file: {err}", path.display());
        assert!(err.contains(&field), "{}: message does not name `{field}`: {err}", path.display());
        if let Some(t) = text {
            assert!(err.contains(&t), "{}: message lacks `{t}`: {err}", path.display());
        }
        // file:line:column: prefix
        let after = err.split(name).nth(1).unwrap_or_default();
        assert!(
            after.starts_with(':') && after[1..].chars().next().is_some_and(|c| c.is_ascii_digit()),
            "{}: no line number: {err}",
            path.display()
        );
    }
}

#[test]
fn cli_check_exits_2_without_panicking() {
    for (path, field, _) in corpus() {
        let out = Command::new(env!("CARGO_BIN_EXE_slmsim")).arg("check").arg(&path).output().expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: exit {:?}, stderr {stderr}", path.display(), out.status.code());
        assert!(!stderr.contains("panicked"), "{}: panic: {stderr}", path.display());
        assert!(stderr.contains(&field), "{}: stderr does not name `{field}`: {stderr}", path.display());
    }
}

/// Every scene shipped in scenes/ is valid (the paper's scenes too).
#[test]
fn every_shipped_scene_checks() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("scenes/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|x| x == "toml") {
            let out =
                Command::new(env!("CARGO_BIN_EXE_slmsim")).args(["check", "--json"]).arg(&path).output().expect("runs");
            assert!(out.status.success(), "{}: {}", path.display(), String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
            assert!(v["plan"]["steps"].as_u64().is_some_and(|s| s > 0), "{}", path.display());
            n += 1;
        }
    }
    assert!(n >= 10, "only {n} scenes shipped");
}
