//! `cosim sweep --scheduler slurm` against a real single-node SLURM (Debian's `slurm-wlm` and
//! `munge`, which `.ci/run` installs): munged, slurmctld and slurmd are started by the test in a
//! folder of their own, with their own key, socket, ports and state, and stopped at its end. A
//! two-case campaign is submitted as a job array; one task is cancelled while it computes
//! (SLURM sends SIGTERM to every process of the job), the collect job's table says where it
//! stands, and the campaign submitted again resumes it from its checkpoint to the results table
//! of a sweep run here.

use std::path::Path;
use tests::slurm::Slurm;

/// Case `long` runs long enough to be cancelled after its first checkpoint.
const CAMPAIGN: &str = r#"
base = "base.toml"
checkpoint_every = 200
[[case]]
name = "long"
run.steps = 4000
[[case]]
name = "stiff"
filaments.bending = 0.5
"#;

fn results(out: &Path) -> Vec<serde_json::Map<String, serde_json::Value>> {
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The last submission's array and collect jobs, from DIR/slurm.jobs/submitted.json.
fn submitted(out: &Path) -> (String, String, Vec<u64>) {
    let text = std::fs::read_to_string(out.join("slurm.jobs/submitted.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let last = v.as_array().unwrap().last().unwrap().clone();
    let tasks = last["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    (
        last["array_job"].as_str().unwrap().to_string(),
        last["collect_job"].as_str().unwrap().to_string(),
        tasks,
    )
}

fn cosim_sweep(slurm: &Slurm, campaign: &Path, out: &Path, extra: &[&str]) -> String {
    let (code, text) = cosim_sweep_status(slurm, campaign, out, extra);
    assert_eq!(code, Some(0), "{text}");
    text
}

fn cosim_sweep_status(
    slurm: &Slurm,
    campaign: &Path,
    out: &Path,
    extra: &[&str],
) -> (Option<i32>, String) {
    let exe = tests::binary("cosim").get_program().to_owned();
    let o = slurm
        .command(exe.to_str().unwrap())
        .arg("sweep")
        .arg(campaign)
        .arg("--out")
        .arg(out)
        .args(["--progress-every", "0"])
        .args(extra)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code(), text)
}

#[test]
fn a_campaign_submitted_as_a_job_array_with_a_task_cancelled_and_resubmitted_gives_the_local_table()
{
    let dir = std::env::temp_dir().join(format!("cosim-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let slurm = Slurm::start(&dir.join("cluster"), 30);
    std::fs::write(dir.join("base.toml"), tests::tiny_scene(1500)).unwrap();
    let campaign = dir.join("campaign.toml");
    std::fs::write(&campaign, CAMPAIGN).unwrap();

    let here = dir.join("here");
    cosim_sweep(&slurm, &campaign, &here, &[]);

    let array = dir.join("array");
    let text = cosim_sweep(&slurm, &campaign, &array, &["--scheduler", "slurm"]);
    assert!(text.contains("submitted 2 cases"), "{text}");
    let (job, collect, tasks) = submitted(&array);
    assert_eq!(tasks, [0, 1]);
    // While its jobs are queued or running, a second submission is refused, naming them.
    let (code, text) = cosim_sweep_status(&slurm, &campaign, &array, &["--scheduler", "slurm"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("still queued or running") && text.contains(&job),
        "{text}"
    );
    // Cancel task 0 (case `long`) once it has checkpointed.
    let checkpointed = || {
        std::fs::read_dir(array.join("long/seg-0")).is_ok_and(|rd| {
            rd.flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("checkpoint-"))
        })
    };
    slurm.wait_for("case long's first checkpoint", checkpointed);
    let cancelled = slurm
        .command("scancel")
        .arg(format!("{job}_0"))
        .status()
        .unwrap();
    assert!(cancelled.success());
    slurm.wait_for("the first submission's jobs to end", || {
        !slurm.any_left(&[&job, &collect])
    });
    // The collect job wrote the table: `stiff` completed, `long` to resume.
    let rows = results(&array);
    assert_eq!(rows[1]["status"], "completed", "{rows:?}");
    let long = rows[0]["status"].as_str().unwrap();
    assert!(long.starts_with("pending (resumes at step"), "{long}");

    let text = cosim_sweep(&slurm, &campaign, &array, &["--scheduler", "slurm"]);
    assert!(text.contains("submitted 1 case "), "{text}");
    let (job, collect, tasks) = submitted(&array);
    assert_eq!(tasks, [0]);
    slurm.wait_for("the second submission's jobs to end", || {
        !slurm.any_left(&[&job, &collect])
    });
    let (a, b) = (results(&here), results(&array));
    assert_eq!(a.len(), b.len());
    assert_eq!(b[0]["segments"], 2, "{:?}", b[0]);
    assert_eq!(b[0]["resume_overlap_differing"], 0, "{:?}", b[0]);
    for (x, y) in a.iter().zip(&b) {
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
    // Everything done: a third submission submits nothing.
    let text = cosim_sweep(&slurm, &campaign, &array, &["--scheduler", "slurm"]);
    assert!(text.contains("nothing to submit"), "{text}");
    drop(slurm);
    let _ = std::fs::remove_dir_all(&dir);
}
