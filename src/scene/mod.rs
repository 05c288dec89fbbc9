//! The scene: what the user writes (TOML), validated once into a typed,
//! resolved [`Scene`] that every stage and backend reads.

pub mod deposit;
pub mod flow;
pub mod locate;
pub mod material;
pub mod scan;
pub mod schema;
pub mod validate;

use crate::material::Material;
use std::path::{Path, PathBuf};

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
    #[error(transparent)]
    Parse(Box<ParseError>),
    #[error(transparent)]
    Invalid(Box<InvalidValue>),
    #[error(transparent)]
    ScanFile(Box<ScanFileError>),
}

/// The TOML did not parse or did not fit the schema.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}:{column}: {field}: {message}", file.display())]
pub struct ParseError {
    pub file: PathBuf,
    /// TOML path of the offending item (`laser.power`), or `(file)`.
    pub field: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// A value outside its allowed range.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}:{column}: {field} = {value}: {message}; allowed: {allowed}", file.display())]
pub struct InvalidValue {
    pub file: PathBuf,
    pub field: String,
    pub line: usize,
    pub column: usize,
    pub value: String,
    pub allowed: String,
    pub message: String,
}

/// The scan-path file named by the scene could not be used.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}:{column}: {field}: scan path file {}: {source}", file.display(), path.display())]
pub struct ScanFileError {
    pub file: PathBuf,
    pub field: String,
    pub line: usize,
    pub column: usize,
    pub path: PathBuf,
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl SceneError {
    /// The TOML path the error is about, where there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            SceneError::Parse(e) => Some(&e.field),
            SceneError::Invalid(e) => Some(&e.field),
            SceneError::ScanFile(e) => Some(&e.field),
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
        let source =
            std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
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
            let v = *v;
            match v.scan_file_error {
                Some((p, e)) => SceneError::ScanFile(Box::new(ScanFileError {
                    file: path.to_path_buf(),
                    field: v.field,
                    line,
                    column,
                    path: p,
                    source: e,
                })),
                None => SceneError::Invalid(Box::new(InvalidValue {
                    file: path.to_path_buf(),
                    field: v.field,
                    line,
                    column,
                    value: v.value,
                    allowed: v.allowed,
                    message: v.message,
                })),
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
    SceneError::Parse(Box::new(ParseError {
        file: path.to_path_buf(),
        field,
        line,
        column,
        message: e.message().trim().to_string(),
    }))
}

impl Scene {
    /// A refusal of one of this scene's values found after loading (e.g. a
    /// fixed time step above a stability limit), located in the file.
    pub fn invalid(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
        message: impl Into<String>,
    ) -> SceneError {
        let (line, column) = locate::line_col_of(&self.source, field);
        SceneError::Invalid(Box::new(InvalidValue {
            file: self.path.clone(),
            field: field.to_string(),
            line,
            column,
            value: value.to_string(),
            allowed: allowed.into(),
            message: message.into(),
        }))
    }
}
