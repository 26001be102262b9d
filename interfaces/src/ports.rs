//! Port element layouts and message headers: what crosses shared memory. Every type is
//! `#[repr(C)]`, made of `f64`/`u64`/`u32` only, with its size and alignment fixed by a test,
//! so that a program in another language can read and write them (see `docs/ports.md`).

use iceoryx2::prelude::ZeroCopySend;

/// A three-vector: a marker velocity (fluid → filament) or force (filament → fluid).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct Vec3 {
    pub v: [f64; 3],
}

/// A marker as the fluid sees it: a position and a spreading weight w (the volume it stands for).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct Marker {
    pub position: [f64; 3],
    pub weight: f64,
}

/// Status a node reports with each message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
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
pub struct Header {
    /// Identifies the run: messages of another run are refused.
    pub run_id: u64,
    /// The granted step this message belongs to.
    pub step: u64,
    /// Simulated time t_n at the start of the step, and its Δt.
    pub time: f64,
    pub dt: f64,
    /// Elements in the slice that follows.
    pub count: u64,
    pub status: Status,
}

/// Element types a port can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

/// Names of the coupling ports (the service is `cosim/<run id>/<port>`).
pub mod names {
    /// Fluid → filament: velocity interpolated at every marker (Vec3).
    pub const MARKER_VELOCITIES: &str = "marker-velocities";
    /// Filament → fluid: force on every marker, at the positions of the step's start (Vec3).
    pub const MARKER_FORCES: &str = "marker-forces";
    /// Filament → fluid: the markers for the next step (Marker).
    pub const MARKERS: &str = "markers";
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
        assert_eq!((size_of::<Header>(), align_of::<Header>()), (48, 8));
        assert_eq!(std::mem::offset_of!(Header, count), 32);
        assert_eq!(std::mem::offset_of!(Header, status), 40);
        assert_eq!(std::mem::offset_of!(Marker, weight), 24);
        for code in 0..4 {
            assert_eq!(Fault::from_code(code).map(|f| f as u32), Some(code));
        }
        assert_eq!(Fault::from_code(4), None);
    }
}
