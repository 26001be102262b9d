//! A node: one component served over a transport under the coordinator's commands. Knows the
//! step protocol and the lifecycle, nothing of the numerics; the node binaries are this loop
//! around their component, and the in-process path runs it on threads.
//!
//! Start-up: open every port of the model description, `control/<node>` and `report/<node>`,
//! publish the description as JSON on `describe/<node>`. Then, per command: `Initialise` reads
//! the initial inputs, leaves initialisation writing the initial outputs; `Step` reads every
//! input, lends every output slice to `do_step` (written in place) and sends them; `Stop`
//! terminates. Each command is answered by one report: the timings, the diagnostics, and the
//! fault (code and message) if any. A fault or an error ends the node after its report.
//! Every data message is numbered by the steps its producer has completed (the start step at
//! initialisation: 0, or the checkpoint's step on a restart), so each input port's numbers must
//! follow one another. `Checkpoint` writes the state to `<checkpoint dir>/<node>-<step>.state`;
//! an `Initialise` with `reserved = RESTORE` first restores the state given with `--restore`.

use crate::lifecycle::{
    Causality, Component, Io, LifecycleError, Lifecycled, ModelDescription, PortSlice, PortSliceMut,
};
use crate::ports::REPORT_VALUES;
use crate::ports::{names, Command, CommandKind, ElementType, Fault, Header, Marker, Report, Vec3};
use crate::transport::{Publisher, Subscriber, Transport, TransportError};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct NodeOptions {
    pub run_id: u64,
    /// Where Checkpoint commands write the state (`<node>-<step>.state`).
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// A state to restore when initialising with [`crate::ports::RESTORE`].
    pub restore: Option<std::path::PathBuf>,
    /// How long to wait for the next command before concluding the coordinator is gone.
    pub idle_timeout: Duration,
    /// How the node tells that its coordinator died: then it exits within a second instead
    /// of after the idle timeout.
    pub watch: Option<Watch>,
    /// How long to wait for an input of a granted step.
    pub input_timeout: Duration,
}

/// How a spawned node tells that its coordinator is gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Watch {
    /// Its parent, the coordinator that spawned it, is not its parent any more.
    Parent(u32),
    /// Process `pid`, started at `start` ([`process_start`]), is gone: the coordinator, where
    /// a launcher (mpirun, srun) stands between it and the node.
    Process { pid: u32, start: u64 },
}

impl Watch {
    pub fn gone(&self) -> bool {
        match *self {
            Watch::Parent(p) => std::os::unix::process::parent_id() != p,
            Watch::Process { pid, start } => process_start(pid) != Some(start),
        }
    }
}

/// Field `n` of /proc/PID/stat, numbered as proc(5) numbers them (3: the state, 4: the
/// parent's pid, 22: the start time), from the third on.
pub fn stat_field(pid: u32, n: usize) -> Option<String> {
    assert!(n >= 3, "fields 1 and 2 are the pid and the command");
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command may hold spaces and parentheses: the fields from the third follow the last
    // ')'.
    stat[stat.rfind(')')? + 2..]
        .split_whitespace()
        .nth(n - 3)
        .map(str::to_string)
}

/// When process `pid` started (clock ticks after boot, field 22 of /proc/PID/stat): with the
/// pid, it names one process, whose pid a later one may reuse.
pub fn process_start(pid: u32) -> Option<u64> {
    stat_field(pid, 22)?.parse().ok()
}

/// The `--coordinator PID:START` a launched node is given.
fn parse_coordinator(s: &str) -> Result<(u32, u64), String> {
    let (pid, start) = s
        .split_once(':')
        .ok_or_else(|| format!("--coordinator {s}: PID:START expected"))?;
    Ok((
        pid.parse()
            .map_err(|e| format!("--coordinator {s}: the pid: {e}"))?,
        start
            .parse()
            .map_err(|e| format!("--coordinator {s}: the start time: {e}"))?,
    ))
}

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    #[error("{0}")]
    Lifecycle(#[from] LifecycleError),
    #[error("protocol: {0}")]
    Protocol(String),
    #[error("step {step}: {message}")]
    Fault { step: u64, message: String },
}

enum Input<T: Transport> {
    Vec3(T::Sub<Vec3>),
    Marker(T::Sub<Marker>),
}

enum Output<T: Transport> {
    Vec3(T::Pub<Vec3>),
    Marker(T::Pub<Marker>),
}

