//! Helpers of the end-to-end tests: where the workspace's binaries are.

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
