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
//! (wrapped periodically); in y they must lie in [0, ly]. Near-wall treatment: `wall`
//! ([`KernelGrid::wall`]).

pub mod kernel;

use crate::error::FluidError;
use crate::field::{Field, Velocity};
use crate::grid::Grid;
use kernel::{KernelGrid, Stencil1, WallStencil};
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

/// The stencils of one marker for each velocity component, (x, y, z): u on x-faces, v on
/// y-faces, w on z-faces, each at centres along the other two axes.
#[inline(always)]
fn component_stencils(kg: &KernelGrid, x: &[f64; 3]) -> [[Stencil1; 3]; 3] {
    let [xf, xc] = kg.periodic(0, x[0]);
    let [yf, yc] = kg.wall(x[1]);
    let [zf, zc] = kg.periodic(2, x[2]);
    [[xf, yc, zc], [xc, yf, zc], [xc, yc, zf]]
}

/// Σ over the 27 points of f · wx wy wz.
#[inline(always)]
fn gather(f: &[f64], st: &[Stencil1; 3], nx: usize, plane: usize) -> f64 {
    let [sx, sy, sz] = st;
    let i0 = sx.index[0];
    let contiguous = sx.index[2] == i0 + 2;
    let mut acc = 0.0;
    for b in 0..3 {
        let mut acc_y = 0.0;
        for a in 0..3 {
            let row = sy.index[b] * plane + sz.index[a] * nx;
            let acc_x = if contiguous {
                // Away from the x seam the three points are adjacent: one slice, no wrap.
                let v = &f[row + i0..row + i0 + 3];
                v[0] * sx.weight[0] + v[1] * sx.weight[1] + v[2] * sx.weight[2]
            } else {
                f[row + sx.index[0]] * sx.weight[0]
                    + f[row + sx.index[1]] * sx.weight[1]
                    + f[row + sx.index[2]] * sx.weight[2]
            };
            acc_y += acc_x * sz.weight[a];
        }
        acc += acc_y * sy.weight[b];
    }
    acc
}

/// f += strength · wx wy wz over the 27 points, those of the y-planes [lo, hi) only, in a
/// slice `f` that starts at plane lo.
#[inline(always)]
fn scatter(
    f: &mut [f64],
    st: &[Stencil1; 3],
    strength: f64,
    nx: usize,
    plane: usize,
    planes: [usize; 2],
) {
    scatter_rows(f, st, strength, nx, plane, planes, [true; 3]);
}

/// [`scatter`] without the z-points `keep[a] == false` (those off a z-slab).
#[inline(always)]
fn scatter_rows(
    f: &mut [f64],
    st: &[Stencil1; 3],
    strength: f64,
    nx: usize,
    plane: usize,
    [lo, hi]: [usize; 2],
    keep: [bool; 3],
) {
    let [sx, sy, sz] = st;
    let i0 = sx.index[0];
    let contiguous = sx.index[2] == i0 + 2;
    for b in 0..3 {
        let j = sy.index[b];
        if j < lo || j >= hi {
            continue;
        }
        let wy = strength * sy.weight[b];
        for a in 0..3 {
            if !keep[a] {
                continue;
            }
            let row = (j - lo) * plane + sz.index[a] * nx;
            let wyz = wy * sz.weight[a];
            if contiguous {
                let v = &mut f[row + i0..row + i0 + 3];
                v[0] += wyz * sx.weight[0];
                v[1] += wyz * sx.weight[1];
                v[2] += wyz * sx.weight[2];
            } else {
                for m in 0..3 {
                    f[row + sx.index[m]] += wyz * sx.weight[m];
                }
            }
        }
    }
}

/// Interpolate the velocity at every marker: `out[m] = (U, V, W)(X_m)`, with v's stencil at
/// the walls as `wall` says.
pub fn interpolate(
    grid: &Grid,
    wall: WallStencil,
    vel: &Velocity,
    positions: &[[f64; 3]],
    out: &mut [[f64; 3]],
) {
    assert_eq!(
        positions.len(),
        out.len(),
        "interpolate: one output per marker"
    );
    let (nx, plane) = (grid.nx, grid.plane());
    let kg = KernelGrid::new(grid, wall);
    out.par_iter_mut()
        .zip(positions.par_iter())
        .with_min_len(256)
        .for_each(|(o, x)| {
            let [su, sv, sw] = component_stencils(&kg, x);
            *o = [
                gather(&vel.u.data, &su, nx, plane),
                gather(&vel.v.data, &sv, nx, plane),
                gather(&vel.w.data, &sw, nx, plane),
            ];
        });
}

