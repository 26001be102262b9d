//! `mpirun -np N fluid-mpi-check`: the MPI communicator's check (feature `mpi`). Every rank
//! solves the same right-hand sides with the serial spectral solver and, split in z-slabs over
//! the N ranks, with [`SpectralSolver::solve_slabs`]; each compares its part of the two bit for
//! bit. On odd grids with uneven splits, for the three wall-normal stencils; then the z-halos
//! against the field's periodic rows, and the other operations of the communicator against
//! what they must deliver. Exit status 0 when every
//! rank agrees, 1 naming the first difference otherwise.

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

fn main() -> ExitCode {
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
