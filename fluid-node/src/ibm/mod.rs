//! Immersed-boundary transfer between the Eulerian grid and a set of markers.
//!
//! The fluid sees only markers: a position X_m and a spreading weight w_m each (for a filament,
//! w_m = (π/4) r_p² Δs, the paper's eq. spread). With δ_h(x) = φ(x/Δx) φ(y/Δy) φ(z/Δz)/ΔV:
//!
//! ```text
//!   interpolation (eq. interpolation):  U_c(X_m) = Σ_x u_c(x) δ_h(x - X_m) ΔV
//!   spreading     (eq. spread):         f_c(x)  += Σ_m F_c,m w_m δ_h(x - X_m)
//! ```
//!
//! each component at its own staggered location. The two use the same weights, so they are
//! discrete adjoints: Σ_m w_m F_m·U(X_m) = Σ_x ΔV f(x)·u(x). Markers may sit anywhere in x and z
//! (wrapped periodically); in y they must lie in [0, ly]. Near-wall treatment:
//! [`kernel::wall_stencil`].

pub mod kernel;

use crate::error::FluidError;
use crate::field::{Field, Velocity};
use crate::grid::Grid;
use kernel::{KernelGrid, Stencil1};
use rayon::prelude::*;

/// Check marker positions (finite, inside the walls) and weights (finite, non-negative).
pub fn validate_markers(
    grid: &Grid,
    positions: &[[f64; 3]],
    weights: &[f64],
) -> Result<(), FluidError> {
    if weights.len() != positions.len() {
        return Err(FluidError::LengthMismatch {
            what: "marker weights",
            got: weights.len(),
            expected: positions.len(),
        });
    }
    for (m, (x, &w)) in positions.iter().zip(weights).enumerate() {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(FluidError::NonFiniteMarker {
                marker: m,
                position: *x,
            });
        }
        if !(0.0..=grid.ly).contains(&x[1]) {
            return Err(FluidError::MarkerOutsideDomain {
                marker: m,
                y: x[1],
                ly: grid.ly,
            });
        }
        if !(w.is_finite() && w >= 0.0) {
            return Err(FluidError::InvalidMarkerWeight {
                marker: m,
                value: w,
            });
        }
    }
    Ok(())
}

/// The kernel stencils of a set of markers, computed once when the markers move and reused by
/// every interpolation and spreading at them (with implicit coupling, every iteration of a step
/// spreads at the step's start markers and interpolates at its end markers, which become the
/// next step's start). Six one-axis stencils per marker: faces and centres along x, y and z;
/// u takes (x faces, y centres, z centres), v (x centres, y faces, z centres), w (x centres,
/// y centres, z faces). Stored as structure of arrays, one contiguous array of indices and one
/// of weights per kind, so that each pass streams through them.
#[derive(Debug, Clone, Default)]
pub struct Stencils {
    index: [Vec<[u32; 3]>; 6],
    weight: [Vec<[f64; 3]>; 6],
}

/// The kinds of one-axis stencil in [`Stencils`].
const X_FACE: usize = 0;
const X_CENTRE: usize = 1;
const Y_FACE: usize = 2;
const Y_CENTRE: usize = 3;
const Z_FACE: usize = 4;
const Z_CENTRE: usize = 5;
/// The (x, y, z) kinds of each velocity component.
const COMPONENT_KINDS: [[usize; 3]; 3] = [
    [X_FACE, Y_CENTRE, Z_CENTRE],
    [X_CENTRE, Y_FACE, Z_CENTRE],
    [X_CENTRE, Y_CENTRE, Z_FACE],
];

