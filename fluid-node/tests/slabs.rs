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

/// Rank `rank`'s own rows of `local` (a haloed slab of `planes` y-planes) against the whole
/// field's rows, bit for bit.
fn own_rows_equal(
    slabs: &Slabs,
    rank: usize,
    local: &[f64],
    full: &[f64],
    nx: usize,
    width: usize,
) -> bool {
    let z = slabs.z(rank);
    let rows = z.len() + 2 * width;
    let nz = slabs.z(slabs.ranks() - 1).end;
    let planes = full.len() / (nz * nx);
    assert_eq!(local.len(), planes * rows * nx);
    (0..planes).all(|j| {
        (0..z.len()).all(|k| {
            let l = &local[(j * rows + width + k) * nx..(j * rows + width + k + 1) * nx];
            let f = &full[(j * nz + z.start + k) * nx..(j * nz + z.start + k + 1) * nx];
            l.iter().zip(f).all(|(a, b)| a.to_bits() == b.to_bits())
        })
    })
}

#[test]
fn the_stencils_on_a_slab_with_its_halo_give_the_whole_grids_bits() {
    use fluid_node::operators::{advection, divergence, subtract_gradient, AdvectionScratch};
    use fluid_node::{Component, Field, Velocity};
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let vel = common::random_velocity(&g, 3);
    let p = Field {
        data: random_vec(g.ny * g.plane(), 4),
        ..Field::centred(&g)
    };
    let nb = Neighbours::new(&g);
    let mut div = Field::centred(&g);
    divergence(&g, &nb, &vel, &mut div);
    let mut grad = vel.clone();
    subtract_gradient(&g, &nb, &p, 0.3, &mut grad);
    let mut adv = Velocity::zeros(&g);
    advection(&g, &nb, &vel, &mut adv, &mut AdvectionScratch::default());
    let mut lap = vec![0.0; g.ny * g.plane()];
    apply_laplacian(
        &g,
        &nb,
        YStencil::DirichletCentre,
        &vel.u.data,
        &mut lap,
        1.0,
        -0.2,
    );
    let width = 1;
    for ranks in 1..=3 {
        let slabs = Slabs::new(&g, ranks).unwrap();
        for r in 0..ranks {
            let hg = slabs.halo_grid(&g, r, width);
            let hn = Neighbours::for_slab(&g, hg.nz);
            let local = |f: &Field| Field {
                data: slabs.local_with_halo(r, &f.data, g.nx, f.planes, width),
                planes: f.planes,
                plane: hg.plane(),
            };
            let lvel = Velocity {
                u: local(&vel.u),
                v: local(&vel.v),
                w: local(&vel.w),
            };
            let mut ldiv = Field::centred(&hg);
            divergence(&hg, &hn, &lvel, &mut ldiv);
            assert!(
                own_rows_equal(&slabs, r, &ldiv.data, &div.data, g.nx, width),
                "divergence, {ranks} ranks, rank {r}"
            );
            let mut lgrad = lvel.clone();
            subtract_gradient(&hg, &hn, &local(&p), 0.3, &mut lgrad);
            let mut ladv = Velocity::zeros(&hg);
            advection(&hg, &hn, &lvel, &mut ladv, &mut AdvectionScratch::default());
            for c in Component::ALL {
                assert!(
                    own_rows_equal(
                        &slabs,
                        r,
                        &lgrad.component(c).data,
                        &grad.component(c).data,
                        g.nx,
                        width
                    ),
                    "gradient {c:?}, {ranks} ranks, rank {r}"
                );
                assert!(
                    own_rows_equal(
                        &slabs,
                        r,
                        &ladv.component(c).data,
                        &adv.component(c).data,
                        g.nx,
                        width
                    ),
                    "advection {c:?}, {ranks} ranks, rank {r}"
                );
            }
            let mut llap = vec![0.0; lvel.u.data.len()];
            apply_laplacian(
                &hg,
                &hn,
                YStencil::DirichletCentre,
                &lvel.u.data,
                &mut llap,
                1.0,
                -0.2,
            );
            assert!(
                own_rows_equal(&slabs, r, &llap, &lap, g.nx, width),
                "laplacian, {ranks} ranks, rank {r}"
            );
        }
    }
}