type Vec3Sample<T> = <<T as Transport>::Sub<Vec3> as Subscriber<Vec3>>::Sample;
type MarkerSample<T> = <<T as Transport>::Sub<Marker> as Subscriber<Marker>>::Sample;
type Vec3Loan<T> = <<T as Transport>::Pub<Vec3> as Publisher<Vec3>>::Loan;
type MarkerLoan<T> = <<T as Transport>::Pub<Marker> as Publisher<Marker>>::Loan;

enum Received<T: Transport> {
    Vec3(Vec3Sample<T>),
    Marker(MarkerSample<T>),
}

enum Lent<T: Transport> {
    Vec3(Vec3Loan<T>),
    Marker(MarkerLoan<T>),
}

/// A message's (step, iteration).
type Number = (u64, u64);

struct Ports<T: Transport> {
    /// Name, read at initialisation, the port, the (step, iteration) of its last message.
    inputs: Vec<(String, bool, Input<T>, Option<Number>)>,
    outputs: Vec<(String, bool, usize, Output<T>)>,
}

impl<T: Transport> Ports<T> {
    fn open(t: &T, d: &ModelDescription) -> Result<Ports<T>, TransportError> {
        let mut ports = Ports {
            inputs: vec![],
            outputs: vec![],
        };
        for p in &d.ports {
            match p.causality {
                Causality::Input => {
                    let s = match p.element {
                        ElementType::Vec3 => Input::Vec3(t.subscriber::<Vec3>(&p.name)?),
                        ElementType::Marker => Input::Marker(t.subscriber::<Marker>(&p.name)?),
                    };
                    ports.inputs.push((p.name.clone(), p.initial, s, None));
                }
                Causality::Output => {
                    let o = match p.element {
                        ElementType::Vec3 => Output::Vec3(t.publisher::<Vec3>(&p.name, p.count)?),
                        ElementType::Marker => {
                            Output::Marker(t.publisher::<Marker>(&p.name, p.count)?)
                        }
                    };
                    ports.outputs.push((p.name.clone(), p.initial, p.count, o));
                }
                Causality::Parameter => {}
            }
        }
        Ok(ports)
    }

    /// Receive the inputs (only the initial ones when `initial`), checking they belong to this
    /// run and follow the port's previous message (none skipped or repeated).
    fn receive(
        &mut self,
        initial: bool,
        opts: &NodeOptions,
    ) -> Result<Vec<(String, Received<T>)>, NodeError> {
        let mut got = Vec::with_capacity(self.inputs.len());
        for (name, at_init, input, last) in self.inputs.iter_mut() {
            if initial && !*at_init {
                continue;
            }
            let (header, sample) = match input {
                Input::Vec3(s) => {
                    let (h, x) = receive_watching(s, opts.input_timeout, opts)?;
                    (h, Received::Vec3(x))
                }
                Input::Marker(s) => {
                    let (h, x) = receive_watching(s, opts.input_timeout, opts)?;
                    (h, Received::Marker(x))
                }
            };
            // The next iteration of the same step, or the first of the next step.
            let number = (header.step, header.iteration);
            let follows = last.is_none_or(|(s, i)| number == (s, i + 1) || number == (s + 1, 0));
            if header.run_id != opts.run_id || !follows {
                return Err(NodeError::Protocol(format!(
                    "{name}: message of run {:x} numbered {number:?} (step, iteration) after \
                     {last:?} (run {:x})",
                    header.run_id, opts.run_id
                )));
            }
            *last = Some(number);
            got.push((name.clone(), sample));
        }
        Ok(got)
    }

    fn loan(&mut self, initial: bool) -> Result<Vec<(String, Lent<T>)>, TransportError> {
        let mut lent = Vec::with_capacity(self.outputs.len());
        for (name, at_init, count, output) in self.outputs.iter_mut() {
            if initial && !*at_init {
                continue;
            }
            let l = match output {
                Output::Vec3(p) => Lent::Vec3(p.loan(*count)?),
                Output::Marker(p) => Lent::Marker(p.loan(*count)?),
            };
            lent.push((name.clone(), l));
        }
        Ok(lent)
    }

