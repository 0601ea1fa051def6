//! Loading scenes: JSON scene files (validated, with errors that name the file, the line or JSON
//! path, and what is wrong) and the challenge's `object_list.txt` through the importer.

use std::path::Path;

use super::scene::Scene;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// Load a scene JSON or an `object_list.txt` (by extension `.txt`).
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    Err(SceneError::Invalid {
        path: path.display().to_string(),
        message: "scene loading is not built yet".into(),
    })
}
