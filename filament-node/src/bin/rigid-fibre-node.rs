//! The rigid-fibre node: the filaments as 6-DOF rigid bodies (`filament_node::rigid`), with the
//! filament node's ports, markers, coupling and interactions, served over iceoryx2 (see
//! `interfaces::node`) on the scene's `filaments.threads` threads. Started by `cosim run` for a
//! scene with `[filaments] implementation = "rigid"`.
fn main() -> std::process::ExitCode {
    interfaces::node::node_main(
        "filaments",
        |scene| scene.filaments.as_ref().map_or(1, |f| f.threads),
        |scene| {
            filament_node::component::FilamentComponent::with_model(
                scene,
                interfaces::scene::Implementation::Rigid,
            )
        },
    )
}
