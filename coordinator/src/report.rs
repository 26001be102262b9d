//! `cosim report`: the rheology of a recorded run. Reads the diagnostics of run.mcap, derives
//! the relative viscosity from the mean wall shear stress and, independently, from the filament
//! stresslet with the Reynolds-stress term beside it (the paper's eq. batchelor1), the normal
//! stress differences and the filament statistics, averages them over a window after the
//! transient with a batch-means error estimate, and writes report.json, series.csv and plots.
//!
//! In the scene's units (length L, velocity U, the fluid's viscosity 1/Re) stresses are in ρU²
//! and μγ̇ = γ̇/Re, so every stress below is divided by γ̇/Re:
//!
//! ```text
//!   η_wall        = Re (τ_bottom + τ_top) / (2 γ̇)        the momentum the walls put in
//!   η_filaments   = Re Σ^f_xy / γ̇                          the stresslet (batchelor1, 1st term)
//!   η_reynolds    = −Re ⟨u′v′⟩ / γ̇                         the Reynolds stress (2nd term)
//!   η_stress      = 1 + η_filaments + η_reynolds            to compare with η_wall
//!   η_particle    = η_wall − 1 − η_reynolds                 the balance's particle stress
//!   N1 = Re (Σ^f_xx − Σ^f_yy) / γ̇,  N2 = Re (Σ^f_yy − Σ^f_zz) / γ̇
//! ```

use interfaces::scene::Scene;
use serde_json::{json, Value};
use std::path::Path;

/// Time series of every numeric diagnostic ("node.name"), one row per record.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.names.iter().position(|n| n == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    fn push_column(&mut self, name: &str, values: Vec<f64>) {
        self.names.push(name.to_string());
        for (r, v) in self.rows.iter_mut().zip(values) {
            r.push(v);
        }
    }
}

/// Mean of `values` over the records at or after `from`, with the standard error of the mean
/// from `batches` batch means (None with fewer than two records a batch), and a second
/// estimate of it from the window's integrated autocorrelation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Average {
    pub mean: f64,
    pub stderr: Option<f64>,
    pub records: usize,
    /// The integrated autocorrelation time, in records ([`autocorrelation_time`]).
    pub tau: Option<f64>,
    /// √(τ σ²/n): the standard error of the mean from τ.
    pub stderr_autocorrelation: Option<f64>,
}

/// The automatic window's factor: the autocorrelation is summed up to the first lag
/// M ≥ 5 τ(M), with τ = 1 + 2 Σ ρ (emcee's convention and factor: Foreman-Mackey et al. 2013,
/// PASP 125, 306; Goodman & Weare 2010). In Madras & Sokal's τ_int = 1/2 + Σ ρ = τ/2 this is
/// their c = 10.
pub const SOKAL_WINDOW: f64 = 5.0;

/// Windows shorter than this many autocorrelation times get a warning: both error estimates of
/// their means are themselves uncertain (emcee's documentation asks for n ≳ 50 τ).
pub const TRUSTED_LENGTH: f64 = 50.0;

