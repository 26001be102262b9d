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
    #[error("--out {path}: --overwrite would delete {restart}, which --restart reads; restart into another --out")]
    RestartInside { path: PathBuf, restart: PathBuf },
    #[error("--out {path}: {file} is a file, so nothing can be made below it")]
    BelowAFile { path: PathBuf, file: PathBuf },
    #[error("--out {path}: a symbolic link to {target}, which does not exist")]
    DanglingLink { path: PathBuf, target: PathBuf },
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

/// Whether `name` is a file a run writes into its directory: run.mcap, summary.json,
/// nodes.json, `<node>.log`, `<node>-<step>.state`, `checkpoint-<step>.json`, and any of these
/// half-written (`.partial`); the folders of the snapshots and of the fluid ranks' standings. Nothing else in the directory is looked at or deleted.
fn is_run_file(name: &str) -> bool {
    let name = name.strip_suffix(".partial").unwrap_or(name);
    let step = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let node_file = |n: &str, ext: &str| {
        name.strip_prefix(n)
            .and_then(|r| r.strip_prefix('-'))
            .and_then(|r| r.strip_suffix(ext))
            .is_some_and(step)
    };
    matches!(
        name,
        "run.mcap"
            | "summary.json"
            | "nodes.json"
            | "fluid.log"
            | "filaments.log"
            | "run.pvd"
            | crate::vtk::FOLDER
            | "fluid.ranks"
    ) || ["fluid", "filaments"]
        .iter()
        .any(|n| node_file(n, ".state") || node_file(n, ".snapshot"))
        || name
            .strip_prefix("checkpoint-")
            .and_then(|r| r.strip_suffix(".json"))
            .is_some_and(step)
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

/// Who holds the run directory `path` now (`pid … run …`), if a live process does; None if
/// it is free or no run was ever started there.
pub fn held_by(path: &Path) -> Option<String> {
    let mut f = File::open(path.join(LOCK)).ok()?;
    match f.try_lock_shared() {
        Ok(()) => None,
        Err(_) => Some(holder(&mut f)),
    }
}

/// The mistake an output path holds, if any: a file, a dangling link, or a path below a file
/// (`cosim run --out` and `cosim sweep --out` refuse them alike).
pub fn path_mistake(path: &Path) -> Option<DirError> {
    let path_buf = path.to_path_buf();
    if path.exists() && !path.is_dir() {
        return Some(DirError::NotADirectory { path: path_buf });
    }
    if let (Ok(target), false) = (std::fs::read_link(path), path.exists()) {
        return Some(DirError::DanglingLink {
            path: path_buf,
            target,
        });
    }
    path.ancestors()
        .skip(1)
        .find(|a| a.is_file())
        .map(|file| DirError::BelowAFile {
            path: path_buf,
            file: file.to_path_buf(),
        })
}

/// The run in `path` ended as failed (its summary says so) having taken no step.
fn failed_before_a_step(path: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path.join("summary.json")) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let taken = v["steps_completed"].as_u64().zip(v["start_step"].as_u64());
    v["status"]
        .as_str()
        .is_some_and(|s| s.starts_with("failed"))
        && taken.is_some_and(|(done, start)| done == start)
}

