//! `cosim`: the command users run.
//!
//! ```text
//!   cosim check SCENE              validate the scene and print the plan
//!   cosim run SCENE --out DIR      run it; DIR/run.mcap and DIR/summary.json
//!   cosim inspect FILE.mcap        channels, message counts, time span, scene
//! ```
//!
//! `run` starts the fluid and filament nodes as processes joined by iceoryx2 shared memory
//! (default) or as threads over the in-process transport (`--transport in-process`).

use clap::{Parser, Subcommand};
use coordinator::master::{drive, Ending, NodeHandle, Options, Ports};
use coordinator::record::Recorder;
use coordinator::spawn::{ProcessNode, ThreadNode};
use filament_node::component::FilamentComponent;
use fluid_node::component::FluidComponent;
use interfaces::ipc::{cleanup_stale, Iceoryx2, WaitMode};
use interfaces::node::{serve, NodeOptions};
use interfaces::scene::Scene;
use interfaces::transport::InProcess;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "cosim", version, about = "Filament-suspension co-simulation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum TransportKind {
    /// Each node its own process, shared memory between them.
    Iceoryx2,
    /// Nodes as threads of the coordinator (for tests, and to measure the process boundary).
    InProcess,
}

#[derive(clap::Args)]
struct RunArgs {
    scene: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = TransportKind::Iceoryx2)]
    transport: TransportKind,
    /// Place the nodes on cores, e.g. fluid=0,filament=1.
    #[arg(long)]
    pin: Option<String>,
    /// Nodes and coordinator poll instead of sleeping on events.
    #[arg(long)]
    spin: bool,
    /// In event mode, how long each wait polls before it sleeps (µs; 0: sleep at once).
    #[arg(long, default_value_t = interfaces::ipc::DEFAULT_SPIN.as_micros() as u64, conflicts_with = "spin")]
    spin_us: u64,
    /// Seconds a node may take over one step before it is declared hung.
    #[arg(long, default_value_t = 60.0)]
    step_timeout: f64,
    /// Do not start the nodes: print how to start them by hand and wait for them.
    #[arg(long)]
    attach: bool,
    /// Record nothing but the summary (to measure what recording costs).
    #[arg(long)]
    no_record: bool,
    /// Write a checkpoint (DIR/checkpoint-<step>.json and a state per node) every N steps.
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Continue a run from a checkpoint (DIR/checkpoint-<step>.json of the same scene).
    #[arg(long)]
    restart: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Validate SCENE and print the plan: models, grid, markers, steps, output size.
    Check { scene: PathBuf },
    /// Run SCENE, writing DIR/run.mcap and DIR/summary.json.
    Run(RunArgs),
    /// Channels, message counts, time span and scene of a run's MCAP file.
    Inspect { file: PathBuf },
    /// Rheology of a recorded run: viscosity from the wall stress and from the stresslet (with
    /// the Reynolds stress), N1, N2, filament statistics, averaged after the transient;
    /// writes DIR/report.json, DIR/series.csv, DIR/viscosity.png, DIR/shapes.png.
    Report {
        file: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Start of the averaging window (default: half the recorded time).
        #[arg(long)]
        from: Option<f64>,
    },
    /// Benchmarks: `transport` (round trip against marker count) or `coupled SCENE` (the same
    /// run through iceoryx2 and in process, and with and without recording).
    Bench {
        #[command(subcommand)]
        what: BenchKind,
    },
}

#[derive(Subcommand)]
enum BenchKind {
    Transport,
    Coupled {
        scene: PathBuf,
        /// Repetitions of each configuration (the minimum is reported).
        #[arg(long, default_value_t = 3)]
        reps: usize,
    },
}

fn load(path: &Path) -> Result<Scene, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let scene = Scene::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    // A random suspension is placed here once, so that an unreachable volume fraction is
    // refused before any process starts (the filament node places it again, identically).
    if scene
        .filaments
        .as_ref()
        .is_some_and(|f| f.suspension.is_some())
    {
        filament_node::placement::resolve(&scene)
            .map_err(|e| format!("{}: filaments.suspension: {e}", path.display()))?;
    }
    Ok(scene)
}

