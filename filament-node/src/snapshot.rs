//! The filaments for viewing ([`interfaces::snapshot`]): one polyline a filament, with at each
//! node its position, tension, curvature and velocity.
//!
//! - tension: T of the model's equation (crate::filament: a X_tt = (T X_s)_s − B X_ssss + …,
//!   in the units of B/L², like the forces per unit length f) lives on the segments; a node
//!   takes the mean of its two segments, a free end the free-end condition T = 0, a fixed end
//!   (hinged, clamped) its segment's;
//! - curvature: |∂²X/∂s²| by the second difference (Δs the node spacing); 0 at a free or hinged
//!   end (X_ss = 0 there), the one-sided second-order difference at a clamped end;
//! - velocity: the second-order backward difference of the last three positions,
//!   (3Xⁿ − 4Xⁿ⁻¹ + Xⁿ⁻²)/(2Δt).

use crate::filament::{End, Filament};
use interfaces::snapshot::{Array, Mesh, Snapshot};

/// Per-node tension of a filament whose segments carry `segments` (one fewer than nodes), with
/// the `ends` at s = 0 and s = L.
pub fn node_tension(segments: &[f64], ends: [End; 2]) -> Vec<f64> {
    let n = segments.len() + 1;
    let end = |e: End, segment: f64| if matches!(e, End::Free) { 0.0 } else { segment };
    (0..n)
        .map(|i| {
            if i == 0 {
                end(ends[0], segments[0])
            } else if i == n - 1 {
                end(ends[1], segments[n - 2])
            } else {
                0.5 * (segments[i - 1] + segments[i])
            }
        })
        .collect()
}