/// One weight and one force per marker, or a panic naming which.
fn spread_lengths(positions: &[[f64; 3]], weights: &[f64], forces: &[[f64; 3]]) {
    assert_eq!(
        positions.len(),
        forces.len(),
        "spread: one force per marker"
    );
    assert_eq!(
        positions.len(),
        weights.len(),
        "spread: one weight per marker"
    );
}

/// Markers below which spreading stays on one thread (the slabs' set-up would cost more).
const PARALLEL_SPREAD: usize = 2048;

/// Add the spread marker forces to `out`: f_c(x) += Σ_m F_c,m w_m δ_h(x - X_m), with v's
/// stencil at the walls as `wall` says (the adjoint of [`interpolate`] with the same).
///
/// Every grid point sums its markers' contributions in marker order, whatever the thread
/// count, so the result is the same to the bit on any number of threads. On several threads
/// (rayon's current pool) the fields are cut into slabs of y-planes, one per thread, balanced
/// by marker count; each thread goes through the markers in order and adds only the points
/// of its own slab.
pub fn spread(
    grid: &Grid,
    wall: WallStencil,
    positions: &[[f64; 3]],
    weights: &[f64],
    forces: &[[f64; 3]],
    out: &mut Velocity,
) {
    spread_lengths(positions, weights, forces);
    let (nx, plane) = (grid.nx, grid.plane());
    let inv_dv = 1.0 / grid.cell_volume();
    let kg = KernelGrid::new(grid, wall);
    let threads = rayon::current_num_threads().min(grid.ny);
    if threads < 2 || positions.len() < PARALLEL_SPREAD {
        let mut slab = Slab {
            planes: [0, grid.ny],
            v_top: true,
            u: &mut out.u.data,
            v: &mut out.v.data,
            w: &mut out.w.data,
        };
        slab.spread(&kg, positions, weights, forces, inv_dv, nx, plane);
        return;
    }
    let cuts = slab_cuts(grid, positions, threads);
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
        .for_each(|slab| slab.spread(&kg, positions, weights, forces, inv_dv, nx, plane));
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
    fn spread(
        &mut self,
        kg: &KernelGrid,
        positions: &[[f64; 3]],
        weights: &[f64],
        forces: &[[f64; 3]],
        inv_dv: f64,
        nx: usize,
        plane: usize,
    ) {
        let [a, b] = self.planes;
        let whole = a == 0 && b == kg.cells(1);
        let top = if self.v_top { b + 1 } else { b };
        for ((x, &w), f) in positions.iter().zip(weights).zip(forces) {
            // A marker touches the planes within 1.5 cells of it, faces or centres.
            if !whole {
                let c = x[1] * kg.inv_h(1);
                if c + 2.0 < a as f64 || c - 2.0 > b as f64 {
                    continue;
                }
            }
            let [su, sv, sw] = component_stencils(kg, x);
            let s = w * inv_dv;
            scatter(self.u, &su, f[0] * s, nx, plane, [a, b]);
            scatter(self.v, &sv, f[1] * s, nx, plane, [a, top]);
            scatter(self.w, &sw, f[2] * s, nx, plane, [a, b]);
        }
    }
}

