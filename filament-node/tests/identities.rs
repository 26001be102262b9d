//! Properties every filament model must have.

use filament_node::filament::shape_from_angle;
use filament_node::{Drag, End, Filament, FilamentError, FilamentParams, Inertia, Workspace};

fn params(ends: [End; 2], inertia: Inertia) -> FilamentParams {
    FilamentParams {
        length: 1.0,
        bending: 0.5,
        inertia,
        gravity: [0.0; 3],
        ends,
    }
}

fn straight(nodes: usize, dir: [f64; 3], origin: [f64; 3]) -> Vec<[f64; 3]> {
    let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let ds = 1.0 / (nodes - 1) as f64;
    (0..nodes)
        .map(|i| {
            let s = i as f64 * ds / n;
            [
                origin[0] + s * dir[0],
                origin[1] + s * dir[1],
                origin[2] + s * dir[2],
            ]
        })
        .collect()
}

#[test]
fn straight_filament_at_rest_has_no_bending_force_and_no_tension() {
    for inertia in [
        Inertia::Inertial { coefficient: 1.0 },
        Inertia::NeutrallyBuoyant,
    ] {
        let x0 = straight(17, [1.0, 2.0, -0.5], [0.3, 0.1, 0.2]);
        let mut f = Filament::new(params([End::Free, End::Free], inertia), &x0).unwrap();
        let zero = vec![[0.0; 3]; 17];
        let mut work = Workspace::default();
        for _ in 0..50 {
            let d = f.step(1e-3, &zero, &mut work).unwrap();
            assert!(d.finite);
        }
        // A straight line makes every D⁴ row vanish to the round-off of O(1/Δs⁴) stencils of
        // O(1) positions, 16 ε B/Δs⁴ ≈ 1.2e-10 (measured: 4e-11 and 8e-11); bound at 1e-9 of the
        // tension scale B/L², far below any physical tension.
        let tmax = f.tension().iter().fold(0.0_f64, |m, t| m.max(t.abs()));
        assert!(
            tmax < 1e-9 * f.params().bending,
            "{inertia:?}: tension {tmax:e} on a straight filament at rest"
        );
        for (a, b) in f.positions().iter().zip(&x0) {
            for c in 0..3 {
                assert!(
                    (a[c] - b[c]).abs() < 1e-12,
                    "{inertia:?}: the filament moved: {a:?} vs {b:?}"
                );
            }
        }
    }
}

