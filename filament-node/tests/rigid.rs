//! The rigid fibre against its equations of motion (module `rigid`): the velocities the
//! implicit direct forcing gives in a uniform and a rotating flow (closed forms of the
//! equations, with the inertia coefficients a = b = 1), the free spin that carries no couple,
//! the forces spread to the fluid as the reaction of the body's momentum change, and a long
//! rotation that keeps the body rigid.

use filament_node::ibm::{MarkerLayout, MARKERS_PER_NODE};
use filament_node::rigid::{step_rigid, RigidFibre, RigidScratch};
use filament_node::{End, Filament, FilamentError, FilamentParams, Inertia};

type V3 = [f64; 3];

const NODES: usize = 17;
const LENGTH: f64 = 1.0;

fn params(ends: [End; 2]) -> FilamentParams {
    FilamentParams {
        length: LENGTH,
        bending: 150.0,
        inertia: Inertia::NeutrallyBuoyant,
        gravity: [0.0; 3],
        ends,
    }
}

/// A straight filament from `start` along the unit vector `e`.
fn straight(start: V3, e: V3) -> Filament {
    let ds = LENGTH / (NODES - 1) as f64;
    let x: Vec<V3> = (0..NODES)
        .map(|i| {
            let s = i as f64 * ds;
            [
                start[0] + s * e[0],
                start[1] + s * e[1],
                start[2] + s * e[2],
            ]
        })
        .collect();
    Filament::new(params([End::Free, End::Free]), &x).unwrap()
}

const LAYOUT: MarkerLayout = MarkerLayout {
    weight_per_length: std::f64::consts::FRAC_PI_4 * 0.0625 * 0.0625,
    ghost_radius: 0.03125,
};

