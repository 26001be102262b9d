//! The coupled suspension gives the same bits on 1, 2 and 3 threads: every parallel loop of
//! both components (spreading by slabs, the filaments, their projections, the interactions)
//! partitions its work so that no sum depends on the thread count, and the coupling's least
//! squares runs on one thread (faer's parallel QR changed the second step's bits).

use coordinator::Run;
use interfaces::scene::Scene;

fn bits(v: &[interfaces::Vec3]) -> Vec<u64> {
    v.iter().flat_map(|e| e.v.map(f64::to_bits)).collect()
}

/// The campaign's reduced suspension (324 filaments in contact, lubrication and repulsion,
/// implicit coupling, the `nominal` thickness rule) at Re 10, a few steps of Δt 4e-3.
fn scene() -> Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/suspension-reduced.toml"
    ))
    .unwrap();
    let mut s = Scene::from_toml(&text).unwrap();
    s.run.dt = 4e-3;
    s.fluid.as_mut().unwrap().reynolds = 10.0;
    let f = s.filaments.as_mut().unwrap();
    f.thickness = interfaces::thickness::Thickness::Nominal;
    f.suspension.as_mut().unwrap().min_gap = 0.25;
    s
}

type Outputs = (Vec<u64>, Vec<u64>, Vec<u64>, Vec<u64>, u32);

fn run(threads: usize, steps: usize) -> Outputs {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let mut r = Run::new(&scene()).unwrap();
            let (mut diagnostics, mut iterations) = (vec![], 0);
            for _ in 0..steps {
                let s = r.step().unwrap();
                iterations += s.coupling.map_or(1, |c| c.iterations);
                // Every diagnostic but the timers.
                diagnostics.extend(
                    s.filaments
                        .iter()
                        .chain(&s.fluid)
                        .filter(|(n, _)| !n.ends_with("_seconds"))
                        .map(|(_, v)| v.to_bits()),
                );
            }
            (
                bits(r.nodes()),
                bits(r.marker_velocities()),
                bits(r.marker_forces()),
                diagnostics,
                iterations,
            )
        })
}

#[test]
fn the_coupled_suspension_gives_the_same_bits_on_one_two_and_three_threads() {
    let steps = 4;
    let one = run(1, steps);
    assert!(one.4 > steps as u32, "no step iterated: {}", one.4);
    for threads in [2, 3] {
        let other = run(threads, steps);
        assert!(one.0 == other.0, "nodes differ on {threads} threads");
        assert!(
            one.1 == other.1,
            "marker velocities differ on {threads} threads"
        );
        assert!(
            one.2 == other.2,
            "marker forces differ on {threads} threads"
        );
        assert!(one.3 == other.3, "diagnostics differ on {threads} threads");
        assert_eq!(one.4, other.4, "iterations differ on {threads} threads");
    }
}