fn check(path: &Path) -> Result<(), String> {
    let s = load(path)?;
    println!("scene {} ({}): valid", s.run.name, path.display());
    println!(
        "  steps {} of Δt = {} (t = 0 .. {})",
        s.run.steps,
        s.run.dt,
        s.run.steps as f64 * s.run.dt
    );
    if let Some(f) = &s.fluid {
        let cells: usize = f.cells.iter().product();
        println!(
            "  fluid: Navier–Stokes, {} × {} × {} cells ({cells}) on {:?}, Re = {}, γ̇ = {}",
            f.cells[0], f.cells[1], f.cells[2], f.size, f.reynolds, f.shear_rate
        );
    }
    if let Some(f) = &s.filaments {
        println!(
            "  filaments: {} × {} nodes, {:?}, L = {}, B = {}, ends {:?}",
            s.filament_count(),
            f.nodes,
            f.model,
            f.length,
            f.bending,
            f.ends
        );
    }
    println!("  markers: {}", s.marker_count());
    println!("  models:");
    for line in coordinator::models::summary(&s) {
        println!("    {line}");
    }
    let records = s.run.steps.div_ceil(s.record.interval);
    let nodes = s.filaments.as_ref().map_or(0, |f| f.nodes) * s.filament_count();
    // JSON of a line-strip point ≈ 60 bytes, diagnostics ≈ 700 bytes, a marker record 104 bytes
    // (13 f64), before compression.
    let markers = if s.record.markers {
        s.marker_count() as u64
    } else {
        0
    };
    let bytes = records * (nodes as u64 * 60 + 700 + markers * 104);
    println!(
        "  records: {records} (every {} steps), ≈ {:.1} MB uncompressed",
        s.record.interval,
        bytes as f64 / 1e6
    );
    Ok(())
}

