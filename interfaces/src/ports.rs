//! Port element layouts and message headers: what crosses shared memory. Every type is
//! `#[repr(C)]`, made of `f64`/`u64`/`u32` only, with its size and alignment fixed by a test,
//! so that a program in another language can read and write them (see `docs/ports.md`).

use iceoryx2::prelude::ZeroCopySend;

/// A three-vector: a marker velocity (fluid → filament) or force (filament → fluid).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("cosim.Vec3")]
pub struct Vec3 {
    pub v: [f64; 3],
}

impl Vec3 {
    /// Plain three-vectors seen as a slice of `Vec3`, without copying (the layouts are one),
    /// e.g. to write them into a loan with one copy.
    pub fn cast(v: &[[f64; 3]]) -> &[Vec3] {
        bytemuck::cast_slice(v)
    }
    /// A port's slice seen as plain three-vectors, without copying.
    pub fn arrays(v: &[Vec3]) -> &[[f64; 3]] {
        bytemuck::cast_slice(v)
    }
}

/// A marker as the fluid sees it: a position and a spreading weight w (the volume it stands for).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("cosim.Marker")]
pub struct Marker {
    pub position: [f64; 3],
    pub weight: f64,
}

/// Status a node reports with each message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("cosim.Status")]
pub struct Status {
    /// 0: ok; otherwise a [`Fault`] code.
    pub code: u32,
    /// Index of the first offending element for a non-finite fault, else 0.
    pub index: u32,
}

/// Why a node could not complete a step (the `code` of [`Status`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Fault {
    Ok = 0,
    /// A value the node produced or received is NaN or infinite.
    NonFinite = 1,
    /// A numerical limit was crossed (CFL, inextensibility drift).
    Unstable = 2,
    /// The node's own error (bad input slice length, solver error).
    Internal = 3,
}

impl Fault {
    pub fn from_code(code: u32) -> Option<Fault> {
        match code {
            0 => Some(Fault::Ok),
            1 => Some(Fault::NonFinite),
            2 => Some(Fault::Unstable),
            3 => Some(Fault::Internal),
            _ => None,
        }
    }
}

/// Header of every port message.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("cosim.Header")]
pub struct Header {
    /// Identifies the run: messages of another run are refused.
    pub run_id: u64,
    /// The granted step this message belongs to.
    pub step: u64,
    /// Simulated time t_n at the start of the step, and its Δt.
    pub time: f64,
    pub dt: f64,
    /// The iteration of the step that produced it (implicit coupling; 0 otherwise).
    pub iteration: u64,
    /// Elements in the slice that follows.
    pub count: u64,
    pub status: Status,
}

/// Element types a port can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ElementType {
    Vec3,
    Marker,
}

impl ElementType {
    pub fn size(self) -> usize {
        match self {
            ElementType::Vec3 => std::mem::size_of::<Vec3>(),
            ElementType::Marker => std::mem::size_of::<Marker>(),
        }
    }
}

/// What the coordinator asks of a node (one element on `control/<node>`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("cosim.Command")]
pub struct Command {
    /// A [`CommandKind`].
    pub kind: u32,
    pub reserved: u32,
    pub step: u64,
    pub time: f64,
    pub dt: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Enter and leave initialisation (writing the initial outputs).
    Initialise = 1,
    /// Take the granted step.
    Step = 2,
    /// Terminate and exit.
    Stop = 3,
    /// Write the state after `step` steps to the node's checkpoint folder.
    Checkpoint = 4,
    /// Implicit coupling: read the inputs the iteration just taken produced, answer the
    /// convergence measure (report value 0: relative residual, 1: absolute, 2: columns) and
    /// keep the inputs for the next Step (which then receives none).
    Converge = 5,
    /// Write the node's snapshot after `step` steps ([`crate::snapshot`]) to its checkpoint
    /// folder, as `<node>-<step>.snapshot` (a node whose description has `can_snapshot`).
    Snapshot = 6,
}

/// `Command.reserved` of an Initialise that restores the node's state first.
pub const RESTORE: u32 = 1;

/// `Command.reserved` of a Step: the iteration (0 for the first) in the low bits, and this flag
/// when the step may be repeated (implicit coupling: the node keeps the step's start).
pub const ITERATIVE: u32 = 1 << 31;

/// The iteration of a Step command.
pub fn iteration_of(reserved: u32) -> u32 {
    reserved & !ITERATIVE
}

impl CommandKind {
    pub fn from_code(code: u32) -> Option<CommandKind> {
        match code {
            1 => Some(CommandKind::Initialise),
            2 => Some(CommandKind::Step),
            3 => Some(CommandKind::Stop),
            4 => Some(CommandKind::Checkpoint),
            5 => Some(CommandKind::Converge),
            6 => Some(CommandKind::Snapshot),
            _ => None,
        }
    }
}

