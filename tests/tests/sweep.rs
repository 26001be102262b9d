//! `cosim sweep`: every case runs as its own `cosim run`, a failed case does not stop the
//! others, an interrupted sweep resumes each case from its checkpoint to the results of an
//! uninterrupted one, and a bad campaign is refused before anything runs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn work(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_campaign(dir: &Path, steps: u64, campaign: &str) -> PathBuf {
    std::fs::write(dir.join("base.toml"), tests::tiny_scene(steps)).unwrap();
    let c = dir.join("campaign.toml");
    std::fs::write(&c, campaign).unwrap();
    c
}

fn sweep(campaign: &Path, out: &Path) -> (Option<i32>, String) {
    let o = tests::binary("cosim")
        .arg("sweep")
        .arg(campaign)
        .arg("--out")
        .arg(out)
        .args(["--progress-every", "0"])
        .output()
        .unwrap();
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

/// A sweep of `campaign` into `out` left running, `jobs` cases at once on any machine, its
/// output to `stdout`.
fn sweep_in_background(
    campaign: &Path,
    out: &Path,
    jobs: u32,
    stdout: impl Into<std::process::Stdio>,
) -> std::process::Child {
    tests::binary("cosim")
        .arg("sweep")
        .arg(campaign)
        .arg("--out")
        .arg(out)
        .args(["--progress-every", "0", "--jobs", &jobs.to_string()])
        .stdout(stdout)
        .spawn()
        .unwrap()
}

fn results(out: &Path) -> Vec<serde_json::Map<String, serde_json::Value>> {
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn a_sweep_runs_every_case_and_a_failed_case_does_not_stop_the_others() {
    let dir = work("cases");
    // The third case's step is far beyond the explicit advection's limit: its coupling
    // cannot converge at the first step.
    let c = write_campaign(
        &dir,
        60,
        r#"
base = "base.toml"
checkpoint_every = 20
[[case]]
name = "unstable"
fluid.reynolds = 1000.0
run.dt = 2.0
[[case]]
name = "slow"
[[case]]
name = "inertial"
fluid.reynolds = 1.0
"#,
    );
    let out = dir.join("out");
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(1), "{text}");
    let rows = results(&out);
    assert_eq!(rows.len(), 3);
    assert!(
        rows[0]["status"].as_str().unwrap().starts_with("failed"),
        "{text}"
    );
    for r in &rows[1..] {
        assert_eq!(r["status"], "completed", "{text}");
        assert_eq!(r["steps"], 60);
        // A filament in shear adds to the viscosity: the walls feel more than the fluid's
        // stress, and the stresslet accounts for it.
        let eta = r["eta_wall"].as_f64().unwrap();
        assert!(eta > 1.0 && eta < 1.5, "η_wall = {eta}");
        let s = r["eta_stress"].as_f64().unwrap();
        assert!(
            (s - eta).abs() < 0.02 * eta,
            "η_stress {s} against η_wall {eta}"
        );
        assert!(r["bending_tilde"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(rows[1]["reynolds"], 0.1);
    assert_eq!(rows[2]["reynolds"], 1.0);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    // Nothing is left to run: a second sweep starts nothing and says the failure again.
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(1), "{text}");
    assert!(!text.contains("started"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_interrupted_sweep_resumes_every_case_to_the_results_of_an_uninterrupted_one() {
    let dir = work("resume");
    let c = write_campaign(
        &dir,
        1500,
        r#"
base = "base.toml"
checkpoint_every = 200
[[case]]
name = "a"
[[case]]
name = "b"
filaments.bending = 0.5
"#,
    );
    let whole = dir.join("whole");
    let (code, text) = sweep(&c, &whole);
    assert_eq!(code, Some(0), "{text}");
    let parts = dir.join("parts");
    let mut child = sweep_in_background(&c, &parts, 2, std::process::Stdio::null());
    // Stop it once both cases have a checkpoint.
    let started = Instant::now();
    let checkpointed = |case: &str| {
        std::fs::read_dir(parts.join(case).join("seg-0"))
            .map(|rd| {
                rd.flatten()
                    .any(|e| e.file_name().to_string_lossy().starts_with("checkpoint-"))
            })
            .unwrap_or(false)
    };
    while !(checkpointed("a") && checkpointed("b")) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoints"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(128 + 15));
    let rows = results(&parts);
    assert!(rows.iter().all(|r| r["status"] != "completed"), "{rows:?}");
    // The sweep directory moved elsewhere resumes from its checkpoints as it would in place.
    let moved = dir.join("elsewhere/parts");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::rename(&parts, &moved).unwrap();
    let (code, text) = sweep(&c, &moved);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("from its checkpoint"), "{text}");
    let (a, b) = (results(&whole), results(&moved));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(y["segments"], 2, "{y:?}");
        assert_eq!(y["resume_overlap_differing"], 0, "{y:?}");
        for (k, v) in x {
            if [
                "segments",
                "resume_overlap_records",
                "wall_seconds",
                "simulated_time_per_wall_hour",
            ]
            .contains(&k.as_str())
            {
                continue;
            }
            assert_eq!(v, &y[k], "{}: {k}", x["case"]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_campaign_is_refused_before_anything_runs() {
    let dir = work("refused");
    let c = write_campaign(
        &dir,
        10,
        r#"
base = "base.toml"
[[case]]
name = "fine"
[[case]]
name = "bad"
filaments.nodes = 2
"#,
    );
    let out = dir.join("out");
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("case bad") && text.contains("filaments.nodes"),
        "{text}"
    );
    assert!(!out.exists());
    // A case whose scene changed after it ran is not mixed with its old records.
    let c = write_campaign(
        &dir,
        10,
        "base = \"base.toml\"\n[[case]]\nname = \"fine\"\n",
    );
    assert_eq!(sweep(&c, &out).0, Some(0));
    std::fs::write(
        dir.join("base.toml"),
        tests::tiny_scene(10).replace("reynolds = 0.1", "reynolds = 0.2"),
    )
    .unwrap();
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("case fine") && text.contains("changed"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_case_given_more_steps_is_extended_from_its_last_checkpoint() {
    let dir = work("extend");
    let campaign = |steps: u64| {
        format!(
            "base = \"base.toml\"\ncheckpoint_every = 100\n[set]\nrun.steps = {steps}\n\
             [[case]]\nname = \"a\"\n"
        )
    };
    let c = write_campaign(&dir, 10, &campaign(300));
    let (code, text) = sweep(&c, &dir.join("short"));
    assert_eq!(code, Some(0), "{text}");
    std::fs::write(&c, campaign(500)).unwrap();
    let (code, text) = sweep(&c, &dir.join("short"));
    assert_eq!(code, Some(0), "{text}");
    // The first run checkpointed its last step: the extension starts there.
    assert!(text.contains("from its checkpoint at step 300"), "{text}");
    let (code, text) = sweep(&c, &dir.join("whole"));
    assert_eq!(code, Some(0), "{text}");
    let (x, y) = (
        &results(&dir.join("whole"))[0],
        &results(&dir.join("short"))[0],
    );
    assert_eq!(y["steps"], 500);
    assert_eq!(y["segments"], 2);
    // The extension computes no step again: no records overlap.
    assert_eq!(y["resume_overlap_records"], 0);
    assert_eq!(y["resume_overlap_differing"], 0);
    for (k, v) in x {
        if ![
            "segments",
            "resume_overlap_records",
            "wall_seconds",
            "simulated_time_per_wall_hour",
        ]
        .contains(&k.as_str())
        {
            assert_eq!(v, &y[k], "{k}");
        }
    }
    // Fewer steps than it ran is another scene.
    std::fs::write(&c, campaign(400)).unwrap();
    let (code, text) = sweep(&c, &dir.join("short"));
    assert_eq!(code, Some(2), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pids of the live `cosim run` processes whose command line names `dir`.
fn runs_under(dir: &Path) -> Vec<u32> {
    let needle = dir.to_string_lossy().to_string();
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|pid| {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            cmd.contains(" run ") && cmd.contains(&needle) && !state.contains(") Z ")
        })
        .collect()
}

#[test]
fn a_sweep_killed_outright_leaves_no_case_running_and_resumes_and_a_live_case_is_never_doubled() {
    let dir = work("kill");
    let c = write_campaign(
        &dir,
        1500,
        "base = \"base.toml\"\ncheckpoint_every = 200\n[[case]]\nname = \"a\"\n\
         [[case]]\nname = \"b\"\nfilaments.bending = 0.5\n",
    );
    let whole = dir.join("whole");
    assert_eq!(sweep(&c, &whole).0, Some(0));
    let parts = dir.join("parts");
    let mut child = sweep_in_background(&c, &parts, 2, std::process::Stdio::null());
    let started = Instant::now();
    while runs_under(&parts).len() < 2 {
        assert!(started.elapsed() < Duration::from_secs(60), "no cases ran");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Killed once both cases have a checkpoint to resume from (however loaded the machine).
    let checkpointed = |case: &str| {
        std::fs::read_dir(parts.join(case).join("seg-0")).is_ok_and(|d| {
            d.flatten().any(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                n.starts_with("checkpoint-") && n.ends_with(".json")
            })
        })
    };
    while !(checkpointed("a") && checkpointed("b")) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint of both cases in 120 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // The cases stop with their sweep (they checkpoint the step they were at).
    let killed = Instant::now();
    while !runs_under(&parts).is_empty() {
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "cases still running 5 s after their sweep was killed: {:?}",
            runs_under(&parts)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let (code, text) = sweep(&c, &parts);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("from its checkpoint"), "{text}");
    for (x, y) in results(&whole).iter().zip(&results(&parts)) {
        for k in ["eta_wall", "n1", "steps"] {
            assert_eq!(x[k], y[k], "{}: {k}", x["case"]);
        }
    }
    // A case directory held by a live run (an orphan of a sweep killed some other way) is
    // refused by name; nothing is started beside it.
    let seg = whole.join("a/seg-0");
    let long = dir.join("long.toml");
    std::fs::write(&long, tests::tiny_scene(1_000_000)).unwrap();
    let mut orphan = tests::binary("cosim")
        .arg("run")
        .arg(&long)
        .arg("--out")
        .arg(&seg)
        .args(["--overwrite", "--quiet"])
        .spawn()
        .unwrap();
    // Up once its lock names it (nodes.json may be the old run's).
    let started = Instant::now();
    let mine = format!("pid {} ", orphan.id());
    while !std::fs::read_to_string(seg.join(".cosim.lock")).is_ok_and(|t| t.starts_with(&mine)) {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let (code, text) = sweep(&c, &whole);
    let _ = orphan.kill();
    let _ = orphan.wait();
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("still running") && text.contains(&seg.display().to_string()),
        "{text}"
    );
    assert!(
        text.contains(&format!("pid {} ", orphan.id())),
        "pid {}: {text}",
        orphan.id()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sweep_directory_holds_one_campaign_and_kept_results_are_taken_on_a_fresh_machine() {
    let dir = work("kept");
    let campaign = |cases: &str| format!("base = \"base.toml\"\ncommitted = \"kept\"\n{cases}");
    let ab = "[[case]]\nname = \"a\"\n[[case]]\nname = \"b\"\nfilaments.bending = 0.5\n";
    let c = write_campaign(&dir, 80, &campaign(ab));
    let first = dir.join("first");
    let (code, text) = sweep(&c, &first);
    assert_eq!(code, Some(0), "{text}");
    // Each completed case's result is kept beside the campaign.
    for case in ["a", "b"] {
        for f in [
            "row.json",
            "scene.toml",
            "report.json",
            "series.csv",
            "shapes.csv",
        ] {
            assert!(
                dir.join("kept").join(case).join(f).exists(),
                "{case}: no {f}"
            );
        }
    }
    // Another campaign in the same directory is refused by name; one that adds a case is not.
    std::fs::write(&c, campaign("[[case]]\nname = \"c\"\n")).unwrap();
    let (code, text) = sweep(&c, &first);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("belongs to another campaign") && text.contains("a, b"),
        "{text}"
    );
    std::fs::write(&c, campaign(&format!("{ab}[[case]]\nname = \"c\"\n"))).unwrap();
    let (code, text) = sweep(&c, &first);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("c: started"), "{text}");
    // On a fresh machine (a new sweep directory) the kept cases are done: nothing runs.
    let fresh = dir.join("fresh");
    let (code, text) = sweep(&c, &fresh);
    assert_eq!(code, Some(0), "{text}");
    assert!(!text.contains("started"), "{text}");
    assert!(text.contains("a: done (its result is kept"), "{text}");
    assert_eq!(results(&fresh), results(&first));
    assert!(!fresh.join("a/seg-0").exists());
    // A case whose scene changed runs again, and says why; the others stay done.
    std::fs::write(&c, campaign(&ab.replace("0.5", "0.6"))).unwrap();
    let again = dir.join("again");
    let (code, text) = sweep(&c, &again);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("b: its kept result")
            && text.contains("filaments.bending is 0.5 in the kept result, 0.6 here")
            && text.contains("it runs again"),
        "{text}"
    );
    assert!(
        text.contains("b: started") && !text.contains("a: started"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_case_run_until_steady_is_judged_at_each_check_runs_on_and_ends_at_its_run_steps_at_most() {
    let dir = work("steady");
    // Started from rest at Re 10, the flow between the walls 2 apart relaxes over
    // Re H²/π² ≈ 4: its wall stress cannot settle by t = 0.8, so the case is judged at t = 0.4
    // (the first multiple of 0.2 at or past the window 0.3), 0.6 and 0.8, and ends at
    // run.steps (80) not steady.
    let campaign = "base = \"base.toml\"\ncommitted = \"kept\"\ncheckpoint_every = 1000\n\
                    [until_steady]\nwindow = 0.3\ncheck_every = 0.2\n[set]\nrun.steps = 80\n\
                    fluid.initial = \"rest\"\nfluid.reynolds = 10.0\n[[case]]\nname = \"a\"\n";
    let c = write_campaign(&dir, 10, campaign);
    let out = dir.join("out");
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("a: not yet steady at t = 0.4000")
            && text.contains("it runs on to t = 0.6000"),
        "{text}"
    );
    let segments: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("a/segments.json")).unwrap())
            .unwrap();
    let starts: Vec<u64> = segments
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["start_step"].as_u64().unwrap())
        .collect();
    assert_eq!(starts, [0, 40, 60]);
    let row = &results(&out)[0];
    assert_eq!(row["steps"], 80);
    let ended = row["ended"].as_str().unwrap();
    assert!(ended.starts_with("not steady by t = 0.8000: "), "{ended}");
    // The same case run for a fixed 80 steps: the same results to the bit.
    let fixed = dir.join("fixed");
    std::fs::create_dir_all(&fixed).unwrap();
    let f = write_campaign(
        &fixed,
        10,
        "base = \"base.toml\"\n[set]\nrun.steps = 80\nfluid.initial = \"rest\"\n\
         fluid.reynolds = 10.0\n[[case]]\nname = \"a\"\n",
    );
    let (code, text) = sweep(&f, &fixed.join("out"));
    assert_eq!(code, Some(0), "{text}");
    let whole = &results(&fixed.join("out"))[0];
    for k in [
        "eta_wall",
        "eta_filaments",
        "n1",
        "window_from",
        "end_to_end",
    ] {
        assert_eq!(row[k], whole[k], "{k}");
    }
    assert_eq!(whole["ended"], serde_json::Value::Null);
    // The kept result (its scene at the steps it ran) is done on a fresh machine.
    let (code, text) = sweep(&c, &dir.join("fresh"));
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("a: done (its result is kept"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_steady_case_ends_at_its_first_check() {
    // Couette flow alone is steady from its first record: the case ends at t = 0.4, the first
    // check (window 0.3), of its run.steps = 500.
    let dir = work("steady-couette");
    let base = tests::tiny_scene(10);
    let fluid_only = &base[..base.find("[filaments]").unwrap()];
    std::fs::write(
        dir.join("base.toml"),
        format!("{fluid_only}[record]\ninterval = 2\n"),
    )
    .unwrap();
    let c = dir.join("campaign.toml");
    std::fs::write(
        &c,
        "base = \"base.toml\"\n[until_steady]\nwindow = 0.3\ncheck_every = 0.2\n[set]\n\
         run.steps = 500\n[[case]]\nname = \"couette\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(0), "{text}");
    let row = &results(&out)[0];
    assert_eq!(row["steps"], 40, "{text}");
    assert!(
        row["ended"].as_str().unwrap().starts_with("steady over"),
        "{row:?}"
    );
    assert_eq!(row["segments"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `python3 validation/paper/carry.py ACTION FOLDER`: its exit status and output.
fn carry(action: &str, folder: &Path) -> (Option<i32>, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../validation/paper/carry.py");
    let o = std::process::Command::new("python3")
        .arg(script)
        .arg(action)
        .arg(folder)
        .output()
        .unwrap();
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn a_case_in_progress_carried_to_a_fresh_folder_resumes_to_the_results_of_an_uninterrupted_one() {
    let dir = work("carry");
    let c = write_campaign(
        &dir,
        1500,
        // Kept elsewhere than cases/ (as the box checks keep theirs in their campaign's):
        // carry.py reads where.
        "base = \"base.toml\"\ncommitted = \"kept\"\ncheckpoint_every = 100\n\
         [[case]]\nname = \"a\"\n[[case]]\nname = \"b\"\nfilaments.bending = 0.5\n",
    );
    let whole = dir.join("whole");
    let (code, text) = sweep(&c, &whole);
    assert_eq!(code, Some(0), "{text}");
    std::fs::remove_dir_all(dir.join("kept")).unwrap();
    let out = dir.join("out");
    let mut child = sweep_in_background(&c, &out, 2, std::process::Stdio::null());
    let started = Instant::now();
    let checkpoints = |case: &str| {
        std::fs::read_dir(out.join(case).join("seg-0"))
            .map(|rd| {
                rd.flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with("checkpoint-"))
                    .count()
            })
            .unwrap_or(0)
    };
    while checkpoints("a") == 0 || checkpoints("b") == 0 {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoints"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Nothing is packed while the sweep runs.
    let (code, text) = carry("save", &dir);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("a sweep is running there"), "{text}");
    assert!(!dir.join("carry.tar.xz").exists());
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    assert_eq!(child.wait().unwrap().code(), Some(128 + 15));
    let (code, text) = carry("save", &dir);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("2 cases in progress carried"), "{text}");
    // A new machine: only the committed folder, no sweep directory. The carry does not
    // overwrite one that exists.
    let (code, text) = carry("restore", &dir);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("exists"), "{text}");
    std::fs::remove_dir_all(&out).unwrap();
    let (code, text) = carry("restore", &dir);
    assert_eq!(code, Some(0), "{text}");
    // What was carried: one checkpoint a case, with its states.
    for case in ["a", "b"] {
        assert_eq!(checkpoints(case), 1, "{case}");
    }
    // A carry is not replaced by a sweep directory that is behind it (here: without case a).
    let aside = dir.join("a-aside");
    std::fs::rename(out.join("a"), &aside).unwrap();
    let (code, text) = carry("save", &dir);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("carries a from step") && text.contains("not at all"),
        "{text}"
    );
    std::fs::rename(&aside, out.join("a")).unwrap();
    let (code, text) = sweep(&c, &out);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("from its checkpoint"), "{text}");
    let (whole_rows, carried_rows) = (results(&whole), results(&out));
    assert_eq!(whole_rows.len(), 2);
    assert_eq!(carried_rows.len(), 2);
    for (x, y) in whole_rows.iter().zip(&carried_rows) {
        assert_eq!(y["segments"], 2, "{y:?}");
        assert_eq!(y["resume_overlap_differing"], 0, "{y:?}");
        for (k, v) in x {
            if [
                "segments",
                "resume_overlap_records",
                "wall_seconds",
                "simulated_time_per_wall_hour",
            ]
            .contains(&k.as_str())
            {
                continue;
            }
            assert_eq!(v, &y[k], "{}: {k}", x["case"]);
        }
    }
    // Both completed and kept: nothing is left in progress to carry.
    let (code, text) = carry("save", &dir);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("no case in progress"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_case_kept_by_another_sweep_while_this_one_runs_is_taken_as_done_not_run_again() {
    let dir = work("kept-meanwhile");
    let c = write_campaign(
        &dir,
        1500,
        "base = \"base.toml\"\ncommitted = \"kept\"\ncheckpoint_every = 500\n\
         [[case]]\nname = \"first\"\n[[case]]\nname = \"second\"\nfilaments.bending = 0.5\n",
    );
    let (code, text) = sweep(&c, &dir.join("whole"));
    assert_eq!(code, Some(0), "{text}");
    let (kept, aside) = (dir.join("kept"), dir.join("second-aside"));
    std::fs::remove_dir_all(kept.join("first")).unwrap();
    std::fs::rename(kept.join("second"), &aside).unwrap();
    // A second sweep, one case at a time: "second" waits behind "first". While "first" runs,
    // another sweep (here: the rename) keeps "second".
    let out = dir.join("out");
    let log = dir.join("sweep.log");
    let mut child = sweep_in_background(&c, &out, 1, std::fs::File::create(&log).unwrap());
    let started = Instant::now();
    while !out.join("first").join("seg-0").is_dir() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "first never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        !out.join("second").join("segments.json").exists(),
        "second started before first ended"
    );
    std::fs::rename(&aside, kept.join("second")).unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(0));
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        text.contains("second: done (its result was kept in"),
        "{text}"
    );
    assert!(
        !out.join("second").join("segments.json").exists(),
        "second ran again: {text}"
    );
    let (whole, now) = (results(&dir.join("whole")), results(&out));
    assert_eq!(now.len(), 2);
    for k in ["case", "eta_wall", "n1"] {
        assert_eq!(whole[1].get(k), now[1].get(k), "{k}");
    }
    assert!(now[1].contains_key("eta_wall"), "{:?}", now[1]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `cosim sweep` with `extra` arguments, left running, its output to a file.
fn sweep_with(campaign: &Path, out: &Path, extra: &[&str], log: &Path) -> std::process::Child {
    tests::binary("cosim")
        .arg("sweep")
        .arg(campaign)
        .arg("--out")
        .arg(out)
        .args(["--progress-every", "0"])
        .args(extra)
        .stdout(std::fs::File::create(log).unwrap())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn single_cases_share_a_sweep_directory_and_collect_gives_the_whole_sweeps_table() {
    let dir = work("single");
    let c = write_campaign(
        &dir,
        3000,
        "base = \"base.toml\"\ncheckpoint_every = 200\n[[case]]\nname = \"a\"\n\
         [[case]]\nname = \"b\"\nfilaments.bending = 0.5\n",
    );
    let whole = dir.join("whole");
    assert_eq!(sweep(&c, &whole).0, Some(0));
    let parts = dir.join("parts");
    // A case the campaign lacks is refused, naming the ones it has.
    let o = tests::binary("cosim")
        .args([
            "sweep",
            c.to_str().unwrap(),
            "--out",
            parts.to_str().unwrap(),
        ])
        .args(["--case", "nosuch"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{text}");
    assert!(
        text.contains("--case nosuch") && text.contains("its cases are a, b"),
        "{text}"
    );
    // 3000 steps: the cases run for many seconds, while the refusals below take a fraction.
    let mut a = sweep_with(&c, &parts, &["--case", "a"], &dir.join("a.log"));
    let mut b = sweep_with(&c, &parts, &["--case", "b"], &dir.join("b.log"));
    let started = Instant::now();
    while runs_under(&parts).len() < 2 {
        assert!(started.elapsed() < Duration::from_secs(60), "no cases ran");
        std::thread::sleep(Duration::from_millis(20));
    }
    // While they run: the whole campaign, its tables and a second sweep of case a are refused.
    for (extra, held, by) in [
        (&[][..], parts.clone(), "single cases of its campaign"),
        (
            &["--collect"][..],
            parts.clone(),
            "single cases of its campaign",
        ),
        (&["--case", "a"][..], parts.join("a"), "pid "),
    ] {
        let o = tests::binary("cosim")
            .args([
                "sweep",
                c.to_str().unwrap(),
                "--out",
                parts.to_str().unwrap(),
            ])
            .args(extra)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {text}");
        assert!(
            text.contains(&format!(
                "--out {}: another sweep is running in it ({by}",
                held.display()
            )),
            "{extra:?}: {text}"
        );
    }
    assert_eq!(a.wait().unwrap().code(), Some(0));
    assert_eq!(b.wait().unwrap().code(), Some(0));
    let said = std::fs::read_to_string(dir.join("a.log")).unwrap();
    assert!(said.contains("a: completed;"), "{said}");
    // A single case writes no campaign table: that is --collect's.
    assert!(!parts.join("results.json").exists());
    let (code, text) = {
        let o = tests::binary("cosim")
            .args([
                "sweep",
                c.to_str().unwrap(),
                "--out",
                parts.to_str().unwrap(),
            ])
            .arg("--collect")
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).to_string(),
        )
    };
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("2 of 2 cases completed"), "{text}");
    assert!(runs_under(&parts).is_empty(), "--collect started a case");
    for (x, y) in results(&whole).iter().zip(&results(&parts)) {
        for (k, v) in x {
            if ["wall_seconds", "simulated_time_per_wall_hour"].contains(&k.as_str()) {
                continue;
            }
            assert_eq!(v, &y[k], "{}: {k}", x["case"]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn collect_starts_nothing_and_names_the_cases_not_completed() {
    let dir = work("collect");
    let c = write_campaign(
        &dir,
        40,
        "base = \"base.toml\"\n[[case]]\nname = \"a\"\n[[case]]\nname = \"b\"\n",
    );
    let out = dir.join("out");
    let o = tests::binary("cosim")
        .args(["sweep", c.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--case", "b", "--progress-every", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let o = tests::binary("cosim")
        .args(["sweep", c.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .arg("--collect")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}");
    assert!(
        text.contains("1 of 2 cases completed") && text.contains("not completed: a (pending)"),
        "{text}"
    );
    assert!(
        !out.join("a/segments.json").exists(),
        "--collect ran case a"
    );
    let rows = results(&out);
    assert_eq!(rows[0]["status"], "pending");
    assert_eq!(rows[1]["status"], "completed");
    let _ = std::fs::remove_dir_all(&dir);
}
