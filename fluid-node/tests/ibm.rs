//! Identities of the immersed-boundary transfer.

mod common;

use common::{random_velocity, rng};
use fluid_node::ibm::kernel::{roma, WallStencil};
use fluid_node::ibm::{
    force_moment_xy, interpolate, spread, validate_markers, wall_absorbed_force,
};
use fluid_node::{Component, FluidError, Grid, Velocity};
use rand::Rng;

fn grid() -> Grid {
    Grid::new([12, 10, 8], [1.2, 1.0, 0.8]).unwrap()
}

fn random_markers(
    g: &Grid,
    n: usize,
    seed: u64,
    y_range: (f64, f64),
) -> (Vec<[f64; 3]>, Vec<f64>, Vec<[f64; 3]>) {
    let mut r = rng(seed);
    let x = (0..n)
        .map(|_| {
            [
                r.gen_range(-g.lx..2.0 * g.lx),
                r.gen_range(y_range.0..y_range.1),
                r.gen_range(0.0..g.lz),
            ]
        })
        .collect();
    let w = (0..n).map(|_| r.gen_range(0.1..1.0)).collect();
    let f = (0..n)
        .map(|_| {
            [
                r.gen_range(-1.0..1.0),
                r.gen_range(-1.0..1.0),
                r.gen_range(-1.0..1.0),
            ]
        })
        .collect();
    (x, w, f)
}

#[test]
fn kernel_has_unit_sum_and_zero_first_moment() {
    let mut r = rng(3);
    for _ in 0..1000 {
        let s: f64 = r.gen_range(-5.0..5.0);
        let c = s.round();
        let (mut m0, mut m1) = (0.0, 0.0);
        for i in -3..=3 {
            let d = s - (c + i as f64);
            m0 += roma(d);
            m1 += d * roma(d);
        }
        // Sums of three O(1) terms with a square root each: a few ulps.
        assert!((m0 - 1.0).abs() < 1e-15, "Σφ = {m0} at s = {s}");
        assert!(m1.abs() < 1e-15, "Σ rφ = {m1} at s = {s}");
    }
}

#[test]
fn linear_fields_are_interpolated_exactly_away_from_walls_and_seams() {
    let g = grid();
    let coef = |c: Component| [0.3 + c.index() as f64, -1.0, 2.0, 0.5 * c.index() as f64];
    let mut u = Velocity::zeros(&g);
    u.set_from(&g, |c, x| {
        let a = coef(c);
        a[0] + a[1] * x[0] + a[2] * x[1] + a[3] * x[2]
    });
    let mut r = rng(7);
    let (dx, dy, dz) = (g.dx(), g.dy(), g.dz());
    let x: Vec<[f64; 3]> = (0..500)
        .map(|_| {
            [
                r.gen_range(2.0 * dx..g.lx - 2.0 * dx),
                r.gen_range(2.0 * dy..g.ly - 2.0 * dy),
                r.gen_range(2.0 * dz..g.lz - 2.0 * dz),
            ]
        })
        .collect();
    let mut out = vec![[0.0; 3]; x.len()];
    interpolate(&g, WallStencil::Renormalised, &u, &x, &mut out);
    for (xm, o) in x.iter().zip(&out) {
        for c in Component::ALL {
            let a = coef(c);
            let want = a[0] + a[1] * xm[0] + a[2] * xm[1] + a[3] * xm[2];
            assert!(
                (o[c.index()] - want).abs() < 1e-13,
                "{c} at {xm:?}: {} vs {want}",
                o[c.index()]
            );
        }
    }
}

#[test]
fn spreading_conserves_force_up_to_the_walls() {
    let g = grid();
    // Markers everywhere, including within a kernel width of both walls and across the seams.
    let (x, w, f) = random_markers(&g, 400, 5, (0.0, g.ly));
    validate_markers(&g, &x, &w).unwrap();
    for wall in [WallStencil::Renormalised, WallStencil::Image] {
        conserved(&g, wall, &x, &w, &f);
    }
}

