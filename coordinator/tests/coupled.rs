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
    // The force a marker lagging the flow by U would get: |U|/Δt.
    let scale = (u[0] * u[0] + u[2] * u[2]).sqrt() / dt;
    let mut run = Run::new(&s).unwrap();
    let start: Vec<[f64; 3]> = run.nodes().iter().map(|n| n.v).collect();
    let steps = 20;
    for _ in 0..steps {
        run.step().unwrap();
        let f = max_force(&run);
        assert!(f < 1e-12 * scale, "a marker force of {f:e} (scale {scale})");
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

#[test]
fn a_free_rigid_filament_in_shear_keeps_its_length_and_turns_with_the_shear() {
    // B = 150 (the paper's rigid filament), started at 30° in the shear plane of
    // u = γ̇ (y − L_y/2): it must turn clockwise (φ decreasing), at a rate between the slender
    // limit of Jeffery's orbit, γ̇ sin²φ (r_e → ∞), and that of a sphere, γ̇/2 (r_e = 1).
    let text = quickstart()
        .replace("bending = 0.05", "bending = 150.0")
        .replace("start = [0.5, 0.65, 1.0]", "start = [0.5669873, 0.75, 1.0]")
        .replace(
            "direction = [1.0, 0.7, 0.0]",
            "direction = [0.8660254, 0.5, 0.0]",
        );
    let scene = Scene::from_toml(&text).unwrap();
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
    // The mean rate over the first 0.3 time units (φ from 30° to ≈ 26°).
    let rate = (phi0 - previous) / (steps as f64 * dt);
    let mid = 0.5 * (phi0 + previous);
    let (slender, sphere) = (mid.sin().powi(2), 0.5);
    assert!(
        rate > slender && rate < sphere,
        "dφ/dt = −{rate}: outside (−{sphere}, −{slender}) at φ ≈ {:.1}°",
        mid.to_degrees()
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
        let text = quickstart()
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
