//! Exact solutions of the Navier–Stokes equations in the channel.

mod common;

use common::{max_error, order, rms_error};
use fluid_node::{
    Component, FluidParams, FluidSolver, Grid, Harmonic, Velocity, WallVelocity, Walls,
};
use rustfft::num_complex::Complex64;

fn run(solver: &mut FluidSolver, steps: usize) {
    for _ in 0..steps {
        let h = solver.step(None);
        assert!(h.is_finite(), "non-finite velocity at step {}", h.step);
    }
}

#[test]
fn couette_profile_is_steady_to_round_off_and_reached_from_rest() {
    let g = Grid::new([8, 16, 8], [1.0, 1.0, 1.0]).unwrap();
    let walls = Walls {
        bottom: WallVelocity::steady(-0.5, 0.25),
        top: WallVelocity::steady(1.5, -0.75),
    };
    let exact = |c: Component, x: [f64; 3]| match c {
        Component::U => -0.5 + 2.0 * x[1],
        Component::W => 0.25 - 1.0 * x[1],
        Component::V => 0.0,
    };
    let mut s = FluidSolver::new(g, FluidParams::new(1.0, 0.01, walls)).unwrap();
    let mut u0 = Velocity::zeros(&g);
    u0.set_from(&g, exact);
    s.set_velocity(&u0);
    run(&mut s, 50);
    // A linear profile is reproduced exactly by every stencil: only round-off (O(10) ulps of 1.5).
    let e = max_error(&g, s.velocity(), exact);
    assert!(e < 1e-13, "Couette profile drifted by {e:e}");
    // The wall shear stress is exactly (1/Re) dU/dy on both walls.
    let h = s.health();
    for (tau, want) in [
        (h.wall_shear.bottom, [2.0, -1.0]),
        (h.wall_shear.top, [2.0, -1.0]),
    ] {
        assert!(
            (tau[0] - want[0]).abs() < 1e-12 && (tau[1] - want[1]).abs() < 1e-12,
            "{tau:?}"
        );
    }

    // From rest: the slowest mode decays like exp(-π² t/Re); t = 6 leaves e^-59 ≈ 2e-26.
    let mut s = FluidSolver::new(g, FluidParams::new(1.0, 0.01, walls)).unwrap();
    run(&mut s, 600);
    let e = max_error(&g, s.velocity(), exact);
    assert!(
        e < 1e-13,
        "Couette from rest misses the exact profile by {e:e}"
    );
}

#[test]
fn poiseuille_profile_is_exact_to_round_off() {
    // 0 = -dP/dx + u''/Re with u(0) = u(1) = 0: u = -(Re dP/dx / 2) y (1 - y).
    let g = Grid::new([4, 16, 4], [0.25, 1.0, 0.25]).unwrap();
    let (re, dpdx) = (2.0, -1.5);
    let mut params = FluidParams::new(re, 0.01, Walls::default());
    params.pressure_gradient[0] = Harmonic::constant(dpdx);
    let mut s = FluidSolver::new(g, params).unwrap();
    // Slowest mode: exp(-π² t/Re), t = 12 leaves e^-59.
    run(&mut s, 1200);
    let exact = |c: Component, x: [f64; 3]| match c {
        Component::U => -0.5 * re * dpdx * x[1] * (1.0 - x[1]),
        _ => 0.0,
    };
    // The quadratic ghost extrapolation makes the wall rows exact for parabolas.
    let e = max_error(&g, s.velocity(), exact);
    assert!(e < 1e-13, "Poiseuille profile misses by {e:e}");
    // Momentum balance: the walls carry the driving force, τ_top - τ_bottom = dP/dx · Ly.
    let h = s.health();
    let balance = h.wall_shear.top[0] - h.wall_shear.bottom[0] - dpdx;
    assert!(
        balance.abs() < 1e-12,
        "wall stress does not balance the pressure gradient: {balance:e}"
    );
}

