//! The fluid's fields for viewing ([`interfaces::snapshot`]): the staggered velocity and force
//! density averaged to cell centres, the pressure, and the vorticity, as cell values of a VTK
//! image (x fastest, then y, then z; the grid stores x, then z, then y).
//!
//! Each staggered component is the mean of its two faces around a centre (exact for a field
//! linear in that direction, second order otherwise). The vorticity is ∇ × u of the centred
//! velocity by central differences: periodic in x and z; in y, second-order one-sided at the
//! first and last centres (exact for a quadratic profile), so that the wall cells keep the order.

use crate::field::{Field, Velocity};
use crate::grid::Grid;
use interfaces::snapshot::{Array, Mesh, Snapshot};

/// The VTK index of cell (i, j, k).
fn vtk(g: &Grid, i: usize, j: usize, k: usize) -> usize {
    (k * g.ny + j) * g.nx + i
}

/// The grid's storage index of point (i, j, k) (`crate::grid`).
fn stored(g: &Grid, i: usize, j: usize, k: usize) -> usize {
    (j * g.nz + k) * g.nx + i
}

/// The velocity (or any staggered vector field) at cell centres, in VTK order.
pub fn centred(g: &Grid, v: &Velocity) -> Vec<[f64; 3]> {
    let mut out = vec![[0.0; 3]; g.nx * g.ny * g.nz];
    for k in 0..g.nz {
        for j in 0..g.ny {
            for i in 0..g.nx {
                let ip = (i + 1) % g.nx;
                let kp = (k + 1) % g.nz;
                out[vtk(g, i, j, k)] = [
                    0.5 * (v.u.data[stored(g, i, j, k)] + v.u.data[stored(g, ip, j, k)]),
                    0.5 * (v.v.data[stored(g, i, j, k)] + v.v.data[stored(g, i, j + 1, k)]),
                    0.5 * (v.w.data[stored(g, i, j, k)] + v.w.data[stored(g, i, j, kp)]),
                ];
            }
        }
    }
    out
}

/// A cell-centred scalar (the pressure) in VTK order.
pub fn centred_scalar(g: &Grid, p: &Field) -> Vec<f64> {
    let mut out = vec![0.0; g.nx * g.ny * g.nz];
    for k in 0..g.nz {
        for j in 0..g.ny {
            for i in 0..g.nx {
                out[vtk(g, i, j, k)] = p.data[stored(g, i, j, k)];
            }
        }
    }
    out
}

/// ∇ × u of a cell-centred velocity in VTK order.
pub fn vorticity(g: &Grid, u: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let (dx, dy, dz) = (g.dx(), g.dy(), g.dz());
    let mut out = vec![[0.0; 3]; u.len()];
    for k in 0..g.nz {
        for j in 0..g.ny {
            for i in 0..g.nx {
                let at = |i: usize, j: usize, k: usize| u[vtk(g, i, j, k)];
                let (im, ip) = ((i + g.nx - 1) % g.nx, (i + 1) % g.nx);
                let (km, kp) = ((k + g.nz - 1) % g.nz, (k + 1) % g.nz);
                let ddx = |c: usize| (at(ip, j, k)[c] - at(im, j, k)[c]) / (2.0 * dx);
                let ddz = |c: usize| (at(i, j, kp)[c] - at(i, j, km)[c]) / (2.0 * dz);
                let ddy = |c: usize| {
                    if j == 0 {
                        (-3.0 * at(i, 0, k)[c] + 4.0 * at(i, 1, k)[c] - at(i, 2, k)[c]) / (2.0 * dy)
                    } else if j == g.ny - 1 {
                        (3.0 * at(i, j, k)[c] - 4.0 * at(i, j - 1, k)[c] + at(i, j - 2, k)[c])
                            / (2.0 * dy)
                    } else {
                        (at(i, j + 1, k)[c] - at(i, j - 1, k)[c]) / (2.0 * dy)
                    }
                };
                out[vtk(g, i, j, k)] = [ddy(2) - ddz(1), ddz(0) - ddx(2), ddx(1) - ddy(0)];
            }
        }
    }
    out
}

