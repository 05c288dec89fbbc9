pub mod env;
pub mod isosurface;
pub mod laplacian_bench;
pub mod melt;
pub mod parallel;

/// Write case files from embedded templates into `dir`: each `(relative
/// path, text)` with every `(placeholder, value)` of `subs` replaced, folders
/// created as needed. A failure gives the path it happened at.
pub fn write_templates(
    dir: &std::path::Path,
    templates: &[(&str, &str)],
    subs: &[(&str, &str)],
) -> Result<(), (std::path::PathBuf, std::io::Error)> {
    for (rel, text) in templates {
        let mut out = text.to_string();
        for (k, v) in subs {
            out = out.replace(k, v);
        }
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| (parent.to_path_buf(), e))?;
        }
        std::fs::write(&path, out).map_err(|e| (path.clone(), e))?;
    }
    Ok(())
}