fn conserved(g: &Grid, wall: WallStencil, x: &[[f64; 3]], w: &[f64], f: &[[f64; 3]]) {
    let mut field = Velocity::zeros(g);
    spread(g, wall, x, w, f, &mut field);
    let dv = g.cell_volume();
    for c in Component::ALL {
        let total: f64 = field.component(c).data.iter().sum::<f64>() * dv;
        let want: f64 = f.iter().zip(w).map(|(f, w)| f[c.index()] * w).sum();
        // 400 markers × 27 points of O(1) terms: round-off ~ 1e4 ulps of the O(100) total at most.
        assert!(
            (total - want).abs() < 1e-12 * want.abs().max(1.0) * 100.0,
            "{wall:?}, {c}: {total} vs {want}"
        );
    }
    // The share of v on the wall faces is the part the walls take; the rest enters the fluid.
    let absorbed = wall_absorbed_force(g, &field.v);
    assert!(
        absorbed[0] != 0.0 && absorbed[1] != 0.0,
        "some markers touch each wall"
    );
}

#[test]
fn interpolation_and_spreading_are_adjoint() {
    let g = grid();
    let cases = [(1, (0.0, 1.0)), (2, (0.0, 0.15)), (3, (0.85, 1.0))];
    for ((seed, y_range), wall) in cases
        .into_iter()
        .flat_map(|c| [(c, WallStencil::Renormalised), (c, WallStencil::Image)])
    {
        let (x, w, f) = random_markers(&g, 300, seed, y_range);
        let u = random_velocity(&g, seed + 10);
        let mut iu = vec![[0.0; 3]; x.len()];
        interpolate(&g, wall, &u, &x, &mut iu);
        let lhs: f64 = iu
            .iter()
            .zip(&f)
            .zip(&w)
            .map(|((a, b), w)| w * (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]))
            .sum();
        let mut sf = Velocity::zeros(&g);
        spread(&g, wall, &x, &w, &f, &mut sf);
        let rhs: f64 = Component::ALL
            .iter()
            .map(|&c| {
                let (a, b) = (&u.component(c).data, &sf.component(c).data);
                a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>()
            })
            .sum::<f64>()
            * g.cell_volume();
        // Same weights on both sides; only the summation order differs.
        assert!(
            (lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0),
            "{wall:?}: ⟨Iu,F⟩ = {lhs}, ⟨u,SF⟩ = {rhs}"
        );
    }
}

/// Markers within 1.5 cells of either wall (x and z anywhere, the wall itself included).
fn near_the_walls(g: &Grid, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = rng(seed);
    let band = 1.5 * g.dy();
    let mut x: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let d = r.gen_range(0.0..band);
            let y = if k % 2 == 0 { d } else { g.ly - d };
            [r.gen_range(0.0..g.lx), y, r.gen_range(0.0..g.lz)]
        })
        .collect();
    x.extend([[0.3, 0.0, 0.2], [0.7, g.ly, 0.5]]);
    x
}

#[test]
fn the_image_stencil_interpolates_a_wall_normal_velocity_that_vanishes_on_the_wall_exactly() {
    let g = grid();
    // v = α y near the bottom wall and β (ly − y) near the top, any x and z: the odd images
    // extend each line past its wall as the same line, which the kernel reproduces (its zero
    // first moment), so the interpolated v is the line to round-off, 0 on the walls.
    let (alpha, beta) = (0.8, -1.3);
    let line = |y: f64| {
        if y < 0.5 * g.ly {
            alpha * y
        } else {
            beta * (g.ly - y)
        }
    };
    let mut u = Velocity::zeros(&g);
    u.set_from(&g, |c, x| if c == Component::V { line(x[1]) } else { 0.0 });
    let x = near_the_walls(&g, 400, 21);
    let mut out = vec![[0.0; 3]; x.len()];
    interpolate(&g, WallStencil::Image, &u, &x, &mut out);
    for (xm, o) in x.iter().zip(&out) {
        // Three O(0.1) terms: a few ulps.
        assert!(
            (o[1] - line(xm[1])).abs() < 1e-15,
            "v at {xm:?}: {} against {}",
            o[1],
            line(xm[1])
        );
    }
    // The renormalised stencil does not: on the wall it reads a fifth of the face inside.
    let mut renorm = vec![[0.0; 3]; x.len()];
    interpolate(&g, WallStencil::Renormalised, &u, &x, &mut renorm);
    let on_wall = renorm[x.len() - 2][1];
    let want = 0.2 * alpha * g.dy();
    assert!(
        (on_wall - want).abs() < 1e-15,
        "renormalised v on the bottom wall: {on_wall} against {want}"
    );
}

