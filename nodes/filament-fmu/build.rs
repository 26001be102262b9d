//! How the FMU's binary is linked:
//! - it exports the FMI 3.0 functions and nothing else: symbols from the static libraries it
//!   links (a dependency's `#[no_mangle]` items, such as iceoryx2's default logger, which
//!   `interfaces` brings in) are kept local (`--exclude-libs ALL`) and then dropped;
//! - without debug information (`--strip-debug`): the release profile keeps line tables for
//!   profiling the nodes, which would make the FMU's binary 40 MB.
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs,ALL");
    println!("cargo:rustc-cdylib-link-arg=-Wl,--strip-debug");
}
