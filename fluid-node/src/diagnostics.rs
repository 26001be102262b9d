//! The fluid's diagnostics (health, wall shear, fluctuations) by rows ([`crate::rows`]): one
//! code for the serial solver and the slabs, so that both report the same bits.

use crate::field::Velocity;
use crate::grid::{Component, Grid};
use crate::operators::{divergence_row, Neighbours};
use crate::rows::{totals, Rows};
use crate::timestepper::{Fluctuations, FluidParams, Health, NonFinite, WallShear};

/// The sums, sums of squares and largest magnitude of a row, with eight independent lanes
/// (the order of the additions is fixed by the row's length alone).
fn row_stats(p: &[f64]) -> [f64; 3] {
    let (mut sum, mut sq, mut m) = ([0.0_f64; 8], [0.0_f64; 8], [0.0_f64; 8]);
    let mut chunks = p.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            sum[l] += c[l];
            sq[l] += c[l] * c[l];
            m[l] = if c[l].abs() > m[l] { c[l].abs() } else { m[l] };
        }
    }
    for (l, &x) in chunks.remainder().iter().enumerate() {
        sum[l] += x;
        sq[l] += x * x;
        m[l] = if x.abs() > m[l] { x.abs() } else { m[l] };
    }
    [
        sum.iter().sum(),
        sq.iter().sum(),
        m.iter().cloned().fold(0.0, f64::max),
    ]
}

/// What the diagnostics read: the whole grid, and the stored one with its neighbours (a slab's
/// rows with halos, or the whole grid).
pub(crate) struct Measured<'a> {
    pub rows: Rows<'a>,
    pub grid: &'a Grid,
    pub stored: &'a Grid,
    pub nb: &'a Neighbours,
    pub vel: &'a Velocity,
}

/// The first pass's sums over the grid: Σu², Σv², Σw² and the largest |u|, |v|, |w| and |D u|
/// (over the rows), and the sum of each y-plane of u (ny planes), v (ny + 1) and w (ny).
struct FirstPass {
    squares: [f64; 3],
    maxes: [f64; 4],
    planes: Vec<f64>,
}

