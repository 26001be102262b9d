//! The cdylib exports the FMI 3.0 functions and nothing else: symbols from the static
//! libraries it links (a dependency's `#[no_mangle]` items, such as iceoryx2's default
//! logger, which `interfaces` brings in) are kept local (`--exclude-libs ALL`).
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs,ALL");
}
