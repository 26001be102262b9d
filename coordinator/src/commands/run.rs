//! `cosim run SCENE --out DIR`: start the nodes (processes over iceoryx2, or threads over the
//! in-process transport), drive them in lockstep, record DIR/run.mcap, write DIR/summary.json.
//! Everything that can be refused is refused before any process starts or anything is
//! written. SIGINT, SIGTERM and SIGHUP stop the run cleanly: the nodes are stopped, run.mcap
//! is finalised and the summary says `interrupted (SIGTERM)`; the exit status is then 128 + the
//! signal's number.

use super::progress::Progress;
use super::rundir::{DirError, RunDir};
use super::{exit, load, SceneError};
use crate::master::{drive, Ending, NodeHandle, Options, Ports};
use crate::record::Recorder;
use crate::spawn::{ProcessNode, Program, ThreadNode};
use filament_node::component::FilamentComponent;
use fluid_node::comm::{Communicator, Threads};
use fluid_node::component::{FluidComponent, FluidStart};
use fluid_node::distributed::{follow, SlabDriver, SlabPart};
use interfaces::ipc::{cleanup_stale, Iceoryx2, WaitMode};
use interfaces::node::{serve, NodeError, NodeOptions};
use interfaces::scene::Scene;
use interfaces::transport::{InProcess, TransportError};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TransportKind {
    /// Each node its own process, shared memory between them.
    Iceoryx2,
    /// Nodes as threads of the coordinator (for tests, and to measure the process boundary).
    InProcess,
}

#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// The scene file (TOML).
    pub scene: PathBuf,
    /// The run's directory: run.mcap, summary.json, the nodes' logs, checkpoints (made if
    /// missing; refused if it holds another run, unless --overwrite).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the run that --out already holds (its records, summary, logs, checkpoints).
    #[arg(long)]
    pub overwrite: bool,
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    pub transport: TransportKind,
    /// Place the nodes on cores, e.g. fluid=0,filament=1.
    #[arg(long)]
    pub pin: Option<String>,
    /// Nodes and coordinator poll instead of sleeping on events.
    #[arg(long)]
    pub spin: bool,
    /// In event mode, how long each wait polls before it sleeps (µs; 0: sleep at once).
    #[arg(long, default_value_t = interfaces::ipc::DEFAULT_SPIN.as_micros() as u64, conflicts_with = "spin")]
    pub spin_us: u64,
    /// Seconds a node may take over one step before it is declared hung.
    #[arg(long, default_value_t = 60.0)]
    pub step_timeout: f64,
    /// Seconds the nodes may take to start, describe themselves and initialise (a large scene,
    /// or an external node, may need more).
    #[arg(long, default_value_t = 60.0)]
    pub startup_timeout: f64,
    /// Do not start the nodes: print how to start them by hand and wait for them.
    #[arg(long)]
    pub attach: bool,
    /// Record nothing but the summary (to measure what recording costs).
    #[arg(long)]
    pub no_record: bool,
    /// Write a checkpoint (DIR/checkpoint-<step>.json and a state per node) every N steps, at
    /// the last step, and when a signal stops the run (between steps, after the step under way).
    /// A restart from any of them computes no step again.
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Continue a run from a checkpoint (DIR/checkpoint-<step>.json of the same scene, or of
    /// the same with fewer steps: the run extended; the [record] table may differ: what is
    /// recorded does not change what is simulated).
    #[arg(long)]
    pub restart: Option<PathBuf>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Without a terminal, a progress line at most every this many seconds (0: every record).
    #[arg(long, default_value_t = 10.0)]
    pub progress_every: f64,
}

