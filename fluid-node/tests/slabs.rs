//! The spectral solve split in z-slabs over 1, 2 and 3 ranks (the threads communicator)
//! against the serial solve, bit for bit, on small odd grids whose splits are uneven; and the
//! split solve against the operator it inverts.

mod common;

use common::random_vec;
use fluid_node::comm::{Serial, Threads};
use fluid_node::operators::{apply_laplacian, Neighbours, YStencil};
use fluid_node::slab::Slabs;
use fluid_node::spectral::{SpectralSolver, SpectralWork};
use fluid_node::Grid;

/// The solve of `r` on `ranks` ranks, each rank's part put back into the whole field.
fn solve_split(
    g: &Grid,
    solver: &SpectralSolver,
    r: &[f64],
    planes: usize,
    ranks: usize,
) -> Vec<f64> {
    let slabs = Slabs::new(g, ranks).unwrap();
    let parts = Threads::run(ranks, |c| {
        let mut local = slabs.local(fluid_node::comm::Communicator::rank(c), r, g.nx, planes);
        solver.solve_slabs(&mut local, &slabs, c);
        local
    });
    let mut x = vec![f64::NAN; r.len()];
    for (rank, local) in parts.iter().enumerate() {
        slabs.put(rank, local, &mut x, g.nx, planes);
    }
    x
}

#[test]
fn the_split_solve_gives_the_serial_solves_bits_on_one_two_and_three_ranks() {
    // Odd and even x (Nyquist or not), odd z, and splits that do not divide.
    for (k, n) in [[10, 12, 7], [9, 8, 10], [12, 5, 9]]
        .into_iter()
        .enumerate()
    {
        let g = Grid::new(n, [1.3, 1.0, 0.8]).unwrap();
        for (s, (stencil, alpha, beta)) in [
            (YStencil::NeumannCentre, 0.0, 1.0),
            (YStencil::DirichletCentre, 1.0, -0.01),
            (YStencil::DirichletFace, 1.0, -0.7),
        ]
        .into_iter()
        .enumerate()
        {
            let planes = stencil.unknowns(g.ny);
            let r = random_vec(planes * g.plane(), 100 + 10 * k as u64 + s as u64);
            let solver = SpectralSolver::new(&g, stencil, alpha, beta);
            let mut serial = r.clone();
            solver.solve_serial(&mut serial, &mut SpectralWork::new(&g));
            let mut one = r.clone();
            solver.solve_slabs(&mut one, &Slabs::new(&g, 1).unwrap(), &Serial);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&one),
                bits(&serial),
                "{n:?} {stencil:?}: the serial communicator"
            );
            for ranks in 1..=3 {
                let split = solve_split(&g, &solver, &r, planes, ranks);
                assert_eq!(
                    bits(&split),
                    bits(&serial),
                    "{n:?} {stencil:?}: {ranks} ranks"
                );
            }
        }
    }
}

#[test]
fn the_split_solve_inverts_the_operator() {
    // Independent of the serial solve: the residual of (α + βL) x = r with the operator
    // applied by operators.rs, to about 500 ulps of the operator norm (as tests/solvers.rs).
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let (stencil, alpha, beta) = (YStencil::DirichletCentre, 1.0, -0.3);
    let planes = stencil.unknowns(g.ny);
    let r = random_vec(planes * g.plane(), 7);
    let solver = SpectralSolver::new(&g, stencil, alpha, beta);
    let x = solve_split(&g, &solver, &r, planes, 3);
    let mut ax = vec![0.0; r.len()];
    apply_laplacian(&g, &Neighbours::new(&g), stencil, &x, &mut ax, alpha, beta);
    let res = ax
        .iter()
        .zip(&r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let h2: f64 = [g.dx(), g.dy(), g.dz()]
        .iter()
        .map(|h| 4.0 / (h * h))
        .sum::<f64>()
        * 2.0;
    let xmax = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let rel = res / ((alpha.abs() + beta.abs() * h2) * xmax);
    assert!(rel < 1e-13, "relative residual {rel:e}");
}
