//! Small-amplitude free vibration in vacuum: first bending modes against beam theory,
//! ω = (β₁L)² √(B/(a L⁴)) with (β₁L)² = 3.5160 (clamped–free) and 22.373 (free–free).

use filament_node::filament::shape_from_angle;
use filament_node::{End, Filament, FilamentParams, Inertia, Workspace};

/// Mode shape φ(s) of the first mode and its slope, L = 1.
fn mode(kind: &str, s: f64) -> (f64, f64) {
    let (bl, clamped) = match kind {
        "clamped-free" => (3.5160_f64.sqrt(), true),
        _ => (22.373_f64.sqrt(), false),
    };
    let b = bl;
    let (ch, c, sh, sn) = ((b * s).cosh(), (b * s).cos(), (b * s).sinh(), (b * s).sin());
    if clamped {
        let sigma = (b.cosh() + b.cos()) / (b.sinh() + b.sin());
        (ch - c - sigma * (sh - sn), b * (sh + sn - sigma * (ch - c)))
    } else {
        let sigma = (b.cosh() - b.cos()) / (b.sinh() - b.sin());
        (ch + c - sigma * (sh + sn), b * (sh - sn - sigma * (ch + c)))
    }
}

/// An inextensible shape with tangent angle θ(s) = ε φ'(s) from the x axis, starting away from
/// the origin (at the origin a force on the clamp's neighbour along its position vector would
/// lie along the first segment and vanish into the tension).
fn shape(kind: &str, nodes: usize, eps: f64) -> Vec<[f64; 3]> {
    shape_from_angle(
        nodes,
        1.0,
        [0.3, -0.2, 0.5],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        |s| eps * mode(kind, s).1,
    )
}

/// Period of the first mode measured from successive maxima of the tip's y (parabolic peaks).
fn measured_period(kind: &str, nodes: usize, b: f64) -> f64 {
    let omega = match kind {
        "clamped-free" => 3.5160 * b.sqrt(),
        _ => 22.373 * b.sqrt(),
    };
    let period = 2.0 * std::f64::consts::PI / omega;
    let steps_per_period = 4000;
    let dt = period / steps_per_period as f64;
    let ends = match kind {
        "clamped-free" => [
            End::Clamped {
                direction: [1.0, 0.0, 0.0],
            },
            End::Free,
        ],
        _ => [End::Free, End::Free],
    };
    let params = FilamentParams {
        length: 1.0,
        bending: b,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends,
    };
    let mut f = Filament::new(params, &shape(kind, nodes, 1e-4)).unwrap();
    let zero = vec![[0.0; 3]; nodes];
    let mut work = Workspace::default();
    let mut tip = vec![f.positions()[nodes - 1][1]];
    for _ in 0..3 * steps_per_period {
        let d = f.step(dt, &zero, &mut work).unwrap();
        assert!(d.finite);
        tip.push(f.positions()[nodes - 1][1]);
    }
    // Maxima of the tip displacement, refined by a parabola through three samples.
    let mut peaks = Vec::new();
    for k in 1..tip.len() - 1 {
        if tip[k] > tip[k - 1] && tip[k] >= tip[k + 1] {
            let (a, c) = (tip[k - 1] - tip[k], tip[k + 1] - tip[k]);
            peaks.push((k as f64 + 0.5 * (a - c) / (a + c)) * dt);
        }
    }
    assert!(
        peaks.len() >= 2,
        "{kind}: fewer than two maxima in three periods"
    );
    (peaks[peaks.len() - 1] - peaks[0]) / (peaks.len() - 1) as f64
}

fn check(kind: &str) {
    let b = 1.0_f64;
    let exact = 2.0 * std::f64::consts::PI
        / (match kind {
            "clamped-free" => 3.5160,
            _ => 22.373,
        } * b.sqrt());
    let errors: Vec<f64> = [9, 17, 33]
        .iter()
        .map(|&n| (measured_period(kind, n, b) / exact - 1.0).abs())
        .collect();
    let p = (errors[1] / errors[2]).log2();
    eprintln!("{kind}: relative period errors {errors:?} at 9, 17, 33 nodes; order {p:.2}");
    // The bound: the first mode within 1% at 33 nodes.
    assert!(
        errors[2] < 0.01,
        "{kind}: {:.3}% off at 33 nodes",
        errors[2] * 100.0
    );
    // Second-order stencils everywhere, ends included.
    assert!((p - 2.0).abs() < 0.3, "{kind}: observed order {p}");
}

#[test]
fn clamped_free_first_mode() {
    check("clamped-free");
}

#[test]
fn free_free_first_mode() {
    check("free-free");
}
