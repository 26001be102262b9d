//! `cosim bench transport` (round trip against marker count, see [`crate::bench`]) and
//! `cosim bench coupled SCENE` (the same run through iceoryx2 and in process, with and without
//! recording, interleaved).

use super::run::{run, RunArgs, RunCommandError, TransportKind};
use super::OutputError;
use std::io::Write;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{config}: {source}")]
    Run {
        config: &'static str,
        source: RunCommandError,
    },
    #[error("{config}: stopped by signal {signal}")]
    Interrupted { config: &'static str, signal: i32 },
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for BenchError {
    fn exit_code(&self) -> u8 {
        match self {
            BenchError::Run { source, .. } => super::CommandError::exit_code(source),
            BenchError::Interrupted { signal, .. } => super::exit::SIGNALLED + *signal as u8,
            BenchError::Output(_) => super::exit::ENVIRONMENT,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, BenchError::Output(o) if o.is_closed_pipe())
    }
}

impl From<std::io::Error> for BenchError {
    fn from(e: std::io::Error) -> BenchError {
        BenchError::Output(OutputError(e))
    }
}

/// The transport table, the hybrid wait polling `spin_us` µs before it sleeps.
pub fn transport(spin_us: u64, out: &mut dyn Write) -> Result<(), BenchError> {
    let hybrid = interfaces::ipc::WaitMode::new(false, spin_us);
    crate::bench::transport_table(super::new_run_id(), hybrid, out).map_err(OutputError)?;
    Ok(())
}

pub fn coupled(scene: &Path, reps: usize, out: &mut dyn Write) -> Result<(), BenchError> {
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
    for r in 0..reps {
        for (k, (name, transport, spin, no_record)) in configs.iter().enumerate() {
            let mut a = RunArgs::new(scene, &base.join(format!("{k}-{r}")));
            a.transport = *transport;
            a.spin = *spin;
            a.no_record = *no_record;
            a.quiet = true;
            let f = run(&a).map_err(|source| {
                let _ = std::fs::remove_dir_all(&base);
                BenchError::Run {
                    config: name,
                    source,
                }
            })?;
            if let Some(signal) = f.signal {
                let _ = std::fs::remove_dir_all(&base);
                return Err(BenchError::Interrupted {
                    config: name,
                    signal,
                });
            }
            let s = f.summary;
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
    writeln!(
        out,
        "\n{} ({reps} interleaved runs each): seconds per step, and the part of it \
         beyond the nodes' own computing (coupling, waiting, recording)",
        scene.display()
    )?;
    let base_step = median(&mut per_step[0].clone());
    let mut rows = vec![];
    for (k, (name, ..)) in configs.iter().enumerate() {
        let (s, o) = (median(&mut per_step[k]), median(&mut overhead[k]));
        rows.push((s, o));
        writeln!(
            out,
            "  {name:<30} median {s:.6} s ({:.3}× in-process)   beyond compute {:.1} µs ({:.2}% of the step)",
            s / base_step,
            o * 1e6,
            100.0 * o / s
        )?;
    }
    writeln!(
        out,
        "  iceoryx2 event vs in-process, beyond-compute time: {:+.2}% of the step",
        100.0 * (rows[1].1 - rows[0].1) / rows[0].0
    )?;
    writeln!(
        out,
        "  recording, beyond-compute time with vs without: {:+.2}% of the step",
        100.0 * (rows[1].1 - rows[3].1) / rows[3].0
    )?;
    Ok(())
}