    fn send(&mut self, lent: Vec<(String, Lent<T>)>, header: Header) -> Result<(), TransportError> {
        for (name, l) in lent {
            let (_, _, _, output) = self
                .outputs
                .iter_mut()
                .find(|(n, ..)| *n == name)
                .expect("loaned from this port");
            match (output, l) {
                (Output::Vec3(p), Lent::Vec3(l)) => p.send(l, header)?,
                (Output::Marker(p), Lent::Marker(l)) => p.send(l, header)?,
                _ => unreachable!("a port lends its own element type"),
            }
        }
        Ok(())
    }
}

fn io<'a, T: Transport>(
    received: &'a [(String, Received<T>)],
    lent: &'a mut [(String, Lent<T>)],
) -> Io<'a> {
    Io {
        inputs: received
            .iter()
            .map(|(n, r)| {
                let s = match r {
                    Received::Vec3(x) => PortSlice::Vec3(x),
                    Received::Marker(x) => PortSlice::Marker(x),
                };
                (n.as_str(), s)
            })
            .collect(),
        outputs: lent
            .iter_mut()
            .map(|(n, l)| {
                let s = match l {
                    Lent::Vec3(x) => PortSliceMut::Vec3(x),
                    Lent::Marker(x) => PortSliceMut::Marker(x),
                };
                (n.as_str(), s)
            })
            .collect(),
    }
}

fn nanos(d: Duration) -> u64 {
    d.as_nanos().min(u64::MAX as u128) as u64
}

/// The CPU time this process (all its threads) has used so far (ns).
pub fn process_cpu_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
    (t.tv_sec as u64).saturating_mul(1_000_000_000) + t.tv_nsec as u64
}

/// Wait up to `timeout` for the next message, in slices of a second, watching the coordinator.
fn receive_watching<T: crate::transport::Element, S: Subscriber<T>>(
    sub: &mut S,
    timeout: Duration,
    opts: &NodeOptions,
) -> Result<(Header, S::Sample), NodeError> {
    let deadline = Instant::now() + timeout;
    loop {
        let slice = deadline
            .saturating_duration_since(Instant::now())
            .min(Duration::from_secs(1));
        match sub.receive(slice) {
            Ok(got) => return Ok(got),
            Err(TransportError::Timeout { .. }) => {
                if let Some(w) = opts.watch.filter(Watch::gone) {
                    let (Watch::Parent(p) | Watch::Process { pid: p, .. }) = w;
                    return Err(NodeError::Protocol(format!(
                        "the coordinator (process {p}) is gone"
                    )));
                }
                if Instant::now() >= deadline {
                    return Err(NodeError::Transport(TransportError::Timeout {
                        port: "(input or command)".into(),
                        waited: timeout,
                    }));
                }
            }
            Err(e) => return Err(NodeError::Transport(e)),
        }
    }
}

