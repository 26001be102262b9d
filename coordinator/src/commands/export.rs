//! `cosim export RUN.mcap --vtk DIR`: the snapshots a run recorded (`[record] fields_every`)
//! as VTK files in DIR/snapshots/ and the series DIR/run.pvd that opens them in ParaView, the
//! same files the run wrote beside its record (crate::vtk).

use super::inspect::{require_mcap, NotMcap};
use super::OutputError;
use interfaces::snapshot::Snapshot;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    NotMcap(#[from] NotMcap),
    #[error("{path}: no snapshots recorded (a run records them with `[record] fields_every = N`)")]
    NoSnapshots { path: PathBuf },
    #[error("{path}: {why}")]
    Unreadable { path: PathBuf, why: String },
    #[error("--vtk {path}: {why}")]
    OutPath { path: PathBuf, why: String },
    #[error("{path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for ExportError {
    fn exit_code(&self) -> u8 {
        match self {
            ExportError::Write { .. } | ExportError::Output(_) => super::exit::ENVIRONMENT,
            _ => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, ExportError::Output(o) if o.is_closed_pipe())
    }
}

/// The snapshots recorded in `path` and the run's Δt (from its scene), read before anything is
/// written.
fn recorded(path: &Path) -> Result<(Vec<Snapshot>, f64), ExportError> {
    let bad = |why: String| ExportError::Unreadable {
        path: path.to_path_buf(),
        why,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    let mut dt = None;
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| bad(e.to_string()))? {
        let Ok(record) = record else { break };
        if let mcap::records::Record::Metadata(m) = record {
            if let (true, Some(t)) = (m.name == "scene", m.metadata.get("toml")) {
                let scene = interfaces::Scene::from_toml(t)
                    .map_err(|e| bad(format!("recorded scene: {e}")))?;
                dt = Some(scene.run.dt);
            }
        }
    }
    let dt = dt.ok_or_else(|| bad("no scene recorded".into()))?;
    let mut found = vec![];
    for m in mcap::MessageStream::new(&bytes).map_err(|e| bad(e.to_string()))? {
        // A run whose coordinator died leaves no footer: what was written is kept.
        let Ok(m) = m else { break };
        if m.channel.topic == crate::record::TOPIC_SNAPSHOT {
            found.push(
                Snapshot::from_bytes(&m.data)
                    .map_err(|e| bad(format!("a snapshot at t = {}: {e}", m.log_time)))?,
            );
        }
    }
    if found.is_empty() {
        return Err(ExportError::NoSnapshots {
            path: path.to_path_buf(),
        });
    }
    Ok((found, dt))
}

pub fn export(file: &Path, vtk: &Path, out: &mut dyn Write) -> Result<usize, ExportError> {
    require_mcap(file)?;
    if let Some(e) = super::rundir::path_mistake(vtk) {
        return Err(ExportError::OutPath {
            path: vtk.to_path_buf(),
            why: e.to_string(),
        });
    }
    let (snapshots, dt) = recorded(file)?;
    let write = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    std::fs::create_dir_all(vtk).map_err(write(vtk))?;
    for s in &snapshots {
        crate::vtk::write(vtk, s).map_err(write(vtk))?;
    }
    let listed = crate::vtk::write_pvd(vtk, dt).map_err(write(&vtk.join("run.pvd")))?;
    writeln!(
        out,
        "{} snapshots ({} steps) from {} in {}; the series: {}",
        snapshots.len(),
        {
            let mut steps: Vec<u64> = snapshots.iter().map(|s| s.step).collect();
            steps.dedup();
            steps.len()
        },
        file.display(),
        vtk.join(crate::vtk::FOLDER).display(),
        vtk.join("run.pvd").display()
    )
    .map_err(OutputError)?;
    Ok(listed)
}