/// One marker's stencil of one component: the indices and weights along x, y and z.
#[derive(Clone, Copy)]
struct Stencil3<'a> {
    index: [&'a [u32; 3]; 3],
    weight: [&'a [f64; 3]; 3],
}

impl Stencils {
    /// The stencils of `positions` (which [`validate_markers`] accepted), replacing any held.
    pub fn compute(&mut self, grid: &Grid, positions: &[[f64; 3]]) {
        let m = positions.len();
        assert!(
            grid.nx.max(grid.ny + 1).max(grid.nz) <= u32::MAX as usize,
            "stencils: grid index beyond u32"
        );
        for (i, w) in self.index.iter_mut().zip(self.weight.iter_mut()) {
            i.resize(m, [0; 3]);
            w.resize(m, [0.0; 3]);
        }
        let kg = KernelGrid::new(grid);
        let [i0, i1, i2, i3, i4, i5] = &mut self.index;
        let [w0, w1, w2, w3, w4, w5] = &mut self.weight;
        let put = |i: &mut [u32; 3], w: &mut [f64; 3], s: Stencil1| {
            *i = s.index.map(|v| v as u32);
            *w = s.weight;
        };
        positions
            .par_iter()
            .zip(i0.par_iter_mut().zip(w0.par_iter_mut()))
            .zip(i1.par_iter_mut().zip(w1.par_iter_mut()))
            .zip(i2.par_iter_mut().zip(w2.par_iter_mut()))
            .zip(i3.par_iter_mut().zip(w3.par_iter_mut()))
            .zip(i4.par_iter_mut().zip(w4.par_iter_mut()))
            .zip(i5.par_iter_mut().zip(w5.par_iter_mut()))
            .with_min_len(1024)
            .for_each(|((((((x, xf), xc), yf), yc), zf), zc)| {
                let [sxf, sxc] = kg.periodic(0, x[0]);
                let [syf, syc] = kg.wall(x[1]);
                let [szf, szc] = kg.periodic(2, x[2]);
                put(xf.0, xf.1, sxf);
                put(xc.0, xc.1, sxc);
                put(yf.0, yf.1, syf);
                put(yc.0, yc.1, syc);
                put(zf.0, zf.1, szf);
                put(zc.0, zc.1, szc);
            });
    }

    /// The stencils of `positions`.
    pub fn of(grid: &Grid, positions: &[[f64; 3]]) -> Stencils {
        let mut s = Stencils::default();
        s.compute(grid, positions);
        s
    }

    /// Markers held.
    pub fn len(&self) -> usize {
        self.index[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[inline(always)]
    fn of_component(&self, c: usize, m: usize) -> Stencil3<'_> {
        let [kx, ky, kz] = COMPONENT_KINDS[c];
        Stencil3 {
            index: [&self.index[kx][m], &self.index[ky][m], &self.index[kz][m]],
            weight: [
                &self.weight[kx][m],
                &self.weight[ky][m],
                &self.weight[kz][m],
            ],
        }
    }

    /// The y-face nearest marker m: its stencils touch the y-planes within two of it.
    #[inline(always)]
    fn nearest_y_face(&self, m: usize) -> usize {
        self.index[Y_FACE][m][1] as usize
    }
}

/// Σ over the 27 points of f · wx wy wz.
#[inline(always)]
fn gather(f: &[f64], st: Stencil3<'_>, nx: usize, plane: usize) -> f64 {
    let ([ix, iy, iz], [wx, wy, wz]) = (st.index, st.weight);
    let i0 = ix[0] as usize;
    let contiguous = ix[2] as usize == i0 + 2;
    let mut acc = 0.0;
    for b in 0..3 {
        let mut acc_y = 0.0;
        for a in 0..3 {
            let row = iy[b] as usize * plane + iz[a] as usize * nx;
            let acc_x = if contiguous {
                // Away from the x seam the three points are adjacent: one slice, no wrap.
                let v = &f[row + i0..row + i0 + 3];
                v[0] * wx[0] + v[1] * wx[1] + v[2] * wx[2]
            } else {
                f[row + ix[0] as usize] * wx[0]
                    + f[row + ix[1] as usize] * wx[1]
                    + f[row + ix[2] as usize] * wx[2]
            };
            acc_y += acc_x * wz[a];
        }
        acc += acc_y * wy[b];
    }
    acc
}

/// f += strength · wx wy wz over the 27 points, those of the y-planes [lo, hi) only, in a
/// slice `f` that starts at plane lo.
#[inline(always)]
fn scatter(
    f: &mut [f64],
    st: Stencil3<'_>,
    strength: f64,
    nx: usize,
    plane: usize,
    [lo, hi]: [usize; 2],
) {
    let ([ix, iy, iz], [wx, wy, wz]) = (st.index, st.weight);
    let i0 = ix[0] as usize;
    let contiguous = ix[2] as usize == i0 + 2;
    for b in 0..3 {
        let j = iy[b] as usize;
        if j < lo || j >= hi {
            continue;
        }
        let wyb = strength * wy[b];
        for a in 0..3 {
            let row = (j - lo) * plane + iz[a] as usize * nx;
            let wyz = wyb * wz[a];
            if contiguous {
                let v = &mut f[row + i0..row + i0 + 3];
                v[0] += wyz * wx[0];
                v[1] += wyz * wx[1];
                v[2] += wyz * wx[2];
            } else {
                for m in 0..3 {
                    f[row + ix[m] as usize] += wyz * wx[m];
                }
            }
        }
    }
}

/// Interpolate the velocity at every marker: `out[m] = (U, V, W)(X_m)`.
pub fn interpolate(grid: &Grid, vel: &Velocity, positions: &[[f64; 3]], out: &mut [[f64; 3]]) {
    interpolate_with(grid, vel, &Stencils::of(grid, positions), out);
}

/// [`interpolate`] at the markers whose stencils are `st`.
pub fn interpolate_with(grid: &Grid, vel: &Velocity, st: &Stencils, out: &mut [[f64; 3]]) {
    assert_eq!(st.len(), out.len(), "interpolate: one output per marker");
    let (nx, plane) = (grid.nx, grid.plane());
    out.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(m, o)| {
            *o = [
                gather(&vel.u.data, st.of_component(0, m), nx, plane),
                gather(&vel.v.data, st.of_component(1, m), nx, plane),
                gather(&vel.w.data, st.of_component(2, m), nx, plane),
            ];
        });
}

/// Markers below which spreading stays on one thread (the slabs' set-up would cost more).
const PARALLEL_SPREAD: usize = 2048;

/// Add the spread marker forces to `out`: f_c(x) += Σ_m F_c,m w_m δ_h(x - X_m).
pub fn spread(
    grid: &Grid,
    positions: &[[f64; 3]],
    weights: &[f64],
    forces: &[[f64; 3]],
    out: &mut Velocity,
) {
    spread_with(grid, &Stencils::of(grid, positions), weights, forces, out);
}

/// [`spread`] from the markers whose stencils are `st`.
///
/// Every grid point sums its markers' contributions in marker order, whatever the thread
/// count, so the result is the same to the bit on any number of threads. On several threads
/// (rayon's current pool) the fields are cut into slabs of y-planes, one per thread, balanced
/// by marker count; each thread goes through the markers in order and adds only the points
/// of its own slab.
pub fn spread_with(
    grid: &Grid,
    st: &Stencils,
    weights: &[f64],
    forces: &[[f64; 3]],
    out: &mut Velocity,
) {
    assert_eq!(st.len(), forces.len(), "spread: one force per marker");
    assert_eq!(st.len(), weights.len(), "spread: one weight per marker");
    let (nx, plane) = (grid.nx, grid.plane());
    let inv_dv = 1.0 / grid.cell_volume();
    let markers = Markers {
        st,
        weights,
        forces,
        inv_dv,
    };
    let threads = rayon::current_num_threads().min(grid.ny);
    if threads < 2 || st.len() < PARALLEL_SPREAD {
        let mut slab = Slab {
            planes: [0, grid.ny],
            v_top: true,
            u: &mut out.u.data,
            v: &mut out.v.data,
            w: &mut out.w.data,
        };
        slab.spread(&markers, grid.ny, nx, plane);
        return;
    }
    let cuts = slab_cuts(grid.ny, st, threads);
    let mut slabs = Vec::with_capacity(threads);
    let (mut u, mut v, mut w) = (
        &mut out.u.data[..],
        &mut out.v.data[..],
        &mut out.w.data[..],
    );
    for t in 0..threads {
        let (a, b) = (cuts[t], cuts[t + 1]);
        // The last slab also holds v's top wall face, plane ny.
        let v_planes = if t + 1 == threads { b + 1 - a } else { b - a };
        let (su, ru) = std::mem::take(&mut u).split_at_mut((b - a) * plane);
        let (sv, rv) = std::mem::take(&mut v).split_at_mut(v_planes * plane);
        let (sw, rw) = std::mem::take(&mut w).split_at_mut((b - a) * plane);
        (u, v, w) = (ru, rv, rw);
        slabs.push(Slab {
            planes: [a, b],
            v_top: t + 1 == threads,
            u: su,
            v: sv,
            w: sw,
        });
    }
    slabs
        .par_iter_mut()
        .with_max_len(1)
        .for_each(|slab| slab.spread(&markers, grid.ny, nx, plane));
}

/// What spreading reads of the markers.
struct Markers<'a> {
    st: &'a Stencils,
    weights: &'a [f64],
    forces: &'a [[f64; 3]],
    inv_dv: f64,
}

