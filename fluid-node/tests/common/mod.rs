//! Helpers shared by the fluid tests.
#![allow(dead_code)]

use fluid_node::{Component, Grid, Velocity};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_vec(n: usize, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n).map(|_| r.gen_range(-1.0..1.0)).collect()
}

/// A random velocity with zero wall-normal velocity on the walls.
pub fn random_velocity(grid: &Grid, seed: u64) -> Velocity {
    let mut v = Velocity::zeros(grid);
    let mut r = rng(seed);
    for c in Component::ALL {
        let f = v.component_mut(c);
        for j in c.unknown_planes(grid) {
            for x in &mut f.data[j * grid.plane()..(j + 1) * grid.plane()] {
                *x = r.gen_range(-1.0..1.0);
            }
        }
    }
    v
}

pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Root mean square of the pointwise difference over the unknowns of all components.
pub fn rms_error(grid: &Grid, a: &Velocity, exact: impl Fn(Component, [f64; 3]) -> f64) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for c in Component::ALL {
        let f = a.component(c);
        for j in c.unknown_planes(grid) {
            for k in 0..grid.nz {
                for i in 0..grid.nx {
                    let e = f.data[grid.index(i, j, k)] - exact(c, c.position(grid, i, j, k));
                    s += e * e;
                    n += 1;
                }
            }
        }
    }
    (s / n as f64).sqrt()
}

/// Largest pointwise difference over the unknowns of all components.
pub fn max_error(grid: &Grid, a: &Velocity, exact: impl Fn(Component, [f64; 3]) -> f64) -> f64 {
    let mut m = 0.0_f64;
    for c in Component::ALL {
        let f = a.component(c);
        for j in c.unknown_planes(grid) {
            for k in 0..grid.nz {
                for i in 0..grid.nx {
                    m = m.max(
                        (f.data[grid.index(i, j, k)] - exact(c, c.position(grid, i, j, k))).abs(),
                    );
                }
            }
        }
    }
    m
}

/// Observed order from errors at spacings h and h/2.
pub fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse / e_fine).log2()
}

/// One step of a fluid component: the forces `f` at the current markers, the markers `next`
/// of the next step, a granted Δt of `dt`; the bits of the velocities interpolated at `next`
/// and of the step's diagnostics (timers apart: wall-clock seconds are not state).
pub fn step_bits<C: interfaces::lifecycle::Component>(
    c: &mut interfaces::lifecycle::Lifecycled<C>,
    k: u64,
    f: &[interfaces::ports::Vec3],
    next: &[interfaces::ports::Marker],
    dt: f64,
) -> Vec<u64> {
    use interfaces::lifecycle::{Io, PortSlice, PortSliceMut};
    use interfaces::ports::names;
    let mut v = vec![interfaces::ports::Vec3::default(); next.len()];
    let mut io = Io {
        inputs: vec![
            (names::MARKERS, PortSlice::Marker(next)),
            (names::MARKER_FORCES, PortSlice::Vec3(f)),
        ],
        outputs: vec![(names::MARKER_VELOCITIES, PortSliceMut::Vec3(&mut v))],
    };
    let r = c.do_step(k, k as f64 * dt, dt, &mut io).unwrap();
    v.iter()
        .flat_map(|v| v.v.map(f64::to_bits))
        .chain(
            r.diagnostics
                .iter()
                .filter(|(name, _)| !name.ends_with("_seconds"))
                .map(|(_, v)| v.to_bits()),
        )
        .collect()
}
