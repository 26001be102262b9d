//! `mpirun -np N fluid-mpi-check`: the MPI communicator's check (feature `mpi`). Every rank
//! solves the same right-hand sides with the serial spectral solver and, split in z-slabs over
//! the N ranks, with [`SpectralSolver::solve_slabs`]; each compares its part of the two bit for
//! bit. On odd grids with uneven splits, for the three wall-normal stencils; then the z-halos
//! against the field's periodic rows, and the other operations of the communicator against
//! what they must deliver. Exit status 0 when every
//! rank agrees, 1 naming the first difference otherwise.
//!
//! `mpirun -np N fluid-mpi-check bench NX NY NZ MARKERS STEPS`: the coupled fluid's step on N
//! ranks (rank 0 drives, the others follow, as in the node): spreading M random markers'
//! forces, the step, the interpolation; rank 0 prints the seconds a step of each part and the
//! share of each communication operation (its waits for the other ranks included).

use fluid_node::comm::{Communicator, Mpi};
use fluid_node::operators::YStencil;
use fluid_node::slab::Slabs;
use fluid_node::spectral::{SpectralSolver, SpectralWork};
use fluid_node::Grid;
use std::process::ExitCode;

/// A reproducible right-hand side (the same on every rank): a 64-bit LCG's top bits in
/// [-1, 1).
fn rhs(len: usize, seed: u64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..len)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

fn check(comm: &Mpi) -> Result<usize, String> {
    let (rank, size) = (comm.rank(), comm.size());
    let mut checked = 0;
    // A difference is noted, not returned at once: every rank must go on to the same
    // collective operations, or the others would wait for it forever.
    let mut first: Option<String> = None;
    for (k, n) in [[10, 12, 7], [9, 8, 10], [12, 5, 9]]
        .into_iter()
        .enumerate()
    {
        let g = Grid::new(n, [1.3, 1.0, 0.8]).map_err(|e| e.to_string())?;
        let slabs = Slabs::new(&g, size).map_err(|e| e.to_string())?;
        for (s, (stencil, alpha, beta)) in [
            (YStencil::NeumannCentre, 0.0, 1.0),
            (YStencil::DirichletCentre, 1.0, -0.01),
            (YStencil::DirichletFace, 1.0, -0.7),
        ]
        .into_iter()
        .enumerate()
        {
            let planes = stencil.unknowns(g.ny);
            let r = rhs(planes * g.plane(), 100 + 10 * k as u64 + s as u64);
            let solver = SpectralSolver::new(&g, stencil, alpha, beta);
            let mut serial = r.clone();
            solver.solve_serial(&mut serial, &mut SpectralWork::new(&g));
            let mut local = slabs.local(rank, &r, g.nx, planes);
            solver.solve_slabs(&mut local, &slabs, comm);
            let expected = slabs.local(rank, &serial, g.nx, planes);
            if let Some(i) = (0..local.len()).find(|&i| local[i].to_bits() != expected[i].to_bits())
            {
                first.get_or_insert(format!(
                    "grid {n:?}, {stencil:?}: rank {rank} of {size}, value {i}: {:e} split \
                     against {:e} serial",
                    local[i], expected[i]
                ));
            }
            checked += local.len();
        }
    }
    // The halos in z, against the field's periodic rows.
    let g = Grid::new([10, 12, 7], [1.0, 1.0, 1.0]).map_err(|e| e.to_string())?;
    let slabs = Slabs::new(&g, size).map_err(|e| e.to_string())?;
    let full = rhs(12 * 7 * 10, 1);
    for width in 1..=2 {
        slabs.check_halo(width).map_err(|e| e.to_string())?;
        let expected = slabs.local_with_halo(rank, &full, 10, 12, width);
        let mut data = expected.clone();
        let rows = slabs.z(rank).len() + 2 * width;
        for j in 0..12 {
            for k in (0..width).chain(rows - width..rows) {
                data[(j * rows + k) * 10..(j * rows + k + 1) * 10].fill(f64::NAN);
            }
        }
        slabs.fill_halos(comm, &mut data, 10, 12, width);
        if data
            .iter()
            .zip(&expected)
            .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            first.get_or_insert(format!("halos of width {width} on rank {rank} of {size}"));
        }
    }
    // The other operations, against what they must deliver.
    let ring = comm.sendrecv(
        &[rank as f64; 3],
        (rank + 1) % size,
        (rank + size - 1) % size,
        3,
    );
    if ring != [((rank + size - 1) % size) as f64; 3] {
        first.get_or_insert(format!("sendrecv on rank {rank}: {ring:?}"));
    }
    let counts: Vec<usize> = (0..size).map(|p| p + 1).collect();
    let all = comm.allgatherv(&vec![rank as f64; rank + 1], &counts);
    let expected: Vec<f64> = (0..size).flat_map(|p| vec![p as f64; p + 1]).collect();
    if all != expected {
        first.get_or_insert(format!("allgatherv on rank {rank}: {all:?}"));
    }
    let mut b = [rank as f64; 2];
    comm.bcast(&mut b, size - 1);
    if b != [(size - 1) as f64; 2] {
        first.get_or_insert(format!("bcast on rank {rank}: {b:?}"));
    }
    let m = comm.max(-(rank as f64));
    if m != 0.0 {
        first.get_or_insert(format!("max on rank {rank}: {m}"));
    }
    first.map_or(Ok(checked), Err)
}

