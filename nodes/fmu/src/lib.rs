//! Any FMI 3.0 Co-Simulation FMU as the filament node (`fmu-node`): a scene names it with
//! `[filaments] fmu = "path/to/model.fmu"` and the coordinator does not change. The FMU's
//! variables are mapped to the ports by name (docs/fmi.md).
//!
//! - [`md`]: the model description's parts a host needs;
//! - [`archive`]: a `.fmu` zip or an unpacked folder, its binary for x86_64-linux;
//! - [`fmi`]: the FMI functions, loaded by name (hand-written over libloading);
//! - [`component`]: the node's component: ports, step (explicit coupling, or implicit iterated
//!   here through Get/SetFMUState, docs/fmi.md), checkpoints through the FMU state's
//!   serialization.

pub mod archive;
pub mod component;
pub mod fmi;
pub mod md;
