//! The FMI 3.0-style co-simulation lifecycle every node's component follows:
//!
//! ```text
//!   instantiate → enter_initialization_mode → exit_initialization_mode → do_step* → terminate
//!                 get_state in step mode, set_state in step or initialisation mode
//! ```
//!
//! [`Lifecycled`] wraps any [`Component`] and refuses calls out of this order with
//! [`LifecycleError::OutOfOrder`], so a component need not check it itself. A component
//! describes its ports and capabilities in a [`ModelDescription`]; [`check_connections`] refuses
//! two descriptions whose connected ports disagree, naming the port.

use crate::ports::{ElementType, Marker, Vec3};
use crate::transport::Loan;

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PortDescription {
    pub name: String,
    pub causality: Causality,
    pub element: ElementType,
    /// Elements per message (fixed for a run).
    pub count: usize,
    pub units: String,
    /// Written (output) or read (input) by exit_initialization_mode as well as by every step.
    pub initial: bool,
}

impl PortDescription {
    /// A port of the coupling (its units from [`crate::ports::names::units`]).
    pub fn coupling(
        name: &str,
        causality: Causality,
        element: ElementType,
        count: usize,
        initial: bool,
    ) -> PortDescription {
        PortDescription {
            name: name.into(),
            causality,
            element,
            count,
            units: crate::ports::names::units(name).into(),
            initial,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Capabilities {
    /// Can take a granted step as several sub-steps.
    pub can_substep: bool,
    /// Supports get_state / set_state (checkpoint, restart, rollback).
    pub can_roll_back: bool,
    /// Can take a step again from its start with new inputs (implicit coupling: FMI's
    /// canGetAndSetFMUState within a step, preCICE's checkpoints of a time window): implements
    /// [`Component::keep_step_start`], [`Component::return_to_step_start`] and
    /// [`Component::converge`]. Absent in a description: false.
    #[serde(default)]
    pub can_iterate: bool,
    /// Measures the convergence of the coupling from its inputs (answers Converge): the first
    /// node of the serial implicit scheme, whose inputs come from the other's previous
    /// iteration. Absent: false.
    #[serde(default)]
    pub measures_convergence: bool,
    /// Writes snapshots of its fields for viewing (answers Snapshot:
    /// [`Component::snapshot`], [`crate::snapshot`]). Absent: false.
    #[serde(default)]
    pub can_snapshot: bool,
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ModelDescription {
    /// The node's role (its `<node>` in the port names): `fluid` or `filaments`.
    pub name: String,
    /// Which model fills the role, in words (e.g. "rigid: 6-DOF rigid fibres"); absent: "".
    #[serde(default)]
    pub model: String,
    pub ports: Vec<PortDescription>,
    pub capabilities: Capabilities,
    /// Names of the diagnostics every step reports, in order (at most
    /// [`crate::ports::REPORT_VALUES`] travel in a report).
    pub diagnostics: Vec<String>,
}

impl ModelDescription {
    pub fn port(&self, name: &str) -> Option<&PortDescription> {
        self.ports.iter().find(|p| p.name == name)
    }
}

/// Every input of one description that the other outputs must agree in element type and count;
/// an input nobody outputs is an error too.
pub fn check_connections(nodes: &[&ModelDescription]) -> Result<(), LifecycleError> {
    for consumer in nodes {
        for input in consumer
            .ports
            .iter()
            .filter(|p| p.causality == Causality::Input)
        {
            let producer = nodes.iter().find_map(|n| {
                n.ports
                    .iter()
                    .find(|p| p.causality == Causality::Output && p.name == input.name)
                    .map(|p| (n.name.as_str(), p))
            });
            let Some((who, output)) = producer else {
                return Err(LifecycleError::Unconnected {
                    node: consumer.name.clone(),
                    port: input.name.clone(),
                });
            };
            if output.element != input.element || output.count != input.count {
                return Err(LifecycleError::PortMismatch {
                    port: input.name.clone(),
                    output: format!("{who}: {:?} × {}", output.element, output.count),
                    input: format!("{}: {:?} × {}", consumer.name, input.element, input.count),
                });
            }
        }
    }
    Ok(())
}

/// Where a component is in its lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Instantiated,
    Initialization,
    StepMode,
    Terminated,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LifecycleError {
    #[error("{call} is not allowed in state {state:?}")]
    OutOfOrder { call: &'static str, state: State },
    #[error("port {port} of {node} is an input that no node outputs")]
    Unconnected { node: String, port: String },
    #[error("port {port} disagrees: output {output}, input {input}")]
    PortMismatch {
        port: String,
        output: String,
        input: String,
    },
    #[error("component: {0}")]
    Component(String),
    #[error("port {port}: {why}")]
    Port { port: String, why: String },
}

/// A port's slice as lent to `do_step`.
#[derive(Debug)]
pub enum PortSlice<'a> {
    Vec3(&'a [Vec3]),
    Marker(&'a [Marker]),
}

/// An output: a loan of the port's length, written once in place (see [`Loan`]).
pub enum PortSliceMut<'a> {
    Vec3(&'a mut dyn Loan<Vec3>),
    Marker(&'a mut dyn Loan<Marker>),
}

impl std::fmt::Debug for PortSliceMut<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (kind, l): (&str, Option<usize>) = match self {
            PortSliceMut::Vec3(l) => ("Vec3", l.written().map(<[Vec3]>::len)),
            PortSliceMut::Marker(l) => ("Marker", l.written().map(<[Marker]>::len)),
        };
        write!(
            f,
            "{kind} output ({})",
            match l {
                Some(n) => format!("{n} written"),
                None => "not written".into(),
            }
        )
    }
}

/// The input and output slices of one step, by port name.
#[derive(Debug, Default)]
pub struct Io<'a> {
    pub inputs: Vec<(&'a str, PortSlice<'a>)>,
    pub outputs: Vec<(&'a str, PortSliceMut<'a>)>,
}

fn port_error(port: &str, why: &str) -> LifecycleError {
    LifecycleError::Port {
        port: port.into(),
        why: why.into(),
    }
}

impl<'a> Io<'a> {
    pub fn vec3(&self, port: &str) -> Result<&[Vec3], LifecycleError> {
        match self.inputs.iter().find(|(n, _)| *n == port) {
            Some((_, PortSlice::Vec3(s))) => Ok(s),
            Some(_) => Err(port_error(port, "is not a Vec3 port")),
            None => Err(port_error(port, "is not among the inputs")),
        }
    }
    pub fn markers(&self, port: &str) -> Result<&[Marker], LifecycleError> {
        match self.inputs.iter().find(|(n, _)| *n == port) {
            Some((_, PortSlice::Marker(s))) => Ok(s),
            Some(_) => Err(port_error(port, "is not a Marker port")),
            None => Err(port_error(port, "is not among the inputs")),
        }
    }
    pub fn vec3_out(&mut self, port: &str) -> Result<&mut dyn Loan<Vec3>, LifecycleError> {
        match self.outputs.iter_mut().find(|(n, _)| *n == port) {
            Some((_, PortSliceMut::Vec3(s))) => Ok(&mut **s),
            Some(_) => Err(port_error(port, "is not a Vec3 port")),
            None => Err(port_error(port, "is not among the outputs")),
        }
    }
    pub fn markers_out(&mut self, port: &str) -> Result<&mut dyn Loan<Marker>, LifecycleError> {
        match self.outputs.iter_mut().find(|(n, _)| *n == port) {
            Some((_, PortSliceMut::Marker(s))) => Ok(&mut **s),
            Some(_) => Err(port_error(port, "is not a Marker port")),
            None => Err(port_error(port, "is not among the outputs")),
        }
    }
}

/// What a step reports besides its outputs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepReport {
    /// Named scalar diagnostics (kinetic energy, max strain, ...), recorded by the coordinator.
    pub diagnostics: Vec<(String, f64)>,
    /// A fault that ends the run: the quantity, and where.
    pub fault: Option<StepFault>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StepFault {
    pub code: crate::ports::Fault,
    pub message: String,
}

/// A co-simulation component (the numerics behind a node).
pub trait Component {
    fn model_description(&self) -> ModelDescription;
    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError>;
    /// Leave initialisation writing the initial outputs (e.g. the markers of step 0).
    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError>;
    /// Advance from `time` by `dt` (granted step `step`), reading inputs and writing outputs.
    fn do_step(
        &mut self,
        step: u64,
        time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError>;
    /// The whole state needed to continue bit for bit.
    fn get_state(&self) -> Result<Vec<u8>, LifecycleError>;
    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError>;
    fn terminate(&mut self) -> Result<(), LifecycleError>;
    /// Implicit coupling: keep what taking the coming step again needs (called before the
    /// first iteration of a step that may be repeated).
    fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        Err(cannot_iterate())
    }
    /// Go back to the start kept by [`Component::keep_step_start`], to take the step again
    /// with new inputs (what the iterations learned, such as the acceleration's, is kept).
    fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        Err(cannot_iterate())
    }
    /// After an iteration, with the inputs it produced on the other side: the convergence
    /// measure of the iterate, and the next iterate prepared (the inputs are the component's to
    /// keep: the following `do_step` is given none).
    fn converge(&mut self, io: &Io) -> Result<Convergence, LifecycleError> {
        let _ = io;
        Err(cannot_iterate())
    }
    /// The fields to view after `step` steps of `dt`, at `time` (a component that describes
    /// `can_snapshot`).
    fn snapshot(
        &self,
        step: u64,
        time: f64,
        dt: f64,
    ) -> Result<crate::snapshot::Snapshot, LifecycleError> {
        let _ = (step, time, dt);
        Err(LifecycleError::Component(
            "this component writes no snapshots".into(),
        ))
    }
}

/// The convergence measure of one iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Convergence {
    /// The relative residual the scheme compares with its tolerance.
    pub residual: f64,
    /// The same, absolute (in the coupling data's units).
    pub absolute: f64,
    /// Columns the acceleration used to compute the iterate measured (0 for a step's first
    /// iterate, its warm start).
    pub columns: usize,
}

fn cannot_iterate() -> LifecycleError {
    LifecycleError::Component("this component cannot iterate within a step".into())
}

/// A component with its lifecycle enforced.
#[derive(Debug)]
pub struct Lifecycled<C> {
    inner: C,
    state: State,
}

impl<C: Component> Lifecycled<C> {
    /// `instantiate`.
    pub fn new(inner: C) -> Lifecycled<C> {
        Lifecycled {
            inner,
            state: State::Instantiated,
        }
    }
    pub fn state(&self) -> State {
        self.state
    }
    pub fn inner(&self) -> &C {
        &self.inner
    }
    fn expect(&self, call: &'static str, allowed: State) -> Result<(), LifecycleError> {
        if self.state == allowed {
            Ok(())
        } else {
            Err(LifecycleError::OutOfOrder {
                call,
                state: self.state,
            })
        }
    }
    pub fn model_description(&self) -> ModelDescription {
        self.inner.model_description()
    }
    pub fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        self.expect("enter_initialization_mode", State::Instantiated)?;
        self.inner.enter_initialization_mode()?;
        self.state = State::Initialization;
        Ok(())
    }
    pub fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.expect("exit_initialization_mode", State::Initialization)?;
        self.inner.exit_initialization_mode(io)?;
        self.state = State::StepMode;
        Ok(())
    }
    pub fn do_step(
        &mut self,
        step: u64,
        time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        self.expect("do_step", State::StepMode)?;
        self.inner.do_step(step, time, dt, io)
    }
    pub fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        self.expect("get_state", State::StepMode)?;
        self.inner.get_state()
    }
    /// In step mode (rollback) or, as FMI 3.0 allows, in initialisation mode (restart: the
    /// initial outputs are then those of the restored state).
    pub fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        if self.state != State::Initialization {
            self.expect("set_state", State::StepMode)?;
        }
        self.inner.set_state(state)
    }
    pub fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        self.expect("keep_step_start", State::StepMode)?;
        self.inner.keep_step_start()
    }
    pub fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        self.expect("return_to_step_start", State::StepMode)?;
        self.inner.return_to_step_start()
    }
    pub fn converge(&mut self, io: &Io) -> Result<Convergence, LifecycleError> {
        self.expect("converge", State::StepMode)?;
        self.inner.converge(io)
    }
    pub fn snapshot(
        &self,
        step: u64,
        time: f64,
        dt: f64,
    ) -> Result<crate::snapshot::Snapshot, LifecycleError> {
        self.expect("snapshot", State::StepMode)?;
        let s = self.inner.snapshot(step, time, dt)?;
        s.validate()
            .map_err(|e| LifecycleError::Component(format!("its snapshot: {e}")))?;
        Ok(s)
    }
    pub fn terminate(&mut self) -> Result<(), LifecycleError> {
        if self.state == State::Terminated {
            return Err(LifecycleError::OutOfOrder {
                call: "terminate",
                state: self.state,
            });
        }
        self.inner.terminate()?;
        self.state = State::Terminated;
        Ok(())
    }
}