impl Measured<'_> {
    /// One pass over the rows: per z-plane, Σ, Σ² and max of every row of u, v, w and max |D u|.
    fn first_pass(&self) -> FirstPass {
        let (g, rows, vel) = (self.grid, &self.rows, self.vel);
        let ny = g.ny;
        let n = 7 + 3 * ny + 1;
        let all = rows.gather(n, |k, out| {
            let lk = rows.local(k);
            let (head, sums) = out.split_at_mut(7);
            let mut at = 0;
            for (c, f) in [&vel.u, &vel.v, &vel.w].into_iter().enumerate() {
                let (mut sq, mut m) = (0.0, 0.0_f64);
                for j in 0..f.planes {
                    let [s, q, x] = row_stats(rows.row(f, j, k));
                    sums[at] = s;
                    at += 1;
                    sq += q;
                    m = m.max(x);
                }
                head[c] = sq;
                head[3 + c] = m;
            }
            let mut max_div = 0.0_f64;
            for j in 0..ny {
                divergence_row(self.stored, self.nb, vel, j, lk, |_, d| {
                    max_div = if d.abs() > max_div { d.abs() } else { max_div }
                });
            }
            head[6] = max_div;
        });
        let max_of = |q: usize| all.chunks_exact(n).map(|r| r[q]).fold(0.0, f64::max);
        let s = totals(&all, n);
        FirstPass {
            squares: [s[0], s[1], s[2]],
            maxes: [max_of(3), max_of(4), max_of(5), max_of(6)],
            planes: s[7..].to_vec(),
        }
    }

    pub fn health(&self, params: &FluidParams, time: f64, step: u64) -> Health {
        self.health_of(&self.first_pass(), params, time, step)
    }

    /// The health, the fluctuations and the inner velocity difference, in two passes.
    pub fn measure(
        &self,
        params: &FluidParams,
        time: f64,
        step: u64,
    ) -> (Health, Fluctuations, f64) {
        let first = self.first_pass();
        let (f, du) = self.fluctuations_of(&first);
        (self.health_of(&first, params, time, step), f, du)
    }

    fn health_of(&self, first: &FirstPass, params: &FluidParams, time: f64, step: u64) -> Health {
        let g = self.grid;
        let ny = g.ny;
        let [mu, mv, mw, max_div] = first.maxes;
        let umax = [mu, mv, mw].into_iter().fold(0.0, f64::max);
        let cfl = params.dt * (mu / g.dx() + mv / g.dy() + mw / g.dz());
        let sum_sq = first.squares.iter().sum::<f64>();
        // A NaN or an infinity anywhere makes the sum of squares non-finite.
        let non_finite = if sum_sq.is_finite() {
            None
        } else {
            Some(self.non_finite())
        };
        // Σu and Σw on the y-planes the wall stencils read: 0, 1, ny − 2, ny − 1.
        let (pu, pw) = (&first.planes[..ny], &first.planes[2 * ny + 1..]);
        let wall = |p: &[f64]| [p[0], p[1], p[ny - 2], p[ny - 1]];
        Health {
            step,
            time,
            max_divergence: max_div,
            relative_divergence: if umax > 0.0 {
                max_div * g.dx() / umax
            } else {
                max_div
            },
            cfl,
            kinetic_energy: 0.5 * g.cell_volume() * sum_sq,
            wall_shear: wall_shear(g, params, time, [&wall(pu), &wall(pw)]),
            non_finite,
        }
    }

    /// The first non-finite velocity in the serial storage order, or the largest one if the
    /// squares overflowed.
    fn non_finite(&self) -> NonFinite {
        let (rows, vel) = (&self.rows, self.vel);
        // Per rank and component: [found, j, k, i, value] of its first non-finite value and
        // [j, k, i, value] of its largest in magnitude (the first of equals), in storage order.
        let mut mine = Vec::with_capacity(27);
        for c in Component::ALL {
            let f = vel.component(c);
            let (mut first, mut best) = (None, None::<[f64; 4]>);
            for j in 0..f.planes {
                for k in rows.own() {
                    for (i, x) in rows.row(f, j, k).iter().enumerate() {
                        let at = [j as f64, k as f64, i as f64];
                        if first.is_none() && !x.is_finite() {
                            first = Some((at, *x));
                        }
                        if best.is_none_or(|b| x.abs() > b[3].abs()) {
                            best = Some([at[0], at[1], at[2], *x]);
                        }
                    }
                }
            }
            match first {
                Some((at, x)) => mine.extend([1.0, at[0], at[1], at[2], x]),
                None => mine.extend([0.0; 5]),
            }
            mine.extend(best.expect("every rank holds rows of every component"));
        }
        let per_rank = mine.len();
        let n = rows.slabs.ranks();
        let all = rows.comm.allgatherv(&mine, &vec![per_rank; n]);
        let at = |v: &[f64]| [v[2] as usize, v[0] as usize, v[1] as usize];
        let index = |v: &[f64]| (v[0] as usize, v[1] as usize, v[2] as usize);
        for (c, comp) in Component::ALL.into_iter().enumerate() {
            let first = all
                .chunks_exact(per_rank)
                .map(|r| &r[9 * c..9 * c + 5])
                .filter(|v| v[0] != 0.0)
                .min_by_key(|v| index(&v[1..4]));
            if let Some(v) = first {
                return NonFinite {
                    component: comp,
                    index: at(&v[1..4]),
                    value: v[4],
                };
            }
        }
        // The largest over the components in order and the ranks in storage order.
        let mut best: Option<(usize, &[f64])> = None;
        for (c, _) in Component::ALL.into_iter().enumerate() {
            let mut candidates: Vec<&[f64]> = all
                .chunks_exact(per_rank)
                .map(|r| &r[9 * c + 5..9 * c + 9])
                .collect();
            candidates.sort_by_key(|v| index(v));
            for v in candidates {
                if best.is_none_or(|(_, b)| v[3].abs() > b[3].abs()) {
                    best = Some((c, v));
                }
            }
        }
        let (c, v) = best.expect("a component has values");
        NonFinite {
            component: Component::ALL[c],
            index: at(v),
            value: v[3],
        }
    }

    /// Volume means of the velocity fluctuations about the plane (x–z) means of each y-cell
    /// ([`crate::FluidSolver::fluctuations`]), and ⟨u⟩ of the last row of cell centres less
    /// that of the first.
    pub fn fluctuations(&self) -> (Fluctuations, f64) {
        self.fluctuations_of(&self.first_pass())
    }

    /// The second pass: the variances about the plane means of the first.
    fn fluctuations_of(&self, first: &FirstPass) -> (Fluctuations, f64) {
        let (g, rows, vel) = (self.grid, &self.rows, self.vel);
        let (nx, ny) = (g.nx, g.ny);
        let plane = g.plane() as f64;
        let means: Vec<f64> = first.planes.iter().map(|x| x / plane).collect();
        let (mu, rest) = means.split_at(ny);
        let (mv, mw) = rest.split_at(ny + 1);
        let s = rows.sums(4, |k, out| {
            let (mut uu, mut vv, mut ww, mut uv) = (0.0, 0.0, 0.0, 0.0);
            for j in 0..ny {
                let (u, w) = (rows.row(&vel.u, j, k), rows.row(&vel.w, j, k));
                let (vb, vt) = (rows.row(&vel.v, j, k), rows.row(&vel.v, j + 1, k));
                // u and v at the cell centres of plane j, and their plane means.
                let (muc, mvc) = (mu[j], 0.5 * (mv[j] + mv[j + 1]));
                for i in 0..nx {
                    let du = u[i] - mu[j];
                    let dw = w[i] - mw[j];
                    uu += du * du;
                    ww += dw * dw;
                    let uc = 0.5 * (u[i] + u[(i + 1) % nx]);
                    let vc = 0.5 * (vb[i] + vt[i]);
                    uv += (uc - muc) * (vc - mvc);
                }
                if j > 0 {
                    for x in vb {
                        let dv = x - mv[j];
                        vv += dv * dv;
                    }
                }
            }
            out.copy_from_slice(&[uu, vv, ww, uv]);
        });
        let cells = plane * ny as f64;
        (
            Fluctuations {
                uv: s[3] / cells,
                uu: s[0] / cells,
                vv: s[1] / (plane * (ny - 1).max(1) as f64),
                ww: s[2] / cells,
            },
            mu[ny - 1] - mu[0],
        )
    }
}

/// (1/Re) ∂(u, w)/∂y at the walls from the sums of u and w over the y-planes 0, 1, ny − 2 and
/// ny − 1, with the one-sided stencil of the solver's wall rows.
fn wall_shear(g: &Grid, params: &FluidParams, t: f64, sums: [&[f64]; 2]) -> WallShear {
    let plane = g.plane() as f64;
    let s = 1.0 / (3.0 * g.dy() * params.reynolds * plane);
    let walls = params.walls;
    let bottom = |m: &[f64], uw: f64| s * (9.0 * m[0] - m[1] - 8.0 * uw * plane);
    let top = |m: &[f64], uw: f64| s * (8.0 * uw * plane - 9.0 * m[3] + m[2]);
    WallShear {
        bottom: [
            bottom(sums[0], walls.bottom.u.at(t)),
            bottom(sums[1], walls.bottom.w.at(t)),
        ],
        top: [
            top(sums[0], walls.top.u.at(t)),
            top(sums[1], walls.top.w.at(t)),
        ],
    }
}