/// The fluid's snapshot: `velocity`, `pressure`, `vorticity`, `force_density` (the force
/// spread in the last step, per unit volume), cell values on the grid from the origin.
pub fn snapshot(
    g: &Grid,
    velocity: &Velocity,
    pressure: &Field,
    force: &Velocity,
    step: u64,
    time: f64,
) -> Snapshot {
    let u = centred(g, velocity);
    let w = vorticity(g, &u);
    let flat = |v: Vec<[f64; 3]>| v.into_iter().flatten().collect::<Vec<f64>>();
    Snapshot {
        node: "fluid".into(),
        step,
        time,
        mesh: Mesh::Image {
            cells: [g.nx, g.ny, g.nz],
            spacing: [g.dx(), g.dy(), g.dz()],
            origin: [0.0; 3],
        },
        arrays: vec![
            Array {
                name: "velocity".into(),
                components: 3,
                values: flat(u),
            },
            Array {
                name: "pressure".into(),
                components: 1,
                values: centred_scalar(g, pressure),
            },
            Array {
                name: "vorticity".into(),
                components: 3,
                values: flat(w),
            },
            Array {
                name: "force_density".into(),
                components: 3,
                values: flat(centred(g, force)),
            },
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A staggered field sampled from `f` at each component's own points.
    fn sampled(g: &Grid, f: impl Fn([f64; 3]) -> [f64; 3]) -> Velocity {
        let mut v = Velocity::zeros(g);
        for (c, field) in [&mut v.u, &mut v.v, &mut v.w].into_iter().enumerate() {
            let planes = field.planes;
            for j in 0..planes {
                for k in 0..g.nz {
                    for i in 0..g.nx {
                        let face = |a: usize| if a == c { 0.0 } else { 0.5 };
                        let x = [
                            (i as f64 + face(0)) * g.dx(),
                            (j as f64 + face(1)) * g.dy(),
                            (k as f64 + face(2)) * g.dz(),
                        ];
                        field.data[(j * g.nz + k) * g.nx + i] = f(x)[c];
                    }
                }
            }
        }
        v
    }

    fn centre(g: &Grid, i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            (i as f64 + 0.5) * g.dx(),
            (j as f64 + 0.5) * g.dy(),
            (k as f64 + 0.5) * g.dz(),
        ]
    }

    #[test]
    fn couette_flow_is_exact_at_the_centres_and_its_vorticity_is_minus_the_shear_rate() {
        let g = Grid::new([8, 6, 4], [2.0, 3.0, 1.0]).unwrap();
        let (rate, ly) = (0.7, 3.0);
        let v = sampled(&g, |x| [rate * (x[1] - 0.5 * ly), 0.0, 0.25]);
        let u = centred(&g, &v);
        let w = vorticity(&g, &u);
        for k in 0..g.nz {
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let x = centre(&g, i, j, k);
                    let n = vtk(&g, i, j, k);
                    assert!((u[n][0] - rate * (x[1] - 0.5 * ly)).abs() < 1e-14);
                    assert_eq!([u[n][1], u[n][2]], [0.0, 0.25]);
                    for (c, want) in [0.0, 0.0, -rate].into_iter().enumerate() {
                        assert!((w[n][c] - want).abs() < 1e-13, "{i} {j} {k}: {:?}", w[n]);
                    }
                }
            }
        }
    }

    /// The largest error of the centred velocity and of the vorticity against the exact
    /// ones, for a field with every component varying in every direction.
    fn errors(n: usize) -> (f64, f64) {
        let (lx, ly, lz) = (2.0, 1.0, 1.0);
        let g = Grid::new([2 * n, n, n], [lx, ly, lz]).unwrap();
        let (a, b) = (2.0 * PI / lx, 2.0 * PI / lz);
        let f = |x: [f64; 3]| {
            [
                (a * x[0]).sin() * x[1] * x[1] * (b * x[2]).cos(),
                (a * x[0]).cos() * (b * x[2]).sin() * x[1],
                (b * x[2]).sin() * (1.0 - x[1]) * (a * x[0]).cos(),
            ]
        };
        // ∇ × f by hand.
        let curl = |x: [f64; 3]| {
            let (sx, cx, sz, cz) = (
                (a * x[0]).sin(),
                (a * x[0]).cos(),
                (b * x[2]).sin(),
                (b * x[2]).cos(),
            );
            let y = x[1];
            [
                -sz * cx - cx * b * cz * y,
                sx * y * y * (-b * sz) + a * sx * sz * (1.0 - y),
                -a * sx * sz * y - sx * 2.0 * y * cz,
            ]
        };
        let v = sampled(&g, f);
        let u = centred(&g, &v);
        let w = vorticity(&g, &u);
        let (mut eu, mut ew) = (0.0_f64, 0.0_f64);
        for k in 0..g.nz {
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let x = centre(&g, i, j, k);
                    let nn = vtk(&g, i, j, k);
                    for c in 0..3 {
                        eu = eu.max((u[nn][c] - f(x)[c]).abs());
                        ew = ew.max((w[nn][c] - curl(x)[c]).abs());
                    }
                }
            }
        }
        (eu, ew)
    }

    #[test]
    fn the_centred_velocity_and_the_vorticity_converge_at_second_order() {
        let (u1, w1) = errors(16);
        let (u2, w2) = errors(32);
        // Second order: a halved spacing divides the error by 4 (3.5 … 4.5 at these sizes).
        for (name, e1, e2) in [("velocity", u1, u2), ("vorticity", w1, w2)] {
            let ratio = e1 / e2;
            assert!(
                (3.5..4.5).contains(&ratio),
                "{name}: {e1:.3e} → {e2:.3e}, ratio {ratio:.2}"
            );
        }
    }

    #[test]
    fn the_snapshot_holds_the_fields_on_the_grid_in_vtk_order() {
        let g = Grid::new([4, 5, 6], [1.0, 2.0, 3.0]).unwrap();
        let v = sampled(&g, |x| [x[1], 0.0, 0.0]);
        let mut p = Field::centred(&g);
        for (n, value) in p.data.iter_mut().enumerate() {
            *value = n as f64;
        }
        let force = sampled(&g, |x| [0.0, 0.0, x[0] + 10.0 * x[2]]);
        let s = snapshot(&g, &v, &p, &force, 12, 0.5);
        assert_eq!(s.validate(), Ok(()));
        assert_eq!(
            s.mesh,
            Mesh::Image {
                cells: [4, 5, 6],
                spacing: [0.25, 0.4, 0.5],
                origin: [0.0; 3]
            }
        );
        // Cell (1, 2, 3): VTK index (3·5 + 2)·4 + 1 = 69, stored (2·6 + 3)·4 + 1 = 61.
        assert_eq!(s.array("pressure").unwrap().values[69], 61.0);
        let u = &s.array("velocity").unwrap().values;
        assert!((u[3 * 69] - 2.5 * 0.4).abs() < 1e-15);
        // w is linear in z across the cell: its centre value, x + 10 z at (1.5 dx, 3.5 dz).
        let f = &s.array("force_density").unwrap().values;
        assert!((f[3 * 69 + 2] - (1.5 * 0.25 + 10.0 * 3.5 * 0.5)).abs() < 1e-13);
        assert_eq!(s.array("vorticity").unwrap().components, 3);
    }
}
