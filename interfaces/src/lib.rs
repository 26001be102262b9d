//! What the parts of the co-simulation agree on, and nothing of their numerics: the scene
//! schema, the port element layouts and message headers, the FMI-style component lifecycle,
//! the transport trait with its in-process implementation, and the conformance suites.

pub mod conformance;
pub mod coupling;
pub mod ipc;
pub mod lifecycle;
pub mod node;
pub mod ports;
pub mod scene;
pub mod snapshot;
pub mod standing;
pub mod state;
pub mod thickness;
pub mod transport;

pub use lifecycle::{Component, Io, LifecycleError, Lifecycled, ModelDescription};
pub use ports::{Header, Marker, Vec3};
pub use scene::{Scene, SceneError};
pub use transport::{InProcess, Publisher, Subscriber, Transport, TransportError};
