//! The filament side of the IBM coupling: markers, direct forcing, sub-stepping.

use filament_node::filament::shape_from_angle;
use filament_node::ibm::{
    couple_force, step_coupled, CouplingScratch, MarkerLayout, MARKERS_PER_NODE,
};
use filament_node::{Drag, End, Filament, FilamentParams, Inertia, Workspace};

/// A filament bent by `curl` (0: straight, hence stress-free).
fn filament_bent(inertia: Inertia, curl: f64) -> Filament {
    let params = FilamentParams {
        length: 1.0,
        bending: 0.02,
        inertia,
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    };
    let (start, e1, e2) = ([0.2, 0.3, 0.1], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]);
    let x = shape_from_angle(17, 1.0, start, e1, e2, |s| curl * (2.0 * s).sin());
    Filament::new(params, &x).unwrap()
}

fn filament(inertia: Inertia) -> Filament {
    filament_bent(inertia, 0.4)
}

const LAYOUT: MarkerLayout = MarkerLayout {
    weight_per_length: std::f64::consts::PI / 4.0 / 256.0,
    ghost_radius: 1.0 / 16.0,
};

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn markers_are_the_nodes_and_four_ghosts_on_the_cross_section() {
    let f = filament(Inertia::NeutrallyBuoyant);
    let n = f.nodes();
    let mut x = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut w = vec![0.0; n * MARKERS_PER_NODE];
    LAYOUT.markers(&f, &mut x, &mut w).unwrap();
    let p = f.positions();
    for i in 0..n {
        let t = {
            let (a, b) = (p[i.saturating_sub(1)], p[(i + 1).min(n - 1)]);
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
        };
        assert_eq!(x[i * MARKERS_PER_NODE], p[i]);
        for m in 1..MARKERS_PER_NODE {
            let r = {
                let g = x[i * MARKERS_PER_NODE + m];
                [g[0] - p[i][0], g[1] - p[i][1], g[2] - p[i][2]]
            };
            // At the ghost radius and normal to the tangent, to round-off.
            assert!((dot(r, r).sqrt() - LAYOUT.ghost_radius).abs() < 1e-15);
            assert!(
                dot(r, t).abs() < 1e-14 * dot(t, t).sqrt(),
                "ghost not on the cross-section"
            );
        }
    }
    // Σ w = (π/4) r_p² L (trapezoidal in s), to round-off.
    let total: f64 = w.iter().sum();
    assert!((total - LAYOUT.weight_per_length).abs() < 1e-15);
}

#[test]
fn a_filament_moving_with_a_uniform_flow_feels_no_force() {
    for inertia in [
        Inertia::NeutrallyBuoyant,
        Inertia::Inertial { coefficient: 1.0 },
    ] {
        let mut f = filament_bent(inertia, 0.0);
        let n = f.nodes();
        let (v, dt) = ([0.4, -0.1, 0.25], 1e-3);
        f.set_velocity(&vec![v; n], dt).unwrap();
        let x0 = f.positions().to_vec();
        let u_ib = vec![v; n * MARKERS_PER_NODE];
        let mut spread = vec![[1.0; 3]; n * MARKERS_PER_NODE];
        let mut scratch = CouplingScratch::default();
        let steps = 200;
        for _ in 0..steps {
            step_coupled(
                &mut f,
                &LAYOUT,
                dt,
                1.0,
                1,
                &u_ib,
                &vec![[0.0; 3]; n],
                &mut spread,
                &mut scratch,
            )
            .unwrap();
            // U = U_ib at every marker: exactly zero force, up to the round-off of (Xⁿ - Xⁿ⁻¹)/Δt.
            let fmax = spread.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!(
                fmax < 1e-8,
                "{inertia:?}: force {fmax:e} on a filament moving with the flow"
            );
        }
        // Rigid translation by v t, to the round-off accumulated over the steps.
        for (a, b) in f.positions().iter().zip(&x0) {
            for c in 0..3 {
                let want = b[c] + v[c] * dt * steps as f64;
                assert!(
                    (a[c] - want).abs() < 1e-10,
                    "{inertia:?}: {a:?} vs {b:?} + v t"
                );
            }
        }
    }
}