impl RunArgs {
    /// The arguments of a plain run of `scene` into `out`.
    pub fn new(scene: &Path, out: &Path) -> RunArgs {
        RunArgs {
            scene: scene.to_path_buf(),
            out: out.to_path_buf(),
            overwrite: false,
            transport: TransportKind::Iceoryx2,
            pin: None,
            spin: false,
            spin_us: interfaces::ipc::DEFAULT_SPIN.as_micros() as u64,
            step_timeout: 60.0,
            startup_timeout: 60.0,
            attach: false,
            no_record: false,
            checkpoint_every: None,
            restart: None,
            quiet: false,
            progress_every: 10.0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunCommandError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A command-line value out of its range.
    #[error("{flag} {value}: {why}")]
    Argument {
        flag: &'static str,
        value: String,
        why: String,
    },
    #[error(transparent)]
    Directory(#[from] DirError),
    #[error("--restart {path}: {why}")]
    Restart { path: PathBuf, why: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot handle {signal}: {source}")]
    Signal {
        signal: &'static str,
        source: std::io::Error,
    },
    #[error("iceoryx2: {0}")]
    Transport(#[from] TransportError),
    #[error("starting {node}: {why}")]
    Start { node: String, why: String },
    #[error("run.mcap: {0}")]
    Record(String),
    /// The run started and failed; its records and summary are written.
    #[error("failed: {node} at step {step}: {cause}")]
    Failed {
        node: String,
        step: u64,
        cause: String,
    },
}

impl super::CommandError for RunCommandError {
    fn exit_code(&self) -> u8 {
        match self {
            RunCommandError::Directory(DirError::Io { .. }) => exit::ENVIRONMENT,
            RunCommandError::Scene(_)
            | RunCommandError::Argument { .. }
            | RunCommandError::Directory(_)
            | RunCommandError::Restart { .. } => exit::INVALID,
            RunCommandError::Io { .. }
            | RunCommandError::Signal { .. }
            | RunCommandError::Transport(_)
            | RunCommandError::Start { .. }
            | RunCommandError::Record(_) => exit::ENVIRONMENT,
            RunCommandError::Failed { .. } => exit::FAILED,
        }
    }
}

/// How a run that was not refused ended.
#[derive(Debug, Clone)]
pub struct Finished {
    pub summary: serde_json::Value,
    /// The signal that stopped it, if one did.
    pub signal: Option<i32>,
}

impl Finished {
    pub fn exit_code(&self) -> u8 {
        match self.signal {
            Some(s) => exit::SIGNALLED + s as u8,
            None => exit::OK,
        }
    }
}

/// Where each node runs: `fluid=0,filament=1`.
pub fn parse_pin(text: &str) -> Result<Vec<(String, usize)>, RunCommandError> {
    let bad = |value: &str, why: String| RunCommandError::Argument {
        flag: "--pin",
        value: format!("{value:?}"),
        why,
    };
    let mut pins = vec![];
    for item in text.split(',').filter(|s| !s.is_empty()) {
        let (node, core) = item
            .split_once('=')
            .ok_or_else(|| bad(item, "expected NODE=CORE, e.g. fluid=0,filament=1".into()))?;
        let node = match node.trim() {
            "fluid" => "fluid",
            "filament" | "filaments" => "filaments",
            other => return Err(bad(other, "the nodes are fluid and filament".into())),
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let core: usize = core
            .trim()
            .parse()
            .map_err(|_| bad(item, "the core must be a number".into()))?;
        if core >= cores {
            return Err(bad(
                item,
                format!("core {core} is not in [0, {}]", cores - 1),
            ));
        }
        pins.push((node.to_string(), core));
    }
    Ok(pins)
}

/// A node started by hand: the coordinator cannot watch its process, only its messages.
struct Attached(String);

impl NodeHandle for Attached {
    fn name(&self) -> &str {
        &self.0
    }
    fn check(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn stop(&mut self, _: Duration) {}
    fn placement(&self) -> serde_json::Value {
        serde_json::json!("started by hand (--attach)")
    }
}

/// Where each node runs, as its handle says.
fn placement(handles: &[Box<dyn NodeHandle>]) -> serde_json::Map<String, serde_json::Value> {
    handles
        .iter()
        .map(|h| (h.name().to_string(), h.placement()))
        .collect()
}

/// The signals that stop a run, and which one did: registered once per process and never
/// removed (signal-hook cannot give a signal its default action back), so a signal between
/// two runs of one process (`cosim bench coupled`) stops the next at once instead of being
/// lost.
pub(crate) struct Signals {
    stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
}

const STOPPING: [(i32, &str); 3] = [
    (signal_hook::consts::SIGINT, "SIGINT"),
    (signal_hook::consts::SIGTERM, "SIGTERM"),
    (signal_hook::consts::SIGHUP, "SIGHUP"),
];

static SIGNALS: std::sync::OnceLock<Signals> = std::sync::OnceLock::new();

impl Signals {
    pub(crate) fn get() -> Result<&'static Signals, RunCommandError> {
        if let Some(s) = SIGNALS.get() {
            return Ok(s);
        }
        let (stop, which) = (
            Arc::new(AtomicBool::new(false)),
            Arc::new(AtomicUsize::new(0)),
        );
        for (sig, name) in STOPPING {
            let err = |source| RunCommandError::Signal {
                signal: name,
                source,
            };
            // `which` before `stop`: whoever sees the stop sees which signal it was.
            signal_hook::flag::register_usize(sig, which.clone(), sig as usize).map_err(err)?;
            signal_hook::flag::register(sig, stop.clone()).map_err(err)?;
        }
        Ok(SIGNALS.get_or_init(|| Signals { stop, which }))
    }

    pub(crate) fn received(&self) -> Option<i32> {
        self.stop
            .load(Ordering::SeqCst)
            .then(|| self.which.load(Ordering::SeqCst) as i32)
    }
}

fn signal_name(sig: i32) -> &'static str {
    STOPPING
        .iter()
        .find(|(s, _)| *s == sig)
        .map_or("a signal", |(_, n)| n)
}

/// The checkpoint a restart continues from, checked with its states
/// ([`crate::checkpoint::read`]).
fn read_restart(
    file: &Path,
    scene: &Scene,
    names: &[&str],
) -> Result<crate::checkpoint::Restart, RunCommandError> {
    crate::checkpoint::read(file, scene, names).map_err(|why| RunCommandError::Restart {
        path: file.to_path_buf(),
        why,
    })
}

/// The sha256 of the scene as the run reads it.
pub fn scene_hash(scene: &Scene) -> String {
    use sha2::Digest;
    let d = sha2::Sha256::digest(scene.to_toml().as_bytes());
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// This machine, as /proc tells it.
pub fn machine() -> BTreeMap<String, String> {
    let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default();
    let cpuinfo = read("/proc/cpuinfo");
    let cpu = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map_or("unknown".into(), |(_, m)| m.trim().to_string());
    let meminfo = read("/proc/meminfo");
    let mem = meminfo
        .lines()
        .find(|l| l.starts_with("MemTotal:"))
        .map_or("unknown".into(), |l| {
            l["MemTotal:".len()..].trim().to_string()
        });
    BTreeMap::from([
        (
            "machine.hostname".into(),
            read("/proc/sys/kernel/hostname").trim().to_string(),
        ),
        (
            "machine.kernel".into(),
            read("/proc/sys/kernel/osrelease").trim().to_string(),
        ),
        ("machine.cpu".into(), cpu),
        (
            "machine.cores".into(),
            std::thread::available_parallelism()
                .map_or(1, |n| n.get())
                .to_string(),
        ),
        ("machine.memory".into(), mem),
    ])
}

/// Run `a`; Ok once the run started and ended (completed or stopped by a signal), with its
/// summary; Err if it was refused, could not start, or failed.
/// The variable through which `cosim sweep` names itself to the runs it starts.
pub const SWEEP_PID: &str = "COSIM_SWEEP_PID";

/// A run started by a sweep stops (SIGTERM: between steps, with a checkpoint) when the sweep
/// dies, even by SIGKILL; one whose sweep is already gone does not start.
fn follow_the_sweep() -> Result<(), RunCommandError> {
    let Some(pid) = std::env::var(SWEEP_PID).ok() else {
        return Ok(());
    };
    let start = |why: String| RunCommandError::Start {
        node: "coordinator".into(),
        why,
    };
    #[cfg(target_os = "linux")]
    rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::TERM))
        .map_err(|e| start(format!("PR_SET_PDEATHSIG: {e}")))?;
    let parent = rustix::process::getppid().map_or(0, |p| p.as_raw_nonzero().get());
    if pid.parse::<i32>().ok() != Some(parent) {
        return Err(start(format!(
            "{SWEEP_PID} = {pid}, but the parent is {parent}: the sweep that started this run              is gone"
        )));
    }
    Ok(())
}

/// What a run starts from once nothing in its arguments or scene is refused.
struct Accepted {
    scene: Scene,
    pins: Vec<(String, usize)>,
    /// The nodes the scene has.
    names: Vec<&'static str>,
    restart: Option<crate::checkpoint::Restart>,
}

/// Everything that can be refused is refused here, before any process starts or any file is
/// written: the scene, the options, the pins, the checkpoint of a restart (with its states),
/// the transport and the memory.
fn accept(a: &RunArgs) -> Result<Accepted, RunCommandError> {
    // Everything that can be refused is refused before any process starts.
    let scene = load(&a.scene)?;
    let pins = parse_pin(a.pin.as_deref().unwrap_or(""))?;
    let arg = |flag, value: f64, why: &str| RunCommandError::Argument {
        flag,
        value: value.to_string(),
        why: why.into(),
    };
    if !(a.step_timeout.is_finite() && a.step_timeout > 0.0) {
        return Err(arg("--step-timeout", a.step_timeout, "must be > 0 seconds"));
    }
    if !(a.startup_timeout.is_finite() && a.startup_timeout > 0.0) {
        return Err(arg(
            "--startup-timeout",
            a.startup_timeout,
            "must be > 0 seconds",
        ));
    }
    if !(a.progress_every.is_finite() && a.progress_every >= 0.0) {
        return Err(arg(
            "--progress-every",
            a.progress_every,
            "must be ≥ 0 seconds",
        ));
    }
    if a.checkpoint_every == Some(0) {
        return Err(arg("--checkpoint-every", 0.0, "must be at least 1 step"));
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (key, c) in [
        ("fluid", scene.run.pin.fluid),
        ("filaments", scene.run.pin.filaments),
    ] {
        if let Some(c) = c.filter(|&c| c >= cores) {
            return Err(RunCommandError::Scene(SceneError {
                path: a.scene.clone(),
                why: format!(
                    "run.pin.{key} = {c}: this machine has cores 0 to {}",
                    cores - 1
                ),
            }));
        }
    }
    let mut names: Vec<&'static str> = vec![];
    if scene.filaments.is_some() {
        names.push("filaments");
    }
    if scene.fluid.is_some() {
        names.push("fluid");
    }
    let restart = match &a.restart {
        None => None,
        Some(file) => Some(read_restart(file, &scene, &names)?),
    };
    let shared = a.transport == TransportKind::Iceoryx2;
    if let (false, Some(c)) = (
        shared,
        scene.filaments.as_ref().and_then(|f| f.command.as_ref()),
    ) {
        return Err(RunCommandError::Argument {
            flag: "--transport",
            value: "in-process".into(),
            why: format!(
                "the scene's filaments are an external program ({}), which runs as a process \
                 over iceoryx2 only",
                c.join(" ")
            ),
        });
    }
    super::check::fits(&scene, shared, &a.out).map_err(|e| {
        RunCommandError::Scene(SceneError {
            path: a.scene.clone(),
            why: e.to_string(),
        })
    })?;
    Ok(Accepted {
        scene,
        pins,
        names,
        restart,
    })
}

/// What summary.json says of a run: how it ended, its steps, times, placement, memory,
/// timings per node, last step and coupling.
fn summary_of(
    scene: &Scene,
    run_id: u64,
    status: &str,
    start_step: u64,
    outcome: &crate::master::Outcome,
    wall: f64,
    transport_name: &str,
    placed: serde_json::Map<String, serde_json::Value>,
    stale: (u64, u64),
) -> serde_json::Value {
    // Steps taken by this run (a restart that fails at start-up has taken none).
    let taken = outcome.steps_completed.saturating_sub(start_step);
    let map = |v: &[(String, f64)]| -> serde_json::Map<String, serde_json::Value> {
        v.iter()
            .map(|(k, x)| (k.clone(), serde_json::json!(x)))
            .collect()
    };
    let timings: serde_json::Map<_, _> = outcome
        .timings
        .iter()
        .map(|(n, t)| {
            let per = 1.0 / taken.max(1) as f64;
            (
                n.clone(),
                serde_json::json!({"wait_s": t.wait, "compute_s": t.compute, "publish_s": t.publish,
                                   "compute_cpu_s": t.compute_cpu, "publish_cpu_s": t.publish_cpu,
                                   "compute_s_per_step": t.compute * per,
                                   "compute_cpu_s_per_step": t.compute_cpu * per}),
            )
        })
        .collect();
    let mut peak: serde_json::Map<_, _> = outcome
        .peak_memory
        .iter()
        .filter_map(|(n, b)| b.map(|b| (n.clone(), serde_json::json!(b))))
        .collect();
    if let Some(b) = crate::spawn::peak_memory(std::process::id()) {
        peak.insert("coordinator".into(), serde_json::json!(b));
    }
    serde_json::json!({
        "scene": scene.run.name,
        "run_id": format!("{run_id:x}"),
        "status": status,
        "start_step": start_step,
        "steps_completed": outcome.steps_completed,
        "steps_requested": scene.run.steps,
        "records": outcome.records,
        "snapshots": outcome.snapshots,
        "wall_seconds": wall,
        "seconds_per_step": outcome.loop_seconds / taken.max(1) as f64,
        "startup_seconds": wall - outcome.loop_seconds,
        "recording_seconds": outcome.recording_seconds,
        "transport": transport_name,
        "placement": if outcome.placement.is_empty() {
            serde_json::Value::Object(placed)
        } else {
            outcome.placement.iter().cloned().collect::<serde_json::Map<_, _>>().into()
        },
        "models": outcome.models.iter().cloned().collect::<BTreeMap<_, _>>(),
        "peak_memory_bytes": peak,
        "memory_estimate_bytes": super::check::estimates(scene)
            .iter()
            .map(|(n, e)| (n.to_string(), serde_json::json!(e.total())))
            .collect::<serde_json::Map<_, _>>(),
        "stale_nodes_cleaned": stale.0,
        "stale_nodes_not_cleaned": stale.1,
        "timings": timings,
        "last_step": {
            "fluid": map(&outcome.last.fluid),
            "filaments": map(&outcome.last.filaments),
            "coupling": outcome.last.coupling,
        },
        "coupling": {
            "scheme": scene.coupling.scheme,
            "acceleration": scene.coupling.acceleration,
            "tolerance": scene.coupling.tolerance,
            "mean_iterations": outcome.coupling_iterations as f64
                / outcome.steps_completed.saturating_sub(start_step).max(1) as f64,
            "max_iterations": outcome.coupling_max_iterations,
            "unconverged_steps": outcome.unconverged_steps,
        },
    })
}

/// What a run's nodes are started with, and the metadata that names it.
struct Launch<'a> {
    scene: &'a Scene,
    /// The scene file and the run's folder, absolute (the nodes start elsewhere).
    scene_path: PathBuf,
    out_abs: PathBuf,
    names: &'a [&'static str],
    run_id: u64,
    mode: WaitMode,
    pins: &'a [(String, usize)],
    restart: Option<&'a crate::checkpoint::Restart>,
}

impl Launch<'_> {
    /// The core a node is pinned to: `--pin`, else the scene's `run.pin`.
    fn core(&self, n: &str) -> Option<usize> {
        self.pins
            .iter()
            .find(|(p, _)| p == n)
            .map(|(_, c)| *c)
            .or(match n {
                "fluid" => self.scene.run.pin.fluid,
                _ => self.scene.run.pin.filaments,
            })
    }

    /// The state a node restarts from.
    fn restore_of(&self, n: &str) -> Option<PathBuf> {
        self.restart.map(|r| r.states[n].clone())
    }

    /// The run's metadata in run.mcap: machine, scene, run id, transport, threads and cores.
    fn info(&self, transport: &str, restart: Option<&Path>) -> BTreeMap<String, String> {
        let mut info = machine();
        info.insert("scene.sha256".into(), scene_hash(self.scene));
        info.insert("scene.path".into(), self.scene_path.display().to_string());
        info.insert("run_id".into(), format!("{:x}", self.run_id));
        info.insert("transport".into(), transport.to_string());
        for (n, threads) in [
            ("fluid", self.scene.fluid.as_ref().map(|f| f.threads)),
            (
                "filaments",
                self.scene.filaments.as_ref().map(|f| f.threads),
            ),
        ] {
            if let Some(t) = threads {
                info.insert(format!("{n}.threads"), t.to_string());
                info.insert(
                    format!("{n}.core"),
                    self.core(n).map_or("not pinned".into(), |c| c.to_string()),
                );
            }
        }
        if let Some(r) = restart {
            info.insert("restart".into(), r.display().to_string());
        }
        info
    }

    /// Each node its own process (or, with `attach`, one the user starts by hand).
    fn processes(&self, attach: bool) -> Result<Vec<Box<dyn NodeHandle>>, RunCommandError> {
        let mut handles: Vec<Box<dyn NodeHandle>> = vec![];
        for n in self.names {
            let program = Program::for_node(self.scene, &self.scene_path, n);
            if attach {
                eprintln!(
                    "waiting for {n}: {} --scene {} --attach {:x}",
                    program.display(),
                    self.scene_path.display(),
                    self.run_id
                );
                handles.push(Box::new(Attached(n.to_string())));
                continue;
            }
            program.check().map_err(|why| RunCommandError::Start {
                node: n.to_string(),
                why,
            })?;
            let p = ProcessNode::spawn(
                &program,
                n,
                &self.scene_path,
                self.run_id,
                self.core(n),
                self.mode,
                &self.out_abs,
                self.restore_of(n).as_deref(),
            )
            .map_err(|why| RunCommandError::Start {
                node: n.to_string(),
                why,
            })?;
            handles.push(Box::new(p));
        }
        Ok(handles)
    }

    /// Each node a thread of this process over the in-process transport `t`, computing in a
    /// pool of the scene's size, as its process would.
    fn threads(&self, t: &InProcess) -> Result<Vec<Box<dyn NodeHandle>>, RunCommandError> {
        let node_opts = |n: &str| NodeOptions {
            run_id: self.run_id,
            checkpoint_dir: Some(self.out_abs.clone()),
            restore: self.restore_of(n),
            watch: None,
            idle_timeout: Duration::from_secs(120),
            input_timeout: Duration::from_secs(120),
        };
        let scene = self.scene;
        let mut handles: Vec<Box<dyn NodeHandle>> = vec![];
        for n in self.names {
            let t = t.clone();
            let start = |why: String| RunCommandError::Start {
                node: n.to_string(),
                why,
            };
            let pool = |threads: usize| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| start(e.to_string()))
            };
            let o = node_opts(n);
            let ranks = scene.fluid.as_ref().map_or(1, |f| f.ranks);
            let h = if *n == "fluid" && ranks > 1 {
                // The ranks as threads of this process (the threads communicator), each with
                // its pool; rank 0 is the node.
                let threads = scene.fluid.as_ref().map_or(1, |f| f.threads);
                let scene = scene.clone();
                ThreadNode::spawn(n, move || {
                    let mut results = Threads::run(ranks, |c| -> Result<(), NodeError> {
                        let p = rayon::ThreadPoolBuilder::new()
                            .num_threads(threads)
                            .build()
                            .map_err(node_error)?;
                        p.install(|| {
                            let part = slab_part(&scene, c)?;
                            if c.rank() == 0 {
                                let fluid = FluidComponent::on(SlabDriver::new(part), &scene);
                                serve(&t, "fluid", fluid, &o)
                            } else {
                                follow(part, None);
                                Ok(())
                            }
                        })
                    });
                    results.swap_remove(0)
                })
            } else if *n == "fluid" {
                let c = FluidComponent::new(scene).map_err(|e| start(e.to_string()))?;
                let p = pool(scene.fluid.as_ref().map_or(1, |f| f.threads))?;
                ThreadNode::spawn(n, move || p.install(|| serve(&t, "fluid", c, &o)))
            } else {
                let c = FilamentComponent::new(scene).map_err(|e| start(e.to_string()))?;
                let p = pool(scene.filaments.as_ref().map_or(1, |f| f.threads))?;
                ThreadNode::spawn(n, move || p.install(|| serve(&t, "filaments", c, &o)))
            };
            handles.push(Box::new(h));
        }
        Ok(handles)
    }
}