/// Where each node runs: `fluid=0,filament=1`.
fn parse_pin(text: &str) -> Result<Vec<(String, usize)>, String> {
    let mut pins = vec![];
    for item in text.split(',').filter(|s| !s.is_empty()) {
        let (node, core) = item.split_once('=').ok_or_else(|| {
            format!("--pin {item:?}: expected NODE=CORE, e.g. fluid=0,filament=1")
        })?;
        let node = match node.trim() {
            "fluid" => "fluid",
            "filament" | "filaments" => "filaments",
            other => return Err(format!("--pin {other:?}: the nodes are fluid and filament")),
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let core: usize = core
            .trim()
            .parse()
            .map_err(|_| format!("--pin {item:?}: the core must be a number"))?;
        if core >= cores {
            return Err(format!(
                "--pin {item:?}: core {core} is not in [0, {}]",
                cores - 1
            ));
        }
        pins.push((node.to_string(), core));
    }
    Ok(pins)
}

fn new_run_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    // Mix the clock with the process id: two runs started in the same nanosecond differ.
    (t ^ (u64::from(std::process::id()) << 40)).wrapping_mul(0x9E37_79B9_7F4A_7C15)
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

fn run(a: &RunArgs) -> Result<serde_json::Value, String> {
    // Everything that can be refused is refused before any process starts.
    let scene = load(&a.scene)?;
    let pins = parse_pin(a.pin.as_deref().unwrap_or(""))?;
    if !(a.step_timeout.is_finite() && a.step_timeout > 0.0) {
        return Err(format!(
            "--step-timeout {}: must be > 0 seconds",
            a.step_timeout
        ));
    }
    let out = &a.out;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let scene_path = std::fs::canonicalize(&a.scene).map_err(|e| e.to_string())?;
    let nodes = scene.filaments.as_ref().map_or(0, |f| f.nodes);
    let mut recorder = if a.no_record {
        None
    } else {
        Some(
            Recorder::create(&out.join("run.mcap"), &scene.to_toml(), nodes)
                .map_err(|e| format!("run.mcap: {e}"))?,
        )
    };
    let started = Instant::now();
    let interrupted = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGINT, interrupted.clone())
        .map_err(|e| format!("cannot handle SIGINT: {e}"))?;
    let run_id = new_run_id();
    let mut names: Vec<&str> = vec![];
    if scene.filaments.is_some() {
        names.push("filaments");
    }
    if scene.fluid.is_some() {
        names.push("fluid");
    }
    // A restart: the checkpoint must be complete and of this scene.
    let restart = match &a.restart {
        None => None,
        Some(file) => {
            let text = std::fs::read_to_string(file)
                .map_err(|e| format!("--restart {}: {e}", file.display()))?;
            let c: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| format!("--restart {}: {e}", file.display()))?;
            if c["scene"].as_str() != Some(scene.to_toml().as_str()) {
                return Err(format!(
                    "--restart {}: the checkpoint was written by another scene",
                    file.display()
                ));
            }
            let step = c["step"]
                .as_u64()
                .ok_or_else(|| format!("--restart {}: no step", file.display()))?;
            if step >= scene.run.steps {
                return Err(format!(
                    "--restart {}: step {step} is not before run.steps = {}",
                    file.display(),
                    scene.run.steps
                ));
            }
            let mut states = std::collections::BTreeMap::new();
            for n in &names {
                let p = c["states"][n]
                    .as_str()
                    .ok_or_else(|| format!("--restart {}: no state of {n}", file.display()))?;
                states.insert(n.to_string(), PathBuf::from(p));
            }
            Some((step, states))
        }
    };
    if a.checkpoint_every == Some(0) {
        return Err("--checkpoint-every 0: must be at least 1 step".into());
    }
    let restore_of = |n: &str| restart.as_ref().map(|(_, s)| s[n].clone());
    let out_abs = std::fs::canonicalize(out).map_err(|e| e.to_string())?;
    let opts = Options {
        run_id,
        start_step: restart.as_ref().map_or(0, |(s, _)| *s),
        restore: restart.is_some(),
        checkpoint_every: a.checkpoint_every,
        checkpoint_dir: Some(out_abs.clone()),
        scene_toml: scene.to_toml(),
        startup_timeout: Duration::from_secs(60),
        step_timeout: Duration::from_secs_f64(a.step_timeout),
        steps: scene.run.steps,
        dt: scene.run.dt,
        record_interval: scene.record.interval,
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (key, c) in [
        ("fluid", scene.run.pin.fluid),
        ("filaments", scene.run.pin.filaments),
    ] {
        if let Some(c) = c {
            if c >= cores {
                return Err(format!(
                    "{}: run.pin.{key} = {c}: this machine has cores 0 to {}",
                    a.scene.display(),
                    cores - 1
                ));
            }
        }
    }
    let core = |n: &str| {
        pins.iter()
            .find(|(p, _)| p == n)
            .map(|(_, c)| *c)
            .or(match n {
                "fluid" => scene.run.pin.fluid,
                _ => scene.run.pin.filaments,
            })
    };
    let markers = scene.record.markers && scene.marker_count() > 0 && !a.no_record;
    let terminal = std::io::stderr().is_terminal();
    let steps = scene.run.steps;
    let mut progress = |done: u64| {
        let rate = done as f64 / started.elapsed().as_secs_f64();
        let eta = (steps - done) as f64 / rate.max(1e-9);
        let line = format!("step {done}/{steps}  {rate:.1} steps/s  ETA {eta:.0} s");
        if terminal {
            eprint!("\r{line}   ");
        } else {
            eprintln!("{line}");
        }
    };
    let mut stale = (0, 0);
    let (outcome, placed) = match a.transport {
        TransportKind::Iceoryx2 => {
            stale = cleanup_stale().map_err(|e| format!("iceoryx2: {e}"))?;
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
            let mode = WaitMode::new(a.spin, a.spin_us);
            let t = Iceoryx2::new(run_id, "coordinator", mode).map_err(|e| e.to_string())?;
            let mut ports = Ports::open(&t, &names, scene.filaments.is_some(), markers)
                .map_err(|e| e.to_string())?;
            let mut handles: Vec<Box<dyn NodeHandle>> = vec![];
            for n in &names {
                if a.attach {
                    let bin = if *n == "fluid" {
                        "fluid-node"
                    } else {
                        "filament-node"
                    };
                    eprintln!(
                        "waiting for {n}: {bin} --scene {} --attach {run_id:x}",
                        scene_path.display()
                    );
                    handles.push(Box::new(Attached(n.to_string())));
                    continue;
                }
                let bin = if *n == "fluid" {
                    "fluid-node"
                } else {
                    "filament-node"
                };
                let p = ProcessNode::spawn(
                    bin,
                    n,
                    &scene_path,
                    run_id,
                    core(n),
                    mode,
                    &out_abs,
                    restore_of(n).as_deref(),
                )?;
                handles.push(Box::new(p));
            }
            let early = placement(&handles);
            // Written whole: a reader never sees half of it.
            let nodes_file = out.join("nodes.json");
            coordinator::write_whole(
                &nodes_file,
                serde_json::to_string_pretty(&early)
                    .expect("json")
                    .as_bytes(),
            )
            .map_err(|e| format!("{}: {e}", nodes_file.display()))?;
            let o = drive(
                &mut ports,
                &mut handles,
                &opts,
                recorder.as_mut(),
                &interrupted,
                &mut progress,
            );
            (o, placement(&handles))
        }
        TransportKind::InProcess => {
            let t = InProcess::new();
            let mut ports = Ports::open(&t, &names, scene.filaments.is_some(), markers)
                .map_err(|e| e.to_string())?;
            let node_opts = |n: &str| NodeOptions {
                run_id,
                checkpoint_dir: Some(out_abs.clone()),
                restore: restore_of(n),
                parent: None,
                idle_timeout: Duration::from_secs(120),
                input_timeout: Duration::from_secs(120),
            };
            let mut handles: Vec<Box<dyn NodeHandle>> = vec![];
            for n in &names {
                let t = t.clone();
                // Each node thread computes in a pool of the scene's size, as its process would.
                let pool = |threads: usize| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .map_err(|e| e.to_string())
                };
                let h = if *n == "fluid" {
                    let c = FluidComponent::new(&scene).map_err(|e| e.to_string())?;
                    let p = pool(scene.fluid.as_ref().map_or(1, |f| f.threads))?;
                    let o = node_opts(n);
                    ThreadNode::spawn(n, move || p.install(|| serve(&t, "fluid", c, &o)))
                } else {
                    let c = FilamentComponent::new(&scene).map_err(|e| e.to_string())?;
                    let p = pool(scene.filaments.as_ref().map_or(1, |f| f.threads))?;
                    let o = node_opts(n);
                    ThreadNode::spawn(n, move || p.install(|| serve(&t, "filaments", c, &o)))
                };
                handles.push(Box::new(h));
            }
            let o = drive(
                &mut ports,
                &mut handles,
                &opts,
                recorder.as_mut(),
                &interrupted,
                &mut progress,
            );
            (o, placement(&handles))
        }
    };
    if terminal {
        eprintln!();
    }
    let finished = match recorder {
        Some(r) => r.finish().map_err(|e| format!("run.mcap: {e}")),
        None => Ok(()),
    };
    let wall = started.elapsed().as_secs_f64();
    let status = match &outcome.ending {
        Ending::Completed => "completed".to_string(),
        Ending::Interrupted => "interrupted (SIGINT)".to_string(),
        Ending::Failed { node, step, cause } => format!("failed: {node} at step {step}: {cause}"),
    };
    let map = |v: &[(String, f64)]| -> serde_json::Map<String, serde_json::Value> {
        v.iter()
            .map(|(k, x)| (k.clone(), serde_json::json!(x)))
            .collect()
    };
    let timings: serde_json::Map<_, _> = outcome
        .timings
        .iter()
        .map(|(n, t)| {
            let per = 1.0 / outcome.steps_completed.max(1) as f64;
            (
                n.clone(),
                serde_json::json!({"wait_s": t[0], "compute_s": t[1], "publish_s": t[2],
                                   "compute_s_per_step": t[1] * per}),
            )
        })
        .collect();
    let summary = serde_json::json!({
        "scene": scene.run.name,
        "run_id": format!("{run_id:x}"),
        "status": status,
        "start_step": opts.start_step,
        "steps_completed": outcome.steps_completed,
        "steps_requested": scene.run.steps,
        "records": outcome.records,
        "wall_seconds": wall,
        "seconds_per_step": outcome.loop_seconds
            / (outcome.steps_completed - opts.start_step).max(1) as f64,
        "startup_seconds": wall - outcome.loop_seconds,
        "recording_seconds": outcome.recording_seconds,
        "transport": match a.transport { TransportKind::Iceoryx2 => if a.spin { "iceoryx2 (spin)" } else { "iceoryx2 (event)" }, TransportKind::InProcess => "in-process (threads)" },
        "placement": if outcome.placement.is_empty() {
            serde_json::Value::Object(placed)
        } else {
            outcome.placement.iter().cloned().collect::<serde_json::Map<_, _>>().into()
        },
        "stale_nodes_cleaned": stale.0,
        "stale_nodes_not_cleaned": stale.1,
        "timings": timings,
        "last_step": {"fluid": map(&outcome.last.fluid), "filaments": map(&outcome.last.filaments)},
    });
    coordinator::write_whole(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .expect("json")
            .as_bytes(),
    )
    .map_err(|e| format!("summary.json: {e}"))?;
    finished?;
    match outcome.ending {
        Ending::Failed { .. } => Err(status),
        _ => {
            println!(
                "{}: {} ({} steps in {wall:.2} s); {}",
                scene.run.name,
                status,
                outcome.steps_completed,
                out.display()
            );
            Ok(summary)
        }
    }
}

