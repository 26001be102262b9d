//! Many filaments stepped in parallel give the serial result bit for bit.

use filament_node::filament::shape_from_angle;
use filament_node::{Diagnostics, End, Filament, FilamentParams, Inertia, Suspension, Workspace};

fn suspension(count: usize) -> Suspension {
    let params = FilamentParams {
        length: 1.0,
        bending: 0.02,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    };
    let filaments = (0..count)
        .map(|k| {
            let a = k as f64 * 0.37;
            let (e1, e2) = ([a.cos(), a.sin(), 0.0], [0.0, 0.0, 1.0]);
            let x = shape_from_angle(17, 1.0, [k as f64, 0.0, 0.0], e1, e2, |s| {
                0.3 * (3.0 * s + a).sin()
            });
            Filament::new(params, &x).unwrap()
        })
        .collect();
    Suspension::new(filaments)
}

fn run(threads: usize) -> (Vec<Vec<[f64; 3]>>, Vec<Diagnostics>) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let mut s = suspension(40);
            let forces: Vec<[f64; 3]> = (0..s.nodes())
                .map(|i| [0.01 * (i % 5) as f64, -0.02, 0.005])
                .collect();
            let mut d = vec![
                Filament::new(*s.filaments()[0].params(), s.filaments()[0].positions())
                    .unwrap()
                    .diagnostics();
                40
            ];
            for _ in 0..100 {
                s.step(1e-3, &forces, &mut d).unwrap();
            }
            (
                s.filaments()
                    .iter()
                    .map(|f| f.positions().to_vec())
                    .collect(),
                d,
            )
        })
}

#[test]
fn parallel_suspension_equals_serial_bit_for_bit() {
    let (x1, d1) = run(1);
    let (x2, d2) = run(2);
    assert!(x1 == x2, "positions differ between one and two threads");
    assert_eq!(d1, d2);
    // And equal to stepping one filament alone with its slice of the forces.
    let s = suspension(40);
    let mut f = s.filaments()[7].clone();
    let forces: Vec<[f64; 3]> = (7 * 17..8 * 17)
        .map(|i| [0.01 * (i % 5) as f64, -0.02, 0.005])
        .collect();
    let mut work = Workspace::default();
    for _ in 0..100 {
        f.step(1e-3, &forces, &mut work).unwrap();
    }
    assert!(f.positions() == x1[7].as_slice());
}