/// Stokes' second problem in a channel: bottom wall at U cos ωt, top wall at rest.
/// u = Re[U e^{iωt} sinh(κ(Ly - y))/sinh(κ Ly)], κ = √(iω Re).
fn stokes_error(ny: usize, steps_per_period: usize) -> f64 {
    let (re, omega, amp) = (20.0, 10.0, 1.0);
    let g = Grid::new([4, ny, 4], [4.0 / ny as f64, 1.0, 4.0 / ny as f64]).unwrap();
    let kappa = (Complex64::new(0.0, omega * re)).sqrt();
    let exact = move |t: f64, y: f64| -> f64 {
        let z = Complex64::new(0.0, omega * t).exp() * (kappa * (1.0 - y)).sinh() / kappa.sinh();
        amp * z.re
    };
    let period = 2.0 * std::f64::consts::PI / omega;
    let dt = period / steps_per_period as f64;
    let walls = Walls {
        bottom: WallVelocity {
            u: Harmonic::cosine(amp, omega),
            w: Harmonic::default(),
        },
        top: WallVelocity::at_rest(),
    };
    let s = FluidSolver::new(g, FluidParams::new(re, dt, walls)).unwrap();
    two_periods_error(s, 2 * steps_per_period, exact)
}

/// Start from the exact streamwise profile u(0, y), run `steps`, and return the max error
/// against u(t, y): the common part of the oscillating channel flows below.
fn two_periods_error(mut s: FluidSolver, steps: usize, exact: impl Fn(f64, f64) -> f64) -> f64 {
    let g = *s.grid();
    let exact = &exact;
    let profile = |t: f64| {
        move |c: Component, x: [f64; 3]| {
            if c == Component::U {
                exact(t, x[1])
            } else {
                0.0
            }
        }
    };
    let mut u0 = Velocity::zeros(&g);
    u0.set_from(&g, profile(0.0));
    s.set_velocity(&u0);
    run(&mut s, steps);
    max_error(&g, s.velocity(), profile(s.time()))
}

#[test]
fn stokes_second_problem_matches_the_exact_solution_at_second_order() {
    // Boundary layer √(2/(ω Re)) = 0.1: 12.8 and 25.6 cells across it, dt ∝ Δy. Coarser pairs
    // are still pre-asymptotic (measured orders 1.82 for ny = 32/64, 1.91 for 64/128).
    let e1 = stokes_error(128, 400);
    let e2 = stokes_error(256, 800);
    let p = order(e1, e2);
    eprintln!(
        "Stokes second problem: max error {e1:.3e} (ny = 128), {e2:.3e} (ny = 256), order {p:.3}"
    );
    assert!((p - 2.0).abs() < 0.1, "observed order {p}");
    // Leading error ~ |κ|² Δy²/12 = ω Re Δy²/12 = 2.5e-4 at ny = 256, times the amplitude.
    assert!(
        e2 < 2.5e-4,
        "max error {e2:e} above the truncation estimate"
    );
}

/// Taylor–Green vortex in the x–z plane, u = ε A(y) (sin x cos z, 0, -cos x sin z), with
/// A = sin y between walls at y = 0 and π. For the linearised equations it is an exact mode
/// decaying like exp(-(2 + 1) t/Re); the nonlinear term changes the energy only at O(ε²)
/// relative (its gradient part goes into p, the rest drives an O(ε²) v), negligible at ε = 1e-3.
fn taylor_green_rate_error(n: usize) -> f64 {
    let pi = std::f64::consts::PI;
    let (re, eps, tend) = (10.0, 1e-3, 1.0);
    let g = Grid::new([n, n / 2, n], [2.0 * pi, pi, 2.0 * pi]).unwrap();
    let steps = n;
    let mut s = FluidSolver::new(
        g,
        FluidParams::new(re, tend / steps as f64, Walls::default()),
    )
    .unwrap();
    s.set_velocity(&fluid_node::exact::taylor_green(&g, eps));
    let e0 = s.health().kinetic_energy;
    run(&mut s, steps);
    let e1 = s.health().kinetic_energy;
    let rate = -(e1 / e0).ln() / (2.0 * tend);
    let exact = 3.0 / re;
    (rate / exact - 1.0).abs()
}

