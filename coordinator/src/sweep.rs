//! `cosim sweep`: the numerics of a campaign, free of processes and files. A campaign is a base
//! scene and a table of cases, each a set of overrides of scene fields; this module builds each
//! case's scene, joins the records of a case that ran in several segments (restarts from its
//! checkpoints), finds where the statistically steady state begins, and turns a case's report
//! into one row of the results table.
//!
//! ```toml
//! base = "../../scenes/suspension-reduced.toml"   # relative to the campaign file
//! checkpoint_every = 1000                          # steps (default 1000)
//! steady = "eta_wall"                              # the series whose transient is cut (default)
//!
//! [set]                                            # overrides of every case, applied first
//! filaments.thickness = "nominal"
//!
//! [[case]]
//! name = "re10-b0p5-phi0p053"                      # also the case's folder and run.name
//! fluid.reynolds = 10.0
//! filaments.bending = 16.3
//! ```
//!
//! An override is a path of scene fields and a value; tables merge field by field, anything
//! else replaces the base's value. The merged scene is validated as a scene file is, so an
//! unknown field or a value out of range is refused naming the case and the field.
//!
//! The steady state is found by MSER-5 (White 1997, Simulation 69, 323; White, Cobb & Spratt
//! 2000): the series is cut into k batches of five records, and the transient is the number d
//! of leading batches that minimises MSER(d) = Σ_{j ≥ d} (Y_j − Ȳ_d)² / (k − d)², the squared
//! standard error of the mean of what remains, over d ≤ k/2. The run has settled when the
//! minimum over every d that keeps at least ten batches lies in the first half too; otherwise
//! the case is marked not steady and averaged over its second half. (Over d up to k − 2 a
//! stationary series would be called unsettled 13–40 % of the time, by the chance smallness of
//! the last two or three batches' MSER.)
//!
//! A campaign may run its cases until they are steady instead of for a fixed time:
//!
//! ```toml
//! [until_steady]
//! window = 91.0        # time the steady part must span at least (e.g. two Jeffery periods)
//! check_every = 20.0   # time between judgements (each a segment of the case's run)
//! ```
//!
//! A case then runs in segments ending at multiples of `check_every` (the first at or past
//! `window`), and after each [`UntilSteady::judge`] decides on the steady column's series: it is
//! steady when (1) MSER-5 finds the transient's end in the first half, (2) what follows spans
//! at least `window`, and (3) it does not drift: the means of the window's two halves, each
//! with the standard error of its five batch means, differ by at most three combined standard
//! errors. Otherwise the case runs on to the next check, and at the latest to its run.steps,
//! where it ends not steady (the row's `ended` says which, and why).

use crate::report::{Recorded, Series};
use interfaces::scene::Scene;
use serde_json::{json, Value};
use std::collections::BTreeSet;

/// Records per MSER batch (MSER-5).
pub const MSER_BATCH: usize = 5;
/// Batches MSER's settling test keeps at least (module docs).
const KEEP: usize = 10;
/// Default steps between a case's checkpoints.
pub const DEFAULT_CHECKPOINT_EVERY: u64 = 1000;

/// A campaign, as read from its file (the base scene's text is read by the caller).
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// The base scene's path as written (relative to the campaign file).
    pub base: String,
    pub checkpoint_every: u64,
    /// The column of the report whose transient is cut (e.g. `eta_wall`).
    pub steady: String,
    /// A folder (relative to the campaign file, e.g. in the repository) where each completed
    /// case's result is kept: its row, report.json, series.csv and scene. A sweep takes a kept
    /// case whose scene is the case's as done, wherever it runs.
    pub committed: Option<String>,
    /// Run each case until it is steady (module docs), at most to its run.steps.
    pub until_steady: Option<UntilSteady>,
    pub cases: Vec<Case>,
}

/// How long a campaign's cases run when they run until steady (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UntilSteady {
    /// The least time the steady part must span.
    pub window: f64,
    /// Time between judgements.
    pub check_every: f64,
}

/// Standard errors the means of a steady window's halves may differ by.
pub const DRIFT_ERRORS: f64 = 3.0;
/// Batch means each half's standard error comes from.
const HALF_BATCHES: usize = 5;

/// What [`UntilSteady::judge`] says of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// MSER-5's truncation (None with too few records).
    pub steady: Option<Steady>,
    /// Whether the series is steady by the rule.
    pub settled: bool,
    /// Why, in words (with the numbers).
    pub why: String,
}

impl UntilSteady {
    fn from_value(v: toml::Value) -> Result<UntilSteady, CampaignError> {
        let toml::Value::Table(mut t) = v else {
            return Err(err(format!(
                "until_steady = {v}: must be a table (window, check_every)"
            )));
        };
        let mut time = |k: &str| match t.remove(k) {
            Some(toml::Value::Float(x)) if x.is_finite() && x > 0.0 => Ok(x),
            Some(toml::Value::Integer(n)) if n > 0 => Ok(n as f64),
            Some(v) => Err(err(format!(
                "until_steady.{k} = {v}: must be a time > 0 (finite)"
            ))),
            None => Err(err(format!("until_steady.{k}: missing (a time > 0)"))),
        };
        let r = UntilSteady {
            window: time("window")?,
            check_every: time("check_every")?,
        };
        if let Some(k) = t.keys().next() {
            return Err(err(format!(
                "until_steady.{k}: unknown field (the fields are window, check_every)"
            )));
        }
        Ok(r)
    }

