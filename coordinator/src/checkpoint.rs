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
    // The same scene, or the same with more steps (the run extended) or other records (what
    // is recorded does not change what is simulated: each record option is tested to leave
    // the nodes' states bit for bit as they are).
    let written = c["scene"].as_str().ok_or("the checkpoint holds no scene")?;
    let recorded = c["scene_sha256"].as_str().unwrap_or("");
    if recorded != sha256(written.as_bytes()) {
        return Err("its scene does not match its scene_sha256: the checkpoint was edited".into());
    }
    let theirs = Scene::from_toml(written).map_err(|e| format!("its scene: {e}"))?;
    let mine = scene.to_toml();
    // Compared as read: a field a later cosim added, at its default, is the same scene.
    let read = theirs.to_toml();
    if read != mine {
        // Their scene with my records, and with my steps as well.
        let mut beside = theirs.clone();
        beside.record = scene.record.clone();
        let mut extended = beside.clone();
        extended.run.steps = scene.run.steps;
        if theirs.run.steps > scene.run.steps || extended.to_toml() != mine {
            // Named past the records, which may differ.
            let why = scene_difference(&beside.to_toml(), &mine, "in the checkpoint")
                .unwrap_or_else(|| "the scenes differ".into());
            return Err(format!(
                "written by another scene: {why} (only a larger run.steps and the [record] \
                 table may differ)"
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

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::state::{state_file, StateHeader};
    use serde_json::json;

    const SCENE: &str = r#"
[run]
name = "ck"
steps = 100
dt = 0.01

[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
shear_rate = 1.0
"#;
    const RUN: u64 = 0xabc;
    const STEP: u64 = 40;

    /// A folder holding checkpoint-40.json of run abc and its fluid state, written by hand
    /// in the documented format (not by the writer under test); `edit` changes its JSON.
    fn folder(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("cosim-ck-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let scene = Scene::from_toml(SCENE).unwrap().to_toml();
        let bytes = state_file(
            StateHeader {
                step: STEP,
                run_id: RUN,
            },
            b"the fluid's state",
        );
        std::fs::write(dir.join("fluid-40.state"), &bytes).unwrap();
        let mut c = json!({
            "format": 2, "step": STEP, "run_id": "abc",
            "scene": scene, "scene_sha256": sha256(scene.as_bytes()),
            "states": {"fluid": {"file": "fluid-40.state", "bytes": bytes.len(),
                                 "sha256": sha256(&bytes)}},
        });
        edit(&mut c);
        std::fs::write(dir.join("checkpoint-40.json"), c.to_string()).unwrap();
        dir
    }

    fn read_in(dir: &Path, scene: &str) -> Result<Restart, String> {
        read(
            &dir.join("checkpoint-40.json"),
            &Scene::from_toml(scene).unwrap(),
            &["fluid"],
        )
    }

    fn refused(dir: &Path, scene: &str, says: &[&str]) {
        let e = read_in(dir, scene).unwrap_err();
        for s in says {
            assert!(e.contains(s), "{e:?} should say {s:?}");
        }
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_sound_checkpoint_is_read_with_its_states_beside_it_wherever_the_folder_is() {
        let dir = folder("sound", |_| {});
        let r = read_in(&dir, SCENE).unwrap();
        assert_eq!(r.step, STEP);
        let state = std::fs::canonicalize(dir.join("fluid-40.state")).unwrap();
        assert_eq!(r.states, BTreeMap::from([("fluid".to_string(), state)]));
        // Moved: the states are found beside the checkpoint.
        let moved = dir.with_extension("moved");
        let _ = std::fs::remove_dir_all(&moved);
        std::fs::rename(&dir, &moved).unwrap();
        let r = read_in(&moved, SCENE).unwrap();
        assert_eq!(
            r.states["fluid"].parent().unwrap(),
            std::fs::canonicalize(&moved).unwrap()
        );
        // Extended: the same scene with more steps continues from it.
        let longer = SCENE.replace("steps = 100", "steps = 200");
        assert_eq!(read_in(&moved, &longer).unwrap().step, STEP);
        let _ = std::fs::remove_dir_all(&moved);
    }

    #[test]
    fn a_checkpoint_of_an_older_cosim_that_left_out_a_defaulted_field_is_the_same_scene() {
        // As a cosim before `fluid.wall_stencil` wrote it: the field absent, at its default.
        let dir = folder("older", |c| {
            let s = c["scene"]
                .as_str()
                .unwrap()
                .replace("wall_stencil = \"renormalised\"\n", "");
            assert!(!s.contains("wall_stencil"), "{s}");
            c["scene_sha256"] = json!(sha256(s.as_bytes()));
            c["scene"] = json!(s);
        });
        assert_eq!(read_in(&dir, SCENE).unwrap().step, STEP);
        // The same field at another value is another scene.
        let image = SCENE.replace(
            "shear_rate = 1.0",
            "shear_rate = 1.0\nwall_stencil = \"image\"",
        );
        // Another field is named as itself, not as the field the older cosim left out.
        let e = read_in(&dir, &SCENE.replace("dt = 0.01", "dt = 0.02")).unwrap_err();
        assert!(e.contains("run.dt") && !e.contains("wall_stencil"), "{e}");
        refused(&dir, &image, &["fluid.wall_stencil"]);
    }

    #[test]
    fn other_records_continue_from_it_and_other_physics_beside_them_is_refused() {
        let dir = folder("record", |_| {});
        // What is recorded, and how often: the same simulation, with or without more steps.
        let records = SCENE.to_string() + "\n[record]\ninterval = 20\nfields_every = 40\n";
        assert_eq!(read_in(&dir, &records).unwrap().step, STEP);
        let longer = records.replace("steps = 100", "steps = 200");
        assert_eq!(read_in(&dir, &longer).unwrap().step, STEP);
        // Not fewer steps, and not another field beside the records.
        refused(
            &dir,
            &records.replace("steps = 100", "steps = 60"),
            &["run.steps is 100 in the checkpoint, 60 here"],
        );
        let dir = folder("record", |_| {});
        refused(
            &dir,
            &records.replace("reynolds = 0.1", "reynolds = 0.2"),
            &["fluid.reynolds", "[record] table may differ"],
        );
    }

    #[test]
    fn another_scene_or_step_is_refused_naming_the_field() {
        let dir = folder("scene", |_| {});
        let e = read_in(&dir, &SCENE.replace("reynolds = 0.1", "reynolds = 0.2")).unwrap_err();
        assert!(
            e.contains("fluid.reynolds is 0.1 in the checkpoint, 0.2 here"),
            "{e}"
        );
        // Fewer steps is another scene too, and so is a step at or past the end.
        refused(
            &dir,
            &SCENE.replace("steps = 100", "steps = 40"),
            &["run.steps is 100 in the checkpoint, 40 here"],
        );
        let dir = folder("late", |c| {
            c["step"] = json!(100);
        });
        refused(&dir, SCENE, &["step 100 is not before run.steps = 100"]);
    }

    #[test]
    fn an_edited_or_foreign_checkpoint_is_refused() {
        let dir = folder("edited", |c| {
            let s = c["scene"].as_str().unwrap().replace("0.1", "0.2");
            c["scene"] = json!(s);
        });
        refused(&dir, SCENE, &["does not match its scene_sha256"]);
        let dir = folder("old", |c| {
            c.as_object_mut().unwrap().remove("format");
        });
        refused(&dir, SCENE, &["older cosim"]);
        let dir = folder("newer", |c| c["format"] = json!(3));
        refused(&dir, SCENE, &["format 3; this cosim reads format 2"]);
        let dir = folder("nostep", |c| {
            c.as_object_mut().unwrap().remove("step");
        });
        refused(&dir, SCENE, &["no step"]);
        let dir = folder("norun", |c| c["run_id"] = json!("not hex"));
        refused(&dir, SCENE, &["no run id"]);
        let dir = folder("nostate", |c| c["states"] = json!({}));
        refused(&dir, SCENE, &["no state of the fluid node"]);
        for path in [
            "/tmp/fluid-40.state",
            "../fluid-40.state",
            "sub/fluid-40.state",
        ] {
            let dir = folder("path", |c| c["states"]["fluid"]["file"] = json!(path));
            refused(&dir, SCENE, &["not a file name beside the checkpoint"]);
        }
    }

    #[test]
    fn a_missing_truncated_changed_or_foreign_state_is_refused_naming_it() {
        let dir = folder("missing", |_| {});
        std::fs::remove_file(dir.join("fluid-40.state")).unwrap();
        refused(&dir, SCENE, &["the fluid state", "fluid-40.state"]);
        let dir = folder("truncated", |_| {});
        let f = dir.join("fluid-40.state");
        let bytes = std::fs::read(&f).unwrap();
        std::fs::write(&f, &bytes[..bytes.len() - 1]).unwrap();
        refused(
            &dir,
            SCENE,
            &["truncated or replaced", "the checkpoint wrote"],
        );
        // One bit flipped in the component's bytes: same size and header, another checksum.
        let dir = folder("flipped", |_| {});
        let f = dir.join("fluid-40.state");
        let mut bytes = std::fs::read(&f).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&f, &bytes).unwrap();
        refused(&dir, SCENE, &["SHA-256", "its bytes changed"]);
        // A state of another step, or of another run, under this checkpoint (its size and
        // checksum recorded as its own, so that only the header can tell).
        for (name, header, says) in [
            (
                "step",
                StateHeader {
                    step: 39,
                    run_id: RUN,
                },
                "holds step 39, the checkpoint is of step 40",
            ),
            (
                "run",
                StateHeader {
                    step: STEP,
                    run_id: 0xdef,
                },
                "was written by run def, the checkpoint by run abc",
            ),
        ] {
            let bytes = state_file(header, b"the fluid's state");
            let dir = folder(name, |c| {
                c["states"]["fluid"]["bytes"] = json!(bytes.len());
                c["states"]["fluid"]["sha256"] = json!(sha256(&bytes));
            });
            std::fs::write(dir.join("fluid-40.state"), &bytes).unwrap();
            refused(&dir, SCENE, &[says]);
        }
        let dir = folder("garbage", |c| c["states"]["fluid"]["bytes"] = json!(3));
        std::fs::write(dir.join("fluid-40.state"), b"abc").unwrap();
        refused(&dir, SCENE, &["too short for a state file"]);
    }

    #[test]
    fn the_checksum_is_sha256() {
        // FIPS 180-2's example.
        assert_eq!(
            sha256(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