#[test]
fn taylor_green_vortex_decays_at_the_viscous_rate() {
    // N = 16/32 is pre-asymptotic (measured order 1.88); 32/64 gives 1.95.
    let (e1, e2) = (taylor_green_rate_error(32), taylor_green_rate_error(64));
    let p = order(e1, e2);
    eprintln!("Taylor–Green decay rate: relative error {e1:.3e} (N = 32), {e2:.3e} (N = 64), order {p:.3}");
    assert!((p - 2.0).abs() < 0.1, "observed order {p}");
    // Modified wavenumber: λ_h/λ = 1 - (k h)²/12 + O(h⁴) in every direction (k = 1 in x, y, z),
    // so the rate is low by h²/12 to leading order; the rest is O(h⁴) and O(Δt²).
    let h = 2.0 * std::f64::consts::PI / 64.0;
    let lead = h * h / 12.0;
    assert!(
        (e2 - lead).abs() < 0.1 * lead,
        "rate error {e2:e}, leading-order prediction {lead:e}"
    );
}

#[test]
fn threads_give_the_serial_result_bit_for_bit() {
    let g = Grid::new([16, 12, 10], [1.6, 1.2, 1.0]).unwrap();
    let run_on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut s =
                    FluidSolver::new(g, FluidParams::new(5.0, 0.01, Walls::couette(1.0, 1.2)))
                        .unwrap();
                let mut u = Velocity::zeros(&g);
                u.set_from(&g, |c, x| {
                    0.1 * ((c.index() + 1) as f64 * x[0] + 3.0 * x[1] + x[2]).sin()
                });
                s.set_velocity(&u);
                let mut force = Velocity::zeros(&g);
                force.set_from(&g, |c, x| {
                    0.05 * (x[0] - 2.0 * x[2] + c.index() as f64).cos()
                });
                let mut hs = Vec::new();
                for _ in 0..20 {
                    hs.push(s.step(Some(&force)));
                }
                (s.velocity().clone(), s.pressure().clone(), hs)
            })
    };
    let (u1, p1, h1) = run_on(1);
    let (u2, p2, h2) = run_on(2);
    assert!(u1 == u2 && p1 == p2, "two threads changed the solution");
    assert_eq!(h1, h2, "two threads changed the diagnostics");
    assert!(
        rms_error(&g, &u1, |_, _| 0.0) > 0.01,
        "the flow did something"
    );
}

/// Implicit coupling takes a step again from its start with another force: the undone step
/// must leave the start's state bit for bit (no copy is made: buffers are swapped back), and
/// the step taken again must be the step a fresh solver takes with that force (the advection
/// term it keeps is that of the start).
#[test]
fn an_undone_step_is_taken_again_as_if_fresh() {
    let g = Grid::new([12, 10, 8], [1.2, 1.0, 0.8]).unwrap();
    let params = FluidParams::new(2.0, 0.01, Walls::couette(1.0, 1.0));
    let force_of = |phase: f64| {
        let mut f = Velocity::zeros(&g);
        f.set_from(&g, |c, x| {
            (x[0] + 2.0 * x[1] - x[2] + c.index() as f64 + phase).sin()
        });
        f
    };
    let (f1, f2) = (force_of(0.0), force_of(1.3));
    let fresh = |steps: usize| {
        let mut s = FluidSolver::new(g, params).unwrap();
        s.set_velocity(&common::random_velocity(&g, 7));
        for _ in 0..steps {
            s.step(Some(&f1));
        }
        s
    };
    // From the first step (no AB2 history yet) and from a later one.
    for before in [0, 3] {
        let mut s = fresh(before);
        let start = s.checkpoint();
        s.step(Some(&f1));
        assert_ne!(s.checkpoint(), start, "the step changed nothing");
        s.undo_step().unwrap();
        assert!(
            s.checkpoint() == start,
            "the undone step left another state"
        );
        let again = s.step(Some(&f2));
        let mut t = fresh(before);
        let direct = t.step(Some(&f2));
        assert!(
            s.checkpoint() == t.checkpoint() && again == direct,
            "the step taken again differs from the fresh one ({before} steps before)"
        );
        // Undone twice, or after the state was set: refused.
        s.undo_step().unwrap();
        assert!(s.undo_step().is_err(), "a step was undone twice");
        s.step(Some(&f1));
        s.set_velocity(&common::random_velocity(&g, 8));
        assert!(
            s.undo_step().is_err(),
            "a step was undone after the velocity was set"
        );
        s.step(Some(&f1));
        s.set_pressure(&start.pressure);
        assert!(
            s.undo_step().is_err(),
            "a step was undone after the pressure was set"
        );
        s.step(Some(&f1));
        s.restore(&start);
        assert!(s.undo_step().is_err(), "a step was undone after a restore");
    }
    // A velocity set after an undo is stepped with its own advection term, not the one the
    // undo kept.
    let mut s = fresh(2);
    s.step(Some(&f1));
    s.undo_step().unwrap();
    let other = common::random_velocity(&g, 9);
    s.set_velocity(&other);
    let mut t = FluidSolver::new(g, params).unwrap();
    t.set_velocity(&other);
    t.set_pressure(s.pressure());
    s.step(Some(&f2));
    t.step(Some(&f2));
    assert!(
        s.velocity() == t.velocity(),
        "a stale advection term was used after the velocity was set"
    );
}

