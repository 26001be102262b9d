//! Short-range interactions: the neighbour search against brute force, action–reaction, the
//! formulas for parallel and crossed cylinders, no overlap in driven collisions.

use filament_node::filament::shape_from_angle;
use filament_node::interactions::{closest_points, InteractionParams, Interactions, Morse};
use filament_node::{End, Filament, FilamentParams, Inertia, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const D: f64 = 1.0 / 16.0;
const BOX: [f64; 3] = [5.0, 8.0, 5.0];

fn params() -> FilamentParams {
    FilamentParams {
        length: 1.0,
        bending: 0.1,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    }
}

fn straight(start: [f64; 3], dir: [f64; 3]) -> Filament {
    let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let e1 = dir.map(|v| v / n);
    let e2 = if e1[0].abs() < 0.9 {
        [0.0, -e1[2], e1[1]]
    } else {
        [-e1[1], e1[0], 0.0]
    };
    let m = (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]).sqrt();
    let x = shape_from_angle(17, 1.0, start, e1, e2.map(|v| v / m), |_| 0.0);
    Filament::new(params(), &x).unwrap()
}

/// `count` straight filaments placed at random in a sub-box (dense, so that many are in
/// contact), some across the periodic seams and near the walls, with random velocities.
fn random_suspension(seed: u64, count: usize, dt: f64) -> Vec<Filament> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|k| {
            let start = match k % 4 {
                // Near the seam x = 0 (pointing out of the box) and z = L_z.
                0 => [
                    rng.gen_range(0.0..0.3),
                    rng.gen_range(1.0..2.0),
                    rng.gen_range(0.0..1.0),
                ],
                1 => [
                    rng.gen_range(0.0..1.0),
                    rng.gen_range(1.0..2.0),
                    rng.gen_range(4.7..5.0),
                ],
                // Near the bottom wall.
                2 => [
                    rng.gen_range(0.0..1.0),
                    rng.gen_range(0.04..0.2),
                    rng.gen_range(0.0..1.0),
                ],
                _ => [
                    rng.gen_range(0.0..1.0),
                    rng.gen_range(0.5..1.5),
                    rng.gen_range(0.0..1.0),
                ],
            };
            let mut dir: [f64; 3] = [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ];
            if k % 4 == 0 {
                dir[0] = -dir[0].abs() - 0.2;
            }
            if k % 4 == 2 {
                dir[1] *= 0.05;
            }
            let mut f = straight(start, dir);
            let v: Vec<[f64; 3]> = (0..17)
                .map(|_| [0.0; 3].map(|_: f64| rng.gen_range(-0.5..0.5)))
                .collect();
            f.set_velocity(&v, dt).unwrap();
            f
        })
        .collect()
}

fn interactions(walls: bool) -> Interactions {
    let mut p = InteractionParams::paper(D, 16.0, 1.0, BOX);
    p.walls = walls;
    Interactions::new(p).unwrap()
}

#[test]
fn the_cell_list_finds_exactly_the_pairs_of_brute_force() {
    let dt = 1e-3;
    let mut total = 0;
    let mut across_seam = 0;
    for seed in 0..6 {
        let fs = random_suspension(seed, 60 + 20 * seed as usize, dt);
        // Periodic with walls, as in a channel; and unbounded, as without a fluid.
        let periodic = seed % 2 == 0;
        let make = || {
            let mut p = InteractionParams::paper(D, 16.0, 1.0, BOX);
            p.periodic = periodic;
            p.walls = periodic;
            Interactions::new(p).unwrap()
        };
        let mut cells = make();
        cells.search(&fs, dt);
        let mut brute = make();
        brute.search_brute_force(&fs, dt);
        let key = |i: &Interactions| -> Vec<(usize, usize, f64)> {
            let mut v: Vec<_> = i.pairs().iter().map(|p| (p.a, p.b, p.distance)).collect();
            v.sort_unstable_by_key(|x| (x.0, x.1));
            v
        };
        let (kc, kb) = (key(&cells), key(&brute));
        let pairs = |v: &[(usize, usize, f64)]| v.iter().map(|x| (x.0, x.1)).collect::<Vec<_>>();
        assert_eq!(pairs(&kc), pairs(&kb), "seed {seed}: other pairs");
        // The same distances, to the round-off of computing them from either segment.
        for (x, y) in kc.iter().zip(&kb) {
            assert!(
                (x.2 - y.2).abs() <= 8.0 * f64::EPSILON * x.2.max(1.0),
                "{x:?} vs {y:?}"
            );
        }
        total += cells.pairs().len();
        across_seam += cells.pairs().iter().filter(|p| p.shift != [0.0; 3]).count();
        if !periodic {
            assert!(cells.pairs().iter().all(|p| p.shift == [0.0; 3]));
        }
    }
    assert!(total > 100, "too few pairs ({total}) to test the search");
    assert!(
        across_seam > 5,
        "no pairs across the periodic seams ({across_seam})"
    );
}

/// The filaments `fs` with every position (and so every velocity) multiplied by `k`.
fn scaled(fs: &[Filament], k: f64, dt: f64) -> Vec<Filament> {
    fs.iter()
        .map(|f| {
            let x: Vec<[f64; 3]> = f.positions().iter().map(|p| p.map(|c| k * c)).collect();
            let p = FilamentParams {
                length: k * f.params().length,
                ..*f.params()
            };
            let mut g = Filament::new(p, &x).unwrap();
            let v: Vec<[f64; 3]> = f
                .positions()
                .iter()
                .zip(f.previous_positions())
                .map(|(a, b)| [0, 1, 2].map(|c| k * (a[c] - b[c]) / dt))
                .collect();
            g.set_velocity(&v, dt).unwrap();
            g
        })
        .collect()
}

/// Sorted (a, b, image shift) of the pairs of `i`.
fn pair_keys(i: &Interactions) -> Vec<(usize, usize, [i64; 3])> {
    let mut v: Vec<_> = i
        .pairs()
        .iter()
        .map(|p| (p.a, p.b, p.shift.map(|c| c.round() as i64)))
        .collect();
    v.sort_unstable();
    v
}

#[test]
fn the_cell_list_finds_the_pairs_of_brute_force_at_any_scale_and_in_boxes_of_few_cells() {
    // The cell list must not depend on the unit of length (cells wider than 1, reach > 2) nor
    // on the box holding many cells: in a periodic direction with one or two cells a
    // neighbour can be reached both ways and every pair takes its own image.
    let dt = 1e-3;
    let mut checked = 0;
    for (what, k, domain, periodic) in [
        ("×20, periodic with walls", 20.0, BOX, true),
        ("×20, unbounded", 20.0, BOX, false),
        ("x one cell wide", 1.0, [0.12, 8.0, 5.0], true),
        ("x two cells wide", 1.0, [0.45, 8.0, 5.0], true),
        ("z one cell wide", 1.0, [5.0, 8.0, 0.12], true),
        ("z two cells wide", 1.0, [5.0, 8.0, 0.45], true),
    ] {
        for seed in 0..3 {
            let fs = scaled(&random_suspension(seed + 20, 90, dt), k, dt);
            let mut p = InteractionParams::paper(k * D, 16.0, 1.0, domain.map(|c| k * c));
            p.periodic = periodic;
            p.walls = periodic;
            let mut cells = Interactions::new(p).unwrap();
            let mut brute = Interactions::new(p).unwrap();
            cells.search(&fs, dt);
            brute.search_brute_force(&fs, dt);
            let (kc, kb) = (pair_keys(&cells), pair_keys(&brute));
            assert!(
                kc == kb,
                "{what}, seed {seed}: {} pairs against {} by brute force",
                kc.len(),
                kb.len()
            );
            checked += kb.len();
        }
    }
    assert!(
        checked > 300,
        "too few pairs ({checked}) to test the search"
    );
}

#[test]
fn the_report_counts_the_listed_pairs_and_says_when_the_list_was_rebuilt() {
    // The list holds the pairs within the range plus the skin when it was built: the pairs of
    // a brute-force search whose range is longer by the skin (the lubrication reach and the
    // repulsion cut-off both lengthened by it).
    let dt = 1e-3;
    let fs = random_suspension(3, 60, dt);
    let mut it = interactions(true);
    let p = *it.params();
    let mut longer = p;
    longer.activation_gap += p.skin;
    if let Some(m) = longer.repulsion.as_mut() {
        m.cutoff += p.skin;
    }
    assert_eq!(longer.range(), p.range() + p.skin);
    let mut brute = Interactions::new(longer).unwrap();
    brute.search_brute_force(&fs, dt);
    let mut forces = vec![[0.0; 3]; fs.len() * 17];
    it.search(&fs, dt);
    let first = it.forces(&fs, &mut forces);
    assert!(first.rebuilt, "the first search builds the list");
    assert_eq!(first.listed, brute.pairs().len(), "listed pairs");
    assert!(first.pairs > 0 && first.pairs < first.listed, "{first:?}");
    it.search(&fs, dt);
    let second = it.forces(&fs, &mut forces);
    assert!(
        !second.rebuilt && second.listed == first.listed,
        "{second:?}"
    );
    assert_eq!(it.rebuilds(), 1, "unmoved filaments reuse the list");
    it.invalidate();
    it.search(&fs, dt);
    assert!(
        it.forces(&fs, &mut forces).rebuilt,
        "invalidated, the list is built again"
    );
    assert_eq!(it.rebuilds(), 2);
}