#[test]
fn the_image_stencil_gives_no_wall_normal_velocity_on_a_wall_for_any_field() {
    let g = grid();
    // A random field with v = 0 on the wall faces (the solver's boundary condition).
    let u = random_velocity(&g, 31);
    let mut r = rng(32);
    let x: Vec<[f64; 3]> = (0..200)
        .map(|k| {
            [
                r.gen_range(0.0..g.lx),
                if k % 2 == 0 { 0.0 } else { g.ly },
                r.gen_range(0.0..g.lz),
            ]
        })
        .collect();
    let mut out = vec![[0.0; 3]; x.len()];
    interpolate(&g, WallStencil::Image, &u, &x, &mut out);
    for (xm, o) in x.iter().zip(&out) {
        // The image's weight cancels the face inside exactly: 0, not round-off.
        assert_eq!(o[1], 0.0, "v on the wall at {xm:?}");
    }
    // u and w are the renormalised stencil's in both.
    let mut renorm = vec![[0.0; 3]; x.len()];
    interpolate(&g, WallStencil::Renormalised, &u, &x, &mut renorm);
    for (a, b) in out.iter().zip(&renorm) {
        assert_eq!([a[0], a[2]], [b[0], b[2]]);
    }
    assert!(
        renorm.iter().any(|o| o[1].abs() > 1e-3),
        "the renormalised stencil reads v inside"
    );
}

#[test]
fn with_the_image_stencil_the_walls_take_what_is_spread_beyond_them() {
    let g = grid();
    // A unit wall-normal force at one marker within half a cell of a wall, at s = frac from
    // it: the face inside gets φ(1 − s) − φ(1 + s) (the beyond point's weight φ(1 + s) as its
    // odd image), the wall face φ(s) + 2 φ(1 + s) (what the fluid does not get), the face two
    // in nothing; the three sum to one.
    let (dy, ny, dv) = (g.dy(), g.ny, g.cell_volume());
    for frac in [0.0, 0.1, 0.3, 0.49] {
        let want = [
            roma(frac) + 2.0 * roma(1.0 + frac),
            roma(1.0 - frac) - roma(1.0 + frac),
            0.0,
        ];
        // Bottom (faces 0, 1, 2) and top (faces ny, ny − 1, ny − 2), the force towards it.
        for (y, faces, sign) in [
            (frac * dy, [0, 1, 2], 1.0),
            (g.ly - frac * dy, [ny, ny - 1, ny - 2], -1.0),
        ] {
            let mut f = Velocity::zeros(&g);
            spread(
                &g,
                WallStencil::Image,
                &[[0.5, y, 0.4]],
                &[1.0],
                &[[0.0, sign, 0.0]],
                &mut f,
            );
            for (k, j) in faces.into_iter().enumerate() {
                let got = sign * f.v.plane_slice(j).iter().sum::<f64>() * dv;
                assert!(
                    (got - want[k]).abs() < 1e-14,
                    "y = {y}: face {j}: {got} against {}",
                    want[k]
                );
            }
            let absorbed = wall_absorbed_force(&g, &f.v);
            let taken = if sign > 0.0 { absorbed[0] } else { absorbed[1] };
            assert!(
                (sign * taken - want[0]).abs() < 1e-14,
                "the wall takes {taken}"
            );
        }
    }
}

#[test]
fn markers_across_the_periodic_seam_behave_like_interior_ones() {
    let g = grid();
    let (dx, dz) = (g.dx(), g.dz());
    // A marker straddling both seams, and its copy shifted by (5, 3) cells into the interior.
    let seam = [0.3 * dx, 0.41, g.lz - 0.2 * dz];
    let inner = [seam[0] + 5.0 * dx, seam[1], seam[2] - 3.0 * dz];
    let force = [[0.7, -0.2, 0.4]];
    let spread_one = |x: [f64; 3]| {
        let mut f = Velocity::zeros(&g);
        spread(&g, WallStencil::Renormalised, &[x], &[1.0], &force, &mut f);
        f
    };
    let (fs, fi) = (spread_one(seam), spread_one(inner));
    // The two markers' fractional offsets agree to a few ulps of their cell coordinates (≤ 8):
    // the spread values agree to ~1e-14 relative; 1e-13 of the largest value leaves margin.
    let scale = Component::ALL
        .iter()
        .map(|&c| fs.component(c).max_abs())
        .fold(0.0, f64::max);
    for c in Component::ALL {
        for j in 0..fs.component(c).planes {
            for k in 0..g.nz {
                for i in 0..g.nx {
                    let a = fs.component(c).data[g.index(i, j, k)];
                    let b = fi.component(c).data[g.index((i + 5) % g.nx, j, (k + g.nz - 3) % g.nz)];
                    assert!(
                        (a - b).abs() < 1e-13 * scale,
                        "{c} at ({i},{j},{k}): {a} vs {b}"
                    );
                }
            }
        }
    }
    // Interpolating a periodic field: the same at X, X + Lx and X - Lz.
    let mut u = Velocity::zeros(&g);
    u.set_from(&g, |c, x| {
        (2.0 * std::f64::consts::PI * (x[0] / g.lx + x[2] / g.lz) + c.index() as f64).sin() * x[1]
    });
    let xs = [seam, [seam[0] + g.lx, seam[1], seam[2] - g.lz]];
    let mut out = [[0.0; 3]; 2];
    interpolate(&g, WallStencil::Renormalised, &u, &xs, &mut out);
    for c in 0..3 {
        assert!(
            (out[0][c] - out[1][c]).abs() < 1e-13,
            "{:?} vs {:?}",
            out[0],
            out[1]
        );
    }
}