fn markers(f: &Filament) -> (Vec<V3>, Vec<f64>) {
    let m = f.nodes() * MARKERS_PER_NODE;
    let (mut x, mut w) = (vec![[0.0; 3]; m], vec![0.0; m]);
    LAYOUT.markers(f, &mut x, &mut w).unwrap();
    (x, w)
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

struct Setup {
    body: RigidFibre,
    f: Filament,
    scratch: RigidScratch,
    spread: Vec<V3>,
}

impl Setup {
    fn new() -> Setup {
        let f = straight([0.2, 0.5, 0.3], [1.0, 0.0, 0.0]);
        Setup {
            body: RigidFibre::new(&f, [0.0; 3]).unwrap(),
            f,
            scratch: RigidScratch::default(),
            spread: vec![[0.0; 3]; NODES * MARKERS_PER_NODE],
        }
    }
    fn step(&mut self, dt: f64, u: &[V3]) {
        self.step_with(dt, 1.0, 1, u);
    }
    fn step_extra(&mut self, dt: f64, u: &[V3], extra: &[V3]) {
        step_rigid(
            &mut self.body,
            &mut self.f,
            &LAYOUT,
            dt,
            1.0,
            1,
            u,
            extra,
            &mut self.spread,
            &mut self.scratch,
        )
        .unwrap();
    }
    fn step_with(&mut self, dt: f64, gain: f64, substeps: usize, u: &[V3]) {
        step_rigid(
            &mut self.body,
            &mut self.f,
            &LAYOUT,
            dt,
            gain,
            substeps,
            u,
            &[[0.0; 3]; NODES],
            &mut self.spread,
            &mut self.scratch,
        )
        .unwrap();
    }
}

#[test]
fn in_a_uniform_flow_the_fibre_follows_the_implicit_forcing_and_feels_the_reaction() {
    // a M (U¹ − 0)/Δt = −Σ α F, F = (U¹ − U₀)/Δt: U¹ = U₀/2; then with the lagged acceleration
    // b M (U¹ − 0)/Δt: U² = (2U¹ + U₀)/2 = U₀.
    let mut s = Setup::new();
    let u0 = [0.3, -0.2, 0.1];
    let dt = 1e-3;
    let flow = vec![u0; NODES * MARKERS_PER_NODE];
    let (_, w) = markers(&s.f);
    s.step(dt, &flow);
    let (u, omega) = s.body.motion();
    for k in 0..3 {
        assert!((u[k] - 0.5 * u0[k]).abs() < 1e-14, "U¹ = {u:?}");
        assert!(omega[k].abs() < 1e-14, "Ω¹ = {omega:?}");
    }
    // The fluid is given F; the body's momentum change M U¹/Δt is −Σ α F (α = w / w_L).
    for k in 0..3 {
        let given: f64 = s
            .spread
            .iter()
            .zip(&w)
            .map(|(f, w)| w * f[k] / LAYOUT.weight_per_length)
            .sum();
        assert!(
            (given + LENGTH * u[k] / dt).abs() < 1e-12 * LENGTH * u0[k].abs().max(1e-3) / dt,
            "component {k}: Σ α F = {given}, M ΔU/Δt = {}",
            LENGTH * u[k] / dt
        );
    }
    s.step(dt, &flow);
    let (u, _) = s.body.motion();
    for k in 0..3 {
        assert!((u[k] - u0[k]).abs() < 1e-14, "U² = {u:?}");
    }
    // Moved by Δt (U¹ + U²), rigidly: the centre and every node, in their order.
    let c = s.body.centre();
    for k in 0..3 {
        let expected = [0.7, 0.5, 0.3][k] + dt * 1.5 * u0[k];
        assert!((c[k] - expected).abs() < 1e-14, "centre {c:?}");
    }
    let ds = LENGTH / (NODES - 1) as f64;
    for (i, x) in s.f.positions().iter().enumerate() {
        let start = [0.2 + i as f64 * ds, 0.5, 0.3];
        for k in 0..3 {
            assert!(
                (x[k] - start[k] - dt * 1.5 * u0[k]).abs() < 1e-14,
                "node {i} at {x:?}"
            );
        }
    }
}

#[test]
fn in_a_rigid_rotation_normal_to_the_axis_the_fibre_turns_by_the_forcing_s_share() {
    // Ω¹ = Ω₀ (D/τ)/(I/Δt + D/τ): D = Σ Δsᵢ (sᵢ² + 2r²/5) of the markers, I = Σ Δsᵢ sᵢ².
    let mut s = Setup::new();
    let dt = 2e-3;
    let omega0 = [0.0, 0.4, -0.7];
    let (x, _) = markers(&s.f);
    let c = s.body.centre();
    let flow: Vec<V3> = x.iter().map(|p| cross(omega0, sub(*p, c))).collect();
    s.step(dt, &flow);
    let (d, i) = drag_and_inertia(LENGTH);
    let ratio = (d / dt) / (i / dt + d / dt);
    let (u, omega) = s.body.motion();
    for k in 0..3 {
        assert!(u[k].abs() < 1e-13, "U¹ = {u:?}");
        assert!(
            (omega[k] - ratio * omega0[k]).abs() < 1e-12,
            "Ω¹ = {omega:?}, expected {ratio} Ω₀"
        );
    }
}

#[test]
fn a_spin_about_the_axis_is_free_no_force_and_no_motion() {
    let mut s = Setup::new();
    let (x, _) = markers(&s.f);
    let c = s.body.centre();
    let flow: Vec<V3> = x
        .iter()
        .map(|p| cross([2.0, 0.0, 0.0], sub(*p, c)))
        .collect();
    s.step(1e-3, &flow);
    let (u, omega) = s.body.motion();
    assert!(norm(u) < 1e-14 && norm(omega) < 1e-14, "{u:?} {omega:?}");
    let largest = s.spread.iter().map(|f| norm(*f)).fold(0.0, f64::max);
    // The flow's marker speed is 2 r = 0.0625; F of that size would be 62.5.
    assert!(largest < 1e-10, "a marker force {largest} for a free spin");
}

#[test]
fn under_any_flow_the_spread_forces_are_the_reaction_of_the_body_s_momentum_and_carry_no_axial_couple(
) {
    let mut s = Setup::new();
    let dt = 1e-3;
    let (x, w) = markers(&s.f);
    // A flow with shear, strain and some noise: every part of the equations acts.
    let flow: Vec<V3> = x
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let noise = ((k * 7919) % 13) as f64 / 13.0 - 0.5;
            [p[1] + 0.1 * noise, 0.3 * p[0] - 0.2 * p[2], 0.05 * noise]
        })
        .collect();
    let c = s.body.centre();
    s.step(dt, &flow);
    let (u, omega) = s.body.motion();
    let (mut force, mut torque) = ([0.0; 3], [0.0; 3]);
    for ((f, w), p) in s.spread.iter().zip(&w).zip(&x) {
        let a = w / LAYOUT.weight_per_length;
        let t = cross(sub(*p, c), *f);
        for k in 0..3 {
            force[k] -= a * f[k];
            torque[k] -= a * t[k];
        }
    }
    let (_, i) = drag_and_inertia(LENGTH);
    let scale = norm(force).max(1.0);
    for k in 0..3 {
        assert!(
            (force[k] - LENGTH * u[k] / dt).abs() < 1e-11 * scale,
            "force {force:?} against M U/Δt {:?}",
            u.map(|v| LENGTH * v / dt)
        );
    }
    // Axis x: the normal torque is I Ω/Δt, the axial one zero.
    assert!(
        torque[0].abs() < 1e-11 * scale,
        "axial couple {}",
        torque[0]
    );
    for k in 1..3 {
        assert!(
            (torque[k] - i * omega[k] / dt).abs() < 1e-11 * scale,
            "torque {torque:?} against I Ω/Δt {:?}",
            omega.map(|v| i * v / dt)
        );
    }
}

