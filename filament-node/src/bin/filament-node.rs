//! The filament node: the filament component served over iceoryx2 (see `interfaces::node`),
//! computing on the scene's `filaments.threads` threads.
fn main() -> std::process::ExitCode {
    interfaces::node::node_main(
        "filaments",
        |scene| scene.filaments.as_ref().map_or(1, |f| f.threads),
        filament_node::component::FilamentComponent::new,
    )
}
