//! Loading and saving scenes: JSON scene files (format in `docs/scene.md`, schema in
//! `schemas/scene.schema.json`) and the challenge's `object_list.txt` through [`super::import`].
//!
//! Every error names the **file**, the **line/column or JSON path** of the bad value, and **what is
//! wrong**: syntax and type errors come from `serde_json` through `serde_path_to_error` (line, column
//! and path); semantic problems (duplicate ids, sizes not positive and finite, non-finite numbers,
//! empty labels) from [`validate_scene`], with the JSON path of the value.
//!
//! ```no_run
//! use embodied_nav_mcp::sim::scene_io::{load_scene, save_scene};
//! let scene = load_scene(std::path::Path::new("fixtures/scenes/living_room.json"))?;
//! save_scene(std::path::Path::new("/tmp/copy.json"), &scene)?;
//! # Ok::<(), embodied_nav_mcp::sim::scene_io::SceneError>(())
//! ```

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use super::import::{self, ImportError};
use super::scene::Scene;

/// Why a scene could not be loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read or written.
    #[error("{path}: {action}: {source}")]
    Io {
        path: String,
        action: &'static str,
        source: std::io::Error,
    },
    /// The JSON is malformed or a value has the wrong type or an unknown field.
    #[error("{path}:{line}:{column}: {kind} at `{json_path}`: {message}")]
    Json {
        path: String,
        line: usize,
        column: usize,
        /// Where in the document, e.g. `objects[3].size[1]` (`.` for the root).
        json_path: String,
        /// "syntax error", "wrong value" or "unexpected end of file".
        kind: &'static str,
        message: String,
    },
    /// The JSON parsed but describes an impossible scene; `message` lists every problem with its
    /// JSON path.
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    /// An `object_list.txt` that the importer rejected (its message names the line).
    #[error("{path}: {source}")]
    Import { path: String, source: ImportError },
}

/// One semantic problem in a scene, at a JSON path.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// e.g. `objects[3].size[1]`.
    pub json_path: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at `{}`: {}", self.json_path, self.message)
    }
}

/// Load a scene JSON, or an `object_list.txt` or VLA-3D object CSV (by extension `.txt` or `.csv`,
/// through the importer, named after the file stem, spawn at the origin), and validate it.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: shown.clone(),
        action: "cannot read",
        source,
    })?;
    let is_list = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("txt") || e.eq_ignore_ascii_case("csv"));
    if is_list {
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "imported".into());
        let scene = import::import_object_list(&text, None, &name).map_err(|source| {
            SceneError::Import {
                path: shown.clone(),
                source,
            }
        })?;
        check(&shown, &scene)?;
        Ok(scene)
    } else {
        parse_scene_json(&text, &shown)
    }
}

/// Parse and validate scene JSON; `origin` names the source in errors (a file path).
pub fn parse_scene_json(text: &str, origin: &str) -> Result<Scene, SceneError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let scene: Scene = serde_path_to_error::deserialize(&mut de).map_err(|err| {
        let json_path = err.path().to_string();
        json_error(origin, json_path, err.into_inner())
    })?;
    // Trailing garbage after the document is an error too; it belongs to no path.
    de.end().map_err(|e| json_error(origin, ".".into(), e))?;
    check(origin, &scene)?;
    Ok(scene)
}

fn json_error(origin: &str, json_path: String, inner: serde_json::Error) -> SceneError {
    let kind = match inner.classify() {
        serde_json::error::Category::Syntax => "syntax error",
        serde_json::error::Category::Eof => "unexpected end of file",
        serde_json::error::Category::Data | serde_json::error::Category::Io => "wrong value",
    };
    let mut message = inner.to_string();
    // serde_json appends the position; it is reported in front instead.
    if let Some(i) = message.rfind(" at line ") {
        message.truncate(i);
    }
    SceneError::Json {
        path: origin.to_string(),
        line: inner.line(),
        column: inner.column(),
        json_path,
        kind,
        message,
    }
}

fn check(origin: &str, scene: &Scene) -> Result<(), SceneError> {
    let problems = validate_scene(scene);
    if problems.is_empty() {
        return Ok(());
    }
    let listed: Vec<String> = problems.iter().map(Problem::to_string).collect();
    Err(SceneError::Invalid {
        path: origin.to_string(),
        message: format!("invalid scene: {}", listed.join("; ")),
    })
}

/// Write a scene as pretty JSON (validated first, so a saved file always loads).
pub fn save_scene(path: &Path, scene: &Scene) -> Result<(), SceneError> {
    let shown = path.display().to_string();
    check(&shown, scene)?;
    std::fs::write(path, scene_to_json(scene)).map_err(|source| SceneError::Io {
        path: shown,
        action: "cannot write",
        source,
    })
}

/// The canonical text of a scene file: pretty JSON with a final newline. Deterministic (attributes
/// are a `BTreeMap`, floats print shortest round-trip).
pub fn scene_to_json(scene: &Scene) -> String {
    // Serialising plain data with string keys cannot fail.
    let mut s = serde_json::to_string_pretty(scene).unwrap_or_default();
    s.push('\n');
    s
}

