//! Node handles: child processes (iceoryx2 transport) and threads (in-process transport).

use crate::master::NodeHandle;
use interfaces::ipc::WaitMode;
use interfaces::node::NodeError;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The program of a node: a binary of this build (next to the running `cosim`), or an
/// external command from the scene, run in the scene's directory.
#[derive(Debug, Clone, PartialEq)]
pub enum Program {
    Sibling(&'static str),
    /// A binary of this build started by a launcher: the fluid on several MPI ranks
    /// (`launcher` holds the launcher's command line up to the program).
    Launched {
        launcher: Vec<String>,
        binary: &'static str,
        /// Set for the launcher (Open MPI's MCA variables: [`interfaces::scene::Launcher`]).
        env: Vec<(String, String)>,
    },
    Command {
        argv: Vec<String>,
        dir: std::path::PathBuf,
    },
}

impl Program {
    /// The program a scene names for the node `name` (`fluid` or `filaments`).
    pub fn for_node(scene: &interfaces::Scene, scene_path: &Path, name: &str) -> Program {
        match (name, scene.filaments.as_ref()) {
            ("fluid", _) => match scene.fluid.as_ref().filter(|f| f.ranks > 1) {
                Some(f) => {
                    let mut launcher = f.launcher.command(f.ranks, &f.launcher_args, "");
                    launcher.pop();
                    Program::Launched {
                        launcher,
                        binary: "fluid-node",
                        env: f.launcher.environment(f.threads),
                    }
                }
                None => Program::Sibling("fluid-node"),
            },
            (_, Some(f)) if f.fmu.is_some() => Program::Sibling("fmu-node"),
            (_, Some(f)) => match &f.command {
                Some(argv) => Program::Command {
                    argv: argv.clone(),
                    dir: scene_path
                        .parent()
                        .map_or_else(|| ".".into(), Path::to_path_buf),
                },
                None => Program::Sibling(f.implementation.binary()),
            },
            (_, None) => Program::Sibling("filament-node"),
        }
    }

    /// Refuse, naming it, a command whose program cannot be started: not found (on PATH, or
    /// relative to the scene's folder when it names a path), a directory, or not executable.
    pub fn check(&self) -> Result<(), String> {
        let (argv, dir, shown) = match self {
            Program::Sibling(_) => return Ok(()),
            Program::Command { argv, dir } => {
                (argv, dir.clone(), format!("filaments.command = {argv:?}"))
            }
            Program::Launched { launcher, .. } => (
                launcher,
                std::path::PathBuf::from("."),
                format!(
                    "fluid.launcher ({}; Debian's Open MPI: apt-get install openmpi-bin)",
                    launcher.join(" ")
                ),
            ),
        };
        let Some(program) = argv.first() else {
            return Err("filaments.command is empty".into());
        };
        let path = if program.contains('/') {
            Some(dir.join(program))
        } else {
            std::env::var_os("PATH").and_then(|p| {
                std::env::split_paths(&p)
                    .map(|d| d.join(program))
                    .find(|c| c.is_file())
            })
        };
        let Some(path) = path else {
            return Err(format!("{shown}: {program} is not found on PATH"));
        };
        use std::os::unix::fs::PermissionsExt;
        match std::fs::metadata(&path) {
            Err(e) => Err(format!("{shown}: {}: {e}", path.display())),
            Ok(m) if m.is_dir() => Err(format!("{shown}: {} is a directory", path.display())),
            Ok(m) if m.permissions().mode() & 0o111 == 0 => Err(format!(
                "{shown}: {} is not executable (chmod +x, or name its interpreter first)",
                path.display()
            )),
            Ok(_) => Ok(()),
        }
    }