    /// The rule on the series `values` at `times` (module docs).
    pub fn judge(&self, times: &[f64], values: &[f64]) -> Verdict {
        let not = |steady, why: String| Verdict {
            steady,
            settled: false,
            why,
        };
        let Some(s) = mser(times, values) else {
            return not(None, "too few records to judge".into());
        };
        if !s.detected {
            return not(
                Some(s),
                "the transient is still under way (MSER-5's minimum lies in the second half)"
                    .into(),
            );
        }
        let last = times.last().copied().unwrap_or(s.from);
        let span = last - s.from;
        if span < self.window {
            return not(
                Some(s),
                format!(
                    "its steady part t = {:.4} … {last:.4} spans {span:.4} < the window {}",
                    s.from, self.window
                ),
            );
        }
        let rest: Vec<(f64, f64)> = times[s.from_index..]
            .iter()
            .zip(&values[s.from_index..])
            .filter(|(_, v)| v.is_finite())
            .map(|(t, v)| (*t, *v))
            .collect();
        let half = rest.len() / 2;
        let avg = |p: &[(f64, f64)]| {
            let (t, v): (Vec<f64>, Vec<f64>) = p.iter().copied().unzip();
            crate::report::average(&t, &v, f64::NEG_INFINITY, HALF_BATCHES)
        };
        let (Some(a), Some(b)) = (avg(&rest[..half]), avg(&rest[half..])) else {
            return not(Some(s), "too few records to judge".into());
        };
        let (ea, eb) = (a.stderr.unwrap_or(f64::NAN), b.stderr.unwrap_or(f64::NAN));
        let e = (ea * ea + eb * eb).sqrt();
        let range = format!("t = {:.4} … {last:.4}", s.from);
        // Without an error (NaN) the halves cannot be told apart: not steady.
        let within = (a.mean - b.mean).abs() <= DRIFT_ERRORS * e;
        if !within {
            return not(
                Some(s),
                format!(
                    "it drifts over {range}: its halves' means {:.6} ± {ea:.2e} and \
                     {:.6} ± {eb:.2e} differ by more than {DRIFT_ERRORS} standard errors",
                    a.mean, b.mean
                ),
            );
        }
        Verdict {
            steady: Some(s),
            settled: true,
            why: format!(
                "steady over {range} (span {span:.4} ≥ the window {})",
                self.window
            ),
        }
    }

    /// The step the next segment of a case ends at, after one that ended at `steps` (0 before
    /// the first): the next multiple of `check_every` in time, none before `window`, at most
    /// `max`.
    pub fn next_end(&self, steps: u64, dt: f64, max: u64) -> u64 {
        let now = steps as f64 * dt;
        let first = (self.window / self.check_every).ceil().max(1.0);
        // The multiples of check_every that `now` has reached (to round-off).
        let passed = (now / self.check_every + 1e-9).floor();
        let end = (passed + 1.0).max(first) * self.check_every;
        ((end / dt).round() as u64).max(steps + 1).min(max)
    }
}

/// One case: its name and its overrides (common ones first), as a TOML table of scene fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub name: String,
    pub overrides: toml::Table,
}

/// What a campaign file can be refused for; the message names the field and the case.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct CampaignError(pub String);

fn err(s: impl Into<String>) -> CampaignError {
    CampaignError(s.into())
}

