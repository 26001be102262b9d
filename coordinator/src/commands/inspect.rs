//! `cosim inspect FILE`: the channels, message counts, time span, steps, run metadata, scene
//! and attachments of a run's MCAP file, read as far as it goes (a run whose coordinator died
//! leaves no footer). A file that is not MCAP at all is refused.

use super::OutputError;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The bytes every MCAP file starts with.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// A file that is not MCAP: missing, empty, or without the MCAP magic.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {why}")]
pub struct NotMcap {
    pub path: PathBuf,
    pub why: String,
}

#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error(transparent)]
    NotMcap(#[from] NotMcap),
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for InspectError {
    fn exit_code(&self) -> u8 {
        match self {
            InspectError::Output(_) => super::exit::ENVIRONMENT,
            InspectError::NotMcap(_) => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, InspectError::Output(o) if o.is_closed_pipe())
    }
}

impl From<std::io::Error> for InspectError {
    fn from(e: std::io::Error) -> InspectError {
        InspectError::Output(OutputError(e))
    }
}

/// Refuse `path` unless it starts as an MCAP file does.
pub fn require_mcap(path: &Path) -> Result<(), NotMcap> {
    let refuse = |why: String| NotMcap {
        path: path.to_path_buf(),
        why,
    };
    let mut head = Vec::with_capacity(MAGIC.len());
    let f = std::fs::File::open(path).map_err(|e| refuse(e.to_string()))?;
    std::io::Read::take(f, MAGIC.len() as u64)
        .read_to_end(&mut head)
        .map_err(|e| refuse(e.to_string()))?;
    if head.is_empty() {
        return Err(refuse("empty: not an MCAP file".into()));
    }
    if head != MAGIC {
        return Err(refuse(format!(
            "not an MCAP file: it starts with {head:02x?}, not the MCAP magic {MAGIC:02x?}"
        )));
    }
    Ok(())
}

use std::io::Read;

/// Print what `path` holds.
pub fn inspect(path: &Path, out: &mut dyn Write) -> Result<(), InspectError> {
    require_mcap(path)?;
    let bytes = std::fs::read(path).map_err(|e| NotMcap {
        path: path.to_path_buf(),
        why: e.to_string(),
    })?;
    let mut topics: BTreeMap<String, (u64, u64, u64)> = Default::default();
    let mut steps = (u64::MAX, 0u64);
    let mut truncated = None;
    match mcap::MessageStream::new(&bytes) {
        Err(e) => truncated = Some(e.to_string()),
        Ok(stream) => {
            for m in stream {
                let m = match m {
                    Ok(m) => m,
                    Err(e) => {
                        truncated = Some(e.to_string());
                        break;
                    }
                };
                let e = topics
                    .entry(m.channel.topic.clone())
                    .or_insert((0, u64::MAX, 0));
                e.0 += 1;
                e.1 = e.1.min(m.log_time);
                e.2 = e.2.max(m.log_time);
                if m.channel.topic == crate::record::TOPIC_DIAGNOSTICS {
                    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&m.data) {
                        if let Some(s) = v["step"].as_u64() {
                            steps = (steps.0.min(s), steps.1.max(s));
                        }
                    }
                }
            }
        }
    }
    writeln!(out, "{}", path.display())?;
    if let Some(why) = &truncated {
        writeln!(
            out,
            "  incomplete (the run did not close it: {why}); read up to there"
        )?;
    }
    if steps.0 <= steps.1 {
        writeln!(out, "  steps recorded: {} .. {}", steps.0, steps.1)?;
    }
    for (topic, (count, first, last)) in &topics {
        writeln!(
            out,
            "  {topic}: {count} messages, t = {:.4} .. {:.4}",
            *first as f64 * 1e-9,
            *last as f64 * 1e-9
        )?;
    }
    let mut scene = None;
    let Ok(records) = mcap::read::LinearReader::new(&bytes) else {
        return Ok(());
    };
    for record in records {
        let Ok(record) = record else { break };
        match record {
            mcap::records::Record::Metadata(m) if m.name == "scene" => {
                scene = m.metadata.get("toml").cloned();
            }
            mcap::records::Record::Metadata(m) => {
                writeln!(out, "  metadata {}:", m.name)?;
                for (k, v) in &m.metadata {
                    writeln!(out, "    {k}: {v}")?;
                }
            }
            mcap::records::Record::Attachment { header, data, .. } => {
                writeln!(
                    out,
                    "  attachment {} ({}, {} bytes)",
                    header.name,
                    header.media_type,
                    data.len()
                )?;
            }
            _ => {}
        }
    }
    if let Some(t) = scene {
        writeln!(out, "  scene:")?;
        for l in t.lines() {
            writeln!(out, "    {l}")?;
        }
    }
    Ok(())
}