fn norm(c: [f64; 3]) -> f64 {
    (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
}

/// Per-node |X_ss| of nodes `x` spaced `ds` apart, with the `ends` at s = 0 and s = L.
pub fn node_curvature(x: &[[f64; 3]], ds: f64, ends: [End; 2]) -> Vec<f64> {
    let n = x.len();
    // (2X₀ − 5X₁ + 4X₂ − X₃)/Δs², from the end inwards (`k` steps along).
    let one_sided = |i: usize, k: isize| {
        let at = |m: isize| x[(i as isize + m * k) as usize];
        norm(std::array::from_fn(|a| {
            (2.0 * at(0)[a] - 5.0 * at(1)[a] + 4.0 * at(2)[a] - at(3)[a]) / (ds * ds)
        }))
    };
    (0..n)
        .map(|i| {
            let end = if i == 0 {
                Some((ends[0], 1))
            } else if i == n - 1 {
                Some((ends[1], -1))
            } else {
                None
            };
            match end {
                Some((End::Clamped { .. }, k)) if n >= 4 => one_sided(i, k),
                Some(_) => 0.0,
                None => norm(std::array::from_fn(|a| {
                    (x[i + 1][a] - 2.0 * x[i][a] + x[i - 1][a]) / (ds * ds)
                })),
            }
        })
        .collect()
}

/// Per-node velocity from three levels of positions `dt` apart.
pub fn node_velocity(levels: [&[[f64; 3]]; 3], dt: f64) -> Vec<[f64; 3]> {
    let [x, x1, x2] = levels;
    (0..x.len())
        .map(|i| std::array::from_fn(|a| (3.0 * x[i][a] - 4.0 * x1[i][a] + x2[i][a]) / (2.0 * dt)))
        .collect()
}

/// The snapshot of `filaments` after `step` steps of `dt`, at `time`.
pub fn snapshot(filaments: &[Filament], step: u64, time: f64, dt: f64) -> Snapshot {
    let (mut position, mut tension, mut curvature, mut velocity) = (vec![], vec![], vec![], vec![]);
    for f in filaments {
        let [x, x1, x2] = f.state();
        position.extend(x.iter().flatten());
        let ends = f.params().ends;
        tension.extend(node_tension(f.tension(), ends));
        curvature.extend(node_curvature(x, f.spacing(), ends));
        velocity.extend(node_velocity([x, x1, x2], dt).into_iter().flatten());
    }
    let array = |name: &str, components, values| Array {
        name: name.into(),
        components,
        values,
    };
    Snapshot {
        node: "filaments".into(),
        step,
        time,
        mesh: Mesh::Polylines {
            lines: filaments.iter().map(|f| f.nodes()).collect(),
        },
        arrays: vec![
            array("position", 3, position),
            array("tension", 1, tension),
            array("curvature", 1, curvature),
            array("velocity", 3, velocity),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curvature_of_an_arc_is_its_inverse_radius() {
        // Nodes on a circle a chord c apart: |X_{i+1} − 2X_i + X_{i−1}| = 2r(1 − cos θ) with
        // c = 2r sin(θ/2), so the second difference over c² is 1/r exactly.
        let arc = |n: usize| {
            let (r, length) = (0.8, 1.0);
            let ds = length / (n - 1) as f64;
            let x: Vec<[f64; 3]> = (0..n)
                .map(|i| {
                    let t = i as f64 * ds / r;
                    [r * t.sin(), r * (1.0 - t.cos()), 0.3]
                })
                .collect();
            let chord = 2.0 * r * (ds / (2.0 * r)).sin();
            let k = node_curvature(&x, chord, [End::Free, End::Hinged]);
            assert_eq!([k[0], k[n - 1]], [0.0, 0.0]);
            let clamped = End::Clamped {
                direction: [1.0, 0.0, 0.0],
            };
            let c = node_curvature(&x, chord, [clamped, clamped]);
            assert_eq!(c[1..n - 1], k[1..n - 1]);
            let interior = k[1..n - 1]
                .iter()
                .map(|k| (k - 1.0 / r).abs())
                .fold(0.0, f64::max);
            // The one-sided difference at a clamped end: second order.
            (
                interior,
                (c[0] - 1.0 / r).abs().max((c[n - 1] - 1.0 / r).abs()),
            )
        };
        for n in [5, 17, 33] {
            let (e, _) = arc(n);
            assert!(e < 1e-10, "{n} nodes: {e:.3e}");
        }
        let (e1, e2) = (arc(17).1, arc(33).1);
        assert!(
            (3.5..4.5).contains(&(e1 / e2)),
            "clamped end: {e1:.3e} → {e2:.3e}"
        );
        let straight: Vec<[f64; 3]> = (0..5).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
        let clamped = End::Clamped {
            direction: [1.0, 2.0, 0.0],
        };
        assert!(node_curvature(&straight, 5f64.sqrt(), [clamped, clamped])
            .iter()
            .all(|k| k.abs() < 1e-14));
    }

    #[test]
    fn the_node_velocity_is_exact_for_a_uniformly_accelerated_motion() {
        // X(t) = a + b t + c t²: the backward difference is exact for a quadratic in t.
        let (dt, t) = (0.1, 2.0);
        let at = |t: f64| [[1.0 + 0.5 * t + 0.25 * t * t, -t, 3.0]];
        let (x, x1, x2) = (at(t), at(t - dt), at(t - 2.0 * dt));
        let v = node_velocity([&x, &x1, &x2], dt);
        for (a, want) in [0.5 + 0.5 * t, -1.0, 0.0].into_iter().enumerate() {
            assert!((v[0][a] - want).abs() < 1e-12, "{:?}", v[0]);
        }
    }

    #[test]
    fn a_node_takes_the_mean_of_its_segments_tension_a_free_end_none_a_fixed_end_its_own() {
        let free = [End::Free, End::Free];
        assert_eq!(
            node_tension(&[2.0, 4.0, -1.0], free),
            vec![0.0, 3.0, 1.5, 0.0]
        );
        assert_eq!(node_tension(&[5.0], free), vec![0.0, 0.0]);
        assert_eq!(
            node_tension(&[2.0, 4.0, -1.0], [End::Hinged, End::Free]),
            vec![2.0, 3.0, 1.5, 0.0]
        );
    }
}