#[test]
fn neutrally_buoyant_filament_is_carried_by_a_uniform_flow_and_stays_inextensible() {
    // From rest in a flow frozen at V: the implicit direct forcing brings the filament to V; for
    // rigid motion the displacement per step obeys 2Dⁿ⁺¹ = 2Dⁿ - Dⁿ⁻¹ + VΔt, |g| = 1/√2.
    let mut f = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
    let n = f.nodes();
    let (v, dt) = ([0.3, 0.2, -0.1], 1e-3);
    let u_ib = vec![v; n * MARKERS_PER_NODE];
    let mut spread = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut scratch = CouplingScratch::default();
    let mut worst = 0.0_f64;
    for _ in 0..2000 {
        let d = step_coupled(
            &mut f,
            &LAYOUT,
            dt,
            1.0,
            1,
            &u_ib,
            &vec![[0.0; 3]; n],
            &mut spread,
            &mut scratch,
        )
        .unwrap();
        assert!(d.finite);
        worst = worst.max(d.inextensibility_error);
    }
    let (x, x1) = (f.positions(), f.previous_positions());
    for i in 0..n {
        for c in 0..3 {
            let u = (x[i][c] - x1[i][c]) / dt;
            assert!(
                (u - v[c]).abs() < 1e-6,
                "node {i} moves at {u}, the flow at {}",
                v[c]
            );
        }
    }
    // The shape is stress-free and only carried: the penalty keeps the strain at round-off.
    assert!(worst < 1e-9, "strain {worst:e}");
}

/// The plain drag step that [`step_coupled`] takes, written out from its documentation: the
/// applied force per node (the couple of the sampled flow plus `extra`) and the drag towards
/// the mean of each node's marker velocities, for a granted step `dt`.
fn drag_step_inputs(
    f: &Filament,
    u_ib: &[[f64; 3]],
    extra: &[[f64; 3]],
    dt: f64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let n = f.nodes();
    let mean: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let mut s = [0.0; 3];
            for m in 0..MARKERS_PER_NODE {
                for c in 0..3 {
                    s[c] += u_ib[i * MARKERS_PER_NODE + m][c];
                }
            }
            s.map(|v| v / MARKERS_PER_NODE as f64)
        })
        .collect();
    let (mut couples, mut spin, mut force) =
        (vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    let x0 = f.positions().to_vec();
    LAYOUT
        .flow_couples(&x0, u_ib, dt, &mut couples, &mut spin)
        .unwrap();
    couple_force(&x0, f.spacing(), &couples, &mut force).unwrap();
    for (f, e) in force.iter_mut().zip(extra) {
        for c in 0..3 {
            f[c] += e[c];
        }
    }
    (force, mean)
}

