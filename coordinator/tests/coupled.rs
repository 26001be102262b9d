//! The coupled step, in process (fast, small grids): what must hold whatever the resolution.

use coordinator::Run;
use interfaces::scene::Scene;

fn quickstart() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
}

/// `text` with the explicit (one-shot) coupling: the tests whose expected values were
/// calibrated on it (the model's r_e, the aligned stress ratio) or that need the force to be
/// steady to round-off (the Stokes far field: the implicit coupling's force moves by its
/// tolerance from step to step) keep it until the thickness is re-measured under the
/// implicit coupling (the next issue).
fn explicit(text: String) -> String {
    format!("{text}\n[coupling]\nscheme = \"explicit\"\n")
}

/// Orientation of the end-to-end vector in the shear plane, and its length.
fn orientation(run: &Run) -> (f64, f64) {
    let x = run.nodes();
    let (a, b) = (x[0].v, x[x.len() - 1].v);
    let (dx, dy, dz) = (b[0] - a[0], b[1] - a[1], b[2] - a[2]);
    (dy.atan2(dx), (dx * dx + dy * dy + dz * dz).sqrt())
}

#[test]
fn a_filament_at_rest_in_a_fluid_at_rest_stays_at_rest() {
    let text = quickstart()
        .replace("shear_rate = 1.0", "shear_rate = 0.0")
        .replace("initial = \"couette\"", "initial = \"rest\"");
    let scene = Scene::from_toml(&text).unwrap();
    let mut run = Run::new(&scene).unwrap();
    let start: Vec<[f64; 3]> = run.nodes().iter().map(|n| n.v).collect();
    for _ in 0..20 {
        run.step().unwrap();
    }
    let moved = run
        .nodes()
        .iter()
        .zip(&start)
        .map(|(n, s)| (0..3).map(|k| (n.v[k] - s[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let flow = run.fluid().unwrap().solver().velocity();
    let speed = [&flow.u, &flow.v, &flow.w]
        .iter()
        .map(|c| c.max_abs())
        .fold(0.0, f64::max);
    // Only the round-off of a straight shape's discrete curvature can act.
    assert!(moved < 1e-12, "the filament moved by {moved:e}");
    assert!(speed < 1e-12, "the fluid moved at {speed:e}");
}

#[test]
fn a_filament_moving_with_a_uniform_flow_feels_no_force() {
    // The channel's frame moves at U = (0.3, 0, 0.2), walls included, and there is no shear:
    // the flow is uniform. A straight filament moving with it must feel no force (Galilean
    // invariance of the coupled step: the interpolated velocity is U, the kernel's weights
    // summing to one), move rigidly by U t and leave the flow uniform. Started at rest instead,
    // the same filament is forced at once: the measure can fail.
    let u = [0.3, 0.0, 0.2];
    let scene = |initial: [f64; 3]| {
        let text = quickstart()
            .replace(
                "shear_rate = 1.0",
                "shear_rate = 0.0\nframe_velocity = [0.3, 0.2]",
            )
            .replace(
                "ghost_radius = 1.0",
                &format!("ghost_radius = 1.0\ninitial_velocity = {initial:?}"),
            );
        Scene::from_toml(&text).unwrap()
    };
    let max_force = |run: &Run| {
        run.marker_forces()
            .iter()
            .flat_map(|f| f.v)
            .fold(0.0, |m: f64, v| m.max(v.abs()))
    };
    let s = scene(u);
    let dt = s.run.dt;
    // The force a marker lagging the flow by U would get: g |U|/Δt, g the forcing's gain
    // (1 with the explicit coupling).
    let gain = filament_node::component::forcing_gain(&s);
    let scale = gain * (u[0] * u[0] + u[2] * u[2]).sqrt() / dt;
    let mut run = Run::new(&s).unwrap();
    let start: Vec<[f64; 3]> = run.nodes().iter().map(|n| n.v).collect();
    let steps = 20;
    // One-shot: the round-off of one velocity difference. Implicit: the force is an iterate
    // carried from step to step and combined by the least squares of IQN-ILS, whose round-off
    // it accumulates (measured: 1.0e-12 of the scale after 20 steps); still a slip of
    // τ|F| ≤ 1e-10 |U|, nothing a flow could cause.
    let bound = if s.coupling.is_implicit() {
        1e-10
    } else {
        1e-12
    };
    for _ in 0..steps {
        run.step().unwrap();
        let f = max_force(&run);
        assert!(f < bound * scale, "a marker force of {f:e} (scale {scale})");
    }
    let t = steps as f64 * dt;
    let drift = run
        .nodes()
        .iter()
        .zip(&start)
        .map(|(n, s)| {
            (0..3)
                .map(|k| (n.v[k] - s[k] - u[k] * t).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(
        drift < 1e-12,
        "the filament strayed from X₀ + U t by {drift:e}"
    );
    let flow = run.fluid().unwrap().solver().velocity();
    for (name, c, expected) in [("u", &flow.u, u[0]), ("w", &flow.w, u[2])] {
        let off = c
            .data
            .iter()
            .map(|v| (v - expected).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-12, "{name} departs from uniform by {off:e}");
    }
    let off = flow.v.max_abs();
    assert!(off < 1e-12, "v departs from zero by {off:e}");
    let mut at_rest = Run::new(&scene([0.0; 3])).unwrap();
    at_rest.step().unwrap();
    let f = max_force(&at_rest);
    assert!(
        f > 0.1 * scale,
        "started at rest: a largest marker force of only {f:e}"
    );
}

#[test]
fn the_force_spread_into_the_fluid_is_the_force_the_filaments_feel() {
    // Action–reaction across the ports: each step the fluid reports the force it spread onto
    // its grid (Σ ΔV f, wall faces included) and the filaments the force the fluid exerts on
    // them (−Σ w_k F_k, from the marker forces they sent): equal and opposite to round-off. A
    // flexible filament in shear, the other started 0.075 from the bottom wall (its ghosts at Δx = 0.0625 around it), whose kernel
    // stencils are cut and renormalised there.
    let text = quickstart().replace(
        "[record]",
        "[[filaments.placement]]\nstart = [0.2, 0.075, 0.4]\ndirection = [1.0, 0.2, 0.3]\n\n[record]",
    );
    let mut run = Run::new(&Scene::from_toml(&text).unwrap()).unwrap();
    let mut largest = 0.0_f64;
    for n in 0..20 {
        let r = run.step().unwrap();
        let get = |values: &[(String, f64)], name: &str| {
            values.iter().find(|(k, _)| k == name).unwrap().1
        };
        // The scale of the sum's round-off: Σ_k w_k |F_k|.
        let markers = run.markers();
        let magnitude: f64 = run
            .marker_forces()
            .iter()
            .zip(markers)
            .map(|(f, m)| m.weight * f.v.iter().map(|x| x.abs()).sum::<f64>())
            .sum();
        for c in ["x", "y", "z"] {
            let spread = get(&r.fluid, &format!("spread_force_{c}"));
            let felt = get(&r.filaments, &format!("fluid_force_{c}"));
            largest = largest.max(felt.abs());
            assert!(
                (spread + felt).abs() < 1e-12 * magnitude,
                "step {n}, {c}: spread {spread:e}, felt {felt:e} (Σ w|F| = {magnitude:e})"
            );
        }
    }
    assert!(largest > 1e-6, "no force was exchanged ({largest:e})");
}

/// The effective aspect ratio of this model's rigid filament with ghosts at Δx (L = 16 Δx),
/// measured from its Jeffery period T γ̇ = 2π(r_e + 1/r_e) = 46.853 in validation/jeffery
/// (jeffery-16-ghost1 and jeffery-8-dx, same Δx, r_g, Δt, different d, agree to 1e-5):
/// r_e = 7.32.
const MEASURED_RE: f64 = 7.32;

/// Jeffery's orbit from φ₀ after a time t (clockwise in u = γ̇ y, γ̇ = 1):
/// tan φ = tan θ / r_e with θ = θ₀ − t r_e/(r_e² + 1).
fn jeffery(phi0: f64, t: f64, re: f64) -> f64 {
    let theta0 = (re * phi0.tan()).atan();
    ((theta0 - t * re / (re * re + 1.0)).tan() / re).atan()
}

/// The quickstart scene with a rigid filament (B = 150) of `start` and `direction`.
fn rigid(start: &str, direction: &str) -> Scene {
    let text = explicit(quickstart())
        .replace("bending = 0.05", "bending = 150.0")
        .replace("start = [0.5, 0.65, 1.0]", start)
        .replace("direction = [1.0, 0.7, 0.0]", direction);
    Scene::from_toml(&text).unwrap()
}

#[test]
fn a_free_rigid_filament_in_shear_keeps_its_length_and_turns_as_jeffery_predicts() {
    // B = 150 (the paper's rigid filament), started at 30° in the shear plane of
    // u = γ̇ (y − L_y/2), its centre on the centre plane: it turns clockwise, keeping its
    // length, along Jeffery's orbit of the model's measured r_e. Measured: 3.9575° turned in
    // 60 steps against 3.9548° (0.07 %); at 30° the rate depends weakly on r_e (the slender
    // limit r_e → ∞, which the ghost couple zeroed approaches, turns 4.0 % less; ghosts at
    // Δx/2, r_e ≈ 14.6, 2.9 % less): 1 %.
    let scene = rigid(
        "start = [0.5669873, 0.75, 1.0]",
        "direction = [0.8660254, 0.5, 0.0]",
    );
    let mut run = Run::new(&scene).unwrap();
    let (phi0, length0) = orientation(&run);
    assert!((phi0.to_degrees() - 30.0).abs() < 1e-6);
    let dt = scene.run.dt;
    let mut previous = phi0;
    let steps = 60;
    for _ in 0..steps {
        run.step().unwrap();
        let (phi, length) = orientation(&run);
        assert!(phi < previous, "φ = {phi} after {previous}: not clockwise");
        assert!(
            (length - length0).abs() < 1e-4 * length0,
            "the end-to-end length changed from {length0} to {length}"
        );
        previous = phi;
    }
    let turned = phi0 - previous;
    let want = phi0 - jeffery(phi0, steps as f64 * dt, MEASURED_RE);
    assert!(
        (turned / want - 1.0).abs() < 0.01,
        "turned {:.4}° in t = {}: Jeffery with r_e = {MEASURED_RE} turns {:.4}°",
        turned.to_degrees(),
        steps as f64 * dt,
        want.to_degrees()
    );
}

#[test]
fn an_aligned_rigid_filament_turns_at_the_rate_of_its_effective_aspect_ratio() {
    // Aligned with the flow, a straight filament turns at −γ̇/(r_e² + 1): all its nodes see the
    // same centreline velocity, only the ghost couple turns it (without it, it would not turn;
    // with ghosts at Δx/2 a quarter as fast). Over t = 0.5 … 1, after the start-up: measured
    // 0.5346° against Jeffery's 0.5303° with r_e = 7.32 (+0.8 %, the 2 L box and d = 2Δx here
    // against 3 L and d = Δx in the period runs): 3 % (r_e to 1.5 %).
    let scene = rigid("start = [0.5, 1.0, 1.0]", "direction = [1.0, 0.0, 0.0]");
    let dt = scene.run.dt;
    let mut run = Run::new(&scene).unwrap();
    let steps = 200;
    let mut phi = vec![orientation(&run).0];
    for _ in 0..steps {
        run.step().unwrap();
        phi.push(orientation(&run).0);
    }
    let (t0, t1) = (0.5 * steps as f64 * dt, steps as f64 * dt);
    let turned = phi[steps / 2] - phi[steps];
    let want = jeffery(0.0, t0, MEASURED_RE) - jeffery(0.0, t1, MEASURED_RE);
    assert!(
        (turned / want - 1.0).abs() < 0.03,
        "aligned: turned {:.5}° over t = {t0} … {t1}, Jeffery with r_e = {MEASURED_RE}: {:.5}°",
        turned.to_degrees(),
        want.to_degrees()
    );
}

#[test]
fn a_rigid_filament_along_the_extensional_axis_raises_the_shear_stress() {
    // A rigid rod resists the straining part of the flow: at 45° (the extensional axis of
    // u = γ̇ y) it is pulled along its axis p, and a slender rod's stresslet is a tension
    // along it, S ∝ p ⊗ p: Σ^f_xy > 0 (it adds shear stress) with Σ^f_xx ≈ Σ^f_yy ≈ Σ^f_xy
    // (to its finite thickness and its turning away from 45°); aligned with the flow it feels
    // only the weak rotational part: |Σ^f_xy| far smaller.
    let stress = |start: &str, direction: &str| {
        let text = explicit(quickstart())
            .replace("bending = 0.05", "bending = 150.0")
            .replace("start = [0.5, 0.65, 1.0]", start)
            .replace("direction = [1.0, 0.7, 0.0]", direction);
        let mut run = Run::new(&Scene::from_toml(&text).unwrap()).unwrap();
        let mut last = vec![];
        for _ in 0..10 {
            last = run.step().unwrap().filaments;
        }
        let get = |name: &str| last.iter().find(|(n, _)| n == name).unwrap().1;
        (
            get("filament_stress_xy"),
            get("filament_stress_xx"),
            get("filament_stress_yy"),
        )
    };
    let (xy45, xx45, yy45) = stress(
        "start = [0.6464466, 0.6464466, 1.0]",
        "direction = [1.0, 1.0, 0.0]",
    );
    let (xy0, _, _) = stress("start = [0.5, 1.0, 1.0]", "direction = [1.0, 0.0, 0.0]");
    assert!(xy45 > 0.0, "Σ^f_xy = {xy45} at 45°");
    for (what, v) in [("xx", xx45), ("yy", yy45)] {
        assert!(
            (v - xy45).abs() < 0.2 * xy45,
            "Σ^f_{what} = {v} against Σ^f_xy = {xy45} at 45°: not a tension along the rod"
        );
    }
    assert!(
        xy0.abs() < 0.1 * xy45,
        "aligned: Σ^f_xy = {xy0} against {xy45} at 45°"
    );
}

/// Total momentum Σ ΔV u and Σ ΔV w of the fluid (every u and w face: x and z periodic), and
/// the sums of the magnitudes, Σ ΔV |u| and Σ ΔV |w| (the scale of their round-off).
fn momentum(run: &Run) -> ([f64; 2], [f64; 2]) {
    let s = run.fluid().unwrap().solver();
    let g = s.grid();
    let dv = g.lx * g.ly * g.lz / (g.nx * g.ny * g.nz) as f64;
    let v = s.velocity();
    let sum = |d: &[f64]| d.iter().sum::<f64>() * dv;
    let abs = |d: &[f64]| d.iter().map(|x| x.abs()).sum::<f64>() * dv;
    (
        [sum(&v.u.data), sum(&v.w.data)],
        [abs(&v.u.data), abs(&v.w.data)],
    )
}

/// The x and z momentum the walls put into the fluid per unit time, A (τ_top − τ_bottom), from
/// the velocity next to them: the discrete viscous flux of the scheme's wall rows (ghost value by
/// quadratic extrapolation), ν (9u₀ − u₁ − 8u_wall)/(3Δy) at the bottom and ν (8u_wall − 9u_{n−1}
/// + u_{n−2})/(3Δy) at the top, summed over the wall's cells; and the same sums of magnitudes.
fn wall_flux(run: &Run, wall_u: [[f64; 2]; 2]) -> ([f64; 2], [f64; 2]) {
    let s = run.fluid().unwrap().solver();
    let g = s.grid();
    let nu = 1.0 / run.scene().fluid.as_ref().unwrap().reynolds;
    let (plane, ny, dy) = (g.nx * g.nz, g.ny, g.ly / g.ny as f64);
    let area_per_cell = g.lx * g.lz / plane as f64;
    let v = s.velocity();
    let sum = |f: &[f64], j: usize| f[j * plane..(j + 1) * plane].iter().sum::<f64>();
    let abs = |f: &[f64], j: usize| {
        f[j * plane..(j + 1) * plane]
            .iter()
            .map(|x| x.abs())
            .sum::<f64>()
    };
    let n = plane as f64;
    let flux = |f: &[f64], c: usize| {
        let [bottom, top] = [wall_u[0][c], wall_u[1][c]];
        let tau_b = nu * (9.0 * sum(f, 0) - sum(f, 1) - 8.0 * bottom * n) / (3.0 * dy);
        let tau_t = nu * (8.0 * top * n - 9.0 * sum(f, ny - 1) + sum(f, ny - 2)) / (3.0 * dy);
        area_per_cell * (tau_t - tau_b)
    };
    let size = |f: &[f64], c: usize| {
        let [bottom, top] = [wall_u[0][c].abs(), wall_u[1][c].abs()];
        let b = 9.0 * abs(f, 0) + abs(f, 1) + 8.0 * bottom * n;
        let t = 8.0 * top * n + 9.0 * abs(f, ny - 1) + abs(f, ny - 2);
        area_per_cell * nu * (b + t) / (3.0 * dy)
    };
    (
        [flux(&v.u.data, 0), flux(&v.w.data, 1)],
        [size(&v.u.data, 0), size(&v.w.data, 1)],
    )
}

#[test]
fn the_fluid_receives_the_force_the_filament_sends() {
    // Two-way coupling, measured on the fluid's own velocity field: over one step the fluid's x
    // and z momentum changes by Δt (Σ_k w_k F_k + what the walls put in), with F_k the marker
    // forces the filament sent (w_k the weights of the markers they act at) and the walls' share
    // from the viscous flux next to them, Crank–Nicolson (the mean of its values before and
    // after the step). Pressure and advection move no net x or z momentum (periodic, flux
    // form, v = 0 at the walls), and the projection changes the velocity by Δt ∇φ, whose
    // plane sums vanish (periodic), so the wall flux of u* is that of u^(n+1): the budget is
    // exact but for round-off. Bound: recursive summation of N terms errs by at most (N − 1) ε
    // Σ|terms|, N the u faces (the largest sum), over both momenta, both wall fluxes and
    // Σ w F (measured residuals ≤ 4e-14 against a bound ≈ 3e-10; the forces exchanged are 3e-8
    // to 5e-4 a step). The quickstart filament, turned out of the shear plane, over its first
    // 36 steps: at first the force dominates, later the walls' share as the disturbance
    // reaches them.
    let text = quickstart().replace("direction = [1.0, 0.7, 0.0]", "direction = [1.0, 0.7, 0.4]");
    let scene = Scene::from_toml(&text).unwrap();
    let walls = {
        let f = scene.fluid.as_ref().unwrap();
        let half = 0.5 * f.shear_rate * f.size[1];
        [[-half, 0.0], [half, 0.0]]
    };
    let dt = scene.run.dt;
    let mut run = Run::new(&scene).unwrap();
    let faces = {
        let g = run.fluid().unwrap().solver().grid();
        (g.nx * g.ny * g.nz) as f64
    };
    let (mut largest_wall_share, mut worst) = (0.0_f64, 0.0_f64);
    for n in 0..36 {
        let weights: Vec<f64> = run.markers().iter().map(|m| m.weight).collect();
        let ((p0, a0), (q0, b0)) = (momentum(&run), wall_flux(&run, walls));
        run.step().unwrap();
        let ((p1, a1), (q1, b1)) = (momentum(&run), wall_flux(&run, walls));
        let sent = |c: usize, magnitude: bool| -> f64 {
            run.marker_forces()
                .iter()
                .zip(&weights)
                .map(|(f, w)| {
                    let x = w * f.v[c];
                    if magnitude {
                        x.abs()
                    } else {
                        x
                    }
                })
                .sum()
        };
        for (k, c) in [(0, 0), (1, 2)] {
            let force = dt * sent(c, false);
            let walls = dt * 0.5 * (q0[k] + q1[k]);
            let change = p1[k] - p0[k];
            let size = a0[k] + a1[k] + dt * 0.5 * (b0[k] + b1[k]) + dt * sent(c, true);
            let bound = faces * f64::EPSILON * size;
            let residual = (change - force - walls).abs();
            if c == 0 {
                // (In z the filament is forced only once its disturbance has a z part.)
                largest_wall_share =
                    largest_wall_share.max(walls.abs() / (force.abs() + walls.abs()));
            }
            worst = worst.max(residual / bound);
            assert!(
                residual < bound,
                "step {n}, component {c}: momentum change {change:e}, Δt Σ w F = {force:e}, walls {walls:e}: off by {residual:e} (round-off bound {bound:e})"
            );
        }
    }
    eprintln!("momentum budget: residual at most {worst:.2e} of its round-off bound; walls' largest share {largest_wall_share:.3}");
    // The walls' share grows as the disturbance reaches them: the check needs it.
    assert!(
        largest_wall_share > 0.5,
        "walls' share {largest_wall_share:e}"
    );
}

#[test]
fn the_reported_filament_stress_is_the_first_moment_of_the_forces_over_the_volume() {
    // Σ^f_ij = −(1/V) Σ_k w_k F_k,i (x_k,j − x̄_j): the forces the filament sent this step, at
    // the markers they act at (the step's start), about the filament's weighted centre, over
    // the box volume V = 2·2·2 (Batchelor's particle stress before the paper's factor Re).
    // Computed here from what crossed the ports; the reported values must agree to the
    // round-off of the sums (1e-12 of Σ w|F||x − x̄|/V).
    let text = quickstart().replace("direction = [1.0, 0.7, 0.0]", "direction = [1.0, 0.7, 0.4]");
    let scene = Scene::from_toml(&text).unwrap();
    let size = scene.fluid.as_ref().unwrap().size;
    let volume = size[0] * size[1] * size[2];
    let mut run = Run::new(&scene).unwrap();
    for n in 0..8 {
        let markers = run.markers().to_vec();
        let r = run.step().unwrap();
        let forces = run.marker_forces();
        let total: f64 = markers.iter().map(|m| m.weight).sum();
        let centre = [0, 1, 2].map(|j| {
            markers
                .iter()
                .map(|m| m.weight * m.position[j])
                .sum::<f64>()
                / total
        });
        let mut s = [[0.0; 3]; 3];
        let mut size = 0.0;
        for (m, f) in markers.iter().zip(forces) {
            for i in 0..3 {
                for j in 0..3 {
                    let term = m.weight * f.v[i] * (m.position[j] - centre[j]) / volume;
                    s[i][j] -= term;
                    size += term.abs();
                }
            }
        }
        let get = |name: &str| r.filaments.iter().find(|(k, _)| k == name).unwrap().1;
        for (name, (i, j)) in [
            ("xy", (0, 1)),
            ("xx", (0, 0)),
            ("yy", (1, 1)),
            ("zz", (2, 2)),
        ] {
            let reported = get(&format!("filament_stress_{name}"));
            assert!(
                (reported - s[i][j]).abs() < 1e-12 * size,
                "step {n}: Σ^f_{name} reported {reported:e}, from the ports {:e}",
                s[i][j]
            );
        }
        assert!(
            s[0][1].abs() > 1e-3 * size,
            "step {n}: no shear stress to compare"
        );
    }
}

#[test]
fn the_mean_flow_past_a_held_filament_is_the_stokes_solution_for_its_force() {
    // A stiff filament clamped at one end, lying along z at height y₀ in a uniform stream
    // U = 0.3 (the channel's frame moves with the walls; no shear), Re = 0.1. In the steady
    // state the plane mean of the x-momentum equation is μ ū″ = −f̄(y), the plane mean of the
    // force the filament spreads (advection adds d⟨u′v′⟩/dy, O(Re) smaller), with ū = U at
    // both walls. Outside the band the force is spread over, the solution depends only on the
    // force's total F and its mean height ȳ (zeroth and first moments):
    //   ū(y) − U = F/(μ A) · y (L_y − ȳ)/L_y  below,   F/(μ A) · ȳ (L_y − y)/L_y  above,
    // the far field of the filament's disturbance. A wrong viscosity, a force the fluid ignores
    // or one spread with the wrong weight misses it by their own factor.
    let u = 0.3;
    let text = explicit(quickstart())
        .replace(
            "shear_rate = 1.0",
            &format!("shear_rate = 0.0\nframe_velocity = [{u}, 0.0]"),
        )
        .replace(
            "bending = 0.05",
            "bending = 150.0\nends = [\"clamped\", \"free\"]",
        )
        .replace("start = [0.5, 0.65, 1.0]", "start = [1.0, 0.7, 0.5]")
        .replace("direction = [1.0, 0.7, 0.0]", "direction = [0.0, 0.0, 1.0]");
    let scene = Scene::from_toml(&text).unwrap();
    let fluid = scene.fluid.as_ref().unwrap().clone();
    let mu = 1.0 / fluid.reynolds;
    let [lx, ly, lz] = fluid.size;
    let mut run = Run::new(&scene).unwrap();
    // t = 2: about fifty viscous times L_y²/(π² ν) = 0.04 (measured: the far field is steady to
    // 2.3e-5 of its peak at t = 1, 3.5e-8 at t = 2, that left with the O(Re) inertia).
    let steps = 400;
    let mut markers = run.markers().to_vec();
    for _ in 0..steps {
        markers = run.markers().to_vec();
        run.step().unwrap();
    }
    let forces = run.marker_forces();
    let f: f64 = markers
        .iter()
        .zip(forces)
        .map(|(m, f)| m.weight * f.v[0])
        .sum();
    let y_bar = markers
        .iter()
        .zip(forces)
        .map(|(m, f)| m.weight * f.v[0] * m.position[1])
        .sum::<f64>()
        / f;
    let s = run.fluid().unwrap().solver();
    let g = *s.grid();
    let plane = g.nx * g.nz;
    let dy = ly / g.ny as f64;
    let ys: Vec<f64> = markers.iter().map(|m| m.position[1]).collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(*y), b.max(*y))
        });
    let mut worst = 0.0_f64;
    let scale = (f / (mu * lx * lz)).abs() * y_bar * (ly - y_bar) / ly;
    for j in 0..g.ny {
        let y = (j as f64 + 0.5) * dy;
        // Outside the markers' kernel support (1.5 Δy) by another cell.
        if y > lo - 2.5 * dy && y < hi + 2.5 * dy {
            continue;
        }
        let mean = s.velocity().u.data[j * plane..(j + 1) * plane]
            .iter()
            .sum::<f64>()
            / plane as f64;
        let green = if y < y_bar {
            y * (ly - y_bar) / ly
        } else {
            y_bar * (ly - y) / ly
        };
        let want = u + f / (mu * lx * lz) * green;
        worst = worst.max((mean - want).abs() / scale);
    }
    eprintln!("held filament: F = {f:e} at ȳ = {y_bar:.5}; mean flow off the Stokes solution by {worst:e} of its peak");
    // The drag is substantial (the fluid lags U by 7e-3 at ȳ): F ≈ −0.7.
    assert!(f < -0.1, "the filament barely holds the flow: F = {f:e}");
    assert!(
        worst < 1e-6,
        "the far field misses the Stokes solution by {worst:e} of its peak"
    );
}