#[test]
fn a_long_rotation_keeps_the_fibre_rigid_and_turns_it_at_the_flow_s_rate() {
    let mut s = Setup::new();
    let dt = 5e-3;
    let rate = 1.5;
    let steps = 2000;
    for _ in 0..steps {
        let (x, _) = markers(&s.f);
        let c = s.body.centre();
        let flow: Vec<V3> = x
            .iter()
            .map(|p| cross([0.0, 0.0, rate], sub(*p, c)))
            .collect();
        s.step(dt, &flow);
    }
    let (_, omega) = s.body.motion();
    assert!((omega[2] - rate).abs() < 1e-9, "Ω = {omega:?}");
    let axis = s.body.axis();
    assert!((norm(axis) - 1.0).abs() < 1e-14);
    let d = s.f.diagnostics();
    assert!(
        d.inextensibility_error < 1e-12,
        "{}",
        d.inextensibility_error
    );
    assert!(d.curvature_integral < 1e-20, "{}", d.curvature_integral);
    // Turned by rate t less the start-up's lag of a few steps.
    let turned = axis[1].atan2(axis[0]);
    let expected = (rate * dt * steps as f64 + std::f64::consts::PI)
        .rem_euclid(2.0 * std::f64::consts::PI)
        - std::f64::consts::PI;
    let lag = (expected - turned).rem_euclid(2.0 * std::f64::consts::PI);
    assert!(lag < 3.0 * rate * dt, "lags by {lag} rad");
}

#[test]
fn the_state_round_trips_bit_for_bit() {
    let mut s = Setup::new();
    let flow = vec![[0.1, 0.2, 0.3]; NODES * MARKERS_PER_NODE];
    s.step(1e-3, &flow);
    let saved = s.body.state();
    let mut other = RigidFibre::new(&straight([0.0; 3], [0.0, 1.0, 0.0]), [0.0; 3]).unwrap();
    other.set_state(&saved);
    assert_eq!(other, s.body);
}

#[test]
fn a_curved_or_anchored_filament_is_not_a_rigid_fibre() {
    let mut x: Vec<V3> = (0..NODES)
        .map(|i| [i as f64 / (NODES - 1) as f64, 0.0, 0.0])
        .collect();
    let f = Filament::new(params([End::Free, End::Hinged]), &x).unwrap();
    assert!(matches!(
        RigidFibre::new(&f, [0.0; 3]),
        Err(FilamentError::RigidEnd { end: 1, .. })
    ));
    // Bent by one segment's turn at the middle (still inextensible).
    let ds = 1.0 / (NODES - 1) as f64;
    for (k, p) in x.iter_mut().enumerate().skip(NODES / 2 + 1) {
        let j = (k - NODES / 2) as f64;
        *p = [0.5 + j * ds * 0.8, j * ds * 0.6, 0.0];
    }
    let f = Filament::new(params([End::Free, End::Free]), &x).unwrap();
    assert!(matches!(
        RigidFibre::new(&f, [0.0; 3]),
        Err(FilamentError::NotStraight { .. })
    ));
}

