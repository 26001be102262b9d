//! The random suspension set-up: seeded, non-overlapping, clear of the walls, at the paper's φ.

use filament_node::interactions::closest_points;
use filament_node::placement::{
    count_for, random_placement, volume_fraction, Placed, PlacementError, PlacementSpec,
};

const D: f64 = 1.0 / 16.0;

fn spec(count: usize, domain: [f64; 3], min_gap: f64, seed: u64) -> PlacementSpec {
    PlacementSpec {
        count,
        length: 1.0,
        diameter: D,
        domain,
        min_gap,
        wall_clearance: 0.0,
        seed,
        trials_per_filament: 1000,
    }
}

/// Smallest centreline distance between any two filaments over all periodic images (x, z),
/// checked pair by pair.
fn closest_approach(placed: &[Placed], domain: [f64; 3]) -> f64 {
    let end = |p: &Placed| {
        [
            p.start[0] + p.direction[0],
            p.start[1] + p.direction[1],
            p.start[2] + p.direction[2],
        ]
    };
    let mut best = f64::INFINITY;
    for (i, a) in placed.iter().enumerate() {
        for b in &placed[i + 1..] {
            for sx in -2..=2 {
                for sz in -2..=2 {
                    let shift = [sx as f64 * domain[0], 0.0, sz as f64 * domain[2]];
                    let move_b = |x: [f64; 3]| [x[0] + shift[0], x[1], x[2] + shift[2]];
                    let (p, q) = (move_b(b.start), move_b(end(b)));
                    let (s, t) = closest_points(a.start, end(a), p, q);
                    let ea = end(a);
                    let r: f64 = (0..3)
                        .map(|k| {
                            let pa = a.start[k] + s * (ea[k] - a.start[k]);
                            let pb = p[k] + t * (q[k] - p[k]);
                            (pb - pa) * (pb - pa)
                        })
                        .sum();
                    best = best.min(r.sqrt());
                }
            }
        }
    }
    best
}

#[test]
fn the_count_is_the_papers_volume_fraction() {
    let domain = [5.0, 8.0, 5.0];
    // φ = n π r_p² / (4 V): the paper's 1728, 3455, 6910 filaments (L = 1, r_p = 1/16).
    for (phi, n) in [(0.0265, 1728), (0.053, 3455), (0.106, 6910)] {
        assert_eq!(count_for(phi, 1.0, D, domain), n, "φ = {phi}");
        assert!((volume_fraction(n, 1.0, D, domain) - phi).abs() < 1e-4);
    }
}

#[test]
fn placement_is_seeded_and_never_overlaps() {
    let domain = [2.5, 3.0, 2.5];
    // The paper's densest case touching allowed, and a gap of d/4 (the activation gap, so that
    // nothing acts at the start) at its middle density.
    for (seed, gap, phi) in [(1, 0.0, 0.106), (2, 0.25 * D, 0.053)] {
        let count = count_for(phi, 1.0, D, domain);
        let placed = random_placement(&spec(count, domain, gap, seed)).unwrap();
        assert_eq!(placed.len(), count);
        assert_eq!(
            placed,
            random_placement(&spec(count, domain, gap, seed)).unwrap(),
            "the same seed gives the same suspension"
        );
        let other = random_placement(&spec(count, domain, gap, seed + 10)).unwrap();
        assert_ne!(placed, other, "another seed gives another suspension");
        let closest = closest_approach(&placed, domain);
        assert!(
            closest >= D + gap,
            "seed {seed}: centrelines {closest} apart, the minimum is {}",
            D + gap
        );
        for p in &placed {
            let norm: f64 = p.direction.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-14);
            for y in [p.start[1], p.start[1] + p.direction[1]] {
                assert!(
                    y >= 0.5 * D + gap && y <= domain[1] - 0.5 * D - gap,
                    "y = {y}"
                );
            }
        }
    }
}

#[test]
fn an_unreachable_volume_fraction_is_a_clear_error() {
    let domain = [2.0, 2.0, 2.0];
    let count = count_for(0.5, 1.0, D, domain);
    let mut s = spec(count, domain, 0.0, 3);
    s.trials_per_filament = 20;
    match random_placement(&s) {
        Err(PlacementError::Unreachable {
            count: c,
            placed,
            reached,
            requested,
            ..
        }) => {
            assert_eq!(c, count);
            assert!(placed < count && reached < requested);
            let message = random_placement(&s).unwrap_err().to_string();
            assert!(message.contains("could not be reached"), "{message}");
        }
        other => panic!("expected an unreachable volume fraction, got {other:?}"),
    }
    let mut bad = spec(10, domain, 0.0, 3);
    bad.diameter = -1.0;
    let message = random_placement(&bad).unwrap_err().to_string();
    assert!(message.contains("diameter is -1"), "{message}");
    bad = spec(10, [2.0, 0.05, 2.0], 0.0, 3);
    let message = random_placement(&bad).unwrap_err().to_string();
    assert!(message.contains("domain[1]"), "{message}");
}

#[test]
fn a_scene_suspension_resolves_to_filaments_inside_the_box_clear_of_the_walls() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/suspension-reduced.toml"
    ))
    .unwrap();
    let scene = interfaces::scene::Scene::from_toml(&text).unwrap();
    let fluid = scene.fluid.clone().unwrap();
    let fs = scene.filaments.clone().unwrap();
    let placed = filament_node::placement::resolve(&scene).unwrap();
    assert_eq!(placed.len(), scene.filament_count());
    assert_eq!(placed, filament_node::placement::resolve(&scene).unwrap());
    let d = fs.diameter.unwrap();
    let phi = volume_fraction(placed.len(), fs.length, d, fluid.size);
    assert!((phi - 0.053).abs() < volume_fraction(1, fs.length, d, fluid.size));
    // Every node's ghosts (at the ghost radius) and its surface (at d/2) inside the channel.
    let clearance = (fs.ghost_radius * scene.dx().unwrap()).max(0.5 * d);
    for p in &placed {
        assert!((0.0..fluid.size[0]).contains(&p.start[0]), "{:?}", p.start);
        assert!((0.0..fluid.size[2]).contains(&p.start[2]), "{:?}", p.start);
        for y in [p.start[1], p.start[1] + fs.length * p.direction[1]] {
            assert!(y >= clearance && y <= fluid.size[1] - clearance, "y = {y}");
        }
    }
    let as_placed: Vec<Placed> = placed
        .iter()
        .map(|p| Placed {
            start: p.start,
            direction: p.direction,
        })
        .collect();
    assert!(closest_approach(&as_placed, fluid.size) >= d);
}