/// Slab boundaries in y: `threads` slabs with about equal numbers of markers (the result does
/// not depend on them).
fn slab_cuts(grid: &Grid, positions: &[[f64; 3]], threads: usize) -> Vec<usize> {
    let ny = grid.ny;
    let mut count = vec![0usize; ny];
    let inv = 1.0 / grid.dy();
    for x in positions {
        count[((x[1] * inv) as usize).min(ny - 1)] += 1;
    }
    let total = positions.len();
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

/// Where global z-row `k` lies in a z-slab of rows [z0, z0 + nzl) carried with `width` halo
/// rows each side (periodic): its local row, or None when it is beyond the halo.
#[inline(always)]
fn slab_row(k: usize, nz: usize, z0: usize, nzl: usize, width: usize) -> Option<usize> {
    let d = (k + nz - z0) % nz;
    if d < nzl + width {
        Some(d + width)
    } else if d + width >= nz {
        Some(d + width - nz)
    } else {
        None
    }
}

/// [`interpolate`] on one z-slab (crate::slab): `vel` is the rank's part of the velocity with
/// `width` halo rows each side (2 hold every stencil of a marker whose cell is the rank's),
/// and every marker of `positions` is interpolated from it, in the serial order of the sums,
/// so each value has the serial bits. Panics if a marker's stencil reaches beyond the halo.
pub fn interpolate_slab(
    grid: &Grid,
    wall: WallStencil,
    z: std::ops::Range<usize>,
    width: usize,
    vel: &Velocity,
    positions: &[[f64; 3]],
    out: &mut [[f64; 3]],
) {
    assert_eq!(
        positions.len(),
        out.len(),
        "interpolate: one output per marker"
    );
    let (nx, nz, nzl) = (grid.nx, grid.nz, z.len());
    let plane = (nzl + 2 * width) * nx;
    let kg = KernelGrid::new(grid, wall);
    for (o, x) in out.iter_mut().zip(positions) {
        let mut st = component_stencils(&kg, x);
        for s in st.iter_mut() {
            for k in s[2].index.iter_mut() {
                *k = slab_row(*k, nz, z.start, nzl, width)
                    .expect("interpolate_slab: a marker's stencil beyond the slab's halo");
            }
        }
        let [su, sv, sw] = st;
        *o = [
            gather(&vel.u.data, &su, nx, plane),
            gather(&vel.v.data, &sv, nx, plane),
            gather(&vel.w.data, &sw, nx, plane),
        ];
    }
}

/// [`spread`] into one z-slab: `out` holds the rank's own rows [z.start, z.end) of every plane
/// (no halo). Every marker of `positions` whose stencil touches them adds there, in marker
/// order, so every point gets the serial additions in the serial order: the serial bits.
pub fn spread_slab(
    grid: &Grid,
    wall: WallStencil,
    z: std::ops::Range<usize>,
    positions: &[[f64; 3]],
    weights: &[f64],
    forces: &[[f64; 3]],
    out: &mut Velocity,
) {
    spread_lengths(positions, weights, forces);
    let (nx, nz, nzl) = (grid.nx, grid.nz, z.len());
    let plane = nzl * nx;
    let inv_dv = 1.0 / grid.cell_volume();
    let kg = KernelGrid::new(grid, wall);
    // A stencil's z-points off this slab are skipped, as `scatter` skips y-planes: each own
    // point gets the serial additions alone, in the serial order.
    let own = |k: usize| (k + nz - z.start) % nz;
    for ((x, &w), f) in positions.iter().zip(weights).zip(forces) {
        let mut st = component_stencils(&kg, x);
        let mut keep = [[false; 3]; 3];
        for (s, keep) in st.iter_mut().zip(keep.iter_mut()) {
            for m in 0..3 {
                let d = own(s[2].index[m]);
                keep[m] = d < nzl;
                s[2].index[m] = if keep[m] { d } else { 0 };
            }
        }
        if !keep.iter().flatten().any(|&k| k) {
            continue;
        }
        let [su, sv, sw] = st;
        let s = w * inv_dv;
        let [ku, kv, kw] = keep;
        scatter_rows(&mut out.u.data, &su, f[0] * s, nx, plane, [0, grid.ny], ku);
        scatter_rows(
            &mut out.v.data,
            &sv,
            f[1] * s,
            nx,
            plane,
            [0, grid.ny + 1],
            kv,
        );
        scatter_rows(&mut out.w.data, &sw, f[2] * s, nx, plane, [0, grid.ny], kw);
    }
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

/// −(1/V) Σ ΔV f_u (y − l_y/2) over every u point: the xy moment about the channel's middle of
/// the x-force spread into the fluid, with the sign of the particle stress (the filament node's
/// stresslet). The plane average of the fluid's x-momentum balance makes the mean of the two
/// walls' stresses the mean viscous stress minus the mean ⟨uv⟩ plus this (× Re/γ̇ as η;
/// fluid-node's component.rs, `STRESS_PART_DIAGNOSTICS`, has the discrete form), up to the
/// change of the fluid's own moment over the averaging; summed by rows, [`crate::rows`]. Where the kernel keeps
/// its first moment (away from the walls) it is the markers' own moment, −(1/V) Σ w F_x
/// (Y − l_y/2); within a cell of a wall the renormalised stencil moves the force's centre
/// off the wall, and the two differ.
pub fn force_moment_xy(grid: &Grid, force: &Velocity) -> f64 {
    let whole = crate::slab::Slabs::new(grid, 1).expect("one rank takes any grid");
    crate::rows::force_totals(&crate::rows::Rows::serial(&whole, grid.nx), grid, force).1
}
