//! Finding and loading `libonnxruntime.so` and opening model sessions.
//!
//! `ort` panics when it cannot `dlopen` its library, so every session goes through
//! [`ensure_runtime`], which resolves the library path first and returns an error
//! naming where it looked.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::Session;

/// Environment variable that overrides where the ONNX Runtime library is found.
pub const ORT_DYLIB_ENV: &str = "ORT_DYLIB_PATH";
/// Where `make setup` puts the library extracted from the `onnxruntime` wheel.
pub const BUNDLED_RUNTIME_DIR: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/third_party/onnxruntime");
/// Where the shipped models live.
pub const MODELS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/third_party/models");

#[derive(Debug, thiserror::Error)]
pub enum InferError {
    #[error("ONNX Runtime library not found: set {ORT_DYLIB_ENV} or run `make setup` (looked in {looked})")]
    RuntimeMissing { looked: String },
    #[error("ONNX Runtime at {path}: {message}")]
    RuntimeLoad { path: PathBuf, message: String },
    #[error("model {path}: {message}")]
    Model { path: PathBuf, message: String },
    #[error("{0}")]
    Runtime(String),
    #[error("inference failed: {0}")]
    Run(String),
    #[error("bad input: {0}")]
    Input(String),
}

impl From<ort::Error> for InferError {
    fn from(e: ort::Error) -> Self {
        InferError::Run(e.to_string())
    }
}

/// The library path, resolved once per process: `$ORT_DYLIB_PATH`, then
/// `libonnxruntime.so*` next to the executable, then the set-up directory.
pub fn runtime_path() -> Result<PathBuf, InferError> {
    if let Some(p) = std::env::var_os(ORT_DYLIB_ENV) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(InferError::RuntimeMissing {
                looked: format!("{ORT_DYLIB_ENV}={}", p.display()),
            })
        };
    }
    let mut dirs = Vec::new();
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        dirs.push(dir);
    }
    dirs.push(PathBuf::from(BUNDLED_RUNTIME_DIR));
    for dir in &dirs {
        if let Some(lib) = find_library_in(dir) {
            return Ok(lib);
        }
    }
    Err(InferError::RuntimeMissing {
        looked: dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

fn find_library_in(dir: &Path) -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("libonnxruntime.so"))
        })
        .collect();
    // Prefer the fully versioned name (libonnxruntime.so.1.32.0) over symlinks.
    found.sort_by_key(|p| std::cmp::Reverse(p.as_os_str().len()));
    found.into_iter().next()
}

/// Loads ONNX Runtime once; later calls return the first outcome.
pub fn ensure_runtime() -> Result<&'static ort::environment::Environment, InferError> {
    // The environment lives for the whole process: sessions share it.
    static LOADED: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();
    let outcome = LOADED.get_or_init(|| {
        let path = runtime_path().map_err(|e| e.to_string())?;
        let load_err = |message: String| {
            InferError::RuntimeLoad {
                path: path.clone(),
                message,
            }
            .to_string()
        };
        ort::init_from(&path)
            .map_err(|e| load_err(e.to_string()))?
            .with_name("sfgslam")
            .build()
            .map_err(|e| load_err(e.to_string()))
    });
    outcome
        .as_ref()
        .map_err(|message| InferError::Runtime(message.clone()))
}

/// Opens a model with `threads` intra-op threads.
pub fn load_session(path: &Path, threads: usize) -> Result<Session, InferError> {
    let env = ensure_runtime()?;
    if !path.is_file() {
        return Err(InferError::Model {
            path: path.to_path_buf(),
            message: "file not found".into(),
        });
    }
    let model_err = |e: ort::Error| InferError::Model {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    Session::builder(env)
        .map_err(model_err)?
        .with_intra_threads(threads.max(1))
        .map_err(|e| model_err(e.into()))?
        // Idle pool threads must sleep, not spin: the other core tracks.
        .with_intra_op_spinning(false)
        .map_err(|e| model_err(e.into()))?
        .commit_from_file(path)
        .map_err(model_err)
}

/// Path of a shipped model by file name.
pub fn shipped_model(name: &str) -> PathBuf {
    Path::new(MODELS_DIR).join(name)
}