/// Oscillating channel flow (Womersley): dP/dx = A cos ωt between walls at rest at y = 0, 1.
/// u = Re[û e^{iωt}], û = -(A/(iω)) (1 - cosh(κ(y - 1/2))/cosh(κ/2)), κ = √(iω Re).
fn womersley_error(ny: usize, steps_per_period: usize) -> f64 {
    let (re, omega, amp) = (10.0, 4.0, 1.0);
    let g = Grid::new([4, ny, 4], [4.0 / ny as f64, 1.0, 4.0 / ny as f64]).unwrap();
    let kappa = Complex64::new(0.0, omega * re).sqrt();
    let exact = move |t: f64, y: f64| -> f64 {
        let shape = Complex64::new(1.0, 0.0) - (kappa * (y - 0.5)).cosh() / (kappa * 0.5).cosh();
        let uhat = -Complex64::new(amp, 0.0) / Complex64::new(0.0, omega) * shape;
        (uhat * Complex64::new(0.0, omega * t).exp()).re
    };
    let dt = 2.0 * std::f64::consts::PI / omega / steps_per_period as f64;
    let mut params = FluidParams::new(re, dt, Walls::default());
    params.pressure_gradient[0] = Harmonic::cosine(amp, omega);
    two_periods_error(
        FluidSolver::new(g, params).unwrap(),
        2 * steps_per_period,
        exact,
    )
}

#[test]
fn oscillating_pressure_gradient_drives_the_exact_womersley_flow() {
    // Stokes layers √(2/(ω Re)) = 0.22 thick, Δt ∝ Δy. The error is spatial (measured: Δt
    // four times smaller changes it by 6%), and the order approaches 2 from below as for Stokes'
    // problem (measured 1.88 for ny = 64/128): the pair 128/256 is asymptotic.
    let (e1, e2) = (womersley_error(128, 400), womersley_error(256, 800));
    let p = order(e1, e2);
    eprintln!("Womersley flow: max error {e1:.3e} (ny = 128), {e2:.3e} (ny = 256), order {p:.3}");
    assert!((p - 2.0).abs() < 0.1, "observed order {p}");
}

#[test]
fn non_finite_velocity_is_reported_with_its_place() {
    let g = Grid::new([8, 8, 8], [1.0, 1.0, 1.0]).unwrap();
    let mut s = FluidSolver::new(g, FluidParams::new(1.0, 0.01, Walls::default())).unwrap();
    assert!(s.step(None).is_finite());
    let mut u = s.velocity().clone();
    u.w.data[g.index(3, 5, 6)] = f64::NAN;
    s.set_velocity(&u);
    let h = s.health();
    let bad = h.non_finite.expect("the NaN is found");
    assert_eq!((bad.component, bad.index), (Component::W, [3, 5, 6]));
    assert!(bad.value.is_nan());
    // A step from that state spreads it, and the report still names a non-finite value.
    assert!(!s.step(None).is_finite());
}

