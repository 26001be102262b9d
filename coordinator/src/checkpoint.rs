//! A checkpoint as one self-describing unit, and its check before a restart starts anything.
//!
//! `checkpoint-<n>.json` holds the format, the step n, the run id of the run that wrote it, the
//! scene (and its SHA-256), and for each node its state file: the name relative to the
//! checkpoint's folder, the size and the SHA-256 of its bytes. Each state file starts with the
//! header of [`interfaces::state::state_file`] (the step and the run id again). A restart reads
//! all of it and refuses, naming what differs, a checkpoint of another scene (the field), a
//! step not before the scene's end, a state missing, truncated, changed (its checksum), of
//! another step or of another run; a moved or copied folder restarts as the original would.

use interfaces::scene::Scene;
use interfaces::state::read_state_file;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The checkpoint format this build writes and reads.
pub const FORMAT: u64 = 2;

/// The SHA-256 of `bytes`, in hex.
pub fn sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// What a restart continues from: the step, and each node's state file (absolute).
#[derive(Debug, Clone, PartialEq)]
pub struct Restart {
    pub step: u64,
    pub states: BTreeMap<String, PathBuf>,
}

/// The first key (dotted path) whose value differs between two TOML tables, with both values.
fn first_difference(a: &toml::Value, b: &toml::Value, at: &str, there: &str) -> Option<String> {
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => first_difference(p, q, &path, there),
                    (Some(p), None) => Some(format!("{path} is {p} {there}, unset here")),
                    (None, Some(q)) => Some(format!("{path} is unset {there}, {q} here")),
                    (None, None) => None,
                }
            })
        }
        _ if a == b => None,
        _ => Some(format!("{at} is {a} {there}, {b} here")),
    }
}

/// The first field in which two scenes (as TOML) differ, with both values ("… is A `there`,
/// B here").
pub fn scene_difference(theirs: &str, mine: &str, there: &str) -> Option<String> {
    let (a, b) = (
        theirs.parse::<toml::Value>().ok()?,
        mine.parse::<toml::Value>().ok()?,
    );
    first_difference(&a, &b, "", there)
}

/// Check the checkpoint `file` against the scene to run and the nodes it has (`names`), and
/// every state file it names; nothing is started or written.
pub fn read(file: &Path, scene: &Scene, names: &[&str]) -> Result<Restart, String> {
    let text = std::fs::read_to_string(file).map_err(|e| e.to_string())?;
    let c: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("not a checkpoint: {e}"))?;
    match c["format"].as_u64() {
        Some(FORMAT) => {}
        None => {
            return Err(
                "written by an older cosim (state files by absolute path, no \
                        checksums): it cannot be checked; continue from a newer checkpoint or \
                        run again"
                    .into(),
            )
        }
        Some(f) => return Err(format!("format {f}; this cosim reads format {FORMAT}")),
    }
    // The same scene, or the same with more steps (the run extended).
    let written = c["scene"].as_str().ok_or("the checkpoint holds no scene")?;
    let recorded = c["scene_sha256"].as_str().unwrap_or("");
    if recorded != sha256(written.as_bytes()) {
        return Err("its scene does not match its scene_sha256: the checkpoint was edited".into());
    }
    let theirs = Scene::from_toml(written).map_err(|e| format!("its scene: {e}"))?;
    let mine = scene.to_toml();
    if written != mine {
        let mut extended = theirs.clone();
        extended.run.steps = scene.run.steps;
        if theirs.run.steps >= scene.run.steps || extended.to_toml() != mine {
            let why = scene_difference(written, &mine, "in the checkpoint")
                .unwrap_or_else(|| "the scenes differ".into());
            return Err(format!(
                "written by another scene: {why} (only a larger run.steps may differ)"
            ));
        }
    }
    let step = c["step"].as_u64().ok_or("the checkpoint holds no step")?;
    if step >= scene.run.steps {
        return Err(format!(
            "step {step} is not before run.steps = {}",
            scene.run.steps
        ));
    }
    let run_id = c["run_id"]
        .as_str()
        .and_then(|s| u64::from_str_radix(s, 16).ok())
        .ok_or("the checkpoint holds no run id")?;
    let folder = file.parent().unwrap_or(Path::new("."));
    let mut states = BTreeMap::new();
    for n in names {
        let s = &c["states"][*n];
        let name = s["file"]
            .as_str()
            .ok_or_else(|| format!("no state of the {n} node"))?;
        let relative = Path::new(name);
        if relative.is_absolute() || relative.components().count() != 1 {
            return Err(format!(
                "the {n} state {name:?} is not a file name beside the checkpoint"
            ));
        }
        let path = folder.join(relative);
        let shown = path.display();
        let bytes = std::fs::read(&path).map_err(|e| format!("the {n} state {shown}: {e}"))?;
        let size = s["bytes"].as_u64().unwrap_or(u64::MAX);
        if bytes.len() as u64 != size {
            return Err(format!(
                "the {n} state {shown} has {} bytes, the checkpoint wrote {size} (truncated or \
                 replaced)",
                bytes.len()
            ));
        }
        let (header, _) = read_state_file(&bytes).map_err(|e| format!("{shown}: {e}"))?;
        if header.step != step {
            return Err(format!(
                "the {n} state {shown} holds step {}, the checkpoint is of step {step}",
                header.step
            ));
        }
        if header.run_id != run_id {
            return Err(format!(
                "the {n} state {shown} was written by run {:x}, the checkpoint by run {run_id:x}",
                header.run_id
            ));
        }
        let sum = sha256(&bytes);
        if Some(sum.as_str()) != s["sha256"].as_str() {
            return Err(format!(
                "the {n} state {shown} has SHA-256 {sum}, the checkpoint recorded {}: its bytes \
                 changed",
                s["sha256"].as_str().unwrap_or("none")
            ));
        }
        let absolute = std::fs::canonicalize(&path).map_err(|e| format!("{shown}: {e}"))?;
        states.insert(n.to_string(), absolute);
    }
    Ok(Restart { step, states })
}
