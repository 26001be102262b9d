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

#[test]
fn interpolation_and_spreading_on_slabs_give_the_serial_bits() {
    use fluid_node::ibm::kernel::WallStencil;
    use fluid_node::ibm::{interpolate, interpolate_slab, spread, spread_slab};
    use fluid_node::{Field, Velocity};
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let vel = common::random_velocity(&g, 21);
    // Markers everywhere, also within a cell of the walls and of the z seam.
    let u = random_vec(3 * 400, 22);
    let mut x: Vec<[f64; 3]> = u
        .chunks_exact(3)
        .map(|c| [(c[0] + 1.0) * 0.65, (c[1] + 1.0) * 0.5, (c[2] + 1.0) * 0.4])
        .collect();
    x.extend([
        [0.1, 0.0, 0.0],
        [1.2, 1.0, 0.799],
        [0.5, 0.03, 0.001],
        [0.5, 0.97, 0.4],
    ]);
    let w: Vec<f64> = random_vec(x.len(), 23).iter().map(|v| v.abs()).collect();
    let f: Vec<[f64; 3]> = random_vec(3 * x.len(), 24)
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let bits = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    for wall in [WallStencil::Renormalised, WallStencil::Image] {
        let mut serial_u = vec![[0.0; 3]; x.len()];
        interpolate(&g, wall, &vel, &x, &mut serial_u);
        let mut serial_f = Velocity::zeros(&g);
        spread(&g, wall, &x, &w, &f, &mut serial_f);
        for ranks in 1..=3 {
            let slabs = Slabs::new(&g, ranks).unwrap();
            let width = 2;
            let mut got_u = vec![[f64::NAN; 3]; x.len()];
            let mut got_f = Velocity::zeros(&g);
            for r in 0..ranks {
                let z = slabs.z(r);
                let hg = slabs.halo_grid(&g, r, width);
                let local = |c: &Field| Field {
                    data: slabs.local_with_halo(r, &c.data, g.nx, c.planes, width),
                    planes: c.planes,
                    plane: hg.plane(),
                };
                let lvel = Velocity {
                    u: local(&vel.u),
                    v: local(&vel.v),
                    w: local(&vel.w),
                };
                // The markers whose cell in z is this rank's.
                let mine: Vec<usize> = (0..x.len())
                    .filter(|&m| {
                        let k = ((x[m][2] / g.dz()) as usize).min(g.nz - 1);
                        z.contains(&k)
                    })
                    .collect();
                let pos: Vec<[f64; 3]> = mine.iter().map(|&m| x[m]).collect();
                let mut out = vec![[0.0; 3]; pos.len()];
                interpolate_slab(&g, wall, z.clone(), width, &lvel, &pos, &mut out);
                for (&m, o) in mine.iter().zip(out) {
                    got_u[m] = o;
                }
                // Spreading: all markers, into the rank's own rows.
                let own = slabs.halo_grid(&g, r, 0);
                let mut lf = Velocity::zeros(&own);
                spread_slab(&g, wall, z.clone(), &x, &w, &f, &mut lf);
                slabs.put(r, &lf.u.data, &mut got_f.u.data, g.nx, g.ny);
                slabs.put(r, &lf.v.data, &mut got_f.v.data, g.nx, g.ny + 1);
                slabs.put(r, &lf.w.data, &mut got_f.w.data, g.nx, g.ny);
            }
            let flat = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
            assert!(
                bits(&flat(&got_u), &flat(&serial_u)),
                "{wall:?}: interpolation on {ranks} ranks"
            );
            for (a, b) in [
                (&got_f.u, &serial_f.u),
                (&got_f.v, &serial_f.v),
                (&got_f.w, &serial_f.w),
            ] {
                assert!(
                    bits(&a.data, &b.data),
                    "{wall:?}: spreading on {ranks} ranks"
                );
            }
        }
    }
}

