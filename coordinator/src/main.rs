//! `cosim`: the command users run. Parsing and dispatch only; each subcommand is a module of
//! `coordinator::commands`, and its error's kind gives the exit status
//! (`coordinator::commands::exit`, README "Exit status").
//!
//! ```text
//!   cosim check SCENE              validate the scene and print the plan
//!   cosim run SCENE --out DIR      run it; DIR/run.mcap and DIR/summary.json
//!   cosim inspect FILE.mcap        channels, message counts, time span, metadata, scene
//!   cosim report FILE --out DIR    rheology of a recorded run
//!   cosim export FILE --vtk DIR    its snapshots as VTK files and a .pvd for ParaView
//!   cosim sweep CAMPAIGN --out DIR a campaign of cases, resumable; DIR/results.csv
//!   cosim fmu export SCENE OUT.fmu the filaments of SCENE as an FMI 3.0 co-simulation FMU
//!   cosim bench transport|coupled  benchmarks
//! ```

use clap::{Parser, Subcommand};
use coordinator::commands::{self, exit, CommandError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "cosim", version, about = "Filament-suspension co-simulation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate SCENE and print the plan: models, grid, markers, steps, output size, memory.
    Check {
        /// The scene file (TOML; scenes/ has examples, docs/ the fields).
        scene: PathBuf,
    },
    /// Run SCENE, writing DIR/run.mcap and DIR/summary.json.
    Run(commands::run::RunArgs),
    /// Channels, message counts, time span, run metadata and scene of a run's MCAP file.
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
    /// The snapshots of a run recorded with `[record] fields_every = N` as VTK files for
    /// ParaView: DIR/snapshots/<node>-<step, 9 digits>.vti (the fluid: velocity, pressure, vorticity and
    /// force density at cell centres) and .vtp (the filaments: position, tension, curvature and
    /// velocity at the nodes), and DIR/run.pvd, the series with its times.
    Export {
        file: PathBuf,
        /// The folder to write (made if missing).
        #[arg(long)]
        vtk: PathBuf,
    },
    /// Re-run the filaments' node against the inputs a record holds for it (a run recorded
    /// with `[record] markers = true`) and compare its outputs bit for bit: exit status 0 when
    /// identical, 1 (naming the first step and element that differ, and the divergence over
    /// time) otherwise.
    Replay(commands::replay::ReplayArgs),
    /// The conformance suite of a filament implementation: a built-in model
    /// (`--implementation`) or an external program (`-- COMMAND ...`), coupled to the real fluid
    /// node through `cosim run`; exit status 0 when every check passes, 1 otherwise.
    Conform(commands::conform::ConformArgs),
    /// Run a campaign: a base scene and a table of cases (overrides of scene fields), each its
    /// own checkpointed `cosim run`, several at once; averages after each case's steady state
    /// in DIR/results.csv and results.json. Run again on the same DIR to resume every unfinished
    /// case from its last checkpoint; exit status 1 when a case failed (the others go on).
    Sweep(commands::sweep::SweepArgs),
    /// FMI 3.0: `export SCENE OUT.fmu` packs the filaments of SCENE as a Co-Simulation FMU
    /// (docs/fmi.md).
    Fmu {
        #[command(subcommand)]
        what: FmuKind,
    },
    /// Benchmarks: `transport` (round trip against marker count) or `coupled SCENE` (the same
    /// run through iceoryx2 and in process, and with and without recording).
    Bench {
        #[command(subcommand)]
        what: BenchKind,
    },
}

#[derive(Subcommand)]
enum FmuKind {
    /// The filaments of SCENE as an FMU: modelDescription.xml generated from the filament
    /// component's ports (marker velocities in; marker forces, markers, nodes and diagnostics
    /// out, as Float64 arrays), the scene in resources/, the library in
    /// binaries/x86_64-linux/; explicit coupling per DoStep, FMU state get/set/serialize.
    Export(commands::fmu::ExportArgs),
}

#[derive(Subcommand)]
enum BenchKind {
    /// Round trip of a Vec3 slice against marker count, per transport and wait mode.
    Transport {
        /// How long the hybrid (default) event mode polls before it sleeps, µs.
        #[arg(long, default_value_t = interfaces::ipc::DEFAULT_SPIN.as_micros() as u64)]
        spin_us: u64,
    },
    /// The same run through iceoryx2 and in process, with and without recording.
    Coupled {
        scene: PathBuf,
        /// Repetitions of each configuration (the median is reported), at least 1.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
        reps: u64,
    },
}

/// The exit status of a command's result, after saying what went wrong.
fn status<T>(r: Result<T, impl CommandError>, code: impl FnOnce(T) -> u8) -> ExitCode {
    match r {
        Ok(t) => ExitCode::from(code(t)),
        Err(e) if e.closed_pipe() => ExitCode::from(exit::OK),
        Err(e) => {
            eprintln!("cosim: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Success, whatever the command returned.
fn ok<T>(_: T) -> u8 {
    exit::OK
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut out = std::io::stdout();
    match &cli.command {
        Command::Check { scene } => status(commands::check::check(scene, &mut out), ok),
        Command::Run(a) => status(commands::run::run(a), |f| f.exit_code()),
        Command::Inspect { file } => status(commands::inspect::inspect(file, &mut out), ok),
        Command::Report {
            file,
            out: dir,
            from,
        } => status(commands::report::report(file, dir, *from, &mut out), ok),
        Command::Export { file, vtk } => status(commands::export::export(file, vtk, &mut out), ok),
        Command::Replay(a) => status(commands::replay::replay(a, &mut out), ok),
        Command::Conform(a) => status(commands::conform::conform(a, &mut out), ok),
        Command::Sweep(a) => status(commands::sweep::sweep(a, &mut out), |s| s.exit_code()),
        Command::Fmu {
            what: FmuKind::Export(a),
        } => status(commands::fmu::export(a, &mut out), ok),
        Command::Bench { what } => match what {
            BenchKind::Transport { spin_us } => {
                status(commands::bench::transport(*spin_us, &mut out), ok)
            }
            BenchKind::Coupled { scene, reps } => status(
                commands::bench::coupled(scene, *reps as usize, &mut out),
                ok,
            ),
        },
    }
}