/// The inertial form only: the neutrally buoyant form has no inertia of its own, and without the
/// fluid's direct forcing its recursion (Xⁿ⁺¹ - 2Xⁿ + Xⁿ⁻¹) = (Xⁿ - 2Xⁿ⁻¹ + Xⁿ⁻²) + ... is
/// unstable for every mode with μ = Δt² λ_bending < 1 (roots of (1+μ)g³ - 3g² + 3g - 1 reach
/// |g| = 1.154 at μ = 0.1; measured: a translating filament blows up within 500 steps). It is
/// meant to run coupled to the fluid, whose direct forcing damps those modes.
#[test]
fn rigid_translation_and_rotation_stay_inextensible() {
    let nodes = 33;
    let dt = 1e-3;
    for inertia in [Inertia::Inertial { coefficient: 1.0 }] {
        // Translation at unit speed: exact for the scheme, no tension needed.
        let x0 = straight(nodes, [1.0, 0.0, 0.0], [0.0; 3]);
        let mut f = Filament::new(params([End::Free, End::Free], inertia), &x0).unwrap();
        f.set_velocity(&vec![[0.3, -0.2, 0.5]; nodes], dt).unwrap();
        let zero = vec![[0.0; 3]; nodes];
        let mut work = Workspace::default();
        let mut worst = 0.0_f64;
        for _ in 0..500 {
            worst = worst.max(f.step(dt, &zero, &mut work).unwrap().inextensibility_error);
        }
        // Round-off only: positions carry ε|X| ≈ 1e-16 per step, a double root at g = 1 lets it
        // grow linearly, and the strain is 2δX/Δs: 2 · 500 · 1e-16 · 32 ≈ 3e-12.
        eprintln!("{inertia:?}: translation, max strain {worst:e}");
        assert!(
            worst < 3e-12,
            "{inertia:?}: translation stretched the filament by {worst:e}"
        );
        // Rotation about the midpoint at ω = 2 (tip speed 1): the tension supplies the
        // centripetal force; the penalty keeps |X_s| = 1 to O(Δt²) per step.
        let x0 = straight(nodes, [1.0, 0.0, 0.0], [-0.5, 0.0, 0.0]);
        let mut f = Filament::new(params([End::Free, End::Free], inertia), &x0).unwrap();
        let omega = 2.0;
        let v: Vec<[f64; 3]> = x0.iter().map(|p| [0.0, omega * p[0], 0.0]).collect();
        f.set_velocity(&v, dt).unwrap();
        let mut worst = 0.0_f64;
        let steps = (std::f64::consts::PI / omega / dt) as usize;
        // The end-to-end vector turns by ω t (free ends, no torque: ω is kept): read at a
        // quarter turn (half the steps), away from the branch cut of atan2 at a half turn.
        let mut turned = f64::NAN;
        for k in 0..steps {
            worst = worst.max(f.step(dt, &zero, &mut work).unwrap().inextensibility_error);
            if k + 1 == steps / 2 {
                let x = f.positions();
                turned = (x[nodes - 1][1] - x[0][1]).atan2(x[nodes - 1][0] - x[0][0]);
            }
        }
        let want = omega * (steps / 2) as f64 * dt;
        eprintln!("{inertia:?}: rotation turned {turned} against ω t = {want}");
        // The scheme is first order in time (bending and tension at t^(n+1) against a centred
        // second difference): the phase lags by O(ω Δt) per radian turned; measured 0.78 ω t (ω Δt)
        // at a quarter turn (1.56 at a half turn, and half those at Δt/2).
        assert!(
            (turned - want).abs() < 2.0 * want * omega * dt,
            "{inertia:?}: turned {turned} rad in t = {}, ω t = {want}",
            (steps / 2) as f64 * dt
        );
        // Bound: the penalty corrects |X_s|² to 1 each step up to O((ω Δt)²) = 4e-6.
        eprintln!("{inertia:?}: rotation, max strain {worst:e}");
        assert!(
            worst < 4.0 * (omega * dt).powi(2),
            "{inertia:?}: rotation stretched the filament by {worst:e}"
        );
        let d = f.diagnostics();
        assert!((d.end_to_end - 1.0).abs() < 1e-3, "{d:?}");
    }
}