fn report(file: &Path, out: &Path, from: Option<f64>) -> Result<(), String> {
    let recorded = coordinator::report::read(file)?;
    let r = coordinator::report::write(&recorded, out, from)?;
    let w = &r["window"];
    println!(
        "{}: averaged over t = {} .. {} ({} batches)",
        file.display(),
        w["from"],
        w["to"],
        w["batches"]
    );
    for name in [
        "eta_wall",
        "eta_stress",
        "eta_filaments",
        "eta_reynolds",
        "n1",
        "n2",
    ] {
        if let Some(a) = r["averages"].get(name) {
            println!("  {name:>14} = {} ± {}", a["mean"], a["stderr"]);
        }
    }
    if !recorded.complete {
        println!("  (the record is incomplete: read up to where it ends)");
    }
    println!(
        "  wrote {}/report.json, series.csv, viscosity.png, shapes.png",
        out.display()
    );
    Ok(())
}

fn inspect(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut topics: std::collections::BTreeMap<String, (u64, u64, u64)> = Default::default();
    let mut steps = (u64::MAX, 0u64);
    // Read in order, as far as the file goes: a run whose coordinator died leaves no footer and
    // perhaps half a record at the end, and everything before it is still there.
    let mut truncated = None;
    for m in mcap::MessageStream::new(&bytes).map_err(|e| format!("{}: {e}", path.display()))? {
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
        if m.channel.topic == coordinator::record::TOPIC_DIAGNOSTICS {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&m.data) {
                if let Some(s) = v["step"].as_u64() {
                    steps = (steps.0.min(s), steps.1.max(s));
                }
            }
        }
    }
    println!("{}", path.display());
    if let Some(why) = &truncated {
        println!("  incomplete (the run did not close it: {why}); read up to there");
    }
    if steps.0 <= steps.1 {
        println!("  steps recorded: {} .. {}", steps.0, steps.1);
    }
    for (topic, (count, first, last)) in &topics {
        println!(
            "  {topic}: {count} messages, t = {:.4} .. {:.4}",
            *first as f64 * 1e-9,
            *last as f64 * 1e-9
        );
    }
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| e.to_string())? {
        let Ok(record) = record else { break };
        if let mcap::records::Record::Metadata(m) = record {
            if m.name == "scene" {
                if let Some(t) = m.metadata.get("toml") {
                    println!(
                        "  scene:\n{}",
                        t.lines()
                            .map(|l| format!("    {l}"))
                            .collect::<Vec<_>>()
                            .join("\n")
                    );
                }
            }
        }
    }
    Ok(())
}