#[test]
fn the_step_on_slabs_gives_the_serial_steps_bits() {
    use fluid_node::slab_step::{SlabFluid, HALO};
    use fluid_node::{FluidParams, FluidSolver, Velocity, Walls};
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let mut params = FluidParams::new(2.0, 0.01, Walls::couette(1.0, g.ly));
    params.pressure_gradient[0] = fluid_node::Harmonic::constant(0.3);
    let vel = common::random_velocity(&g, 31);
    let force = common::random_velocity(&g, 32);
    let steps = 4;
    let mut serial = FluidSolver::new(g, params).unwrap();
    serial.set_velocity(&vel);
    for _ in 0..steps {
        serial.step(Some(&force));
    }
    let bits = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    for ranks in 1..=3 {
        let slabs = Slabs::new(&g, ranks).unwrap();
        slabs.check_halo(HALO).unwrap();
        let parts = Threads::run(ranks, |c| {
            let r = fluid_node::comm::Communicator::rank(c);
            let mut s = SlabFluid::new(g, params, slabs.clone(), r);
            s.set_velocity(&vel);
            let hg = slabs.halo_grid(&g, r, HALO);
            let mut f = Velocity::zeros(&hg);
            for comp in fluid_node::Component::ALL {
                let w = force.component(comp);
                f.component_mut(comp).data =
                    slabs.local_with_halo(r, &w.data, g.nx, w.planes, HALO);
            }
            for _ in 0..steps {
                s.step(c, Some(&f));
            }
            (s.velocity().clone(), s.pressure().clone())
        });
        for (r, (v, p)) in parts.iter().enumerate() {
            for comp in fluid_node::Component::ALL {
                let whole = serial.velocity().component(comp);
                let expected = slabs.local(r, &whole.data, g.nx, whole.planes);
                let own: Vec<f64> = own_of(&slabs, r, &v.component(comp).data, g.nx, whole.planes);
                assert!(bits(&own, &expected), "{comp:?}: {ranks} ranks, rank {r}");
            }
            let expected = slabs.local(r, &serial.pressure().data, g.nx, g.ny);
            assert!(
                bits(&own_of(&slabs, r, &p.data, g.nx, g.ny), &expected),
                "p: {ranks} ranks, rank {r}"
            );
        }
    }
}

/// The own rows of a part carried with the step's halos, compact.
fn own_of(slabs: &Slabs, rank: usize, data: &[f64], nx: usize, planes: usize) -> Vec<f64> {
    let h = fluid_node::slab_step::HALO;
    let nzl = slabs.z(rank).len();
    let rows = nzl + 2 * h;
    (0..planes)
        .flat_map(|j| data[(j * rows + h) * nx..(j * rows + h + nzl) * nx].iter())
        .copied()
        .collect()
}

/// Every number of a health report, as bits (the non-finite value's location included).
fn health_bits(h: &fluid_node::Health) -> Vec<u64> {
    let mut v = vec![
        h.step,
        h.time.to_bits(),
        h.max_divergence.to_bits(),
        h.relative_divergence.to_bits(),
        h.cfl.to_bits(),
        h.kinetic_energy.to_bits(),
    ];
    v.extend(
        h.wall_shear
            .bottom
            .iter()
            .chain(&h.wall_shear.top)
            .map(|x| x.to_bits()),
    );
    if let Some(n) = h.non_finite {
        v.extend([n.component as u64, n.value.to_bits()]);
        v.extend(n.index.iter().map(|&i| i as u64));
    }
    v
}

fn fluctuation_bits((f, du): (fluid_node::Fluctuations, f64)) -> [u64; 5] {
    [f.uv, f.uu, f.vv, f.ww, du].map(f64::to_bits)
}

fn state_bits(s: &fluid_node::FluidState) -> Vec<u64> {
    let mut v = vec![s.step, s.time.to_bits(), u64::from(s.has_old)];
    for f in s.fields() {
        v.extend(f.data.iter().map(|x| x.to_bits()));
    }
    v
}