/// Serve `component` as the node `node` until the coordinator says stop (Ok) or something
/// fails (Err, after the failure was reported when the report port could carry it).
pub fn serve<T: Transport, C: Component>(
    t: &T,
    node: &str,
    component: C,
    opts: &NodeOptions,
) -> Result<(), NodeError> {
    let description = component.model_description();
    if description.diagnostics.len() > REPORT_VALUES {
        return Err(NodeError::Protocol(format!(
            "{} describes {} diagnostics; a report carries at most {REPORT_VALUES}",
            description.name,
            description.diagnostics.len()
        )));
    }
    let mut c = Lifecycled::new(component);
    let mut ports = Ports::open(t, &description)?;
    let mut control = t.subscriber::<Command>(&names::control(node))?;
    let mut report = t.publisher::<Report>(&names::report(node), 1)?;
    let json = serde_json::to_vec(&description).expect("a description serialises");
    let mut describe = t.publisher::<u8>(&names::describe(node), json.len())?;
    let header = |step: u64, time: f64, dt: f64| Header {
        run_id: opts.run_id,
        step,
        time,
        dt,
        ..Header::default()
    };
    describe.publish_slice(header(0, 0.0, 0.0), &json)?;
    // Inputs read by a Converge command, for the Step that follows it.
    let mut held: Option<Vec<(String, Received<T>)>> = None;
    loop {
        let (h, cmd) =
            receive_watching(&mut control, opts.idle_timeout, opts).map_err(|e| match e {
                NodeError::Transport(TransportError::Timeout { waited, .. }) => {
                    NodeError::Protocol(format!(
                        "no command from the coordinator within {waited:?}: it is gone"
                    ))
                }
                e => e,
            })?;
        let cmd = *cmd
            .first()
            .ok_or_else(|| NodeError::Protocol("empty command".into()))?;
        if h.run_id != opts.run_id {
            return Err(NodeError::Protocol(format!(
                "command of run {:x}, not {:x}",
                h.run_id, opts.run_id
            )));
        }
        let kind = CommandKind::from_code(cmd.kind)
            .ok_or_else(|| NodeError::Protocol(format!("unknown command {}", cmd.kind)))?;
        let mut answer = Report {
            kind: cmd.kind,
            step: cmd.step,
            ..Report::default()
        };
        let started = Instant::now();
        let outcome: Result<Option<String>, NodeError> = (|| match kind {
            CommandKind::Initialise => {
                c.enter_initialization_mode()?;
                if cmd.reserved == crate::ports::RESTORE {
                    let path = opts.restore.as_ref().ok_or_else(|| {
                        NodeError::Protocol(
                            "asked to restore, but given no state (--restore)".into(),
                        )
                    })?;
                    let bytes = std::fs::read(path).map_err(|e| {
                        NodeError::Protocol(format!("state {}: {e}", path.display()))
                    })?;
                    let (h, state) = crate::state::read_state_file(&bytes).map_err(|e| {
                        NodeError::Protocol(format!("state {}: {e}", path.display()))
                    })?;
                    if h.step != cmd.step {
                        return Err(NodeError::Protocol(format!(
                            "state {} holds step {}, the run restarts at step {}",
                            path.display(),
                            h.step,
                            cmd.step
                        )));
                    }
                    c.set_state(state)?;
                }
                let received = ports.receive(true, opts)?;
                answer.wait_ns = nanos(started.elapsed());
                let mut lent = ports.loan(true)?;
                c.exit_initialization_mode(&mut io::<T>(&received, &mut lent))?;
                drop(received);
                ports.send(lent, header(cmd.step, cmd.time, cmd.dt))?;
                Ok(None)
            }
            CommandKind::Step => {
                let iteration = crate::ports::iteration_of(cmd.reserved);
                let received = match held.take() {
                    Some(r) => r,
                    None => ports.receive(false, opts)?,
                };
                let (t1, c1) = (Instant::now(), process_cpu_ns());
                answer.wait_ns = nanos(t1 - started);
                // Keeping or restoring the step's start is part of the step's compute.
                if iteration > 0 {
                    c.return_to_step_start()?;
                } else if cmd.reserved & crate::ports::ITERATIVE != 0 {
                    c.keep_step_start()?;
                }
                let mut lent = ports.loan(false)?;
                let mut slices = io::<T>(&received, &mut lent);
                let mut r = c.do_step(cmd.step, cmd.time, cmd.dt, &mut slices)?;
                if r.fault.is_none() {
                    if let Some((port, k)) = non_finite_output(&slices) {
                        r.fault = Some(crate::lifecycle::StepFault {
                            code: Fault::NonFinite,
                            message: format!("output {port} element {k} is not finite"),
                        });
                    }
                }
                drop(slices);
                drop(received);
                let (t2, c2) = (Instant::now(), process_cpu_ns());
                answer.compute_ns = nanos(t2 - t1);
                answer.compute_cpu_ns = c2.saturating_sub(c1);
                for (k, (_, v)) in r.diagnostics.iter().take(REPORT_VALUES).enumerate() {
                    answer.values[k] = *v;
                }
                if let Some(f) = r.fault {
                    answer.code = f.code as u32;
                    return Ok(Some(f.message));
                }
                let out = Header {
                    iteration: iteration as u64,
                    ..header(cmd.step + 1, cmd.time + cmd.dt, cmd.dt)
                };
                ports.send(lent, out)?;
                answer.publish_ns = nanos(t2.elapsed());
                answer.publish_cpu_ns = process_cpu_ns().saturating_sub(c2);
                Ok(None)
            }
            CommandKind::Converge => {
                let received = ports.receive(false, opts)?;
                let (t1, c1) = (Instant::now(), process_cpu_ns());
                answer.wait_ns = nanos(t1 - started);
                let conv = c.converge(&io::<T>(&received, &mut []))?;
                answer.compute_ns = nanos(t1.elapsed());
                answer.compute_cpu_ns = process_cpu_ns().saturating_sub(c1);
                answer.values[0] = conv.residual;
                answer.values[1] = conv.absolute;
                answer.values[2] = conv.columns as f64;
                held = Some(received);
                Ok(None)
            }
            CommandKind::Stop => {
                c.terminate()?;
                Ok(None)
            }
            CommandKind::Snapshot => {
                let dir = opts.checkpoint_dir.as_ref().ok_or_else(|| {
                    NodeError::Protocol(
                        "asked for a snapshot, but given no --checkpoint-dir".into(),
                    )
                })?;
                let bytes = c.snapshot(cmd.step, cmd.time, cmd.dt)?.to_bytes();
                let path = dir.join(format!("{node}-{}.snapshot", cmd.step));
                let partial = crate::node::partial(&path);
                std::fs::write(&partial, &bytes)
                    .and_then(|()| std::fs::rename(&partial, &path))
                    .map_err(|e| NodeError::Protocol(format!("{}: {e}", path.display())))?;
                Ok(None)
            }
            CommandKind::Checkpoint => {
                let dir = opts.checkpoint_dir.as_ref().ok_or_else(|| {
                    NodeError::Protocol("asked to checkpoint, but given no --checkpoint-dir".into())
                })?;
                let header = crate::state::StateHeader {
                    step: cmd.step,
                    run_id: opts.run_id,
                };
                let state = crate::state::state_file(header, &c.get_state()?);
                let path = dir.join(format!("{node}-{}.state", cmd.step));
                let partial = crate::node::partial(&path);
                std::fs::write(&partial, &state)
                    .and_then(|()| std::fs::rename(&partial, &path))
                    .map_err(|e| NodeError::Protocol(format!("{}: {e}", path.display())))?;
                Ok(None)
            }
        })();
        let fault = match outcome {
            Ok(None) => None,
            Ok(Some(message)) => Some(NodeError::Fault {
                step: cmd.step,
                message,
            }),
            Err(e) => {
                answer.code = Fault::Internal as u32;
                Some(e)
            }
        };
        if let Some(e) = &fault {
            answer.set_message(&format!("{node}: {e}"));
        }
        report.publish_slice(header(cmd.step, cmd.time, cmd.dt), &[answer])?;
        if let Some(e) = fault {
            return Err(e);
        }
        if kind == CommandKind::Stop {
            return Ok(());
        }
    }
}

