//! The filament node: the filament component served over iceoryx2 (see `interfaces::node`).
fn main() -> std::process::ExitCode {
    interfaces::node::node_main(
        "filaments",
        filament_node::component::FilamentComponent::new,
    )
}
