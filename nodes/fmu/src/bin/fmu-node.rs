//! The FMU node: the FMU the scene names (`[filaments] fmu`, relative to the scene's folder)
//! served over iceoryx2 as the filament node (see `interfaces::node`).
fn main() -> std::process::ExitCode {
    interfaces::node::node_main_in(
        "filaments",
        |_| 1,
        |scene, path| {
            let dir = path.parent().unwrap_or(std::path::Path::new("."));
            fmu_node::component::FmuComponent::new(scene, dir)
        },
    )
}
