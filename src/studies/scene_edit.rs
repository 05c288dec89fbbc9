//! Studies run a scene with a few values changed (cell size, time step,
//! material knobs): the scene's TOML text is edited with `toml_edit` and
//! loaded again, so every changed value passes the same validation as a
//! user's file and a refusal names the file, the field and the allowed range.

use crate::scene::{ParseError, Scene, SceneError};

/// A value to set at a dotted TOML path (`mesh.cell_size`, `material.gas.density`).
#[derive(Debug, Clone, PartialEq)]
pub enum SetValue {
    Float(f64),
    Int(i64),
    Str(String),
    Bool(bool),
}

impl From<f64> for SetValue {
    fn from(v: f64) -> Self {
        SetValue::Float(v)
    }
}

impl From<&str> for SetValue {
    fn from(v: &str) -> Self {
        SetValue::Str(v.to_string())
    }
}

impl From<bool> for SetValue {
    fn from(v: bool) -> Self {
        SetValue::Bool(v)
    }
}

/// The scene with each `(path, value)` set (tables created where missing),
/// validated again. The scene keeps its file name (errors name it) and its
/// directory (relative scan-path files still resolve).
pub fn with_values(scene: &Scene, sets: &[(&str, SetValue)]) -> Result<Scene, SceneError> {
    let mut doc: toml_edit::DocumentMut = scene.source.parse().map_err(|e: toml_edit::TomlError| {
        SceneError::Parse(Box::new(ParseError {
            file: scene.path.clone(),
            field: "(file)".into(),
            line: 0,
            column: 0,
            message: e.to_string(),
        }))
    })?;
    for (path, v) in sets {
        let keys: Vec<&str> = path.split('.').collect();
        let (last, tables) = keys.split_last().unwrap_or((&"", &[]));
        let mut item = doc.as_item_mut();
        for k in tables {
            if item.get(k).is_none() {
                item[k] = toml_edit::table();
                if let Some(t) = item[k].as_table_mut() {
                    t.set_implicit(true);
                }
            }
            item = &mut item[k];
        }
        item[last] = match v {
            SetValue::Float(x) => toml_edit::value(*x),
            SetValue::Int(i) => toml_edit::value(*i),
            SetValue::Str(s) => toml_edit::value(s.as_str()),
            SetValue::Bool(b) => toml_edit::value(*b),
        };
    }
    Scene::from_str_at(&doc.to_string(), &scene.path)
}