impl RunDir {
    /// Claim `path` for the run `run_id`: made if missing; refused if locked by another run or
    /// if it holds a run's files (unless `overwrite`, which deletes them first, but never one
    /// of `keep`: the checkpoint a restart reads and its states; a run that failed before its
    /// first step is replaced without `overwrite`). The lock is taken before
    /// anything is looked at; a lock file made by a refused claim is removed again.
    pub fn claim(
        path: &Path,
        overwrite: bool,
        keep: &[PathBuf],
        run_id: u64,
    ) -> Result<RunDir, DirError> {
        let io = |source| DirError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(e) = path_mistake(path) {
            return Err(e);
        }
        std::fs::create_dir_all(path).map_err(io)?;
        let lock_path = path.join(LOCK);
        let made = !lock_path.exists();
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(io)?;
        let refuse = |e: DirError| {
            if made {
                let _ = std::fs::remove_file(&lock_path);
            }
            e
        };
        if !try_lock(&f, path)? {
            return Err(DirError::Locked {
                path: path.to_path_buf(),
                holder: holder(&mut f),
            });
        }
        let files = run_files(path).map_err(|e| refuse(io(e)))?;
        if !files.is_empty() {
            // A run that failed before taking a step left nothing to keep but its logs: it
            // does not block the run after it.
            if !overwrite && !failed_before_a_step(path) {
                return Err(refuse(DirError::HoldsRun {
                    path: path.to_path_buf(),
                    files: files.join(", "),
                }));
            }
            let dir = path.canonicalize().map_err(io)?;
            for k in keep {
                if k.canonicalize().is_ok_and(|k| k.starts_with(&dir)) {
                    return Err(refuse(DirError::RestartInside {
                        path: path.to_path_buf(),
                        restart: k.clone(),
                    }));
                }
            }
            for f in &files {
                let p = path.join(f);
                if p.is_dir() {
                    std::fs::remove_dir_all(&p).map_err(io)?;
                } else {
                    std::fs::remove_file(&p).map_err(io)?;
                }
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("cosim-rundir-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn only_the_files_a_run_writes_are_its_files() {
        for yes in [
            "run.mcap",
            "summary.json",
            "nodes.json",
            "fluid.log",
            "filaments.log",
            "fluid-120.state",
            "filaments-0.state",
            "checkpoint-60.json",
            "checkpoint-60.json.partial",
            "summary.json.partial",
        ] {
            assert!(is_run_file(yes), "{yes}");
        }
        for no in [
            "notes.log",
            "my.state",
            "fluid-.state",
            "fluid-x.state",
            "checkpoint-.json",
            "checkpoint-a.json",
            "scene.toml",
            "report",
            "x.partial",
            LOCK,
        ] {
            assert!(!is_run_file(no), "{no}");
        }
    }

    #[test]
    fn overwrite_deletes_the_runs_files_and_nothing_else() {
        let d = temp("overwrite");
        for f in [
            "run.mcap",
            "summary.json",
            "fluid.log",
            "notes.log",
            "scene.toml",
        ] {
            std::fs::write(d.join(f), f).unwrap();
        }
        let e = RunDir::claim(&d, false, &[], 1).unwrap_err();
        assert!(matches!(e, DirError::HoldsRun { .. }), "{e}");
        assert!(
            e.to_string().contains("fluid.log, run.mcap, summary.json"),
            "{e}"
        );
        // Refused: nothing written, not even the lock file.
        assert_eq!(
            names(&d),
            [
                "fluid.log",
                "notes.log",
                "run.mcap",
                "scene.toml",
                "summary.json"
            ]
        );
        let claimed = RunDir::claim(&d, true, &[], 1).unwrap();
        assert_eq!(names(&d), [LOCK, "notes.log", "scene.toml"]);
        let text = std::fs::read_to_string(d.join(LOCK)).unwrap();
        assert_eq!(text, format!("pid {} run 1\n", std::process::id()));
        drop(claimed);
        // Claimed again once released: the lock is the kernel's, not the file's presence.
        RunDir::claim(&d, false, &[], 2).unwrap();
    }

    #[test]
    fn overwrite_never_deletes_what_a_restart_reads() {
        let d = temp("keep");
        for f in ["run.mcap", "checkpoint-60.json", "fluid-60.state"] {
            std::fs::write(d.join(f), f).unwrap();
        }
        for kept in ["checkpoint-60.json", "fluid-60.state"] {
            let e = RunDir::claim(&d, true, &[d.join(kept)], 1).unwrap_err();
            assert!(matches!(e, DirError::RestartInside { .. }), "{e}");
            assert!(e.to_string().contains(kept), "{e}");
        }
        assert_eq!(
            names(&d),
            ["checkpoint-60.json", "fluid-60.state", "run.mcap"]
        );
        let elsewhere = temp("keep-elsewhere").join("checkpoint-60.json");
        RunDir::claim(&d, true, &[elsewhere], 1).unwrap();
    }

    #[test]
    fn a_file_is_not_a_run_directory() {
        let d = temp("file");
        let f = d.join("out");
        std::fs::write(&f, "").unwrap();
        let e = RunDir::claim(&f, true, &[], 1).unwrap_err();
        assert!(matches!(e, DirError::NotADirectory { .. }), "{e}");
    }
}