/// The temporary name a node writes `path` under before renaming it: the whole name with
/// `.partial` appended (`fluid-100.state.partial`), so that a state and a snapshot of one step
/// never share it.
pub fn partial(path: &std::path::Path) -> std::path::PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".partial");
    name.into()
}

/// A fault injected into a node for testing the coordinator's fault handling, read from
/// `COSIM_FAULT=<node>:<kind>:<step>` with kind `nan` (the step's first output becomes NaN),
/// `hang` (the step never returns) or `exit` (the process exits with status 3 at that step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    NonFinite,
    Hang,
    Exit,
}

/// The injection `COSIM_FAULT` asks of `node`, if any.
pub fn injection(node: &str) -> Option<(Injection, u64)> {
    let spec = std::env::var("COSIM_FAULT").ok()?;
    let mut parts = spec.split(':');
    let (who, kind, step) = (parts.next()?, parts.next()?, parts.next()?);
    if who != node {
        return None;
    }
    let kind = match kind {
        "nan" => Injection::NonFinite,
        "hang" => Injection::Hang,
        "exit" => Injection::Exit,
        _ => return None,
    };
    Some((kind, step.parse().ok()?))
}

/// `inner` with the injected fault.
pub struct Injected<C> {
    pub inner: C,
    pub fault: Option<(Injection, u64)>,
}

