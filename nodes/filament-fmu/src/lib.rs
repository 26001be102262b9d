//! The filament solver as an FMI 3.0 Co-Simulation FMU.
//!
//! - [`description`]: the FMU's variables and `modelDescription.xml`, from the component's own
//!   model description (ports as Float64 arrays, diagnostics as scalars);
//! - [`instance`]: one instance without the C interface (states, DoStep, FMU state);
//! - `ffi`: the 75 `fmi3*` entry points of the shared library.
//!
//! `cosim fmu export SCENE OUT.fmu` packs the library, the model description and the scene
//! into an FMU (docs/fmi.md).

pub mod description;
mod ffi;
pub mod instance;
