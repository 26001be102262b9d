//! `cosim conform [--implementation MODEL | --fmu FILE | --exported-fmu] [-- COMMAND ...]`: the
//! conformance suite every filament implementation must pass, run through `cosim run` itself
//! (the node as a process over iceoryx2, coupled to the real fluid node): one small scene per
//! check, each a real run into `WORK/<case>`. An external program is given as the command line
//! after `--` (it becomes the scene's `filaments.command`; arguments naming existing files are
//! made absolute, since the command runs in the scene's directory). An FMU (`--fmu`) is hosted
//! by fmu-node in every scene (it must be one of the suite's fibre: 17 nodes, 85 markers,
//! placed as the scene places it); `--exported-fmu` exports the filament solver of each scene
//! as an FMU (`cosim fmu export`) and hosts that.
//!
//! The checks, each stated with what it measured:
//! 1. start-up: the node joins, describes itself as `filaments` with a model and the coupled
//!    diagnostics (`fluid_force_*`, `filament_stress_xy`), its ports match the fluid's;
//! 2. steps and numbering: every step answered, every record written (the fluid node checks
//!    that each input message follows the previous one, the coordinator each report's step);
//! 3. implicit coupling: steps iterated (more than one iteration a step) and converged;
//! 4. a rod in shear turns with the shear (clockwise in u = γ̇ y) and keeps its length;
//! 5. action–reaction: the force spread into the fluid is minus the force the filaments feel
//!    (to 1e-9 of the net force, or of the stresslet over the length for a force-free fibre);
//! 6. state: a restart from a checkpoint ends bit for bit where the uninterrupted run did;
//! 7. a fibre moving with a uniform flow feels no force and moves with it;
//! 8. a non-finite output (`COSIM_FAULT=filaments:nan:K`, which a node must honour) ends the
//!    run, naming the filaments and the step.

