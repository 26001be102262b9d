//! `cosim sweep CAMPAIGN.toml --out DIR`: run every case of a campaign ([`crate::sweep`]) as its
//! own `cosim run` process, several at once where each uses one core, each checkpointed, and
//! collect the results table. Run again on the same DIR, it resumes every unfinished case from
//! its last checkpoint (bit for bit: the records the resumed segment repeats are compared with
//! the ones it replaces, and the count of differing ones is in the table). A failed case is
//! reported and the others go on; it is not run again unless `--retry-failed`. A case whose
//! scene gained steps (run.steps raised in the campaign, nothing else) is extended from its last
//! checkpoint, which a completed case keeps for this.
//!
//! `--case NAME` runs one case alone, as a task of a batch job array does: sweeps of single
//! cases share DIR (a shared lock on DIR, each its case's folder alone) and leave the tables
//! to `--collect`, which starts no case, or to a sweep of the whole campaign, which holds DIR
//! alone. `--scheduler slurm` submits the cases not yet completed as a SLURM job array of such
//! tasks and a `--collect` job after it (DIR/slurm.jobs/: the two scripts, the tasks' logs
//! and submitted.json, each submission's jobs and cases), refused while an earlier
//! submission's jobs are queued or running.
//!
//! ```text
//!   DIR/campaign.toml           the campaign as last run
//!   DIR/results.csv, .json      one row per case (crate::sweep::COLUMNS), rewritten as cases end
//!   DIR/progress.json           each case's state, step and rate, rewritten while it runs
//!   DIR/<case>/scene.toml       the case's scene
//!   DIR/<case>/segments.json    its segments: folder, first step, the segment it restarted from
//!   DIR/<case>/seg-<k>/         a `cosim run` folder (run.mcap, summary.json, checkpoints)
//!   DIR/<case>/seg-<k>.log      that run's output
//!   DIR/<case>/report/          `cosim report` of the joined records, window from the steady state
//!   DIR/slurm.jobs/             array.sh, collect.sh, submitted.json, the jobs' logs (--scheduler)
//! ```

use super::exit;
use crate::report::Recorded;
use crate::sweep::{self, Campaign, CaseRun, Joined};
use interfaces::scene::Scene;
use serde_json::{json, Value};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    pub campaign: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// Cases run at once (default: the cores over the threads a case uses).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub jobs: Option<u64>,
    /// Run again the cases whose last run failed (from their last checkpoint).
    #[arg(long)]
    pub retry_failed: bool,
    /// Seconds between progress lines (0: none).
    #[arg(long, default_value_t = 30.0)]
    pub progress_every: f64,
    /// Run this one case of the campaign (by name), as one task of a batch job array does.
    /// Several such sweeps may share DIR, each in its own case's folder; the campaign's tables
    /// are left to `--collect` (or a sweep of the whole campaign).
    #[arg(long, conflicts_with_all = ["collect", "scheduler"])]
    pub case: Option<String>,
    /// Start no case: judge and analyse the completed ones, rewrite the tables and name the
    /// cases that remain.
    #[arg(long, conflicts_with = "scheduler")]
    pub collect: bool,
    /// Submit the cases not yet completed to a batch scheduler instead of running them here:
    /// a job array of one task a case (each `--case`), and a job after it that writes the
    /// tables (`--collect`). `--jobs` caps the tasks that run at once.
    #[arg(long, value_enum)]
    pub scheduler: Option<BatchScheduler>,
    /// An option passed to sbatch as it is, for both jobs (repeatable), e.g.
    /// `--sbatch=--time=48:00:00 --sbatch=--partition=long`.
    #[arg(long = "sbatch", allow_hyphen_values = true, requires = "scheduler")]
    pub sbatch: Vec<String>,
}

/// The batch schedulers `--scheduler` submits to.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchScheduler {
    Slurm,
}

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The campaign or a case's scene is refused (nothing run).
    #[error("{path}: {why}")]
    Campaign { path: PathBuf, why: String },
    #[error("{flag} {value}: {why}")]
    Argument {
        flag: &'static str,
        value: String,
        why: String,
    },
    #[error(transparent)]
    OutPath(super::rundir::DirError),
    #[error("--out {path}: another sweep is running in it ({holder})")]
    Locked { path: PathBuf, holder: String },
    /// The batch scheduler's command could not be run or refused the job.
    #[error("{command}: {why}")]
    Submit { command: String, why: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot handle signals: {0}")]
    Signal(String),
    #[error(transparent)]
    Output(#[from] super::OutputError),
}

impl super::CommandError for SweepError {
    fn exit_code(&self) -> u8 {
        match self {
            SweepError::Campaign { .. }
            | SweepError::Argument { .. }
            | SweepError::OutPath(_)
            | SweepError::Locked { .. } => exit::INVALID,
            _ => exit::ENVIRONMENT,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, SweepError::Output(o) if o.is_closed_pipe())
    }
}

/// How a sweep ended: cases completed, failed, and the signal that stopped it.
#[derive(Debug, Clone, PartialEq)]
pub struct Swept {
    pub completed: usize,
    pub failed: usize,
    pub signal: Option<i32>,
}

impl Swept {
    pub fn exit_code(&self) -> u8 {
        match self.signal {
            Some(s) => exit::SIGNALLED + s as u8,
            None if self.failed > 0 => exit::FAILED,
            None => exit::OK,
        }
    }
}

/// How often the running cases' superseded checkpoints are deleted.
const PRUNE_EVERY: Duration = Duration::from_secs(10);

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError {
    let path = path.to_path_buf();
    move |source| SweepError::Io { path, source }
}

/// One segment of a case: a `cosim run` folder, the step it starts at, and the segment whose
/// checkpoint it starts from.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    dir: String,
    start_step: u64,
    parent: Option<String>,
}