    /// How to start it by hand, for `--attach`.
    pub fn display(&self) -> String {
        match self {
            Program::Sibling(b) => b.to_string(),
            Program::Launched {
                launcher, binary, ..
            } => format!("{} {binary}", launcher.join(" ")),
            Program::Command { argv, .. } => argv.join(" "),
        }
    }
}

/// How long a launcher may take to end its ranks after a SIGTERM (Open MPI's own escalation to
/// SIGKILL takes a few seconds).
const LAUNCHER_GRACE: Duration = Duration::from_secs(10);

pub struct ProcessNode {
    name: String,
    child: Child,
    core: Option<usize>,
    /// Where its stdout and stderr go.
    log: std::path::PathBuf,
    /// Started by a launcher (mpirun, srun), which must end its ranks itself (each rank is
    /// in a process group of its own, beyond a kill of the launcher's group): the ranks'
    /// binary, by which they are found with this run's id (srun's ranks are children of
    /// SLURM's step daemon, not of srun).
    rank_binary: Option<std::path::PathBuf>,
    run_id: u64,
    /// Where the node keeps its files (its ranks' standings: [`interfaces::standing`]).
    out_dir: std::path::PathBuf,
}

impl ProcessNode {
    /// Start `program` (a binary next to the running `cosim`, or the scene's command in the
    /// scene's directory) as node `name` of run `run_id`. It gets its
    /// own process group, so a terminal's Ctrl-C reaches only the coordinator, which then stops
    /// the nodes itself.
    pub fn spawn(
        program: &Program,
        name: &str,
        scene: &Path,
        run_id: u64,
        core: Option<usize>,
        mode: WaitMode,
        out_dir: &Path,
        restore: Option<&Path>,
    ) -> Result<ProcessNode, String> {
        let log = out_dir.join(format!("{name}.log"));
        let stderr = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        let sibling = |binary: &str| -> Result<std::path::PathBuf, String> {
            let exe = std::env::current_exe().map_err(|e| e.to_string())?;
            exe.parent()
                .map(|d| d.join(binary))
                .ok_or_else(|| "no directory for the node binaries".into())
        };
        let built = "the node binaries are built with `cargo build --release --workspace`";
        let mut rank_binary = None;
        let (mut c, path, hint) = match program {
            Program::Sibling(binary) => {
                let path = sibling(binary)?;
                (Command::new(&path), path, built)
            }
            Program::Launched {
                launcher,
                binary,
                env,
            } => {
                let mut c = Command::new(&launcher[0]);
                let ranks = sibling(binary)?;
                c.args(&launcher[1..]).arg(&ranks);
                rank_binary = Some(ranks);
                c.envs(env.iter().map(|(k, v)| (k, v)));
                (
                    c,
                    std::path::PathBuf::from(launcher[0].clone()),
                    "fluid.ranks > 1 is started by fluid.launcher, with fluid-node built \
                     `--features mpi`",
                )
            }
            Program::Command { argv, dir } => {
                let mut c = Command::new(&argv[0]);
                c.args(&argv[1..]).current_dir(dir);
                (
                    c,
                    std::path::PathBuf::from(argv.join(" ")),
                    "filaments.command is run in the scene's directory",
                )
            }
        };
        c.arg("--scene")
            .arg(scene)
            .arg("--run-id")
            .arg(format!("{run_id:x}"))
            .stdin(Stdio::null())
            .stdout(
                stderr
                    .try_clone()
                    .map_err(|e| format!("{}: {e}", log.display()))?,
            )
            .stderr(stderr)
            .process_group(0);
        // A launcher binds its ranks itself: the core of a launched node is not passed.
        let core = core.filter(|_| !matches!(program, Program::Launched { .. }));
        if let Some(core) = core {
            c.arg("--core").arg(core.to_string());
        }
        match mode {
            WaitMode::Spin => c.arg("--spin"),
            WaitMode::Event { spin } => c.arg("--spin-us").arg(spin.as_micros().to_string()),
        };
        c.arg("--checkpoint-dir").arg(out_dir);
        if let Some(r) = restore {
            c.arg("--restore").arg(r);
        }
        if rank_binary.is_some() {
            // The launcher is the node's parent: rank 0 watches this process itself, to end
            // the job within a second if the coordinator dies.
            let me = std::process::id();
            if let Some(start) = interfaces::node::process_start(me) {
                c.arg("--coordinator").arg(format!("{me}:{start}"));
            }
            // Its ranks' standings are this run's alone (a run before it in this folder may
            // have left some, and other ranks).
            let old = interfaces::standing::folder(out_dir, name);
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(|e| format!("{}: {e}", old.display()))?;
            }
        }
        let child = c
            .spawn()
            .map_err(|e| format!("cannot start {}: {e} ({hint})", path.display()))?;
        Ok(ProcessNode {
            name: name.into(),
            child,
            core,
            log,
            rank_binary,
            run_id,
            out_dir: out_dir.to_path_buf(),
        })
    }

