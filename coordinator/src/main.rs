//! `cosim`: the command users run.
//!
//! ```text
//!   cosim check SCENE              validate the scene and print the plan
//!   cosim run SCENE --out DIR      run it; DIR/run.mcap and DIR/summary.json
//!   cosim inspect FILE.mcap        channels, message counts, time span, scene
//! ```
//!
//! This version runs both components in the coordinator's process (the in-process path); the
//! separate node processes over iceoryx2 are not built yet.

use clap::{Parser, Subcommand};
use coordinator::record::Recorder;
use coordinator::Run;
use interfaces::scene::Scene;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "cosim", version, about = "Filament-suspension co-simulation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate SCENE and print the plan: models, grid, markers, steps, output size.
    Check { scene: PathBuf },
    /// Run SCENE, writing DIR/run.mcap and DIR/summary.json.
    Run {
        scene: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Channels, message counts, time span and scene of a run's MCAP file.
    Inspect { file: PathBuf },
}

fn load(path: &Path) -> Result<Scene, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Scene::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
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
            f.placement.len(),
            f.nodes,
            f.model,
            f.length,
            f.bending,
            f.ends
        );
    }
    println!("  markers: {}", s.marker_count());
    let records = s.run.steps.div_ceil(s.record.interval);
    let nodes = s
        .filaments
        .as_ref()
        .map_or(0, |f| f.nodes * f.placement.len());
    // JSON of a line-strip point ≈ 60 bytes, diagnostics ≈ 400 bytes, before compression.
    let bytes = records * (nodes as u64 * 60 + 400);
    println!(
        "  records: {records} (every {} steps), ≈ {:.1} MB uncompressed",
        s.record.interval,
        bytes as f64 / 1e6
    );
    Ok(())
}

fn run(path: &Path, out: &Path) -> Result<(), String> {
    let scene = load(path)?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let nodes = scene.filaments.as_ref().map_or(0, |f| f.nodes);
    let mut recorder = Recorder::create(&out.join("run.mcap"), &scene.to_toml(), nodes)
        .map_err(|e| format!("run.mcap: {e}"))?;
    let started = Instant::now();
    let mut sim = Run::new(&scene).map_err(|e| e.to_string())?;
    let terminal = std::io::stderr().is_terminal();
    let (steps, interval) = (scene.run.steps, scene.record.interval);
    let mut outcome = Ok(());
    let mut last = None;
    for n in 0..steps {
        let t0 = Instant::now();
        match sim.step() {
            Ok(r) => {
                let compute = t0.elapsed().as_secs_f64();
                if (n + 1) % interval == 0 || n + 1 == steps {
                    let wall = serde_json::json!({"step_seconds": compute});
                    if let Err(e) = recorder.record(&r, sim.time(), sim.nodes(), &wall) {
                        outcome = Err(format!("recording at step {n}: {e}"));
                        break;
                    }
                    let rate = (n + 1) as f64 / started.elapsed().as_secs_f64();
                    let eta = (steps - n - 1) as f64 / rate;
                    let line = format!(
                        "step {}/{steps}  t = {:.4}  {rate:.1} steps/s  ETA {eta:.0} s",
                        n + 1,
                        sim.time()
                    );
                    if terminal {
                        eprint!("\r{line}   ");
                    } else {
                        eprintln!("{line}");
                    }
                }
                last = Some(r);
            }
            Err(e) => {
                outcome = Err(e.to_string());
                break;
            }
        }
    }
    if terminal {
        eprintln!();
    }
    let records = recorder.records;
    let finished = recorder.finish().map_err(|e| format!("run.mcap: {e}"));
    let wall = started.elapsed().as_secs_f64();
    let summary = serde_json::json!({
        "scene": scene.run.name,
        "status": match &outcome { Ok(()) => "completed".to_string(), Err(e) => format!("failed: {e}") },
        "steps_completed": sim.step_count(),
        "steps_requested": steps,
        "records": records,
        "wall_seconds": wall,
        "seconds_per_step": wall / sim.step_count().max(1) as f64,
        "transport": "in-process (both components in the coordinator's process)",
        "placement": {"coordinator": std::process::id()},
        "last_step": last.map(|r| serde_json::json!({
            "fluid": r.fluid.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "filaments": r.filaments.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        })),
    });
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary).expect("json"),
    )
    .map_err(|e| format!("summary.json: {e}"))?;
    outcome?;
    finished?;
    println!(
        "{}: {} steps in {wall:.2} s; {}",
        scene.run.name,
        sim.step_count(),
        out.display()
    );
    Ok(())
}

fn inspect(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut topics: std::collections::BTreeMap<String, (u64, u64, u64)> = Default::default();
    for m in mcap::MessageStream::new(&bytes).map_err(|e| e.to_string())? {
        let m = m.map_err(|e| format!("{}: {e}", path.display()))?;
        let e = topics
            .entry(m.channel.topic.clone())
            .or_insert((0, u64::MAX, 0));
        e.0 += 1;
        e.1 = e.1.min(m.log_time);
        e.2 = e.2.max(m.log_time);
    }
    println!("{}", path.display());
    for (topic, (count, first, last)) in &topics {
        println!(
            "  {topic}: {count} messages, t = {:.4} .. {:.4}",
            *first as f64 * 1e-9,
            *last as f64 * 1e-9
        );
    }
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| e.to_string())? {
        if let Ok(mcap::records::Record::Metadata(m)) = record {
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Check { scene } => check(scene),
        Command::Run { scene, out } => run(scene, out),
        Command::Inspect { file } => inspect(file),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cosim: {e}");
            ExitCode::FAILURE
        }
    }
}
