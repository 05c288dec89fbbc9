//! The scene: what the user writes (TOML), validated once into a typed,
//! resolved [`Scene`] that every stage and backend reads.

pub mod locate;
pub mod material;
pub mod scan;
pub mod schema;
pub mod validate;

use std::path::{Path, PathBuf};

pub use material::{Gas, Material};
pub use scan::ScanPath;
pub use schema::SceneFile;

/// A scene that failed to load. Every variant names the file; field errors
/// name the TOML path, the line and column, the value and the allowed range.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}:{line}:{column}: {field}: {message}", file.display())]
    Parse {
        file: PathBuf,
        /// TOML path of the offending item (`laser.power`), or `(file)` for syntax errors.
        field: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{}:{line}:{column}: {field} = {value}: {message}; allowed: {allowed}", file.display())]
    Invalid {
        file: PathBuf,
        field: String,
        line: usize,
        column: usize,
        value: String,
        allowed: String,
        message: String,
    },
    #[error("{}:{line}:{column}: {field}: scan path file {}: {source}", file.display(), path.display())]
    ScanFile {
        file: PathBuf,
        field: String,
        line: usize,
        column: usize,
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl SceneError {
    /// The TOML path the error is about, where there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            SceneError::Parse { field, .. } | SceneError::Invalid { field, .. } | SceneError::ScanFile { field, .. } => {
                Some(field)
            }
            SceneError::Io { .. } => None,
        }
    }
}

/// A loaded, validated scene with its derived objects.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file it came from.
    pub path: PathBuf,
    /// The file's text (hashed into the run manifest).
    pub source: String,
    /// The file as written, defaults filled in.
    pub spec: SceneFile,
    /// The resolved material.
    pub material: Material,
    /// The scan path of layer 1 (later layers rotate it).
    pub scan: ScanPath,
}

impl Scene {
    /// Read, parse and validate a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let source = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
        Scene::from_str_at(&source, path)
    }

    /// Parse and validate scene text; `path` names it in errors and anchors
    /// relative file names (the scan-path file).
    pub fn from_str_at(source: &str, path: &Path) -> Result<Scene, SceneError> {
        let spec = parse(source, path)?;
        let material = Material::resolve(&spec.material);
        let base = path.parent().unwrap_or(Path::new("."));
        let scan = validate::validate(&spec, &material, base).map_err(|v| {
            let (line, column) = locate::line_col_of(source, &v.field);
            match v.scan_file_error {
                Some((p, e)) => SceneError::ScanFile { file: path.to_path_buf(), field: v.field, line, column, path: p, source: e },
                None => SceneError::Invalid {
                    file: path.to_path_buf(),
                    field: v.field,
                    line,
                    column,
                    value: v.value,
                    allowed: v.allowed,
                    message: v.message,
                },
            }
        })?;
        Ok(Scene { path: path.to_path_buf(), source: source.to_string(), spec, material, scan })
    }

    /// The scan path for 0-based layer `layer` (rotated about the domain centre).
    pub fn scan_for_layer(&self, layer: u32) -> ScanPath {
        let angle = (self.spec.scan.rotation_per_layer_deg * layer as f64).to_radians();
        if angle == 0.0 {
            return self.scan.clone();
        }
        let s = self.spec.domain.size;
        self.scan.rotated(angle, [0.5 * s[0], 0.5 * s[1]])
    }
}

fn parse(source: &str, path: &Path) -> Result<SceneFile, SceneError> {
    let de = toml::de::Deserializer::parse(source).map_err(|e| toml_error(source, path, "(file)".into(), &e))?;
    serde_path_to_error::deserialize::<_, SceneFile>(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        toml_error(source, path, field, &inner)
    })
}

fn toml_error(source: &str, path: &Path, field: String, e: &toml::de::Error) -> SceneError {
    let (line, column) = match e.span() {
        Some(span) => locate::offset_to_line_col(source, span.start),
        None => locate::line_col_of(source, &field),
    };
    let field = if field == "." || field.is_empty() || field == "(file)" {
        e.span().and_then(|s| locate::path_at_offset(source, s.start)).unwrap_or_else(|| "(file)".to_string())
    } else {
        field
    };
    SceneError::Parse { file: path.to_path_buf(), field, line, column, message: e.message().trim().to_string() }
}

impl Scene {
    /// A refusal of one of this scene's values found after loading (e.g. a
    /// fixed time step above a stability limit), located in the file.
    pub fn invalid(&self, field: &str, value: impl std::fmt::Display, allowed: impl Into<String>, message: impl Into<String>) -> SceneError {
        let (line, column) = locate::line_col_of(&self.source, field);
        SceneError::Invalid {
            file: self.path.clone(),
            field: field.to_string(),
            line,
            column,
            value: value.to_string(),
            allowed: allowed.into(),
            message: message.into(),
        }
    }
}