/// A straight filament's motion: first node, direction, velocity, rate of change of the
/// direction.
type Motion = ([f64; 3], [f64; 3], [f64; 3], [f64; 3]);

/// The straight filaments of `motion` at time t.
fn moved(motion: &[Motion], t: f64) -> Vec<Filament> {
    motion
        .iter()
        .map(|(x0, dir, v, w)| {
            let s = [0, 1, 2].map(|k| x0[k] + v[k] * t);
            let e = [0, 1, 2].map(|k| dir[k] + w[k] * t);
            straight(s, e)
        })
        .collect()
}

#[test]
fn the_pair_list_gives_the_pairs_of_brute_force_while_filaments_move() {
    // Straight filaments translating and turning at random (speeds up to ≈ 0.9, so that a
    // node moves half the skin, d/8, in ≈ 10 steps of 1e-3): at every step the pairs from the
    // list are those of brute force, to the bit, and the list is reused between rebuilds.
    let dt = 1e-3;
    let steps = 80;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let start = random_suspension(5, 120, dt);
    let motion: Vec<Motion> = start
        .iter()
        .map(|f| {
            let x = f.positions();
            let dir = [0, 1, 2].map(|k| x[16][k] - x[0][k]);
            let v = [0.0; 3].map(|_: f64| rng.gen_range(-0.5..0.5));
            let w = [0.0; 3].map(|_: f64| rng.gen_range(-0.5..0.5));
            (x[0], dir, v, w)
        })
        .collect();
    let at = |t: f64| moved(&motion, t);
    let mut listed = interactions(true);
    let mut every_step = Interactions::new(InteractionParams {
        skin: 0.0,
        ..*listed.params()
    })
    .unwrap();
    let mut brute = interactions(true);
    let mut seen = std::collections::BTreeSet::new();
    let mut changes = 0;
    let mut previous: Vec<(usize, usize)> = vec![];
    for step in 0..steps {
        let fs = at(step as f64 * dt);
        listed.search(&fs, dt);
        every_step.search(&fs, dt);
        brute.search_brute_force(&fs, dt);
        assert!(!brute.pairs().is_empty());
        for (what, found) in [("the list", &listed), ("no list", &every_step)] {
            let first_difference = found
                .pairs()
                .iter()
                .zip(brute.pairs())
                .position(|(x, y)| x != y);
            assert!(
                found.pairs().len() == brute.pairs().len() && first_difference.is_none(),
                "step {step}, {what}: {} pairs against {} by brute force, first difference at {:?}",
                found.pairs().len(),
                brute.pairs().len(),
                first_difference
            );
        }
        let now: Vec<_> = brute.pairs().iter().map(|p| (p.a, p.b)).collect();
        if step > 0 && now != previous {
            changes += 1;
        }
        seen.extend(now.iter().copied());
        previous = now;
    }
    assert_eq!(
        every_step.rebuilds(),
        steps as u64,
        "skin 0: rebuilt every step"
    );
    let rebuilds = listed.rebuilds();
    assert!(
        rebuilds > 2 && rebuilds < steps as u64 / 3,
        "{rebuilds} rebuilds in {steps} steps"
    );
    assert!(
        changes > steps / 2,
        "the pairs in range changed at only {changes} steps: the test does not move enough"
    );
    assert!(seen.len() > previous.len(), "no pair came or went");
}

#[test]
fn in_a_shear_flow_the_pair_list_lasts_by_the_motion_relative_to_the_shear() {
    // Straight filaments in planes of constant y, carried by the shear u = γ̇ (y − L_y/2) x̂ at
    // a large step (8e-3: a node near a wall moves 0.03, twice the skin, a step), with and
    // without slow random translations and turns in their planes. With the shear rate given,
    // the list gives the pairs of brute force at every step, to the bit, and lasts many
    // steps; without it, one or two. With the shear alone, every node's motion less the
    // shear's is the same translation: only the shear's own term can call for a rebuild, as
    // pairs slide into range.
    for random in [0.01, 0.0] {
        let (steps, listed, plain) = sheared_pairs(random);
        assert!(
            plain >= steps / 2,
            "random {random}: {plain} rebuilds in {steps} steps without the shear rate"
        );
        assert!(
            listed > 2 && listed <= steps / 4,
            "random {random}: {listed} rebuilds in {steps} steps with the shear rate"
        );
    }
}