/// The integrated autocorrelation time τ = 1 + 2 Σ_{k=1}^{M} ρ(k) of `x`, in samples, so that
/// the variance of its mean is τ σ²/n; the autocorrelation ρ is summed up to the first lag M
/// with M ≥ c τ(M), c = [`SOKAL_WINDOW`] (the automatic window of Madras & Sokal 1988,
/// J. Stat. Phys. 50, 109, §3.3, in the convention of [`SOKAL_WINDOW`]); at least 1. The
/// estimate runs low on a series not much longer than τ: about the mean of its own samples the
/// autocorrelations sum to −1/2 over all lags, which takes of the order of 10 τ/n off τ (an
/// AR(1) series of 38 τ gives about 0.85 τ, of 13 τ about 0.55 τ), and a series that drifts
/// across the whole window comes out with a short τ. Hence the warning below
/// [`TRUSTED_LENGTH`] τ. None for fewer than two samples; 1 for a constant series.
pub fn autocorrelation_time(x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let lag = |k: usize| {
        d[..n - k]
            .iter()
            .zip(&d[k..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
    };
    let c0 = lag(0);
    if c0 == 0.0 {
        return Some(1.0);
    }
    let mut tau = 1.0;
    for m in 1..n {
        tau += 2.0 * lag(m) / c0;
        if m as f64 >= SOKAL_WINDOW * tau {
            break;
        }
    }
    Some(tau.max(1.0))
}

pub fn average(times: &[f64], values: &[f64], from: f64, batches: usize) -> Option<Average> {
    let window: Vec<f64> = times
        .iter()
        .zip(values)
        .filter(|(t, v)| **t >= from && v.is_finite())
        .map(|(_, v)| *v)
        .collect();
    if window.is_empty() {
        return None;
    }
    let n = window.len();
    let mean = window.iter().sum::<f64>() / n as f64;
    let per = n / batches.max(1);
    let stderr = (batches >= 2 && per >= 2).then(|| {
        let means: Vec<f64> = (0..batches)
            .map(|b| window[b * per..(b + 1) * per].iter().sum::<f64>() / per as f64)
            .collect();
        let m = means.iter().sum::<f64>() / batches as f64;
        let var = means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (batches - 1) as f64;
        (var / batches as f64).sqrt()
    });
    let tau = autocorrelation_time(&window);
    let stderr_autocorrelation = tau.map(|tau| {
        let var = window.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        (tau * var / n as f64).sqrt()
    });
    Some(Average {
        mean,
        stderr,
        records: n,
        tau,
        stderr_autocorrelation,
    })
}

/// The recorded run: its scene, diagnostics and the filament shapes of the last record.
pub struct Recorded {
    pub scene: Scene,
    pub series: Series,
    pub last_shapes: Vec<Vec<[f64; 3]>>,
    /// The fluid's last snapshot (`[record] fields_every`), if any was recorded.
    pub last_fluid: Option<interfaces::snapshot::Snapshot>,
    pub complete: bool,
    /// Every step's coupling (`/coupling`): time at its end, iterations, final residual
    /// (NaN: explicit), converged.
    pub coupling: Vec<(f64, u32, f64, bool)>,
}

pub fn read(path: &Path) -> Result<Recorded, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut scene = None;
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| e.to_string())? {
        let Ok(record) = record else { break };
        if let mcap::records::Record::Metadata(m) = record {
            if m.name == "scene" {
                if let Some(t) = m.metadata.get("toml") {
                    scene = Some(Scene::from_toml(t).map_err(|e| format!("recorded scene: {e}"))?);
                }
            }
        }
    }
    let scene = scene.ok_or_else(|| format!("{}: no scene recorded", path.display()))?;
    let mut series = Series::default();
    let mut last_shapes = vec![];
    let mut last_fluid = None;
    let mut coupling = vec![];
    let mut complete = true;
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    for m in stream {
        let Ok(m) = m else {
            complete = false;
            break;
        };
        if m.channel.topic == crate::record::TOPIC_DIAGNOSTICS {
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| e.to_string())?;
            let mut row = vec![];
            let mut names = vec![];
            // A non-finite diagnostic (e.g. the smallest gap, +∞ while no pair is in range) is
            // recorded as null: it is read as NaN, so that the columns stay the same.
            for node in ["fluid", "filaments"] {
                if let Some(obj) = v[node].as_object() {
                    for (k, x) in obj {
                        if let Some(x) = x.as_f64().or(x.is_null().then_some(f64::NAN)) {
                            names.push(format!("{node}.{k}"));
                            row.push(x);
                        }
                    }
                }
            }
            // The cost of the recorded step: each node's wait, compute and transfer seconds
            // (wall, and CPU where measured), and the coordinator's step and cumulative
            // recording seconds.
            if let Some(obj) = v["timings"].as_object() {
                for (node, t) in obj {
                    for k in [
                        "wait_s",
                        "compute_s",
                        "transfer_s",
                        "compute_cpu_s",
                        "transfer_cpu_s",
                    ] {
                        if let Some(x) = t[k].as_f64() {
                            names.push(format!("timing.{node}.{k}"));
                            row.push(x);
                        }
                    }
                }
            }
            if let Some(obj) = v["coordinator"].as_object() {
                for (k, x) in obj {
                    if let Some(x) = x.as_f64() {
                        names.push(format!("coordinator.{k}"));
                        row.push(x);
                    }
                }
            }
            if let Some(x) = v["step"].as_f64() {
                names.push("step".into());
                row.push(x);
            }
            if series.names.is_empty() {
                series.names = names;
            } else if names != series.names {
                return Err(format!(
                    "{}: the diagnostics change at t = {}",
                    path.display(),
                    v["time"]
                ));
            }
            series.times.push(v["time"].as_f64().unwrap_or(f64::NAN));
            series.rows.push(row);
        } else if m.channel.topic == crate::record::TOPIC_COUPLING {
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| e.to_string())?;
            coupling.push((
                m.log_time as f64 * 1e-9,
                v["iterations"].as_u64().unwrap_or(0) as u32,
                v["residual"].as_f64().unwrap_or(f64::NAN),
                v["converged"].as_bool().unwrap_or(true),
            ));
        } else if m.channel.topic == crate::record::TOPIC_SNAPSHOT {
            let s = interfaces::snapshot::Snapshot::from_bytes(&m.data)
                .map_err(|e| format!("{}: a snapshot: {e}", path.display()))?;
            if s.node == "fluid" {
                last_fluid = Some(s);
            }
        } else if m.channel.topic == crate::record::TOPIC_FILAMENTS {
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| e.to_string())?;
            last_shapes = v["entities"][0]["lines"]
                .as_array()
                .map(|lines| {
                    lines
                        .iter()
                        .map(|l| {
                            l["points"]
                                .as_array()
                                .map(|ps| {
                                    ps.iter()
                                        .map(|p| {
                                            [
                                                p["x"].as_f64().unwrap_or(f64::NAN),
                                                p["y"].as_f64().unwrap_or(f64::NAN),
                                                p["z"].as_f64().unwrap_or(f64::NAN),
                                            ]
                                        })
                                        .collect()
                                })
                                .unwrap_or_default()
                        })
                        .collect()
                })
                .unwrap_or_default();
        }
    }
    Ok(Recorded {
        scene,
        series,
        last_shapes,
        last_fluid,
        complete,
        coupling,
    })
}

/// The derived columns [`derive`] adds (those whose inputs were recorded).
pub const DERIVED: [&str; 7] = [
    "eta_wall",
    "eta_stress",
    "eta_filaments",
    "eta_reynolds",
    "eta_particle",
    "n1",
    "n2",
];