/// Diagnostic values a report carries (named by the model description).
pub const REPORT_VALUES: usize = 32;
/// Bytes of a report's message (UTF-8, zero-padded).
pub const REPORT_MESSAGE: usize = 240;

/// What a node answers to each command (one element on `report/<node>`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cosim.Report")]
pub struct Report {
    /// The [`CommandKind`] answered.
    pub kind: u32,
    /// A [`Fault`] code; 0 when the command succeeded.
    pub code: u32,
    pub step: u64,
    /// Wall time spent waiting for inputs, computing, and publishing outputs (ns).
    pub wait_ns: u64,
    pub compute_ns: u64,
    pub publish_ns: u64,
    pub values: [f64; REPORT_VALUES],
    pub message: [u8; REPORT_MESSAGE],
    /// CPU time of the node's process (all its threads) while computing and while publishing
    /// (ns): the work itself, whatever else shares the cores. A wall interval of a node that
    /// was descheduled overlaps the other node's; the CPU time does not count that wait.
    pub compute_cpu_ns: u64,
    pub publish_cpu_ns: u64,
}

impl Default for Report {
    fn default() -> Report {
        Report {
            kind: 0,
            code: 0,
            step: 0,
            wait_ns: 0,
            compute_ns: 0,
            publish_ns: 0,
            values: [0.0; REPORT_VALUES],
            message: [0; REPORT_MESSAGE],
            compute_cpu_ns: 0,
            publish_cpu_ns: 0,
        }
    }
}

impl Report {
    pub fn set_message(&mut self, text: &str) {
        let mut end = text.len().min(REPORT_MESSAGE);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.message = [0; REPORT_MESSAGE];
        self.message[..end].copy_from_slice(&text.as_bytes()[..end]);
    }
    pub fn message(&self) -> String {
        let end = self
            .message
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(REPORT_MESSAGE);
        String::from_utf8_lossy(&self.message[..end]).into_owned()
    }
}

/// Names of the coupling ports (the service is `cosim/<run id>/<port>`).
pub mod names {
    /// Fluid → filament: velocity interpolated at every marker (Vec3).
    pub const MARKER_VELOCITIES: &str = "marker-velocities";
    /// Filament → fluid: force on every marker, at the positions of the step's start (Vec3).
    pub const MARKER_FORCES: &str = "marker-forces";
    /// Filament → fluid: the markers for the next step (Marker).
    pub const MARKERS: &str = "markers";
    /// Filament → coordinator: every filament's nodes (Vec3), for recording.
    pub const NODES: &str = "nodes";

    /// The units of a coupling port's values (L length, U velocity, T time of the scene).
    pub fn units(port: &str) -> &'static str {
        match port {
            MARKERS => "L (position), L³ (weight)",
            MARKER_FORCES => "U/T (direct forcing)",
            MARKER_VELOCITIES => "U",
            NODES => "L",
            _ => "",
        }
    }
    /// Coordinator → node: commands (Command).
    pub fn control(node: &str) -> String {
        format!("control/{node}")
    }
    /// Node → coordinator: reports (Report).
    pub fn report(node: &str) -> String {
        format!("report/{node}")
    }
    /// Node → coordinator, once at start-up: the model description as JSON (bytes).
    pub fn describe(node: &str) -> String {
        format!("describe/{node}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    #[test]
    fn layouts_are_the_documented_ones() {
        assert_eq!((size_of::<Vec3>(), align_of::<Vec3>()), (24, 8));
        assert_eq!((size_of::<Marker>(), align_of::<Marker>()), (32, 8));
        assert_eq!((size_of::<Status>(), align_of::<Status>()), (8, 4));
        assert_eq!((size_of::<Header>(), align_of::<Header>()), (56, 8));
        assert_eq!(std::mem::offset_of!(Header, iteration), 32);
        assert_eq!(std::mem::offset_of!(Header, count), 40);
        assert_eq!(std::mem::offset_of!(Header, status), 48);
        assert_eq!(std::mem::offset_of!(Marker, weight), 24);
        for code in 0..4 {
            assert_eq!(Fault::from_code(code).map(|f| f as u32), Some(code));
        }
        assert_eq!(Fault::from_code(4), None);
        assert_eq!((size_of::<Command>(), align_of::<Command>()), (32, 8));
        assert_eq!(size_of::<Report>(), 552);
        assert_eq!(std::mem::offset_of!(Report, values), 40);
        assert_eq!(std::mem::offset_of!(Report, message), 296);
        assert_eq!(std::mem::offset_of!(Report, compute_cpu_ns), 536);
        assert_eq!(std::mem::offset_of!(Report, publish_cpu_ns), 544);
        let mut r = Report::default();
        r.set_message("fluid: non-finite velocity à l'étape 3");
        assert_eq!(r.message(), "fluid: non-finite velocity à l'étape 3");
    }
}