#[test]
fn bad_markers_are_refused_with_the_value() {
    let g = grid();
    let ok = [[0.1, 0.5, 0.1]];
    assert_eq!(
        validate_markers(&g, &[[0.1, -0.01, 0.1]], &[1.0]),
        Err(FluidError::MarkerOutsideDomain {
            marker: 0,
            y: -0.01,
            ly: 1.0
        })
    );
    assert!(matches!(
        validate_markers(&g, &[[f64::NAN, 0.5, 0.1]], &[1.0]),
        Err(FluidError::NonFiniteMarker { marker: 0, .. })
    ));
    assert_eq!(
        validate_markers(&g, &ok, &[-1.0]),
        Err(FluidError::InvalidMarkerWeight {
            marker: 0,
            value: -1.0
        })
    );
    assert!(matches!(
        validate_markers(&g, &ok, &[]),
        Err(FluidError::LengthMismatch {
            got: 0,
            expected: 1,
            ..
        })
    ));
    // The walls themselves and a zero weight are allowed; just beyond the top, an infinite
    // weight or a non-finite z are not, and the offending marker is the one named.
    let walls = [[0.1, 0.0, 0.1], [0.1, 1.0, 0.1], [0.1, 0.5, 0.1]];
    assert_eq!(validate_markers(&g, &walls, &[1.0, 1.0, 0.0]), Ok(()));
    assert_eq!(
        validate_markers(&g, &[[0.1, 0.5, 0.1], [0.1, 1.0 + 1e-12, 0.1]], &[1.0, 1.0]),
        Err(FluidError::MarkerOutsideDomain {
            marker: 1,
            y: 1.0 + 1e-12,
            ly: 1.0
        })
    );
    assert!(matches!(
        validate_markers(&g, &walls, &[1.0, f64::INFINITY, 1.0]),
        Err(FluidError::InvalidMarkerWeight { marker: 1, .. })
    ));
    assert!(matches!(
        validate_markers(
            &g,
            &[[0.1, 0.5, 0.1], [0.1, 0.5, f64::INFINITY]],
            &[1.0, 1.0]
        ),
        Err(FluidError::NonFiniteMarker { marker: 1, .. })
    ));
    let msg = FluidError::MarkerOutsideDomain {
        marker: 3,
        y: 1.5,
        ly: 1.0,
    }
    .to_string();
    assert!(msg.contains("marker 3") && msg.contains("1.5"), "{msg}");
}

/// Roma, Peskin & Berger (1999) eq. 22, written out here from the paper.
fn roma_by_hand(r: f64) -> f64 {
    let a = r.abs();
    if a <= 0.5 {
        (1.0 + (1.0 - 3.0 * r * r).sqrt()) / 3.0
    } else if a <= 1.5 {
        (5.0 - 3.0 * a - (1.0 - 3.0 * (1.0 - a) * (1.0 - a)).max(0.0).sqrt()) / 6.0
    } else {
        0.0
    }
}

#[test]
fn the_kernel_has_the_values_and_the_second_moment_of_roma_et_al() {
    // Values at the nodes of the formula, and the third condition that fixes the three-point
    // kernel, Σ_i φ(s − i)² = 1/2 for every s.
    for (r, want) in [
        (0.0, 2.0 / 3.0),
        (0.5, 0.5),
        (1.0, 1.0 / 6.0),
        (1.5, 0.0),
        (2.0, 0.0),
    ] {
        for r in [r, -r] {
            assert!((roma(r) - want).abs() < 1e-15, "φ({r}) = {}", roma(r));
        }
    }
    let mut rand = rng(11);
    for _ in 0..1000 {
        let s: f64 = rand.gen_range(-5.0..5.0);
        let c = s.round();
        let m2: f64 = (-3..=3).map(|i| roma(s - (c + i as f64)).powi(2)).sum();
        assert!((m2 - 0.5).abs() < 1e-15, "Σφ² = {m2} at s = {s}");
        assert!((roma(s - c) - roma_by_hand(s - c)).abs() < 1e-15);
    }
}