#[test]
fn velocity_fluctuations_are_measured_about_the_plane_means() {
    // u = γ̇ y + A cos(2πz/L_z), v = B cos(2πz/L_z), w = C sin(2πx/L_x): the mean shear is
    // removed plane by plane; the discrete means of cos² and sin² over whole periods are ½,
    // so ⟨u′²⟩ = A²/2, ⟨v′²⟩ = B²/2 (interior faces), ⟨w′²⟩ = C²/2, and ⟨u′v′⟩ = AB/2 but for
    // the two cell planes at the walls, where v (zero on the wall) averages to half:
    // AB/2 · (n_y − 1)/n_y, to round-off.
    let g = Grid::new([8, 12, 16], [2.0, 1.0, 1.5]).unwrap();
    let (a, b, c) = (0.3, -0.2, 0.1);
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut u0 = Velocity::zeros(&g);
    u0.set_from(&g, |comp, x| match comp {
        Component::U => 1.7 * x[1] + a * (two_pi * x[2] / 1.5).cos(),
        Component::V => b * (two_pi * x[2] / 1.5).cos(),
        Component::W => c * (two_pi * x[0] / 2.0).sin(),
    });
    let walls = Walls {
        bottom: WallVelocity::at_rest(),
        top: WallVelocity::at_rest(),
    };
    let mut s = FluidSolver::new(g, FluidParams::new(1.0, 0.01, walls)).unwrap();
    s.set_velocity(&u0);
    let f = s.fluctuations();
    for (what, got, want) in [
        ("⟨u′v′⟩", f.uv, 0.5 * a * b * 11.0 / 12.0),
        ("⟨u′²⟩", f.uu, 0.5 * a * a),
        ("⟨v′²⟩", f.vv, 0.5 * b * b),
        ("⟨w′²⟩", f.ww, 0.5 * c * c),
    ] {
        assert!(
            (got - want).abs() < 1e-15,
            "{what} = {got}, expected {want}"
        );
    }
}

#[test]
fn the_walls_stress_balances_the_force_moment_by_the_discrete_sum_over_the_rows() {
    // Couette flow with a steady x-force varying across the channel (no v, so no Reynolds
    // stress), run to its steady state from rest (the slowest mode decays as e^(−π² t/Re):
    // t = 8 leaves e^−79). Summed by parts over the rows of cell centres, with the solver's
    // wall row (the same quadratic ghost as the recorded wall stress), the steady balance is
    // (L_y − Δy) Re τ̄_w = Δu + Re L_y F_xy: the mean wall stress against the force's moment
    // about the middle (fluid-node's `force_moment_xy`) and the shear between the first and
    // last centres. It holds to round-off; the continuous form, Re τ̄_w = γ̇ + Re F_xy, only to
    // O(Δy).
    let (re, ly) = (0.5, 1.0);
    let g = Grid::new([8, 16, 8], [1.0, ly, 1.0]).unwrap();
    let mut s = FluidSolver::new(g, FluidParams::new(re, 0.01, Walls::couette(1.0, ly))).unwrap();
    let mut force = Velocity::zeros(&g);
    force.set_from(&g, |c, x| match c {
        Component::U => 3.0 * (std::f64::consts::TAU * x[1]).cos() + 2.0 * (x[1] - 0.3),
        _ => 0.0,
    });
    for _ in 0..800 {
        assert!(s.step(Some(&force)).is_finite());
    }
    let h = s.health();
    let tau = 0.5 * (h.wall_shear.bottom[0] + h.wall_shear.top[0]);
    let f_xy = fluid_node::ibm::force_moment_xy(&g, &force);
    let u = &s.velocity().u;
    let mean = |j: usize| u.plane_slice(j).iter().sum::<f64>() / g.plane() as f64;
    let du = mean(g.ny - 1) - mean(0);
    let dy = g.dy();
    let lhs = (ly - dy) * re * tau;
    let rhs = du + re * ly * f_xy;
    // Round-off: O(100) ulps of the O(1) terms.
    assert!(
        (lhs - rhs).abs() < 1e-12,
        "(L − Δy) Re τ̄ = {lhs} against Δu + Re L F_xy = {rhs}"
    );
    let continuous = re * tau - (1.0 + re * f_xy);
    assert!(
        continuous.abs() > 1e-6,
        "the continuous form holds too well ({continuous:e}): the forcing does not test the rows"
    );
}