/// Add the derived quantities of the module's table (those whose inputs were recorded). A run
/// without filaments (`filaments` false) has no filament stress: it is zero, not missing.
pub fn derive(series: &mut Series, reynolds: f64, shear_rate: f64, filaments: bool) {
    let scale = reynolds / shear_rate;
    let zero = vec![0.0; series.times.len()];
    let stress = |series: &Series, name: &str| {
        series
            .column(&format!("filaments.filament_stress_{name}"))
            .or_else(|| (!filaments).then(|| zero.clone()))
    };
    if let (Some(b), Some(t)) = (
        series.column("fluid.wall_shear_bottom"),
        series.column("fluid.wall_shear_top"),
    ) {
        let eta: Vec<f64> = b
            .iter()
            .zip(&t)
            .map(|(b, t)| scale * 0.5 * (b + t))
            .collect();
        series.push_column("eta_wall", eta);
    }
    let sxy = stress(series, "xy");
    if let Some(sxy) = &sxy {
        series.push_column("eta_filaments", sxy.iter().map(|s| scale * s).collect());
    }
    let uv = series.column("fluid.mean_uv");
    if let Some(uv) = &uv {
        series.push_column("eta_reynolds", uv.iter().map(|x| -scale * x).collect());
    }
    // The particle stress as the residual of the momentum balance: all of η_wall that is
    // neither the mean viscous stress (1: the walls fix the mean gradient) nor the Reynolds
    // stress. It holds the stresslets, the stress the contacts carry from filament to filament
    // (their centre-to-centre moment, which a stresslet about each filament's own centre leaves
    // out), the fluid's unsteadiness over the window and the walls' discretisation (the
    // kernel's cut, the one-sided wall rows: ±0.002 of η; validation/paper/balance). It is the
    // paper's filament contribution, which "includes also lubrication and collision forces".
    if let (Some(eta), Some(uv)) = (series.column("eta_wall"), &uv) {
        let particle = eta
            .iter()
            .zip(uv)
            .map(|(e, x)| e - 1.0 + scale * x)
            .collect();
        series.push_column("eta_particle", particle);
    }
    if let (Some(sxy), Some(uv)) = (&sxy, &uv) {
        let total = sxy
            .iter()
            .zip(uv)
            .map(|(s, x)| 1.0 + scale * (s - x))
            .collect();
        series.push_column("eta_stress", total);
    }
    if let (Some(xx), Some(yy), Some(zz)) = (
        stress(series, "xx"),
        stress(series, "yy"),
        stress(series, "zz"),
    ) {
        series.push_column(
            "n1",
            xx.iter().zip(&yy).map(|(a, b)| scale * (a - b)).collect(),
        );
        series.push_column(
            "n2",
            yy.iter().zip(&zz).map(|(a, b)| scale * (a - b)).collect(),
        );
    }
}

/// The report: averages of every column over the window, the viscosity balance, files.
/// Batch means the error of an average is taken from (with twenty records or more).
pub const BATCHES: usize = 10;

pub fn write(recorded: &Recorded, out: &Path, from: Option<f64>) -> Result<Value, String> {
    let fluid = recorded
        .scene
        .fluid
        .as_ref()
        .ok_or("the recorded scene has no fluid: no rheology to report")?;
    if recorded.series.times.is_empty() {
        return Err("no diagnostics recorded".into());
    }
    let mut series = recorded.series.clone();
    derive(
        &mut series,
        fluid.reynolds,
        fluid.shear_rate,
        recorded.scene.filaments.is_some(),
    );
    let t_end = *series.times.last().unwrap();
    // The transient: by default the first half of the run.
    let from = from.unwrap_or(0.5 * t_end);
    if !(from.is_finite() && (0.0..=t_end).contains(&from)) {
        return Err(format!(
            "--from {from}: must be a time within the record, 0 to {t_end} (its last record)"
        ));
    }
    // Batch means of at least two records each: ten when the window has twenty records, as
    // many as it allows down to two.
    let records = series.times.iter().filter(|t| **t >= from).count();
    let batches = (records / 2).min(BATCHES);
    if batches < 2 {
        return Err(format!(
            "--from {from}: the window t = {from} .. {t_end} holds {records} record(s); the \
             error of its mean needs at least 4 (two batch means of two): choose an earlier \
             --from, or record more often (record.interval)"
        ));
    }
    let warning = (batches < BATCHES).then(|| {
        format!(
            "only {records} records in the window: the error is of {batches} batch means \
             ({BATCHES} wanted, from {} records), itself uncertain",
            2 * BATCHES
        )
    });
    let mut averages = serde_json::Map::new();
    for name in &series.names {
        let v = series.column(name).unwrap();
        if let Some(a) = average(&series.times, &v, from, batches) {
            averages.insert(
                name.clone(),
                json!({"mean": a.mean, "stderr": a.stderr, "records": a.records,
                       "tau_records": a.tau, "stderr_autocorrelation": a.stderr_autocorrelation}),
            );
        }
    }
    let mean = |n: &str| averages.get(n).and_then(|a| a["mean"].as_f64());
    let balance = match (mean("eta_wall"), mean("eta_stress")) {
        (Some(w), Some(s)) => json!({
            "eta_wall": w,
            "eta_stress": s,
            "relative_difference": (s - w) / w,
            "viscous_share": 1.0 / w,
            "filament_share": mean("eta_filaments").map(|f| f / w),
            "particle_share": mean("eta_particle").map(|p| p / w),
            "reynolds_share": mean("eta_reynolds").map(|r| r / w),
        }),
        _ => Value::Null,
    };
    let cost = cost_per_step(&series, from, recorded.scene.run.dt);
    let coupling = coupling_summary(&recorded.coupling, from, &recorded.scene);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let report = json!({
        "run": recorded.scene.run.name,
        "complete": recorded.complete,
        "reynolds": fluid.reynolds,
        "shear_rate": fluid.shear_rate,
        "window": {"from": from, "to": t_end, "records": records, "batches": batches,
                   "error": format!("standard error of the mean of {batches} batch means over the window"),
                   "warning": warning},
        "averages": averages,
        "viscosity_balance": balance,
        "cost_per_step": cost,
        "coupling": coupling,
    });
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("report.json: {e}"))?;
    let mut csv = format!("time,{}\n", series.names.join(","));
    for (t, r) in series.times.iter().zip(&series.rows) {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
        csv += &format!("{t},{}\n", cells.join(","));
    }
    std::fs::write(out.join("series.csv"), csv).map_err(|e| format!("series.csv: {e}"))?;
    plot_series(&series, from, &out.join("viscosity.png"))
        .map_err(|e| format!("viscosity.png: {e}"))?;
    plot_shapes(&recorded.last_shapes, &out.join("shapes.png"))
        .map_err(|e| format!("shapes.png: {e}"))?;
    plot_snapshot(recorded, &out.join("snapshot.png")).map_err(|e| format!("snapshot.png: {e}"))?;
    std::fs::write(out.join("shapes.csv"), shapes_csv(&recorded.last_shapes))
        .map_err(|e| format!("shapes.csv: {e}"))?;
    if !recorded.coupling.is_empty() {
        plot_coupling(&recorded.coupling, &out.join("coupling.png"))
            .map_err(|e| format!("coupling.png: {e}"))?;
    }
    Ok(report)
}

