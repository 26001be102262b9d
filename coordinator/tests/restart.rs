//! The in-process run: N steps equal N/2 steps, a checkpoint, a restart in a fresh run and
//! N/2 more, bit for bit; each kind of scene runs.

use coordinator::Run;
use interfaces::scene::Scene;

fn small_coupled() -> Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
    .replace("cells = [32, 32, 32]", "cells = [16, 16, 16]")
    .replace("diameter = 0.125", "diameter = 0.25");
    Scene::from_toml(&text).unwrap()
}

fn bits(v: &[interfaces::Vec3]) -> Vec<u64> {
    v.iter().flat_map(|e| e.v.map(f64::to_bits)).collect()
}

#[test]
fn n_steps_equal_half_a_checkpoint_a_restart_and_the_other_half() {
    let scene = small_coupled();
    let n = 20;
    let mut straight = Run::new(&scene).unwrap();
    for _ in 0..n {
        straight.step().unwrap();
    }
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
    assert_eq!(second.step_count(), n);
    assert_eq!(bits(second.nodes()), bits(straight.nodes()));
    assert_eq!(
        bits(second.marker_velocities()),
        bits(straight.marker_velocities())
    );
    // The filament moved: the comparison is not between two resting states.
    let start = Run::new(&scene).unwrap();
    assert_ne!(bits(start.nodes()), bits(straight.nodes()));
}

#[test]
fn a_truncated_checkpoint_changes_nothing() {
    let scene = small_coupled();
    let mut run = Run::new(&scene).unwrap();
    run.step().unwrap();
    let mut c = run.checkpoint().unwrap();
    let before = bits(run.nodes());
    c.filaments.as_mut().unwrap().truncate(40);
    assert!(run.restore(&c).is_err());
    assert_eq!(bits(run.nodes()), before);
}

#[test]
fn fluid_alone_and_filament_alone_scenes_run() {
    for (file, steps) in [("couette-startup.toml", 20), ("hanging-filament.toml", 200)] {
        let text =
            std::fs::read_to_string(format!("{}/../scenes/{file}", env!("CARGO_MANIFEST_DIR")))
                .unwrap();
        let scene = Scene::from_toml(&text).unwrap();
        let mut run = Run::new(&scene).unwrap();
        for _ in 0..steps {
            let r = run.step().unwrap();
            assert!(
                r.fluid
                    .iter()
                    .chain(&r.filaments)
                    .all(|(_, v)| v.is_finite()),
                "{file}: {r:?}"
            );
        }
    }
}