#[test]
fn invalid_filaments_are_refused_with_the_value() {
    let p = params([End::Free, End::Free], Inertia::NeutrallyBuoyant);
    assert_eq!(
        Filament::new(p, &straight(4, [1.0, 0.0, 0.0], [0.0; 3])).err(),
        Some(FilamentError::TooFewNodes { nodes: 4, min: 5 })
    );
    let bad = |q: FilamentParams| Filament::new(q, &straight(9, [1.0, 0.0, 0.0], [0.0; 3])).err();
    assert_eq!(
        bad(FilamentParams { length: 0.0, ..p }),
        Some(FilamentError::NonPositiveLength { value: 0.0 })
    );
    assert_eq!(
        bad(FilamentParams { bending: -1.0, ..p }),
        Some(FilamentError::InvalidStiffness { value: -1.0 })
    );
    assert_eq!(
        bad(FilamentParams {
            inertia: Inertia::Inertial { coefficient: 0.0 },
            ..p
        }),
        Some(FilamentError::InvalidInertia { value: 0.0 })
    );
    let mut x = straight(9, [1.0, 0.0, 0.0], [0.0; 3]);
    x[3][1] = f64::NAN;
    assert!(matches!(
        Filament::new(p, &x),
        Err(FilamentError::NonFinitePosition { node: 3, .. })
    ));
    let mut x = straight(9, [1.0, 0.0, 0.0], [0.0; 3]);
    x[8][0] += 0.01;
    assert!(matches!(
        Filament::new(p, &x),
        Err(FilamentError::NotInextensible { segment: 7, .. })
    ));
    let mut f = Filament::new(p, &straight(9, [1.0, 0.0, 0.0], [0.0; 3])).unwrap();
    let mut work = Workspace::default();
    assert_eq!(
        f.step(-1.0, &[[0.0; 3]; 9], &mut work).err(),
        Some(FilamentError::NonPositiveTimeStep { value: -1.0 })
    );
    assert!(matches!(
        f.step(1e-3, &[[0.0; 3]; 3], &mut work),
        Err(FilamentError::LengthMismatch {
            got: 3,
            expected: 9,
            ..
        })
    ));
    // Non-finite values are refused as well as out-of-range ones, each naming its value.
    for v in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            bad(FilamentParams { length: v, ..p }),
            Some(FilamentError::NonPositiveLength { .. })
        ));
        assert!(matches!(
            bad(FilamentParams { bending: v, ..p }),
            Some(FilamentError::InvalidStiffness { .. })
        ));
        assert!(matches!(
            bad(FilamentParams {
                inertia: Inertia::Inertial { coefficient: v },
                ..p
            }),
            Some(FilamentError::InvalidInertia { .. })
        ));
        assert!(matches!(
            bad(FilamentParams {
                gravity: [0.0, v, 0.0],
                ..p
            }),
            Some(FilamentError::NonFinite {
                what: "gravity",
                ..
            })
        ));
        let clamped = End::Clamped {
            direction: [1.0, 0.0, v],
        };
        assert!(matches!(
            bad(FilamentParams {
                ends: [End::Free, clamped],
                ..p
            }),
            Some(FilamentError::InvalidDirection { .. })
        ));
        assert!(matches!(
            f.step(v, &[[0.0; 3]; 9], &mut work),
            Err(FilamentError::NonPositiveTimeStep { .. })
        ));
    }
    // A stiffness of zero (a limp filament) is allowed; a zero clamping direction is not.
    assert!(bad(FilamentParams { bending: 0.0, ..p }).is_none());
    assert_eq!(
        bad(FilamentParams {
            ends: [
                End::Clamped {
                    direction: [0.0; 3]
                },
                End::Free
            ],
            ..p
        }),
        Some(FilamentError::InvalidDirection { value: [0.0; 3] })
    );
    assert_eq!(
        f.step(0.0, &[[0.0; 3]; 9], &mut work).err(),
        Some(FilamentError::NonPositiveTimeStep { value: 0.0 })
    );
    // Drag coefficients: finite and ≥ 0, each named.
    for (kappa, rotation, what, value) in [
        (-1.0, 0.0, "drag coefficient κ", -1.0),
        (f64::INFINITY, 0.0, "drag coefficient κ", f64::INFINITY),
        (0.0, -2.0, "rotational drag c", -2.0),
    ] {
        let drag = Drag {
            kappa,
            target: None,
            rotation,
        };
        assert_eq!(
            f.step_with_drag(1e-3, &[[0.0; 3]; 9], drag, &mut work)
                .err(),
            Some(FilamentError::InvalidDrag { what, value })
        );
    }
    let short = [[0.0; 3]; 8];
    let drag = Drag {
        kappa: 1.0,
        target: Some(&short),
        rotation: 0.0,
    };
    assert!(matches!(
        f.step_with_drag(1e-3, &[[0.0; 3]; 9], drag, &mut work),
        Err(FilamentError::LengthMismatch {
            what: "drag target velocities",
            got: 8,
            expected: 9
        })
    ));
    let msg = FilamentError::TooFewNodes { nodes: 2, min: 5 }.to_string();
    assert!(msg.contains('2') && msg.contains('5'), "{msg}");
}

#[test]
fn a_non_finite_force_is_reported_by_the_diagnostics() {
    let p = params([End::Free, End::Free], Inertia::NeutrallyBuoyant);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut f = Filament::new(p, &straight(9, [1.0, 0.0, 0.0], [0.0; 3])).unwrap();
        let mut work = Workspace::default();
        let mut force = vec![[0.0; 3]; 9];
        force[4][1] = bad;
        let d = f.step(1e-3, &force, &mut work).unwrap();
        assert!(!d.finite, "{bad} force not reported: {d:?}");
    }
}