/// A fibre of `length` from (0.2, 0.5, 0.3) along x, with the inertia `inertia`.
fn fibre(length: f64, inertia: Inertia) -> Setup {
    let ds = length / (NODES - 1) as f64;
    let x: Vec<V3> = (0..NODES)
        .map(|i| [0.2 + i as f64 * ds, 0.5, 0.3])
        .collect();
    let p = FilamentParams {
        length,
        inertia,
        ..params([End::Free, End::Free])
    };
    let f = Filament::new(p, &x).unwrap();
    Setup {
        body: RigidFibre::new(&f, [0.0; 3]).unwrap(),
        f,
        scratch: RigidScratch::default(),
        spread: vec![[0.0; 3]; NODES * MARKERS_PER_NODE],
    }
}

#[test]
fn the_forcing_gain_the_length_and_the_sub_steps_enter_as_the_equations_say() {
    let u0 = [0.3, -0.2, 0.1];
    let flow = vec![u0; NODES * MARKERS_PER_NODE];
    let dt = 1e-3;
    // Gain g (τ = Δt/g), from rest: (M/Δt + M g/Δt) U¹ = M g U₀/Δt, so U¹ = g U₀/(1 + g),
    // whatever the length M = L.
    for (length, gain) in [(0.75, 2.5), (1.6, 1.0)] {
        let mut s = fibre(length, Inertia::NeutrallyBuoyant);
        s.step_with(dt, gain, 1, &flow);
        let (u, _) = s.body.motion();
        for k in 0..3 {
            let want = gain * u0[k] / (1.0 + gain);
            assert!(
                (u[k] - want).abs() < 1e-14,
                "L {length}, g {gain}: U¹ = {u:?}"
            );
        }
    }
    // Two sub-steps h = Δt/2 with the flow held, τ = Δt: (2/Δt + 1/Δt) U = ..., from rest
    // U¹ = U₀/3, then with the lagged acceleration 3 U² = 2 U¹ + 2 (U¹ − 0) + U₀: U² = 7U₀/9;
    // the centre moves by h (U¹ + U²) = 5 Δt U₀/9 and the fluid is given the mean of the
    // two forces, (U¹ + U² − 2U₀)/(2τ) = −4 U₀/(9 Δt).
    let mut s = fibre(1.0, Inertia::NeutrallyBuoyant);
    let c0 = s.body.centre();
    s.step_with(dt, 1.0, 2, &flow);
    let (u, _) = s.body.motion();
    let c = s.body.centre();
    for k in 0..3 {
        assert!((u[k] - 7.0 * u0[k] / 9.0).abs() < 1e-14, "U = {u:?}");
        assert!(
            (c[k] - c0[k] - 5.0 * dt * u0[k] / 9.0).abs() < 1e-15,
            "C = {c:?}"
        );
        for f in &s.spread {
            assert!((f[k] + 4.0 * u0[k] / (9.0 * dt)).abs() < 1e-9, "F = {f:?}");
        }
    }
}

#[test]
fn a_fibre_of_its_own_inertia_turns_up_as_its_inertia_coefficient_says() {
    // a X_tt without the lagged acceleration (b = 0): in a rigid rotation Ω₀ normal to the
    // axis, (a I/Δt + D/τ) Ωⁿ⁺¹ = (a I/Δt) Ωⁿ + (D/τ) Ω₀ step after step, with
    // D = Σ Δsᵢ (sᵢ² + 2r²/5) and I = Σ Δsᵢ sᵢ².
    let a = 2.0;
    let mut s = fibre(1.0, Inertia::Inertial { coefficient: a });
    let dt = 2e-3;
    let omega0 = [0.0, 0.4, -0.7];
    let (d, i) = drag_and_inertia(1.0);
    let mut want = [0.0; 3];
    for _ in 0..3 {
        let (x, _) = markers(&s.f);
        let c = s.body.centre();
        let flow: Vec<V3> = x.iter().map(|p| cross(omega0, sub(*p, c))).collect();
        s.step(dt, &flow);
        for k in 0..3 {
            want[k] = (a * i / dt * want[k] + d / dt * omega0[k]) / (a * i / dt + d / dt);
        }
        let (_, omega) = s.body.motion();
        for k in 0..3 {
            assert!(
                (omega[k] - want[k]).abs() < 1e-12,
                "Ω = {omega:?}, expected {want:?}"
            );
        }
    }
}