#[test]
fn each_grid_point_gets_the_product_of_roma_weights_renormalised_at_the_walls() {
    // One marker at a time, weight ΔV and force F = (1, 2, 3): every stored point p of each
    // component c must receive F_c φ(r_x) φ̂(r_y) φ(r_z), r = (X − p)/h, with r_x, r_z the
    // nearest periodic image and φ̂ the y-weights over the points inside the walls (wall faces of
    // v included) divided by their sum (KernelGrid::wall). Interpolation reads the same weights.
    // Also on a grid four cells wide in x and z, where a stencil across the seam, [3, 0, 1], has
    // its last index two below its first.
    for g in [grid(), Grid::new([4, 10, 4], [0.4, 1.0, 0.4]).unwrap()] {
        weights_by_hand(&g);
    }
}

fn weights_by_hand(g: &Grid) {
    let g = *g;
    let h = [g.dx(), g.dy(), g.dz()];
    let len = [g.lx, g.ly, g.lz];
    let force = [1.0, 2.0, 3.0];
    let mut rand = rng(21);
    let mut xs: Vec<[f64; 3]> = (0..40)
        .map(|_| {
            [
                rand.gen_range(-g.lx..2.0 * g.lx),
                rand.gen_range(0.0..g.ly),
                rand.gen_range(0.0..g.lz),
            ]
        })
        .collect();
    // At and next to each wall, and on a seam.
    for y in [
        0.0,
        0.3 * h[1],
        0.5 * h[1],
        1.2 * h[1],
        g.ly - 0.7 * h[1],
        g.ly,
    ] {
        xs.push([0.05 * h[0], y, g.lz - 0.3 * h[2]]);
    }
    let u = random_velocity(&g, 33);
    for x in xs {
        let mut f = Velocity::zeros(&g);
        spread(
            &g,
            WallStencil::Renormalised,
            &[x],
            &[g.cell_volume()],
            &[force],
            &mut f,
        );
        let mut iu = [[0.0; 3]];
        interpolate(&g, WallStencil::Renormalised, &u, &[x], &mut iu);
        let mut absorbed_by_hand = [0.0; 2];
        for c in Component::ALL {
            let field = f.component(c);
            let planes = field.planes;
            let periodic = |axis: usize, p: f64| {
                let r = (x[axis] - p) / h[axis];
                let n = len[axis] / h[axis];
                roma_by_hand(r - n * (r / n).round())
            };
            let y_of = |j: usize| c.position(&g, 0, j, 0)[1];
            let y_sum: f64 = (0..planes)
                .map(|j| roma_by_hand((x[1] - y_of(j)) / h[1]))
                .sum();
            let mut interpolated = 0.0;
            for j in 0..planes {
                let wy = roma_by_hand((x[1] - y_of(j)) / h[1]) / y_sum;
                for k in 0..g.nz {
                    for i in 0..g.nx {
                        let p = c.position(&g, i, j, k);
                        let w = periodic(0, p[0]) * wy * periodic(2, p[2]);
                        let got = field.data[g.index(i, j, k)];
                        let want = force[c.index()] * w;
                        assert!(
                            (got - want).abs() < 1e-14,
                            "{c} at ({i}, {j}, {k}) from a marker at {x:?}: {got}, by hand {want}"
                        );
                        interpolated += w * u.component(c).data[g.index(i, j, k)];
                    }
                }
                if c == Component::V && (j == 0 || j == planes - 1) {
                    let side = usize::from(j != 0);
                    absorbed_by_hand[side] = force[1] * wy * g.cell_volume();
                }
            }
            let got = iu[0][c.index()];
            assert!(
                (got - interpolated).abs() < 1e-13,
                "{c} interpolated at {x:?}: {got}, by hand {interpolated}"
            );
        }
        let absorbed = wall_absorbed_force(&g, &f.v);
        for side in 0..2 {
            assert!(
                (absorbed[side] - absorbed_by_hand[side]).abs() < 1e-15,
                "wall {side}, marker at {x:?}: {absorbed:?}, by hand {absorbed_by_hand:?}"
            );
        }
    }
}