#[test]
fn the_diagnostics_of_a_shape_are_its_hand_computed_strain_curvature_and_extent() {
    // Shapes set through `restore`, which takes any positions, and measured by `diagnostics`.
    let p = params([End::Free, End::Free], Inertia::NeutrallyBuoyant);
    let nodes = 9;
    let ds: f64 = 1.0 / 8.0;
    let mut f = Filament::new(p, &straight(nodes, [1.0, 2.0, 2.0], [0.5, 0.0, 0.0])).unwrap();
    let tension = vec![0.0; nodes - 1];

    // Straight along (1, 2, 2)/3: no strain, no curvature, end to end the length, to round-off
    // (strain: a few ε; curvature: (n − 2) (ε/Δs)² / Δs ≈ 1e-27).
    let d = f.diagnostics();
    assert!(
        d.inextensibility_error < 1e-14 && d.curvature_integral < 1e-25,
        "{d:?}"
    );
    assert!((d.end_to_end - 1.0).abs() < 1e-15, "{d:?}");
    for (c, want) in d.orientation.iter().zip([1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0]) {
        assert!((c - want).abs() < 1e-15, "{d:?}");
    }
    assert!(d.finite);

    // An arc of radius R, chords of length Δs turning by Δθ = 2 asin(Δs/2R): at each of the
    // n − 2 interior nodes X_ss = (d_k − d_{k−1})/Δs², |d_k − d_{k−1}| = 2Δs sin(Δθ/2) = Δs²/R,
    // so ∫|X_ss|² ds = (n − 2) Δs / R² exactly (→ L/R² as Δs → 0); the chord, 2R sin(8Δθ/2).
    let r = 0.4;
    let dtheta = 2.0 * (ds / (2.0 * r)).asin();
    let arc: Vec<[f64; 3]> = (0..nodes)
        .map(|i| {
            let th = i as f64 * dtheta;
            [r * th.sin(), 0.0, r * (1.0 - th.cos())]
        })
        .collect();
    f.restore([&arc, &arc, &arc], &tension).unwrap();
    let d = f.diagnostics();
    let want = (nodes - 2) as f64 * ds / (r * r);
    assert!(
        (d.curvature_integral - want).abs() < 1e-12 * want,
        "arc: ∫|X_ss|² ds = {}, by hand {want}",
        d.curvature_integral
    );
    let chord = 2.0 * r * (4.0 * dtheta).sin();
    assert!((d.end_to_end - chord).abs() < 1e-14, "{d:?}");
    let half = 4.0 * dtheta;
    let dir = [half.cos(), 0.0, half.sin()];
    for (c, want) in d.orientation.iter().zip(dir) {
        assert!(
            (c - want).abs() < 1e-14,
            "arc orientation {d:?}, by hand {dir:?}"
        );
    }
    assert!(d.inextensibility_error < 1e-14, "{d:?}");

    // One segment stretched by 1 %, the last one shortened by 2 %: the worst strain is
    // |0.98² − 1| = 0.0396.
    let mut x = straight(nodes, [1.0, 0.0, 0.0], [0.0; 3]);
    for node in x.iter_mut().skip(4) {
        node[0] += 0.01 * ds;
    }
    x[8][0] -= 0.02 * ds;
    f.restore([&x, &x, &x], &tension).unwrap();
    let d = f.diagnostics();
    assert!(
        (d.inextensibility_error - (1.0 - 0.98f64.powi(2))).abs() < 1e-12,
        "{d:?}"
    );

    // Both ends at one point (a closed loop): no orientation, zero rather than NaN.
    let mut closed: Vec<[f64; 3]> = (0..nodes)
        .map(|i| {
            let th = 2.0 * std::f64::consts::PI * i as f64 / (nodes - 1) as f64;
            [th.cos(), th.sin(), 0.0]
        })
        .collect();
    closed[nodes - 1] = closed[0];
    f.restore([&closed, &closed, &closed], &tension).unwrap();
    let d = f.diagnostics();
    assert_eq!((d.end_to_end, d.orientation), (0.0, [0.0; 3]), "{d:?}");
    assert!(d.finite);

    // A NaN or an infinity anywhere is not finite.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut x = straight(nodes, [1.0, 0.0, 0.0], [0.0; 3]);
        x[6][2] = bad;
        f.restore([&x, &x, &x], &tension).unwrap();
        assert!(!f.diagnostics().finite, "{bad}");
    }
}