/// The coupling's iterations per step over the window and over the whole run: mean, max, and
/// the steps committed unconverged; the largest final residual. Null without `/coupling`.
pub fn coupling_summary(steps: &[(f64, u32, f64, bool)], from: f64, scene: &Scene) -> Value {
    let part = |from: f64| {
        let w: Vec<_> = steps.iter().filter(|s| s.0 >= from).collect();
        if w.is_empty() {
            return Value::Null;
        }
        let total: u64 = w.iter().map(|s| s.1 as u64).sum();
        json!({
            "steps": w.len(),
            "mean_iterations": total as f64 / w.len() as f64,
            "max_iterations": w.iter().map(|s| s.1).max(),
            "unconverged_steps": w.iter().filter(|s| !s.3).count(),
            "max_residual": w.iter().map(|s| s.2).filter(|r| r.is_finite()).fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r)))),
        })
    };
    if steps.is_empty() {
        return Value::Null;
    }
    json!({
        "scheme": scene.coupling.scheme,
        "acceleration": scene.coupling.acceleration,
        "tolerance": scene.coupling.tolerance,
        "window": part(from),
        "run": part(f64::NEG_INFINITY),
    })
}

/// Iterations and the final residual of every step against time.
fn plot_coupling(
    steps: &[(f64, u32, f64, bool)],
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(300);
    let t_end = steps.last().map_or(1.0, |s| s.0).max(1e-12);
    let most = steps.iter().map(|s| s.1).max().unwrap_or(1).max(1) as f64;
    let mut chart = ChartBuilder::on(&top)
        .caption("coupling iterations per step", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_end, 0.0..most * 1.05)?;
    chart.configure_mesh().y_desc("iterations").draw()?;
    chart.draw_series(LineSeries::new(
        steps.iter().map(|s| (s.0, s.1 as f64)),
        BLUE.stroke_width(1),
    ))?;
    let residuals: Vec<(f64, f64)> = steps
        .iter()
        .filter(|s| s.2.is_finite() && s.2 > 0.0)
        .map(|s| (s.0, s.2))
        .collect();
    if !residuals.is_empty() {
        let (lo, hi) = residuals.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
            (a.min(r.1), b.max(r.1))
        });
        let mut chart = ChartBuilder::on(&bottom)
            .caption("final residual of every step", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo * 0.8..hi * 1.25).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t")
            .y_desc("relative slip")
            .draw()?;
        chart.draw_series(LineSeries::new(residuals, RED.stroke_width(1)))?;
    }
    root.present()?;
    Ok(())
}

/// Where a step's wall time goes, in seconds per step over the window: the means of the
/// recorded steps' timings (one step in every record interval), split by the nodes' own timers,
/// and the recording (the coordinator's cumulative time writing run.mcap, per step). Null
/// when the run recorded no timings.
pub fn cost_per_step(series: &Series, from: f64, dt: f64) -> Value {
    let window = |name: &str| -> Option<Vec<f64>> {
        let v = series.column(name)?;
        let w: Vec<f64> = series
            .times
            .iter()
            .zip(v)
            .filter(|(t, x)| **t >= from && x.is_finite())
            .map(|(_, x)| x)
            .collect();
        (!w.is_empty()).then_some(w)
    };
    let mean = |name: &str| window(name).map(|w| w.iter().sum::<f64>() / w.len() as f64);
    let Some(step) = mean("coordinator.step_seconds") else {
        return Value::Null;
    };
    let recording = match (window("coordinator.recording_seconds"), window("step")) {
        (Some(r), Some(n)) if n.len() >= 2 && n[n.len() - 1] > n[0] => {
            Some((r[r.len() - 1] - r[0]) / (n[n.len() - 1] - n[0]))
        }
        _ => None,
    };
    let or0 = |v: Option<f64>| v.unwrap_or(0.0);
    let fluid = mean("timing.fluid.compute_s");
    let spread = mean("fluid.spread_seconds");
    let interpolate = mean("fluid.interpolate_seconds");
    let filaments = mean("timing.filaments.compute_s");
    let search = mean("filaments.search_seconds");
    let interaction_forces = mean("filaments.interaction_force_seconds");
    // CPU times: absent from records before they were measured, zero from a node that cannot
    // measure them; then the wall times stand in.
    let cpu = |name: &str| mean(name).filter(|v| *v > 0.0);
    let fluid_cpu = cpu("timing.fluid.compute_cpu_s");
    let filaments_cpu = cpu("timing.filaments.compute_cpu_s");
    // A publish's wall interval runs on after the send has woken the other node, and on a
    // shared core it holds the other node's compute: its CPU time is the transfer's cost.
    let publish = |node: &str| {
        or0(cpu(&format!("timing.{node}.transfer_cpu_s"))
            .or_else(|| mean(&format!("timing.{node}.transfer_s"))))
    };
    let transfer = publish("fluid") + publish("filaments");
    let transfer_wall =
        or0(mean("timing.fluid.transfer_s")) + or0(mean("timing.filaments.transfer_s"));
    let per_wall = |c: Option<f64>, w: Option<f64>| c.zip(w).map(|(c, w)| c / w);
    let total = step + or0(recording);
    json!({
        "step": step,
        "fluid_compute": fluid,
        "fluid_compute_cpu": fluid_cpu,
        "fluid_cpu_per_wall": per_wall(fluid_cpu, fluid),
        "fluid_navier_stokes": fluid.map(|f| f - or0(spread) - or0(interpolate)),
        "ibm_spread": spread,
        "ibm_interpolate": interpolate,
        "filament_compute": filaments,
        "filament_compute_cpu": filaments_cpu,
        "filaments_cpu_per_wall": per_wall(filaments_cpu, filaments),
        "filament_structure_and_coupling": filaments.map(|f| f - or0(search) - or0(interaction_forces)),
        "interaction_search": search,
        "interaction_forces": interaction_forces,
        "transfer": transfer,
        "transfer_wall": transfer_wall,
        "fluid_waiting": mean("timing.fluid.wait_s"),
        "filaments_waiting": mean("timing.filaments.wait_s"),
        "coordination": fluid.zip(filaments).map(|(a, b)| step - a - b - transfer),
        "recording": recording,
        "simulated_time_per_wall_hour": 3600.0 * dt / total,
        "note": "seconds per step; the nodes compute in series (lockstep): step = fluid_compute + filament_compute + transfer + coordination (commands, reports, wake-ups, and any time the coordinator or a waiting node was descheduled); compute is wall time (a node descheduled on a shared core counts that time), *_cpu its process's CPU time, cpu_per_wall their ratio (about the threads a node keeps busy; below 1 when it shared its core); transfer is the CPU time of publishing (its wall time, transfer_wall, overlaps the other node's compute on a shared core); recording per step is the recording time over the window divided by its steps",
    })
}

