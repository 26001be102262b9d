//! The subcommands of `cosim`, one module each, with one error enum per operation whose
//! `Display` is the message users see and whose kind gives the exit status ([`exit`]).
//! Commands write to the `out` they are given (stdout), so that a closed pipe is an error
//! they return rather than a panic.

pub mod bench;
pub mod check;
pub mod conform;
pub mod export;
pub mod fmu;
pub mod inspect;
pub mod progress;
pub mod replay;
pub mod report;
pub mod run;
pub mod rundir;
pub mod sweep;

use interfaces::scene::Scene;
use std::path::{Path, PathBuf};

/// Exit statuses of `cosim` (README, "Exit status").
pub mod exit {
    /// Done: the run completed, the check passed, the file was read.
    pub const OK: u8 = 0;
    /// The simulation failed: a node faulted, hung, crashed or diverged (records kept).
    pub const FAILED: u8 = 1;
    /// Refused before any work: bad arguments, scene, file or directory (nothing written).
    pub const INVALID: u8 = 2;
    /// The machine let it down: files, shared memory, starting processes.
    pub const ENVIRONMENT: u8 = 3;
    /// Stopped by signal n (SIGINT 2, SIGHUP 1, SIGTERM 15): 128 + n, records finalised.
    pub const SIGNALLED: u8 = 128;
}

/// What every command's error says besides its message: the exit status it calls for, and
/// whether it is only a closed output pipe (`cosim check | head`), which ends a command quietly.
pub trait CommandError: std::error::Error {
    fn exit_code(&self) -> u8;
    fn closed_pipe(&self) -> bool {
        false
    }
}

/// A scene that cannot be read or is not valid.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {why}")]
pub struct SceneError {
    pub path: PathBuf,
    pub why: String,
}

/// What writing a command's output can fail with; a closed pipe (`cosim check | head`) ends
/// the command quietly.
#[derive(Debug, thiserror::Error)]
#[error("writing the output: {0}")]
pub struct OutputError(#[from] pub std::io::Error);

impl OutputError {
    pub fn is_closed_pipe(&self) -> bool {
        self.0.kind() == std::io::ErrorKind::BrokenPipe
    }
}

/// Read and validate a scene; a random suspension is placed here once, so that an unreachable
/// volume fraction is refused before any process starts (the filament node places it again,
/// identically).
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let err = |why: String| SceneError {
        path: path.to_path_buf(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let scene = Scene::from_toml(&text).map_err(|e| err(e.to_string()))?;
    if let Some(why) = crate::limits::refusal(&scene) {
        return Err(err(why));
    }
    // The fluid's launcher is checked where processes start (cosim run): the in-process
    // transport runs the ranks as threads without it.
    crate::spawn::Program::for_node(&scene, path, "filaments")
        .check()
        .map_err(err)?;
    if scene.filaments.as_ref().is_some_and(|f| f.fmu.is_some()) {
        let dir = path.parent().unwrap_or(Path::new("."));
        fmu_node::component::inspect(&scene, dir).map_err(err)?;
    }
    if scene
        .filaments
        .as_ref()
        .is_some_and(|f| f.suspension.is_some())
    {
        filament_node::placement::resolve(&scene)
            .map_err(|e| err(format!("filaments.suspension: {e}")))?;
    }
    Ok(scene)
}

/// A run id unique on this machine: the clock mixed with the process id, so two runs started
/// in the same nanosecond differ.
pub fn new_run_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    (t ^ (u64::from(std::process::id()) << 40)).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}
