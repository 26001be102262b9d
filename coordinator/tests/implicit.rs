//! The implicit coupling's protocol in process: steps are taken again from their start, the
//! state (with the acceleration's reused columns) restarts bit for bit, every committed iterate
//! balances action and reaction, the iterations reduce the slip, and the `nominal` thickness
//! rule slips by its mobility.

use coordinator::Run;
use interfaces::scene::Scene;

/// The quickstart on 16³ with implicit coupling under `coupling` (TOML lines).
fn implicit(coupling: &str) -> Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
    .replace("cells = [32, 32, 32]", "cells = [16, 16, 16]")
    .replace("diameter = 0.125", "diameter = 0.25");
    Scene::from_toml(&format!(
        "{text}\n[coupling]\nscheme = \"implicit\"\n{coupling}\n"
    ))
    .unwrap()
}

fn bits(v: &[interfaces::Vec3]) -> Vec<u64> {
    v.iter().flat_map(|e| e.v.map(f64::to_bits)).collect()
}

fn value(v: &[(String, f64)], name: &str) -> f64 {
    v.iter().find(|(n, _)| n == name).unwrap().1
}

#[test]
fn implicit_steps_restart_bit_for_bit_with_the_reused_columns() {
    // Bounded iterations (a step may end unconverged: `continue`), IQN-ILS reusing two
    // windows: the restarted half must reproduce the iterations, and so the states, exactly.
    let scene = implicit("max_iterations = 4\non_divergence = \"continue\"\nreuse = 2");
    let n = 8;
    let mut straight = Run::new(&scene).unwrap();
    let mut iterations = 0;
    for _ in 0..n {
        iterations += straight.step().unwrap().coupling.unwrap().iterations;
    }
    assert!(iterations > n as u32, "no step iterated: {iterations}");
    let mut first = Run::new(&scene).unwrap();
    for _ in 0..n / 2 {
        first.step().unwrap();
    }
    let checkpoint = first.checkpoint().unwrap();
    drop(first);
    let mut second = Run::new(&scene).unwrap();
    second.restore(&checkpoint).unwrap();
    for _ in 0..n / 2 {
        second.step().unwrap();
    }
    assert_eq!(bits(second.nodes()), bits(straight.nodes()));
    assert_eq!(
        bits(second.marker_velocities()),
        bits(straight.marker_velocities())
    );
    assert_eq!(bits(second.marker_forces()), bits(straight.marker_forces()));
}

#[test]
fn every_committed_iterate_balances_action_and_reaction() {
    // The filaments feel −F of the iterate they send, the fluid spreads the same F: the total
    // force the fluid received (spread_force) and the one the filaments felt (fluid_force) sum
    // to zero to round-off, in whichever iteration the step was committed.
    let scene = implicit("max_iterations = 3\non_divergence = \"continue\"");
    let mut run = Run::new(&scene).unwrap();
    for _ in 0..6 {
        let weights: Vec<f64> = run.markers().iter().map(|m| m.weight).collect();
        let r = run.step().unwrap();
        for (k, c) in ["x", "z"].into_iter().enumerate() {
            let spread = value(&r.fluid, &format!("spread_force_{c}"));
            let felt = value(&r.filaments, &format!("fluid_force_{c}"));
            // The round-off of the two sums of the terms w F: 2 ε Σ w |F| (and the
            // spreading's 27 kernel weights per term, which sum to one).
            let k = if k == 0 { 0 } else { 2 };
            let terms: f64 = run
                .marker_forces()
                .iter()
                .zip(&weights)
                .map(|(f, w)| (w * f.v[k]).abs())
                .sum();
            assert!(
                (spread + felt).abs() <= 4.0 * f64::EPSILON * terms,
                "step {}: spread {spread:e}, felt {felt:e}, Σ w|F| {terms:e}",
                r.step
            );
        }
    }
}

#[test]
fn plain_iterations_reduce_the_slip_of_the_first_step() {
    // Without acceleration the iteration is a contraction (the fluid answers part of the
    // forcing each time): the slip after ten iterations is well below the first one's.
    let scene =
        implicit("acceleration = \"none\"\nmax_iterations = 10\non_divergence = \"continue\"");
    let mut run = Run::new(&scene).unwrap();
    let c = run.step().unwrap().coupling.unwrap();
    assert_eq!(c.residuals.len(), 10);
    assert!(
        c.residuals[9] < 0.5 * c.residuals[0],
        "residuals {:?}",
        c.residuals
    );
    for w in c.residuals.windows(2) {
        assert!(w[1] < w[0], "not contracting: {:?}", c.residuals);
    }
}