#[test]
fn set_velocity_gives_a_past_of_that_velocity_and_restore_checks_lengths() {
    let p = params([End::Free, End::Free], Inertia::NeutrallyBuoyant);
    let x = straight(9, [1.0, 0.0, 0.0], [0.0; 3]);
    let mut f = Filament::new(p, &x).unwrap();
    let v: Vec<[f64; 3]> = (0..9).map(|i| [0.1 * i as f64, -0.3, 2.0]).collect();
    let dt = 0.25;
    f.set_velocity(&v, dt).unwrap();
    let [now, one, two] = f.state().map(|l| l.to_vec());
    for i in 0..9 {
        for c in 0..3 {
            assert_eq!(now[i][c], x[i][c]);
            assert!((one[i][c] - (x[i][c] - dt * v[i][c])).abs() < 1e-15);
            assert!((two[i][c] - (x[i][c] - 2.0 * dt * v[i][c])).abs() < 1e-15);
        }
    }
    assert_eq!(f.previous_positions(), &one[..]);
    assert!(matches!(
        f.set_velocity(&v[..8], dt),
        Err(FilamentError::LengthMismatch {
            what: "velocity",
            got: 8,
            expected: 9
        })
    ));
    let short = &x[..8];
    assert!(matches!(
        f.restore([&x, short, &x], &[0.0; 8]),
        Err(FilamentError::LengthMismatch { got: 8, .. })
    ));
    assert!(matches!(
        f.restore([&x, &x, &x], &[0.0; 9]),
        Err(FilamentError::LengthMismatch {
            what: "restored tension",
            got: 9,
            expected: 8
        })
    ));
    // A failed restore leaves the state as it was.
    assert_eq!(f.previous_positions(), &one[..]);
    f.restore([&x, &x, &x], &[0.5; 8]).unwrap();
    assert_eq!(f.tension(), &[0.5; 8]);
    assert_eq!(f.previous_positions(), &x[..]);
}

/// Component k of Filament::step_with_drag's documented ∂s²u at node i: the three-point
/// difference, one-sided and doubled at the two ends (written out here, not the library's).
fn second_difference(u: &[[f64; 3]], i: usize, k: usize, ds: f64) -> f64 {
    let n = u.len();
    let v = if i == 0 {
        2.0 * (u[1][k] - u[0][k])
    } else if i == n - 1 {
        2.0 * (u[n - 2][k] - u[n - 1][k])
    } else {
        u[i + 1][k] - 2.0 * u[i][k] + u[i - 1][k]
    };
    v / (ds * ds)
}

#[test]
fn a_step_with_implicit_drag_solves_the_documented_equation_in_the_new_velocity() {
    // A limp (B = 0) straight filament along x at rest, pushed across its axis by a force f and
    // the drag towards V, both perpendicular to it: no tension arises (X_s · (F_ext)_s = 0), and
    // one step must satisfy, node by node, Filament::step_with_drag's equation
    //   a (Xⁿ⁺¹ − 2Xⁿ + Xⁿ⁻¹)/Δt² = a U/Δt = f + κ (V − U) + c ∂s²U,   U = (Xⁿ⁺¹ − Xⁿ)/Δt,
    // with ∂s² the documented three-point difference (one-sided, doubled, at the two ends),
    // written out here.
    let nodes = 9;
    let ds = 1.0 / 8.0;
    let a = 2.0;
    let p = FilamentParams {
        bending: 0.0,
        ..params([End::Free, End::Free], Inertia::Inertial { coefficient: a })
    };
    let x0 = straight(nodes, [1.0, 0.0, 0.0], [0.0; 3]);
    let s = |i: usize| i as f64 * ds;
    let force: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0.0, 0.3 + s(i) * s(i), 0.1 * s(i)])
        .collect();
    let target: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0.0, 0.2 * (3.0 * s(i)).cos(), -0.1])
        .collect();
    let (dt, kappa, c) = (1e-2, 50.0, 0.01);
    for (kappa, c) in [(kappa, 0.0), (0.0, c), (kappa, c)] {
        let mut f = Filament::new(p, &x0).unwrap();
        let drag = Drag {
            kappa,
            target: Some(&target),
            rotation: c,
        };
        f.step_with_drag(dt, &force, drag, &mut Workspace::default())
            .unwrap();
        let u: Vec<[f64; 3]> = f
            .positions()
            .iter()
            .zip(&x0)
            .map(|(x, x0)| [0, 1, 2].map(|k| (x[k] - x0[k]) / dt))
            .collect();
        let d2 = |i: usize, k: usize| second_difference(&u, i, k, ds);
        let tmax = f.tension().iter().fold(0.0_f64, |m, t| m.max(t.abs()));
        assert!(tmax < 1e-12, "κ = {kappa}, c = {c}: tension {tmax:e}");
        for i in 0..nodes {
            for k in 0..3 {
                let lhs = a * u[i][k] / dt;
                let rhs = force[i][k] + kappa * (target[i][k] - u[i][k]) + c * d2(i, k);
                // Terms of size ≤ 100 (a U/Δt, κ V, c ∂s²U); the solve leaves a few ulps of the
                // largest of them.
                assert!(
                    (lhs - rhs).abs() < 1e-11,
                    "κ = {kappa}, c = {c}, node {i}, component {k}: {lhs} against {rhs}"
                );
            }
        }
        if c != 0.0 {
            // The couple term must bend the velocity profile: U is not that of c = 0.
            let bare = (0..nodes).map(|i| (force[i][1] + kappa * target[i][1]) / (a / dt + kappa));
            let gap = u
                .iter()
                .zip(bare)
                .fold(0.0_f64, |m, (u, b)| m.max((u[1] - b).abs()));
            assert!(
                gap > 1e-6,
                "κ = {kappa}, c = {c}: the rotational drag had no effect"
            );
        }
    }
}