#[test]
fn one_substep_is_the_plain_coupled_step_and_more_stay_stable() {
    let n = 17;
    let u_ib: Vec<[f64; 3]> = (0..n * MARKERS_PER_NODE)
        .map(|k| [0.1 * (k % 3) as f64, 0.05, -0.02])
        .collect();
    let extra = vec![[0.0, 0.01, 0.0]; n];
    let dt = 1e-3;
    // k = 1 against the same step written out by hand.
    let mut a = filament(Inertia::NeutrallyBuoyant);
    let mut b = a.clone();
    let mut spread = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut scratch = CouplingScratch::default();
    step_coupled(
        &mut a,
        &LAYOUT,
        dt,
        1.0,
        1,
        &u_ib,
        &extra,
        &mut spread,
        &mut scratch,
    )
    .unwrap();
    let (force, mean) = drag_step_inputs(&b, &u_ib, &extra, dt);
    let drag = Drag {
        kappa: 1.0 / dt,
        target: Some(&mean),
        rotation: LAYOUT.rotational_drag(dt),
    };
    b.step_with_drag(dt, &force, drag, &mut Workspace::default())
        .unwrap();
    assert!(
        a.positions() == b.positions(),
        "one sub-step differs from the plain step"
    );
    // The spread forces are those of the new velocity: (Uⁿ⁺¹ - U_ib)/Δt at the node marker; the
    // ghosts move with U + ω × r_g, Σ_g r_g = 0, so their sum is (4Uⁿ⁺¹ - Σ_g U_ib,g)/Δt.
    for i in 0..n {
        let u = |c: usize| (b.positions()[i][c] - b.previous_positions()[i][c]) / dt;
        for c in 0..3 {
            let k = i * MARKERS_PER_NODE;
            let want = (u(c) - u_ib[k][c]) / dt;
            let got = spread[k][c];
            // Same formula; x/Δt against x·(1/Δt): a few ulps.
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
                "{got} vs {want}"
            );
            let ghosts: f64 = (1..MARKERS_PER_NODE).map(|g| spread[k + g][c]).sum();
            let sampled: f64 = (1..MARKERS_PER_NODE).map(|g| u_ib[k + g][c]).sum();
            let want = (4.0 * u(c) - sampled) / dt;
            assert!(
                (ghosts - want).abs() <= 1e-12 * want.abs().max(1.0 / dt),
                "ghost forces sum to {ghosts}, not {want}"
            );
        }
    }
    // Four sub-steps: stable and inextensible over many granted steps.
    let mut c = filament(Inertia::NeutrallyBuoyant);
    for _ in 0..500 {
        let d = step_coupled(
            &mut c,
            &LAYOUT,
            dt,
            1.0,
            4,
            &u_ib,
            &extra,
            &mut spread,
            &mut scratch,
        )
        .unwrap();
        assert!(d.finite && d.inextensibility_error < 1e-3, "{d:?}");
    }
    assert!(step_coupled(
        &mut c,
        &LAYOUT,
        dt,
        1.0,
        0,
        &u_ib,
        &extra,
        &mut spread,
        &mut scratch
    )
    .is_err());
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Σ of a list of three-vectors.
fn total(v: impl Iterator<Item = [f64; 3]>) -> [f64; 3] {
    v.fold([0.0; 3], |s, a| [s[0] + a[0], s[1] + a[1], s[2] + a[2]])
}

/// Node shares of length: Δs inside, Δs/2 at the ends.
fn share(i: usize, n: usize, ds: f64) -> f64 {
    if i == 0 || i == n - 1 {
        0.5 * ds
    } else {
        ds
    }
}

#[test]
fn couples_exert_no_net_force_and_their_torque_along_the_segments() {
    let f = filament(Inertia::NeutrallyBuoyant);
    let (x, n, ds) = (f.positions().to_vec(), f.nodes(), f.spacing());
    let m: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let s = i as f64;
            [(0.7 * s).sin(), (0.3 * s).cos() - 0.2, 0.1 * s - 0.5]
        })
        .collect();
    let mut out = vec![[0.0; 3]; n];
    couple_force(&x, ds, &m, &mut out).unwrap();
    let force = total((0..n).map(|i| out[i].map(|v| v * share(i, n, ds))));
    let torque = total((0..n).map(|i| cross(x[i], out[i].map(|v| v * share(i, n, ds)))));
    // Σ over segments of Δs μ⊥, μ the segment's mean couple, ⊥ to its tangent.
    let want = total((0..n - 1).map(|k| {
        let d = sub(x[k + 1], x[k]);
        let l = dot(d, d).sqrt();
        let t = d.map(|v| v / l);
        let mu = [0, 1, 2].map(|c| 0.5 * (m[k][c] + m[k + 1][c]));
        let along = dot(mu, t);
        [0, 1, 2].map(|c| l * (mu[c] - along * t[c]))
    }));
    let scale = m.iter().map(|v| dot(*v, *v).sqrt()).sum::<f64>() * ds;
    for c in 0..3 {
        assert!(force[c].abs() < 1e-14 * scale, "net force {force:?}");
        assert!(
            (torque[c] - want[c]).abs() < 1e-13 * scale,
            "torque {torque:?}, want {want:?}"
        );
    }
    // A couple along a straight filament (twist) exerts nothing.
    let g = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
    let p = g.positions();
    let t = sub(p[1], p[0]).map(|v| v / g.spacing());
    let twist: Vec<[f64; 3]> = (0..n).map(|i| t.map(|v| v * (1.0 + i as f64))).collect();
    couple_force(p, g.spacing(), &twist, &mut out).unwrap();
    let fmax = out.iter().flatten().fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(
        fmax < 1e-12 * n as f64 / g.spacing(),
        "twist gives {fmax:e}"
    );
}

