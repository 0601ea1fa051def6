//! Loading the ONNX Runtime shared library once per process (`ort` with `load-dynamic`).
//!
//! Nothing is downloaded at build or run time: the library comes from the PyPI `onnxruntime` wheel,
//! fetched and unpacked by `scripts/fetch_models.sh` (see `../shared/models/README.md`). Its path is
//! the `[perception] ort_library` config field, else the `EMBODIED_NAV_ORT_LIB` environment
//! variable. A missing file, a library that is not ONNX Runtime, or one older than 1.31 (the
//! `api-31` feature) is a [`DetectorError::Runtime`], never a panic.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use crate::contract::detect::DetectorError;

/// The environment variable naming `libonnxruntime.so`.
pub const ORT_LIB_ENV: &str = "EMBODIED_NAV_ORT_LIB";

/// The loaded environment (kept alive for the process) and the library it came from.
static RUNTIME: OnceLock<Result<(ort::environment::Environment, PathBuf), String>> =
    OnceLock::new();
static INIT: Mutex<()> = Mutex::new(());

/// The library path: `configured`, else `$EMBODIED_NAV_ORT_LIB`.
pub fn library_path(configured: Option<&Path>) -> Option<PathBuf> {
    configured
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(ORT_LIB_ENV).map(PathBuf::from))
}

/// Load ONNX Runtime from `configured` (or the environment variable) the first time; later calls
/// return the first outcome. Returns the path it was loaded from.
pub fn ensure_runtime(configured: Option<&Path>) -> Result<PathBuf, DetectorError> {
    let _guard = INIT.lock().unwrap_or_else(|p| p.into_inner());
    let outcome = RUNTIME.get_or_init(|| {
        let Some(path) = library_path(configured) else {
            return Err(format!(
                "no ONNX Runtime library named: set [perception] ort_library or {ORT_LIB_ENV} \
                 (scripts/fetch_models.sh unpacks one from the PyPI onnxruntime wheel)"
            ));
        };
        if !path.is_file() {
            return Err(format!("{} does not exist", path.display()));
        }
        let builder = ort::init_from(&path).map_err(|e| e.to_string())?;
        let env = builder
            .with_name("embodied-nav-mcp")
            .build()
            .map_err(|e| e.to_string())?;
        Ok((env, path))
    });
    match outcome {
        Ok((_, p)) => Ok(p.clone()),
        Err(e) => Err(DetectorError::Runtime(e.clone())),
    }
}

/// The process's ONNX Runtime environment (loading it as [`ensure_runtime`] does), for building
/// sessions: `ort` allows one environment per process and `Session::builder` needs it.
pub fn environment(
    configured: Option<&Path>,
) -> Result<ort::environment::Environment, DetectorError> {
    ensure_runtime(configured)?;
    match RUNTIME.get() {
        Some(Ok((env, _))) => Ok(env.clone()),
        Some(Err(e)) => Err(DetectorError::Runtime(e.clone())),
        None => Err(DetectorError::Runtime(
            "ONNX Runtime not initialised".into(),
        )),
    }
}