#[test]
fn numbering_the_nodes_from_the_other_end_gives_the_same_motion() {
    // The same filament described from s = L backwards: the ends swap, a clamped end's tangent
    // (which points along increasing s) flips, and every node must follow the same path. This
    // holds each end condition at the end it is not tested at elsewhere. A bent filament in
    // vacuum under gravity and a non-uniform force, 150 steps.
    let nodes = 11;
    let shape = shape_from_angle(
        nodes,
        1.0,
        [0.2, 0.5, -0.1],
        [1.0, 0.0, 0.0],
        [0.0, 0.6, 0.8],
        |s| 0.4 + 0.9 * s * s,
    );
    let tangent = |x: &[[f64; 3]], i: usize, j: usize| {
        let d = [0, 1, 2].map(|c| x[j][c] - x[i][c]);
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|c| c / n)
    };
    let t0 = tangent(&shape, 0, 1);
    let t1 = tangent(&shape, nodes - 2, nodes - 1);
    let flip = |t: [f64; 3]| t.map(|c| -c);
    let clamped = |t: [f64; 3]| End::Clamped { direction: t };
    let force: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0.3 * (i as f64).sin(), 0.1, -0.2 * i as f64 / 10.0])
        .collect();
    let cases = [
        ([clamped(t0), End::Free], [End::Free, clamped(flip(t0))]),
        ([End::Hinged, End::Free], [End::Free, End::Hinged]),
        ([clamped(t0), End::Hinged], [End::Hinged, clamped(flip(t0))]),
        ([End::Hinged, clamped(t1)], [clamped(flip(t1)), End::Hinged]),
        ([End::Free, End::Free], [End::Free, End::Free]),
    ];
    for (ends, reversed_ends) in cases {
        let p = |ends| FilamentParams {
            length: 1.0,
            bending: 0.05,
            inertia: Inertia::Inertial { coefficient: 1.0 },
            gravity: [0.0, -2.0, 0.5],
            ends,
        };
        let reversed: Vec<[f64; 3]> = shape.iter().rev().copied().collect();
        let reversed_force: Vec<[f64; 3]> = force.iter().rev().copied().collect();
        let mut f = Filament::new(p(ends), &shape).unwrap();
        let mut g = Filament::new(p(reversed_ends), &reversed).unwrap();
        let (mut wf, mut wg) = (Workspace::default(), Workspace::default());
        let mut moved = 0.0_f64;
        for step in 0..150 {
            f.step(1e-3, &force, &mut wf).unwrap();
            g.step(1e-3, &reversed_force, &mut wg).unwrap();
            for i in 0..nodes {
                let (a, b) = (f.positions()[i], g.positions()[nodes - 1 - i]);
                for c in 0..3 {
                    // Two solves of one system in opposite orders: round-off of O(1) positions.
                    assert!(
                        (a[c] - b[c]).abs() < 1e-11,
                        "{ends:?}, step {step}, node {i}: {a:?} against {b:?} numbered backwards"
                    );
                    moved = moved.max((a[c] - shape[i][c]).abs());
                }
            }
        }
        assert!(
            moved > 1e-3,
            "{ends:?}: the filament did not move ({moved:e})"
        );
    }
    // A clamped end's direction is a direction: its length does not matter.
    let p = |direction| FilamentParams {
        length: 1.0,
        bending: 0.05,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0, -2.0, 0.5],
        ends: [End::Hinged, End::Clamped { direction }],
    };
    let mut f = Filament::new(p(t1), &shape).unwrap();
    let mut g = Filament::new(p(t1.map(|c| 3.0 * c)), &shape).unwrap();
    let mut work = Workspace::default();
    for _ in 0..50 {
        f.step(1e-3, &force, &mut work).unwrap();
        g.step(1e-3, &force, &mut work).unwrap();
    }
    for (a, b) in f.positions().iter().zip(g.positions()) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() < 1e-12, "{a:?} against {b:?}");
        }
    }
}

