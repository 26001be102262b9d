//! Helpers of the end-to-end tests: where the workspace's binaries and scenes are, a small scene, and
//! a SLURM cluster of one node ([`slurm`]).

pub mod slurm;

use std::path::PathBuf;
use std::process::Command;

/// A workspace binary next to the running test (`target/<profile>/<name>`); the workspace must
/// have been built (`cargo build --release --workspace` first: `cargo test` builds a package's
/// binaries only when that package has integration tests).
pub fn binary(name: &str) -> Command {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    let path: PathBuf = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: build them first: `cargo build --release --workspace && cargo test --release --workspace`",
        path.display()
    );
    Command::new(path)
}

/// The `scenes/` folder of the workspace.
pub fn scenes() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes"))
}

/// One filament in a 16³ Couette box, `steps` steps of 0.01: a case of 1500 steps takes a few
/// seconds (the campaigns of tests/sweep.rs and tests/slurm.rs).
pub fn tiny_scene(steps: u64) -> String {
    format!(
        r#"
[run]
name = "tiny"
steps = {steps}
dt = 0.01

[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
shear_rate = 1.0
initial = "couette"

[filaments]
model = "neutrally-buoyant"
nodes = 9
length = 1.0
bending = 0.05
diameter = 0.25
ghost_radius = 1.0

[[filaments.placement]]
start = [0.5, 0.65, 1.0]
direction = [1.0, 0.7, 0.0]

[record]
interval = 2
"#
    )
}