#[test]
fn undo_diagnostics_and_checkpoints_on_slabs_give_the_serial_bits() {
    use fluid_node::comm::Communicator;
    use fluid_node::slab_step::{SlabFluid, HALO};
    use fluid_node::{FluidParams, FluidSolver, Velocity, Walls};
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let params = FluidParams::new(2.0, 0.01, Walls::couette(1.0, g.ly));
    let vel = common::random_velocity(&g, 41);
    let force = common::random_velocity(&g, 42);
    let other = common::random_velocity(&g, 43);
    // Two steps; a third with another force, undone and taken again with the first (implicit
    // coupling's repeat); the diagnostics after each; the state after the second step is
    // restored into a fresh solver, which takes the third again.
    let mut serial = FluidSolver::new(g, params).unwrap();
    serial.set_velocity(&vel);
    let mut want = vec![];
    for f in [&force, &force, &other] {
        want.push(health_bits(&serial.step(Some(f))));
        want.push(fluctuation_bits(serial.fluctuations_and_inner_difference()).to_vec());
    }
    serial.undo_step().unwrap();
    let kept = serial.checkpoint();
    want.push(health_bits(&serial.step(Some(&force))));
    let end = state_bits(&serial.checkpoint());
    let mut fresh = FluidSolver::new(g, params).unwrap();
    fresh.restore(&kept);
    fresh.step(Some(&force));
    assert_eq!(state_bits(&fresh.checkpoint()), end, "the serial restart");
    let kept_everywhere = kept.clone();
    for ranks in 1..=3 {
        let slabs = Slabs::new(&g, ranks).unwrap();
        let runs = Threads::run(ranks, |c| {
            let r = c.rank();
            let part = |v: &Velocity| {
                let mut f = Velocity::zeros(&slabs.halo_grid(&g, r, HALO));
                for comp in fluid_node::Component::ALL {
                    let w = v.component(comp);
                    f.component_mut(comp).data =
                        slabs.local_with_halo(r, &w.data, g.nx, w.planes, HALO);
                }
                f
            };
            let (fp, op) = (part(&force), part(&other));
            let mut s = SlabFluid::new(g, params, slabs.clone(), r);
            s.set_velocity(&vel);
            let mut got = vec![];
            for f in [&fp, &fp, &op] {
                s.step(c, Some(f));
                got.push(health_bits(&s.health(c)));
                got.push(fluctuation_bits(s.fluctuations_and_inner_difference(c)).to_vec());
            }
            s.undo_step().unwrap();
            let kept = s.checkpoint(c);
            assert_eq!(
                kept.is_some(),
                r == 0,
                "the state is gathered on rank 0 only"
            );
            s.step(c, Some(&fp));
            got.push(health_bits(&s.health(c)));
            let end = s.checkpoint(c).map(|s| state_bits(&s));
            // Restarts: from the whole state every rank holds, and scattered from rank 0.
            let mut whole = SlabFluid::new(g, params, slabs.clone(), r);
            let mut scattered = SlabFluid::new(g, params, slabs.clone(), r);
            whole.restore(&kept_everywhere);
            scattered.restore_from_root(c, kept.as_ref());
            let mut restarted = vec![];
            for mut f in [whole, scattered] {
                f.step(c, Some(&fp));
                restarted.push(f.checkpoint(c).map(|s| state_bits(&s)));
            }
            (got, kept.map(|s| state_bits(&s)), end, restarted)
        });
        for (r, (got, kept_bits, end_bits, restarted)) in runs.iter().enumerate() {
            assert_eq!(got, &want, "diagnostics: {ranks} ranks, rank {r}");
            if r == 0 {
                assert_eq!(
                    kept_bits.as_ref(),
                    Some(&state_bits(&kept)),
                    "checkpoint: {ranks} ranks"
                );
                assert_eq!(
                    end_bits.as_ref(),
                    Some(&end),
                    "the step taken again: {ranks} ranks"
                );
                for (how, b) in ["whole", "scattered"].iter().zip(restarted) {
                    assert_eq!(b.as_ref(), Some(&end), "the restart ({how}): {ranks} ranks");
                }
            }
        }
    }
}

