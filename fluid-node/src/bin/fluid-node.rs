//! The fluid node: the fluid component served over iceoryx2 (see `interfaces::node`).
fn main() -> std::process::ExitCode {
    interfaces::node::node_main("fluid", fluid_node::component::FluidComponent::new)
}