/// Velocity of the linear flow G x at every marker of `f`.
fn sample(f: &Filament, g: &[[f64; 3]; 3], markers: &mut [[f64; 3]], u: &mut [[f64; 3]]) {
    let mut w = vec![0.0; markers.len()];
    LAYOUT.markers(f, markers, &mut w).unwrap();
    for (x, v) in markers.iter().zip(u.iter_mut()) {
        *v = [0, 1, 2].map(|r| dot(g[r], *x));
    }
}

#[test]
fn angular_momentum_given_to_a_straight_filament_is_taken_from_the_fluid() {
    // A general linear flow (strain, rotation about all axes) and a straight filament across it.
    let g = [[0.3, 1.0, -0.2], [0.1, -0.5, 0.7], [-0.4, 0.2, 0.2]];
    let mut f = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
    let (n, ds, dt) = (f.nodes(), f.spacing(), 1e-3);
    let mut markers = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut weights = vec![0.0; n * MARKERS_PER_NODE];
    let mut u_ib = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    sample(&f, &g, &mut markers, &mut u_ib);
    LAYOUT.markers(&f, &mut markers, &mut weights).unwrap();
    let x0 = f.positions().to_vec();
    let mut spread = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut scratch = CouplingScratch::default();
    let zero = vec![[0.0; 3]; n];
    step_coupled(
        &mut f,
        &LAYOUT,
        dt,
        1.0,
        1,
        &u_ib,
        &zero,
        &mut spread,
        &mut scratch,
    )
    .unwrap();

    // What the filament felt, per unit length: drag with the new velocity, couple, rotational drag.
    let u: Vec<[f64; 3]> = (0..n)
        .map(|i| sub(f.positions()[i], x0[i]).map(|v| v / dt))
        .collect();
    let (mut m, mut spin, mut fc) = (zero.clone(), zero.clone(), zero.clone());
    LAYOUT
        .flow_couples(&x0, &u_ib, dt, &mut m, &mut spin)
        .unwrap();
    couple_force(&x0, ds, &m, &mut fc).unwrap();
    let c = LAYOUT.rotational_drag(dt);
    let felt: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let mean = total((0..MARKERS_PER_NODE).map(|k| u_ib[i * MARKERS_PER_NODE + k]))
                .map(|v| v / MARKERS_PER_NODE as f64);
            let d2 = match i {
                0 => sub(u[1], u[0]).map(|v| 2.0 * v),
                _ if i == n - 1 => sub(u[n - 2], u[n - 1]).map(|v| 2.0 * v),
                _ => [0, 1, 2].map(|k| u[i + 1][k] - 2.0 * u[i][k] + u[i - 1][k]),
            };
            let l = LAYOUT.weight_per_length * share(i, n, ds);
            [0, 1, 2].map(|k| l * ((mean[k] - u[i][k]) / dt + fc[i][k] + c * d2[k] / (ds * ds)))
        })
        .collect();
    let on_filament = (
        total(felt.iter().copied()),
        total((0..n).map(|i| cross(x0[i], felt[i]))),
    );
    let given = |i: usize| spread[i].map(|v| v * weights[i]);
    let on_fluid = (
        total((0..markers.len()).map(given)),
        total((0..markers.len()).map(|i| cross(markers[i], given(i)))),
    );
    // Round-off of sums of terms of size |F| w ~ |G| r w / Δt.
    let size: f64 = (0..markers.len())
        .map(|i| dot(given(i), given(i)).sqrt())
        .sum();
    for k in 0..3 {
        let (df, dm) = (
            on_filament.0[k] + on_fluid.0[k],
            on_filament.1[k] + on_fluid.1[k],
        );
        assert!(
            df.abs() < 1e-12 * size,
            "force imbalance {df:e} of {size:e}"
        );
        assert!(
            dm.abs() < 1e-12 * size,
            "torque imbalance {dm:e} of {size:e}"
        );
    }
    // The couple is not negligible here: the ghosts' share of the torque.
    let ghosts = total((0..markers.len()).map(|i| {
        let node = markers[i - i % MARKERS_PER_NODE];
        cross(sub(markers[i], node), given(i))
    }));
    assert!(dot(ghosts, ghosts).sqrt() > 1e-3 * dot(on_fluid.1, on_fluid.1).sqrt());
}