fn plot_series(series: &Series, from: f64, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let lines: Vec<(&str, Vec<(f64, f64)>)> = ["eta_wall", "eta_stress", "eta_filaments"]
        .iter()
        .filter_map(|n| {
            series.column(n).map(|v| {
                (
                    *n,
                    series
                        .times
                        .iter()
                        .copied()
                        .zip(v)
                        .filter(|(_, v)| v.is_finite())
                        .collect(),
                )
            })
        })
        .collect();
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_end = series.times.last().copied().unwrap_or(1.0);
    let (lo, hi) = lines
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-9))
    } else {
        (0.0, 1.0)
    };
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "relative viscosity (the shaded part is averaged)",
            ("sans-serif", 18),
        )
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t γ̇")
        .y_desc("η / μ")
        .draw()?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(from, lo - pad), (t_end, hi + pad)],
        RGBColor(235, 235, 235).filled(),
    )))?;
    for (k, (name, pts)) in lines.into_iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Every filament's shape about its own centre, projected on the shear plane (x, y), all
/// drawn on one pair of axes (the paper's figure of co-located filaments).
/// The filaments of the last record co-located (each less its centroid), in the shear plane:
/// `filament,node,x,y`, to 1e-5 of a length (the paper's Fig. 11 from a few kB a filament).
fn shapes_csv(shapes: &[Vec<[f64; 3]>]) -> String {
    let mut csv = String::from("filament,node,x,y\n");
    for (k, s) in shapes.iter().enumerate().filter(|(_, s)| !s.is_empty()) {
        let n = s.len() as f64;
        let (cx, cy) = s
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
        for (i, p) in s.iter().enumerate() {
            csv += &format!("{k},{i},{:.5},{:.5}\n", p[0] - cx, p[1] - cy);
        }
    }
    csv
}

/// The streamwise velocity disturbance u − U(y) in the mid plane z = l_z/2 of a fluid snapshot,
/// U the undisturbed steady flow of `scene`: the Couette flow γ̇ (y − l_y/2) plus the frame's
/// velocity, plus the Poiseuille flow of an imposed pressure gradient G = dP/dx, which solves
/// 0 = −G + U''/Re with U = 0 on both walls: (Re G/2) y (y − l_y). The cells (nx, ny) and the
/// values, x fastest. The snapshot holds cell centres: for odd n_z the
/// middle plane of centres lies on z = l_z/2; for even n_z the two planes half a cell either
/// side are averaged (the linear interpolation to z = l_z/2).
pub fn disturbance(
    s: &interfaces::snapshot::Snapshot,
    scene: &Scene,
) -> Option<(usize, usize, Vec<f64>)> {
    let interfaces::snapshot::Mesh::Image { cells, spacing, .. } = s.mesh else {
        return None;
    };
    let f = scene.fluid.as_ref()?;
    let u = s.array("velocity")?;
    let [nx, ny, nz] = cells;
    let planes = if nz % 2 == 1 {
        vec![nz / 2]
    } else {
        vec![nz / 2 - 1, nz / 2]
    };
    let ly = spacing[1] * ny as f64;
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let y = (j as f64 + 0.5) * spacing[1];
        let couette = f.shear_rate * (y - 0.5 * ly)
            + f.frame_velocity[0]
            + 0.5 * f.reynolds * f.pressure_gradient[0] * y * (y - ly);
        for i in 0..nx {
            let mid = planes
                .iter()
                .map(|k| u.values[3 * ((k * ny + j) * nx + i)])
                .sum::<f64>()
                / planes.len() as f64;
            out.push(mid - couette);
        }
    }
    Some((nx, ny, out))
}

/// `snapshot.png`: the filaments of the last record projected on the shear plane (x, y), over
/// the streamwise velocity disturbance in the mid plane of the fluid's last snapshot when the
/// run recorded one (the paper's Fig. 1 style).
fn plot_snapshot(recorded: &Recorded, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let scene = &recorded.scene;
    let Some(f) = scene.fluid.as_ref() else {
        return Ok(());
    };
    let (lx, ly) = (f.size[0], f.size[1]);
    let (w, h) = (720u32, (720.0 * ly / lx).clamp(240.0, 1200.0) as u32 + 60);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE)?;
    let field = recorded
        .last_fluid
        .as_ref()
        .and_then(|s| disturbance(s, scene).map(|d| (s.time, d)));
    let caption = match &field {
        Some((t, (_, _, v))) => format!(
            "filaments (last record) over u − U(y) at z = l_z/2, t = {t:.4} (max |u − U| = {:.3e})",
            v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
        ),
        None => "filaments at the last record (no fields recorded: [record] fields_every)".into(),
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..lx, 0.0..ly)?;
    chart.configure_mesh().x_desc("x").y_desc("y").draw()?;
    if let Some((_, (nx, ny, v))) = &field {
        let (dx, dy) = (lx / *nx as f64, ly / *ny as f64);
        let top = v.iter().fold(0.0_f64, |m, x| m.max(x.abs())).max(1e-300);
        // Blue (slower than the shear flow) through white to red (faster).
        let colour = |x: f64| {
            let a = (x / top).clamp(-1.0, 1.0);
            let fade = |c: f64| (255.0 * (1.0 - a.abs()) + c * a.abs()) as u8;
            if a < 0.0 {
                RGBColor(fade(30.0), fade(60.0), fade(200.0))
            } else {
                RGBColor(fade(200.0), fade(40.0), fade(30.0))
            }
        };
        chart.draw_series((0..*ny).flat_map(|j| {
            (0..*nx).map(move |i| {
                let (x0, y0) = (i as f64 * dx, j as f64 * dy);
                Rectangle::new(
                    [(x0, y0), (x0 + dx, y0 + dy)],
                    colour(v[j * nx + i]).filled(),
                )
            })
        }))?;
    }
    for line in &recorded.last_shapes {
        chart.draw_series(LineSeries::new(
            line.iter().map(|p| (p[0], p[1])),
            BLACK.mix(0.7).stroke_width(1),
        ))?;
    }
    root.present()?;
    Ok(())
}

