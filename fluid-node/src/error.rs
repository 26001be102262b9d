//! Errors of the fluid solver: every variant names the offending value and what is allowed.

use crate::grid::Axis;

/// Why a grid, a parameter set or a marker set was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    #[error("domain length along {axis} is {value}; it must be finite and > 0")]
    NonPositiveLength { axis: Axis, value: f64 },
    #[error("grid has {value} cells along {axis}; at least {min} are needed (the 3-point kernel and the wall stencils need that many)")]
    GridTooSmall {
        axis: Axis,
        value: usize,
        min: usize,
    },
    #[error("grid has {value} cells along {axis}; the FFT direction needs a size whose prime factors are 2, 3, 5 or 7 (e.g. {suggestion})")]
    FftSizeUnsupported {
        axis: Axis,
        value: usize,
        suggestion: usize,
    },
    #[error("Reynolds number is {value}; it must be finite and > 0")]
    NonPositiveReynolds { value: f64 },
    #[error("time step is {value}; it must be finite and > 0")]
    NonPositiveTimeStep { value: f64 },
    #[error("no step to undo: only the last step, once, and before any change of the state")]
    NoStepToUndo,
    #[error("{field} is {value}; it must be finite")]
    NonFiniteParameter { field: &'static str, value: f64 },
    #[error("marker {marker} has non-finite position {position:?}")]
    NonFiniteMarker { marker: usize, position: [f64; 3] },
    #[error("marker {marker} is at y = {y}, outside the channel 0 <= y <= {ly}")]
    MarkerOutsideDomain { marker: usize, y: f64, ly: f64 },
    #[error("marker {marker} has weight {value}; weights must be finite and >= 0")]
    InvalidMarkerWeight { marker: usize, value: f64 },
    #[error("the fluid cannot be split over {ranks} ranks: each rank needs a z-plane (nz = {nz}) and an x-wavenumber (nx/2 + 1 = {nxh}), so at most {limit} ranks")]
    RanksUnsupported {
        ranks: usize,
        limit: usize,
        nz: usize,
        nxh: usize,
    },
    #[error("the fluid's {nz} z-planes over {ranks} ranks leave a slab of {planes} z-planes, thinner than its halo of {width}: at most {most} ranks give every slab {width} planes")]
    SlabTooThin {
        ranks: usize,
        nz: usize,
        planes: usize,
        width: usize,
        most: usize,
    },
    #[error("{what} has {got} entries; {expected} are needed")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}