/// The y-planes [a, b) of the three force components that one thread adds to; the last slab's
/// v also holds plane ny, the top wall face (`v_top`).
struct Slab<'a> {
    planes: [usize; 2],
    v_top: bool,
    u: &'a mut [f64],
    v: &'a mut [f64],
    w: &'a mut [f64],
}

impl Slab<'_> {
    fn spread(&mut self, mk: &Markers<'_>, ny: usize, nx: usize, plane: usize) {
        let [a, b] = self.planes;
        let whole = a == 0 && b == ny;
        let top = if self.v_top { b + 1 } else { b };
        for (m, (&w, f)) in mk.weights.iter().zip(mk.forces).enumerate() {
            // A marker touches the planes within two of its nearest y-face, faces or centres.
            if !whole {
                let c = mk.st.nearest_y_face(m);
                if c + 2 < a || c > b + 2 {
                    continue;
                }
            }
            let s = w * mk.inv_dv;
            scatter(
                self.u,
                mk.st.of_component(0, m),
                f[0] * s,
                nx,
                plane,
                [a, b],
            );
            scatter(
                self.v,
                mk.st.of_component(1, m),
                f[1] * s,
                nx,
                plane,
                [a, top],
            );
            scatter(
                self.w,
                mk.st.of_component(2, m),
                f[2] * s,
                nx,
                plane,
                [a, b],
            );
        }
    }
}

/// Slab boundaries in y: `threads` slabs with about equal numbers of markers (the result does
/// not depend on them).
fn slab_cuts(ny: usize, st: &Stencils, threads: usize) -> Vec<usize> {
    let mut count = vec![0usize; ny];
    for m in 0..st.len() {
        count[st.nearest_y_face(m).min(ny - 1)] += 1;
    }
    let total = st.len();
    let mut cuts = Vec::with_capacity(threads + 1);
    cuts.push(0);
    let mut seen = 0;
    for (j, c) in count.iter().enumerate() {
        seen += c;
        while cuts.len() < threads && seen * threads >= cuts.len() * total {
            cuts.push(j + 1);
        }
    }
    cuts.resize(threads + 1, ny);
    cuts[threads] = ny;
    cuts
}

/// Force (per unit volume, integrated: Σ ΔV f) that spreading put on the wall faces of v, i.e.
/// the part of the wall-normal marker force the walls take: `[bottom, top]`.
pub fn wall_absorbed_force(grid: &Grid, force: &Field) -> [f64; 2] {
    let dv = grid.cell_volume();
    [
        force.plane_slice(0).iter().sum::<f64>() * dv,
        force.plane_slice(grid.ny).iter().sum::<f64>() * dv,
    ]
}
