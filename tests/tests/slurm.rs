//! `cosim sweep --scheduler slurm` against a real single-node SLURM (Debian's `slurm-wlm` and
//! `munge`, which `.ci/run` installs): munged, slurmctld and slurmd are started by the test in a
//! folder of their own, with their own key, socket, ports and state, and stopped at its end. A
//! two-case campaign is submitted as a job array; one task is cancelled while it computes
//! (SLURM sends SIGTERM to every process of the job), the collect job's table says where it
//! stands, and the campaign submitted again resumes it from its checkpoint to the results table
//! of a sweep run here.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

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

const INSTALL: &str = "install SLURM as .ci/run does: apt-get install slurm-wlm munge (as root)";

/// A SLURM cluster of one node, its daemons children of the test.
struct Slurm {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
}

fn program(name: &str) -> PathBuf {
    ["/usr/sbin", "/usr/bin", "/sbin", "/bin"]
        .iter()
        .map(|d| Path::new(d).join(name))
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{name} is not installed: {INSTALL}"))
}

impl Slurm {
    fn start(dir: &Path) -> Slurm {
        let out = Command::new("id").arg("-u").output().expect("id");
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            "0",
            "slurmd runs jobs as their users, so this test runs as root"
        );
        for p in ["sbatch", "squeue", "scancel", "sinfo"] {
            program(p);
        }
        std::fs::create_dir_all(dir.join("state")).unwrap();
        std::fs::create_dir_all(dir.join("spool")).unwrap();
        let socket = dir.join("munge.sock");
        let key = dir.join("munge.key");
        let made = Command::new(program("mungekey"))
            .args(["--create", "--bits", "1024", "--keyfile"])
            .arg(&key)
            .status()
            .unwrap();
        assert!(made.success(), "mungekey failed");
        let host = String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout)
            .unwrap()
            .trim()
            .to_string();
        // Ports of this test process's own, away from a cluster's 6817/6818.
        let port = 20000 + 2 * (std::process::id() % 10000);
        let conf = dir.join("slurm.conf");
        let d = dir.display();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=cosimtest\n\
                 SlurmctldHost={host}\n\
                 SlurmUser=root\n\
                 SlurmdUser=root\n\
                 AuthType=auth/munge\n\
                 CredType=cred/munge\n\
                 AuthInfo=socket={socket}\n\
                 StateSaveLocation={d}/state\n\
                 SlurmdSpoolDir={d}/spool\n\
                 SlurmctldPidFile={d}/slurmctld.pid\n\
                 SlurmdPidFile={d}/slurmd.pid\n\
                 SlurmctldLogFile={d}/slurmctld.log\n\
                 SlurmdLogFile={d}/slurmd.log\n\
                 SlurmctldPort={port}\n\
                 SlurmdPort={}\n\
                 ProctrackType=proctrack/linuxproc\n\
                 TaskPlugin=task/none\n\
                 JobAcctGatherType=jobacct_gather/none\n\
                 SchedulerType=sched/backfill\n\
                 SelectType=select/cons_tres\n\
                 SelectTypeParameters=CR_Core\n\
                 ReturnToService=2\n\
                 MpiDefault=none\n\
                 KillWait=30\n\
                 NodeName={host} CPUs=2 State=UNKNOWN\n\
                 PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
                port + 1,
                socket = socket.display()
            ),
        )
        .unwrap();
        let log = |name: &str| {
            Stdio::from(std::fs::File::create(dir.join(format!("{name}.out"))).unwrap())
        };
        let mut slurm = Slurm {
            dir: dir.to_path_buf(),
            conf: conf.clone(),
            daemons: vec![],
        };
        slurm.daemons.push(
            Command::new(program("munged"))
                .args(["--foreground", "--force"])
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--log-file={d}/munged.log"))
                .arg(format!("--pid-file={d}/munged.pid"))
                .arg(format!("--seed-file={d}/munged.seed"))
                .stdout(log("munged"))
                .stderr(log("munged-err"))
                .spawn()
                .unwrap(),
        );
        slurm.wait_for("munged's socket", || socket.exists());
        for (daemon, flags) in [("slurmctld", &["-D", "-c"][..]), ("slurmd", &["-D"][..])] {
            slurm.daemons.push(
                Command::new(program(daemon))
                    .args(flags)
                    .arg("-f")
                    .arg(&conf)
                    .stdout(log(daemon))
                    .stderr(log(&format!("{daemon}-err")))
                    .spawn()
                    .unwrap(),
            );
        }
        slurm.wait_for("the node idle", || {
            slurm
                .command("sinfo")
                .args(["-h", "-o", "%t"])
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        slurm
    }

    /// A SLURM command (or cosim, which runs sbatch) talking to this cluster.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn wait_for(&self, what: &str, mut ready: impl FnMut() -> bool) {
        let started = Instant::now();
        while !ready() {
            assert!(
                started.elapsed() < Duration::from_secs(300),
                "{what}: not within 300 s; the daemons' logs are in {}",
                self.dir.display()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Whether any of these jobs is queued or running.
    fn any_left(&self, jobs: &[&str]) -> bool {
        let o = self
            .command("squeue")
            .args(["-h", "-o", "%i", "-j", &jobs.join(",")])
            .output()
            .unwrap();
        !String::from_utf8_lossy(&o.stdout).trim().is_empty()
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        // Every job of this cluster cancelled (a test that failed half-way leaves some), and
        // given SLURM's KillWait to end; then slurmd, the controller and munge.
        if self.daemons.len() == 3 {
            let _ = self
                .command("scancel")
                .args(["--partition", "test"])
                .status();
            let started = Instant::now();
            while started.elapsed() < Duration::from_secs(40)
                && self
                    .command("squeue")
                    .args(["-h", "-o", "%i"])
                    .output()
                    .is_ok_and(|o| !o.stdout.is_empty())
            {
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        for d in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill")
                .args(["-TERM", &d.id().to_string()])
                .status();
            let _ = d.wait();
        }
    }
}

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
    let slurm = Slurm::start(&dir.join("cluster"));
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
