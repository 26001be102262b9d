//! The Eulerian side of the filament co-simulation: incompressible Navier–Stokes on a staggered
//! grid (periodic in x and z, walls in y), advanced by a fractional-step method with direct FFT
//! solves, and the immersed-boundary transfer to and from markers.
//!
//! Pure numerics: no files, clocks, logging or IPC. The solver reports its [`Health`] each step;
//! the driver decides what to do with it.

pub mod boundary;
pub mod comm;
pub mod component;
pub mod diagnostics;
pub mod distributed;
pub mod error;
pub mod exact;
pub mod field;
pub mod grid;
pub mod ibm;
pub mod memory;
pub mod operators;
pub mod rows;
pub mod slab;
pub mod slab_step;
pub mod snapshot;
pub mod spectral;
pub mod timestepper;

pub use boundary::{Harmonic, WallVelocity, Walls};
pub use error::FluidError;
pub use field::{Field, Velocity};
pub use grid::{Axis, Component, Grid, Location};
pub use timestepper::{Fluctuations, FluidParams, FluidSolver, FluidState, Health, WallShear};
