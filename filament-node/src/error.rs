//! Errors of the filament solver: each names the value and what is allowed.

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilamentError {
    #[error(
        "filament has {nodes} nodes; at least {min} are needed (the bending stencil spans five)"
    )]
    TooFewNodes { nodes: usize, min: usize },
    #[error("filament length is {value}; it must be finite and > 0")]
    NonPositiveLength { value: f64 },
    #[error("bending stiffness is {value}; it must be finite and >= 0")]
    InvalidStiffness { value: f64 },
    #[error("inertia coefficient (ρ_f/A_f - ρ)/ρ is {value}; it must be finite and > 0 (use the neutrally buoyant model for zero)")]
    InvalidInertia { value: f64 },
    #[error("node {node} has non-finite position {position:?}")]
    NonFinitePosition { node: usize, position: [f64; 3] },
    #[error("segment {segment} has length {length}, but the spacing is Δs = {ds}: the initial shape must be inextensible to within {tolerance}")]
    NotInextensible {
        segment: usize,
        length: f64,
        ds: f64,
        tolerance: f64,
    },
    #[error("time step is {value}; it must be finite and > 0")]
    NonPositiveTimeStep { value: f64 },
    #[error("{what} is {value:?}; it must be finite")]
    NonFinite { what: &'static str, value: [f64; 3] },
    #[error("{what} has {got} entries; {expected} are needed")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("a coupled step needs at least one sub-step; got 0")]
    NoSubsteps,
    #[error("{what} is {value}; it must be finite and >= 0")]
    InvalidDrag { what: &'static str, value: f64 },
    #[error("marker weight per unit length is {value}; it must be finite and > 0")]
    InvalidMarkerWeight { value: f64 },
    #[error("ghost radius is {value}; it must be finite and > 0")]
    InvalidGhostRadius { value: f64 },
    #[error("{what} is {value}; it must be {allowed}")]
    InvalidInteraction {
        what: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("clamped-end direction {value:?} must be a finite non-zero vector")]
    InvalidDirection { value: [f64; 3] },
    #[error("a rigid fibre must be straight: node {node} is {distance} off the line of its ends (tolerance {tolerance})")]
    NotStraight {
        node: usize,
        distance: f64,
        tolerance: f64,
    },
    #[error("a rigid fibre has free ends only; end {end} is {kind}")]
    RigidEnd { end: usize, kind: &'static str },
    #[error("the rigid fibre's equations of motion are singular (pivot {pivot})")]
    SingularRigid { pivot: f64 },
}
