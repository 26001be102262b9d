//! The Lagrangian side of the co-simulation: inextensible Euler–Bernoulli filaments advanced by
//! the two-step scheme of Huang, Shin & Sung (2007), with the neutrally buoyant modification of
//! the paper (eq. Eul_Ber_mod). Pure numerics: no files, clocks or IPC.

pub mod banded;
pub mod cases;
pub mod component;
pub mod error;
pub mod filament;
pub mod ibm;
pub mod interactions;
pub mod memory;
pub mod placement;
pub mod reference;
pub mod rigid;
pub mod snapshot;
pub mod vec3;

pub use error::FilamentError;
pub use filament::{Diagnostics, Drag, End, Filament, FilamentParams, Inertia, Workspace};
pub mod suspension;

pub use suspension::{Suspension, SuspensionDiagnostics};
