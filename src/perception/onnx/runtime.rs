//! Loading the ONNX Runtime shared library once per process (`ort` with `load-dynamic`), and the
//! session and run helpers every model here uses (the detector, the segmenter, the text encoder).
//!
//! Nothing is downloaded at build or run time: the library comes from the PyPI `onnxruntime` wheel,
//! fetched and unpacked by `scripts/fetch_models.sh` (see `../shared/models/README.md`). Its path is
//! the caller's, found by the configuration (`[detector] ort_library`, else the variable or the
//! model cache folder that `crate::config` documents); nothing here reads the environment. A
//! missing file, a file that is not a shared library, a library that is not ONNX Runtime, or one
//! older than 1.31 (the `api-31` feature) is a [`DetectorError::Runtime`], never a panic.
//!
//! `ort` allows one environment per process and loads the library once, so the first successful
//! load wins: later calls naming the same file (or none) get that environment, and a call naming a
//! different file is refused rather than silently served by the first. A failed load leaves
//! nothing behind, so a later call with a good path still succeeds.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::{TensorElementType, TensorRef};

use super::layout::TensorInfo;
use crate::contract::detect::DetectorError;

/// The first four bytes of an ELF file (Linux shared libraries).
const ELF_MAGIC: [u8; 4] = [0x7f, b'E', b'L', b'F'];

/// The loaded environment (kept alive for the process) and the library it came from.
static RUNTIME: OnceLock<(Environment, PathBuf)> = OnceLock::new();
static INIT: Mutex<()> = Mutex::new(());

/// The checks that need no loading: a path is named, the file exists, and it is an ELF shared
/// object. `dlopen` of anything else fails with a less helpful message.
pub fn check_library_file(configured: Option<&Path>) -> Result<PathBuf, DetectorError> {
    let Some(path) = configured.map(Path::to_path_buf) else {
        return Err(no_library_named());
    };
    if !path.is_file() {
        return Err(DetectorError::Runtime(format!(
            "{} does not exist (scripts/fetch_models.sh unpacks libonnxruntime.so from the PyPI \
             onnxruntime==1.32.0 wheel)",
            path.display()
        )));
    }
    let mut magic = [0u8; 4];
    let read = std::fs::File::open(&path).and_then(|mut f| f.read_exact(&mut magic));
    if read.is_err() || magic != ELF_MAGIC {
        return Err(DetectorError::Runtime(format!(
            "{} is not a shared library (expected libonnxruntime.so.1.3x)",
            path.display()
        )));
    }
    Ok(path)
}

/// The error for a load with no library named and none loaded yet.
fn no_library_named() -> DetectorError {
    DetectorError::Runtime(
        "no ONNX Runtime library named: set [detector] ort_library or EMBODIED_NAV_ORT_LIB, or run \
         scripts/fetch_models.sh (from a clone of the repository) to fill the model cache folder"
            .into(),
    )
}

/// Load ONNX Runtime from `configured` the first time; later calls naming the same file (or none)
/// return the loaded library's path. Returns the path it was loaded from.
pub fn ensure_runtime(configured: Option<&Path>) -> Result<PathBuf, DetectorError> {
    environment(configured).map(|(_, path)| path)
}

/// The process's ONNX Runtime environment (loading the library on the first call), for building
/// sessions, with the library's path.
pub fn environment(configured: Option<&Path>) -> Result<(Environment, PathBuf), DetectorError> {
    if configured.is_none() {
        // No library named: the one this process already loaded, if any.
        let _guard = INIT.lock().unwrap_or_else(|p| p.into_inner());
        return RUNTIME
            .get()
            .map(|(env, loaded)| (env.clone(), loaded.clone()))
            .ok_or_else(no_library_named);
    }
    let path = check_library_file(configured)?;
    let _guard = INIT.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((env, loaded)) = RUNTIME.get() {
        return if same_file(loaded, &path) {
            Ok((env.clone(), loaded.clone()))
        } else {
            Err(DetectorError::Runtime(format!(
                "ONNX Runtime is already loaded from {} in this process; one library per process, \
                 so {} cannot be loaded too",
                loaded.display(),
                path.display()
            )))
        };
    }
    let builder = ort::init_from(&path).map_err(|e| DetectorError::Runtime(e.to_string()))?;
    let env = builder
        .with_name("embodied-nav-mcp")
        .build()
        .map_err(|e| DetectorError::Runtime(e.to_string()))?;
    tracing::info!(library = %path.display(), "ONNX Runtime loaded");
    let stored = RUNTIME.get_or_init(|| (env, path));
    Ok((stored.0.clone(), stored.1.clone()))
}