fn node_error(e: impl std::fmt::Display) -> NodeError {
    NodeError::Lifecycle(interfaces::lifecycle::LifecycleError::Component(
        e.to_string(),
    ))
}

/// This rank's part of the scene's fluid on the ranks of `comm`.
fn slab_part<'c>(scene: &Scene, comm: &'c Threads) -> Result<SlabPart<'c>, NodeError> {
    let start = FluidStart::of(scene).map_err(node_error)?;
    SlabPart::new(comm, &start).map_err(node_error)
}

/// The transport as the records name it.
fn transport_name(kind: TransportKind, mode: WaitMode) -> String {
    match kind {
        TransportKind::Iceoryx2 => match mode {
            WaitMode::Spin => "iceoryx2 (spin)".to_string(),
            WaitMode::Event { spin } => format!("iceoryx2 (event, polls {} µs)", spin.as_micros()),
        },
        TransportKind::InProcess => "in-process (threads)".to_string(),
    }
}

/// Remove what crashed runs left in shared memory, saying so: (cleaned, not cleaned).
fn clean_stale() -> Result<(u64, u64), RunCommandError> {
    let stale = cleanup_stale()?;
    if stale.0 > 0 || stale.1 > 0 {
        eprintln!(
            "cleaned the shared memory of {} dead iceoryx2 node(s) of crashed runs{}",
            stale.0,
            if stale.1 > 0 {
                format!("; {} could not be cleaned", stale.1)
            } else {
                String::new()
            }
        );
    }
    Ok(stale)
}