fn bench(what: &BenchKind) -> Result<(), String> {
    match what {
        BenchKind::Transport => {
            coordinator::bench::transport_table(new_run_id());
            Ok(())
        }
        BenchKind::Coupled { scene, reps } => {
            let base = std::env::temp_dir().join(format!("cosim-bench-{}", std::process::id()));
            let configs: [(&str, TransportKind, bool, bool); 4] = [
                (
                    "in-process, recording",
                    TransportKind::InProcess,
                    false,
                    false,
                ),
                (
                    "iceoryx2 event, recording",
                    TransportKind::Iceoryx2,
                    false,
                    false,
                ),
                (
                    "iceoryx2 spin, recording",
                    TransportKind::Iceoryx2,
                    true,
                    false,
                ),
                (
                    "iceoryx2 event, no recording",
                    TransportKind::Iceoryx2,
                    false,
                    true,
                ),
            ];
            let mut per_step = vec![vec![]; 4];
            let mut overhead = vec![vec![]; 4];
            // Interleave the configurations so that drifts of the machine hit all alike.
            for r in 0..*reps {
                for (k, (name, transport, spin, no_record)) in configs.iter().enumerate() {
                    let a = RunArgs {
                        scene: scene.clone(),
                        out: base.join(format!("{k}-{r}")),
                        transport: *transport,
                        pin: None,
                        spin: *spin,
                        spin_us: interfaces::ipc::DEFAULT_SPIN.as_micros() as u64,
                        step_timeout: 60.0,
                        attach: false,
                        no_record: *no_record,
                        checkpoint_every: None,
                        restart: None,
                    };
                    let s = run(&a).map_err(|e| format!("{name}: {e}"))?;
                    let step = s["seconds_per_step"].as_f64().unwrap_or(f64::NAN);
                    let compute: f64 = ["fluid", "filaments"]
                        .iter()
                        .filter_map(|n| s["timings"][n]["compute_s_per_step"].as_f64())
                        .sum();
                    per_step[k].push(step);
                    // What the step costs beyond the two components' own computing.
                    overhead[k].push(step - compute);
                }
            }
            let _ = std::fs::remove_dir_all(&base);
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            println!(
                "\n{} ({reps} interleaved runs each): seconds per step, and the part of it \
                 beyond the nodes' own computing (coupling, waiting, recording)",
                scene.display()
            );
            let base_step = median(&mut per_step[0].clone());
            let mut rows = vec![];
            for (k, (name, ..)) in configs.iter().enumerate() {
                let (s, o) = (median(&mut per_step[k]), median(&mut overhead[k]));
                rows.push((s, o));
                println!(
                    "  {name:<30} median {s:.6} s ({:.3}× in-process)   beyond compute {:.1} µs ({:.2}% of the step)",
                    s / base_step,
                    o * 1e6,
                    100.0 * o / s
                );
            }
            println!(
                "  iceoryx2 event vs in-process, beyond-compute time: {:+.2}% of the step",
                100.0 * (rows[1].1 - rows[0].1) / rows[0].0
            );
            println!(
                "  recording, beyond-compute time with vs without: {:+.2}% of the step",
                100.0 * (rows[1].1 - rows[3].1) / rows[3].0
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Check { scene } => check(scene),
        Command::Run(a) => run(a).map(|_| ()),
        Command::Bench { what } => bench(what),
        Command::Inspect { file } => inspect(file),
        Command::Report { file, out, from } => report(file, out, *from),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cosim: {e}");
            ExitCode::FAILURE
        }
    }
}