#[test]
fn the_committed_slip_holds_the_tolerance_measured_from_the_outputs() {
    // Independent of the filaments' own measure: the node velocity from two consecutive node
    // outputs, (X^{n+1} − X^n)/Δt, against the mean of the fluid's velocities at the node's
    // five markers (the translation part of the slip the scheme converges). Its rms over the
    // nodes, over the velocity scale (the wall speed, 1), must hold the tolerance after every
    // committed step (the translation is one part of the measured slip, so it can only be
    // smaller).
    let tolerance = 1e-3;
    let scene = implicit(&format!("tolerance = {tolerance}"));
    let dt = scene.run.dt;
    let mut run = Run::new(&scene).unwrap();
    let per = interfaces::scene::MARKERS_PER_NODE;
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let before: Vec<[f64; 3]> = run.nodes().iter().map(|v| v.v).collect();
        let r = run.step().unwrap();
        assert!(r.coupling.as_ref().unwrap().converged);
        let after = run.nodes();
        let v = run.marker_velocities();
        let mut sum = 0.0;
        for (i, (a, b)) in after.iter().zip(&before).enumerate() {
            for c in 0..3 {
                let mean = (0..per).map(|m| v[i * per + m].v[c]).sum::<f64>() / per as f64;
                let u = (a.v[c] - b[c]) / dt;
                sum += (mean - u) * (mean - u);
            }
        }
        let rms = (sum / after.len() as f64).sqrt();
        worst = worst.max(rms);
        assert!(
            rms <= tolerance,
            "step {}: translation slip {rms:e}",
            r.step
        );
    }
    // And the explicit scheme, on the same scene, does not hold it: the test can fail.
    let mut explicit = scene.clone();
    explicit.coupling.scheme = interfaces::coupling::Scheme::Explicit;
    let mut run = Run::new(&explicit).unwrap();
    let before: Vec<[f64; 3]> = run.nodes().iter().map(|v| v.v).collect();
    run.step().unwrap();
    let v = run.marker_velocities();
    let mut sum = 0.0;
    for (i, (a, b)) in run.nodes().iter().zip(&before).enumerate() {
        for c in 0..3 {
            let mean = (0..per).map(|m| v[i * per + m].v[c]).sum::<f64>() / per as f64;
            sum += (mean - (a.v[c] - b[c]) / dt).powi(2);
        }
    }
    let rms = (sum / run.nodes().len() as f64).sqrt();
    assert!(
        rms > 10.0 * tolerance,
        "explicit slip {rms:e} (implicit worst {worst:e})"
    );
}

#[test]
fn with_the_nominal_thickness_the_filament_slips_by_the_rules_mobility() {
    // The quickstart on 16³ with d = Δx and ghosts at Δx/2 under the `nominal` rule: after every
    // committed step the node velocity (X^{n+1} − X^n)/Δt exceeds the mean of the fluid's
    // velocities at its five markers by the rule's slip, [λ⊥ (I − t t) + λ∥ t t] f with f the
    // force per unit length the node's markers give the fluid, w × their mean F (w = (π/4) d²),
    // and λ⊥ = ln(d⊥Δx/d)/(4πμ), λ∥ = 2 ln(d∥Δx/d)/(4πμ) (interfaces::thickness, written out
    // here from its documentation), to the coupling's tolerance (2e-3: this coarse scene's
    // iterations stall near 1.3e-3 under either rule). Without the slip (the `grid` rule) the
    // same comparison fails.
    use interfaces::thickness::{AXIAL, PERPENDICULAR};
    let tolerance = 2e-3;
    let scene = |rule: &str| {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/quickstart.toml"
        ))
        .unwrap()
        .replace("cells = [32, 32, 32]", "cells = [16, 16, 16]")
        .replace(
            "ghost_radius = 1.0",
            &format!("ghost_radius = 0.5\nthickness = \"{rule}\""),
        );
        Scene::from_toml(&format!(
            "{text}\n[coupling]\nscheme = \"implicit\"\ntolerance = {tolerance}\n"
        ))
        .unwrap()
    };
    let mismatch = |scene: &Scene| {
        let dt = scene.run.dt;
        let fluid = scene.fluid.as_ref().unwrap();
        let fs = scene.filaments.as_ref().unwrap();
        let dx = scene.dx().unwrap();
        let d = fs.diameter.unwrap();
        let four_pi_mu = 4.0 * std::f64::consts::PI / fluid.reynolds;
        let perpendicular = (PERPENDICULAR * dx / d).ln() / four_pi_mu;
        let axial = 2.0 * (AXIAL * dx / d).ln() / four_pi_mu;
        let w = std::f64::consts::FRAC_PI_4 * d * d;
        let per = interfaces::scene::MARKERS_PER_NODE;
        let mut run = Run::new(scene).unwrap();
        let (mut worst, mut slip_rms): (f64, f64) = (0.0, 0.0);
        for _ in 0..10 {
            let before: Vec<[f64; 3]> = run.nodes().iter().map(|v| v.v).collect();
            run.step().unwrap();
            let (v, f, after) = (run.marker_velocities(), run.marker_forces(), run.nodes());
            let n = before.len();
            let (mut sum, mut slip_sum) = (0.0, 0.0);
            for i in 0..n {
                let (a, b) = (before[i.saturating_sub(1)], before[(i + 1).min(n - 1)]);
                let t = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let l = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                let t = t.map(|c| c / l);
                let mean = |x: &[interfaces::Vec3], c: usize| {
                    (0..per).map(|m| x[i * per + m].v[c]).sum::<f64>() / per as f64
                };
                let force: [f64; 3] = std::array::from_fn(|c| w * mean(f, c));
                let along = force[0] * t[0] + force[1] * t[1] + force[2] * t[2];
                for c in 0..3 {
                    let slip = perpendicular * (force[c] - along * t[c]) + axial * along * t[c];
                    let u = (after[i].v[c] - before[i][c]) / dt;
                    sum += (u - mean(v, c) - slip).powi(2);
                    slip_sum += slip * slip;
                }
            }
            worst = worst.max((sum / n as f64).sqrt());
            slip_rms = slip_rms.max((slip_sum / n as f64).sqrt());
        }
        (worst, slip_rms)
    };
    let (worst, _) = mismatch(&scene("grid"));
    assert!(worst > 10.0 * tolerance, "grid: mismatch {worst:e}");
    let (worst, slip) = mismatch(&scene("nominal"));
    // The velocity scale is the wall speed, 1.
    assert!(
        worst <= tolerance,
        "nominal: mismatch {worst:e}, slip {slip:e}"
    );
    assert!(
        slip > 10.0 * tolerance,
        "the slip {slip:e} is too small to test"
    );
}