    /// A launched node's ranks on this machine: the launcher's descendants (mpirun's) and the
    /// processes of the node's binary with this run's id (srun's).
    fn ranks(&self) -> Vec<u32> {
        let mut found = descendants(self.child.id());
        for pid in self.rank_processes() {
            if !found.contains(&pid) {
                found.push(pid);
            }
        }
        found
    }

    /// The processes of a launched node's binary with this run's id.
    fn rank_processes(&self) -> Vec<u32> {
        self.rank_binary.as_ref().map_or_else(Vec::new, |binary| {
            processes_of(binary, &format!("{:x}", self.run_id))
        })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl NodeHandle for ProcessNode {
    fn name(&self) -> &str {
        &self.name
    }
    fn check(&mut self) -> Result<(), String> {
        match self.child.try_wait() {
            Ok(None) => Ok(()),
            Ok(Some(status)) => {
                let how = match (status.code(), status.signal()) {
                    (_, Some(sig)) => format!("was killed by signal {sig}"),
                    (Some(code), _) => format!("exited with status {code}"),
                    _ => "exited".into(),
                };
                let said = report(&std::fs::read_to_string(&self.log).unwrap_or_default());
                Err(if said.is_empty() {
                    format!("process {} {how}", self.child.id())
                } else {
                    format!("process {} {how}: {said}", self.child.id())
                })
            }
            Err(e) => Err(format!("cannot watch process {}: {e}", self.child.id())),
        }
    }
    fn stop(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        let mut exited = false;
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                exited = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if !exited && self.rank_binary.is_some() {
            // SIGTERM first: the launcher passes it to its ranks (a stopped one is continued)
            // and reaps them; a SIGKILL would leave them to die on their own, later.
            if let Some(pid) = rustix::process::Pid::from_raw(self.child.id() as i32) {
                let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
            }
            let deadline = Instant::now() + LAUNCHER_GRACE;
            while Instant::now() < deadline {
                if let Ok(Some(_)) = self.child.try_wait() {
                    exited = true;
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        // The launcher's ranks, found before it goes (each is in a process group of its own;
        // srun's are not its children, and outlive it when it is killed).
        let ranks = match (&self.rank_binary, exited) {
            (None, _) => vec![],
            (Some(_), false) => self.ranks(),
            // A launcher reaped: its pid may be another process's now, so not its children.
            (Some(_), true) => self.rank_processes(),
        };
        if !exited {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        for pid in ranks {
            if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
                let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
            }
        }
        // The node's own process group (it was started as its leader): whatever it started
        // (an external node's interpreter, a shell's children) goes with it.
        if let Some(group) = rustix::process::Pid::from_raw(self.child.id() as i32) {
            let _ = rustix::process::kill_process_group(group, rustix::process::Signal::KILL);
        }
    }
    fn placement(&self) -> serde_json::Value {
        // Where the kernel lets it run, as it says itself.
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()));
        let allowed = status.ok().and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Cpus_allowed_list:"))
                .map(|l| l["Cpus_allowed_list:".len()..].trim().to_string())
        });
        serde_json::json!({
            "pid": self.child.id(), "core_requested": self.core,
            "cpus_allowed": allowed, "log": self.log
        })
    }
    fn why_hung(&self) -> Option<String> {
        // Only a launched node has ranks to look at.
        self.rank_binary.as_ref()?;
        // Ranks stopped (a signal, a debugger) or in an uninterruptible wait are seen in their
        // state; otherwise a rank busy in its own computation (or blocked elsewhere) is told by
        // where the ranks say they stand: the others wait inside a collective call for it.
        let mut seen: Vec<String> = self
            .ranks()
            .into_iter()
            .filter_map(|pid| {
                let state = interfaces::node::stat_field(pid, 3)?;
                let how = match state.as_str() {
                    "T" | "t" => "stopped",
                    "D" => "in an uninterruptible wait",
                    _ => return None,
                };
                let rank = rank_of(pid).map_or(format!("process {pid}"), |r| format!("rank {r}"));
                Some(format!("{rank} is {how}"))
            })
            .collect();
        // A rank seen stopped is the cause; the standings would only say it is outside MPI.
        if seen.is_empty() {
            let standings = interfaces::standing::read_all(&self.out_dir, &self.name);
            seen.extend(interfaces::standing::account(
                &standings,
                interfaces::standing::now_ms(),
            ));
        }
        (!seen.is_empty()).then(|| seen.join("; "))
    }
    fn peak_memory(&self) -> Option<u64> {
        let own = peak_memory(self.child.id());
        if self.rank_binary.is_none() {
            return own;
        }
        // A launched node's peak: its ranks' together (the launcher's own is small beside
        // them; each rank's peak is its own, so the sum bounds the job's peak from above).
        let ranks: u64 = self.ranks().into_iter().filter_map(peak_memory).sum();
        own.map(|o| o + ranks)
    }
}

/// The MPI rank of process `pid`, from the variables its launcher set: Open MPI's, MPICH's
/// PMI, PMIx, then SLURM's task number (mpirun's ranks in a batch job inherit the batch
/// script's SLURM_PROCID = 0, so the launcher's own variable comes first).
fn rank_of(pid: u32) -> Option<usize> {
    let env = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
    let env = String::from_utf8_lossy(&env);
    [
        "OMPI_COMM_WORLD_RANK=",
        "PMI_RANK=",
        "PMIX_RANK=",
        "SLURM_PROCID=",
    ]
    .iter()
    .find_map(|k| {
        env.split('\0')
            .find_map(|v| v.strip_prefix(k))
            .and_then(|r| r.parse().ok())
    })
}

/// The processes on this machine running `binary` with `--run-id <id>`.
fn processes_of(binary: &Path, id: &str) -> Vec<u32> {
    let Ok(binary) = std::fs::canonicalize(binary) else {
        return vec![];
    };
    pids()
        .filter_map(|pid| {
            let exe = std::fs::read_link(format!("/proc/{pid}/exe")).ok()?;
            (exe == binary).then_some(())?;
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
            let args: Vec<&[u8]> = cmd.split(|&b| b == 0).collect();
            args.windows(2)
                .any(|w| w[0] == b"--run-id" && w[1] == id.as_bytes())
                .then_some(pid)
        })
        .collect()
}

/// What a failed node's log says of it: the first line in which a launcher names the rank
/// that failed (mpirun: "... noticed that process rank 1 ..."; srun: "srun: error: host: task
/// 1: Killed", before its lines on the ranks it then killed), else the last line that says
/// something (a launcher frames its report with rules).
fn report(log: &str) -> String {
    let named = log.lines().find(|l| {
        l.contains("noticed that process rank")
            || (l.starts_with("srun: error:") && l.contains(": task"))
    });
    named
        .or_else(|| {
            log.lines()
                .rev()
                .find(|l| l.chars().any(char::is_alphanumeric))
        })
        .unwrap_or("")
        .trim()
        .to_string()
}

/// The processes on this machine, by their /proc entries.
fn pids() -> impl Iterator<Item = u32> {
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse().ok())
}

