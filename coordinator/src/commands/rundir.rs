//! A run's output directory, claimed for the run's life: refused if another run holds it
//! (an advisory lock on `DIR/.cosim.lock`, released by the kernel when the holder exits, so a
//! crashed run leaves no stale lock) or if it already holds a run's files, unless the caller
//! asks to overwrite them. Nothing is written into a directory that is refused.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file: holds `pid <pid> run <run id>` of the run that holds the directory.
pub const LOCK: &str = ".cosim.lock";

#[derive(Debug, thiserror::Error)]
pub enum DirError {
    #[error("--out {path}: not a directory")]
    NotADirectory { path: PathBuf },
    #[error("--out {path}: another run is writing into it ({holder}); wait for it or choose another --out")]
    Locked { path: PathBuf, holder: String },
    #[error("--out {path} already holds a run ({files}); give --overwrite to replace it, or choose another --out")]
    HoldsRun { path: PathBuf, files: String },
    #[error("--out {path}: --overwrite would delete the checkpoint --restart {restart} reads; restart into another --out")]
    RestartInside { path: PathBuf, restart: PathBuf },
    #[error("--out {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A claimed directory; the claim ends when this is dropped (or the process ends).
#[derive(Debug)]
pub struct RunDir {
    pub path: PathBuf,
    _lock: File,
}

/// Whether `name` is a file a run writes into its directory.
fn is_run_file(name: &str) -> bool {
    matches!(name, "run.mcap" | "summary.json" | "nodes.json")
        || (name.starts_with("checkpoint-") && name.ends_with(".json"))
        || name.ends_with(".state")
        || name.ends_with(".partial")
        || name.ends_with(".log")
}

/// The run files in `dir`, sorted.
fn run_files(dir: &Path) -> std::io::Result<Vec<String>> {
    let mut files = vec![];
    for e in std::fs::read_dir(dir)? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if is_run_file(&name) {
            files.push(name);
        }
    }
    files.sort();
    Ok(files)
}

fn try_lock(f: &File, path: &Path) -> Result<bool, DirError> {
    match f.try_lock() {
        Ok(()) => Ok(true),
        Err(TryLockError::WouldBlock) => Ok(false),
        Err(TryLockError::Error(source)) => Err(DirError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

fn holder(f: &mut File) -> String {
    let mut text = String::new();
    let _ = f.read_to_string(&mut text);
    let text = text.trim();
    if text.is_empty() {
        "a run starting up".into()
    } else {
        text.into()
    }
}

impl RunDir {
    /// Claim `path` for the run `run_id`: made if missing; refused if locked by another run or
    /// if it holds a run's files (unless `overwrite`, which deletes them first, but never the
    /// checkpoint `restart` reads).
    pub fn claim(
        path: &Path,
        overwrite: bool,
        restart: Option<&Path>,
        run_id: u64,
    ) -> Result<RunDir, DirError> {
        let io = |source| DirError::Io {
            path: path.to_path_buf(),
            source,
        };
        let lock_path = path.join(LOCK);
        let mut lock = None;
        if path.exists() {
            if !path.is_dir() {
                return Err(DirError::NotADirectory {
                    path: path.to_path_buf(),
                });
            }
            // An existing lock file is opened without writing to it.
            if let Ok(mut f) = OpenOptions::new().read(true).write(true).open(&lock_path) {
                if !try_lock(&f, path)? {
                    return Err(DirError::Locked {
                        path: path.to_path_buf(),
                        holder: holder(&mut f),
                    });
                }
                lock = Some(f);
            }
            let files = run_files(path).map_err(io)?;
            if !files.is_empty() {
                if !overwrite {
                    return Err(DirError::HoldsRun {
                        path: path.to_path_buf(),
                        files: files.join(", "),
                    });
                }
                if let Some(r) = restart {
                    let (dir, r_abs) = (path.canonicalize().map_err(io)?, r.canonicalize());
                    if r_abs.is_ok_and(|r| r.starts_with(&dir)) {
                        return Err(DirError::RestartInside {
                            path: path.to_path_buf(),
                            restart: r.to_path_buf(),
                        });
                    }
                }
                for f in &files {
                    std::fs::remove_file(path.join(f)).map_err(io)?;
                }
            }
        }
        std::fs::create_dir_all(path).map_err(io)?;
        let mut f = match lock {
            Some(f) => f,
            None => {
                let mut f = OpenOptions::new()
                    .read(true)
                    .write(true)
                    .create(true)
                    .truncate(false)
                    .open(&lock_path)
                    .map_err(io)?;
                if !try_lock(&f, path)? {
                    return Err(DirError::Locked {
                        path: path.to_path_buf(),
                        holder: holder(&mut f),
                    });
                }
                f
            }
        };
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "pid {} run {run_id:x}", std::process::id()).map_err(io)?;
        f.sync_all().map_err(io)?;
        Ok(RunDir {
            path: path.to_path_buf(),
            _lock: f,
        })
    }
}
