//! The fluid node: the fluid component served over iceoryx2 (see `interfaces::node`), computing
//! on the scene's `fluid.threads` threads. Built with the feature `mpi` and started by an MPI
//! launcher (`cosim run` does so for a scene's `fluid.ranks` > 1), it runs on z-slabs over
//! the job's ranks: rank 0 is the node, the others follow it (`fluid_node::distributed`).
use interfaces::scene::Scene;
use std::process::ExitCode;

fn main() -> ExitCode {
    #[cfg(feature = "mpi")]
    if launched_by_mpi() {
        return mpi::main();
    }
    interfaces::node::node_main(
        "fluid",
        |scene| scene.fluid.as_ref().map_or(1, |f| f.threads),
        |scene: &Scene| {
            let ranks = scene.fluid.as_ref().map_or(1, |f| f.ranks);
            if ranks > 1 {
                return Err(interfaces::lifecycle::LifecycleError::Component(format!(
                    "fluid.ranks = {ranks}: {}",
                    if cfg!(feature = "mpi") {
                        "this fluid-node was not started by an MPI launcher (cosim run starts \
                         it with fluid.launcher)"
                    } else {
                        "this fluid-node is built without MPI (cargo build --release -p \
                         fluid-node --features mpi)"
                    }
                )));
            }
            fluid_node::component::FluidComponent::new(scene)
        },
    )
}

/// Whether an MPI launcher started this process (Open MPI's, MPICH's or PMIx's variables).
#[cfg(feature = "mpi")]
fn launched_by_mpi() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

#[cfg(feature = "mpi")]
mod mpi {
    use clap::Parser;
    use fluid_node::comm::{Communicator, Mpi, Watched};
    use fluid_node::component::{FluidComponent, FluidStart};
    use fluid_node::distributed::{follow, SlabDriver, SlabPart};
    use interfaces::lifecycle::LifecycleError;
    use interfaces::node::NodeArgs;
    use interfaces::scene::Scene;
    use std::process::ExitCode;

    fn error(e: impl std::fmt::Display) -> LifecycleError {
        LifecycleError::Component(e.to_string())
    }

    /// This rank's part of the scene's fluid, after checking that the job has the ranks the
    /// scene asks for.
    fn part<'c>(scene: &Scene, comm: &'c dyn Communicator) -> Result<SlabPart<'c>, LifecycleError> {
        let f = scene
            .fluid
            .as_ref()
            .ok_or_else(|| error("the scene has no [fluid] section"))?;
        if f.ranks != comm.size() {
            return Err(error(format!(
                "fluid.ranks = {} but the MPI job has {} ranks",
                f.ranks,
                comm.size()
            )));
        }
        SlabPart::new(comm, &FluidStart::of(scene)?).map_err(error)
    }

    pub fn main() -> ExitCode {
        // Each rank calls MPI from one thread at a time, but not from the main one: the
        // node's thread pool runs the component.
        let mpi = match ferrompi::Mpi::init_thread(ferrompi::ThreadLevel::Serialized) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("fluid: MPI did not start: {e}");
                return ExitCode::FAILURE;
            }
        };
        let world = Mpi::world(&mpi);
        let rank = world.rank();
        // Where this rank stands, for the coordinator to name the rank a hung run waits for.
        let args = NodeArgs::parse();
        let watched =
            args.checkpoint_dir.as_ref().and_then(
                |dir| match interfaces::standing::Keeper::create(dir, "fluid", rank) {
                    Ok(k) => Some(Watched::new(&world, k)),
                    Err(e) => {
                        eprintln!("fluid rank {rank}: where it stands is not kept: {e}");
                        None
                    }
                },
            );
        let comm: &dyn Communicator = match &watched {
            Some(w) => w,
            None => &world,
        };
        // The scene as rank 0 reads it: the other ranks need not see its file.
        let scene = fluid_node::distributed::shared_text(comm, || {
            std::fs::read_to_string(&args.scene)
                .map_err(|e| format!("{}: {e}", args.scene.display()))
        });
        let code = if rank == 0 {
            lead(comm)
        } else {
            obey(comm, scene, rank)
        };
        if let Some(w) = watched.filter(|_| code == ExitCode::SUCCESS) {
            w.finish();
        }
        code
    }

    /// Rank 0: the node.
    fn lead(comm: &dyn Communicator) -> ExitCode {
        let code = interfaces::node::node_main(
            "fluid",
            |scene| scene.fluid.as_ref().map_or(1, |f| f.threads),
            |scene: &Scene| {
                let part = part(scene, comm)?;
                Ok(FluidComponent::on(SlabDriver::new(part), scene))
            },
        );
        // A failure may come before the others were told to stop (the scene's fluid could
        // not be built here but could there, or the transport failed): end them all.
        if code != ExitCode::SUCCESS {
            comm.abort();
        }
        code
    }

    /// The other ranks take the scene rank 0 read and follow its commands until it stops.
    fn obey(comm: &dyn Communicator, scene: Result<String, String>, rank: usize) -> ExitCode {
        let result = (|| -> Result<(), String> {
            let name = format!("fluid-rank-{rank}");
            let fault = interfaces::node::injection(&name);
            if let Some((interfaces::node::Injection::NonFinite, _)) = fault {
                return Err(format!(
                    "COSIM_FAULT={name}:nan: a rank has no output of its own (hang or exit)"
                ));
            }
            let scene = Scene::from_toml(&scene?).map_err(|e| e.to_string())?;
            let threads = scene.fluid.as_ref().map_or(1, |f| f.threads);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| e.to_string())?;
            pool.install(|| {
                let part = part(&scene, comm).map_err(|e| e.to_string())?;
                follow(part, fault);
                Ok(())
            })
        })();
        match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("fluid rank {rank}: {e}");
                ExitCode::FAILURE
            }
        }
    }
}