/// A CPU session over the model at `path` in the process's environment: full graph optimisation,
/// `intra_op_threads` workers that sleep when idle (the server shares its cores with the simulator
/// and the MCP loop, and spinning workers starve them and each other), one inter-op thread.
pub fn session(
    ort_library: Option<&Path>,
    path: &Path,
    intra_op_threads: usize,
) -> Result<Session, DetectorError> {
    let (env, _) = environment(ort_library)?;
    if !path.is_file() {
        return Err(DetectorError::Model(format!(
            "{} does not exist",
            path.display()
        )));
    }
    let ort_err = |e: ort::Error| DetectorError::Model(format!("{}: {e}", path.display()));
    Session::builder(&env)
        .map_err(ort_err)?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(|e| ort_err(e.into()))?
        .with_intra_threads(intra_op_threads.max(1))
        .map_err(|e| ort_err(e.into()))?
        .with_inter_threads(1)
        .map_err(|e| ort_err(e.into()))?
        .with_intra_op_spinning(false)
        .map_err(|e| ort_err(e.into()))?
        .commit_from_file(path)
        .map_err(ort_err)
}

/// One output copied out of the runtime: its shape and values.
pub type OutputTensor = (Vec<i64>, Vec<f32>);

/// Run `session` with named `f32` inputs (name, shape, values); every output copied out, named,
/// in the model's order. Errors are [`DetectorError::Inference`].
pub fn run_f32(
    session: &mut Session,
    feeds: Vec<(String, Vec<usize>, &[f32])>,
) -> Result<Vec<(String, OutputTensor)>, DetectorError> {
    let err = |e: ort::Error| DetectorError::Inference(e.to_string());
    let mut values = Vec::with_capacity(feeds.len());
    for (name, shape, data) in feeds {
        let tensor = TensorRef::from_array_view((shape, data)).map_err(err)?;
        values.push((
            std::borrow::Cow::<str>::from(name),
            ort::session::SessionInputValue::from(tensor),
        ));
    }
    let outputs = session.run(values).map_err(err)?;
    let mut out = Vec::with_capacity(outputs.len());
    for (name, value) in outputs.iter() {
        let (shape, data) = value.try_extract_tensor::<f32>().map_err(err)?;
        out.push((name.to_string(), (shape.to_vec(), data.to_vec())));
    }
    Ok(out)
}

/// The name, shape and element type of each of a session's inputs or outputs.
pub fn tensor_infos(outlets: &[ort::value::Outlet]) -> Vec<TensorInfo> {
    outlets
        .iter()
        .map(|o| TensorInfo {
            name: o.name().to_string(),
            shape: o
                .dtype()
                .tensor_shape()
                .map(|s| s.to_vec())
                .unwrap_or_default(),
            is_f32: o.dtype().tensor_type() == Some(TensorElementType::Float32),
        })
        .collect()
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_and_a_non_library_are_runtime_errors() {
        let missing = check_library_file(Some(Path::new("/nonexistent/libonnxruntime.so")));
        assert!(
            matches!(missing, Err(DetectorError::Runtime(ref m)) if m.contains("does not exist"))
        );
        let not_lib = check_library_file(Some(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("Cargo.toml")
                .as_path(),
        ));
        assert!(
            matches!(not_lib, Err(DetectorError::Runtime(ref m)) if m.contains("not a shared library")),
            "{not_lib:?}"
        );
    }
}