impl<C: Component> Component for Injected<C> {
    fn model_description(&self) -> ModelDescription {
        self.inner.model_description()
    }
    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        self.inner.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.inner.exit_initialization_mode(io)
    }
    fn do_step(
        &mut self,
        step: u64,
        time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<crate::lifecycle::StepReport, LifecycleError> {
        match self.fault {
            Some((Injection::Hang, at)) if at == step => loop {
                std::thread::sleep(Duration::from_secs(3600));
            },
            Some((Injection::Exit, at)) if at == step => std::process::exit(3),
            _ => {}
        }
        let r = self.inner.do_step(step, time, dt, io)?;
        if let Some((Injection::NonFinite, at)) = self.fault {
            if at == step {
                // Rewrite the first output with its first element spoiled.
                match io.outputs.first_mut() {
                    Some((_, PortSliceMut::Vec3(s))) => {
                        if let Some(mut v) = s.written().map(<[Vec3]>::to_vec) {
                            if let Some(first) = v.first_mut() {
                                first.v[0] = f64::NAN;
                            }
                            s.write_slice(&v).expect("the loan's own length");
                        }
                    }
                    Some((_, PortSliceMut::Marker(s))) => {
                        if let Some(mut v) = s.written().map(<[Marker]>::to_vec) {
                            if let Some(first) = v.first_mut() {
                                first.position[0] = f64::NAN;
                            }
                            s.write_slice(&v).expect("the loan's own length");
                        }
                    }
                    None => {}
                }
            }
        }
        Ok(r)
    }
    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        self.inner.get_state()
    }
    fn snapshot(
        &self,
        step: u64,
        time: f64,
        dt: f64,
    ) -> Result<crate::snapshot::Snapshot, LifecycleError> {
        self.inner.snapshot(step, time, dt)
    }
    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        self.inner.set_state(state)
    }
    fn terminate(&mut self) -> Result<(), LifecycleError> {
        self.inner.terminate()
    }
    fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        self.inner.keep_step_start()
    }
    fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        self.inner.return_to_step_start()
    }
    fn converge(&mut self, io: &Io) -> Result<crate::lifecycle::Convergence, LifecycleError> {
        self.inner.converge(io)
    }
}

/// The first non-finite value among the output slices, as (port, element).
fn non_finite_output(io: &Io) -> Option<(String, usize)> {
    for (name, s) in &io.outputs {
        let bad = match s {
            PortSliceMut::Vec3(s) => s
                .written()
                .and_then(|s| s.iter().position(|v| v.v.iter().any(|x| !x.is_finite()))),
            PortSliceMut::Marker(s) => s.written().and_then(|s| {
                s.iter().position(|m| {
                    m.position.iter().any(|x| !x.is_finite()) || !m.weight.is_finite()
                })
            }),
        };
        if let Some(k) = bad {
            return Some((name.to_string(), k));
        }
    }
    None
}

/// Command line of a node binary.
#[derive(Debug, clap::Parser)]
#[command(about = "A co-simulation node; normally started by `cosim run`")]
pub struct NodeArgs {
    /// The scene file of the run.
    #[arg(long)]
    pub scene: std::path::PathBuf,
    /// The run to join (hexadecimal id), as spawned by the coordinator.
    #[arg(long, value_parser = parse_hex, conflicts_with = "attach")]
    pub run_id: Option<u64>,
    /// The run to join when started by hand (`cosim run --attach` prints the id).
    #[arg(long, value_parser = parse_hex)]
    pub attach: Option<u64>,
    /// Pin the process to this core.
    #[arg(long)]
    pub core: Option<usize>,
    /// Poll for messages instead of sleeping on events.
    #[arg(long)]
    pub spin: bool,
    /// In event mode, poll this many µs before sleeping (0: sleep at once).
    #[arg(long, default_value_t = crate::ipc::DEFAULT_SPIN.as_micros() as u64, conflicts_with = "spin")]
    pub spin_us: u64,
    /// Seconds without a command after which the coordinator is taken to be gone.
    #[arg(long, default_value_t = 120.0)]
    pub idle_timeout: f64,
    /// Folder for the states written by Checkpoint commands.
    #[arg(long)]
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// A state written by a checkpoint, to restart from.
    #[arg(long)]
    pub restore: Option<std::path::PathBuf>,
    /// The coordinator's process (PID:START, [`process_start`]), given to a node a launcher
    /// starts: where that process is seen on the node's machine, its end ends the node within
    /// a second (elsewhere, the idle timeout does).
    #[arg(long, value_parser = parse_coordinator)]
    pub coordinator: Option<(u32, u64)>,
}

fn parse_hex(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s.trim_start_matches("0x"), 16).map_err(|e| format!("{s:?}: {e}"))
}

/// The whole of a node binary: parse the arguments, build the component from the scene, pin,
/// join the run over iceoryx2 and serve until stopped, all inside a thread pool of
/// `threads(scene)` threads (so the component's parallel loops run without hand-offs). Errors
/// go to stderr with the node's name; the exit status is 0 only after a clean stop.
pub fn node_main<C: Component>(
    node: &str,
    threads: fn(&crate::scene::Scene) -> usize,
    build: impl FnOnce(&crate::scene::Scene) -> Result<C, LifecycleError> + Send,
) -> std::process::ExitCode {
    node_main_in(node, threads, |scene, _| build(scene))
}

