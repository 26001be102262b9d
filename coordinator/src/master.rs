//! The master algorithm over a transport: nodes are separate processes (iceoryx2) or threads
//! (in-process transport); the coordinator grants every step to all nodes, waits for every
//! report (lockstep), watches the nodes (exit, hang, fault), records, and stops cleanly.

use crate::record::Recorder;
use crate::{StepRecord, Timing};
use filament_node::component::NODES;
use interfaces::lifecycle::Convergence;
use interfaces::lifecycle::{check_connections, ModelDescription};
use interfaces::ports::{
    names, Command, CommandKind, Fault, Header, Marker, Report, Vec3, ITERATIVE,
};
use interfaces::transport::{Publisher, Subscriber, Transport, TransportError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A running node as the coordinator sees it.
pub trait NodeHandle {
    fn name(&self) -> &str;
    /// Err with the cause when the node is gone.
    fn check(&mut self) -> Result<(), String>;
    /// Make sure it is gone: wait up to `grace`, then kill.
    fn stop(&mut self, grace: Duration);
    /// Where it runs (process id, core), for the summary.
    fn placement(&self) -> serde_json::Value;
    /// The node's peak resident memory so far (bytes), where it is a process of its own.
    fn peak_memory(&self) -> Option<u64> {
        None
    }
    /// What can be seen of a node that does not answer (a launched node: its ranks that are
    /// stopped), to add to the report that it hung.
    fn why_hung(&self) -> Option<String> {
        None
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub run_id: u64,
    /// The step the run starts from (0, or the step of the checkpoint it restarts from).
    pub start_step: u64,
    /// The nodes restore the states they were given before initialising.
    pub restore: bool,
    /// Write a checkpoint every this many steps, into `checkpoint_dir`.
    pub checkpoint_every: Option<u64>,
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// The scene, stored in each checkpoint's description so that a restart can check it.
    pub scene_toml: String,
    /// Longest wait for a node's start-up (its model description).
    pub startup_timeout: Duration,
    /// Longest wait for a step's reports: beyond it a node is declared hung.
    pub step_timeout: Duration,
    pub steps: u64,
    pub dt: f64,
    /// Steps between records, and what they hold (`scene::Record::shapes_at`).
    pub record: interfaces::scene::Record,
    /// The scene's coupling scheme.
    pub coupling: interfaces::coupling::CouplingScene,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    Completed,
    /// Stopped by a signal (SIGINT, SIGTERM, SIGHUP).
    Interrupted,
    /// A node failed: which, at which step, why.
    Failed {
        node: String,
        step: u64,
        cause: String,
    },
}

#[derive(Debug, Clone)]
pub struct Outcome {
    pub ending: Ending,
    pub steps_completed: u64,
    pub records: u64,
    /// Per node: its times summed over the steps.
    pub timings: Vec<(String, Timing)>,
    pub last: StepRecord,
    pub last_nodes: Vec<Vec3>,
    /// Wall time of the step loop alone (start-up and initialisation excluded).
    pub loop_seconds: f64,
    /// Of it, the time spent writing records to run.mcap.
    pub recording_seconds: f64,
    /// Where each node ran, taken once all had started.
    pub placement: Vec<(String, serde_json::Value)>,
    /// Each node's model, as its description says.
    pub models: Vec<(String, String)>,
    /// Each node's peak resident memory (bytes), taken before it was stopped.
    pub peak_memory: Vec<(String, Option<u64>)>,
    /// Steps committed without converging (`on_divergence = "continue"`).
    pub unconverged_steps: u64,
    /// Coupling iterations over all steps of this run, and the most in one step.
    pub coupling_iterations: u64,
    pub coupling_max_iterations: u32,
    /// Snapshots written (one a node that can, every `record.fields_every` steps).
    pub snapshots: u64,
}

struct Side<T: Transport> {
    name: String,
    control: T::Pub<Command>,
    report: T::Sub<Report>,
    describe: T::Sub<u8>,
    description: Option<ModelDescription>,
    timing: Timing,
}

const POLL: Duration = Duration::from_millis(100);

fn fail(node: &str, step: u64, cause: impl Into<String>) -> Ending {
    Ending::Failed {
        node: node.into(),
        step,
        cause: cause.into(),
    }
}

/// Why a wait ended without its message when a stop was asked for (a signal): the run then
/// ends as interrupted, also in the middle of start-up or of a hung step.
const INTERRUPTED: &str = "interrupted by a signal";

/// How long a wait goes on after a stop was asked for: a step under way may end, so that the
/// run stops between steps (with a checkpoint), but a hung one does not hold the stop.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Wait for the next message on `sub`, in slices of [`POLL`], checking `handle` and `stop`
/// between them (a stop ends the wait [`STOP_GRACE`] after it is first seen).
fn wait<T, S: Subscriber<T>, R>(
    sub: &mut S,
    handle: &mut dyn NodeHandle,
    timeout: Duration,
    stop: Option<&AtomicBool>,
    read: impl FnOnce(&Header, &[T]) -> R,
) -> Result<R, String>
where
    T: interfaces::transport::Element,
{
    let deadline = Instant::now() + timeout;
    let mut stopped: Option<Instant> = None;
    loop {
        match sub.receive(POLL.min(deadline.saturating_duration_since(Instant::now()))) {
            Ok((h, s)) => return Ok(read(&h, &s)),
            Err(TransportError::Timeout { .. }) => {
                if stop.is_some_and(|s| s.load(Ordering::SeqCst))
                    && stopped.get_or_insert_with(Instant::now).elapsed() >= STOP_GRACE
                {
                    return Err(INTERRUPTED.into());
                }
                handle.check()?;
                if Instant::now() >= deadline {
                    let seen = handle
                        .why_hung()
                        .map_or(String::new(), |w| format!(" ({w})"));
                    return Err(format!("no answer within {timeout:?}: hung{seen}"));
                }
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// Open the coordinator's ports for `nodes` (before any node starts, so nothing it sends at
/// start-up is missed).
pub struct Ports<T: Transport> {
    sides: Vec<Side<T>>,
    shapes: Option<T::Sub<Vec3>>,
    markers: Option<MarkerTaps<T>>,
}

/// The coordinator's extra subscriptions to the coupling ports, for recording the marker
/// arrays (a further subscriber of a shared-memory port costs no copy), with the latest of each.
pub struct MarkerTaps<T: Transport> {
    markers_sub: T::Sub<Marker>,
    forces_sub: T::Sub<Vec3>,
    velocities_sub: T::Sub<Vec3>,
    pub markers: Vec<Marker>,
    pub forces: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
}

impl<T: Transport> Ports<T> {
    /// `with_shapes`: subscribe to the filament nodes; `with_markers`: to the coupling ports.
    pub fn open(
        t: &T,
        nodes: &[&str],
        with_shapes: bool,
        with_markers: bool,
    ) -> Result<Ports<T>, TransportError> {
        let mut sides = Vec::new();
        for n in nodes {
            sides.push(Side {
                name: n.to_string(),
                control: t.publisher::<Command>(&names::control(n), 1)?,
                report: t.subscriber::<Report>(&names::report(n))?,
                describe: t.subscriber::<u8>(&names::describe(n))?,
                description: None,
                timing: Timing::default(),
            });
        }
        let shapes = if with_shapes {
            Some(t.subscriber::<Vec3>(NODES)?)
        } else {
            None
        };
        let markers = if with_markers {
            Some(MarkerTaps {
                markers_sub: t.subscriber::<Marker>(names::MARKERS)?,
                forces_sub: t.subscriber::<Vec3>(names::MARKER_FORCES)?,
                velocities_sub: t.subscriber::<Vec3>(names::MARKER_VELOCITIES)?,
                markers: vec![],
                forces: vec![],
                velocities: vec![],
            })
        } else {
            None
        };
        Ok(Ports {
            sides,
            shapes,
            markers,
        })
    }
}

fn command(side: &mut Side<impl Transport>, run_id: u64, c: Command) -> Result<(), String> {
    let header = Header {
        run_id,
        step: c.step,
        time: c.time,
        dt: c.dt,
        ..Header::default()
    };
    side.control
        .publish_slice(header, &[c])
        .map_err(|e| e.to_string())
}

/// Send `c` to one node and wait for its answer, a fault in it failing the run as `what`.
fn ask<T: Transport>(
    side: &mut Side<T>,
    h: &mut dyn NodeHandle,
    opts: &Options,
    c: Command,
    what: &str,
) -> Result<(), Ending> {
    let step = c.step;
    command(side, opts.run_id, c).map_err(|e| fail(&side.name, step, e))?;
    let r = wait(&mut side.report, h, opts.step_timeout, None, |_, s| s[0])
        .map_err(|e| fail(&side.name, step, format!("{what}: {e}")))?;
    if r.code != Fault::Ok as u32 {
        return Err(fail(&side.name, step, format!("{what}: {}", r.message())));
    }
    Ok(())
}

/// Every node writes its state after `step` steps; then the coordinator writes
/// `checkpoint-<step>.json` naming them (a restart reads only complete checkpoints).
fn checkpoint<T: Transport>(
    ports: &mut Ports<T>,
    handles: &mut [Box<dyn NodeHandle>],
    opts: &Options,
    step: u64,
    dir: &std::path::Path,
) -> Result<(), Ending> {
    let mut states = serde_json::Map::new();
    for (side, h) in ports.sides.iter_mut().zip(handles.iter_mut()) {
        let c = Command {
            kind: CommandKind::Checkpoint as u32,
            step,
            ..Command::default()
        };
        ask(side, h.as_mut(), opts, c, "checkpoint")?;
        // Named relative to the checkpoint (a moved directory restarts), with its size and
        // checksum (a restart refuses any other bytes).
        let name = format!("{}-{step}.state", side.name);
        let bytes = std::fs::read(dir.join(&name))
            .map_err(|e| fail(&side.name, step, format!("checkpoint: {name}: {e}")))?;
        states.insert(
            side.name.clone(),
            serde_json::json!({
                "file": name, "bytes": bytes.len(), "sha256": crate::checkpoint::sha256(&bytes),
            }),
        );
    }
    let description = serde_json::json!({
        "format": crate::checkpoint::FORMAT,
        "step": step, "run_id": format!("{:x}", opts.run_id), "states": states,
        "scene_sha256": crate::checkpoint::sha256(opts.scene_toml.as_bytes()),
        "scene": opts.scene_toml,
    });
    let path = dir.join(format!("checkpoint-{step}.json"));
    crate::write_whole(
        &path,
        serde_json::to_string_pretty(&description)
            .expect("json")
            .as_bytes(),
    )
    .map_err(|e| fail("coordinator", step, format!("{}: {e}", path.display())))
}

/// Every node that can writes its snapshot after `step` steps into `dir`; the coordinator
/// records each in run.mcap, writes it as a VTK file into `dir/snapshots/` and rewrites
/// `dir/run.pvd` (crate::vtk). Returns how many it wrote.
fn snapshot<T: Transport>(
    ports: &mut Ports<T>,
    handles: &mut [Box<dyn NodeHandle>],
    opts: &Options,
    step: u64,
    dir: &std::path::Path,
    recorder: &mut Option<&mut Recorder>,
) -> Result<u64, Ending> {
    let mut written = 0;
    let time = step as f64 * opts.dt;
    for (side, h) in ports.sides.iter_mut().zip(handles.iter_mut()) {
        if !side
            .description
            .as_ref()
            .is_some_and(|d| d.capabilities.can_snapshot)
        {
            continue;
        }
        let c = Command {
            kind: CommandKind::Snapshot as u32,
            step,
            time,
            dt: opts.dt,
            ..Command::default()
        };
        ask(side, h.as_mut(), opts, c, "snapshot")?;
        let file = dir.join(format!("{}-{step}.snapshot", side.name));
        let taken = take_snapshot(&file, &side.name, step, time, dir, recorder);
        // The node's file is the coordinator's to remove, whatever became of it.
        let _ = std::fs::remove_file(&file);
        taken?;
        written += 1;
    }
    if written > 0 {
        crate::vtk::write_pvd(dir, opts.dt)
            .map_err(|e| fail("coordinator", step, format!("run.pvd: {e}")))?;
    }
    Ok(written)
}

/// Read the snapshot `file` that `node` wrote after `step`, record it and write its VTK file.
fn take_snapshot(
    file: &std::path::Path,
    node: &str,
    step: u64,
    time: f64,
    dir: &std::path::Path,
    recorder: &mut Option<&mut Recorder>,
) -> Result<(), Ending> {
    let bad = |e: String| fail(node, step, format!("snapshot {}: {e}", file.display()));
    let bytes = std::fs::read(file).map_err(|e| bad(e.to_string()))?;
    let s = interfaces::snapshot::Snapshot::from_bytes(&bytes).map_err(|e| bad(e.to_string()))?;
    if s.node != node || s.step != step {
        return Err(bad(format!(
            "it is {}'s of step {}, asked of {node} at step {step}",
            s.node, s.step
        )));
    }
    if let Some(r) = recorder.as_deref_mut() {
        r.record_snapshot(time, &bytes)
            .map_err(|e| fail("coordinator", step, format!("recording: {e}")))?;
    }
    crate::vtk::write(dir, &s)
        .map(|_| ())
        .map_err(|e| fail("coordinator", step, format!("snapshot: {e}")))
}

/// Drive a run to its end. `handles[k]` is the node of `ports` side k.
pub fn drive<T: Transport>(
    ports: &mut Ports<T>,
    handles: &mut [Box<dyn NodeHandle>],
    opts: &Options,
    mut recorder: Option<&mut Recorder>,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Outcome {
    let mut out = Outcome {
        ending: Ending::Completed,
        steps_completed: 0,
        records: 0,
        timings: vec![],
        last: StepRecord::default(),
        last_nodes: vec![],
        loop_seconds: 0.0,
        recording_seconds: 0.0,
        placement: vec![],
        models: vec![],
        peak_memory: vec![],
        unconverged_steps: 0,
        coupling_iterations: 0,
        coupling_max_iterations: 0,
        snapshots: 0,
    };
    let inner = drive_inner(
        ports,
        handles,
        opts,
        &mut recorder,
        interrupted,
        progress,
        &mut out,
    );
    out.ending = match inner {
        Ok(e) => e,
        Err(Ending::Failed { cause, .. }) if cause.ends_with(INTERRUPTED) => Ending::Interrupted,
        Err(e) => e,
    };
    out.peak_memory = handles
        .iter()
        .map(|h| (h.name().to_string(), h.peak_memory()))
        .collect();
    // Stop every node: a Stop command (ignored by a dead one), then make sure.
    for (side, h) in ports.sides.iter_mut().zip(handles.iter_mut()) {
        let stop = Command {
            kind: CommandKind::Stop as u32,
            step: out.steps_completed,
            ..Command::default()
        };
        if h.check().is_ok() && command(side, opts.run_id, stop).is_ok() {
            let _ = wait(
                &mut side.report,
                h.as_mut(),
                Duration::from_secs(2),
                None,
                |_, _| (),
            );
        }
        h.stop(Duration::from_secs(2));
    }
    out.timings = ports
        .sides
        .iter()
        .map(|s| (s.name.clone(), s.timing))
        .collect();
    out
}

/// How the steps are coupled: implicit (iterated) or not, and the node that measures the
/// convergence.
struct SchemeSetup {
    /// Some node has coupling ports.
    coupled: bool,
    implicit: bool,
    measuring: Option<usize>,
    fluid: Option<usize>,
    filaments: Option<usize>,
}

/// One step's iterations over the transport.
struct MasterStep<'a, T: Transport> {
    ports: &'a mut Ports<T>,
    handles: &'a mut [Box<dyn NodeHandle>],
    opts: &'a Options,
    interrupted: &'a AtomicBool,
    step: u64,
    record: &'a mut StepRecord,
    last_nodes: &'a mut Vec<Vec3>,
    scheme: &'a SchemeSetup,
    /// Where every exchanged message goes, with `record.markers` (for `cosim replay`).
    exchange: Option<&'a mut Recorder>,
}

/// Record the messages the taps hold: the filaments' outputs of iteration `iteration` of
/// `step` (or of initialisation: None) and the fluid's answer to them.
fn record_exchange<T: Transport>(
    r: &mut Recorder,
    time: f64,
    step: u64,
    iteration: Option<u32>,
    m: &MarkerTaps<T>,
    nodes: &[Vec3],
) -> Result<(), String> {
    use crate::record::{marker_floats, vec3_floats as flat, Exchanged};
    let mut messages = vec![
        (Exchanged::Nodes, flat(nodes)),
        (Exchanged::Markers, marker_floats(&m.markers)),
        (Exchanged::MarkerVelocities, flat(&m.velocities)),
    ];
    if iteration.is_some() {
        messages.insert(1, (Exchanged::MarkerForces, flat(&m.forces)));
    }
    for (port, values) in messages {
        r.record_exchange(time, step, iteration, port, &values)
            .map_err(|e| format!("recording: {e}"))?;
    }
    Ok(())
}

impl<T: Transport> crate::coupling::Iterations for MasterStep<'_, T> {
    type Error = Ending;

    /// Grant iteration k of the step to every node, take every report (the diagnostics of the
    /// last iteration are the step's; the timings add up), and read the recorded ports.
    fn take(&mut self, k: u32) -> Result<(), Ending> {
        let (n, opts, interrupted) = (self.step, self.opts, self.interrupted);
        let ports = &mut *self.ports;
        let handles = &mut *self.handles;
        let grant = Command {
            kind: CommandKind::Step as u32,
            reserved: k | if self.scheme.implicit { ITERATIVE } else { 0 },
            step: n,
            time: n as f64 * opts.dt,
            dt: opts.dt,
        };
        for side in ports.sides.iter_mut() {
            command(side, opts.run_id, grant).map_err(|e| fail(&side.name, n, e))?;
        }
        let record = &mut *self.record;
        for (j, (side, h)) in ports.sides.iter_mut().zip(handles.iter_mut()).enumerate() {
            let r = wait(
                &mut side.report,
                h.as_mut(),
                opts.step_timeout,
                Some(interrupted),
                |_, s| s[0],
            )
            .map_err(|e| fail(&side.name, n, e))?;
            if r.step != n || r.kind != CommandKind::Step as u32 {
                return Err(fail(
                    &side.name,
                    n,
                    format!("answered step {} kind {} to step {n}", r.step, r.kind),
                ));
            }
            if r.code != Fault::Ok as u32 {
                let kind = match Fault::from_code(r.code) {
                    Some(Fault::NonFinite) => "non-finite values",
                    Some(Fault::Unstable) => "unstable",
                    _ => "error",
                };
                let at = if k > 0 {
                    format!(" (iteration {k})")
                } else {
                    String::new()
                };
                return Err(fail(&side.name, n, format!("{kind}{at}: {}", r.message())));
            }
            let d = side.description.as_ref().expect("described");
            let values: Vec<(String, f64)> = d.diagnostics.iter().cloned().zip(r.values).collect();
            let t = Timing::of(&r);
            side.timing += t;
            match record
                .timings
                .iter_mut()
                .find(|(name, _)| *name == side.name)
            {
                Some((_, sum)) => *sum += t,
                None => record.timings.push((side.name.clone(), t)),
            }
            // The step record files diagnostics by role, found by the ports (not the name).
            if Some(j) == self.scheme.fluid {
                record.fluid = values;
            } else {
                record.filaments = values;
            }
        }
        let (fluid_handle, filament_handle) = (self.scheme.fluid, self.scheme.filaments);
        if let (Some(sub), Some(k)) = (&mut ports.shapes, filament_handle) {
            let nodes = &mut *self.last_nodes;
            wait(
                sub,
                handles[k].as_mut(),
                opts.step_timeout,
                Some(interrupted),
                |_, s| {
                    nodes.clear();
                    nodes.extend_from_slice(s);
                },
            )
            .map_err(|e| fail(&ports.sides[k].name, n, e))?;
        }
        if let (Some(m), Some(kf), Some(kl)) = (&mut ports.markers, fluid_handle, filament_handle) {
            let to = opts.step_timeout;
            let (fluid_name, filament_name) = (&ports.sides[kf].name, &ports.sides[kl].name);
            fn copy_into<E: Copy>(dst: &mut Vec<E>) -> impl FnOnce(&Header, &[E]) + '_ {
                move |_, s| {
                    dst.clear();
                    dst.extend_from_slice(s);
                }
            }
            wait(
                &mut m.forces_sub,
                handles[kl].as_mut(),
                to,
                Some(interrupted),
                copy_into(&mut m.forces),
            )
            .map_err(|e| fail(filament_name, n, e))?;
            wait(
                &mut m.markers_sub,
                handles[kl].as_mut(),
                to,
                Some(interrupted),
                copy_into(&mut m.markers),
            )
            .map_err(|e| fail(filament_name, n, e))?;
            wait(
                &mut m.velocities_sub,
                handles[kf].as_mut(),
                to,
                Some(interrupted),
                copy_into(&mut m.velocities),
            )
            .map_err(|e| fail(fluid_name, n, e))?;
            if let Some(r) = self.exchange.as_deref_mut() {
                let t = (n + 1) as f64 * opts.dt;
                record_exchange(r, t, n, Some(k), m, self.last_nodes)
                    .map_err(|e| fail("coordinator", n, e))?;
            }
        }
        Ok(())
    }

    /// Ask the measuring node for the convergence measure of the iteration just taken.
    fn converge(&mut self) -> Result<Convergence, Ending> {
        let n = self.step;
        let k = self
            .scheme
            .measuring
            .expect("an implicit scheme has a measuring node");
        let side = &mut self.ports.sides[k];
        let c = Command {
            kind: CommandKind::Converge as u32,
            step: n,
            time: n as f64 * self.opts.dt,
            dt: self.opts.dt,
            ..Command::default()
        };
        command(side, self.opts.run_id, c).map_err(|e| fail(&side.name, n, e))?;
        let r = wait(
            &mut side.report,
            self.handles[k].as_mut(),
            self.opts.step_timeout,
            Some(self.interrupted),
            |_, s| s[0],
        )
        .map_err(|e| fail(&side.name, n, format!("converge: {e}")))?;
        if r.code != Fault::Ok as u32 || r.kind != CommandKind::Converge as u32 {
            return Err(fail(&side.name, n, format!("converge: {}", r.message())));
        }
        // The measure is the node's compute of the step too (it publishes nothing).
        let t = Timing::of(&r);
        side.timing += t;
        if let Some((_, sum)) = self
            .record
            .timings
            .iter_mut()
            .find(|(n, _)| *n == side.name)
        {
            *sum += t;
        }
        Ok(Convergence {
            residual: r.values[0],
            absolute: r.values[1],
            columns: r.values[2] as usize,
        })
    }

    fn diverged(&self, step: &crate::coupling::CouplingStep, tolerance: f64) -> Ending {
        let k = self
            .scheme
            .measuring
            .expect("an implicit scheme has a measuring node");
        fail(
            &self.ports.sides[k].name,
            self.step,
            crate::coupling::divergence_message(step, tolerance),
        )
    }
}

/// Whether the steps iterate, and which node measures: implicit coupling needs every coupled
/// node to iterate (refused by name otherwise) and one node that measures the convergence.
fn scheme_setup<T: Transport>(ports: &Ports<T>, opts: &Options) -> Result<SchemeSetup, Ending> {
    let described = |k: usize| ports.sides[k].description.as_ref().expect("described");
    // Roles by the ports a node describes, not by its name: the fluid answers the marker
    // velocities, the filaments publish their nodes.
    let fluid = ports.sides.iter().position(|s| {
        s.description.as_ref().is_some_and(|d| {
            d.port(names::MARKER_VELOCITIES)
                .is_some_and(|p| p.causality == interfaces::lifecycle::Causality::Output)
        })
    });
    let filaments = ports.sides.iter().position(|s| {
        s.description.as_ref().is_some_and(|d| {
            d.port(NODES)
                .is_some_and(|p| p.causality == interfaces::lifecycle::Causality::Output)
        })
    });
    // Uncoupled (a fluid alone), the fluid is the node that is not the filaments'.
    let fluid = fluid.or_else(|| (0..ports.sides.len()).find(|&k| Some(k) != filaments));
    let coupled: Vec<usize> = (0..ports.sides.len())
        .filter(|&k| !described(k).ports.is_empty())
        .collect();
    let measuring = coupled
        .iter()
        .copied()
        .find(|&k| described(k).capabilities.measures_convergence);
    let implicit = opts.coupling.is_implicit() && measuring.is_some();
    if implicit {
        for &k in &coupled {
            if !described(k).capabilities.can_iterate {
                return Err(fail(
                    &ports.sides[k].name,
                    0,
                    "the scene's coupling is implicit ([coupling] scheme = \"implicit\", the \
                     default), but this node cannot iterate within a step (can_iterate = false \
                     in its model description): give scheme = \"explicit\", or a node that can",
                ));
            }
        }
    }
    Ok(SchemeSetup {
        coupled: !coupled.is_empty(),
        implicit,
        measuring: if implicit { measuring } else { None },
        fluid,
        filaments,
    })
}

/// Why a part of the protocol ended the run, as a type: the part, the node and step it
/// concerns, and what went wrong. Every one becomes [`Ending::Failed`] with the same words.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum Failure {
    /// Start-up: a node's model description did not come.
    #[error("start-up: {cause}")]
    NoDescription { node: String, cause: String },
    #[error("unreadable model description: {cause}")]
    UnreadableDescription { node: String, cause: String },
    #[error(
        "its model description is named {got:?}: a node started as {node:?} must describe \
         itself by that name (docs/ports.md)"
    )]
    Misnamed { node: String, got: String },
    /// Start-up: an input that no output feeds, or of another type or size.
    #[error("{0}")]
    Connections(interfaces::lifecycle::LifecycleError),
    /// Initialisation: the command, its answer, or the initial outputs.
    #[error("initialisation: {cause}")]
    NoInitialisation { node: String, cause: String },
    #[error("{cause}")]
    InitialisationRefused { node: String, cause: String },
    #[error("{cause}")]
    InitialOutputs { node: String, cause: String },
    /// Writing run.mcap.
    #[error("recording: {cause}")]
    Recording { step: u64, cause: String },
    /// A step's iterations, a checkpoint or a snapshot (already named by node and step).
    #[error("{0:?}")]
    Step(Ending),
}

impl From<Failure> for Ending {
    fn from(f: Failure) -> Ending {
        let cause = match &f {
            Failure::Step(_) => String::new(),
            _ => f.to_string(),
        };
        match f {
            Failure::NoDescription { node, .. }
            | Failure::UnreadableDescription { node, .. }
            | Failure::Misnamed { node, .. }
            | Failure::NoInitialisation { node, .. }
            | Failure::InitialisationRefused { node, .. }
            | Failure::InitialOutputs { node, .. } => fail(&node, 0, cause),
            Failure::Connections(_) => fail("coordinator", 0, cause),
            Failure::Recording { step, .. } => fail("coordinator", step, cause),
            Failure::Step(e) => e,
        }
    }
}

impl From<Ending> for Failure {
    fn from(e: Ending) -> Failure {
        Failure::Step(e)
    }
}

/// The protocol: start-up, initialisation, the steps. (The stop is [`drive`]'s, whatever
/// ended the run.)
fn drive_inner<T: Transport>(
    ports: &mut Ports<T>,
    handles: &mut [Box<dyn NodeHandle>],
    opts: &Options,
    recorder: &mut Option<&mut Recorder>,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(u64),
    out: &mut Outcome,
) -> Result<Ending, Ending> {
    let mut master = Master {
        ports,
        handles,
        opts,
        recorder,
        interrupted,
        out,
    };
    master.start_up()?;
    let scheme = master.initialise()?;
    Ok(master.run_steps(&scheme, progress)?)
}

/// What every part of the protocol works with: the nodes' ports and handles, the options,
/// the recorder, the stop flag and the outcome it fills in.
struct Master<'a, 'r, T: Transport> {
    ports: &'a mut Ports<T>,
    handles: &'a mut [Box<dyn NodeHandle>],
    opts: &'a Options,
    recorder: &'a mut Option<&'r mut Recorder>,
    interrupted: &'a AtomicBool,
    out: &'a mut Outcome,
}

impl<T: Transport> Master<'_, '_, T> {
    /// Start-up: every node's model description (named as the node was started), then the
    /// connections between them; the models and placements go to the outcome.
    fn start_up(&mut self) -> Result<(), Failure> {
        let (ports, handles, opts) = (&mut *self.ports, &mut *self.handles, self.opts);
        let (interrupted, out) = (self.interrupted, &mut *self.out);
        for (side, h) in ports.sides.iter_mut().zip(handles.iter_mut()) {
            let node = side.name.clone();
            let d = wait(
                &mut side.describe,
                h.as_mut(),
                opts.startup_timeout,
                Some(interrupted),
                |_, s| serde_json::from_slice::<ModelDescription>(s),
            )
            .map_err(|cause| Failure::NoDescription {
                node: node.clone(),
                cause,
            })?
            .map_err(|e| Failure::UnreadableDescription {
                node: node.clone(),
                cause: e.to_string(),
            })?;
            if d.name != side.name {
                return Err(Failure::Misnamed { node, got: d.name });
            }
            side.description = Some(d);
        }
        let descriptions: Vec<&ModelDescription> = ports
            .sides
            .iter()
            .map(|s| s.description.as_ref().expect("described"))
            .collect();
        check_connections(&descriptions).map_err(Failure::Connections)?;
        out.models = ports
            .sides
            .iter()
            .map(|s| {
                let d = s.description.as_ref().expect("described");
                (s.name.clone(), d.model.clone())
            })
            .collect();
        out.placement = handles
            .iter()
            .map(|h| (h.name().to_string(), h.placement()))
            .collect();
        Ok(())
    }

    /// Initialisation: every node initialised (producers of initial outputs first: nodes with no
    /// initial inputs), the initial outputs taken (the nodes, and the markers and their velocities
    /// where they are tapped), and the coupling scheme set up.
    fn initialise(&mut self) -> Result<SchemeSetup, Failure> {
        let (ports, handles, opts) = (&mut *self.ports, &mut *self.handles, self.opts);
        let (recorder, interrupted, out) = (&mut *self.recorder, self.interrupted, &mut *self.out);
        let mut order: Vec<usize> = (0..ports.sides.len()).collect();
        order.sort_by_key(|&k| {
            let d = ports.sides[k].description.as_ref().expect("described");
            d.ports
                .iter()
                .any(|p| p.initial && p.causality == interfaces::lifecycle::Causality::Input)
        });
        for k in order {
            let side = &mut ports.sides[k];
            let node = side.name.clone();
            let h = handles[k].as_mut();
            let init = Command {
                kind: CommandKind::Initialise as u32,
                reserved: if opts.restore {
                    interfaces::ports::RESTORE
                } else {
                    0
                },
                step: opts.start_step,
                time: opts.start_step as f64 * opts.dt,
                dt: opts.dt,
            };
            command(side, opts.run_id, init).map_err(|cause| Failure::InitialisationRefused {
                node: node.clone(),
                cause,
            })?;
            let r = wait(
                &mut side.report,
                h,
                opts.startup_timeout,
                Some(interrupted),
                |_, s| s[0],
            )
            .map_err(|cause| Failure::NoInitialisation {
                node: node.clone(),
                cause,
            })?;
            if r.code != Fault::Ok as u32 {
                return Err(Failure::InitialisationRefused {
                    node,
                    cause: r.message(),
                });
            }
        }
        let names: Vec<String> = ports.sides.iter().map(|s| s.name.clone()).collect();
        let initial = |k: usize, cause| Failure::InitialOutputs {
            node: names[k].clone(),
            cause,
        };
        let shape_handle = ports.sides.iter().position(|s| {
            s.description
                .as_ref()
                .is_some_and(|d| d.port(NODES).is_some())
        });
        if let (Some(sub), Some(k)) = (&mut ports.shapes, shape_handle) {
            out.last_nodes = wait(
                sub,
                handles[k].as_mut(),
                opts.step_timeout,
                Some(interrupted),
                |_, s| s.to_vec(),
            )
            .map_err(|e| initial(k, e))?;
        }
        let scheme = scheme_setup(ports, opts)?;
        if let (Some(m), Some(kf), Some(kl)) = (&mut ports.markers, scheme.fluid, scheme.filaments)
        {
            let to = opts.step_timeout;
            m.markers = wait(
                &mut m.markers_sub,
                handles[kl].as_mut(),
                to,
                Some(interrupted),
                |_, s| s.to_vec(),
            )
            .map_err(|e| initial(kl, e))?;
            m.velocities = wait(
                &mut m.velocities_sub,
                handles[kf].as_mut(),
                to,
                Some(interrupted),
                |_, s| s.to_vec(),
            )
            .map_err(|e| initial(kf, e))?;
            if let Some(r) = recorder.as_deref_mut() {
                let t = opts.start_step as f64 * opts.dt;
                record_exchange(r, t, opts.start_step, None, m, &out.last_nodes).map_err(
                    |cause| Failure::Recording {
                        step: opts.start_step,
                        cause: cause
                            .strip_prefix("recording: ")
                            .unwrap_or(&cause)
                            .to_string(),
                    },
                )?;
            }
        }
        Ok(scheme)
    }

    /// The steps, from the start step to the last: each iterated by the coupling scheme, then
    /// recorded, snapshot and checkpointed as the options ask. A stop asked between steps
    /// checkpoints (unless the last checkpoint is of this step) and ends the run as interrupted.
    fn run_steps(
        &mut self,
        scheme: &SchemeSetup,
        progress: &mut dyn FnMut(u64),
    ) -> Result<Ending, Failure> {
        let opts = self.opts;
        let loop_start = Instant::now();
        self.out.steps_completed = opts.start_step;
        for n in opts.start_step..opts.steps {
            self.out.loop_seconds = loop_start.elapsed().as_secs_f64();
            let step_start = Instant::now();
            if self.interrupted.load(Ordering::SeqCst) {
                if let (Some(every), Some(dir)) = (opts.checkpoint_every, &opts.checkpoint_dir) {
                    if n > opts.start_step && n % every != 0 {
                        checkpoint(self.ports, self.handles, opts, n, dir)?;
                    }
                }
                return Ok(Ending::Interrupted);
            }
            let record = self.step(scheme, n)?;
            self.out.steps_completed = n + 1;
            if (n + 1) % opts.record.interval == 0 || n + 1 == opts.steps {
                if let Some(r) = self.recorder.as_deref_mut() {
                    record_step(r, self.ports, opts, &record, step_start, n, self.out)?;
                }
                progress(n + 1);
            }
            self.out.last = record;
            if let (true, Some(dir)) = (opts.record.fields_at(n + 1), &opts.checkpoint_dir) {
                self.out.snapshots +=
                    snapshot(self.ports, self.handles, opts, n + 1, dir, self.recorder)?;
            }
            if let (Some(every), Some(dir)) = (opts.checkpoint_every, &opts.checkpoint_dir) {
                // And at the last step, from which a run extended (more run.steps) goes on.
                if (n + 1) % every == 0 || n + 1 == opts.steps {
                    checkpoint(self.ports, self.handles, opts, n + 1, dir)?;
                }
            }
        }
        self.out.loop_seconds = loop_start.elapsed().as_secs_f64();
        Ok(Ending::Completed)
    }

    /// Step `n`: its iterations ([`crate::coupling::run_step`] over [`MasterStep`]), their
    /// coupling record, and the step's record for the series.
    fn step(&mut self, scheme: &SchemeSetup, n: u64) -> Result<StepRecord, Failure> {
        let (ports, handles, opts) = (&mut *self.ports, &mut *self.handles, self.opts);
        let (recorder, interrupted, out) = (&mut *self.recorder, self.interrupted, &mut *self.out);
        let mut record = StepRecord {
            step: n,
            time: n as f64 * opts.dt,
            ..StepRecord::default()
        };
        let taps = ports.markers.is_some();
        let mut iterations = MasterStep {
            ports: &mut *ports,
            handles: &mut *handles,
            opts,
            interrupted,
            step: n,
            record: &mut record,
            last_nodes: &mut out.last_nodes,
            scheme,
            exchange: if taps { recorder.as_deref_mut() } else { None },
        };
        let c = crate::coupling::run_step(&opts.coupling, scheme.implicit, &mut iterations)?;
        if !c.converged {
            out.unconverged_steps += 1;
        }
        out.coupling_iterations += c.iterations as u64;
        out.coupling_max_iterations = out.coupling_max_iterations.max(c.iterations);
        if let (Some(r), true) = (recorder.as_deref_mut(), scheme.coupled) {
            r.record_coupling((n + 1) as f64 * opts.dt, n + 1, &c)
                .map_err(|e| Failure::Recording {
                    step: n,
                    cause: e.to_string(),
                })?;
        }
        if scheme.coupled {
            record.coupling = Some(c);
        }
        Ok(record)
    }
}

/// The record of step `n` (and the markers', where tapped) into run.mcap.
fn record_step<T: Transport>(
    r: &mut Recorder,
    ports: &Ports<T>,
    opts: &Options,
    record: &StepRecord,
    step_start: Instant,
    n: u64,
    out: &mut Outcome,
) -> Result<(), Failure> {
    let recording = |e: &dyn std::fmt::Display| Failure::Recording {
        step: n,
        cause: e.to_string(),
    };
    let recording_start = Instant::now();
    // The recording time so far, before this record's own.
    let coordinator = serde_json::json!({
        "step_seconds": step_start.elapsed().as_secs_f64(),
        "recording_seconds": out.recording_seconds,
    });
    r.record(
        record,
        (n + 1) as f64 * opts.dt,
        &out.last_nodes,
        opts.record.shapes_at(n + 1, opts.steps),
        &coordinator,
    )
    .map_err(|e| recording(&e))?;
    if let Some(m) = &ports.markers {
        r.record_markers(
            (n + 1) as f64 * opts.dt,
            n + 1,
            &m.markers,
            &m.velocities,
            &m.forces,
        )
        .map_err(|e| recording(&e))?;
    }
    out.recording_seconds += recording_start.elapsed().as_secs_f64();
    out.records += 1;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::lifecycle::{Capabilities, Causality, PortDescription};
    use interfaces::ports::ElementType;
    use interfaces::InProcess;

    fn description(name: &str, can_iterate: bool, measures: bool) -> ModelDescription {
        ModelDescription {
            name: name.into(),
            model: String::new(),
            ports: vec![PortDescription::coupling(
                names::MARKER_FORCES,
                Causality::Output,
                ElementType::Vec3,
                5,
                false,
            )],
            capabilities: Capabilities {
                can_substep: false,
                can_roll_back: true,
                can_iterate,
                measures_convergence: measures,
                can_snapshot: false,
            },
            diagnostics: vec![],
        }
    }

    fn options(scheme: interfaces::coupling::Scheme) -> Options {
        Options {
            run_id: 1,
            start_step: 0,
            restore: false,
            checkpoint_every: None,
            checkpoint_dir: None,
            scene_toml: String::new(),
            startup_timeout: Duration::from_secs(1),
            step_timeout: Duration::from_secs(1),
            steps: 1,
            dt: 1e-3,
            record: interfaces::scene::Record {
                interval: 1,
                ..Default::default()
            },
            coupling: interfaces::coupling::CouplingScene {
                scheme,
                ..Default::default()
            },
        }
    }

    /// Each part's failure ends the run naming the node (the coordinator for its own parts)
    /// and the step, in the words the run's summary and the user see.
    #[test]
    fn failures_name_the_node_the_step_and_what_went_wrong() {
        let cases = [
            (
                Failure::NoDescription {
                    node: "fluid".into(),
                    cause: "no message within 5s".into(),
                },
                ("fluid", 0, "start-up: no message within 5s"),
            ),
            (
                Failure::Misnamed {
                    node: "filaments".into(),
                    got: "rod".into(),
                },
                (
                    "filaments",
                    0,
                    "its model description is named \"rod\": a node started as \"filaments\" \
                     must describe itself by that name (docs/ports.md)",
                ),
            ),
            (
                Failure::NoInitialisation {
                    node: "fluid".into(),
                    cause: "gone".into(),
                },
                ("fluid", 0, "initialisation: gone"),
            ),
            (
                Failure::Recording {
                    step: 7,
                    cause: "disk full".into(),
                },
                ("coordinator", 7, "recording: disk full"),
            ),
            (
                Failure::Step(fail("filaments", 9, "non-finite")),
                ("filaments", 9, "non-finite"),
            ),
        ];
        for (f, (node, step, cause)) in cases {
            assert_eq!(Ending::from(f), fail(node, step, cause));
        }
        let e = Ending::from(Failure::Connections(
            interfaces::lifecycle::LifecycleError::Unconnected {
                node: "fluid".into(),
                port: "marker-forces".into(),
            },
        ));
        match e {
            Ending::Failed { node, step, cause } => {
                assert_eq!((node.as_str(), step), ("coordinator", 0));
                assert!(cause.contains("marker-forces"), "{cause}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn implicit_coupling_is_refused_by_name_with_a_node_that_cannot_iterate() {
        use interfaces::coupling::Scheme;
        let t = InProcess::new();
        let mut ports = Ports::open(&t, &["fluid", "filaments"], false, false).unwrap();
        ports.sides[0].description = Some(description("fluid", false, false));
        ports.sides[1].description = Some(description("filaments", true, true));
        match scheme_setup(&ports, &options(Scheme::Implicit)) {
            Err(Ending::Failed { node, step, cause }) => {
                assert_eq!((node.as_str(), step), ("fluid", 0));
                assert!(cause.contains("cannot iterate"), "{cause}");
            }
            Err(e) => panic!("{e:?}"),
            Ok(_) => panic!("accepted a node that cannot iterate"),
        }
        // The explicit scheme asks nothing of it.
        let s = scheme_setup(&ports, &options(Scheme::Explicit)).unwrap();
        assert!(!s.implicit && s.measuring.is_none());
        // Both able: implicit, measured by the node that says it measures.
        ports.sides[0].description = Some(description("fluid", true, false));
        let s = scheme_setup(&ports, &options(Scheme::Implicit)).unwrap();
        assert!(s.implicit);
        assert_eq!(s.measuring, Some(1));
    }
}
