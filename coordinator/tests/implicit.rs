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
        let r = run.step().unwrap();
        for c in ["x", "z"] {
            let spread = value(&r.fluid, &format!("spread_force_{c}"));
            let felt = value(&r.filaments, &format!("fluid_force_{c}"));
            let scale = spread.abs().max(felt.abs()).max(1e-300);
            assert!(
                (spread + felt).abs() <= 1e-12 * scale.max(1e-6),
                "step {}: spread {spread:e}, felt {felt:e}",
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