/// D = Σ Δsᵢ (sᵢ² + 2r²/5) and I = Σ Δsᵢ sᵢ² of a fibre of `length`.
fn drag_and_inertia(length: f64) -> (f64, f64) {
    let ds = length / (NODES - 1) as f64;
    let r2 = LAYOUT.ghost_radius * LAYOUT.ghost_radius;
    let (mut d, mut i) = (0.0, 0.0);
    for k in 0..NODES {
        let share = if k == 0 || k == NODES - 1 {
            ds / 2.0
        } else {
            ds
        };
        let arm = (k as f64 - 0.5 * (NODES - 1) as f64) * ds;
        d += share * (arm * arm + 0.4 * r2);
        i += share * arm * arm;
    }
    (d, i)
}

#[test]
fn the_interaction_forces_and_gravity_move_and_turn_the_fibre_as_the_equations_say() {
    // Fluid at rest, inertia a = 2 (b = 0), L = 0.75 along x, gravity g, and per node the force
    // per length f₀ + c sᵢ n (n = y): from rest, (a M/Δt + M/τ) U = M (g + f₀) and
    // (a I/Δt + D/τ) Ω = c I (e × n), e × n = z.
    let (a, length) = (2.0, 0.75);
    let g = [0.0, -0.5, 0.1];
    let mut s = fibre(length, Inertia::Inertial { coefficient: a });
    // Gravity is a parameter of the filament: rebuild with it.
    let ds = length / (NODES - 1) as f64;
    let x: Vec<V3> = (0..NODES)
        .map(|i| [0.2 + i as f64 * ds, 0.5, 0.3])
        .collect();
    let p = FilamentParams {
        length,
        inertia: Inertia::Inertial { coefficient: a },
        gravity: g,
        ..params([End::Free, End::Free])
    };
    s.f = Filament::new(p, &x).unwrap();
    s.body = RigidFibre::new(&s.f, [0.0; 3]).unwrap();
    let (f0, c) = ([0.3, 0.2, -0.4], 1.7);
    let extra: Vec<V3> = (0..NODES)
        .map(|i| {
            let arm = (i as f64 - 0.5 * (NODES - 1) as f64) * ds;
            [f0[0], f0[1] + c * arm, f0[2]]
        })
        .collect();
    let dt = 1e-3;
    let flow = vec![[0.0; 3]; NODES * MARKERS_PER_NODE];
    s.step_extra(dt, &flow, &extra);
    let (u, omega) = s.body.motion();
    let (d, i) = drag_and_inertia(length);
    for k in 0..3 {
        let want = (g[k] + f0[k]) / (a / dt + 1.0 / dt);
        assert!((u[k] - want).abs() < 1e-13, "U = {u:?}");
    }
    let want = [0.0, 0.0, c * i / (a * i / dt + d / dt)];
    for k in 0..3 {
        assert!(
            (omega[k] - want[k]).abs() < 1e-12,
            "Ω = {omega:?}, expected {want:?}"
        );
    }
    // A second step carries the first's momentum: (a M/Δt + M/τ) U² = a M U¹/Δt + M (g + f₀).
    s.step_extra(dt, &flow, &extra);
    let (u2, _) = s.body.motion();
    for k in 0..3 {
        let want = (a * u[k] / dt + g[k] + f0[k]) / (a / dt + 1.0 / dt);
        assert!((u2[k] - want).abs() < 1e-13, "U² = {u2:?}");
    }
}

#[test]
fn a_neutrally_buoyant_fibre_carries_its_lagged_angular_acceleration() {
    // a = b = 1 in a rigid rotation Ω_f normal to the axis, from rest:
    // (I/Δt + D/τ) Ω¹ = (D/τ) Ω_f, then (I/Δt + D/τ) Ω² = (2Ω¹ − 0) I/Δt + (D/τ) Ω_f.
    let mut s = Setup::new();
    let dt = 2e-3;
    let omega_f = [0.0, 0.4, -0.7];
    let (d, i) = drag_and_inertia(LENGTH);
    let den = i / dt + d / dt;
    let mut previous = [0.0; 3];
    for n in 0..2 {
        let (x, _) = markers(&s.f);
        let c = s.body.centre();
        let flow: Vec<V3> = x.iter().map(|p| cross(omega_f, sub(*p, c))).collect();
        s.step(dt, &flow);
        let (_, omega) = s.body.motion();
        for k in 0..3 {
            let want = if n == 0 {
                d / dt * omega_f[k] / den
            } else {
                (2.0 * previous[k] * i / dt + d / dt * omega_f[k]) / den
            };
            assert!((omega[k] - want).abs() < 1e-12, "step {n}: Ω = {omega:?}");
        }
        previous = omega;
    }
}