#[test]
fn the_tension_sees_the_drag_at_the_predicted_velocity() {
    // Filament::step_with_drag takes the drag into the tension equation at the predicted
    // velocity u* = (X* − Xⁿ)/Δt = (Xⁿ − Xⁿ⁻¹)/Δt: its tension must be the one a plain step
    // computes under the explicit force κ (V − u*) + c ∂s²u* (the tension equation sees
    // only F_ext). A bent, moving filament (u* neither rigid nor zero), random V.
    let nodes = 13;
    let ds: f64 = 1.0 / 12.0;
    let x = shape_from_angle(
        nodes,
        1.0,
        [0.1, 0.4, -0.3],
        [1.0, 0.0, 0.0],
        [0.0, 0.8, 0.6],
        |s| 1.5 * s * s,
    );
    let wave = |i: usize, k: usize, a: f64| a * ((i * 7 + k * 3) as f64 * 0.37).sin();
    let u: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0, 1, 2].map(|k| wave(i, k, 0.4)))
        .collect();
    let target: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0, 1, 2].map(|k| wave(i + 5, k, 0.7)))
        .collect();
    let force: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0, 1, 2].map(|k| wave(i + 2, k + 1, 0.3)))
        .collect();
    let (dt, kappa, c) = (1e-3, 1e3, 0.02);
    let d2 = |i: usize, k: usize| second_difference(&u, i, k, ds);
    for inertia in [
        Inertia::NeutrallyBuoyant,
        Inertia::Inertial { coefficient: 2.0 },
    ] {
        for (kappa, c) in [(kappa, 0.0), (0.0, c), (kappa, c)] {
            let p = params([End::Free, End::Free], inertia);
            let mut implicit = Filament::new(p, &x).unwrap();
            implicit.set_velocity(&u, dt).unwrap();
            let mut explicit = implicit.clone();
            let drag = Drag {
                kappa,
                target: Some(&target),
                rotation: c,
            };
            implicit
                .step_with_drag(dt, &force, drag, &mut Workspace::default())
                .unwrap();
            let total: Vec<[f64; 3]> = (0..nodes)
                .map(|i| {
                    [0, 1, 2].map(|k| force[i][k] + kappa * (target[i][k] - u[i][k]) + c * d2(i, k))
                })
                .collect();
            explicit
                .step(dt, &total, &mut Workspace::default())
                .unwrap();
            let scale = explicit
                .tension()
                .iter()
                .fold(0.0_f64, |m, t| m.max(t.abs()));
            assert!(
                scale > 1e-3,
                "{inertia:?}, κ = {kappa}, c = {c}: no tension ({scale:e})"
            );
            for (m, (a, b)) in implicit
                .tension()
                .iter()
                .zip(explicit.tension())
                .enumerate()
            {
                // The same tension equation, its right-hand side summed in another order.
                assert!(
                    (a - b).abs() < 1e-9 * scale,
                    "{inertia:?}, κ = {kappa}, c = {c}, mid-node {m}: {a} against {b}"
                );
            }
        }
    }
}