#[test]
fn a_filament_turning_with_a_rigidly_rotating_flow_exchanges_no_couple() {
    // u = Ω × x about an axis through the filament's midpoint: normal to it (the filament turns
    // with the flow), and along it (the flow spins around the filament, which is free to spin).
    let f = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
    let (n, dt) = (f.nodes(), 1e-3);
    let mid = f.positions()[n / 2];
    let t = sub(f.positions()[1], f.positions()[0]).map(|v| v / f.spacing());
    let normal = cross(t, [0.0, 0.0, 1.0]);
    let normal = normal.map(|v| v / dot(normal, normal).sqrt());
    for (axis, steps) in [(normal, 400), (t, 1)] {
        let mut f = f.clone();
        let omega = axis.map(|v| 0.8 * v);
        // G x = Ω × (x - mid) as a matrix acting on x, with the offset folded in below.
        let g = [
            [0.0, -omega[2], omega[1]],
            [omega[2], 0.0, -omega[0]],
            [-omega[1], omega[0], 0.0],
        ];
        let shift = [0, 1, 2].map(|r| dot(g[r], mid));
        let mut markers = vec![[0.0; 3]; n * MARKERS_PER_NODE];
        let mut u_ib = vec![[0.0; 3]; n * MARKERS_PER_NODE];
        let mut spread = vec![[0.0; 3]; n * MARKERS_PER_NODE];
        let mut scratch = CouplingScratch::default();
        let zero = vec![[0.0; 3]; n];
        for _ in 0..steps {
            sample(&f, &g, &mut markers, &mut u_ib);
            u_ib.iter_mut().for_each(|u| *u = sub(*u, shift));
            step_coupled(
                &mut f,
                &LAYOUT,
                dt,
                1.0,
                1,
                &u_ib,
                &zero,
                &mut spread,
                &mut scratch,
            )
            .unwrap();
        }
        // Couple of the ghost forces about their node, against the couple 2r²|Ω|/Δt that ghosts
        // held still would exchange: the rest is the step's lag, O(|Ω|Δt).
        let r = LAYOUT.ghost_radius;
        let still = 2.0 * r * r * dot(omega, omega).sqrt() / dt;
        for i in 1..n - 1 {
            let k = i * MARKERS_PER_NODE;
            let couple = total(
                (1..MARKERS_PER_NODE)
                    .map(|g| cross(sub(markers[k + g], markers[k]), spread[k + g])),
            );
            let size = dot(couple, couple).sqrt();
            assert!(
                size < 2.0 * dot(omega, omega).sqrt() * dt * still,
                "node {i}: couple {size:e} against {still:e} (axis {axis:?})"
            );
        }
    }
}