#[test]
fn spreading_gives_the_same_bits_on_any_number_of_threads() {
    // Enough markers for the slabs (above the parallel threshold), over the whole channel:
    // against both walls, across the periodic seams, and clustered in one half so that the
    // slabs are uneven.
    let g = Grid::new([16, 24, 12], [1.6, 2.4, 1.2]).unwrap();
    let (mut x, w, f) = random_markers(&g, 6000, 11, (0.0, g.ly));
    for p in x.iter_mut().step_by(3) {
        p[1] *= 0.3;
    }
    x[0][1] = 0.0;
    x[1][1] = g.ly;
    // And half of them again in the top cell row: slabs that end at the top wall.
    let mut top = x.clone();
    for p in top.iter_mut().step_by(2) {
        p[1] = g.ly - 0.9 * g.dy() * (p[1] / g.ly);
    }
    for x in [x, top] {
        for wall in [WallStencil::Renormalised, WallStencil::Image] {
            same_bits_on_any_thread_count(&g, wall, &x, &w, &f);
        }
    }
}

fn same_bits_on_any_thread_count(
    g: &Grid,
    wall: WallStencil,
    x: &[[f64; 3]],
    w: &[f64],
    f: &[[f64; 3]],
) {
    let g = *g;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut out = Velocity::zeros(&g);
        pool.install(|| spread(&g, wall, x, w, f, &mut out));
        out
    };
    let one = run(1);
    let bits = |v: &Velocity| {
        [&v.u.data, &v.v.data, &v.w.data].map(|d| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
    };
    assert!(one.u.data.iter().any(|v| *v != 0.0));
    for threads in [2, 3, 4, 7, 24, 40] {
        assert!(
            bits(&run(threads)) == bits(&one),
            "{wall:?}: {threads} threads differ from one"
        );
    }
}

#[test]
fn the_spread_x_force_keeps_the_markers_moment_about_the_middle_except_within_a_cell_of_a_wall() {
    let g = grid();
    let volume = g.lx * g.ly * g.lz;
    let middle = 0.5 * g.ly;
    // Away from the walls (more than a cell: the stencil of u, at cell centres in y, reaches
    // past a wall only within Δy of it), the kernel's first moment makes the grid's moment the
    // markers', −(1/V) Σ w F_x (Y − l_y/2), whatever the markers and the wall stencil.
    let dy = g.dy();
    let (x, w, f) = random_markers(&g, 300, 41, (dy * 1.001, g.ly - dy * 1.001));
    let want: f64 = -x
        .iter()
        .zip(&w)
        .zip(&f)
        .map(|((x, w), f)| w * f[0] * (x[1] - middle))
        .sum::<f64>()
        / volume;
    let size: f64 = x
        .iter()
        .zip(&w)
        .zip(&f)
        .map(|((x, w), f)| (w * f[0] * (x[1] - middle)).abs())
        .sum::<f64>()
        / volume;
    for wall in [WallStencil::Renormalised, WallStencil::Image] {
        let mut field = Velocity::zeros(&g);
        spread(&g, wall, &x, &w, &f, &mut field);
        let got = force_moment_xy(&g, &field);
        // 300 markers × 27 points: round-off of 1e4 ulps of the sum of magnitudes at most.
        assert!(
            (got - want).abs() < 1e-12 * size,
            "{wall:?}: {got} against {want}"
        );
    }
    // One marker a quarter cell above the bottom wall: u's stencil drops the centre below the
    // wall and renormalises, so the force acts at the centroid of the two centres inside,
    // weighted by Roma's φ (by hand), above the marker.
    let y = 0.25 * dy;
    let r = y / dy - 0.5; // from the nearest centre, y_0 = Δy/2
    let (w0, w1) = (roma_by_hand(r), roma_by_hand(1.0 - r));
    let centroid = (w0 * 0.5 * dy + w1 * 1.5 * dy) / (w0 + w1);
    assert!(centroid > y);
    let (fx, weight) = (0.7, 0.3);
    let mut field = Velocity::zeros(&g);
    spread(
        &g,
        WallStencil::Renormalised,
        &[[0.55, y, 0.45]],
        &[weight],
        &[[fx, 0.0, 0.0]],
        &mut field,
    );
    let got = force_moment_xy(&g, &field);
    let want = -weight * fx * (centroid - middle) / volume;
    assert!(
        (got - want).abs() < 1e-14 * want.abs(),
        "{got} against {want} (the marker's own moment: {})",
        -weight * fx * (y - middle) / volume
    );
}