/// The coupled step on the ranks of `comm`, timed (see the module's doc).
fn bench(comm: &Mpi, cells: [usize; 3], markers: usize, steps: usize) -> Result<(), String> {
    use fluid_node::comm::{Timed, OPERATIONS};
    use fluid_node::component::{FluidBackend, FluidStart};
    use fluid_node::distributed::{follow, SlabDriver, SlabPart};
    let h = 1.0 / 16.0;
    let grid = Grid::new(cells, cells.map(|n| n as f64 * h)).map_err(|e| e.to_string())?;
    let params = fluid_node::FluidParams::new(10.0, 2e-3, fluid_node::Walls::couette(1.0, grid.ly));
    let start = FluidStart {
        grid,
        params,
        wall: fluid_node::ibm::kernel::WallStencil::Renormalised,
        planes: Some(
            (0..cells[1])
                .map(|j| [(j as f64 + 0.5) * h - 0.5 * grid.ly, 0.0])
                .collect(),
        ),
    };
    // The per-message costs the cost model starts from: a send-receive round between
    // neighbours, of one value (latency) and of 4 MiB (bandwidth), best of several.
    let (size, rank) = (comm.size(), comm.rank());
    let (next, prev) = ((rank + 1) % size, (rank + size - 1) % size);
    let round = |n: usize, reps: usize| {
        let data = vec![1.0; n];
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t0 = std::time::Instant::now();
            std::hint::black_box(comm.sendrecv(&data, next, prev, n));
            best = best.min(comm.max(t0.elapsed().as_secs_f64()));
        }
        best
    };
    let latency = round(1, 200);
    let big = 1 << 19;
    let bandwidth = (8 * big) as f64 / (round(big, 20) - latency).max(1e-9);
    let timed = Timed::new(comm);
    let part = SlabPart::new(&timed, &start).map_err(|e| e.to_string())?;
    if comm.rank() != 0 {
        follow(part, None);
        return Ok(());
    }
    let mut fluid = SlabDriver::new(part);
    let u = rhs(4 * markers, 9);
    let x: Vec<[f64; 3]> = u
        .chunks_exact(4)
        .take(markers)
        .map(|c| {
            [
                (c[0] + 1.0) * 0.5 * grid.lx,
                h + (c[1] + 1.0) * 0.5 * (grid.ly - 2.0 * h),
                (c[2] + 1.0) * 0.5 * grid.lz,
            ]
        })
        .collect();
    let w = vec![h * h * h; markers];
    let f: Vec<[f64; 3]> = u
        .chunks_exact(4)
        .map(|c| [c[3], 0.1 * c[0], 0.1 * c[1]])
        .collect();
    let mut v = vec![[0.0; 3]; markers];
    let mut parts = [0.0; 3];
    let mut t = std::time::Instant::now();
    for k in 0..steps + 2 {
        if k == 2 {
            // Two steps of warm-up (the first has no AB2 history).
            timed.reset();
            parts = [0.0; 3];
            t = std::time::Instant::now();
        }
        let t0 = std::time::Instant::now();
        fluid.spread(&x, &w, &f);
        let t1 = std::time::Instant::now();
        fluid.step(true);
        let t2 = std::time::Instant::now();
        fluid.interpolate(&x, &mut v);
        let t3 = std::time::Instant::now();
        for (p, (a, b)) in parts.iter_mut().zip([(t0, t1), (t1, t2), (t2, t3)]) {
            *p += (b - a).as_secs_f64();
        }
    }
    let total = t.elapsed().as_secs_f64() / steps as f64;
    let per = |s: f64| s / steps as f64;
    println!(
        "fluid-mpi-check bench: {} ranks, {} × {} × {} cells, {markers} markers, {steps} steps \
         ({} threads a rank)",
        comm.size(),
        cells[0],
        cells[1],
        cells[2],
        rayon::current_num_threads()
    );
    println!(
        "  per message (send-receive between neighbours, best): latency {:.1} µs, bandwidth \
         {:.2} GB/s",
        latency * 1e6,
        bandwidth / 1e9
    );
    println!(
        "  step {:.4} s: spread {:.4} s, fluid {:.4} s, interpolate {:.4} s",
        total,
        per(parts[0]),
        per(parts[1]),
        per(parts[2])
    );
    let secs = timed.seconds();
    let comm_total: f64 = secs.iter().sum();
    println!(
        "  communication {:.4} s a step ({:.1} % of it), rank 0's waits included:",
        per(comm_total),
        100.0 * per(comm_total) / total
    );
    for (name, s) in OPERATIONS.iter().zip(secs) {
        if s > 0.0 {
            println!(
                "    {name:<10} {:.5} s ({:.1} %)",
                per(s),
                100.0 * per(s) / total
            );
        }
    }
    // What the node's watch of its ranks costs (comm::Watched: two writes of a rank's
    // standing a call), from the calls a step and a write's time (best of 20 rounds of 1000).
    let calls = timed.calls() as f64 / steps as f64;
    let dir = std::env::temp_dir().join(format!("fluid-mpi-check-{}", std::process::id()));
    let keeper =
        interfaces::standing::Keeper::create(&dir, "bench", 0).map_err(|e| e.to_string())?;
    let mut write = f64::INFINITY;
    for _ in 0..20 {
        let t0 = std::time::Instant::now();
        for k in 0..1000 {
            keeper.write(&interfaces::standing::Standing {
                calls: k,
                inside: Some("alltoallv".into()),
                since_ms: interfaces::standing::now_ms(),
            });
        }
        write = write.min(t0.elapsed().as_secs_f64() / 1000.0);
    }
    keeper.remove();
    let _ = std::fs::remove_dir(&dir);
    println!(
        "  {calls:.0} MPI calls a step on rank 0; the standings' writes {:.2} µs each, {:.3} % \
         of the step",
        write * 1e6,
        100.0 * 2.0 * calls * write / total
    );
    drop(fluid);
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("bench") {
        let n = |k: usize, d: usize| args.get(k).and_then(|a| a.parse().ok()).unwrap_or(d);
        let mpi = match ferrompi::Mpi::init_thread(ferrompi::ThreadLevel::Serialized) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("fluid-mpi-check: MPI did not start: {e}");
                return ExitCode::from(3);
            }
        };
        let comm = Mpi::world(&mpi);
        let cells = [n(2, 80), n(3, 128), n(4, 80)];
        return match bench(&comm, cells, n(5, 40_000), n(6, 10)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("fluid-mpi-check bench: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let mpi = match ferrompi::Mpi::init() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("fluid-mpi-check: MPI did not start: {e}");
            return ExitCode::from(3);
        }
    };
    let comm = Mpi::world(&mpi);
    let result = check(&comm);
    // Every rank's verdict, so that rank 0 reports them all.
    let failed = comm.max(if result.is_ok() { 0.0 } else { 1.0 });
    match result {
        Ok(n) => {
            if comm.rank() == 0 {
                println!(
                    "fluid-mpi-check: {} ranks: the split spectral solves equal the serial ones \
                     bit for bit ({n} values on rank 0), the z-halos are the field's rows, and \
                     sendrecv, allgatherv, bcast and max deliver what they must{}",
                    comm.size(),
                    if failed > 0.0 {
                        "; but another rank differs"
                    } else {
                        ""
                    }
                );
            }
        }
        Err(e) => eprintln!("fluid-mpi-check: {e}"),
    }
    if failed > 0.0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