/// A name usable as a folder and as `run.name` (the rule of `run.name`).
fn valid_name(n: &str) -> bool {
    !n.is_empty()
        && n.len() <= 64
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl Campaign {
    pub fn from_toml(text: &str) -> Result<Campaign, CampaignError> {
        let mut t: toml::Table = text.parse().map_err(|e| err(format!("{e}")))?;
        let base = match t.remove("base") {
            Some(toml::Value::String(s)) => s,
            Some(v) => return Err(err(format!("base = {v}: must be the base scene's path"))),
            None => return Err(err("base: missing (the base scene's path)")),
        };
        let checkpoint_every = match t.remove("checkpoint_every") {
            None => DEFAULT_CHECKPOINT_EVERY,
            Some(toml::Value::Integer(n)) if n >= 1 => n as u64,
            Some(v) => return Err(err(format!("checkpoint_every = {v}: must be ≥ 1 step"))),
        };
        let steady = match t.remove("steady") {
            None => "eta_wall".to_string(),
            Some(toml::Value::String(s))
                if crate::report::DERIVED.contains(&s.as_str())
                    || s.starts_with("fluid.")
                    || s.starts_with("filaments.") =>
            {
                s
            }
            Some(v) => {
                return Err(err(format!(
                    "steady = {v}: must name a column of the report: {} or a node's diagnostic \
                     (fluid.NAME, filaments.NAME)",
                    crate::report::DERIVED.join(", ")
                )))
            }
        };
        let committed = match t.remove("committed") {
            None => None,
            Some(toml::Value::String(s)) if !s.is_empty() => Some(s),
            Some(v) => {
                return Err(err(format!(
                    "committed = {v}: must be a folder's path (relative to the campaign file)"
                )))
            }
        };
        let until_steady = t
            .remove("until_steady")
            .map(UntilSteady::from_value)
            .transpose()?;
        let common = match t.remove("set") {
            None => toml::Table::new(),
            Some(toml::Value::Table(s)) => s,
            Some(v) => return Err(err(format!("set = {v}: must be a table of scene fields"))),
        };
        if common.contains_key("name") {
            return Err(err("set.name: a case's name is set in its [[case]]"));
        }
        let list = match t.remove("case") {
            Some(toml::Value::Array(a)) if !a.is_empty() => a,
            _ => return Err(err("case: missing (at least one [[case]] with a name)")),
        };
        if let Some(k) = t.keys().next() {
            return Err(err(format!(
                "{k}: unknown field (the fields are base, checkpoint_every, steady, committed, \
                 until_steady, set, case)"
            )));
        }
        let mut names = BTreeSet::new();
        let mut cases = vec![];
        for (i, c) in list.into_iter().enumerate() {
            let toml::Value::Table(mut own) = c else {
                return Err(err(format!("case[{i}]: must be a table ([[case]])")));
            };
            let name = match own.remove("name") {
                Some(toml::Value::String(s)) if valid_name(&s) => s,
                Some(v) => {
                    return Err(err(format!(
                        "case[{i}].name = {v}: must be 1 to 64 letters, digits, '-' or '_' (it \
                         is the case's folder and run.name)"
                    )))
                }
                None => return Err(err(format!("case[{i}].name: missing"))),
            };
            if !names.insert(name.clone()) {
                return Err(err(format!("case[{i}].name = {name:?}: named twice")));
            }
            let mut overrides = common.clone();
            merge(&mut overrides, own);
            cases.push(Case { name, overrides });
        }
        Ok(Campaign {
            base,
            checkpoint_every,
            steady,
            committed,
            until_steady,
            cases,
        })
    }
}

/// Merge `over` into `into`: tables field by field, anything else replaced.
pub fn merge(into: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// The scene of `case`: the base with the case's overrides, `run.name` the case's name unless
/// an override sets it. Validated as a scene file is.
pub fn case_scene(base: &str, case: &Case) -> Result<(Scene, String), CampaignError> {
    let mut t: toml::Table = base
        .parse()
        .map_err(|e| err(format!("the base scene: {e}")))?;
    let mut named = toml::Table::new();
    let mut run = toml::Table::new();
    run.insert("name".into(), toml::Value::String(case.name.clone()));
    named.insert("run".into(), toml::Value::Table(run));
    merge(&mut t, named);
    merge(&mut t, case.overrides.clone());
    let text = toml::to_string(&t).map_err(|e| err(format!("case {}: {e}", case.name)))?;
    let scene = Scene::from_toml(&text).map_err(|e| err(format!("case {}: {e}", case.name)))?;
    if let Some(why) = crate::limits::refusal(&scene) {
        return Err(err(format!("case {}: {why}", case.name)));
    }
    Ok((scene, text))
}

/// Where the steady state starts in a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steady {
    /// The first record of the window.
    pub from_index: usize,
    /// Its time.
    pub from: f64,
    /// False when MSER's minimum lies in the second half (the run has not settled): the window
    /// is then the second half.
    pub detected: bool,
}

/// MSER-5 truncation of `values` (module docs). None with fewer than two batches of finite
/// values.
pub fn mser(times: &[f64], values: &[f64]) -> Option<Steady> {
    let finite: Vec<usize> = (0..values.len())
        .filter(|&i| values[i].is_finite())
        .collect();
    let k = finite.len() / MSER_BATCH;
    if k < 2 {
        return None;
    }
    let batch: Vec<f64> = (0..k)
        .map(|j| {
            finite[j * MSER_BATCH..(j + 1) * MSER_BATCH]
                .iter()
                .map(|&i| values[i])
                .sum::<f64>()
                / MSER_BATCH as f64
        })
        .collect();
    let stat: Vec<f64> = (0..k)
        .map(|d| {
            let rest = &batch[d..];
            let n = rest.len() as f64;
            let m = rest.iter().sum::<f64>() / n;
            rest.iter().map(|y| (y - m) * (y - m)).sum::<f64>() / (n * n)
        })
        .collect();
    let argmin = |last: usize| (0..=last).fold(0, |b, d| if stat[d] < stat[b] { d } else { b });
    // Settled when MSER's minimum over every d that keeps KEEP batches lies in the first half
    // (the last few batches alone are too few to judge: their MSER is often small by chance).
    let keep = KEEP.min(k / 2).max(2);
    let detected = argmin(k - keep) <= k / 2;
    let d = if detected { argmin(k / 2) } else { k / 2 };
    let from_index = finite[d * MSER_BATCH];
    Some(Steady {
        from_index,
        from: times[from_index],
        detected,
    })
}

/// Names of the columns that measure the machine or the work done, not the simulation: the
/// timers, and the pair list's rebuilds, which each segment counts from its own start (the
/// list is sorted canonically, so when it was built does not change the forces). They differ
/// between a run and its restart.
fn is_timing(name: &str) -> bool {
    name.starts_with("timing.")
        || name.starts_with("coordinator.")
        || name.ends_with("_seconds")
        || name == "filaments.pair_list_rebuilds"
}

/// Columns that count from the start of each segment (cumulative): joined, a segment's values
/// continue from its parent's last record at or before the restart (the count between that
/// record and the restart is not recorded).
const CUMULATIVE: [&str; 2] = [
    "coordinator.recording_seconds",
    "filaments.pair_list_rebuilds",
];

/// How the records of a case's segments were joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Joined {
    /// Records that two segments both hold (a segment re-runs the steps after the checkpoint
    /// the next one starts from, up to where it stopped).
    pub overlapping: usize,
    /// Of those, the ones whose simulation values differ in any bit (0 for a bitwise restart).
    pub differing: usize,
}

