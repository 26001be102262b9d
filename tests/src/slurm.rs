//! A SLURM cluster of one node for the tests (Debian's `slurm-wlm` and `munge`, which
//! `.ci/run` installs): munged, slurmctld and slurmd started in a folder of their own, with their
//! own key, socket, ports and state, and stopped when it is dropped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub const INSTALL: &str =
    "install SLURM as .ci/run does: apt-get install slurm-wlm munge (as root)";

/// A SLURM cluster of one node, its daemons children of the test.
pub struct Slurm {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
}

pub fn program(name: &str) -> PathBuf {
    ["/usr/sbin", "/usr/bin", "/sbin", "/bin"]
        .iter()
        .map(|d| Path::new(d).join(name))
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{name} is not installed: {INSTALL}"))
}

impl Slurm {
    /// A cluster in `dir`; SLURM waits `kill_wait` seconds between the SIGTERM and the SIGKILL
    /// it sends to a cancelled job's processes.
    pub fn start(dir: &Path, kill_wait: u32) -> Slurm {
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
                 KillWait={kill_wait}\n\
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
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    pub fn wait_for(&self, what: &str, mut ready: impl FnMut() -> bool) {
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
    pub fn any_left(&self, jobs: &[&str]) -> bool {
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