use super::run::{run, RunArgs};
use crate::report;
use interfaces::scene::{Implementation, Scene};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct ConformArgs {
    /// The built-in model to test (ignored when a command is given).
    #[arg(long, value_enum, default_value_t = Implementation::Flexible)]
    pub implementation: Implementation,
    /// Where the runs go (kept); by default a folder in the system's temporary directory,
    /// removed when every check passed.
    #[arg(long)]
    pub work: Option<PathBuf>,
    /// An FMI 3.0 Co-Simulation FMU as the filament node, hosted by fmu-node in every scene.
    #[arg(long, conflicts_with_all = ["exported_fmu", "implementation", "command"])]
    pub fmu: Option<PathBuf>,
    /// Export the filament solver (the flexible model) of each scene as an FMU and host it by
    /// fmu-node.
    #[arg(long, conflicts_with_all = ["implementation", "command"])]
    pub exported_fmu: bool,
    /// An external filament node: its command line, after `--`.
    #[arg(last = true)]
    pub command: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConformError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing the output: {0}")]
    Output(#[from] std::io::Error),
    #[error("{failed} of {total} conformance checks failed (the runs are in {work})")]
    Failed {
        failed: usize,
        total: usize,
        work: PathBuf,
    },
}

impl super::CommandError for ConformError {
    fn exit_code(&self) -> u8 {
        match self {
            ConformError::Failed { .. } => super::exit::FAILED,
            _ => super::exit::ENVIRONMENT,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, ConformError::Output(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// The uniform flow of check 7, (u, v, w).
const UNIFORM: [f64; 3] = [0.3, 0.0, 0.2];
const STEPS: u64 = 40;
const DT: f64 = 0.005;

/// The suite's scene: one stiff fibre at 35° in plane Couette flow (32³ on 2³, Re 0.1), with
/// the implementation under test; `uniform` makes the flow uniform (the channel's frame moving
/// at [`UNIFORM`], no shear) with the fibre moving with it.
fn scene(target: &str, name: &str, uniform: bool) -> String {
    let (shear, frame, velocity) = if uniform {
        (
            0.0,
            format!("[{}, {}]", UNIFORM[0], UNIFORM[2]),
            format!("[{}, {}, {}]", UNIFORM[0], UNIFORM[1], UNIFORM[2]),
        )
    } else {
        (1.0, "[0.0, 0.0]".into(), "[0.0, 0.0, 0.0]".into())
    };
    format!(
        r#"# cosim conform: {name}
[run]
name = "conform-{name}"
steps = {STEPS}
dt = {DT}

[fluid]
cells = [32, 32, 32]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
shear_rate = {shear}
initial = "couette"
frame_velocity = {frame}

[filaments]
{target}
model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = 150.0
diameter = 0.125
ghost_radius = 1.0
initial_velocity = {velocity}

[[filaments.placement]]
start = [0.5, 0.65, 1.0]
direction = [1.0, 0.7, 0.0]

[record]
interval = 5
"#
    )
}

/// The `[filaments]` lines that select what is tested.
fn target(a: &ConformArgs) -> String {
    if let Some(f) = &a.fmu {
        let f = std::fs::canonicalize(f).unwrap_or_else(|_| f.clone());
        return format!("fmu = {:?}", f.display().to_string());
    }
    if a.exported_fmu {
        return EXPORTED.into();
    }
    if a.command.is_empty() {
        return format!("implementation = {:?}", a.implementation.name());
    }
    let argv: Vec<String> = a
        .command
        .iter()
        .map(|s| match std::fs::canonicalize(s) {
            Ok(p) if Path::new(s).exists() && s.contains('/') => p.display().to_string(),
            _ => s.clone(),
        })
        .collect();
    format!("command = {argv:?}")
}

/// The filament solver of `text` (the flexible model) exported as `WORK/<run name>.fmu` (the
/// same file for the runs of one scene, as a restart's checkpoint names it), and the scene with
/// that FMU as its filaments.
fn export_fmu(work: &Path, case: &str, text: &str) -> Result<String, String> {
    let own = text.replace(EXPORTED, "implementation = \"flexible\"");
    let name = Scene::from_toml(&own)
        .map_err(|e| format!("{case}: {e}"))?
        .run
        .name;
    let native = work.join(format!("{name}-native.toml"));
    let fmu = work.join(format!("{name}.fmu"));
    std::fs::write(&native, &own).map_err(|e| format!("{}: {e}", native.display()))?;
    if fmu.exists() {
        std::fs::remove_file(&fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    }
    let a = super::fmu::ExportArgs {
        scene: native,
        out: fmu.clone(),
        library: None,
    };
    super::fmu::export(&a, &mut std::io::sink()).map_err(|e| format!("cosim fmu export: {e}"))?;
    Ok(text.replace(EXPORTED, &format!("fmu = {:?}", fmu.display().to_string())))
}

/// One check's verdict.
struct Verdict {
    name: &'static str,
    outcome: Result<String, String>,
}

fn column(r: &report::Recorded, name: &str) -> Result<Vec<f64>, String> {
    r.series
        .column(name)
        .ok_or_else(|| format!("the records carry no {name}"))
}

fn largest(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m: f64, x| m.max(x.abs()))
}

/// The line a scene's `[filaments]` gets for `--exported-fmu`: it is replaced by the FMU
/// exported from the scene without it.
const EXPORTED: &str = "# the filaments: the FMU exported from this scene";

/// Run `text` as `WORK/<case>`; `restart` continues from a checkpoint.
fn run_case(
    work: &Path,
    case: &str,
    text: &str,
    checkpoint: Option<u64>,
    restart: Option<PathBuf>,
) -> Result<(serde_json::Value, PathBuf), String> {
    let file = work.join(format!("{case}.toml"));
    let text = if text.contains(EXPORTED) {
        export_fmu(work, case, text)?
    } else {
        text.to_string()
    };
    std::fs::write(&file, text).map_err(|e| format!("{}: {e}", file.display()))?;
    let out = work.join(case);
    let mut a = RunArgs::new(&file, &out);
    a.overwrite = true;
    a.quiet = true;
    a.checkpoint_every = checkpoint;
    a.restart = restart;
    a.step_timeout = 30.0;
    match run(&a) {
        Ok(f) => Ok((f.summary, out)),
        Err(e) => Err(e.to_string()),
    }
}

pub fn conform(a: &ConformArgs, out: &mut dyn Write) -> Result<(), ConformError> {
    let work = a.work.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("cosim-conform-{}", std::process::id()))
    });
    std::fs::create_dir_all(&work).map_err(|source| ConformError::Io {
        path: work.clone(),
        source,
    })?;
    if let Some(f) = &a.fmu {
        // The scenes are written into WORK: the FMU is named by its absolute path.
        std::fs::canonicalize(f).map_err(|source| ConformError::Io {
            path: f.clone(),
            source,
        })?;
    }
    let target = target(a);
    writeln!(
        out,
        "conformance of the filament node `{target}` (runs in {})",
        work.display()
    )?;
    let mut verdicts: Vec<Verdict> = vec![];
    // The shear run: checks 1 to 6.
    let shear = scene(&target, "shear", false);
    let first = run_case(&work, "shear", &shear, Some(STEPS / 2), None);
    let recorded = first
        .as_ref()
        .map_err(Clone::clone)
        .and_then(|(_, d)| report::read(&d.join("run.mcap")));
    let startup = first.as_ref().map_err(Clone::clone).and_then(|(s, _)| {
        let model = s["models"]["filaments"].as_str().unwrap_or("");
        if model.is_empty() {
            return Err("the model description names no model".into());
        }
        let r = recorded.as_ref().map_err(Clone::clone)?;
        for d in [
            "fluid_force_x",
            "fluid_force_y",
            "fluid_force_z",
            "filament_stress_xy",
        ] {
            column(r, &format!("filaments.{d}"))?;
        }
        Ok(format!("joined and described as {model:?}"))
    });
    verdicts.push(Verdict {
        name: "start-up: model description and ports",
        outcome: startup,
    });
    verdicts.push(Verdict {
        name: "steps answered in order, every record written",
        outcome: first.as_ref().map_err(Clone::clone).and_then(|(s, _)| {
            let (done, records) = (s["steps_completed"].as_u64(), s["records"].as_u64());
            if done == Some(STEPS) && records == Some(STEPS / 5) {
                Ok(format!("{STEPS} steps, {} records", STEPS / 5))
            } else {
                Err(format!("{done:?} steps and {records:?} records of {STEPS}"))
            }
        }),
    });
    verdicts.push(Verdict {
        name: "implicit coupling: steps iterated and converged",
        outcome: first.as_ref().map_err(Clone::clone).and_then(|(s, _)| {
            let c = &s["coupling"];
            let mean = c["mean_iterations"].as_f64().unwrap_or(0.0);
            let unconverged = c["unconverged_steps"].as_u64().unwrap_or(u64::MAX);
            if mean > 1.0 && unconverged == 0 {
                Ok(format!("{mean:.2} iterations a step, all converged"))
            } else {
                Err(format!(
                    "{mean:.2} iterations a step, {unconverged} steps unconverged"
                ))
            }
        }),
    });
    verdicts.push(Verdict {
        name: "a rod in shear turns with the shear and keeps its length",
        outcome: recorded.as_ref().map_err(Clone::clone).and_then(|r| {
            let phi = column(r, "filaments.mean_orientation_deg")?;
            let e2e = column(r, "filaments.mean_end_to_end")?;
            let (t0, t1) = (r.series.times[0], *r.series.times.last().expect("records"));
            let turned = (phi[phi.len() - 1] - phi[0]).to_radians();
            // Jeffery's rate −γ̇ (r² sin²φ + cos²φ)/(r² + 1) lies between −γ̇ sin²φ (r → ∞)
            // and −γ̇; at the start φ = 35°.
            let s2 = phi[0].to_radians().sin().powi(2);
            let (slow, fast) = (-s2 * (t1 - t0), -(t1 - t0));
            let stretch = largest(&e2e.iter().map(|l| l - 1.0).collect::<Vec<_>>());
            if turned < 0.8 * slow && turned > 1.2 * fast && stretch < 1e-3 {
                Ok(format!(
                    "turned {turned:.4} rad in {:.2} (Jeffery: {slow:.4} to {fast:.4}), length \
                     within {stretch:.1e}",
                    t1 - t0
                ))
            } else {
                Err(format!(
                    "turned {turned:.4} rad (Jeffery: {slow:.4} to {fast:.4}), length off by \
                     {stretch:.1e}"
                ))
            }
        }),
    });
    verdicts.push(Verdict {
        name: "action–reaction: the fluid receives minus the force the filaments feel",
        outcome: recorded.as_ref().map_err(Clone::clone).and_then(|r| {
            // The scale of the forces exchanged: the net force, or for a force-free fibre
            // (no net force, but a force dipole) its stresslet over its length, S_xy V / L.
            let s = Scene::from_toml(&shear).map_err(|e| e.to_string())?;
            let f = s.fluid.as_ref().expect("fluid");
            let volume = f.size.iter().product::<f64>();
            let length = s.filaments.as_ref().expect("filaments").length;
            let stress = column(r, "filaments.filament_stress_xy")?;
            let mut size = largest(&stress) * volume / length;
            let mut worst = 0.0_f64;
            for c in ["x", "y", "z"] {
                let spread = column(r, &format!("fluid.spread_force_{c}"))?;
                let felt = column(r, &format!("filaments.fluid_force_{c}"))?;
                size = size.max(largest(&felt));
                worst = worst.max(largest(
                    &spread
                        .iter()
                        .zip(&felt)
                        .map(|(a, b)| a + b)
                        .collect::<Vec<_>>(),
                ));
            }
            if size > 0.0 && worst <= 1e-9 * size {
                Ok(format!(
                    "|spread + felt| ≤ {worst:.1e} of forces up to {size:.2e}"
                ))
            } else {
                Err(format!(
                    "|spread + felt| = {worst:.1e} of forces up to {size:.2e}"
                ))
            }
        }),
    });
    let restart = first.as_ref().map_err(Clone::clone).and_then(|(_, d)| {
        let checkpoint = d.join(format!("checkpoint-{}.json", STEPS / 2));
        let (_, again) = run_case(&work, "shear-restarted", &shear, None, Some(checkpoint))?;
        let a = recorded.as_ref().map_err(Clone::clone)?;
        let b = report::read(&again.join("run.mcap"))?;
        if a.last_shapes != b.last_shapes {
            return Err("the restarted run ends with other node positions".into());
        }
        let physical = |r: &report::Recorded| -> Vec<(String, u64)> {
            let row = r.series.rows.last().cloned().unwrap_or_default();
            r.series
                .names
                .iter()
                .zip(row)
                .filter(|(n, _)| {
                    !(n.ends_with("_seconds") || n.ends_with("_ns") || n.starts_with("timing"))
                })
                .map(|(n, v)| (n.clone(), v.to_bits()))
                .collect()
        };
        let (pa, pb) = (physical(a), physical(&b));
        match pa.iter().zip(&pb).find(|(x, y)| x != y) {
            Some(((n, _), _)) => Err(format!("after the restart, {n} differs")),
            None if pa.len() != pb.len() => Err("the restarted run records other values".into()),
            None => Ok(format!(
                "restarted at step {}: node positions and {} diagnostics identical to the bit",
                STEPS / 2,
                pa.len()
            )),
        }
    });
    verdicts.push(Verdict {
        name: "state saved and restored bit for bit",
        outcome: restart,
    });
    // 7: uniform flow.
    let uniform = scene(&target, "uniform", true);
    let moving = run_case(&work, "uniform", &uniform, None, None)
        .and_then(|(_, d)| report::read(&d.join("run.mcap")));
    verdicts.push(Verdict {
        name: "a fibre moving with a uniform flow feels no force and moves with it",
        outcome: moving.and_then(|r| {
            let s = Scene::from_toml(&uniform).map_err(|e| e.to_string())?;
            let fs = s.filaments.as_ref().expect("filaments");
            let d = fs.diameter.expect("diameter");
            // The force of a fibre lagging the flow by |U|: Σw g |U|/Δt.
            let speed = (UNIFORM[0].powi(2) + UNIFORM[2].powi(2)).sqrt();
            let gain = filament_node::component::forcing_gain(&s);
            let scale = std::f64::consts::FRAC_PI_4 * d * d * fs.length * gain * speed / DT;
            let mut force = 0.0_f64;
            for c in ["x", "y", "z"] {
                force = force.max(largest(&column(&r, &format!("filaments.fluid_force_{c}"))?));
            }
            let t = *r.series.times.last().expect("records");
            let p = &fs.placement[0];
            let n = fs.nodes;
            let norm = p.direction.iter().map(|x| x * x).sum::<f64>().sqrt();
            let shape = r.last_shapes.first().ok_or("no shape recorded")?;
            let mut drift = 0.0_f64;
            for (i, x) in shape.iter().enumerate() {
                let s = fs.length * i as f64 / (n - 1) as f64;
                for k in 0..3 {
                    let expected = p.start[k] + s * p.direction[k] / norm + UNIFORM[k] * t;
                    drift = drift.max((x[k] - expected).abs());
                }
            }
            if force <= 1e-9 * scale && drift <= 1e-9 {
                Ok(format!(
                    "force ≤ {force:.1e} (a lag of |U| would give {scale:.2e}), off X₀ + U t by \
                     {drift:.1e}"
                ))
            } else {
                Err(format!(
                    "force {force:.1e} (scale {scale:.2e}), off X₀ + U t by {drift:.1e}"
                ))
            }
        }),
    });
    // 8: a non-finite output. The node inherits the fault request from this process.
    let step = 3;
    std::env::set_var("COSIM_FAULT", format!("filaments:nan:{step}"));
    let faulty = run_case(&work, "non-finite", &shear, None, None);
    std::env::remove_var("COSIM_FAULT");
    verdicts.push(Verdict {
        name: "a non-finite output ends the run, naming the node and the step",
        outcome: match faulty {
            Ok(_) => Err(format!(
                "the run completed with a NaN asked for at step {step}"
            )),
            Err(e) => {
                let named = format!("filaments at step {step}");
                if e.contains(&named) && e.contains("non-finite") {
                    Ok(format!("refused: {e}"))
                } else {
                    Err(format!("ended otherwise: {e}"))
                }
            }
        },
    });
    let mut failed = 0;
    for v in &verdicts {
        match &v.outcome {
            Ok(what) => writeln!(out, "  ok      {}: {what}", v.name)?,
            Err(why) => {
                failed += 1;
                writeln!(out, "  FAILED  {}: {why}", v.name)?;
            }
        }
    }
    if failed > 0 {
        return Err(ConformError::Failed {
            failed,
            total: verdicts.len(),
            work,
        });
    }
    writeln!(out, "all {} checks passed", verdicts.len())?;
    if a.work.is_none() {
        let _ = std::fs::remove_dir_all(&work);
    }
    Ok(())
}