/// Every process descended from `pid`, from /proc (children before grandchildren).
pub fn descendants(pid: u32) -> Vec<u32> {
    let parents: Vec<(u32, u32)> = pids()
        .filter_map(|p| Some((p, interfaces::node::stat_field(p, 4)?.parse().ok()?)))
        .collect();
    let mut out = vec![];
    let mut frontier = vec![pid];
    while let Some(q) = frontier.pop() {
        for &(p, pp) in &parents {
            if pp == q && !out.contains(&p) {
                out.push(p);
                frontier.push(p);
            }
        }
    }
    out
}

/// The peak resident memory (VmHWM, bytes) of process `pid`, from /proc.
pub fn peak_memory(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    kilobytes(&status, "VmHWM:")
}

/// The value of the `key` line of a /proc table in kB (`VmHWM:   1234 kB`), in bytes.
pub fn kilobytes(table: &str, key: &str) -> Option<u64> {
    let line = table.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

pub struct ThreadNode {
    name: String,
    join: Option<JoinHandle<Result<(), NodeError>>>,
    failure: Option<String>,
}

impl ThreadNode {
    pub fn spawn(
        name: &str,
        body: impl FnOnce() -> Result<(), NodeError> + Send + 'static,
    ) -> ThreadNode {
        ThreadNode {
            name: name.into(),
            join: Some(std::thread::spawn(body)),
            failure: None,
        }
    }
}

impl NodeHandle for ThreadNode {
    fn name(&self) -> &str {
        &self.name
    }
    fn check(&mut self) -> Result<(), String> {
        if let Some(f) = &self.failure {
            return Err(f.clone());
        }
        if self.join.as_ref().is_some_and(|j| j.is_finished()) {
            let r = self.join.take().expect("present").join();
            let why = match r {
                Ok(Ok(())) => "thread finished".to_string(),
                Ok(Err(e)) => format!("thread ended: {e}"),
                Err(_) => "thread panicked".to_string(),
            };
            self.failure = Some(why.clone());
            return Err(why);
        }
        if self.join.is_none() {
            return Err("thread finished".into());
        }
        Ok(())
    }
    fn stop(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        while let Some(j) = &self.join {
            if j.is_finished() {
                let _ = self.join.take().expect("present").join();
                return;
            }
            if Instant::now() >= deadline {
                // A thread cannot be killed; it ends when its idle timeout expires.
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    fn placement(&self) -> serde_json::Value {
        serde_json::json!({"thread": self.name, "pid": std::process::id()})
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn descendants_are_found_through_the_generations() {
        // A shell that starts a sleep: the shell is a child, the sleep a grandchild.
        let mut sh = std::process::Command::new("sh")
            .args(["-c", "sleep 30 & wait"])
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        // (The other tests of this binary start children of their own meanwhile.)
        let (found, grand) = loop {
            // The grandchild first: once it is seen, the generations below the test hold it.
            let g = super::descendants(sh.id());
            let d = super::descendants(std::process::id());
            if !g.is_empty() || t0.elapsed().as_secs() > 5 {
                break (d, g);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        if let Some(g) = grand.first() {
            let _ = std::process::Command::new("kill")
                .args(["-KILL", &g.to_string()])
                .status();
        }
        let _ = sh.kill();
        let _ = sh.wait();
        assert!(found.contains(&sh.id()), "{found:?}");
        assert_eq!(grand.len(), 1, "the sleep under the shell: {grand:?}");
        assert!(found.contains(&grand[0]));
    }

    #[test]
    fn a_launchers_report_names_the_rank_that_failed_first() {
        // What Open MPI 4.1's mpirun and SLURM 22.05's srun wrote when rank 1 was killed.
        let mpirun = "\
--------------------------------------------------------------------------
Primary job  terminated normally, but 1 process returned
a non-zero exit code. Per user-direction, the job has been aborted.
--------------------------------------------------------------------------
--------------------------------------------------------------------------
mpirun noticed that process rank 1 with PID 0 on node vm exited on signal 9 (Killed).
--------------------------------------------------------------------------
";
        assert_eq!(
            super::report(mpirun),
            "mpirun noticed that process rank 1 with PID 0 on node vm exited on signal 9 (Killed)."
        );
        let srun = "\
srun: error: vm: task 1: Killed
srun: launch/slurm: _step_signal: Terminating StepId=3.0
slurmstepd-vm: error: *** STEP 3.0 ON vm CANCELLED AT 2026-12-25T04:20:37 ***
srun: Job step aborted: Waiting up to 32 seconds for job step to finish.
srun: error: vm: task 0: Killed
";
        assert_eq!(super::report(srun), "srun: error: vm: task 1: Killed");
        // Anything else: its last line that says something (not a rule).
        assert_eq!(
            super::report("fluid: a failure\n----\n\n"),
            "fluid: a failure"
        );
        assert_eq!(super::report("fluid: a failure\n  \n"), "fluid: a failure");
        assert_eq!(super::report(""), "");
    }

    #[test]
    fn the_processes_of_a_binary_are_found_by_their_run_id() {
        // sh -c SCRIPT --run-id ID: the shell's $0 and $1, its command line as a node's; the
        // script a builtin waiting on its input, so that the shell starts no other process.
        let mut sh = std::process::Command::new("sh")
            .args(["-c", "read x", "--run-id", "5eed"])
            .stdin(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        let found = loop {
            let f = super::processes_of(std::path::Path::new("/bin/sh"), "5eed");
            if !f.is_empty() || t0.elapsed().as_secs() > 5 {
                break f;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let other = super::processes_of(std::path::Path::new("/bin/sh"), "5eee");
        let prefix = super::processes_of(std::path::Path::new("/bin/sh"), "5ee");
        let elsewhere = super::processes_of(std::path::Path::new("/bin/ls"), "5eed");
        let _ = sh.kill();
        let _ = sh.wait();
        assert_eq!(found, [sh.id()]);
        assert!(other.is_empty() && prefix.is_empty() && elsewhere.is_empty());
    }

    #[test]
    fn a_ranks_number_is_its_launchers_before_slurms_task_number() {
        // mpirun's rank in a batch job: Open MPI's variable, and the batch script's
        // SLURM_PROCID inherited; srun's: PMIx's and SLURM's. `env -i` sets them in the
        // order given (the environment's order, which a rank's reader must not depend on)
        // and runs a shell that prints its own pid and waits on its input. The pid is read
        // from the shell itself: before its exec, the process is `env` with the test's own
        // environment, and `env` may be a multi-call binary whose /proc/PID/exe does not
        // name it.
        let rank = |vars: &[(&str, &str)]| {
            use std::io::BufRead;
            let mut sh = std::process::Command::new("env")
                .arg("-i")
                .args(vars.iter().map(|(k, v)| format!("{k}={v}")))
                .args(["sh", "-c", "echo $$; read x"])
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let mut line = String::new();
            std::io::BufReader::new(sh.stdout.take().unwrap())
                .read_line(&mut line)
                .unwrap();
            let r = super::rank_of(line.trim().parse().unwrap());
            let _ = sh.kill();
            let _ = sh.wait();
            r
        };
        assert_eq!(
            rank(&[("SLURM_PROCID", "0"), ("OMPI_COMM_WORLD_RANK", "2")]),
            Some(2)
        );
        assert_eq!(rank(&[("SLURM_PROCID", "0"), ("PMIX_RANK", "1")]), Some(1));
        assert_eq!(rank(&[("SLURM_PROCID", "3")]), Some(3));
        assert_eq!(rank(&[("PATH", "/bin")]), None);
    }
}