fn read_segments(case_dir: &Path) -> Vec<Segment> {
    let Ok(text) = std::fs::read_to_string(case_dir.join("segments.json")) else {
        return vec![];
    };
    let v: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|s| {
                    Some(Segment {
                        dir: s["dir"].as_str()?.to_string(),
                        start_step: s["start_step"].as_u64()?,
                        parent: s["parent"].as_str().map(str::to_string),
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

fn write_segments(case_dir: &Path, segments: &[Segment]) -> Result<(), SweepError> {
    let v: Vec<Value> = segments
        .iter()
        .map(|s| json!({"dir": s.dir, "start_step": s.start_step, "parent": s.parent}))
        .collect();
    let path = case_dir.join("segments.json");
    crate::write_whole(
        &path,
        serde_json::to_string_pretty(&v).expect("json").as_bytes(),
    )
    .map_err(io(&path))
}

/// The chain of segments that leads to the last one: each segment after its parent.
fn chain(segments: &[Segment]) -> Vec<Segment> {
    let mut out = vec![];
    let mut at = segments.last().cloned();
    while let Some(s) = at {
        at = s
            .parent
            .as_ref()
            .and_then(|p| segments.iter().find(|x| &x.dir == p).cloned());
        out.push(s);
    }
    out.reverse();
    out
}

/// The complete checkpoints of a segment (whose states all exist), by step.
fn checkpoints(seg_dir: &Path) -> Vec<(u64, PathBuf, Vec<PathBuf>)> {
    let mut out = vec![];
    let Ok(rd) = std::fs::read_dir(seg_dir) else {
        return out;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(step) = name
            .strip_prefix("checkpoint-")
            .and_then(|r| r.strip_suffix(".json"))
            .and_then(|r| r.parse::<u64>().ok())
        else {
            continue;
        };
        let Ok(text) = std::fs::read_to_string(e.path()) else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
        // The states are named relative to their checkpoint (crate::checkpoint).
        let states: Vec<PathBuf> = v["states"]
            .as_object()
            .map(|o| {
                o.values()
                    .filter_map(|s| s["file"].as_str().map(|f| seg_dir.join(f)))
                    .collect()
            })
            .unwrap_or_default();
        if !states.is_empty() && states.iter().all(|p| p.exists()) {
            out.push((step, e.path(), states));
        }
    }
    out.sort_by_key(|c| c.0);
    out
}

/// The status a segment's summary gives ("completed", "failed: ...", "interrupted (...)"), or
/// None when it wrote none (killed, or still running).
fn segment_status(seg_dir: &Path) -> Option<(String, Value)> {
    let text = std::fs::read_to_string(seg_dir.join("summary.json")).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    Some((v["status"].as_str()?.to_string(), v))
}

/// Where a case stands.
#[derive(Debug, Clone, PartialEq)]
enum State {
    /// Not started, or to resume from (segment, checkpoint step, checkpoint file).
    Pending(Option<(String, u64, PathBuf)>),
    Running,
    Completed,
    Failed(String),
}

struct Case {
    name: String,
    dir: PathBuf,
    /// The scene it runs to now: the campaign's, or, run until steady, the campaign's with
    /// run.steps the end of its next segment.
    scene: Scene,
    /// The campaign's run.steps: the most a case run until steady runs.
    max_steps: u64,
    state: State,
    child: Option<Child>,
    started: Option<Instant>,
}

impl Case {
    /// The latest complete checkpoint of the case's segments (the one to resume from).
    fn latest_checkpoint(&self) -> Option<(String, u64, PathBuf)> {
        read_segments(&self.dir)
            .iter()
            .filter_map(|s| {
                checkpoints(&self.dir.join(&s.dir))
                    .pop()
                    .map(|(step, file, _)| (s.dir.clone(), step, file))
            })
            .max_by_key(|c| c.1)
    }

    fn assess(&mut self, retry_failed: bool) {
        let segments = read_segments(&self.dir);
        let status = segments
            .last()
            .and_then(|s| segment_status(&self.dir.join(&s.dir)));
        self.state = match status {
            Some((s, v)) if s == "completed" && v["steps_completed"] == self.scene.run.steps => {
                State::Completed
            }
            Some((s, _)) if s.starts_with("failed") && !retry_failed => State::Failed(s),
            _ => State::Pending(self.latest_checkpoint()),
        };
    }

    /// Delete every checkpoint of the case but the newest (and, while a segment runs, the one
    /// it started from): a resume, or an extension, needs only the newest.
    fn prune(&self, keep_start: Option<&Path>) {
        let mut found: Vec<(u64, PathBuf, Vec<PathBuf>)> = read_segments(&self.dir)
            .iter()
            .flat_map(|s| checkpoints(&self.dir.join(&s.dir)))
            .collect();
        found.sort_by_key(|c| c.0);
        let newest = found.pop();
        for (_, file, states) in found {
            if keep_start == Some(file.as_path()) {
                continue;
            }
            let _ = std::fs::remove_file(&file);
            for s in states {
                if newest.as_ref().is_none_or(|n| !n.2.contains(&s)) {
                    let _ = std::fs::remove_file(s);
                }
            }
        }
    }

    /// Start the next segment: `cosim run` into seg-<k>, from the checkpoint if any.
    fn start(
        &mut self,
        every: u64,
        from: Option<(String, u64, PathBuf)>,
    ) -> Result<(), SweepError> {
        let mut segments = read_segments(&self.dir);
        let k = segments.len();
        let seg = format!("seg-{k}");
        let seg_dir = self.dir.join(&seg);
        let log_path = self.dir.join(format!("{seg}.log"));
        let log = File::create(&log_path).map_err(io(&log_path))?;
        let err = log.try_clone().map_err(io(&log_path))?;
        let exe = std::env::current_exe().map_err(io(Path::new("cosim")))?;
        let mut c = Command::new(exe);
        c.arg("run")
            .arg(self.dir.join("scene.toml"))
            .arg("--out")
            .arg(&seg_dir)
            .arg("--checkpoint-every")
            .arg(every.to_string())
            .arg("--progress-every")
            .arg("5")
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            // The run stops when this sweep dies, also by SIGKILL (no orphans computing on).
            .env(super::run::SWEEP_PID, std::process::id().to_string());
        if let Some((_, _, file)) = &from {
            c.arg("--restart").arg(file);
        }
        segments.push(Segment {
            dir: seg,
            start_step: from.as_ref().map_or(0, |f| f.1),
            parent: from.as_ref().map(|f| f.0.clone()),
        });
        write_segments(&self.dir, &segments)?;
        self.child = Some(c.spawn().map_err(io(Path::new("cosim run")))?);
        self.started = Some(Instant::now());
        self.state = State::Running;
        Ok(())
    }

    /// The last progress line of the running segment: (step, steps/s).
    fn progress(&self) -> Option<(u64, f64)> {
        let k = read_segments(&self.dir).len().checked_sub(1)?;
        let text = std::fs::read_to_string(self.dir.join(format!("seg-{k}.log"))).ok()?;
        let line = text.lines().rev().find(|l| l.starts_with("step "))?;
        let step = line[5..].split('/').next()?.parse().ok()?;
        let rate = line
            .split_whitespace()
            .zip(line.split_whitespace().skip(1))
            .find(|(_, u)| *u == "steps/s")
            .and_then(|(r, _)| r.parse().ok())?;
        Some((step, rate))
    }
}

/// The joined records of a case's chain of segments, its steady state, its report and row;
/// and, for a campaign run until steady, the rule's verdict.
fn analyse(
    case: &Case,
    campaign: &Campaign,
) -> Result<(serde_json::Map<String, Value>, Option<sweep::Verdict>), String> {
    let segments = chain(&read_segments(&case.dir));
    let mut recorded: Vec<Recorded> = vec![];
    let mut wall = 0.0;
    let mut steps = 0;
    let mut status = String::from("not run");
    for s in &segments {
        let d = case.dir.join(&s.dir);
        let mcap = d.join("run.mcap");
        if mcap.exists() {
            recorded.push(crate::report::read(&mcap)?);
        } else {
            return Err(format!("{}: no run.mcap", d.display()));
        }
        if let Some((st, v)) = segment_status(&d) {
            wall += v["wall_seconds"].as_f64().unwrap_or(0.0);
            steps = v["steps_completed"].as_u64().unwrap_or(steps);
            status = st;
        }
    }
    let restarts: Vec<f64> = segments[1..]
        .iter()
        .map(|s| s.start_step as f64 * case.scene.run.dt)
        .collect();
    let (joined, overlap): (Recorded, Joined) =
        sweep::join(recorded, &restarts, case.scene.run.dt)?;
    let (times, values) = sweep::steady_series(&joined, &campaign.steady)?;
    let verdict = campaign.until_steady.map(|r| r.judge(&times, &values));
    let ended = verdict.as_ref().map(|v| {
        if v.settled {
            v.why.clone()
        } else {
            format!(
                "not steady by t = {:.4}: {}",
                steps as f64 * case.scene.run.dt,
                v.why
            )
        }
    });
    let run = CaseRun {
        name: case.name.clone(),
        status,
        segments: segments.len(),
        joined: overlap,
        wall_seconds: wall,
        steps,
        ended,
    };
    let filaments = filament_node::placement::resolve(&case.scene)
        .map(|p| p.len())
        .unwrap_or(0);
    if joined.series.times.is_empty() {
        return Ok((
            sweep::row(&case.scene, &run, None, None, filaments),
            verdict,
        ));
    }
    let steady = sweep::mser(&times, &values);
    let report = crate::report::write(&joined, &case.dir.join("report"), steady.map(|s| s.from))?;
    let row = sweep::row(&case.scene, &run, Some(&report), steady, filaments);
    Ok((row, verdict))
}

/// A case whose segment completed: its row when it is done (a fixed run, or steady, or at
/// the campaign's run.steps); None when, run until steady and not yet steady, it was set to
/// run on (its scene.toml rewritten to the next segment's end), with a line saying so.
fn settle(
    c: &mut Case,
    campaign: &Campaign,
    out: &mut dyn Write,
) -> Result<Option<serde_json::Map<String, Value>>, SweepError> {
    let (row, verdict) = match analyse(c, campaign) {
        Ok(r) => r,
        Err(e) => return Ok(Some(failed_analysis(c, &e))),
    };
    let (Some(rule), Some(v)) = (campaign.until_steady, verdict) else {
        return Ok(Some(row));
    };
    if v.settled || c.scene.run.steps >= c.max_steps {
        return Ok(Some(row));
    }
    let was = c.scene.run.steps;
    c.scene.run.steps = rule.next_end(was, c.scene.run.dt, c.max_steps);
    let file = c.dir.join("scene.toml");
    crate::write_whole(&file, c.scene.to_toml().as_bytes()).map_err(io(&file))?;
    c.state = State::Pending(c.latest_checkpoint());
    say(
        out,
        format!(
            "{}: not yet steady at t = {:.4} ({}): it runs on to t = {:.4}",
            c.name,
            was as f64 * c.scene.run.dt,
            v.why,
            c.scene.run.steps as f64 * c.scene.run.dt
        ),
    );
    Ok(None)
}

/// A sweep directory holds one campaign: refused, naming them, when the campaign it last ran
/// had another base scene or cases this one lacks (their rows would vanish from its tables).
fn same_campaign(out: &Path, campaign: &Campaign) -> Result<(), String> {
    let path = out.join("campaign.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let old = Campaign::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let names: std::collections::BTreeSet<&str> =
        campaign.cases.iter().map(|c| c.name.as_str()).collect();
    let missing: Vec<&str> = old
        .cases
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| !names.contains(n))
        .collect();
    let why = if old.base != campaign.base {
        format!(
            "its base is {:?}, this campaign's {:?}",
            old.base, campaign.base
        )
    } else if !missing.is_empty() {
        format!("its cases {} are not in this campaign", missing.join(", "))
    } else {
        return Ok(());
    };
    Err(format!(
        "--out {} belongs to another campaign ({}: {why}); a sweep directory holds one \
         campaign (it may gain cases): give another --out",
        out.display(),
        path.display()
    ))
}

/// What a campaign's kept folder holds of a case.
enum Kept {
    None,
    /// Its row, of the case's own scene.
    Done(serde_json::Map<String, Value>),
    /// A result of another scene (the field that differs).
    Changed(String),
}

fn take_kept(kept: &Path, c: &Case, until_steady: bool) -> Kept {
    let dir = kept.join(&c.name);
    let (Ok(scene), Ok(row)) = (
        std::fs::read_to_string(dir.join("scene.toml")),
        std::fs::read_to_string(dir.join("row.json")),
    ) else {
        return Kept::None;
    };
    let mine = c.scene.to_toml();
    // Run until steady, a case ends at any step up to the campaign's run.steps.
    let theirs = Scene::from_toml(&scene).map(|mut s| {
        if until_steady && s.run.steps <= c.max_steps {
            s.run.steps = c.scene.run.steps;
        }
        s.to_toml()
    });
    match (
        theirs,
        serde_json::from_str::<serde_json::Map<String, Value>>(&row),
    ) {
        (Ok(t), Ok(row)) if t == mine => Kept::Done(row),
        (Ok(t), Ok(_)) => Kept::Changed(
            crate::checkpoint::scene_difference(&t, &mine, "in the kept result")
                .unwrap_or_else(|| "the scenes differ".into()),
        ),
        (Err(e), _) => Kept::Changed(format!("its scene.toml: {e}")),
        (_, Err(e)) => Kept::Changed(format!("its row.json: {e}")),
    }
}

/// Keep a completed case's result in the campaign's kept folder: its row, scene, and the
/// report's report.json, series.csv and shapes.csv (small files, to commit).
fn keep(kept: &Path, c: &Case, row: &serde_json::Map<String, Value>) -> Result<(), SweepError> {
    let dir = kept.join(&c.name);
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let row_text = serde_json::to_string_pretty(row).expect("json") + "\n";
    for (name, bytes) in [
        ("row.json", row_text.into_bytes()),
        ("scene.toml", c.scene.to_toml().into_bytes()),
    ] {
        let f = dir.join(name);
        crate::write_whole(&f, &bytes).map_err(io(&f))?;
    }
    for name in ["report.json", "series.csv", "shapes.csv"] {
        let from = c.dir.join("report").join(name);
        if from.exists() {
            let to = dir.join(name);
            std::fs::copy(&from, &to).map_err(io(&to))?;
        }
    }
    Ok(())
}

/// How a sweep holds a folder's lock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hold {
    /// Alone: a sweep of the whole campaign (also `--collect`, `--scheduler`) holds DIR so, and
    /// a `--case` sweep its case's folder. Its pid is written in the lock file.
    Alone,
    /// Beside others of its kind: `--case` sweeps hold DIR so, each its own case alone.
    Shared,
}

/// Claim a folder for this sweep: an advisory lock released when the process ends.
fn claim(out: &Path, hold: Hold) -> Result<File, SweepError> {
    // The mistakes a path can hold, named as `cosim run --out` names them.
    if let Some(e) = super::rundir::path_mistake(out) {
        return Err(SweepError::OutPath(e));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let path = out.join(".cosim-sweep.lock");
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io(&path))?;
    let got = match hold {
        Hold::Alone => f.try_lock(),
        Hold::Shared => f.try_lock_shared(),
    };
    match got {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            // A shared lock that can be had means the holders hold it shared: single cases.
            let shared =
                hold == Hold::Alone && File::open(&path).is_ok_and(|g| g.try_lock_shared().is_ok());
            let holder = if shared {
                "single cases of its campaign (`--case`), e.g. the tasks of a batch job array"
                    .to_string()
            } else {
                std::fs::read_to_string(&path)
                    .unwrap_or_default()
                    .trim()
                    .to_string()
            };
            return Err(SweepError::Locked {
                path: out.to_path_buf(),
                holder,
            });
        }
        Err(TryLockError::Error(e)) => return Err(io(&path)(e)),
    }
    if hold == Hold::Alone {
        // The host too: on a cluster the holder may run on another node.
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        f.set_len(0).map_err(io(&path))?;
        write!(f, "pid {} on {}", std::process::id(), host.trim()).map_err(io(&path))?;
    }
    Ok(f)
}

fn state_word(s: &State) -> String {
    match s {
        State::Pending(None) => "pending".into(),
        State::Pending(Some((_, step, _))) => format!("pending (resumes at step {step})"),
        State::Running => "running".into(),
        State::Completed => "completed".into(),
        State::Failed(why) => why.clone(),
    }
}

/// The cases in DIR: a new case's folder and scene written; a case whose scene gained
/// run.steps (and nothing else) rewritten to be extended, once every case is accepted; one
/// whose scene changed otherwise refused. Run until steady, a case's scene runs to the end of
/// its current segment: a new case's to the first ([`sweep::UntilSteady::next_end`]), an
/// existing one's as its scene.toml says (up to the campaign's run.steps).
fn set_up_cases(
    campaign: &Campaign,
    scenes: Vec<(Scene, String)>,
    out: &Path,
    bad: &dyn Fn(String) -> SweepError,
) -> Result<Vec<Case>, SweepError> {
    // Cases extended (more run.steps): their scenes are rewritten once every case is accepted.
    let mut extended = vec![];
    let mut cases = vec![];
    for (c, (scene, toml)) in campaign.cases.iter().zip(scenes) {
        let dir = out.join(&c.name);
        let file = dir.join("scene.toml");
        let max_steps = scene.run.steps;
        let (scene, toml) = match campaign.until_steady {
            None => (scene, toml),
            Some(rule) => {
                let mut s = scene;
                s.run.steps = rule.next_end(0, s.run.dt, max_steps);
                let t = s.to_toml();
                (s, t)
            }
        };
        // The same scene however written (a default spelt out or left out, comments), or the
        // same with more steps: the case is extended from its last checkpoint.
        let old = std::fs::read_to_string(&file)
            .ok()
            .map(|t| Scene::from_toml(&t).map_err(|e| bad(format!("{}: {e}", file.display()))))
            .transpose()?;
        // The same but for run.steps.
        let but_steps = |o: &Scene| {
            let mut o = o.clone();
            o.run.steps = scene.run.steps;
            o.to_toml() == scene.to_toml()
        };
        let until_steady = campaign.until_steady.is_some();
        let (same, kept_steps, longer) = match &old {
            Some(o) => (
                o.to_toml() == scene.to_toml(),
                until_steady && o.run.steps <= max_steps && but_steps(o),
                o.run.steps < scene.run.steps && but_steps(o),
            ),
            None => (false, false, false),
        };
        let mut scene = scene;
        match old {
            Some(_) if same => {}
            // Run until steady: the segment's end its scene.toml says.
            Some(o) if kept_steps => scene = o,
            Some(_) if longer => extended.push((file.clone(), toml.clone())),
            Some(_) => {
                return Err(bad(format!(
                    "case {}: its scene changed since {} was written (only more run.steps \
                     extend a case); remove {} to run it afresh, or restore the campaign",
                    c.name,
                    file.display(),
                    dir.display()
                )))
            }
            None => {
                std::fs::create_dir_all(&dir).map_err(io(&dir))?;
                crate::write_whole(&file, toml.as_bytes()).map_err(io(&file))?;
            }
        }
        cases.push(Case {
            name: c.name.clone(),
            dir,
            scene,
            max_steps,
            state: State::Pending(None),
            child: None,
            started: None,
        });
    }
    for (file, toml) in extended {
        crate::write_whole(&file, toml.as_bytes()).map_err(io(&file))?;
    }
    Ok(cases)
}

/// A campaign as read: its file's text, the campaign, and each case's scene (with its text).
type Read = (String, Campaign, Vec<(Scene, String)>);

/// The campaign file's text, the campaign, and each case's scene (validated, its placement
/// resolved): everything a campaign can be refused for, before anything is written.
fn read_campaign(a: &SweepArgs, bad: &dyn Fn(String) -> SweepError) -> Result<Read, SweepError> {
    if !(a.progress_every.is_finite() && a.progress_every >= 0.0) {
        return Err(SweepError::Argument {
            flag: "--progress-every",
            value: a.progress_every.to_string(),
            why: "must be ≥ 0 seconds".into(),
        });
    }
    let text = std::fs::read_to_string(&a.campaign).map_err(|e| bad(e.to_string()))?;
    let campaign = Campaign::from_toml(&text).map_err(|e| bad(e.to_string()))?;
    let base_path = a
        .campaign
        .parent()
        .unwrap_or(Path::new("."))
        .join(&campaign.base);
    let base = std::fs::read_to_string(&base_path).map_err(|e| {
        bad(format!(
            "base = {:?}: {}: {e}",
            campaign.base,
            base_path.display()
        ))
    })?;
    let mut scenes = vec![];
    for c in &campaign.cases {
        let (scene, toml) = sweep::case_scene(&base, c).map_err(|e| bad(e.to_string()))?;
        if scene
            .filaments
            .as_ref()
            .is_some_and(|f| f.suspension.is_some())
        {
            filament_node::placement::resolve(&scene)
                .map_err(|e| bad(format!("case {}: filaments.suspension: {e}", c.name)))?;
        }
        if scene.fluid.is_none() {
            return Err(bad(format!(
                "case {}: no [fluid]: a sweep reports rheology",
                c.name
            )));
        }
        scenes.push((scene, toml));
    }
    Ok((text, campaign, scenes))
}

/// A case still computing (a run of an earlier sweep that was killed and left it) is never
/// started again beside it: refused, naming it.
fn refuse_live_cases(out: &Path, cases: &[Case]) -> Result<(), SweepError> {
    let held: Vec<String> = cases
        .iter()
        .flat_map(|c| {
            read_segments(&c.dir).into_iter().filter_map(|s| {
                let d = c.dir.join(&s.dir);
                super::rundir::held_by(&d).map(|h| format!("{} ({h})", d.display()))
            })
        })
        .collect();
    if held.is_empty() {
        return Ok(());
    }
    Err(SweepError::Argument {
        flag: "--out",
        value: out.display().to_string(),
        why: format!(
            "cases are still running there: {}; wait for them or stop them first",
            held.join(", ")
        ),
    })
}

/// A sweep under way: the campaign, its cases and their rows, and what runs.
struct Scheduler<'a> {
    campaign: &'a Campaign,
    kept: Option<PathBuf>,
    cases: Vec<Case>,
    rows: Vec<Option<serde_json::Map<String, Value>>>,
    jobs: usize,
    stopping: bool,
    /// Whether it writes the campaign's tables (not a `--case` sweep: its campaign's other
    /// cases may be running beside it).
    tables: bool,
}

impl Scheduler<'_> {
    /// Where each case stands in DIR, resumed: its segments' state, a case run until steady
    /// judged when its segment completed before this sweep, a kept (committed) case of the
    /// case's own scene done on any machine. Returns the lines saying what was found.
    fn resume(
        &mut self,
        retry_failed: bool,
        out: &mut dyn Write,
    ) -> Result<Vec<String>, SweepError> {
        for case in self.cases.iter_mut() {
            case.assess(retry_failed);
        }
        if self.campaign.until_steady.is_some() {
            for (c, r) in self.cases.iter_mut().zip(self.rows.iter_mut()) {
                if c.state == State::Completed {
                    *r = settle(c, self.campaign, out)?;
                    if let (Some(k), Some(row)) = (&self.kept, r.as_ref()) {
                        keep(k, c, row)?;
                    }
                }
            }
        }
        let mut notes = vec![];
        for k in 0..self.cases.len() {
            if self.cases[k].state == State::Completed {
                continue;
            }
            match self.adopt_kept(k) {
                Kept::None => {}
                Kept::Done(_) => notes.push(format!(
                    "{}: done (its result is kept in {})",
                    self.cases[k].name,
                    self.kept_dir(k).display()
                )),
                Kept::Changed(why) => notes.push(format!(
                    "{}: its kept result ({}) is of another scene ({why}): it runs again",
                    self.cases[k].name,
                    self.kept_dir(k).display()
                )),
            }
        }
        Ok(notes)
    }

    /// Case k taken as done where a result of its own scene is kept (its row the kept one):
    /// what was found.
    fn adopt_kept(&mut self, k: usize) -> Kept {
        let Some(kept) = &self.kept else {
            return Kept::None;
        };
        let found = take_kept(kept, &self.cases[k], self.campaign.until_steady.is_some());
        if let Kept::Done(row) = &found {
            self.cases[k].state = State::Completed;
            self.rows[k] = Some(row.clone());
        }
        found
    }

    /// Where case k's result is kept (only asked for with a kept folder).
    fn kept_dir(&self, k: usize) -> PathBuf {
        self.kept
            .as_ref()
            .map_or_else(PathBuf::new, |d| d.join(&self.cases[k].name))
    }

    /// Cases at once: `--jobs`, or the cores over the threads a case uses.
    fn jobs(a: &SweepArgs, cases: &[Case]) -> usize {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = cases
            .iter()
            .map(|c| {
                let f = c.scene.fluid.as_ref().map_or(1, |f| f.threads);
                let s = c.scene.filaments.as_ref().map_or(1, |f| f.threads);
                f.max(s)
            })
            .max()
            .unwrap_or(1);
        a.jobs.map_or((cores / threads).max(1), |j| j as usize)
    }

    fn count(&self, f: impl Fn(&State) -> bool) -> usize {
        self.cases.iter().filter(|c| f(&c.state)).count()
    }

    /// Stop every running case (they finalise their records and resume next time).
    fn stop_all(&mut self) {
        for c in self.cases.iter_mut() {
            if let Some(mut ch) = c.child.take() {
                terminate(ch.id());
                let _ = ch.wait();
            }
        }
    }

    /// Ask every running case to stop, once (a signal reached the sweep).
    fn stop(&mut self) {
        self.stopping = true;
        for c in self.cases.iter().filter_map(|c| c.child.as_ref()) {
            terminate(c.id());
        }
    }

    /// Start the next pending case in the campaign's order while there is room: whether one
    /// started, or was found done. A case kept since the sweep started (by another sweep that
    /// keeps its cases in the same folder, e.g. validation/paper/box/) is taken as done, not
    /// run again.
    fn start_next(&mut self, out: &mut dyn Write) -> Result<bool, SweepError> {
        let running = self.cases.iter().filter(|c| c.child.is_some()).count();
        if self.stopping || running >= self.jobs {
            return Ok(false);
        }
        let Some(k) = self
            .cases
            .iter()
            .position(|c| matches!(c.state, State::Pending(_)))
        else {
            return Ok(false);
        };
        if let Kept::Done(_) = self.adopt_kept(k) {
            say(
                out,
                format!(
                    "{}: done (its result was kept in {} while this sweep ran)",
                    self.cases[k].name,
                    self.kept_dir(k).display()
                ),
            );
            return Ok(true);
        }
        let State::Pending(from) = self.cases[k].state.clone() else {
            unreachable!()
        };
        self.cases[k].start(self.campaign.checkpoint_every, from.clone())?;
        say(
            out,
            format!(
                "{}: started{}",
                self.cases[k].name,
                from.map_or(String::new(), |f| format!(
                    " from its checkpoint at step {}",
                    f.1
                ))
            ),
        );
        Ok(true)
    }

    /// Collect the cases whose run ended: completed (judged, analysed, kept), interrupted (to
    /// resume), failed. Whether any ended.
    fn collect(&mut self, out: &mut dyn Write) -> Result<bool, SweepError> {
        let mut changed = false;
        for i in 0..self.cases.len() {
            let c = &mut self.cases[i];
            let Some(ch) = c.child.as_mut() else {
                continue;
            };
            let Ok(Some(code)) = ch.try_wait() else {
                continue;
            };
            c.child = None;
            changed = true;
            let seg = read_segments(&c.dir).last().map(|s| s.dir.clone());
            let status = seg
                .as_ref()
                .and_then(|s| segment_status(&c.dir.join(s)))
                .map(|s| s.0);
            c.state = match status {
                Some(s) if s == "completed" => State::Completed,
                Some(s) if s.starts_with("interrupted") => State::Pending(c.latest_checkpoint()),
                Some(s) => State::Failed(s),
                None if self.stopping => State::Pending(c.latest_checkpoint()),
                None => State::Failed(format!(
                    "failed: cosim run exited with {code} without a summary (see {}/{}.log)",
                    c.dir.display(),
                    seg.unwrap_or_default()
                )),
            };
            let wall = c.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
            let line = match &c.state {
                State::Completed => {
                    // The newest checkpoint stays: a case extended (more run.steps) starts there.
                    c.prune(None);
                    // Not yet steady: it runs on (settle said so).
                    let Some(row) = settle(c, self.campaign, out)? else {
                        continue;
                    };
                    let line = format!(
                        "{}: {} in {wall:.0} s; η_wall = {} ± {}, N1 = {} ± {} (t ≥ {}, \
                         steady: {})",
                        c.name,
                        row["status"].as_str().unwrap_or("completed"),
                        fmt(&row["eta_wall"]),
                        fmt(&row["eta_wall_err"]),
                        fmt(&row["n1"]),
                        fmt(&row["n1_err"]),
                        fmt(&row["window_from"]),
                        row["steady"]
                    );
                    if let Some(k) = &self.kept {
                        keep(k, c, &row)?;
                    }
                    self.rows[i] = Some(row);
                    line
                }
                State::Failed(why) => format!("{}: {why} (the other cases go on)", c.name),
                _ => format!("{}: stopped; it resumes from its last checkpoint", c.name),
            };
            say(out, line);
        }
        Ok(changed)
    }

    /// Prune the running cases' old checkpoints (keeping the one each segment started from).
    fn prune_running(&self) {
        for c in self.cases.iter().filter(|c| c.child.is_some()) {
            let start = read_segments(&c.dir).last().and_then(|s| {
                s.parent.as_ref().map(|p| {
                    c.dir
                        .join(p)
                        .join(format!("checkpoint-{}.json", s.start_step))
                })
            });
            c.prune(start.as_deref());
        }
    }

    /// A progress line per running case.
    fn progress(&self, out: &mut dyn Write) {
        for c in self.cases.iter().filter(|c| c.child.is_some()) {
            if let Some((step, rate)) = c.progress() {
                let left = c.scene.run.steps.saturating_sub(step) as f64 / rate.max(1e-9);
                say(
                    out,
                    format!(
                        "{}: step {step}/{} (t = {:.3}), {rate:.1} steps/s, ETA {left:.0} s",
                        c.name,
                        c.scene.run.steps,
                        step as f64 * c.scene.run.dt
                    ),
                );
            }
        }
    }

    /// Nothing runs, and nothing is left to start (or the sweep is stopping).
    fn done(&self) -> bool {
        self.cases.iter().all(|c| c.child.is_none())
            && (self.stopping
                || !self
                    .cases
                    .iter()
                    .any(|c| matches!(c.state, State::Pending(_))))
    }

    /// Run the cases to the end (or to a signal), rewriting the tables as they go.
    fn drive(
        &mut self,
        a: &SweepArgs,
        signals: &super::run::Signals,
        out: &mut dyn Write,
    ) -> Result<(), SweepError> {
        let mut last_progress = Instant::now();
        let mut last_prune = Instant::now();
        loop {
            if !self.stopping && signals.received().is_some() {
                self.stop();
            }
            if self.start_next(out)? {
                continue;
            }
            let changed = self.collect(out)?;
            // Every few seconds: a checkpoint comes every `checkpoint_every` steps, not every
            // poll.
            if last_prune.elapsed() >= PRUNE_EVERY {
                last_prune = Instant::now();
                self.prune_running();
            }
            let done = self.done();
            let tick = a.progress_every > 0.0
                && last_progress.elapsed() >= Duration::from_secs_f64(a.progress_every);
            if self.tables && (changed || tick || done) {
                write_tables(
                    &a.out,
                    &mut self.cases,
                    &mut self.rows,
                    self.campaign,
                    self.kept.as_deref(),
                )?;
            }
            if tick {
                last_progress = Instant::now();
                self.progress(out);
            }
            if done {
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

/// What a sweep does: run the campaign here, one case of it, only its tables, or submit it.
enum Mode<'a> {
    Whole,
    Case(&'a str),
    Collect,
    Submit(BatchScheduler),
}

pub fn sweep(a: &SweepArgs, out: &mut dyn Write) -> Result<Swept, SweepError> {
    // Everything that can be refused is refused before any case runs.
    let bad = |why: String| SweepError::Campaign {
        path: a.campaign.clone(),
        why,
    };
    let mode = match (&a.case, a.collect, a.scheduler) {
        (Some(name), _, _) => Mode::Case(name),
        (None, true, _) => Mode::Collect,
        (None, false, Some(s)) => Mode::Submit(s),
        (None, false, None) => Mode::Whole,
    };
    let (text, mut campaign, mut scenes) = read_campaign(a, &bad)?;
    let campaign_len = campaign.cases.len();
    // A submission holds DIR/slurm.jobs alone from its check of the earlier jobs until it has
    // recorded its own, so that two submissions cannot both pass the check.
    let _submitting = match mode {
        Mode::Submit(_) => {
            let held = claim(&a.out.join(JOBS_DIR), Hold::Alone)?;
            refuse_live_submission(&a.out)?;
            Some(held)
        }
        _ => None,
    };
    let lock = claim(
        &a.out,
        if matches!(mode, Mode::Case(_)) {
            Hold::Shared
        } else {
            Hold::Alone
        },
    )?;
    same_campaign(&a.out, &campaign).map_err(bad)?;
    // A single case holds its own folder alone, and the sweep knows only it.
    let _case_lock = match mode {
        Mode::Case(name) => {
            let Some(k) = campaign.cases.iter().position(|c| c.name == name) else {
                let names: Vec<&str> = campaign.cases.iter().map(|c| c.name.as_str()).collect();
                return Err(SweepError::Argument {
                    flag: "--case",
                    value: name.to_string(),
                    why: format!(
                        "not a case of {}; its cases are {}",
                        a.campaign.display(),
                        names.join(", ")
                    ),
                });
            };
            campaign.cases = vec![campaign.cases.swap_remove(k)];
            scenes = vec![scenes.swap_remove(k)];
            Some(claim(&a.out.join(name), Hold::Alone)?)
        }
        _ => None,
    };
    let cases = set_up_cases(&campaign, scenes, &a.out, &bad)?;
    refuse_live_cases(&a.out, &cases)?;
    let mut s = Scheduler {
        campaign: &campaign,
        kept: campaign
            .committed
            .as_ref()
            .map(|k| a.campaign.parent().unwrap_or(Path::new(".")).join(k)),
        rows: vec![None; cases.len()],
        jobs: Scheduler::jobs(a, &cases),
        cases,
        stopping: false,
        tables: !matches!(mode, Mode::Case(_)),
    };
    let notes = s.resume(a.retry_failed, out)?;
    let copy = a.out.join("campaign.toml");
    match mode {
        // Single cases share DIR: the first writes the copy if there is none (several at once
        // race for it, and a loser finds it written), and the whole sweep, --collect and
        // --scheduler keep it up to date.
        Mode::Case(_) if copy.exists() => {}
        Mode::Case(_) => {
            if let Err(e) = crate::write_whole(&copy, text.as_bytes()) {
                if !copy.exists() {
                    return Err(io(&copy)(e));
                }
            }
        }
        _ => {
            if std::fs::read_to_string(&copy).ok().as_deref() != Some(text.as_str()) {
                crate::write_whole(&copy, text.as_bytes()).map_err(io(&copy))?;
            }
        }
    }
    let before = |at_once: String| {
        format!(
            "{}: {}{at_once}; {} completed, {} failed before this sweep",
            a.campaign.display(),
            match mode {
                Mode::Case(name) => format!("case {name} of {campaign_len}"),
                _ => format!("{} cases", s.cases.len()),
            },
            s.count(|c| *c == State::Completed),
            s.count(|c| matches!(c, State::Failed(_)))
        )
    };
    match mode {
        Mode::Collect => {
            writeln!(out, "{}", before(String::new())).map_err(super::OutputError)?;
            for n in notes {
                say(out, n);
            }
            return collect_tables(a, &mut s, out);
        }
        Mode::Submit(scheduler) => {
            writeln!(out, "{}", before(String::new())).map_err(super::OutputError)?;
            for n in notes {
                say(out, n);
            }
            return submit(a, &mut s, scheduler, lock, out);
        }
        Mode::Whole | Mode::Case(_) => {}
    }
    let signals = super::run::Signals::get().map_err(|e| SweepError::Signal(e.to_string()))?;
    let at_once = match mode {
        Mode::Case(_) => String::new(),
        _ => format!(", {} at once", s.jobs),
    };
    writeln!(out, "{}", before(at_once)).map_err(super::OutputError)?;
    for n in notes {
        say(out, n);
    }
    // An error ends the sweep; its running cases are stopped first (they resume next time).
    if let Err(e) = s.drive(a, signals, out) {
        s.stop_all();
        return Err(e);
    }
    let completed = s.count(|c| *c == State::Completed);
    let failed = s.count(|c| matches!(c, State::Failed(_)));
    let signal = if s.stopping { signals.received() } else { None };
    let again = |extra: &str| {
        format!(
            "; stopped: run `cosim sweep {} --out {}{extra}` again to resume",
            a.campaign.display(),
            a.out.display()
        )
    };
    match mode {
        Mode::Case(name) => writeln!(
            out,
            "{name}: {}{}; `cosim sweep {} --out {} --collect` writes the campaign's tables",
            state_word(&s.cases[0].state),
            if signal.is_some() {
                again(&format!(" --case {name}"))
            } else {
                String::new()
            },
            a.campaign.display(),
            a.out.display()
        ),
        _ => writeln!(
            out,
            "{} of {} cases completed, {failed} failed{}; {}/results.csv",
            completed,
            s.cases.len(),
            if signal.is_some() {
                again("")
            } else {
                String::new()
            },
            a.out.display()
        ),
    }
    .map_err(super::OutputError)?;
    Ok(Swept {
        completed,
        failed,
        signal,
    })
}

/// `--collect`: the tables of what has completed, and the cases that remain, named.
fn collect_tables(
    a: &SweepArgs,
    s: &mut Scheduler,
    out: &mut dyn Write,
) -> Result<Swept, SweepError> {
    write_tables(
        &a.out,
        &mut s.cases,
        &mut s.rows,
        s.campaign,
        s.kept.as_deref(),
    )?;
    let completed = s.count(|c| *c == State::Completed);
    let failed = s.count(|c| matches!(c, State::Failed(_)));
    let left: Vec<String> = s
        .cases
        .iter()
        .filter(|c| c.state != State::Completed)
        .map(|c| format!("{} ({})", c.name, state_word(&c.state)))
        .collect();
    writeln!(
        out,
        "{completed} of {} cases completed, {failed} failed; {}/results.csv{}",
        s.cases.len(),
        a.out.display(),
        if left.is_empty() {
            String::new()
        } else {
            format!("; not completed: {}", left.join(", "))
        }
    )
    .map_err(super::OutputError)?;
    Ok(Swept {
        completed,
        failed,
        signal: None,
    })
}

/// A word for a POSIX shell: single-quoted.
fn shell_word(w: &str) -> String {
    format!("'{}'", w.replace('\'', r"'\''"))
}

/// An absolute path (the batch jobs run elsewhere, later).
fn absolute(p: &Path) -> Result<PathBuf, SweepError> {
    std::fs::canonicalize(p).map_err(io(p))
}

/// The folder of DIR where a submission keeps its scripts, record and logs: its name holds a
/// dot, which no case's name can.
const JOBS_DIR: &str = "slurm.jobs";

/// The two batch scripts of a submission: the job array (task k runs the campaign's case k
/// with `--case`) and the job that writes the tables after it (`--collect`). Paths go on
/// sbatch's command line, not in `#SBATCH` lines, which are not shell-quoted.
fn slurm_scripts(
    campaign: &Path,
    out: &Path,
    cases: &[Case],
    cpus: usize,
    retry_failed: bool,
) -> Result<[String; 2], SweepError> {
    let exe = std::env::current_exe().map_err(io(Path::new("cosim")))?;
    // A job name of the campaign's folder, in characters that need no quoting.
    let stem: String = campaign
        .parent()
        .and_then(|p| p.file_name())
        .map_or("campaign".into(), |n| n.to_string_lossy().to_string())
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let head = |what: &str, job: &str| {
        format!(
            "#!/bin/bash\n\
             # {what}, written by `cosim sweep {} --out {} --scheduler slurm`.\n\
             #SBATCH --job-name={job}\n",
            campaign.display(),
            out.display(),
        )
    };
    let names: Vec<String> = cases.iter().map(|c| shell_word(&c.name)).collect();
    let array = format!(
        "{}\
         #SBATCH --cpus-per-task={cpus}\n\
         # SIGTERM to the sweep 2 minutes before the time limit: its case checkpoints and the\n\
         # next submission resumes it there.\n\
         #SBATCH --signal=B:TERM@120\n\
         set -eu\n\
         # The campaign's cases in its order: task k runs case k.\n\
         cases=({})\n\
         exec {} sweep {} --out {} --case \"${{cases[$SLURM_ARRAY_TASK_ID]}}\" \
         --progress-every 600{}\n",
        head(
            "One task a case of the campaign, each run and resumed as `cosim sweep --case` does",
            &format!("cosim-{stem}")
        ),
        names.join(" "),
        shell_word(&exe.to_string_lossy()),
        shell_word(&campaign.to_string_lossy()),
        shell_word(&out.to_string_lossy()),
        if retry_failed { " --retry-failed" } else { "" }
    );
    let collect = format!(
        "{}\
         #SBATCH --cpus-per-task=1\n\
         exec {} sweep {} --out {} --collect\n",
        head(
            "The campaign's tables once its tasks have ended",
            &format!("cosim-{stem}-collect")
        ),
        shell_word(&exe.to_string_lossy()),
        shell_word(&campaign.to_string_lossy()),
        shell_word(&out.to_string_lossy()),
    );
    Ok([array, collect])
}

/// Run sbatch with `args`: the job id it prints (`--parsable`).
fn sbatch(args: &[String]) -> Result<String, SweepError> {
    let command = format!("sbatch {}", args.join(" "));
    let o = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| SweepError::Submit {
            command: command.clone(),
            why: if e.kind() == std::io::ErrorKind::NotFound {
                "sbatch is not on PATH: submit from a machine with SLURM's commands (a login \
                 node)"
                    .into()
            } else {
                e.to_string()
            },
        })?;
    let stdout = String::from_utf8_lossy(&o.stdout);
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if !o.status.success() || id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(SweepError::Submit {
            command,
            why: format!(
                "exited with {}: {}{}",
                o.status,
                stdout.trim(),
                String::from_utf8_lossy(&o.stderr).trim()
            ),
        });
    }
    Ok(id)
}

/// The jobs of earlier submissions (DIR/slurm.jobs/submitted.json) that SLURM still has
/// queued or running.
fn live_jobs(record: &[Value]) -> Result<Vec<String>, SweepError> {
    let mine: Vec<String> = record
        .iter()
        .flat_map(|r| [&r["array_job"], &r["collect_job"]])
        .filter_map(|v| v.as_str().map(str::to_string))
        .collect();
    if mine.is_empty() {
        return Ok(vec![]);
    }
    // Every job of this user, by array job id (a plain job's own id): no error for the ids
    // SLURM has forgotten.
    let o = Command::new("squeue")
        .args(["--me", "--noheader", "--format=%F"])
        .stdin(Stdio::null())
        .output()
        .map_err(|e| SweepError::Submit {
            command: "squeue --me".into(),
            why: e.to_string(),
        })?;
    if !o.status.success() {
        return Err(SweepError::Submit {
            command: "squeue --me --noheader --format=%F".into(),
            why: format!(
                "exited with {}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr).trim()
            ),
        });
    }
    let queued: std::collections::BTreeSet<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.trim().to_string())
        .collect();
    Ok(mine.into_iter().filter(|j| queued.contains(j)).collect())
}

/// A submission is refused while jobs of an earlier one are queued or running (their cases
/// would be submitted twice): before DIR is claimed, since their tasks may hold it.
fn refuse_live_submission(out: &Path) -> Result<(), SweepError> {
    let record_path = out.join(JOBS_DIR).join("submitted.json");
    let record: Vec<Value> = std::fs::read_to_string(&record_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let live = live_jobs(&record)?;
    if live.is_empty() {
        return Ok(());
    }
    Err(SweepError::Argument {
        flag: "--scheduler",
        value: "slurm".into(),
        why: format!(
            "jobs {} of an earlier submission ({}) are still queued or running; wait for them \
             (squeue -j {}) or cancel them (scancel {}) first, or their cases would be \
             submitted twice",
            live.join(", "),
            record_path.display(),
            live.join(","),
            live.join(" ")
        ),
    })
}

fn write_record(path: &Path, record: &[Value]) -> Result<(), SweepError> {
    let text = serde_json::to_string_pretty(record).expect("json") + "\n";
    crate::write_whole(path, text.as_bytes()).map_err(io(path))
}

/// `--scheduler slurm`: the cases not completed submitted as a job array, and the tables'
/// job after it; recorded in DIR/slurm.jobs/submitted.json. Refused while jobs of an earlier
/// submission are queued or running (their cases would be submitted twice).
fn submit(
    a: &SweepArgs,
    s: &mut Scheduler,
    scheduler: BatchScheduler,
    lock: File,
    out: &mut dyn Write,
) -> Result<Swept, SweepError> {
    let BatchScheduler::Slurm = scheduler;
    write_tables(
        &a.out,
        &mut s.cases,
        &mut s.rows,
        s.campaign,
        s.kept.as_deref(),
    )?;
    let todo: Vec<usize> = (0..s.cases.len())
        .filter(|&k| matches!(s.cases[k].state, State::Pending(_)))
        .collect();
    let completed = s.count(|c| *c == State::Completed);
    let failed = s.count(|c| matches!(c, State::Failed(_)));
    let done = Swept {
        completed,
        failed,
        signal: None,
    };
    if todo.is_empty() {
        writeln!(
            out,
            "nothing to submit: {completed} of {} cases completed, {failed} failed{}; {}/results.csv",
            s.cases.len(),
            if failed > 0 { " (--retry-failed submits them again)" } else { "" },
            a.out.display()
        )
        .map_err(super::OutputError)?;
        return Ok(done);
    }
    let campaign = absolute(&a.campaign)?;
    let dir = absolute(&a.out)?;
    let jobs_dir = dir.join(JOBS_DIR);
    let record_path = jobs_dir.join("submitted.json");
    let mut record: Vec<Value> = std::fs::read_to_string(&record_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let cpus = s
        .cases
        .iter()
        .map(|c| {
            let f = c.scene.fluid.as_ref().map_or(1, |f| f.threads);
            let t = c.scene.filaments.as_ref().map_or(1, |f| f.threads);
            f.max(t)
        })
        .max()
        .unwrap_or(1);
    let [array, collect] = slurm_scripts(&campaign, &dir, &s.cases, cpus, a.retry_failed)?;
    std::fs::create_dir_all(&jobs_dir).map_err(io(&jobs_dir))?;
    let (array_path, collect_path) = (jobs_dir.join("array.sh"), jobs_dir.join("collect.sh"));
    for (p, text) in [(&array_path, &array), (&collect_path, &collect)] {
        crate::write_whole(p, text.as_bytes()).map_err(io(p))?;
    }
    // The tasks hold DIR beside each other: this sweep lets go of it first.
    drop(lock);
    let indices: Vec<String> = todo.iter().map(|k| k.to_string()).collect();
    let names: Vec<&str> = todo.iter().map(|&k| s.cases[k].name.as_str()).collect();
    let mut args = vec![
        format!(
            "--array={}{}",
            indices.join(","),
            a.jobs.map_or(String::new(), |j| format!("%{j}"))
        ),
        format!("--output={}/task-%A_%a.log", jobs_dir.display()),
    ];
    args.extend(a.sbatch.iter().cloned());
    args.push(array_path.display().to_string());
    let array_job = sbatch(&args)?;
    // Recorded at once: should the second sbatch fail, the array is known.
    record.push(json!({
        "submitted_unix": std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        "array_job": array_job,
        "collect_job": null,
        "tasks": todo,
        "cases": names,
        "sbatch": a.sbatch,
    }));
    write_record(&record_path, &record)?;
    let mut args = vec![format!("--output={}/collect-%j.log", jobs_dir.display())];
    args.extend(a.sbatch.iter().cloned());
    // After the options given: the tables wait for the array whatever they say.
    args.push(format!("--dependency=afterany:{array_job}"));
    args.push(collect_path.display().to_string());
    let collect_job = sbatch(&args).map_err(|e| match e {
        SweepError::Submit { command, why } => SweepError::Submit {
            command,
            why: format!(
                "{why}; the job array {array_job} is submitted: once it ends, `cosim sweep \
                 {} --out {} --collect` writes the tables",
                a.campaign.display(),
                a.out.display()
            ),
        },
        e => e,
    })?;
    if let Some(last) = record.last_mut() {
        last["collect_job"] = json!(collect_job);
    }
    write_record(&record_path, &record)?;
    writeln!(
        out,
        "submitted {} case{} as SLURM job array {array_job} (tasks {}: {}), and job \
         {collect_job} after it for the tables; `squeue -j {array_job},{collect_job}` \
         shows them, {} has their logs, and running this again once they have ended submits \
         what they leave unfinished",
        todo.len(),
        if todo.len() == 1 { "" } else { "s" },
        indices.join(","),
        names.join(", "),
        jobs_dir.display()
    )
    .map_err(super::OutputError)?;
    Ok(done)
}

/// A progress line: best effort, so that a closed output (a terminal gone, `| head`) cannot
/// stop a campaign.
fn say(out: &mut dyn Write, line: String) {
    let _ = writeln!(out, "{line}");
}

/// The row of a completed case whose records could not be analysed, saying why.
fn failed_analysis(c: &Case, why: &str) -> serde_json::Map<String, Value> {
    let run = CaseRun {
        name: c.name.clone(),
        status: format!("completed; analysis failed: {why}"),
        segments: read_segments(&c.dir).len(),
        joined: Joined::default(),
        wall_seconds: 0.0,
        steps: c.scene.run.steps,
        ended: None,
    };
    sweep::row(&c.scene, &run, None, None, 0)
}

fn fmt(v: &Value) -> String {
    v.as_f64().map_or("-".into(), |x| format!("{x:.4}"))
}

/// Ask a `cosim run` to stop cleanly (it finalises its records and summary).
fn terminate(pid: u32) {
    if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(p, rustix::process::Signal::TERM);
    }
}

/// Rewrite results.csv, results.json and progress.json: a row per case, analysed once it
/// completed; the others' rows say where they stand.
fn write_tables(
    out: &Path,
    cases: &mut [Case],
    rows: &mut [Option<serde_json::Map<String, Value>>],
    campaign: &Campaign,
    kept: Option<&Path>,
) -> Result<(), SweepError> {
    let mut table = vec![];
    let mut progress = vec![];
    for (c, r) in cases.iter().zip(rows.iter_mut()) {
        if r.is_none() && c.state == State::Completed {
            let row = analyse(c, campaign).map_or_else(|e| failed_analysis(c, &e), |r| r.0);
            if let Some(k) = kept {
                keep(k, c, &row)?;
            }
            *r = Some(row);
        }
        let row = match r {
            Some(r) if c.state == State::Completed => r.clone(),
            _ => {
                let run = CaseRun {
                    name: c.name.clone(),
                    status: state_word(&c.state),
                    segments: read_segments(&c.dir).len(),
                    joined: Joined::default(),
                    wall_seconds: 0.0,
                    steps: 0,
                    ended: None,
                };
                sweep::row(&c.scene, &run, None, None, 0)
            }
        };
        table.push(row);
        let p = c.progress();
        progress.push(json!({
            "case": c.name,
            "state": state_word(&c.state),
            "step": p.map(|p| p.0),
            "steps": c.scene.run.steps,
            "steps_per_second": p.map(|p| p.1),
        }));
    }
    let files = [
        ("results.csv", sweep::csv(&table)),
        (
            "results.json",
            serde_json::to_string_pretty(&table).expect("json"),
        ),
        (
            "progress.json",
            serde_json::to_string_pretty(&progress).expect("json"),
        ),
    ];
    for (name, text) in files {
        let path = out.join(name);
        crate::write_whole(&path, text.as_bytes()).map_err(io(&path))?;
    }
    Ok(())
}