#[test]
fn a_non_finite_velocity_is_located_on_slabs_as_serially() {
    use fluid_node::comm::Communicator;
    use fluid_node::slab_step::SlabFluid;
    use fluid_node::{FluidParams, FluidSolver, Walls};
    let g = Grid::new([10, 12, 7], [1.3, 1.0, 0.8]).unwrap();
    let params = FluidParams::new(2.0, 0.01, Walls::couette(1.0, g.ly));
    // Non-finite values on several ranks: u is searched first, and of its two the first in
    // storage order (y-plane 9, on a later rank) is named, not the one on rank 0 (y-plane 10).
    // Then no non-finite value but squares that overflow: the largest is named, and of two
    // of equal magnitude on different ranks the first in storage order.
    let mut nan = common::random_velocity(&g, 51);
    nan.w.data[g.index(3, 5, 6)] = f64::NAN;
    nan.v.data[g.index(7, 4, 0) + g.plane()] = f64::INFINITY;
    nan.u.data[g.index(1, 9, 4)] = f64::NAN;
    nan.u.data[g.index(2, 10, 0)] = f64::NEG_INFINITY;
    let mut big = common::random_velocity(&g, 52);
    big.u.data[g.index(2, 3, 5)] = 1e300;
    big.w.data[g.index(4, 8, 1)] = -3e300;
    big.w.data[g.index(6, 8, 5)] = 3e300;
    use fluid_node::Component::{U, W};
    for (vel, expected) in [
        (&nan, (U, [1, 9, 4], f64::NAN)),
        (&big, (W, [4, 8, 1], -3e300)),
    ] {
        let mut serial = FluidSolver::new(g, params).unwrap();
        serial.set_velocity(vel);
        let want = serial.health();
        let named = want.non_finite.expect("named");
        assert_eq!((named.component, named.index), (expected.0, expected.1));
        assert_eq!(named.value.to_bits(), expected.2.to_bits());
        for ranks in 1..=3 {
            let slabs = Slabs::new(&g, ranks).unwrap();
            let got = Threads::run(ranks, |c| {
                let mut s = SlabFluid::new(g, params, slabs.clone(), c.rank());
                s.set_velocity(vel);
                health_bits(&s.health(c))
            });
            for (r, h) in got.iter().enumerate() {
                assert_eq!(h, &health_bits(&want), "{ranks} ranks, rank {r}");
            }
        }
    }
}

#[test]
fn force_totals_by_rows_on_slabs_give_the_serial_bits() {
    use fluid_node::comm::Communicator;
    use fluid_node::rows::{force_totals, Rows};
    use fluid_node::Velocity;
    let g = Grid::new([9, 8, 10], [1.3, 1.0, 0.8]).unwrap();
    let force = common::random_velocity(&g, 61);
    let whole = Slabs::new(&g, 1).unwrap();
    let (sums, moment) = force_totals(&Rows::serial(&whole, g.nx), &g, &force);
    let want: Vec<u64> = sums.iter().chain([&moment]).map(|x| x.to_bits()).collect();
    // Against the sums in storage order: the same to round-off (n additions, 2 n ε of the sum
    // of magnitudes).
    for (c, s) in [&force.u, &force.v, &force.w].iter().zip(sums) {
        let plain: f64 = c.data.iter().sum::<f64>() * g.cell_volume();
        let size: f64 = c.data.iter().map(|x| x.abs()).sum::<f64>() * g.cell_volume();
        assert!((plain - s).abs() <= 2.0 * c.data.len() as f64 * f64::EPSILON * size);
    }
    for ranks in 1..=3 {
        let slabs = Slabs::new(&g, ranks).unwrap();
        let got = Threads::run(ranks, |c| {
            let r = c.rank();
            let part = |f: &fluid_node::Field| fluid_node::Field {
                data: slabs.local(r, &f.data, g.nx, f.planes),
                planes: f.planes,
                plane: slabs.z(r).len() * g.nx,
            };
            let local = Velocity {
                u: part(&force.u),
                v: part(&force.v),
                w: part(&force.w),
            };
            let rows = Rows {
                comm: c,
                slabs: &slabs,
                halo: 0,
                nx: g.nx,
            };
            let (s, m) = force_totals(&rows, &g, &local);
            s.iter()
                .chain([&m])
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        });
        for (r, b) in got.iter().enumerate() {
            assert_eq!(b, &want, "{ranks} ranks, rank {r}");
        }
    }
}

#[test]
fn the_scenes_rank_limit_is_the_split_the_fluid_takes() {
    // interfaces' max_fluid_ranks (checked before any process starts) against what the slab
    // fluid accepts (Slabs::new and the 2-row halo), over small and odd grids.
    use fluid_node::slab_step::HALO;
    for nx in [4, 5, 8, 9, 16] {
        for nz in [4, 5, 7, 10, 16, 21] {
            let g = Grid::new([nx, 6, nz], [1.0, 1.0, 1.0]).unwrap();
            let most = interfaces::scene::max_fluid_ranks([nx, 6, nz]);
            for ranks in 1..=nz + 2 {
                let takes = Slabs::new(&g, ranks).is_ok_and(|s| s.check_halo(HALO).is_ok());
                assert_eq!(takes, ranks <= most, "{nx} × {nz} on {ranks} ranks");
            }
        }
    }
}