fn plot_shapes(shapes: &[Vec<[f64; 3]>], path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (560, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let centred: Vec<Vec<(f64, f64)>> = shapes
        .iter()
        .filter(|s| !s.is_empty())
        .map(|s| {
            let n = s.len() as f64;
            let (cx, cy) = s
                .iter()
                .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
            s.iter().map(|p| (p[0] - cx, p[1] - cy)).collect()
        })
        .collect();
    let r = centred
        .iter()
        .flatten()
        .fold(0.0_f64, |m, p| m.max(p.0.abs()).max(p.1.abs()))
        .max(1e-9)
        * 1.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "filaments at the last record, co-located (x, y)",
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(-r..r, -r..r)?;
    chart
        .configure_mesh()
        .x_desc("x − x_c (filament centre)")
        .y_desc("y − y_c")
        .draw()?;
    for line in centred {
        chart.draw_series(LineSeries::new(line, BLUE.mix(0.5)))?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_disturbance_is_the_velocity_less_the_couette_flow_in_the_mid_plane() {
        use interfaces::snapshot::{Array, Mesh, Snapshot};
        let mut scene = Scene::from_toml(
            &std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../scenes/quickstart.toml"
            ))
            .unwrap(),
        )
        .unwrap();
        let f = scene.fluid.as_mut().unwrap();
        f.shear_rate = 0.5;
        f.frame_velocity = [0.25, 0.0];
        f.pressure_gradient = [0.2, 0.0];
        let re = f.reynolds;
        // u = Couette + Poiseuille + 0.3 (z − l_z/2) everywhere, + 0.1 at column (1, 2): at z = l_z/2 the
        // disturbance is 0.1 there and 0 elsewhere, whether a plane of centres lies on
        // z = l_z/2 (odd n_z) or not (even n_z).
        for nz in [5, 6] {
            let (nx, ny, h) = (4, 5, 0.4);
            let mut values = vec![0.0; 3 * nx * ny * nz];
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let (y, z) = ((j as f64 + 0.5) * h, (k as f64 + 0.5) * h);
                        let ly = ny as f64 * h;
                        // U'' = Re G, U(0) = U(l_y) = 0 (the solver reaches this profile:
                        // fluid-node/tests/flows.rs).
                        let poiseuille = 0.5 * re * 0.2 * y * (y - ly);
                        let mut u = 0.5 * (y - 0.5 * ly) + 0.25 + poiseuille;
                        u += 0.3 * (z - 0.5 * nz as f64 * h);
                        if (i, j) == (1, 2) {
                            u += 0.1;
                        }
                        values[3 * ((k * ny + j) * nx + i)] = u;
                    }
                }
            }
            let s = Snapshot {
                node: "fluid".into(),
                step: 1,
                time: 0.1,
                mesh: Mesh::Image {
                    cells: [nx, ny, nz],
                    spacing: [h; 3],
                    origin: [0.0; 3],
                },
                arrays: vec![Array {
                    name: "velocity".into(),
                    components: 3,
                    values,
                }],
            };
            let (x, y, d) = disturbance(&s, &scene).unwrap();
            assert_eq!((x, y), (nx, ny));
            for (n, v) in d.iter().enumerate() {
                let want = if n == 2 * nx + 1 { 0.1 } else { 0.0 };
                assert!((v - want).abs() < 1e-14, "n_z {nz}, cell {n}: {v}");
            }
        }
    }

    #[test]
    fn a_diagnostic_that_is_not_finite_in_some_records_keeps_its_column() {
        // The smallest gap is +∞ (recorded as null) until a pair comes in range.
        let dir = std::env::temp_dir().join(format!("cosim-report-null-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let scene = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/quickstart.toml"
        ))
        .unwrap();
        let mut r = crate::record::Recorder::create(&path, &scene, 0, &Default::default()).unwrap();
        for (k, gap) in [f64::INFINITY, 0.5, f64::INFINITY].into_iter().enumerate() {
            let rec = crate::StepRecord {
                step: k as u64,
                time: k as f64,
                fluid: vec![("kinetic_energy".into(), 1.0)],
                filaments: vec![("min_gap".into(), gap), ("mean_end_to_end".into(), 0.9)],
                timings: vec![],
                coupling: None,
            };
            r.record(&rec, k as f64, &[], true, &serde_json::Value::Null)
                .unwrap();
        }
        r.finish().unwrap();
        let read = read(&path).unwrap();
        let gap = read.series.column("filaments.min_gap").unwrap();
        assert!(
            gap[0].is_nan() && gap[1] == 0.5 && gap[2].is_nan(),
            "{gap:?}"
        );
        assert_eq!(
            read.series.column("filaments.mean_end_to_end").unwrap(),
            [0.9; 3]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn batch_means_give_the_error_of_the_mean_of_independent_samples() {
        // Alternating ±1 about 2 in batches of even length: every batch mean is exactly 2.
        let t: Vec<f64> = (0..200).map(f64::from).collect();
        let v: Vec<f64> = (0..200)
            .map(|k| 2.0 + if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let a = average(&t, &v, 0.0, 10).unwrap();
        assert_eq!(a.mean, 2.0);
        assert_eq!(a.stderr, Some(0.0));
        // The window starts where asked.
        let b = average(&t, &t, 100.0, 10).unwrap();
        assert_eq!((b.records, b.mean), (100, 149.5));
        // Batch means 100 + 10b + 4.5 for b = 0..9: their spread gives the error.
        let sd = (0..10)
            .map(|b| (10.0 * b as f64 - 45.0).powi(2))
            .sum::<f64>()
            / 9.0;
        assert!((b.stderr.unwrap() - (sd / 10.0).sqrt()).abs() < 1e-12);
        // Too few records for batches: a mean, no error.
        assert_eq!(average(&t, &t, 195.0, 10).unwrap().stderr, None);
    }

    #[test]
    fn the_autocorrelation_time_of_an_ar1_series_is_its_formula() {
        // x_{i+1} = ρ x_i + ε_i with ε Gaussian: ρ(k) = ρ^k, so τ = 1 + 2 Σ ρ^k = (1 + ρ)/(1 − ρ),
        // 9 for ρ = 0.8 (the window's truncation, 2 ρ^(M+1)/(1 − ρ) at M = 45, is 4e-4; the bias
        // of the mean's subtraction, ≈ τ/n, is 1e-5). Over n = 10⁶ samples the estimate
        // scatters by τ √(2(2M + 1)/n) = 0.013 τ (Madras & Sokal, eq. 2.19): 5 % is 3.7 of that.
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (rho, n) = (0.8, 1_000_000);
        let mut x = Vec::with_capacity(n);
        let mut v = 0.0;
        for _ in 0..n {
            v = rho * v + normal(&mut rng);
            x.push(v);
        }
        let want = (1.0 + rho) / (1.0 - rho);
        let tau = autocorrelation_time(&x).unwrap();
        assert!((tau / want - 1.0).abs() < 0.05, "τ = {tau} against {want}");
        // Independent samples: τ = 1 within the same scatter (M ≈ 5, √(22/n) = 0.005).
        let white: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let tau = autocorrelation_time(&white).unwrap();
        assert!((tau - 1.0).abs() < 0.05, "τ = {tau} for white noise");
        // The error of the mean of the AR(1) series: σ² = 1/(1 − ρ²), so √(τ σ²/n).
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let a = average(&t, &x, 0.0, 10).unwrap();
        let exact = (want / (1.0 - rho * rho) / n as f64).sqrt();
        let got = a.stderr_autocorrelation.unwrap();
        // It scatters by half τ's 1.3 % and σ²'s √(2τ/n) = 0.4 %: 4 % is about five of that.
        assert!((got / exact - 1.0).abs() < 0.04, "{got} against {exact}");
        assert_eq!(autocorrelation_time(&[1.0; 10]), Some(1.0));
        assert_eq!(autocorrelation_time(&[1.0]), None);
    }

    /// A standard normal sample by Box–Muller (the workspace has no rand_distr).
    fn normal(rng: &mut impl rand::Rng) -> f64 {
        let (u, v): (f64, f64) = (rng.gen(), rng.gen());
        (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    #[test]
    fn derived_rheology_of_a_synthetic_series_has_the_values_of_the_formulas() {
        // Re = 0.5, γ̇ = 2: every stress is multiplied by Re/γ̇ = 0.25. By hand, record 1 / 2:
        //   η_wall = 0.25 (τ_b + τ_t)/2         = 0.25·(8.0 + 8.4)/2 = 2.05  / 0.25·(4.4 + 4.0)/2 = 1.05
        //   η_filaments = 0.25 Σ^f_xy           = 0.1  / −0.05
        //   η_reynolds = −0.25 ⟨u′v′⟩           = 0.02 / −0.03
        //   η_stress = 1 + η_f + η_r             = 1.12 / 0.92
        //   N1 = 0.25 (Σxx − Σyy), N2 = 0.25 (Σyy − Σzz) = 0.2, 0.1 / −0.15, 0.1
        let names = [
            "fluid.wall_shear_bottom",
            "fluid.wall_shear_top",
            "fluid.mean_uv",
            "filaments.filament_stress_xy",
            "filaments.filament_stress_xx",
            "filaments.filament_stress_yy",
            "filaments.filament_stress_zz",
        ];
        let series = Series {
            names: names.iter().map(|n| n.to_string()).collect(),
            times: vec![1.0, 2.0],
            rows: vec![
                vec![8.0, 8.4, -0.08, 0.4, 1.0, 0.2, -0.2],
                vec![4.4, 4.0, 0.12, -0.2, 0.0, 0.6, 0.2],
            ],
        };
        let mut s = series.clone();
        derive(&mut s, 0.5, 2.0, true);
        for (name, want) in [
            ("eta_wall", [2.05, 1.05]),
            ("eta_filaments", [0.1, -0.05]),
            ("eta_reynolds", [0.02, -0.03]),
            ("eta_stress", [1.12, 0.92]),
            ("n1", [0.2, -0.15]),
            ("n2", [0.1, 0.1]),
        ] {
            let got = s.column(name).unwrap();
            for (g, w) in got.iter().zip(want) {
                // A few roundings of O(1) values.
                assert!(
                    (g - w).abs() <= 4.0 * f64::EPSILON * w.abs(),
                    "{name}: {got:?} against {want:?}"
                );
            }
        }
        // η_particle = η_wall − 1 − η_reynolds = 2.05 − 1 − 0.02 / 1.05 − 1 + 0.03: a difference
        // of O(1) values, so its rounding is a few ε of η_wall, not of itself.
        let particle = s.column("eta_particle").unwrap();
        for (g, (w, scale)) in particle.iter().zip([(1.03, 2.05), (0.08, 1.05)]) {
            assert!(
                (g - w).abs() <= 4.0 * f64::EPSILON * scale,
                "eta_particle: {particle:?}"
            );
        }
        // Without filaments the filament stress is zero: η_stress = 1 − Re⟨u′v′⟩/γ̇, N1 = N2 = 0.
        let fluid_only = Series {
            names: names[..3].iter().map(|n| n.to_string()).collect(),
            times: series.times.clone(),
            rows: series.rows.iter().map(|r| r[..3].to_vec()).collect(),
        };
        let mut s = fluid_only.clone();
        derive(&mut s, 0.5, 2.0, false);
        assert_eq!(s.column("eta_filaments").unwrap(), vec![0.0, 0.0]);
        assert_eq!(s.column("n1").unwrap(), vec![0.0, 0.0]);
        assert_eq!(s.column("n2").unwrap(), vec![0.0, 0.0]);
        let eta = s.column("eta_stress").unwrap();
        assert!(
            (eta[0] - 1.02).abs() < 1e-15 && (eta[1] - 0.97).abs() < 1e-15,
            "{eta:?}"
        );
        // With filaments whose stress was not recorded: nothing is made up.
        let mut s = fluid_only;
        derive(&mut s, 0.5, 2.0, true);
        for name in ["eta_filaments", "eta_stress", "n1", "n2"] {
            assert!(s.column(name).is_none(), "{name} made from nothing");
        }
        assert!(s.column("eta_wall").is_some());
    }

    #[test]
    fn the_cost_of_a_step_is_split_into_parts_that_add_up() {
        // Records every 10 steps of Δt = 0.01; the window from t = 1 keeps the last two.
        let names = [
            "step",
            "coordinator.step_seconds",
            "coordinator.recording_seconds",
            "timing.fluid.compute_s",
            "fluid.spread_seconds",
            "fluid.interpolate_seconds",
            "timing.filaments.compute_s",
            "filaments.search_seconds",
            "filaments.interaction_force_seconds",
            "timing.fluid.transfer_s",
            "timing.filaments.transfer_s",
        ];
        let series = Series {
            names: names.iter().map(|n| n.to_string()).collect(),
            times: vec![0.1, 1.0, 1.1],
            rows: vec![
                vec![10.0, 9.0, 0.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0],
                vec![100.0, 1.0, 0.5, 0.6, 0.1, 0.05, 0.3, 0.02, 0.01, 0.01, 0.02],
                vec![110.0, 1.2, 0.7, 0.6, 0.1, 0.05, 0.5, 0.02, 0.01, 0.01, 0.02],
            ],
        };
        let c = cost_per_step(&series, 1.0, 0.01);
        let get = |k: &str| c[k].as_f64().unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(get("step"), 1.1));
        assert!(close(get("fluid_navier_stokes"), 0.45));
        assert!(close(get("filament_structure_and_coupling"), 0.37));
        assert!(close(get("transfer"), 0.03));
        assert!(close(get("coordination"), 1.1 - 0.6 - 0.4 - 0.03));
        // 0.2 s of recording over the 10 steps between the two records.
        assert!(close(get("recording"), 0.02));
        assert!(close(get("simulated_time_per_wall_hour"), 36.0 / 1.12));
        // One record in the window (from t = 1.1): no interval to take the recording's rate
        // over, so no recording share, and the rest as before.
        let one = cost_per_step(&series, 1.05, 0.01);
        assert!(one["recording"].is_null(), "{one}");
        assert!(close(one["step"].as_f64().unwrap(), 1.2));
        assert!(close(
            one["simulated_time_per_wall_hour"].as_f64().unwrap(),
            36.0 / 1.2
        ));
        // Two records of the same step (a repeated record): no interval either.
        let mut same = series.clone();
        same.rows[2][0] = 100.0;
        let c = cost_per_step(&same, 1.0, 0.01);
        assert!(c["recording"].is_null(), "{c}");
        assert!(close(
            c["simulated_time_per_wall_hour"].as_f64().unwrap(),
            36.0 / 1.1
        ));
        // Nothing timed: no cost.
        assert!(cost_per_step(&Series::default(), 0.0, 0.01).is_null());
    }

    #[test]
    fn on_shared_cores_the_cost_of_a_step_is_split_by_cpu_time_where_wall_intervals_overlap() {
        // One recorded step of 1 s on a shared core: the fluid computed for 0.5 s of wall
        // time of which it ran 0.25 s; the filaments' publish took 0.4 s of wall time, most of
        // it descheduled while the woken fluid computed, and 0.01 s of CPU.
        let names = [
            "step",
            "coordinator.step_seconds",
            "timing.fluid.compute_s",
            "timing.fluid.compute_cpu_s",
            "timing.fluid.transfer_s",
            "timing.fluid.transfer_cpu_s",
            "timing.filaments.compute_s",
            "timing.filaments.compute_cpu_s",
            "timing.filaments.transfer_s",
            "timing.filaments.transfer_cpu_s",
        ];
        let row = vec![10.0, 1.0, 0.5, 0.25, 0.02, 0.01, 0.3, 0.3, 0.4, 0.01];
        let series = Series {
            names: names.iter().map(|n| n.to_string()).collect(),
            times: vec![1.0],
            rows: vec![row],
        };
        let c = cost_per_step(&series, 0.0, 0.01);
        let get = |k: &str| c[k].as_f64().unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // By the wall times the parts would add up to more than the step (1 − 0.5 − 0.3 −
        // 0.42 < 0); by the publishes' CPU time the rest is the coordination's.
        assert!(close(get("transfer"), 0.02));
        assert!(close(get("transfer_wall"), 0.42));
        assert!(close(get("coordination"), 1.0 - 0.5 - 0.3 - 0.02));
        assert!(close(get("fluid_compute_cpu"), 0.25));
        assert!(close(get("fluid_cpu_per_wall"), 0.5));
        assert!(close(get("filaments_cpu_per_wall"), 1.0));
        // A node that measures no CPU time (it sends 0): its wall times stand in.
        let mut unmeasured = series.clone();
        for k in [7, 9] {
            unmeasured.rows[0][k] = 0.0;
        }
        let c = cost_per_step(&unmeasured, 0.0, 0.01);
        assert!(c["filament_compute_cpu"].is_null(), "{c}");
        assert!(c["filaments_cpu_per_wall"].is_null(), "{c}");
        assert!(close(c["transfer"].as_f64().unwrap(), 0.01 + 0.4));
    }
}