#[test]
fn a_rigidly_accelerating_filament_keeps_the_acceleration_its_model_says() {
    // A straight filament whose last three levels translate with velocity v and acceleration
    // A, no force: the neutrally buoyant model (a = b = 1, X_f,tt = the last acceleration)
    // keeps accelerating, Xⁿ⁺¹ = 2Xⁿ − Xⁿ⁻¹ + A Δt²; the inertial one (b = 0) under gravity
    // g with coefficient a does Xⁿ⁺¹ = 2Xⁿ − Xⁿ⁻¹ + g Δt²/a. No tension either way.
    let nodes = 9;
    let x0 = straight(nodes, [1.0, 2.0, 2.0], [0.5, 0.0, 0.0]);
    let (v, acc, g) = ([0.3, -0.1, 0.2], [2.0, 1.0, -3.0], [0.0, -4.0, 1.0]);
    let dt = 1e-2;
    let level = |k: f64| -> Vec<[f64; 3]> {
        x0.iter()
            .map(|x| [0, 1, 2].map(|c| x[c] + k * v[c] * dt + 0.5 * k * k * acc[c] * dt * dt))
            .collect()
    };
    let (now, one, two) = (level(2.0), level(1.0), level(0.0));
    for (inertia, gravity, extra) in [
        (Inertia::NeutrallyBuoyant, [0.0; 3], acc),
        (
            Inertia::Inertial { coefficient: 2.0 },
            g,
            g.map(|c| c / 2.0),
        ),
    ] {
        let p = FilamentParams {
            gravity,
            ..params([End::Free, End::Free], inertia)
        };
        let mut f = Filament::new(p, &x0).unwrap();
        f.restore([&now, &one, &two], &vec![0.0; nodes - 1])
            .unwrap();
        f.step(dt, &vec![[0.0; 3]; nodes], &mut Workspace::default())
            .unwrap();
        for i in 0..nodes {
            for c in 0..3 {
                let want = 2.0 * now[i][c] - one[i][c] + extra[c] * dt * dt;
                let got = f.positions()[i][c];
                assert!(
                    (got - want).abs() < 1e-14,
                    "{inertia:?}, node {i}: {got} against {want}"
                );
            }
        }
        let tmax = f.tension().iter().fold(0.0_f64, |m, t| m.max(t.abs()));
        assert!(tmax < 1e-10, "{inertia:?}: tension {tmax:e}");
    }
}

#[test]
fn a_stretched_filament_recovers_its_length_in_one_step_whatever_its_inertia() {
    // HSS's penalty (a/2Δt²)(1 − 2|X_sⁿ|² + |X_sⁿ⁻¹|²) asks the step to undo the strain of a
    // stretched segment at once, for any inertia coefficient a (it scales with the a/Δt² of
    // the position update). The correction is linearised: what remains is second order in
    // the initial strain ε₀, so it must fall 4× when ε₀ halves (measured: 2.1 ε₀²).
    let nodes = 9;
    let ds = 1.0 / 8.0;
    let x0: Vec<[f64; 3]> = (0..nodes).map(|i| [i as f64 * ds, 0.3, -0.2]).collect();
    for a in [0.5, 1.0, 2.0] {
        let mut remains = vec![];
        for stretch in [0.01, 0.005] {
            let p = FilamentParams {
                bending: 0.01,
                ..params([End::Free, End::Free], Inertia::Inertial { coefficient: a })
            };
            let mut f = Filament::new(p, &x0).unwrap();
            let mut x = x0.clone();
            for node in x.iter_mut().skip(4) {
                node[0] += stretch * ds;
            }
            f.restore([&x, &x, &x], &vec![0.0; nodes - 1]).unwrap();
            let e0 = f.diagnostics().inextensibility_error;
            let d = f
                .step(1e-3, &vec![[0.0; 3]; nodes], &mut Workspace::default())
                .unwrap();
            let e1 = d.inextensibility_error;
            assert!(
                e1 < 4.0 * e0 * e0,
                "a = {a}, stretch {stretch}: strain {e0:e} → {e1:e}, not O(ε₀²)"
            );
            remains.push(e1);
        }
        let ratio = remains[0] / remains[1];
        assert!(
            (ratio - 4.0).abs() < 0.5,
            "a = {a}: the remaining strain falls {ratio}× when ε₀ halves, not 4×"
        );
    }
}
