//! Order of accuracy on the manufactured solution of [`fluid_node::exact`], with walls
//! (no-slip) and periodic x, z. The body force is evaluated at t^{n+1/2}, the time at which the
//! scheme applies it.

mod common;

use common::{order, rms_error};
use fluid_node::exact::{self, RE};
use fluid_node::{Axis, Component, Field, FluidParams, FluidSolver, Grid, Velocity, Walls};

/// The velocity at t = `tend` on an n³ grid after `steps` steps.
fn solve(n: usize, steps: usize, tend: f64) -> (Grid, Velocity) {
    let (g, u, _) = solve_with_pressure(n, steps, tend);
    (g, u)
}

/// The same, with the pressure the scheme carries then, p^{N-1/2} (at t = `tend` − Δt/2).
fn solve_with_pressure(n: usize, steps: usize, tend: f64) -> (Grid, Velocity, Field) {
    let g = Grid::new([n, n, n], [1.0, 1.0, 1.0]).unwrap();
    let dt = tend / steps as f64;
    let mut s = FluidSolver::new(g, FluidParams::new(RE, dt, Walls::default())).unwrap();
    s.set_velocity(&exact::velocity(&g, 0.0));
    // The scheme carries p^{n-1/2}: start from the exact pressure at -Δt/2.
    s.set_pressure(&exact::pressure(&g, -0.5 * dt));
    let mut f = Velocity::zeros(&g);
    for _ in 0..steps {
        let th = s.time() + 0.5 * dt;
        exact::fill_source(&g, th, &mut f);
        assert!(s.step(Some(&f)).is_finite());
    }
    (g, s.velocity().clone(), s.pressure().clone())
}

/// RMS pressure error against the exact p(tend − Δt/2), each taken about its mean (the
/// pressure is defined up to a constant).
fn pressure_error(n: usize, steps: usize, tend: f64) -> f64 {
    let (g, _, p) = solve_with_pressure(n, steps, tend);
    let exact = exact::pressure(&g, tend - 0.5 * tend / steps as f64);
    let mean = |f: &Field| f.data.iter().sum::<f64>() / f.data.len() as f64;
    let (mp, me) = (mean(&p), mean(&exact));
    let s: f64 = p
        .data
        .iter()
        .zip(&exact.data)
        .map(|(a, b)| ((a - mp) - (b - me)).powi(2))
        .sum();
    (s / p.data.len() as f64).sqrt()
}

/// RMS velocity error against the exact solution.
fn error(n: usize, steps: usize, tend: f64) -> f64 {
    let (g, u) = solve(n, steps, tend);
    rms_error(&g, &u, |c, x| exact::exact(x, tend).vel[c.index()])
}

/// Errors of `err(n, steps, tend)` on 16³, 32³, 64³ with Δt ∝ Δx (CFL ≈ 0.25) to t = 0.1, so
/// that the O(Δt²) part shrinks with the O(Δx²) part, and the two observed orders.
fn space_orders(err: fn(usize, usize, f64) -> f64) -> (Vec<f64>, f64, f64) {
    let e: Vec<f64> = [16, 32, 64].iter().map(|&n| err(n, n / 2, 0.1)).collect();
    let (p1, p2) = (order(e[0], e[1]), order(e[1], e[2]));
    (e, p1, p2)
}

#[test]
fn second_order_in_space() {
    let (e, p1, p2) = space_orders(error);
    eprintln!("manufactured, space: RMS errors {e:?}, orders {p1:.3} {p2:.3}");
    assert!((p2 - 2.0).abs() < 0.1, "observed spatial order {p2}");
}

#[test]
fn second_order_in_time() {
    // On one grid, against the same grid with a 16 times smaller step than the finest, so that the spatial
    // error cancels and only the temporal one is left.
    let (n, tend) = (16, 0.2);
    let (g, reference) = solve(n, 2048, tend);
    // The reference value at a stored point, found back from its position.
    let at = |c: Component, x: [f64; 3]| {
        let idx = Axis::ALL
            .map(|a| (x[a.index()] / g.spacing(a) - c.location(a).offset()).round() as usize);
        reference.component(c).data[g.index(idx[0], idx[1], idx[2])]
    };
    let e: Vec<f64> = [32, 64, 128]
        .iter()
        .map(|&m| rms_error(&g, &solve(n, m, tend).1, at))
        .collect();
    let (p1, p2) = (order(e[0], e[1]), order(e[1], e[2]));
    eprintln!("manufactured, time: error differences {e:?}, orders {p1:.3} {p2:.3}");
    assert!((p2 - 2.0).abs() < 0.1, "observed temporal order {p2}");
}

#[test]
fn pressure_converges_at_least_at_three_halves() {
    // The pressure p^{n+1/2} = p^{n-1/2} + φ − (Δt/2Re) ∇²φ of the rotational incremental
    // pressure correction. It is second order in space, and at least O(Δt^{3/2}) in time in
    // L2 (Guermond, Minev & Shen, CMAME 195, 2006), so with Δt ∝ Δx its order is at least 1.5
    // (measured: 2.0). A wrong sign of the ∇²φ term makes the finest grid's error grow
    // (measured order −1.4). Without the term the orders here are also 2.0: this test guards
    // the sign, not the term's presence.
    let (e, p1, p2) = space_orders(pressure_error);
    eprintln!("manufactured, pressure: RMS errors {e:?}, orders {p1:.3} {p2:.3}");
    assert!(
        p1 >= 1.5 && p2 >= 1.5,
        "observed pressure orders {p1:.3}, {p2:.3}"
    );
}
