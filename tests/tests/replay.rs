//! `cosim replay`: a run recorded with `[record] markers = true` replays bit for bit with the
//! model that made it (flexible and rigid), and with another model the first difference and
//! the divergence over time are reported, with a failing exit status.

use std::path::{Path, PathBuf};

fn cosim() -> std::process::Command {
    tests::binary("cosim")
}

/// The quickstart for 30 steps, every exchanged message recorded, in `model`.
fn record(model: &str) -> PathBuf {
    let text = std::fs::read_to_string(tests::scenes().join("quickstart.toml"))
        .unwrap()
        .replace("steps = 400", "steps = 30")
        .replace("interval = 10", "interval = 10\nmarkers = true")
        .replace(
            "[filaments]",
            &format!("[filaments]\nimplementation = \"{model}\""),
        );
    let dir = std::env::temp_dir().join(format!("cosim-replay-{model}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let o = cosim()
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join("run"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("run/run.mcap")
}

fn replay(file: &Path, args: &[&str]) -> (Option<i32>, String) {
    let o = cosim().arg("replay").arg(file).args(args).output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code(), text)
}

#[test]
fn a_record_replays_bit_for_bit_with_the_model_that_made_it() {
    for model in ["flexible", "rigid"] {
        let file = record(model);
        let (code, text) = replay(&file, &[]);
        assert_eq!(code, Some(0), "{model}: {text}");
        assert!(
            text.contains("identical: every output of 30 steps"),
            "{text}"
        );
    }
}

#[test]
fn another_model_is_reported_where_it_departs_and_how_far_over_time() {
    let file = record("rigid");
    let csv = file.with_file_name("divergence.csv");
    let (code, text) = replay(
        &file,
        &[
            "--implementation",
            "flexible",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("the outputs differ from the record: at step 0, iteration"),
        "{text}"
    );
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 31, "{rows}");
    // The flexible filament leaves the rigid one's path: the offset grows from step 0 on.
    let offset = |line: &str| line.split(',').nth(2).unwrap().parse::<f64>().unwrap();
    let lines: Vec<&str> = rows.lines().skip(1).collect();
    assert!(offset(lines[29]) > offset(lines[0]), "{rows}");
    assert!(offset(lines[0]) > 0.0, "{rows}");
}

#[test]
fn a_record_without_the_exchanged_messages_is_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("cosim-replay-plain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = cosim()
        .arg("run")
        .arg(tests::scenes().join("quickstart.toml"))
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (code, text) = replay(&dir.join("run.mcap"), &[]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("markers = true"), "{text}");
}
