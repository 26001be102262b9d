//! `cosim report FILE --out DIR`: the rheology of a recorded run (see [`crate::report`]).

use super::OutputError;
use std::io::Write;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    NotMcap(#[from] super::inspect::NotMcap),
    /// The record cannot be read or is not a run's record.
    #[error("{0}")]
    Record(String),
    /// The averaging window or the output cannot be made.
    #[error("{0}")]
    Analysis(String),
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for ReportError {
    fn exit_code(&self) -> u8 {
        match self {
            ReportError::Output(_) => super::exit::ENVIRONMENT,
            _ => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, ReportError::Output(o) if o.is_closed_pipe())
    }
}

impl From<std::io::Error> for ReportError {
    fn from(e: std::io::Error) -> ReportError {
        ReportError::Output(OutputError(e))
    }
}

pub fn report(
    file: &Path,
    dir: &Path,
    from: Option<f64>,
    out: &mut dyn Write,
) -> Result<(), ReportError> {
    super::inspect::require_mcap(file)?;
    let recorded = crate::report::read(file).map_err(ReportError::Record)?;
    let r = crate::report::write(&recorded, dir, from).map_err(ReportError::Analysis)?;
    let w = &r["window"];
    writeln!(
        out,
        "{}: averaged over t = {} .. {} ({} records, {} batch means)",
        file.display(),
        w["from"],
        w["to"],
        w["records"],
        w["batches"]
    )?;
    if let Some(warning) = w["warning"].as_str() {
        writeln!(out, "  warning: {warning}")?;
    }
    for name in crate::report::DERIVED {
        if let Some(a) = r["averages"].get(name) {
            let by_tau = match (
                a["tau_records"].as_f64(),
                a["stderr_autocorrelation"].as_f64(),
            ) {
                (Some(tau), Some(e)) => format!(" (± {e:.3e} from τ = {tau:.1} records)"),
                _ => String::new(),
            };
            writeln!(
                out,
                "  {name:>14} = {} ± {}{by_tau}",
                a["mean"], a["stderr"]
            )?;
        }
    }
    let eta = &r["averages"]["eta_wall"];
    if let (Some(tau), Some(n)) = (eta["tau_records"].as_f64(), eta["records"].as_f64()) {
        if n < crate::report::TRUSTED_LENGTH * tau {
            writeln!(
                out,
                "  warning: the window holds {:.0} autocorrelation times of eta_wall (τ = {tau:.1} \
                 records), fewer than {}: both error estimates are themselves uncertain",
                n / tau,
                crate::report::TRUSTED_LENGTH
            )?;
        }
    }
    let b = &r["viscosity_balance"];
    let percent = |k: &str| b[k].as_f64().map(|x| format!("{:.1} %", 100.0 * x));
    if let (Some(v), Some(f), Some(p), Some(re)) = (
        percent("viscous_share"),
        percent("filament_share"),
        percent("particle_share"),
        percent("reynolds_share"),
    ) {
        writeln!(
            out,
            "  stress budget of η_wall: viscous {v}, Reynolds {re}, particles {p} (the \
             balance's residual: the stresslets {f}; the rest the contacts' direct stress, the \
             window's unsteadiness and the walls' discretisation)"
        )?;
    }
    let (c, whole) = (&r["coupling"]["window"], &r["coupling"]["run"]);
    if !c.is_null() {
        let mean = |part: &serde_json::Value| part["mean_iterations"].as_f64().unwrap_or(f64::NAN);
        // The start-up's first steps take tens of iterations: the whole run's mean says so.
        writeln!(
            out,
            "  coupling ({}): {:.3} iterations a step over the window's {} steps, at most {}, {} \
             unconverged; over the whole run's {} steps: {:.3} a step, at most {}, {} unconverged",
            r["coupling"]["scheme"].as_str().unwrap_or("?"),
            mean(c),
            c["steps"],
            c["max_iterations"],
            c["unconverged_steps"],
            whole["steps"],
            mean(whole),
            whole["max_iterations"],
            whole["unconverged_steps"]
        )?;
    }
    if !recorded.complete {
        writeln!(
            out,
            "  (the record is incomplete: read up to where it ends)"
        )?;
    }
    writeln!(
        out,
        "  wrote {}/report.json, series.csv, viscosity.png, shapes.png, snapshot.png{}",
        dir.display(),
        if recorded.coupling.is_empty() {
            ""
        } else {
            ", coupling.png"
        }
    )?;
    Ok(())
}