/// Every semantic problem in a scene, with the JSON path of the bad value: duplicate object ids,
/// sizes that are not positive and finite, non-finite numbers anywhere, empty labels or name.
pub fn validate_scene(scene: &Scene) -> Vec<Problem> {
    let mut out = Vec::new();
    let mut bad = |json_path: String, message: String| out.push(Problem { json_path, message });
    if scene.name.trim().is_empty() {
        bad("name".into(), "empty scene name".into());
    }
    for (k, v) in [("x", scene.spawn.x), ("y", scene.spawn.y)] {
        if !v.is_finite() {
            bad(format!("spawn.{k}"), format!("not a finite number ({v})"));
        }
    }
    if !scene.spawn.yaw_rad.is_finite() {
        bad("spawn.yaw_rad".into(), "not a finite number".into());
    }
    let mut first_index: HashMap<u32, usize> = HashMap::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let at = format!("objects[{i}]");
        if let Some(j) = first_index.get(&o.id) {
            bad(
                format!("{at}.id"),
                format!("duplicate object id {} (first at objects[{j}])", o.id),
            );
        } else {
            first_index.insert(o.id, i);
        }
        if o.label.trim().is_empty() {
            bad(format!("{at}.label"), "empty label".into());
        }
        check_box(&at, o.centre, o.size, o.heading_rad, &mut bad);
    }
    for (i, s) in scene.structures.iter().enumerate() {
        check_box(
            &format!("structures[{i}]"),
            s.centre,
            s.size,
            s.heading_rad,
            &mut bad,
        );
    }
    if let Some(points) = &scene.traversable {
        for (i, p) in points.iter().enumerate() {
            for (k, v) in p.iter().enumerate() {
                if !v.is_finite() {
                    bad(
                        format!("traversable[{i}][{k}]"),
                        format!("not a finite number ({v})"),
                    );
                }
            }
        }
    }
    out
}

fn check_box(
    at: &str,
    centre: [f64; 3],
    size: [f64; 3],
    heading_rad: f64,
    bad: &mut impl FnMut(String, String),
) {
    for (k, v) in centre.iter().enumerate() {
        if !v.is_finite() {
            bad(
                format!("{at}.centre[{k}]"),
                format!("not a finite number ({v})"),
            );
        }
    }
    for (k, v) in size.iter().enumerate() {
        if !(v.is_finite() && *v > 0.0) {
            bad(
                format!("{at}.size[{k}]"),
                format!("size must be positive and finite, got {v}"),
            );
        }
    }
    if !heading_rad.is_finite() {
        bad(
            format!("{at}.heading_rad"),
            format!("not a finite number ({heading_rad})"),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"{
  "name": "t",
  "objects": [
    {"id": 1, "label": "chair", "centre": [1, 0, 0.45], "size": [0.5, 0.5, 0.9], "colour": [10, 20, 30]}
  ]
}"#;

    #[test]
    fn minimal_scene_parses_with_defaults() {
        let s = parse_scene_json(MINIMAL, "m.json").unwrap();
        assert_eq!(s.objects.len(), 1);
        assert_eq!(s.spawn.x, 0.0);
        assert!(s.structures.is_empty());
    }

    #[test]
    fn syntax_error_names_file_line_and_column() {
        let text = MINIMAL.replace("\"label\": \"chair\",", "\"label\": \"chair\"");
        let e = parse_scene_json(&text, "bad.json").unwrap_err().to_string();
        assert!(e.starts_with("bad.json:4:"), "{e}");
        assert!(e.contains("syntax error"), "{e}");
    }

    #[test]
    fn wrong_type_names_the_json_path() {
        let text = MINIMAL.replace("[0.5, 0.5, 0.9]", "[0.5, \"wide\", 0.9]");
        let e = parse_scene_json(&text, "bad.json").unwrap_err().to_string();
        assert!(e.contains("`objects[0].size[1]`"), "{e}");
        assert!(
            e.contains("invalid type: string \"wide\", expected f64"),
            "{e}"
        );
    }

    #[test]
    fn unknown_field_is_rejected_with_its_path() {
        let text = MINIMAL.replace("\"id\": 1,", "\"id\": 1, \"colur\": 3,");
        let e = parse_scene_json(&text, "bad.json").unwrap_err().to_string();
        assert!(e.contains("unknown field `colur`"), "{e}");
        assert!(e.contains("objects[0]"), "{e}");
    }

    #[test]
    fn semantic_problems_carry_paths() {
        let mut s = parse_scene_json(MINIMAL, "m.json").unwrap();
        let mut o = s.objects[0].clone();
        o.size[2] = -1.0;
        o.label = " ".into();
        o.centre[0] = f64::NAN;
        s.objects.push(o);
        let p = validate_scene(&s);
        let text: Vec<String> = p.iter().map(|p| p.to_string()).collect();
        assert!(
            text.contains(
                &"at `objects[1].id`: duplicate object id 1 (first at objects[0])".to_string()
            ),
            "{text:?}"
        );
        assert!(
            text.iter()
                .any(|t| t.starts_with("at `objects[1].size[2]`: size must be positive"))
        );
        assert!(
            text.iter()
                .any(|t| t == "at `objects[1].label`: empty label")
        );
        assert!(
            text.iter()
                .any(|t| t.starts_with("at `objects[1].centre[0]`: not a finite number"))
        );
    }

    #[test]
    fn trailing_garbage_is_an_error() {
        let text = format!("{MINIMAL} x");
        let e = parse_scene_json(&text, "bad.json").unwrap_err().to_string();
        assert!(e.contains("trailing characters"), "{e}");
    }
}
