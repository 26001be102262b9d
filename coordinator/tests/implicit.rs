//! The implicit coupling's protocol in process: steps are taken again from their start, the
//! state (with the acceleration's reused columns) restarts bit for bit, every committed iterate
//! balances action and reaction, and the iterations reduce the slip.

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
