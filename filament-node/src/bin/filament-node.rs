//! The filament node: the filament component served over iceoryx2 (see `interfaces::node`),
//! computing on the scene's `filaments.threads` threads. It runs the flexible model whatever
//! the scene names (`rigid-fibre-node` runs the rigid one).
fn main() -> std::process::ExitCode {
    interfaces::node::node_main(
        "filaments",
        |scene| scene.filaments.as_ref().map_or(1, |f| f.threads),
        |scene| {
            filament_node::component::FilamentComponent::with_model(
                scene,
                interfaces::scene::Implementation::Flexible,
            )
        },
    )
}