/// Join the records of consecutive segments of a run of step `dt`; `restarts[i]` is the time
/// at which segment i + 1 starts (its checkpoint's step × Δt). Each segment's records after
/// the next one's start are dropped, after they are compared with the next one's records of
/// the same times; the cumulative columns of a segment are carried on from its parent's.
/// Err when a segment records other diagnostics, or when a parent's records stop short of the
/// restart by more than a record interval (a gap in the series).
pub fn join(
    segments: Vec<Recorded>,
    restarts: &[f64],
    dt: f64,
) -> Result<(Recorded, Joined), String> {
    assert_eq!(
        restarts.len() + 1,
        segments.len(),
        "join: one restart time between consecutive segments"
    );
    let mut joined = Joined::default();
    let mut it = segments.into_iter();
    let mut out = it.next().ok_or("no segment")?;
    for (mut next, &t) in it.zip(restarts) {
        if next.series.times.is_empty() {
            continue;
        }
        if out.series.times.is_empty() {
            out.series.names = next.series.names.clone();
        } else if next.series.names != out.series.names {
            return Err(format!(
                "the segment starting at t = {t} records other diagnostics than the one before"
            ));
        }
        // The parent's records up to the restart, and the interval between records.
        let keep = out.series.times.partition_point(|&x| x <= t + 0.5 * dt);
        let step = out.scene.record.interval as f64 * dt;
        if let Some(&last) = out.series.times[..keep].last() {
            if t - last > step + 0.5 * dt {
                return Err(format!(
                    "the records before the restart at t = {t} end at t = {last}: a gap"
                ));
            }
        }
        let simulated: Vec<usize> = (0..out.series.names.len())
            .filter(|&k| !is_timing(&out.series.names[k]))
            .collect();
        for (i, time) in out.series.times[keep..].iter().enumerate() {
            if let Some(j) = next.series.times.iter().position(|x| x == time) {
                joined.overlapping += 1;
                let (a, b) = (&out.series.rows[keep + i], &next.series.rows[j]);
                if simulated.iter().any(|&k| a[k].to_bits() != b[k].to_bits()) {
                    joined.differing += 1;
                }
            }
        }
        if keep > 0 {
            for name in CUMULATIVE {
                if let Some(k) = out.series.names.iter().position(|n| n == name) {
                    let base = out.series.rows[keep - 1][k];
                    for r in next.series.rows.iter_mut() {
                        r[k] += base;
                    }
                }
            }
        }
        out.series.times.truncate(keep);
        out.series.rows.truncate(keep);
        let from = next.series.times.partition_point(|&x| x <= t + 0.5 * dt);
        out.series
            .times
            .extend_from_slice(&next.series.times[from..]);
        out.series.rows.extend_from_slice(&next.series.rows[from..]);
        out.coupling.retain(|c| c.0 <= t + 0.5 * dt);
        out.coupling
            .extend(next.coupling.iter().filter(|c| c.0 > t + 0.5 * dt));
        if next.last_fluid.is_some() {
            out.last_fluid = next.last_fluid;
        }
        if !next.last_shapes.is_empty() {
            out.last_shapes = next.last_shapes;
        }
        out.complete = out.complete && next.complete;
    }
    Ok((out, joined))
}

/// B̃ = (π/4) (d/L)² Re B, the paper's bending rigidity over the viscous stress (its eq.
/// gammadgamma, with r_p = d/L); None without a fluid, a diameter or filaments.
pub fn bending_tilde(scene: &Scene) -> Option<f64> {
    let f = scene.filaments.as_ref()?;
    let re = scene.fluid.as_ref()?.reynolds;
    let rp = f.diameter? / f.length;
    Some(std::f64::consts::FRAC_PI_4 * rp * rp * re * f.bending)
}

/// The columns of every row, in order: the case, what it ran, then each average's mean and
/// standard error, the shares of the stress, the cost.
pub const COLUMNS: [&str; 44] = [
    "case",
    "status",
    "reynolds",
    "bending",
    "bending_tilde",
    "volume_fraction",
    "implementation",
    "dt",
    "steps",
    "t_end",
    "steady",
    "ended",
    "window_from",
    "window_to",
    "eta_wall",
    "eta_wall_err",
    "eta_stress",
    "eta_stress_err",
    "eta_filaments",
    "eta_filaments_err",
    "eta_reynolds",
    "eta_reynolds_err",
    "eta_particle",
    "eta_particle_err",
    "n1",
    "n1_err",
    "n2",
    "n2_err",
    "viscous_share",
    "filament_share",
    "particle_share",
    "reynolds_share",
    "end_to_end",
    "end_to_end_err",
    "bending_energy",
    "bending_energy_err",
    "orientation_deg",
    "orientation_deg_err",
    "mean_iterations",
    "segments",
    "resume_overlap_records",
    "resume_overlap_differing",
    "wall_seconds",
    "simulated_time_per_wall_hour",
];

/// What a case ran, besides its report: for its row.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseRun {
    pub name: String,
    pub status: String,
    pub segments: usize,
    pub joined: Joined,
    /// Wall seconds of all segments together.
    pub wall_seconds: f64,
    pub steps: u64,
    /// How a case run until steady ended (the rule's verdict), None for a fixed run.
    pub ended: Option<String>,
}

/// The row of a case (keys of [`COLUMNS`]), from its scene, what it ran, the report of its
/// joined records (`crate::report::write`'s value) and its steady state; `filaments` is the
/// number of filaments (for the bending energy per filament).
pub fn row(
    scene: &Scene,
    run: &CaseRun,
    report: Option<&Value>,
    steady: Option<Steady>,
    filaments: usize,
) -> serde_json::Map<String, Value> {
    let mut r = serde_json::Map::new();
    let f = scene.filaments.as_ref();
    r.insert("case".into(), json!(run.name));
    r.insert("status".into(), json!(run.status));
    r.insert(
        "reynolds".into(),
        json!(scene.fluid.as_ref().map(|f| f.reynolds)),
    );
    r.insert("bending".into(), json!(f.map(|f| f.bending)));
    r.insert("bending_tilde".into(), json!(bending_tilde(scene)));
    r.insert(
        "volume_fraction".into(),
        json!(f
            .and_then(|f| f.suspension.as_ref())
            .map(|s| s.volume_fraction)),
    );
    r.insert(
        "implementation".into(),
        json!(f.map(|f| match &f.command {
            Some(c) => c.join(" "),
            None => f.implementation.name().to_string(),
        })),
    );
    r.insert("dt".into(), json!(scene.run.dt));
    r.insert("steps".into(), json!(run.steps));
    r.insert("t_end".into(), json!(run.steps as f64 * scene.run.dt));
    r.insert("steady".into(), json!(steady.map(|s| s.detected)));
    r.insert("ended".into(), json!(run.ended));
    r.insert("segments".into(), json!(run.segments));
    r.insert(
        "resume_overlap_records".into(),
        json!(run.joined.overlapping),
    );
    r.insert(
        "resume_overlap_differing".into(),
        json!(run.joined.differing),
    );
    r.insert("wall_seconds".into(), json!(run.wall_seconds));
    if let Some(rep) = report {
        r.insert("window_from".into(), rep["window"]["from"].clone());
        r.insert("window_to".into(), rep["window"]["to"].clone());
        let av = &rep["averages"];
        let put = |r: &mut serde_json::Map<String, Value>, col: &str, key: &str, scale: f64| {
            let a = &av[key];
            r.insert(col.into(), json!(a["mean"].as_f64().map(|m| m * scale)));
            r.insert(
                format!("{col}_err"),
                json!(a["stderr"].as_f64().map(|e| e * scale)),
            );
        };
        for k in crate::report::DERIVED {
            put(&mut r, k, k, 1.0);
        }
        put(&mut r, "end_to_end", "filaments.mean_end_to_end", 1.0);
        put(
            &mut r,
            "orientation_deg",
            "filaments.mean_orientation_deg",
            1.0,
        );
        // Ẽ_b = (B̃/n) Σ ∫ |X_s̃s̃|² ds̃ in lengths of L: ∫ |X_ss|² ds carries 1/L.
        let length = f.map_or(1.0, |f| f.length);
        let eb = bending_tilde(scene).map_or(f64::NAN, |b| b * length / filaments.max(1) as f64);
        put(&mut r, "bending_energy", "filaments.curvature_integral", eb);
        let b = &rep["viscosity_balance"];
        for k in [
            "viscous_share",
            "filament_share",
            "particle_share",
            "reynolds_share",
        ] {
            r.insert(k.into(), b[k].clone());
        }
        let c = &rep["coupling"]["window"];
        r.insert("mean_iterations".into(), c["mean_iterations"].clone());
        r.insert(
            "simulated_time_per_wall_hour".into(),
            rep["cost_per_step"]["simulated_time_per_wall_hour"].clone(),
        );
    }
    for c in COLUMNS {
        r.entry(c.to_string()).or_insert(Value::Null);
    }
    r
}