#[test]
fn a_filament_aligned_with_a_shear_flow_turns_with_the_vorticity() {
    // u = (y, 0, 0): at alignment every node sees the flow at rest (mean over its markers); only
    // the ghost couple turns the filament, clockwise about z.
    let params = FilamentParams {
        length: 1.0,
        bending: 1.0,
        inertia: Inertia::NeutrallyBuoyant,
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    };
    let x = shape_from_angle(
        17,
        1.0,
        [-0.5, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        |_| 0.0,
    );
    let mut f = Filament::new(params, &x).unwrap();
    let (n, dt) = (f.nodes(), 1e-3);
    let g = [[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]];
    let mut markers = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut u_ib = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut spread = vec![[0.0; 3]; n * MARKERS_PER_NODE];
    let mut scratch = CouplingScratch::default();
    let zero = vec![[0.0; 3]; n];
    let mut last = 0.0;
    for step in 0..200 {
        sample(&f, &g, &mut markers, &mut u_ib);
        let d = step_coupled(
            &mut f,
            &LAYOUT,
            dt,
            1.0,
            1,
            &u_ib,
            &zero,
            &mut spread,
            &mut scratch,
        )
        .unwrap();
        assert!(d.finite && d.inextensibility_error < 1e-6, "{d:?}");
        // Orientation's y component: falls monotonically from 0 (clockwise turn).
        let y = d.orientation[1];
        assert!(
            y < last || (step == 0 && y <= last),
            "step {step}: {y} after {last}"
        );
        last = y;
        assert!(d.orientation[2].abs() < 1e-12, "left the shear plane");
    }
}

#[test]
fn the_stresslet_of_a_force_dipole_is_its_analytic_value() {
    // Two markers (weights 1 and 3) with forces w₁F₁ = −w₂F₂: a force dipole, whose first moment
    // about any point is S = −Σ w F ⊗ x = −F₁ ⊗ (x₁ − x₂) (the minus: −wF is the force the fluid
    // exerts on the filament). With F₁ = (0.6, −1.2, 0.3), x₁ − x₂ = (−0.2, 0.4, −0.3), by hand:
    //   S = [[0.12, −0.24, 0.18], [−0.24, 0.48, −0.36], [0.06, −0.12, 0.09]].
    // A second filament of two markers (weight 2) pulled by the same force (0, 1, 0) at both
    // adds nothing about its weighted centre (1, 1.5, 1) (a net force has no first moment
    // there; about the origin it would add S_yy = −6).
    let positions = [
        [0.3, 0.5, 0.1],
        [0.5, 0.1, 0.4],
        [1.0, 1.0, 1.0],
        [1.0, 2.0, 1.0],
    ];
    let weights = [1.0, 3.0, 2.0, 2.0];
    let forces = [
        [0.6, -1.2, 0.3],
        [-0.2, 0.4, -0.1],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let s = filament_node::ibm::stresslet(&positions, &weights, &forces, 2);
    let want = [
        [0.12, -0.24, 0.18],
        [-0.24, 0.48, -0.36],
        [0.06, -0.12, 0.09],
    ];
    for i in 0..3 {
        for j in 0..3 {
            // Round-off of O(1) products and sums: 1e-15.
            assert!(
                (s[i][j] - want[i][j]).abs() < 1e-15,
                "S[{i}][{j}] = {} against {} by hand ({s:?})",
                s[i][j],
                want[i][j]
            );
        }
    }
}

#[test]
fn a_layout_without_a_positive_finite_radius_or_weight_is_refused() {
    // Checked by the library, not only by the scene: zero, negative and non-finite values,
    // each refused with the value, and a coupled step with such a layout changes nothing.
    assert!(LAYOUT.validate().is_ok());
    for bad in [0.0, -1.0 / 16.0, f64::NAN, f64::INFINITY] {
        let r = MarkerLayout {
            ghost_radius: bad,
            ..LAYOUT
        };
        assert!(
            matches!(r.validate(), Err(filament_node::FilamentError::InvalidGhostRadius { value }) if value.to_bits() == bad.to_bits()),
            "ghost radius {bad} accepted"
        );
        let w = MarkerLayout {
            weight_per_length: bad,
            ..LAYOUT
        };
        assert!(
            matches!(w.validate(), Err(filament_node::FilamentError::InvalidMarkerWeight { value }) if value.to_bits() == bad.to_bits()),
            "marker weight {bad} accepted"
        );
        let mut f = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
        let before = f.positions().to_vec();
        let n = f.nodes();
        let m = n * MARKERS_PER_NODE;
        let mut spread = vec![[0.0; 3]; m];
        let result = step_coupled(
            &mut f,
            &r,
            1e-3,
            1.0,
            1,
            &vec![[0.1, 0.0, 0.0]; m],
            &vec![[0.0; 3]; n],
            &mut spread,
            &mut CouplingScratch::default(),
        );
        assert!(result.is_err(), "a coupled step with ghost radius {bad}");
        assert_eq!(
            f.positions(),
            &before[..],
            "the refused step moved the filament"
        );
    }
}

#[test]
fn slices_of_the_wrong_length_are_refused_naming_them() {
    use filament_node::FilamentError::LengthMismatch;
    let mut f = filament_bent(Inertia::NeutrallyBuoyant, 0.0);
    let n = f.nodes();
    let m = n * MARKERS_PER_NODE;
    let (mut x, mut w) = (vec![[0.0; 3]; m - 1], vec![0.0; m]);
    assert!(matches!(
        LAYOUT.markers(&f, &mut x, &mut w),
        Err(LengthMismatch { what: "marker positions", got, expected }) if got == m - 1 && expected == m
    ));
    let mut x = vec![[0.0; 3]; m];
    let mut w = vec![0.0; m + 1];
    assert!(matches!(
        LAYOUT.markers(&f, &mut x, &mut w),
        Err(LengthMismatch {
            what: "marker weights",
            ..
        })
    ));
    let mut spread = vec![[0.0; 3]; m];
    let mut scratch = CouplingScratch::default();
    let zero = vec![[0.0; 3]; n];
    let short = vec![[0.0; 3]; m - 5];
    assert!(matches!(
        step_coupled(
            &mut f,
            &LAYOUT,
            1e-3,
            1.0,
            1,
            &short,
            &zero,
            &mut spread,
            &mut scratch
        ),
        Err(LengthMismatch {
            what: "marker velocities",
            ..
        })
    ));
    let mut out = vec![[0.0; 3]; n - 1];
    assert!(matches!(
        couple_force(f.positions(), 1.0 / 16.0, &zero, &mut out),
        Err(LengthMismatch {
            what: "couple forces",
            ..
        })
    ));
}

#[test]
fn sub_steps_are_steps_of_dt_over_k_and_the_fluid_gets_their_mean_force() {
    // k = 3 sub-steps of h = Δt/3 with the interpolated velocities held, written out by hand:
    // each the plain drag step of h (couples and target from the step's start), and the node
    // markers' spread force the mean over the sub-steps of (U − U_ib)/Δt, U = (X − X_prev)/h.
    let n = 17;
    let m = n * MARKERS_PER_NODE;
    let u_ib: Vec<[f64; 3]> = (0..m)
        .map(|k| [0.1 * (k % 3) as f64, 0.05, -0.02])
        .collect();
    let extra = vec![[0.0, 0.01, 0.0]; n];
    let (dt, k) = (1e-3, 3);
    let h = dt / k as f64;
    let mut a = filament(Inertia::NeutrallyBuoyant);
    let mut b = a.clone();
    let mut spread = vec![[0.0; 3]; m];
    step_coupled(
        &mut a,
        &LAYOUT,
        dt,
        1.0,
        k,
        &u_ib,
        &extra,
        &mut spread,
        &mut CouplingScratch::default(),
    )
    .unwrap();
    let (force, mean) = drag_step_inputs(&b, &u_ib, &extra, dt);
    let drag = Drag {
        kappa: 1.0 / dt,
        target: Some(&mean),
        rotation: LAYOUT.rotational_drag(dt),
    };
    let mut node_force = vec![[0.0; 3]; n];
    let mut work = Workspace::default();
    for _ in 0..k {
        b.step_with_drag(h, &force, drag, &mut work).unwrap();
        for i in 0..n {
            for c in 0..3 {
                let u = (b.positions()[i][c] - b.previous_positions()[i][c]) / h;
                node_force[i][c] += (u - u_ib[i * MARKERS_PER_NODE][c]) / dt / k as f64;
            }
        }
    }
    assert!(
        a.positions() == b.positions(),
        "{k} sub-steps differ from {k} plain steps of Δt/{k}"
    );
    for i in 0..n {
        for c in 0..3 {
            let (got, want) = (spread[i * MARKERS_PER_NODE][c], node_force[i][c]);
            // The same sums in another order: a few ulps of the largest term, |U_ib|/Δt.
            assert!(
                (got - want).abs() <= 1e-12 / dt,
                "node {i}, component {c}: spread {got}, mean force {want}"
            );
        }
    }
}

#[test]
fn a_time_step_that_is_not_positive_and_finite_is_refused() {
    let mut f = filament(Inertia::NeutrallyBuoyant);
    let n = f.nodes();
    let m = n * MARKERS_PER_NODE;
    let mut spread = vec![[0.0; 3]; m];
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let r = step_coupled(
            &mut f,
            &LAYOUT,
            dt,
            1.0,
            1,
            &vec![[0.0; 3]; m],
            &vec![[0.0; 3]; n],
            &mut spread,
            &mut CouplingScratch::default(),
        );
        assert!(
            matches!(r, Err(filament_node::FilamentError::NonPositiveTimeStep { value }) if value.to_bits() == dt.to_bits()),
            "Δt = {dt}: {r:?}"
        );
    }
}

#[test]
fn the_net_force_moment_is_what_the_stresslets_leave_of_the_first_moment_about_the_middle() {
    // Filament 1: the force dipole of the test above (no net force): no net-force moment.
    // Filament 2: two markers (weight 2) at y = 1 and 2, both pushed by (0.5, 0, 0): net force
    // 2 along x at its centre y = 1.5, so about the plane y = 1 the moment is −2 · 0.5 = −1 (by
    // hand), while its stresslet about its centre has S_xy = 0.
    let positions = [
        [0.3, 0.5, 0.1],
        [0.5, 0.1, 0.4],
        [1.0, 1.0, 1.0],
        [3.0, 2.0, 0.5],
    ];
    let weights = [1.0, 3.0, 2.0, 2.0];
    let forces = [
        [0.6, -1.2, 0.3],
        [-0.2, 0.4, -0.1],
        [0.5, 0.0, 0.0],
        [0.5, 0.0, 0.0],
    ];
    let middle = 1.0;
    let m = filament_node::ibm::net_force_moment_xy(&positions, &weights, &forces, 2, middle);
    assert!((m - (-1.0)).abs() < 1e-15, "moment {m} against −1 by hand");
    // With it, the stresslets make the markers' first moment about the plane, summed here
    // marker by marker: −Σ w F_x (y − 1) = −(1·0.6·(−0.5) + 3·(−0.2)·(−0.9) + 0 + 2·0.5·1).
    let s = filament_node::ibm::stresslet(&positions, &weights, &forces, 2);
    let direct: f64 = -positions
        .iter()
        .zip(&weights)
        .zip(&forces)
        .map(|((x, w), f)| w * f[0] * (x[1] - middle))
        .sum::<f64>();
    assert!((direct - (-1.24)).abs() < 1e-15, "{direct}");
    assert!(
        (s[0][1] + m - direct).abs() < 1e-15,
        "S_xy {} + moment {m} against the first moment {direct}",
        s[0][1]
    );
    // Forces without a net part on any filament (a dipole each) have none.
    let dipoles = [
        [0.6, -1.2, 0.3],
        [-0.2, 0.4, -0.1],
        [0.5, 0.0, 0.0],
        [-0.5, 0.0, 0.0],
    ];
    let z = filament_node::ibm::net_force_moment_xy(&positions, &weights, &dipoles, 2, middle);
    assert!(z.abs() < 1e-15, "{z}");
}
