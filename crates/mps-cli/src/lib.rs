//! # mps-cli: the `mps` program
//!
//! `mps run SCENE` runs a scene file and writes ParaView output, probe series, checkpoints
//! and a run summary; `mps check SCENE` checks a scene and says what it would cost. The
//! library half holds everything but argument parsing, so tests run it in-process.
//!
//! Modules:
//! - [`vtk`]: VTK XML (`.vtu`, `.pvd`) writers.
//! - [`checkpoint`]: the binary checkpoint format.
//! - [`run`]: the run loop with its outputs.
//! - [`check`]: the scene report of `mps check`.

use std::path::{Path, PathBuf};

pub mod check;
pub mod checkpoint;
pub mod run;
pub mod vtk;

/// Why `mps` stopped with an error. Each names the file or key at fault.
#[derive(Debug)]
pub enum CliError {
    /// Bad arguments.
    Usage(String),
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        error: String,
    },
    /// The scene is wrong.
    Scene {
        /// The scene (or checkpoint) file.
        path: PathBuf,
        /// What is wrong, where.
        error: mps_scene::SceneError,
    },
    /// A checkpoint is unusable.
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The run failed (blew up, or the pressure solve failed); the last good state was
    /// written.
    Failed {
        /// The failed step.
        step: u64,
        /// Simulated time at the start of that step.
        time: f64,
        /// What failed and where.
        message: String,
        /// The checkpoint of the last good state.
        last_good: PathBuf,
    },
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m) => write!(f, "{m}"),
            CliError::Io { path, error } => write!(f, "{}: {error}", path.display()),
            CliError::Scene { path, error } => write!(f, "{}: {error}", path.display()),
            CliError::Checkpoint { path, message } => {
                write!(f, "checkpoint {}: {message}", path.display())
            }
            CliError::Failed {
                step,
                time,
                message,
                last_good,
            } => write!(
                f,
                "the run failed at step {step} (t = {time:.6} s): {message}\nthe last good state is in {} (and the last particles_*.vtu)",
                last_good.display()
            ),
        }
    }
}

impl std::error::Error for CliError {}

impl CliError {
    /// Process exit code: 2 bad input, 3 a failed run, 1 anything else.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) | CliError::Scene { .. } | CliError::Checkpoint { .. } => 2,
            CliError::Failed { .. } => 3,
            CliError::Io { .. } => 1,
        }
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename,
/// so that an interrupted write never leaves a truncated file that looks complete.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    let io = |p: &Path, e: std::io::Error| CliError::Io {
        path: p.to_path_buf(),
        error: e.to_string(),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    // A failed write (a full disk) leaves no partial file behind, and the file of that
    // name as it was.
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| io(path, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| io(path, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Reads a scene file.
pub fn read_scene(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|e| CliError::Io {
        path: path.to_path_buf(),
        error: e.to_string(),
    })
}