/// Steps, and the pair list's rebuilds with and without the shear rate given, of filaments
/// carried by a shear plus random motions up to `random`, checked against brute force.
fn sheared_pairs(random: f64) -> (u64, u64, u64) {
    let (dt, steps, shear) = (8e-3, 100, 1.0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let start = random_suspension(9, 120, dt);
    let motion: Vec<Motion> = start
        .iter()
        .map(|f| {
            let x = f.positions();
            let mut dir = [0, 1, 2].map(|k| x[16][k] - x[0][k]);
            dir[1] = 0.0;
            let mut v = [0.0; 3].map(|_: f64| random * rng.gen_range(-1.0..1.0));
            v[0] += shear * (x[0][1] - 0.5 * BOX[1]);
            let mut w = [0.0; 3].map(|_: f64| random * rng.gen_range(-1.0..1.0));
            w[1] = 0.0;
            (x[0], dir, v, w)
        })
        .collect();
    let at = |t: f64| moved(&motion, t);
    let sheared = |rate: f64| {
        let mut p = InteractionParams::paper(D, 16.0, 1.0, BOX);
        p.shear_rate = rate;
        Interactions::new(p).unwrap()
    };
    let (mut listed, mut plain) = (sheared(shear), sheared(0.0));
    let mut brute = interactions(true);
    let mut changes = 0;
    let mut previous: Vec<(usize, usize)> = vec![];
    for step in 0..steps {
        let fs = at(step as f64 * dt);
        listed.search(&fs, dt);
        plain.search(&fs, dt);
        brute.search_brute_force(&fs, dt);
        assert!(!brute.pairs().is_empty());
        for (what, found) in [("with the shear rate", &listed), ("without", &plain)] {
            assert!(
                found.pairs() == brute.pairs(),
                "random {random}, step {step}, {what}: {} pairs against {} by brute force",
                found.pairs().len(),
                brute.pairs().len()
            );
        }
        let now: Vec<_> = brute.pairs().iter().map(|p| (p.a, p.b)).collect();
        if step > 0 && now != previous {
            changes += 1;
        }
        previous = now;
    }
    assert!(
        changes > steps / 4,
        "random {random}: the pairs changed at only {changes} steps"
    );
    (steps as u64, listed.rebuilds(), plain.rebuilds())
}

/// Σ ℓ_i f_i (total force) and Σ ℓ_i X_i × f_i (torque) of per-length nodal forces.
fn totals(fs: &[Filament], forces: &[[f64; 3]]) -> ([f64; 3], [f64; 3], f64) {
    let (mut f, mut m, mut size) = ([0.0; 3], [0.0; 3], 0.0);
    let mut k = 0;
    for fil in fs {
        let n = fil.nodes();
        for (i, x) in fil.positions().iter().enumerate() {
            let l = if i == 0 || i == n - 1 { 0.5 } else { 1.0 } * fil.spacing();
            let g = forces[k].map(|v| v * l);
            let t = [
                x[1] * g[2] - x[2] * g[1],
                x[2] * g[0] - x[0] * g[2],
                x[0] * g[1] - x[1] * g[0],
            ];
            for c in 0..3 {
                f[c] += g[c];
                m[c] += t[c];
            }
            size += g.iter().map(|v| v.abs()).sum::<f64>();
            k += 1;
        }
    }
    (f, m, size)
}

#[test]
fn pair_forces_obey_action_and_reaction() {
    let dt = 1e-3;
    for seed in 10..14 {
        let fs = random_suspension(seed, 120, dt);
        let mut it = interactions(false);
        it.search(&fs, dt);
        let mut forces = vec![[0.0; 3]; fs.len() * 17];
        let report = it.forces(&fs, &mut forces);
        assert!(report.lubricated > 5 && report.repelled > 5, "{report:?}");
        let (f, _, size) = totals(&fs, &forces);
        for c in 0..3 {
            assert!(
                f[c].abs() < 1e-13 * size,
                "seed {seed}: net force {f:?} of {size:e}"
            );
        }
    }
    // Torque: about any point, for pairs that do not straddle a seam (across a seam the pair
    // is balanced in the frame of the image it was computed in).
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let fs: Vec<Filament> = (0..80)
        .map(|_| {
            let start = [
                rng.gen_range(1.5..2.5),
                rng.gen_range(3.5..4.5),
                rng.gen_range(1.5..2.5),
            ];
            let dir = [0.0; 3].map(|_: f64| rng.gen_range(-1.0..1.0));
            let mut f = straight(start, dir);
            let v: Vec<[f64; 3]> = (0..17)
                .map(|_| [0.0; 3].map(|_: f64| rng.gen_range(-0.5..0.5)))
                .collect();
            f.set_velocity(&v, dt).unwrap();
            f
        })
        .collect();
    let mut it = interactions(false);
    it.search(&fs, dt);
    assert!(it.pairs().iter().all(|p| p.shift == [0.0; 3]));
    let mut forces = vec![[0.0; 3]; fs.len() * 17];
    let report = it.forces(&fs, &mut forces);
    assert!(report.pairs > 20, "{report:?}");
    let (f, m, size) = totals(&fs, &forces);
    for c in 0..3 {
        assert!(f[c].abs() < 1e-13 * size, "net force {f:?}");
        assert!(
            m[c].abs() < 1e-12 * size * 5.0,
            "net torque {m:?} of {size:e}"
        );
    }
}

/// Two filaments along x, `gap` apart in y (surface to surface), approaching at `rate` (ḣ).
fn parallel_pair(gap: f64, rate: f64, dt: f64) -> Vec<Filament> {
    let mut a = straight([1.0, 3.0, 2.0], [1.0, 0.0, 0.0]);
    let mut b = straight([1.0, 3.0 + D + gap, 2.0], [1.0, 0.0, 0.0]);
    a.set_velocity(&vec![[0.0, -0.5 * rate, 0.0]; 17], dt)
        .unwrap();
    b.set_velocity(&vec![[0.0, 0.5 * rate, 0.0]; 17], dt)
        .unwrap();
    vec![a, b]
}

#[test]
fn parallel_cylinders_feel_the_kromkamp_correction_and_the_morse_repulsion() {
    let dt = 1e-3;
    let it0 = interactions(false);
    let p = *it0.params();
    let r = 0.5 * D;
    for (gap, rate) in [(0.1 * r, -0.3), (0.02 * r, -0.05), (0.3 * r, 0.2)] {
        let fs = parallel_pair(gap, rate, dt);
        let mut it = interactions(false);
        it.search(&fs, dt);
        let mut forces = vec![[0.0; 3]; 34];
        it.forces(&fs, &mut forces);
        let (fa, _, _) = totals(&fs[..1], &forces[..17]);
        // The positions (and so the gap) are those of Xⁿ; the rate is the velocity difference.
        let h = fs[1].positions()[0][1] - fs[0].positions()[0][1] - D;
        let kc = p.correction_coefficient(h, 0.0, 1.0 / 16.0, r);
        let k2 = 4.0 / (std::f64::consts::PI * p.reynolds * 256.0)
            * (filament_node::interactions::KROMKAMP_A0
                + filament_node::interactions::KROMKAMP_A1 * h / r)
            * (h / r).powf(-1.5);
        let k2a = 4.0 / (std::f64::consts::PI * p.reynolds * 256.0)
            * (filament_node::interactions::KROMKAMP_A0
                + filament_node::interactions::KROMKAMP_A1 * p.activation_gap / r)
            * (p.activation_gap / r).powf(-1.5);
        assert!(
            (kc - (k2 - k2a)).abs() < 1e-12 * k2,
            "sin α = 0 takes the parallel branch"
        );
        let slope = p.repulsion_slope(D + h, p.repulsion.unwrap().cutoff);
        // On a (below b, n = +y): per length (K_c ḣ + π d φ') over the whole length L = 1.
        let want = kc * rate + slope;
        // Round-off: the gap h is a difference of positions ≈ 3 (relative error ε·3/h), raised
        // to the power −3/2, plus the sums over the nodes.
        let tol = 4.0 * (1.5 * f64::EPSILON * 3.0 / h + 34.0 * f64::EPSILON);
        assert!(
            (fa[1] - want).abs() < tol * want.abs(),
            "gap {gap:e}: force {} against {want}",
            fa[1]
        );
        assert!(fa[0].abs() < 1e-12 * want.abs() && fa[2].abs() < 1e-12 * want.abs());
    }
}

#[test]
fn crossed_cylinders_take_the_smaller_of_the_two_forces() {
    // Thin filaments, so that only the two segments at the crossing are in range; crossing at
    // the middle of a segment of each.
    let dt = 1e-3;
    let d = 0.01;
    let mut p = InteractionParams::paper(d, 100.0, 1.0, BOX);
    p.walls = false;
    let r = 0.5 * d;
    let s = 1.0 / 16.0;
    for (r_p, gap) in [(100.0, 0.2 * r), (0.001, 0.2 * r), (0.001, 0.05 * r)] {
        p.aspect_ratio = r_p;
        let rate = -0.4;
        let mut a = straight([1.0, 3.0, 2.0 + 7.5 * s], [1.0, 0.0, 0.0]);
        let mut b = straight([1.0 + 7.5 * s, 3.0 + d + gap, 2.0], [0.0, 0.0, 1.0]);
        a.set_velocity(&vec![[0.0, -0.5 * rate, 0.0]; 17], dt)
            .unwrap();
        b.set_velocity(&vec![[0.0, 0.5 * rate, 0.0]; 17], dt)
            .unwrap();
        let fs = vec![a, b];
        let mut it = Interactions::new(p).unwrap();
        it.search(&fs, dt);
        assert_eq!(it.pairs().len(), 1, "only the crossing segments");
        let mut forces = vec![[0.0; 3]; 34];
        it.forces(&fs, &mut forces);
        let (fa, _, _) = totals(&fs[..1], &forces[..17]);
        let h = fs[1].positions()[0][1] - fs[0].positions()[0][1] - d;
        let k1 = 12.0 / (p.reynolds * h) / s;
        let k1a = 12.0 / (p.reynolds * p.activation_gap) / s;
        let kk = |h: f64| {
            4.0 / (std::f64::consts::PI * p.reynolds * r_p * r_p)
                * (filament_node::interactions::KROMKAMP_A0
                    + filament_node::interactions::KROMKAMP_A1 * h / r)
                * (h / r).powf(-1.5)
        };
        let kc = k1.min(kk(h)) - k1a.min(kk(p.activation_gap));
        let slope = p.repulsion_slope(d + h, p.repulsion.unwrap().cutoff);
        // The force per length acts over one segment (Δs).
        let want = (kc * rate + slope) * s;
        let tol = 4.0 * (1.5 * f64::EPSILON * 3.0 / h + 34.0 * f64::EPSILON);
        assert!(
            (fa[1] - want).abs() < tol * want.abs(),
            "r_p {r_p}, gap {gap:e}: {} against {want}",
            fa[1]
        );
        if r_p < 1.0 {
            assert!(k1 < kk(h), "the Yamane branch should be the smaller here");
        }
    }
}

#[test]
fn each_segment_takes_the_closest_segment_of_the_other_filament() {
    // Two filaments crossing at right angles off their nodes (at 0.45 of a segment of one,
    // 0.55 of the other), close enough that both neighbouring segments are in range too (the
    // closest in the middle of its list, whichever way it is ordered): each segment
    // of either filament counts only its closest segment of the other, with weight ½. At rest
    // only the repulsion acts, so the total force on the first filament is
    //   Σ_sides ½ Δs φ'(r) n   (n from the first filament's closest point to the other's),
    // evaluated here pair by pair from the closest points.
    let dt = 1e-3;
    let s = 1.0 / 16.0;
    let a = straight([1.0, 3.0, 2.0], [1.0, 0.0, 0.0]);
    let b = straight(
        [1.0 + 7.45 * s, 3.0 + 1.05 * D, 2.0 - 8.55 * s],
        [0.0, 0.0, 1.0],
    );
    let fs = vec![a, b];
    let mut it = interactions(false);
    it.search(&fs, dt);
    let mut forces = vec![[0.0; 3]; 34];
    it.forces(&fs, &mut forces);
    let p = *it.params();
    let cutoff = p.repulsion.unwrap().cutoff;
    let segment = |f: &Filament, i: usize| (f.positions()[i], f.positions()[i + 1]);
    let mut want = [0.0; 3];
    let mut in_range = [0, 0];
    for (side, (this, other)) in [(0, 1), (1, 0)].into_iter().enumerate() {
        for i in 0..16 {
            let (p1, q1) = segment(&fs[this], i);
            let closest = (0..16)
                .map(|j| {
                    let (p2, q2) = segment(&fs[other], j);
                    let (u, v) = closest_points(p1, q1, p2, q2);
                    let x1 = [0, 1, 2].map(|k| p1[k] + u * (q1[k] - p1[k]));
                    let x2 = [0, 1, 2].map(|k| p2[k] + v * (q2[k] - p2[k]));
                    // From the first filament's point to the second's.
                    let g = if this == 0 {
                        [0, 1, 2].map(|k| x2[k] - x1[k])
                    } else {
                        [0, 1, 2].map(|k| x1[k] - x2[k])
                    };
                    let r = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                    (r, g.map(|v| v / r))
                })
                .min_by(|x, y| x.0.total_cmp(&y.0))
                .unwrap();
            if closest.0 < p.range() {
                in_range[side] += 1;
                let slope = p.repulsion_slope(closest.0, cutoff);
                for k in 0..3 {
                    want[k] += 0.5 * s * slope * closest.1[k];
                }
            }
        }
    }
    assert!(
        in_range[0] >= 3 && in_range[1] >= 3,
        "several segments of each filament in range: {in_range:?}"
    );
    assert!(
        it.pairs().len() > in_range[0].max(in_range[1]),
        "segments with more than one segment of the other filament in range"
    );
    let (fa, _, _) = totals(&fs[..1], &forces[..17]);
    let size = want.iter().map(|v| v.abs()).sum::<f64>();
    for k in 0..3 {
        assert!(
            (fa[k] - want[k]).abs() <= 1e-12 * size,
            "component {k}: {} against {} (the closest-segment rule)",
            fa[k],
            want[k]
        );
    }
}

#[test]
fn the_correction_vanishes_at_the_activation_gap_and_is_continuous_there() {
    let p = InteractionParams::paper(D, 16.0, 1.0, BOX);
    let (r, ha) = (0.5 * D, p.activation_gap);
    for sin_alpha in [0.0, 0.3, 1.0] {
        assert_eq!(p.correction_coefficient(ha, sin_alpha, 1.0 / 16.0, r), 0.0);
        assert_eq!(
            p.correction_coefficient(2.0 * ha, sin_alpha, 1.0 / 16.0, r),
            0.0
        );
        let near = p.correction_coefficient(ha * (1.0 - 1e-9), sin_alpha, 1.0 / 16.0, r);
        let k = p.lubrication_coefficient(ha, sin_alpha, 1.0 / 16.0, r);
        assert!(
            near >= 0.0 && near < 1e-7 * k,
            "jump {near:e} at h_a ({sin_alpha})"
        );
        // Monotone: larger the closer.
        let a = p.correction_coefficient(0.5 * ha, sin_alpha, 1.0 / 16.0, r);
        let b = p.correction_coefficient(0.1 * ha, sin_alpha, 1.0 / 16.0, r);
        assert!(b > a && a > 0.0);
    }
    // The repulsion is zero from its cut-off on, repulsive below it.
    let m: Morse = p.repulsion.unwrap();
    assert_eq!(p.repulsion_slope(m.cutoff, m.cutoff), 0.0);
    assert!(p.repulsion_slope(0.999 * m.cutoff, m.cutoff) < 0.0);
}

/// Step two filaments (inertial, no fluid) under their interactions and `drive` (per length, on
/// the first; minus on the second); the smallest gap and the final gap rate.
fn collide(
    mut fs: Vec<Filament>,
    drive: [f64; 3],
    steps: usize,
    dt: f64,
    walls: bool,
) -> (f64, f64, f64) {
    let mut it = interactions(walls);
    let mut work = Workspace::default();
    let mut forces = vec![[0.0; 3]; 17 * fs.len()];
    let mut min_gap = f64::INFINITY;
    let mut min_wall = f64::INFINITY;
    let mut gap = 0.0;
    for _ in 0..steps {
        it.search(&fs, dt);
        let report = it.forces(&fs, &mut forces);
        min_gap = min_gap.min(report.min_gap);
        min_wall = min_wall.min(report.min_wall_gap);
        for (k, f) in fs.iter_mut().enumerate() {
            let sign = if k == 0 { 1.0 } else { -1.0 };
            let extra: Vec<[f64; 3]> = (0..17)
                .map(|i| {
                    let g = forces[17 * k + i];
                    [0, 1, 2].map(|c| g[c] + sign * drive[c])
                })
                .collect();
            f.step(dt, &extra, &mut work).unwrap();
        }
        gap = report.min_gap;
    }
    (min_gap, gap, min_wall)
}

#[test]
fn filaments_driven_together_never_overlap_and_separate() {
    let dt = 1e-4;
    // Head-on (side by side, approaching along their normal) and crosswise.
    let r = 0.5 * D;
    let head_on = {
        let mut a = straight([1.0, 3.0, 2.0], [1.0, 0.0, 0.0]);
        let mut b = straight([1.0, 3.0 + D + 3.0 * r, 2.0], [1.0, 0.0, 0.0]);
        a.set_velocity(&vec![[0.0, 0.5, 0.0]; 17], dt).unwrap();
        b.set_velocity(&vec![[0.0, -0.5, 0.0]; 17], dt).unwrap();
        vec![a, b]
    };
    let crosswise = {
        let mut a = straight([1.0, 3.0, 2.5], [1.0, 0.0, 0.0]);
        let mut b = straight([1.5, 3.0 + D + 3.0 * r, 2.0], [0.0, 0.0, 1.0]);
        a.set_velocity(&vec![[0.0, 0.5, 0.0]; 17], dt).unwrap();
        b.set_velocity(&vec![[0.0, -0.5, 0.0]; 17], dt).unwrap();
        vec![a, b]
    };
    for (name, fs) in [("head-on", head_on), ("crosswise", crosswise)] {
        let (min_gap, _, _) = collide(fs.clone(), [0.0; 3], 3000, dt, false);
        assert!(
            min_gap > 0.0,
            "{name}: the filaments overlapped (gap {min_gap:e})"
        );
        // Then pulled apart by a small force: the gap grows.
        let (_, end_gap, _) = collide(fs, [0.0, -2.0, 0.0], 6000, dt, false);
        assert!(
            end_gap > min_gap,
            "{name}: did not separate ({end_gap:e} ≤ {min_gap:e})"
        );
    }
}

#[test]
fn a_filament_driven_at_a_wall_never_crosses_it() {
    // Arriving at 0.1 and pushed by 1 per length. The Morse barrier is finite: it stops what
    // arrives with less energy than it stores (0.56 per unit length of contact; 0.0175 when only
    // an end node touches, as for the inclined filament, against 0.005 of kinetic energy) and a
    // steady push below its largest force (≈ 9 at one end node against 1); the lubrication adds
    // dissipation.
    let dt = 1e-4;
    for dir in [[1.0, 0.0, 0.0], [1.0, 0.3, 0.0]] {
        let mut f = straight([1.0, 0.5 * D + 0.02, 2.0], dir);
        f.set_velocity(&vec![[0.0, -0.1, 0.0]; 17], dt).unwrap();
        let (_, _, min_wall) = collide(vec![f], [0.0, -1.0, 0.0], 4000, dt, true);
        assert!(
            min_wall > 0.0,
            "{dir:?}: crossed the wall (gap {min_wall:e})"
        );
    }
}

/// Interaction parameters written out field by field (no library defaults): d, Re, r_p, and
/// the Morse D_e, a, r_e; h_a = d/4.
fn written_out(
    d: f64,
    re: f64,
    r_p: f64,
    lubrication: bool,
    morse: Option<[f64; 3]>,
) -> InteractionParams {
    InteractionParams {
        diameter: d,
        reynolds: re,
        aspect_ratio: r_p,
        lubrication,
        activation_gap: 0.25 * d,
        repulsion: morse.map(|[strength, width, cutoff]| Morse {
            strength,
            width,
            cutoff,
        }),
        skin: 0.25 * d,
        shear_rate: 0.0,
        friction: 0.0,
        domain: BOX,
        periodic: false,
        walls: false,
    }
}

/// Total force on the first `per`-node filament of `fs` from the interactions of `p`.
fn force_on_first(p: InteractionParams, fs: &[Filament], dt: f64) -> [f64; 3] {
    let mut it = Interactions::new(p).unwrap();
    it.search(fs, dt);
    let mut forces = vec![[0.0; 3]; fs.len() * 17];
    it.forces(fs, &mut forces);
    totals(&fs[..1], &forces[..17]).0
}

#[test]
fn the_force_laws_give_their_hand_computed_values() {
    // Each force law at one configuration, against a value computed by hand from the paper's
    // formulas (eqs. yamane, kromkamp, morse, repulsive_der; not from the library's functions):
    //   Kromkamp  K₂(h) = 4/(π Re r_p²) (A₀ + A₁ h/r)(h/r)^(−3/2),
    //             A₀ = 3π√2/8 = 1.6660811018093873, A₁ = 207π√2/160 = 5.747979801242386
    //   Yamane    K₁(h) = 12/(Re sin α h), per length K₁/Δs
    //   Morse     φ′(r) = 2 a D_e (e^(−a(r−r_e)) − e^(−2a(r−r_e))),  F = π d φ′ along n (from
    //             the filament to the other: φ′ < 0 below r_e pushes them apart)
    //   correction F = (K(h) − K(h_a)) ḣ along n, h_a = d/4.
    // Re = 2 and angles ≠ 90° so that a lost factor of Re or sin α shows. Round-off: the gaps
    // are differences of positions ≈ 3 (relative error 3ε/h ≈ 1e-12 at h = 1e-3), raised to
    // the power −3/2, and sums over 17 nodes: 1e-10 relative bounds it.
    let dt = 1e-3;
    let close = |got: f64, want: f64, what: &str| {
        assert!(
            (got - want).abs() < 1e-10 * want.abs(),
            "{what}: {got:e} against {want:e} by hand"
        );
    };
    let (d, r) = (1.0 / 16.0, 1.0 / 32.0);

    // 1. Parallel cylinders, lubrication only: d = 1/16, r_p = 16, Re = 2, h = 0.1 r,
    //    ḣ = −0.3 over the whole length L = 1:
    //    K₂(h) = 4/(π·2·256)(A₀ + 0.1 A₁)(0.1)^(−3/2) = 0.17622137283616504,
    //    K₂(h_a = r/2) = 4/(π·2·256)(A₀ + 0.5 A₁)(0.5)^(−3/2) = 0.03193359375,
    //    F_y on the lower filament = (0.17622137283616504 − 0.03193359375)(−0.3) · L
    //                              = −0.04328633372584951 (it resists the approach).
    let fs = parallel_pair(0.1 * r, -0.3, dt);
    let f = force_on_first(written_out(d, 2.0, 16.0, true, None), &fs, dt);
    close(f[1], -0.04328633372584951, "Kromkamp, parallel");

    // 2. The same pair at rest, repulsion only: D_e = 1e-3, a = 16/d = 256, r_e = 1.25 d;
    //    r = d + 0.1 r = 0.065625, a(r − r_e) = −3.2:
    //    φ′ = 2·256·1e-3 (e^3.2 − e^6.4) = −295.5840039295856,
    //    F_y = π d φ′ · L = −58.037783453990166 (the lower filament is pushed down, away).
    let fs = parallel_pair(0.1 * r, 0.0, dt);
    let morse = Some([1e-3, 256.0, 1.25 * d]);
    let f = force_on_first(written_out(d, 2.0, 16.0, false, morse), &fs, dt);
    close(f[1], -58.037783453990166, "Morse, parallel");

    // 2b. The same pair, the lower filament sliding along x at 0.2 past the other, with
    //    friction μ_f = 0.4 (eq. friction: |F| = μ_f |F_repulsion| against the tangential
    //    relative velocity): F_x = −0.4 · 58.037783453990166 · L = −23.21511338159607.
    let mut fs = parallel_pair(0.1 * r, 0.0, dt);
    fs[0].set_velocity(&vec![[0.2, 0.0, 0.0]; 17], dt).unwrap();
    let mut p = written_out(d, 2.0, 16.0, false, morse);
    p.friction = 0.4;
    let f = force_on_first(p, &fs, dt);
    close(f[0], -23.21511338159607, "friction, sliding");
    close(f[1], -58.037783453990166, "Morse, sliding");
    // 2d. The same pair at rest with friction: no tangential velocity, no friction force.
    let fs = parallel_pair(0.1 * r, 0.0, dt);
    let f = force_on_first(p, &fs, dt);
    assert_eq!(f[0], 0.0, "friction at rest");
    close(f[1], -58.037783453990166, "Morse, at rest with friction");

    // 2c. Beyond the cut-off the Morse potential would attract (φ′ > 0 for r > r_e): it is not
    //    applied. The pair at rest at r = 1.2 d, inside the lubrication range (1.25 d) but
    //    beyond a cut-off r_e = 1.1 d: no force at all.
    let fs = parallel_pair(0.2 * d, 0.0, dt);
    let f = force_on_first(
        written_out(d, 2.0, 16.0, true, Some([1e-3, 256.0, 1.1 * d])),
        &fs,
        dt,
    );
    assert_eq!(f, [0.0; 3], "beyond the cut-off");

    // 3. Crossed at 60°, lubrication only, Yamane branch (r_p = 0.001 makes K₂ the larger:
    //    K₁/Δs = 1.1e5 against K₂ = 2.0e7 at h, 4.4e4 against 8.2e6 at h_a): d = 0.01,
    //    h = 0.2 r = 0.001, h_a = 0.0025, ḣ = −0.4, sin α = sin 60°, over the one segment
    //    in range (Δs cancels):
    //    F_y = 12 ḣ/(Re sin α) (1/h − 1/h_a) = 12(−0.4)/(2 sin 60°)(1000 − 400) = −1662.7687752661225.
    let dc = 0.01;
    let (gap, rate, s) = (0.001, -0.4, 1.0 / 16.0);
    let dir = [0.5, 0.0, 3f64.sqrt() / 2.0];
    let cross = [1.0 + 7.5 * s, 3.0 + dc + gap, 2.0 + 7.5 * s];
    let mut a = straight([1.0, 3.0, 2.0 + 7.5 * s], [1.0, 0.0, 0.0]);
    let mut b = straight([0, 1, 2].map(|k| cross[k] - 7.5 * s * dir[k]), dir);
    a.set_velocity(&vec![[0.0, -0.5 * rate, 0.0]; 17], dt)
        .unwrap();
    b.set_velocity(&vec![[0.0, 0.5 * rate, 0.0]; 17], dt)
        .unwrap();
    let fs = vec![a, b];
    let f = force_on_first(written_out(dc, 2.0, 0.001, true, None), &fs, dt);
    close(f[1], -1662.7687752661225, "Yamane, crossed at 60°");
    // 3c. The same crossing with velocities that vary along both filaments, equal to those of
    //    case 3 at the crossing (the middle of segment 7 of each, s = 7.5/16): ḣ is the gap rate
    //    there, interpolated between each segment's two nodes, and the force is the same.
    let profile = |v: f64, slope: f64| -> Vec<[f64; 3]> {
        (0..17)
            .map(|i| [0.0, v + slope * (i as f64 - 7.5) / 16.0, 0.0])
            .collect()
    };
    let mut fs = fs;
    fs[0].set_velocity(&profile(-0.5 * rate, 0.32), dt).unwrap();
    fs[1].set_velocity(&profile(0.5 * rate, -0.16), dt).unwrap();
    let f = force_on_first(written_out(dc, 2.0, 0.001, true, None), &fs, dt);
    close(
        f[1],
        -1662.7687752661225,
        "Yamane, crossed, velocities varying",
    );
    // 3b. The same crossing turned about the crossing point by a rotation R (20° about z, then
    //    30° about x), so that no component of either filament or of the gap is zero: the force is
    //    R (0, −1662.7687752661225, 0).
    let (c1, s1) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (c2, s2) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
    let rot = |v: [f64; 3]| {
        let v = [c2 * v[0] - s2 * v[1], s2 * v[0] + c2 * v[1], v[2]];
        [v[0], c1 * v[1] - s1 * v[2], s1 * v[1] + c1 * v[2]]
    };
    let about = |x: [f64; 3]| {
        let r = rot([0, 1, 2].map(|k| x[k] - cross[k]));
        [0, 1, 2].map(|k| cross[k] + r[k])
    };
    let mut a = straight(about([1.0, 3.0, 2.0 + 7.5 * s]), rot([1.0, 0.0, 0.0]));
    let mut b = straight(
        about([0, 1, 2].map(|k| cross[k] - 7.5 * s * dir[k])),
        rot(dir),
    );
    a.set_velocity(&vec![rot([0.0, -0.5 * rate, 0.0]); 17], dt)
        .unwrap();
    b.set_velocity(&vec![rot([0.0, 0.5 * rate, 0.0]); 17], dt)
        .unwrap();
    let fs = vec![a, b];
    let f = force_on_first(written_out(dc, 2.0, 0.001, true, None), &fs, dt);
    let want = rot([0.0, -1662.7687752661225, 0.0]);
    for k in 0..3 {
        assert!(
            (f[k] - want[k]).abs() < 1e-10 * 1662.8,
            "Yamane, turned: {f:?} against {want:?}"
        );
    }

    // 4. A filament parallel to the bottom wall (a cylinder of infinite radius: r_eq = r/2,
    //    sin α = 0), its centre at y = r + 0.2 r, moving down at 2 (ḣ = −2), lubrication and
    //    repulsion (D_e = 4e-6, a = 256, the node centre's cut-off r_e − d/2 = 0.046875):
    //    K₂(0.2 r; r_eq) = 4/(π·2·256)(A₀ + 0.4 A₁)(0.4)^(−3/2) = 0.03897833339684691,
    //    K₂(h_a; r_eq)   = 4/(π·2·256)(A₀ + A₁)(1)^(−3/2)     = 0.018437256892266423,
    //    lubrication −(K₂(h) − K₂(h_a)) ḣ = +0.04108215300916098 per length;
    //    x = e^(−256 (0.0375 − 0.046875)) = e^2.4 = 11.023176380641605,
    //    repulsion −π d · 2·256·4e-6 (x − x²) = +0.04442955584957927 per length;
    //    F_y · L = 0.08551170885874025 (up, away from the wall).
    let mut f = straight([1.0, 1.2 * r, 2.0], [1.0, 0.0, 0.0]);
    f.set_velocity(&vec![[0.0, -2.0, 0.0]; 17], dt).unwrap();
    let mut p = written_out(d, 2.0, 16.0, true, Some([4e-6, 256.0, 1.25 * d]));
    p.walls = true;
    let got = force_on_first(p, &[f], dt);
    close(
        got[1],
        0.08551170885874025,
        "wall, lubrication and repulsion",
    );
    // 5. The mirror image at the top wall y = L_y = 8, moving up at 2: the same force, down.
    let mut f = straight([1.0, 8.0 - 1.2 * r, 2.0], [1.0, 0.0, 0.0]);
    f.set_velocity(&vec![[0.0, 2.0, 0.0]; 17], dt).unwrap();
    let got = force_on_first(p, &[f], dt);
    close(
        got[1],
        -0.08551170885874025,
        "top wall, lubrication and repulsion",
    );
    // 6. A filament bent at s = 1/4, its first quarter inclined at 30° to the bottom wall, its
    //    first node at y = r + 0.2 r (the only node within h_a), moving down at 2, lubrication
    //    only, r_p = 0.001 (the Yamane branch: K₁/Δs = 3.1e4 against K₂ = 1.0e7): the end's
    //    tangent is its first segment, sin α = 1/2, h = 0.00625, h_a = d/4, per length
    //    K₁/Δs = 12/(Re sin α h Δs), and the end node carries Δs/2:
    //    F_y = −ḣ · 12/(Re sin α)(1/h − 1/h_a) / 2 = 2 · 12 (160 − 64)/2 = 1152 (up).
    let (e1, e2) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let bent = |start: [f64; 3], angle: &dyn Fn(f64) -> f64| {
        let x = shape_from_angle(17, 1.0, start, e1, e2, angle);
        let mut f = Filament::new(params(), &x).unwrap();
        f.set_velocity(&vec![[0.0, -2.0, 0.0]; 17], dt).unwrap();
        f
    };
    let pi6 = std::f64::consts::FRAC_PI_6;
    let mut p = written_out(d, 2.0, 0.001, true, None);
    p.walls = true;
    let first = bent([1.0, 1.2 * r, 2.0], &|s| if s < 0.25 { pi6 } else { 0.0 });
    close(
        force_on_first(p, &[first], dt)[1],
        1152.0,
        "first node at the wall",
    );
    // 7. Level, then from s = 3/4 coming down at 30° to the wall, its last node there (the end's
    //    tangent is its last segment, not the chord from the middle): the same force.
    let start = [1.0, 1.2 * r + 0.25 * pi6.sin(), 2.0];
    let last = bent(start, &|s| if s < 0.75 { 0.0 } else { -pi6 });
    let at = last.positions()[16][1];
    assert!((at - 1.2 * r).abs() < 1e-15, "last node at {at}");
    close(
        force_on_first(p, &[last], dt)[1],
        1152.0,
        "last node at the wall",
    );
    // 8. A V with a rounded bottom, θ(s) = 12 (s − 1/2) within ±1.2, its middle node lowest at
    //    y = r + 0.2 r (its neighbours 0.023 higher, beyond h_a): that node's tangent, from its
    //    two neighbours, is parallel to the wall, sin α = 0, so Kromkamp with r_eq = r/2:
    //    K₂(h) − K₂(h_a) = 4/(π Re r_p²)[(A₀ + 0.4 A₁)/0.4^(3/2) − (A₀ + A₁)]
    //                    = 9978453.34959281 − 4719937.764420205 = 5258515.585172606,
    //    F_y = −ḣ (K₂(h) − K₂(h_a)) Δs = 2 · 5258515.585172606/16 = 657314.4481465757.
    let theta = |s: f64| (12.0 * (s - 0.5)).clamp(-1.2, 1.2);
    let v = bent([0.0; 3], &theta);
    let x8 = v.positions()[8];
    let lift = [1.0 - x8[0], 1.2 * r - x8[1], 2.0 - x8[2]];
    let x: Vec<[f64; 3]> = v
        .positions()
        .iter()
        .map(|q| [0, 1, 2].map(|k| q[k] + lift[k]))
        .collect();
    let mut v = Filament::new(params(), &x).unwrap();
    v.set_velocity(&vec![[0.0, -2.0, 0.0]; 17], dt).unwrap();
    close(
        force_on_first(p, std::slice::from_ref(&v), dt)[1],
        657314.4481465757,
        "middle node at the wall",
    );
    // 9. Case 6's filament behind one far from the walls (second in the list): the force is
    //    on the second filament's nodes, the first feels none.
    let far = straight([2.0, 4.0, 2.0], [1.0, 0.0, 0.0]);
    let first = bent([1.0, 1.2 * r, 2.0], &|s| if s < 0.25 { pi6 } else { 0.0 });
    let fs = [far, first];
    let mut it = Interactions::new(p).unwrap();
    it.search(&fs, dt);
    let mut forces = vec![[0.0; 3]; 34];
    it.forces(&fs, &mut forces);
    assert_eq!(totals(&fs[..1], &forces[..17]).0, [0.0; 3]);
    close(
        totals(&fs[1..], &forces[17..]).0[1],
        1152.0,
        "at the wall, second filament",
    );
    // 9b. Repulsion beyond the lubrication's reach: a filament parallel to the bottom wall at
    //    h = 0.02 > h_a, cut-off 1.5 d (the node centre's d), D_e = 4e-6, a = 256, at rest:
    //    x = e^(−256 (0.05125 − 0.0625)) = e^2.88 = 17.81427317961218,
    //    F_y · L = π d · 2·256·4e-6 (x² − x) = 0.12044979059292196 (up, no lubrication).
    let mut q = written_out(d, 2.0, 16.0, true, Some([4e-6, 256.0, 1.5 * d]));
    q.walls = true;
    let f = straight([1.0, r + 0.02, 2.0], [1.0, 0.0, 0.0]);
    close(
        force_on_first(q, &[f], dt)[1],
        0.12044979059292196,
        "wall repulsion beyond h_a",
    );
    // 9c. The same law at ×100 (r = 3.125 > 1, so that no step of the wall test may assume a
    //    radius below 1): d = 6.25, L = 100, a = 2.56, cut-off 1.5 d, h = 2.5 (> h_a = d/4):
    //    x = e^(−2.56 (5.625 − 6.25)) = e^1.6 = 4.953032424395115,
    //    F_y · L = π d · 2 · 2.56 · 4e-6 (x² − x) · 100 = 0.7873383214558305.
    let k = 100.0;
    let mut q = written_out(k * d, 2.0, 16.0, true, Some([4e-6, 2.56, 1.5 * k * d]));
    q.domain = BOX.map(|c| k * c);
    q.walls = true;
    let f = scaled(&[straight([0.01, r + 0.025, 0.02], [1.0, 0.0, 0.0])], k, dt);
    close(
        force_on_first(q, &f, dt)[1],
        0.7873383214558305,
        "wall repulsion beyond h_a at ×100",
    );
    // 10. A straight filament at sin α = 0.08 to the bottom wall, its first node at h₀ = 0.2 r
    //    and its second, an interior node, at h₁ = h₀ + Δs sin α = 0.01125 < h_a: both act,
    //    each with the tangent from its neighbours (sin α = 0.08 for both), Yamane:
    //    F_y = −ḣ · 12/(Re sin α) [(1/h₀ − 1/h_a)/2 + (1/h₁ − 1/h_a)]
    //        = 2 · 75 · (48 + 224/9) = 98400/9 = 10933.333333333334.
    let sin_a: f64 = 0.08;
    let mut f = straight(
        [1.0, 1.2 * r, 2.0],
        [(1.0 - sin_a * sin_a).sqrt(), sin_a, 0.0],
    );
    f.set_velocity(&vec![[0.0, -2.0, 0.0]; 17], dt).unwrap();
    close(
        force_on_first(p, &[f], dt)[1],
        98400.0 / 9.0,
        "first and second nodes at the wall",
    );
}

#[test]
fn the_report_counts_what_acted_and_the_smallest_gaps() {
    // Case 3's crossing at 60° (d = 0.01, one segment pair within the range 1.4 d), with
    // lubrication and repulsion (cut-off 1.4 d): one pair, lubricated and repelled, its gap.
    let dt = 1e-3;
    let (dc, s) = (0.01, 1.0 / 16.0);
    let dir = [0.5, 0.0, 3f64.sqrt() / 2.0];
    let crossing = |gap: f64| {
        let cross = [1.0 + 7.5 * s, 3.0 + dc + gap, 2.0 + 7.5 * s];
        let a = straight([1.0, 3.0, 2.0 + 7.5 * s], [1.0, 0.0, 0.0]);
        let b = straight([0, 1, 2].map(|k| cross[k] - 7.5 * s * dir[k]), dir);
        vec![a, b]
    };
    let report = |p: InteractionParams, fs: &[Filament]| {
        let mut it = Interactions::new(p).unwrap();
        it.search(fs, dt);
        let mut forces = vec![[0.0; 3]; fs.len() * 17];
        it.forces(fs, &mut forces)
    };
    let p = written_out(dc, 2.0, 16.0, true, Some([1e-3, 16.0 / dc, 1.4 * dc]));
    let r = report(p, &crossing(0.001));
    assert_eq!(
        (
            r.pairs,
            r.lubricated,
            r.repelled,
            r.overlaps,
            r.wall_contacts
        ),
        (1, 1, 1, 0, 0),
        "{r:?}"
    );
    assert!((r.min_gap - 0.001).abs() < 1e-15, "{r:?}");
    assert_eq!(r.min_wall_gap, f64::INFINITY, "no walls: {r:?}");
    // Overlapping by 0.002: counted, and the gap negative.
    let r = report(p, &crossing(-0.002));
    assert_eq!((r.pairs, r.overlaps), (1, 1), "{r:?}");
    assert!((r.min_gap + 0.002).abs() < 1e-15, "{r:?}");
    // Beyond h_a = d/4 but inside the cut-off: repelled, not lubricated.
    let r = report(p, &crossing(0.0024));
    assert_eq!((r.pairs, r.lubricated, r.repelled), (1, 1, 1), "{r:?}");
    let r = report(p, &crossing(0.0026));
    assert_eq!((r.pairs, r.lubricated, r.repelled), (1, 0, 1), "{r:?}");
    // A filament with one node at 0.2 r from the bottom wall, another far from both: one wall
    // contact, at that gap.
    let (d, rad) = (D, 0.5 * D);
    let mut p = written_out(d, 2.0, 16.0, true, None);
    p.walls = true;
    let x = shape_from_angle(
        17,
        1.0,
        [1.0, 1.2 * rad, 2.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        |s| if s < 0.25 { 0.5 } else { 0.0 },
    );
    let fs = [
        straight([2.0, 4.0, 2.0], [1.0, 0.0, 0.0]),
        Filament::new(params(), &x).unwrap(),
    ];
    let r = report(p, &fs);
    assert_eq!((r.pairs, r.wall_contacts), (0, 1), "{r:?}");
    assert!((r.min_wall_gap - 0.2 * rad).abs() < 1e-15, "{r:?}");
    assert_eq!(r.min_gap, f64::INFINITY, "no pairs: {r:?}");
}

#[test]
fn the_contact_statistics_count_the_gaps_by_quarter_of_the_activation_gap() {
    // One filament along x and four crossing it at 60°, each over a different segment, with
    // gaps of 0.1, 0.6, −0.1 and 1.1 h_a (h_a = d/4; the repulsion's cut-off, 1.4 d, keeps the
    // last in range): one segment pair each.
    let dt = 1e-3;
    let (dc, s) = (0.01, 1.0 / 16.0);
    let h_a = 0.25 * dc;
    let dir = [0.5, 0.0, 3f64.sqrt() / 2.0];
    let z = 2.0 + 7.5 * s;
    let mut fs = vec![straight([1.0, 3.0, z], [1.0, 0.0, 0.0])];
    for (segment, gap) in [(2.0, 0.1), (6.0, 0.6), (10.0, -0.1), (14.0, 1.1)] {
        let cross = [1.0 + (segment + 0.5) * s, 3.0 + dc + gap * h_a, z];
        fs.push(straight(
            [0, 1, 2].map(|k| cross[k] - 7.5 * s * dir[k]),
            dir,
        ));
    }
    for lubrication in [true, false] {
        let p = written_out(
            dc,
            2.0,
            16.0,
            lubrication,
            Some([1e-3, 16.0 / dc, 1.4 * dc]),
        );
        let mut it = Interactions::new(p).unwrap();
        it.search(&fs, dt);
        let mut forces = vec![[0.0; 3]; fs.len() * 17];
        let r = it.forces(&fs, &mut forces);
        assert_eq!(r.pairs, 4, "{r:?}");
        // 0.1 h_a in the first quarter, 0.6 h_a in the third, the overlap apart, 1.1 h_a out.
        assert_eq!(
            r.gap_quarters,
            [1, 0, 1, 0],
            "lubrication {lubrication}: {r:?}"
        );
        assert_eq!(r.overlaps, 1, "{r:?}");
        // Three filament pairs closer than h_a (the overlap is one), whether lubricated or not.
        assert_eq!(r.contact_filaments, 3, "lubrication {lubrication}: {r:?}");
        // The correction acts on the three within h_a (on the overlap at its smallest gap).
        assert_eq!(r.lubricated, if lubrication { 3 } else { 0 }, "{r:?}");
        assert!((r.min_gap + 0.1 * h_a).abs() < 1e-15, "{r:?}");
    }
    // Exactly at h_a (every coordinate a binary fraction: d = 1/2, a gap of h_a = 1/8): out of
    // the range where the correction acts, counted nowhere; just inside it, in the last quarter.
    let (d, s) = (0.5, 1.0 / 16.0);
    let z = 2.0 + 7.5 * s;
    let p = written_out(d, 2.0, 16.0, true, Some([1e-3, 16.0 / d, 1.4 * d]));
    for (y, inside) in [(3.625, false), (3.625 - 1.0 / 1024.0, true)] {
        let fs = [
            straight([1.0, 3.0, z], [1.0, 0.0, 0.0]),
            straight([1.0 + 7.5 * s, y, 2.0], [0.0, 0.0, 1.0]),
        ];
        let mut it = Interactions::new(p).unwrap();
        it.search(&fs, dt);
        let mut forces = vec![[0.0; 3]; 2 * 17];
        let r = it.forces(&fs, &mut forces);
        if inside {
            assert_eq!(r.contact_filaments, 1, "{r:?}");
            assert!(
                r.gap_quarters[..3] == [0; 3] && r.gap_quarters[3] >= 1,
                "{r:?}"
            );
        } else {
            assert_eq!(r.min_gap, 0.25 * d, "the gap is not exactly h_a: {r:?}");
            assert_eq!((r.gap_quarters, r.contact_filaments), ([0; 4], 0), "{r:?}");
        }
    }
    // A filament alongside the first at 0.6 h_a: many segment pairs, one pair of filaments.
    let alongside = vec![
        fs[0].clone(),
        straight([1.0, 3.0 + dc + 0.6 * h_a, z], [1.0, 0.0, 0.0]),
    ];
    let p = written_out(dc, 2.0, 16.0, true, Some([1e-3, 16.0 / dc, 1.4 * dc]));
    let mut it = Interactions::new(p).unwrap();
    it.search(&alongside, dt);
    let mut forces = vec![[0.0; 3]; 2 * 17];
    let r = it.forces(&alongside, &mut forces);
    assert!(r.gap_quarters[2] >= 16, "{r:?}");
    assert_eq!(
        r.gap_quarters.iter().sum::<usize>(),
        r.gap_quarters[2],
        "{r:?}"
    );
    assert_eq!(r.contact_filaments, 1, "{r:?}");
}

#[test]
fn interaction_parameters_out_of_range_are_refused_naming_the_field() {
    use filament_node::FilamentError::InvalidInteraction;
    let good = InteractionParams::paper(D, 16.0, 1.0, BOX);
    assert!(good.validate().is_ok());
    let with = |f: &dyn Fn(&mut InteractionParams)| {
        let mut p = good;
        f(&mut p);
        p
    };
    let morse = good.repulsion.unwrap();
    let cases: Vec<(InteractionParams, &str, f64)> = vec![
        (with(&|p| p.diameter = 0.0), "interactions.diameter", 0.0),
        (with(&|p| p.reynolds = -1.0), "interactions.reynolds", -1.0),
        (
            with(&|p| p.aspect_ratio = f64::NAN),
            "interactions.aspect_ratio",
            f64::NAN,
        ),
        (
            with(&|p| p.activation_gap = 0.0),
            "interactions.activation_gap",
            0.0,
        ),
        (with(&|p| p.domain[0] = 0.0), "interactions.domain[0]", 0.0),
        (
            with(&|p| p.domain[1] = -8.0),
            "interactions.domain[1]",
            -8.0,
        ),
        (
            with(&|p| p.domain[2] = f64::INFINITY),
            "interactions.domain[2]",
            f64::INFINITY,
        ),
        (with(&|p| p.skin = -1e-3), "interactions.skin", -1e-3),
        (with(&|p| p.skin = f64::NAN), "interactions.skin", f64::NAN),
        (with(&|p| p.friction = -0.1), "interactions.friction", -0.1),
        (
            with(&|p| p.friction = f64::INFINITY),
            "interactions.friction",
            f64::INFINITY,
        ),
        (
            with(&|p| {
                p.repulsion = Some(Morse {
                    strength: -1e-3,
                    ..morse
                })
            }),
            "interactions.repulsion.strength",
            -1e-3,
        ),
        (
            with(&|p| {
                p.repulsion = Some(Morse {
                    width: f64::NAN,
                    ..morse
                })
            }),
            "interactions.repulsion.width",
            f64::NAN,
        ),
        (
            with(&|p| p.repulsion = Some(Morse { cutoff: D, ..morse })),
            "interactions.repulsion.cutoff",
            D,
        ),
        (
            with(&|p| {
                p.repulsion = Some(Morse {
                    cutoff: f64::INFINITY,
                    ..morse
                })
            }),
            "interactions.repulsion.cutoff",
            f64::INFINITY,
        ),
    ];
    for (p, field, value) in cases {
        match p.validate() {
            Err(InvalidInteraction { what, value: v, .. }) => {
                assert_eq!(what, field);
                assert_eq!(v.to_bits(), value.to_bits(), "{field}");
            }
            other => panic!("{field} = {value}: {other:?}"),
        }
        assert!(Interactions::new(p).is_err(), "{field} = {value} built");
    }
    // At the edges of the ranges: a skin of 0, no friction and no repulsion are allowed.
    for p in [
        with(&|p| p.skin = 0.0),
        with(&|p| p.friction = 0.0),
        with(&|p| p.repulsion = None),
        with(&|p| {
            p.repulsion = Some(Morse {
                strength: 0.0,
                width: 0.0,
                ..morse
            })
        }),
    ] {
        assert!(p.validate().is_ok(), "{p:?}");
    }
}

#[test]
fn the_range_is_the_farther_of_the_lubrication_and_the_repulsion() {
    // d + h_a with lubrication (1.25 d), the Morse cut-off r_e otherwise.
    let mut p = InteractionParams::paper(D, 16.0, 1.0, BOX);
    p.repulsion = Some(Morse {
        strength: 1e-3,
        width: 256.0,
        cutoff: 1.5 * D,
    });
    assert_eq!(p.range(), 1.5 * D);
    p.repulsion = Some(Morse {
        strength: 1e-3,
        width: 256.0,
        cutoff: 1.1 * D,
    });
    assert_eq!(p.range(), D + 0.25 * D);
    p.lubrication = false;
    assert_eq!(p.range(), 1.1 * D);
    p.repulsion = None;
    assert_eq!(p.range(), 0.0);
}

#[test]
fn closest_points_of_segments_are_those_found_by_hand() {
    // a from (0,0,0) to (1,0,0); b in various places, (s, t) worked out by hand.
    let (p1, q1) = ([0.0; 3], [1.0, 0.0, 0.0]);
    let cases = [
        // Skew, both interior: b crosses over a at x = 0.3, its middle above it.
        ([0.3, 1.0, -1.0], [0.3, 1.0, 1.0], (0.3, 0.5)),
        // Beyond a's end: s clamped to 1, b's middle.
        ([2.0, 1.0, -1.0], [2.0, 1.0, 1.0], (1.0, 0.5)),
        // b's closest point would be before its start: t = 0, s from b's start (x = 0.4).
        ([0.4, 1.0, 0.5], [0.4, 1.0, 2.0], (0.4, 0.0)),
        // ... or past its end: t = 1, s from b's end (x = 0.6).
        ([0.6, 1.0, -2.0], [0.6, 1.0, -0.5], (0.6, 1.0)),
        // Parallel, overlapping on x ∈ [0.5, 1]: the middle of the overlap, s = 0.75, t = 0.25.
        ([0.5, 1.0, 0.0], [1.5, 1.0, 0.0], (0.75, 0.25)),
        // Antiparallel, overlapping on x ∈ [0.2, 0.6]: s = 0.4, and b's point above it, t = 0.5.
        ([0.6, 0.0, 1.0], [0.2, 0.0, 1.0], (0.4, 0.5)),
        // Crossing at an angle in a plane y = 1: b from (0, 1, 0.5) to (1, 1, −0.5) passes
        // over a at x = 0.5 (t = 0.5).
        ([0.0, 1.0, 0.5], [1.0, 1.0, -0.5], (0.5, 0.5)),
    ];
    // The same cases scaled by 2 (the parameters do not change), so that no length is 1.
    for scale in [1.0, 2.0] {
        let x2 = |v: [f64; 3]| v.map(|c| scale * c);
        for (p2, q2, (s, t)) in cases {
            let (gs, gt) = closest_points(x2(p1), x2(q1), x2(p2), x2(q2));
            assert!(
                (gs - s).abs() < 1e-15 && (gt - t).abs() < 1e-15,
                "×{scale}: b = {p2:?} → {q2:?}: (s, t) = ({gs}, {gt}), by hand ({s}, {t})"
            );
        }
    }
    // Degenerate segments (points), against a segment of length 2 from the origin along x (so
    // that the projection's division by the squared length shows): the point at x = 0.7 lies
    // at 0.35 of it, the point at x = 0.5 at 0.25.
    let long = [2.0, 0.0, 0.0];
    assert_eq!(
        closest_points(p1, p1, [0.5, 1.0, 0.0], [0.5, 1.0, 0.0]),
        (0.0, 0.0)
    );
    let (s, t) = closest_points([0.7, 2.0, 0.0], [0.7, 2.0, 0.0], p1, long);
    assert!(
        (s - 0.0).abs() < 1e-15 && (t - 0.35).abs() < 1e-15,
        "({s}, {t})"
    );
    let (s, t) = closest_points(p1, long, [0.5, 3.0, 0.0], [0.5, 3.0, 0.0]);
    assert!((s - 0.25).abs() < 1e-15 && t == 0.0, "({s}, {t})");
    // Nearly parallel, at lengths 2 and 3 (|d1|² = 4, |d2|² = 9, so that the parallel test
    // sin²θ = (ae − b²)/(ae) ≤ 1e-12 is relative to both lengths): b from (0.5, 1, 0) at an
    // angle θ = 5e-7 towards a, sin²θ = 2.5e-13. Parallel, so the middle of the overlap of b's
    // projection, x ∈ [0.5, 2] → s = 1.25/2 = 0.625, and b's point above x = 1.25, t = 0.25
    // (to O(θ)). Taken as skew lines, they would meet near x = 0.5 + 1/θ: s = 1, t = 0.5.
    let theta: f64 = 5e-7;
    let p2 = [0.5, 1.0, 0.0];
    let q2 = [0.5 + 3.0 * theta.cos(), 1.0 - 3.0 * theta.sin(), 0.0];
    let (s, t) = closest_points(p1, long, p2, q2);
    assert!(
        (s - 0.625).abs() < 1e-6 && (t - 0.25).abs() < 1e-6,
        "nearly parallel: ({s}, {t}), by hand (0.625, 0.25)"
    );
}

/// −Σ_f F_f,x c_f,y: each filament's net x-force from the per-length nodal `forces` times the
/// height of its centre of length (the nodes weighted by their share of length, by hand), and
/// the sum of the magnitudes of its terms.
fn net_force_moment(fs: &[Filament], forces: &[[f64; 3]]) -> (f64, f64) {
    let (mut moment, mut size) = (0.0, 0.0);
    let mut k = 0;
    for fil in fs {
        let n = fil.nodes();
        let (mut fx, mut cy, mut length) = (0.0, 0.0, 0.0);
        for (i, x) in fil.positions().iter().enumerate() {
            let l = if i == 0 || i == n - 1 { 0.5 } else { 1.0 } * fil.spacing();
            fx += forces[k][0] * l;
            cy += x[1] * l;
            length += l;
            k += 1;
        }
        moment -= fx * cy / length;
        size += (fx * cy / length).abs();
    }
    (moment, size)
}

#[test]
fn the_centre_virial_is_the_moment_of_each_filaments_net_pair_force_about_its_centre_height() {
    // Only pair forces (no walls): a filament's net force is its pairs', and the pairs' moments
    // between the centres add up to −Σ_f F_f,x c_f,y. Once with the repulsion (and friction)
    // alone, once with the lubrication alone: each lands in its own part.
    let dt = 1e-3;
    for seed in 20..23 {
        let fs = random_suspension(seed, 120, dt);
        for (lubrication, repulsion, friction) in [(false, true, 0.5), (true, false, 0.0)] {
            let mut p = InteractionParams::paper(D, 16.0, 1.0, BOX);
            p.walls = false;
            p.lubrication = lubrication;
            p.friction = friction;
            if !repulsion {
                p.repulsion = None;
            }
            let mut it = Interactions::new(p).unwrap();
            it.search(&fs, dt);
            let mut forces = vec![[0.0; 3]; fs.len() * 17];
            let report = it.forces(&fs, &mut forces);
            let (want, size) = net_force_moment(&fs, &forces);
            let [contact, lubricated] = report.centre_virial_xy;
            let (got, other) = if repulsion {
                (contact, lubricated)
            } else {
                (lubricated, contact)
            };
            assert!(
                size > 0.0 && want.abs() > 1e-6 * size,
                "seed {seed}: nothing to test"
            );
            assert_eq!(
                other, 0.0,
                "seed {seed}: the part switched off has a moment"
            );
            // Round-off: the same products summed in another order, O(100) terms.
            assert!(
                (got - want).abs() < 1e-12 * size,
                "seed {seed} (lubrication {lubrication}): {got} against {want} of {size:e}"
            );
        }
    }
}
