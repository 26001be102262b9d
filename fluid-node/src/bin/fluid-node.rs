//! The fluid node: the fluid component served over iceoryx2 (see `interfaces::node`), computing
//! on the scene's `fluid.threads` threads.
fn main() -> std::process::ExitCode {
    interfaces::node::node_main(
        "fluid",
        |scene| scene.fluid.as_ref().map_or(1, |f| f.threads),
        fluid_node::component::FluidComponent::new,
    )
}