/// [`node_main`] for a component that also needs the scene file's path (to find files the
/// scene names relative to its folder, e.g. an FMU).
pub fn node_main_in<C: Component>(
    node: &str,
    threads: fn(&crate::scene::Scene) -> usize,
    build: impl FnOnce(&crate::scene::Scene, &std::path::Path) -> Result<C, LifecycleError> + Send,
) -> std::process::ExitCode {
    use clap::Parser;
    let args = NodeArgs::parse();
    let result = (|| -> Result<(), String> {
        let spawned = args.run_id.is_some();
        if spawned {
            // A spawned node is stopped by its coordinator, which finalises the records: a
            // SIGINT, SIGTERM or SIGHUP sent to the whole group (systemd, docker stop, a batch
            // scheduler) must not kill the node under it. Without a coordinator the node exits
            // within a second anyway (its parent changes).
            let ignored = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            for sig in [
                signal_hook::consts::SIGINT,
                signal_hook::consts::SIGTERM,
                signal_hook::consts::SIGHUP,
            ] {
                signal_hook::flag::register(sig, ignored.clone())
                    .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
            }
        }
        let run_id = args
            .run_id
            .or(args.attach)
            .ok_or("give --run-id (spawned) or --attach (by hand)")?;
        let text = std::fs::read_to_string(&args.scene)
            .map_err(|e| format!("{}: {e}", args.scene.display()))?;
        let scene = crate::scene::Scene::from_toml(&text).map_err(|e| e.to_string())?;
        let core = args.core;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads(&scene))
            .start_handler(move |_| {
                if let Some(core) = core {
                    core_affinity::set_for_current(core_affinity::CoreId { id: core });
                }
            })
            .build()
            .map_err(|e| e.to_string())?;
        if let Some(core) = core {
            if !core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
                return Err(format!("cannot pin to core {core}"));
            }
        }
        let mode = crate::ipc::WaitMode::new(args.spin, args.spin_us);
        let idle = args.idle_timeout;
        let (checkpoint_dir, restore) = (args.checkpoint_dir.clone(), args.restore.clone());
        let watch = match args.coordinator {
            Some((pid, start)) if process_start(pid) == Some(start) => {
                Some(Watch::Process { pid, start })
            }
            // On another machine than the coordinator's: the idle timeout.
            Some(_) => None,
            None => spawned.then(|| Watch::Parent(std::os::unix::process::parent_id())),
        };
        let scene_path = args.scene.clone();
        pool.install(move || {
            let component = Injected {
                inner: build(&scene, &scene_path).map_err(|e| e.to_string())?,
                fault: injection(node),
            };
            let t = crate::ipc::Iceoryx2::new(run_id, node, mode).map_err(|e| e.to_string())?;
            let opts = NodeOptions {
                run_id,
                checkpoint_dir,
                restore,
                watch,
                idle_timeout: Duration::from_secs_f64(idle),
                input_timeout: Duration::from_secs_f64(idle),
            };
            serve(&t, node, component, &opts).map_err(|e| e.to_string())
        })
    })();
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{node}: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_is_named_by_its_pid_and_start_and_is_gone_once_reaped() {
        let me = std::process::id();
        let start = process_start(me).expect("this process's own start");
        assert_eq!(
            process_start(me),
            Some(start),
            "the same process, the same start"
        );
        assert!(!Watch::Process { pid: me, start }.gone());
        // Another start under the same pid is another process (a pid reused).
        assert!(Watch::Process {
            pid: me,
            start: start + 1
        }
        .gone());
        let mut child = std::process::Command::new("sh")
            .args(["-c", "read x"])
            .stdin(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        let theirs = process_start(pid).expect("the child's start");
        assert!(theirs >= start);
        assert!(!Watch::Process { pid, start: theirs }.gone());
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(Watch::Process { pid, start: theirs }.gone());
        assert!(!Watch::Parent(std::os::unix::process::parent_id()).gone());
        assert!(Watch::Parent(std::os::unix::process::parent_id() + 1).gone());
    }

    #[test]
    fn the_coordinators_process_is_read_as_pid_and_start_or_refused_by_name() {
        assert_eq!(parse_coordinator("123:456"), Ok((123, 456)));
        for bad in ["123", "x:1", "1:y", ":", "-1:2"] {
            let e = parse_coordinator(bad).unwrap_err();
            assert!(e.starts_with(&format!("--coordinator {bad}:")), "{e}");
        }
    }
}