pub fn run(a: &RunArgs) -> Result<Finished, RunCommandError> {
    follow_the_sweep()?;
    let Accepted {
        scene,
        pins,
        names,
        restart,
    } = accept(a)?;
    let run_id = super::new_run_id();
    // What --overwrite must not delete: the checkpoint a restart reads and its states.
    let keep: Vec<PathBuf> = match (&a.restart, &restart) {
        (Some(file), Some(r)) => std::iter::once(file.clone())
            .chain(r.states.values().cloned())
            .collect(),
        _ => vec![],
    };
    let dir = RunDir::claim(&a.out, a.overwrite, &keep, run_id)?;
    let out = &dir.path;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RunCommandError::Io { path, source }
    };
    let mode = WaitMode::new(a.spin, a.spin_us);
    let launch = Launch {
        scene: &scene,
        scene_path: std::fs::canonicalize(&a.scene).map_err(io(&a.scene))?,
        out_abs: std::fs::canonicalize(out).map_err(io(out))?,
        names: &names,
        run_id,
        mode,
        pins: &pins,
        restart: restart.as_ref(),
    };
    let signals = Signals::get()?;
    let transport = transport_name(a.transport, mode);
    let info = launch.info(&transport, a.restart.as_deref());
    let nodes = scene.filaments.as_ref().map_or(0, |f| f.nodes);
    let mut recorder = if a.no_record {
        None
    } else {
        Some(
            Recorder::create(&out.join("run.mcap"), &scene.to_toml(), nodes, &info)
                .map_err(|e| RunCommandError::Record(e.to_string()))?,
        )
    };
    let started = Instant::now();
    let opts = Options {
        run_id,
        start_step: restart.as_ref().map_or(0, |r| r.step),
        restore: restart.is_some(),
        checkpoint_every: a.checkpoint_every,
        checkpoint_dir: Some(launch.out_abs.clone()),
        scene_toml: scene.to_toml(),
        startup_timeout: Duration::from_secs_f64(a.startup_timeout),
        step_timeout: Duration::from_secs_f64(a.step_timeout),
        steps: scene.run.steps,
        dt: scene.run.dt,
        record: scene.record.clone(),
        coupling: scene.coupling.clone(),
    };
    let markers = scene.record.markers && scene.marker_count() > 0 && !a.no_record;
    let mut progress = Progress::new(
        a.quiet,
        Duration::from_secs_f64(a.progress_every),
        opts.start_step,
        scene.run.steps,
        scene.run.dt,
    );
    let mut tick = |done: u64| progress.update(done);
    let filaments = scene.filaments.is_some();
    let (outcome, placed, stale) = match a.transport {
        TransportKind::Iceoryx2 => {
            let stale = clean_stale()?;
            let t = Iceoryx2::new(run_id, "coordinator", mode)?;
            let mut ports = Ports::open(&t, &names, filaments, markers)?;
            let mut handles = launch.processes(a.attach)?;
            let nodes_file = out.join("nodes.json");
            crate::write_whole(
                &nodes_file,
                serde_json::to_string_pretty(&placement(&handles))
                    .expect("json")
                    .as_bytes(),
            )
            .map_err(io(&nodes_file))?;
            let o = drive(
                &mut ports,
                &mut handles,
                &opts,
                recorder.as_mut(),
                &signals.stop,
                &mut tick,
            );
            (o, placement(&handles), stale)
        }
        TransportKind::InProcess => {
            let t = InProcess::new();
            let mut ports = Ports::open(&t, &names, filaments, markers)?;
            let mut handles = launch.threads(&t)?;
            let o = drive(
                &mut ports,
                &mut handles,
                &opts,
                recorder.as_mut(),
                &signals.stop,
                &mut tick,
            );
            (o, placement(&handles), (0, 0))
        }
    };
    progress.finish();
    let finished = match recorder {
        Some(r) => r
            .finish()
            .map_err(|e| RunCommandError::Record(e.to_string())),
        None => Ok(()),
    };
    let signal = signals.received();
    let wall = started.elapsed().as_secs_f64();
    let status = match &outcome.ending {
        Ending::Completed => "completed".to_string(),
        Ending::Interrupted => format!("interrupted ({})", signal.map_or("a signal", signal_name)),
        Ending::Failed { node, step, cause } => format!("failed: {node} at step {step}: {cause}"),
    };
    let summary = summary_of(
        &scene,
        run_id,
        &status,
        opts.start_step,
        &outcome,
        wall,
        &transport,
        placed,
        stale,
    );
    let summary_file = out.join("summary.json");
    crate::write_whole(
        &summary_file,
        serde_json::to_string_pretty(&summary)
            .expect("json")
            .as_bytes(),
    )
    .map_err(io(&summary_file))?;
    finished?;
    match outcome.ending {
        Ending::Failed { node, step, cause } => Err(RunCommandError::Failed { node, step, cause }),
        _ => {
            // The closing line; a closed stdout does not undo a finished run.
            let snapshots = match scene.record.fields_every {
                None => String::new(),
                Some(k) if outcome.snapshots == 0 => format!(
                    "; no snapshot: record.fields_every = {k} is beyond the {} steps run",
                    outcome.steps_completed.saturating_sub(opts.start_step)
                ),
                Some(_) => format!(
                    "; {} snapshots, for ParaView: {}",
                    outcome.snapshots,
                    out.join("run.pvd").display()
                ),
            };
            let _ = writeln!(
                std::io::stdout(),
                "{}: {} ({} steps in {wall:.2} s); {}{snapshots}",
                scene.run.name,
                status,
                outcome.steps_completed,
                out.display()
            );
            Ok(Finished {
                summary,
                signal: signal.filter(|_| outcome.ending == Ending::Interrupted),
            })
        }
    }
}