/// The results table as CSV: [`COLUMNS`], one line per row; absent values are empty, also
/// the columns a row kept by an earlier build does not have.
pub fn csv(rows: &[serde_json::Map<String, Value>]) -> String {
    let mut s = COLUMNS.join(",") + "\n";
    for r in rows {
        let cells: Vec<String> = COLUMNS
            .iter()
            .map(|c| match r.get(*c).unwrap_or(&Value::Null) {
                Value::Null => String::new(),
                Value::String(t) => {
                    if t.contains([',', '"', '\n']) {
                        format!("\"{}\"", t.replace('"', "\"\""))
                    } else {
                        t.clone()
                    }
                }
                v => v.to_string(),
            })
            .collect();
        s += &cells.join(",");
        s += "\n";
    }
    s
}

/// Where the steady state of column `name` of `recorded` starts (the derived columns of
/// `crate::report::derive` included): Err when the column is not recorded.
pub fn steady_of(recorded: &Recorded, name: &str) -> Result<Option<Steady>, String> {
    let (times, v) = steady_series(recorded, name)?;
    Ok(mser(&times, &v))
}

/// The times and values of column `name` of `recorded` (derived columns included): Err when
/// the column is not recorded.
pub fn steady_series(recorded: &Recorded, name: &str) -> Result<(Vec<f64>, Vec<f64>), String> {
    let fluid = recorded
        .scene
        .fluid
        .as_ref()
        .ok_or("the scene has no fluid: no rheology")?;
    let mut series: Series = recorded.series.clone();
    crate::report::derive(
        &mut series,
        fluid.reynolds,
        fluid.shear_rate,
        recorded.scene.filaments.is_some(),
    );
    let v = series
        .column(name)
        .ok_or_else(|| format!("steady = {name:?}: no such column in the record"))?;
    Ok((series.times, v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::Series;

    const BASE: &str = r#"
[run]
name = "base"
steps = 10
dt = 0.01

[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
shear_rate = 1.0

[filaments]
model = "neutrally-buoyant"
nodes = 9
length = 1.0
bending = 1629.7
diameter = 0.0625

[[filaments.placement]]
start = [0.5, 0.65, 1.0]
direction = [1.0, 0.0, 0.0]

[record]
interval = 1
"#;

    #[test]
    fn a_case_overrides_scene_fields_after_the_common_ones_and_is_named_after_itself() {
        let c = Campaign::from_toml(
            r#"
base = "b.toml"
[set]
fluid.reynolds = 10.0
run.dt = 0.002
[[case]]
name = "one"
[[case]]
name = "two"
fluid.reynolds = 1.0
filaments.bending = 6.52
"#,
        )
        .unwrap();
        assert_eq!(c.checkpoint_every, DEFAULT_CHECKPOINT_EVERY);
        assert_eq!(c.steady, "eta_wall");
        let (one, _) = case_scene(BASE, &c.cases[0]).unwrap();
        let (two, _) = case_scene(BASE, &c.cases[1]).unwrap();
        assert_eq!(one.run.name, "one");
        assert_eq!(one.fluid.as_ref().unwrap().reynolds, 10.0);
        assert_eq!(one.run.dt, 0.002);
        assert_eq!(one.filaments.as_ref().unwrap().bending, 1629.7);
        assert_eq!(two.run.name, "two");
        assert_eq!(two.fluid.as_ref().unwrap().reynolds, 1.0);
        assert_eq!(two.run.dt, 0.002);
        assert_eq!(two.filaments.as_ref().unwrap().bending, 6.52);
        // Untouched fields stay the base's.
        assert_eq!(two.fluid.as_ref().unwrap().cells, [16, 16, 16]);
        assert_eq!(two.run.steps, 10);
    }

    #[test]
    fn bad_campaigns_are_refused_naming_the_field_and_the_case() {
        let refused = |text: &str, says: &[&str]| {
            let e = Campaign::from_toml(text)
                .and_then(|c| {
                    c.cases
                        .iter()
                        .try_for_each(|k| case_scene(BASE, k).map(|_| ()))
                })
                .unwrap_err()
                .0;
            for s in says {
                assert!(e.contains(s), "{e:?} should name {s:?}");
            }
        };
        refused("[[case]]\nname = \"a\"", &["base"]);
        refused("base = \"b\"", &["case"]);
        refused(
            "base = \"b\"\ncheckpoint_every = 0\n[[case]]\nname = \"a\"",
            &["checkpoint_every"],
        );
        refused(
            "base = \"b\"\nwhat = 1\n[[case]]\nname = \"a\"",
            &["what", "unknown"],
        );
        refused(
            "base = \"b\"\nsteady = \"eta_wal\"\n[[case]]\nname = \"a\"",
            &["steady", "eta_wal"],
        );
        refused("base = \"b\"\n[[case]]\nname = \"a b\"", &["case[0].name"]);
        refused(
            "base = \"b\"\n[[case]]\nname = \"a\"\n[[case]]\nname = \"a\"",
            &["case[1].name", "twice"],
        );
        refused(
            "base = \"b\"\n[[case]]\nfluid.reynolds = 1.0",
            &["case[0].name", "missing"],
        );
        refused(
            "base = \"b\"\n[[case]]\nname = \"a\"\n[[case]]\nname = \"neg\"\nfluid.reynolds = -1.0",
            &["case neg", "fluid.reynolds"],
        );
        refused(
            "base = \"b\"\n[[case]]\nname = \"typo\"\nfluid.reynold = 1.0",
            &["case typo", "reynold"],
        );
    }

    /// A deterministic uniform in [-1/2, 1/2).
    fn noise(n: usize) -> Vec<f64> {
        noise_seeded(n, 0x2545_f491_4f6c_dd1d)
    }

    fn noise_seeded(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    #[test]
    fn mser_cuts_a_decaying_transient_and_keeps_a_stationary_series() {
        let n = 1000;
        let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
        let e = noise(n);
        // An exponential transient of time scale 5 (50 records) over noise of rms 0.029: its
        // bias falls under the noise after about ln(0.5/0.029) τ ≈ 14 (140 records).
        let tau = 5.0;
        let y: Vec<f64> = times
            .iter()
            .zip(&e)
            .map(|(t, e)| 1.0 + 0.5 * (-t / tau).exp() + 0.1 * e)
            .collect();
        let s = mser(&times, &y).unwrap();
        assert!(s.detected);
        assert!(
            (tau..=6.0 * tau).contains(&s.from),
            "the window starts at t = {}",
            s.from
        );
        let w = &y[s.from_index..];
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        // Within 4 standard errors of the steady value 1 (white noise of variance 0.01/12).
        let se = (0.01 / 12.0 / w.len() as f64).sqrt();
        assert!((mean - 1.0).abs() < 4.0 * se, "{mean} ± {se}");
        // Without a transient little is cut, and a stationary series is called settled: in 40
        // realisations of 80 batches (at most one false alarm; with the minimum taken over
        // the last batches too, about one in six is called unsettled).
        let flat: Vec<f64> = e.iter().map(|e| 1.0 + 0.1 * e).collect();
        let s = mser(&times, &flat).unwrap();
        assert!(s.detected && s.from_index < n / 4, "{s:?}");
        let unsettled = (0..40u64)
            .filter(|k| {
                let y = noise_seeded(400, 0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(k + 1));
                !mser(&times[..400], &y).unwrap().detected
            })
            .count();
        assert!(
            unsettled <= 1,
            "{unsettled} of 40 stationary series called unsettled"
        );
    }

    #[test]
    fn mser_says_a_series_that_never_settles_is_not_steady() {
        let n = 400;
        let times: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let ramp: Vec<f64> = times.iter().map(|t| 1.0 + 1e-3 * t).collect();
        let s = mser(&times, &ramp).unwrap();
        assert!(!s.detected);
        // The second half is averaged.
        assert_eq!(s.from_index, n / 2);
        assert_eq!(mser(&times[..9], &ramp[..9]), None);
    }

    const RULE: UntilSteady = UntilSteady {
        window: 91.0,
        check_every: 20.0,
    };

    /// Records every 0.2 time units to `end`, of `f(t)` plus uniform noise of rms 0.029.
    fn series(end: f64, seed: u64, f: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let n = (end / 0.2).round() as usize;
        let times: Vec<f64> = (1..=n).map(|i| i as f64 * 0.2).collect();
        let e = noise_seeded(n, seed);
        let y = times.iter().zip(&e).map(|(t, e)| f(*t) + 0.1 * e).collect();
        (times, y)
    }

    #[test]
    fn until_steady_is_read_and_its_bad_values_refused_by_name() {
        let c = Campaign::from_toml(
            "base = \"b\"\n[until_steady]\nwindow = 91.0\ncheck_every = 20\n[[case]]\nname = \"a\"",
        )
        .unwrap();
        assert_eq!(c.until_steady, Some(RULE));
        assert_eq!(
            Campaign::from_toml("base = \"b\"\n[[case]]\nname = \"a\"")
                .unwrap()
                .until_steady,
            None
        );
        for (body, names) in [
            (
                "window = 0.0\ncheck_every = 20.0",
                "until_steady.window = 0.0",
            ),
            (
                "window = -1\ncheck_every = 20.0",
                "until_steady.window = -1",
            ),
            ("window = 0\ncheck_every = 20.0", "until_steady.window = 0"),
            (
                "window = nan\ncheck_every = 20.0",
                "until_steady.window = nan",
            ),
            ("window = 91.0", "until_steady.check_every: missing"),
            (
                "window = 91.0\ncheck_every = \"20\"",
                "until_steady.check_every",
            ),
            (
                "window = 91.0\ncheck_every = 20.0\nmax = 400.0",
                "until_steady.max",
            ),
        ] {
            let e = Campaign::from_toml(&format!(
                "base = \"b\"\n[until_steady]\n{body}\n[[case]]\nname = \"a\""
            ))
            .unwrap_err()
            .0;
            assert!(e.contains(names), "{e:?} should name {names:?}");
        }
        let e = Campaign::from_toml("base = \"b\"\ncommitted = \"\"\n[[case]]\nname = \"a\"")
            .unwrap_err()
            .0;
        assert!(e.contains("committed = \"\""), "{e}");
        let c = Campaign::from_toml("base = \"b\"\ncommitted = \"cases\"\n[[case]]\nname = \"a\"");
        assert_eq!(c.unwrap().committed.as_deref(), Some("cases"));
        let e = Campaign::from_toml("base = \"b\"\nuntil_steady = 3\n[[case]]\nname = \"a\"")
            .unwrap_err()
            .0;
        assert!(e.contains("until_steady = 3"), "{e}");
    }

    #[test]
    fn a_settled_series_is_steady_once_its_steady_part_spans_the_window() {
        // A decaying transient (time scale 5) over noise, to t = 200: steady from t ≈ 5 … 30.
        let decay = |t: f64| 1.0 + 0.5 * (-t / 5.0).exp();
        let (t, y) = series(200.0, 7, decay);
        let v = RULE.judge(&t, &y);
        assert!(v.settled, "{v:?}");
        let from = v.steady.unwrap().from;
        assert!((5.0..=30.0).contains(&from), "{v:?}");
        assert!(v.why.contains("steady over"), "{}", v.why);
        // The same to t = 80: its steady part cannot span 91 yet.
        let n = t.iter().filter(|&&x| x <= 80.0).count();
        let v = RULE.judge(&t[..n], &y[..n]);
        assert!(!v.settled && v.why.contains("spans"), "{v:?}");
        // A collective oscillation (the Jeffery period of L/d 7.1, 45.5) around a steady mean,
        // its amplitude the noise's: over more than two periods it is steady.
        let jeffery = 2.0 * std::f64::consts::PI * (7.1 + 1.0 / 7.1);
        let (t, y) = series(250.0, 11, |t| {
            decay(t) + 0.03 * (2.0 * std::f64::consts::PI * t / jeffery).sin()
        });
        let v = RULE.judge(&t, &y);
        assert!(v.settled, "{v:?}");
        assert_eq!(RULE.judge(&t[..9], &y[..9]).why, "too few records to judge");
    }

    #[test]
    fn a_drifting_series_or_one_still_in_its_transient_is_not_steady() {
        // A drift of 0.02 per 100 time units: under the noise over a batch, but ten combined
        // standard errors of the halves' means (≈ 1.8e-3) over the series.
        let (t, y) = series(300.0, 5, |t| 1.0 + 2e-4 * t);
        let v = RULE.judge(&t, &y);
        assert!(!v.settled, "{v:?}");
        // A level that shifts by 0.02 (0.7 of the noise's rms) half way: MSER-5 alone calls it
        // settled from the start (cutting nothing leaves the most records), the halves' means
        // tell (13 combined standard errors apart).
        let (t, y) = series(300.0, 9, |t| if t < 150.0 { 1.0 } else { 1.02 });
        assert!(mser(&t, &y).unwrap().detected);
        let v = RULE.judge(&t, &y);
        assert!(!v.settled && v.why.contains("drifts"), "{v:?}");
        // A transient (time scale 60) that has not decayed.
        let (t, y) = series(300.0, 13, |t| 1.0 + 0.5 * (-t / 60.0).exp());
        assert!(!RULE.judge(&t, &y).settled);
        // Stationary noise is not called drifting: at most three false alarms in 40
        // realisations (the halves' means differ by more than 3 standard errors of five batch
        // means each, a t with 8 degrees of freedom, with probability 1.7 %; MSER-5's own
        // false alarms come on top).
        let alarms = (0..40u64)
            .filter(|k| {
                let (t, y) = series(200.0, 0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(k + 1), |_| {
                    1.0
                });
                !RULE.judge(&t, &y).settled
            })
            .count();
        assert!(
            alarms <= 3,
            "{alarms} of 40 stationary series called unsteady"
        );
    }

    #[test]
    fn segments_end_at_multiples_of_check_every_none_before_the_window_at_most_run_steps() {
        let dt = 2e-3;
        let max = 200_000; // t = 400
                           // The first at t = 100, the first multiple of 20 at or past the window 91.
        assert_eq!(RULE.next_end(0, dt, max), 50_000);
        assert_eq!(RULE.next_end(50_000, dt, max), 60_000);
        // From between two multiples (t = 102) to the next one.
        assert_eq!(RULE.next_end(51_000, dt, max), 60_000);
        assert_eq!(RULE.next_end(190_000, dt, max), max);
        assert_eq!(RULE.next_end(199_000, dt, max), max);
        // The nominal rule's window of two Jeffery periods of L/d 16 (201.9): t = 220.
        let nominal = UntilSteady {
            window: 201.9,
            check_every: 20.0,
        };
        assert_eq!(nominal.next_end(0, 8e-3, 50_000), 27_500);
        // A max short of the window: the run ends at it.
        assert_eq!(nominal.next_end(0, 8e-3, 10_000), 10_000);
    }

    fn recorded(times: &[f64], value: impl Fn(f64) -> f64, wall: f64) -> Recorded {
        Recorded {
            scene: Scene::from_toml(BASE).unwrap(),
            series: Series {
                names: vec![
                    "fluid.wall_shear_top".into(),
                    "timing.fluid.wait_s".into(),
                    "filaments.pair_list_rebuilds".into(),
                ],
                times: times.to_vec(),
                rows: times.iter().map(|&t| vec![value(t), wall, wall]).collect(),
            },
            last_shapes: vec![],
            last_fluid: None,
            complete: true,
            coupling: times.iter().map(|&t| (t, 1, 0.0, true)).collect(),
        }
    }

    #[test]
    fn a_column_series_is_read_from_the_record_and_its_steady_state_is_mser_5s() {
        let times: Vec<f64> = (0..400).map(|i| i as f64 * 0.5).collect();
        let f = |t: f64| 1.0 + 0.5 * (-t / 5.0).exp() + 0.01 * (7.0 * t).sin();
        let r = recorded(&times, f, 3.0);
        let (t, v) = steady_series(&r, "fluid.wall_shear_top").unwrap();
        assert_eq!(t, times);
        assert_eq!(v, times.iter().map(|&t| f(t)).collect::<Vec<_>>());
        let s = steady_of(&r, "fluid.wall_shear_top").unwrap().unwrap();
        assert_eq!(Some(s), mser(&times, &v));
        assert!(s.from > 5.0, "{s:?}");
        let e = steady_series(&r, "no_such").unwrap_err();
        assert!(e.contains("\"no_such\""), "{e}");
    }

    #[test]
    fn a_steady_part_spanning_exactly_the_window_is_steady() {
        let decay = |t: f64| 1.0 + 0.5 * (-t / 5.0).exp();
        let (t, y) = series(200.0, 7, decay);
        let from = RULE.judge(&t, &y).steady.unwrap().from;
        let exact = UntilSteady {
            window: t[t.len() - 1] - from,
            check_every: 20.0,
        };
        let v = exact.judge(&t, &y);
        assert!(v.settled, "{v:?}");
    }

    #[test]
    fn a_segment_always_ends_after_the_step_it_starts_from() {
        // Δt 0.3 does not divide check_every 1: the next multiple (t = 1) rounds to step 3,
        // where the segment starts; it ends one step later rather than not at all.
        let r = UntilSteady {
            window: 0.5,
            check_every: 1.0,
        };
        assert_eq!(r.next_end(3, 0.3, 100), 4);
    }

    #[test]
    fn segments_join_at_their_restarts_and_their_overlap_is_compared_bit_for_bit() {
        let t = |a: usize, b: usize| (a..b).map(|i| i as f64 * 0.5).collect::<Vec<_>>();
        // Segment 0 ran to t = 6 and was stopped; segment 1 restarted from its checkpoint at
        // t = 4, with the same values (another machine time, its own count of rebuilds).
        let f = |t: f64| t * t;
        let (j, o) = join(
            vec![recorded(&t(0, 13), f, 1.0), recorded(&t(8, 20), f, 2.0)],
            &[4.0],
            0.5,
        )
        .unwrap();
        assert_eq!(j.series.times, t(0, 20));
        assert_eq!(
            o,
            Joined {
                overlapping: 4,
                differing: 0
            }
        );
        assert_eq!(j.coupling.len(), 20);
        let wall: Vec<f64> = j.series.rows.iter().map(|r| r[1]).collect();
        assert_eq!(wall[..9], [1.0; 9]);
        assert_eq!(wall[9..], [2.0; 11]);
        // The rebuilds count on from the parent's 1 at the restart.
        let rebuilds: Vec<f64> = j.series.rows.iter().map(|r| r[2]).collect();
        assert_eq!(rebuilds[..9], [1.0; 9]);
        assert_eq!(rebuilds[9..], [3.0; 11]);
        // A parent whose records stop well before the restart leaves a gap: refused.
        assert!(join(
            vec![recorded(&t(0, 5), f, 1.0), recorded(&t(8, 20), f, 2.0)],
            &[4.0],
            0.5
        )
        .is_err());
        // A restart that does not repeat the run is caught.
        let g = |t: f64| t * t * (1.0 + f64::EPSILON);
        let (_, o) = join(
            vec![recorded(&t(0, 13), f, 1.0), recorded(&t(8, 20), g, 2.0)],
            &[4.0],
            0.5,
        )
        .unwrap();
        assert_eq!(
            o,
            Joined {
                overlapping: 4,
                differing: 4
            }
        );
    }

    #[test]
    fn the_bending_rigidity_over_the_viscous_stress_is_the_papers() {
        // B̃ = π/4 r_p² Re B with r_p = 1/16: B 1629.7 at Re 0.1 and 6.52 at Re 1 are the
        // paper's B̃ 0.5 and 0.02 (scenes/suspension-reduced.toml, validation/rigid-suspension).
        let mut s = Scene::from_toml(BASE).unwrap();
        assert!((bending_tilde(&s).unwrap() - 0.5).abs() < 1e-4);
        s.fluid.as_mut().unwrap().reynolds = 1.0;
        s.filaments.as_mut().unwrap().bending = 6.52;
        assert!((bending_tilde(&s).unwrap() - 0.02).abs() < 1e-4);
    }

    /// A case that ran 3 steps in one segment of 1.5 s, without a report.
    fn three_steps(name: &str, status: &str) -> CaseRun {
        CaseRun {
            name: name.into(),
            status: status.into(),
            segments: 1,
            joined: Joined::default(),
            wall_seconds: 1.5,
            steps: 3,
            ended: None,
        }
    }

    #[test]
    fn the_results_table_has_every_column_and_quotes_what_needs_it() {
        let s = Scene::from_toml(BASE).unwrap();
        let r = row(
            &s,
            &three_steps("a", "failed: fluid at step 3: x, y"),
            None,
            None,
            1,
        );
        assert_eq!(r.len(), COLUMNS.len());
        let text = csv(&[r]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], COLUMNS.join(","));
        assert!(lines[1].starts_with("a,\"failed: fluid at step 3: x, y\",0.1,1629.7,"));
    }

    #[test]
    fn a_row_kept_by_an_earlier_build_without_some_columns_gets_them_empty() {
        // A committed row.json from before a column existed: its line has every column, the
        // missing ones empty, and the others where they were.
        let s = Scene::from_toml(BASE).unwrap();
        let mut r = row(&s, &three_steps("old", "completed"), None, None, 1);
        let dropped = ["eta_particle", "eta_particle_err", "particle_share"];
        for c in dropped {
            r.remove(c);
        }
        r.insert("eta_wall".into(), json!(2.5));
        let text = csv(&[r]);
        let lines: Vec<&str> = text.lines().collect();
        let cells: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(cells.len(), COLUMNS.len(), "{}", lines[1]);
        let at = |name: &str| cells[COLUMNS.iter().position(|c| *c == name).unwrap()];
        assert_eq!(at("eta_wall"), "2.5");
        for c in dropped {
            assert_eq!(at(c), "", "{c}");
        }
    }
}
