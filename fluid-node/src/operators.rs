//! Second-order central stencils on the staggered grid, each written once.
//!
//! Periodic directions (x, z) use the three-point second difference
//!
//! ```text
//!   δ²f_i = (f_{i-1} - 2 f_i + f_{i+1}) / h²,     eigenvalue  λ(k) = -(4/h²) sin²(π k / n)
//! ```
//!
//! which the FFT diagonalises exactly (the "modified wavenumber"). The wall-normal direction uses
//! a [`YStencil`] whose rows (a_j, b_j, c_j)/h² are shared by the explicit operators here and by
//! the tridiagonal direct solves in [`crate::spectral`], so both see the same matrix.
//!
//! Advection is the divergence form ∇·(u u) of Kim & Moin / CaNS: for component c and direction d
//!
//! ```text
//!   F_cd(P) = ¼ (u_d[P+e_d] + u_d[P+e_d-e_c]) (u_c[P] + u_c[P+e_d])     (flux on the face/edge
//!   (∇·(u u))_c(P) = Σ_d (F_cd(P) - F_cd(P-e_d)) / h_d                 between P and P+e_d)
//! ```
//!
//! with indices in storage space; one formula covers all nine (c, d) pairs. Through a wall the
//! wall-normal velocity is zero, so every flux there vanishes.

use crate::field::{Field, Velocity};
use crate::grid::{Component, Grid};
use rayon::prelude::*;

/// The wall-normal second difference, for the three kinds of quantity the solver meets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YStencil {
    /// Cell-centred unknowns with zero normal derivative at both walls (pressure, φ).
    NeumannCentre,
    /// Cell-centred unknowns with a prescribed wall value (u, w). The ghost value beyond the
    /// wall is the quadratic extrapolation u_g = (8 u_wall - 6 u_0 + u_1)/3, so that the first
    /// row, (4/3 u_1 - 4 u_0 + 8/3 u_wall)/h², is exact for parabolas (Poiseuille flow).
    DirichletCentre,
    /// Face unknowns j = 1..ny-1 between walls at which the value is zero (v).
    DirichletFace,
}

impl YStencil {
    /// Number of unknown planes for a grid of `ny` cells.
    pub fn unknowns(self, ny: usize) -> usize {
        match self {
            YStencil::DirichletFace => ny - 1,
            _ => ny,
        }
    }

    /// Row coefficients (a_j, b_j, c_j) of the homogeneous operator, in units of 1/h².
    #[inline]
    pub fn row(self, j: usize, n: usize) -> (f64, f64, f64) {
        let last = n - 1;
        match self {
            YStencil::NeumannCentre if j == 0 => (0.0, -1.0, 1.0),
            YStencil::NeumannCentre if j == last => (1.0, -1.0, 0.0),
            YStencil::DirichletCentre if j == 0 => (0.0, -4.0, 4.0 / 3.0),
            YStencil::DirichletCentre if j == last => (4.0 / 3.0, -4.0, 0.0),
            _ => (1.0, -2.0, 1.0),
        }
    }

    /// Weight of the wall value in the first and last rows, in units of 1/h².
    pub fn wall_weight(self) -> f64 {
        match self {
            YStencil::DirichletCentre => 8.0 / 3.0,
            _ => 0.0,
        }
    }

    /// The stencil of velocity component `c`.
    pub fn of(c: Component) -> YStencil {
        match c {
            Component::V => YStencil::DirichletFace,
            _ => YStencil::DirichletCentre,
        }
    }
}

/// Eigenvalue of the periodic three-point second difference for wavenumber index `k` of `n`.
#[inline]
pub fn periodic_eigenvalue(k: usize, n: usize, h: f64) -> f64 {
    let s = (std::f64::consts::PI * k as f64 / n as f64).sin();
    -4.0 * s * s / (h * h)
}

/// Neighbour indices with periodic wrap: `(minus[i], plus[i])`.
fn periodic_neighbours(n: usize) -> (Vec<usize>, Vec<usize>) {
    let minus = (0..n).map(|i| (i + n - 1) % n).collect();
    let plus = (0..n).map(|i| (i + 1) % n).collect();
    (minus, plus)
}

/// `out = alpha * f + beta * L_h f` on a block of `n = stencil.unknowns(ny)` planes, where L_h is
/// the homogeneous Laplacian (walls at zero). Parallel over planes; each point is computed by
/// the same arithmetic whatever the thread count.
pub fn apply_laplacian(
    grid: &Grid,
    nb: &Neighbours,
    stencil: YStencil,
    f: &[f64],
    out: &mut [f64],
    alpha: f64,
    beta: f64,
) {
    apply_laplacian_then(grid, nb, stencil, f, out, alpha, beta, |_, _, _| {});
}

/// As [`apply_laplacian`], then `post(j, k, row)` on each finished row of `out` (j counted in
/// the block), so that a right-hand side is assembled without another sweep through memory.
pub fn apply_laplacian_then(
    grid: &Grid,
    nb: &Neighbours,
    stencil: YStencil,
    f: &[f64],
    out: &mut [f64],
    alpha: f64,
    beta: f64,
    post: impl Fn(usize, usize, &mut [f64]) + Sync,
) {
    let (nx, nz, plane) = (grid.nx, grid.nz, grid.plane());
    let n = stencil.unknowns(grid.ny);
    debug_assert_eq!(f.len(), n * plane);
    debug_assert_eq!(out.len(), n * plane);
    let (kzm, kzp) = (&nb.kzm, &nb.kzp);
    let (cx, cy, cz) = (
        nb.inv_h[0] * nb.inv_h[0],
        nb.inv_h[1] * nb.inv_h[1],
        nb.inv_h[2] * nb.inv_h[2],
    );
    out.par_chunks_mut(plane).enumerate().for_each(|(j, o)| {
        let (a, b, c) = stencil.row(j, n);
        let cur = &f[j * plane..(j + 1) * plane];
        // Beyond the first and last unknown planes lies the wall (its value enters through
        // `add_wall_terms`): the missing plane gets a zero coefficient and any plane in its place.
        let (a, below) = if j > 0 {
            (a, &f[(j - 1) * plane..j * plane])
        } else {
            (0.0, cur)
        };
        let (c, above) = if j + 1 < n {
            (c, &f[(j + 1) * plane..(j + 2) * plane])
        } else {
            (0.0, cur)
        };
        for k in 0..nz {
            let r = k * nx..(k + 1) * nx;
            let (row, bl, ab) = (&cur[r.clone()], &below[r.clone()], &above[r.clone()]);
            let rzm = &cur[kzm[k] * nx..(kzm[k] + 1) * nx];
            let rzp = &cur[kzp[k] * nx..(kzp[k] + 1) * nx];
            let orow = &mut o[r];
            let point = |fm: f64, fc: f64, fp: f64, i: usize| {
                let lx = (fm - 2.0 * fc + fp) * cx;
                let lz = (rzm[i] - 2.0 * fc + rzp[i]) * cz;
                let ly = (a * bl[i] + b * fc + c * ab[i]) * cy;
                alpha * fc + beta * (lx + lz + ly)
            };
            orow[0] = point(row[nx - 1], row[0], row[1], 0);
            // Interior: contiguous neighbours and no index checks, so the loop vectorises.
            let interior = orow[1..nx - 1]
                .iter_mut()
                .zip(row.windows(3))
                .zip(rzm[1..].iter().zip(&rzp[1..]))
                .zip(bl[1..].iter().zip(&ab[1..]));
            for (((o, w), (zm, zp)), (fb, fa)) in interior {
                let fc = w[1];
                let lx = (w[0] - 2.0 * fc + w[2]) * cx;
                let lz = (zm - 2.0 * fc + zp) * cz;
                let ly = (a * fb + b * fc + c * fa) * cy;
                *o = alpha * fc + beta * (lx + lz + ly);
            }
            orow[nx - 1] = point(row[nx - 2], row[nx - 1], row[0], nx - 1);
            post(j, k, orow);
        }
    });
}

/// Add `beta * (wall contribution of L)` for wall values `bottom(i, k)`, `top(i, k)` to a block
/// of unknown planes of `stencil` (only [`YStencil::DirichletCentre`] has one).
pub fn add_wall_terms(
    grid: &Grid,
    stencil: YStencil,
    out: &mut [f64],
    beta: f64,
    bottom: f64,
    top: f64,
) {
    let wgt = stencil.wall_weight();
    if wgt == 0.0 {
        return;
    }
    let plane = grid.plane();
    let n = stencil.unknowns(grid.ny);
    let s = beta * wgt / (grid.dy() * grid.dy());
    out[..plane].iter_mut().for_each(|x| *x += s * bottom);
    out[(n - 1) * plane..n * plane]
        .iter_mut()
        .for_each(|x| *x += s * top);
}

/// The discrete divergence of plane j at cell centres,
/// (u_{i+1}-u_i)/dx + (v_{j+1}-v_j)/dy + (w_{k+1}-w_k)/dz, handed point by point to `sink`.
#[inline(always)]
pub fn divergence_plane(
    grid: &Grid,
    nb: &Neighbours,
    vel: &Velocity,
    j: usize,
    mut sink: impl FnMut(usize, f64),
) {
    let nx = grid.nx;
    for k in 0..grid.nz {
        divergence_row(grid, nb, vel, j, k, |i, d| sink(k * nx + i, d));
    }
}

/// [`divergence_plane`] on row k of plane j only, handed to `sink` by x-index.
#[inline(always)]
pub fn divergence_row(
    grid: &Grid,
    nb: &Neighbours,
    vel: &Velocity,
    j: usize,
    k: usize,
    mut sink: impl FnMut(usize, f64),
) {
    let nx = grid.nx;
    let (rx, ry, rz) = (nb.inv_h[0], nb.inv_h[1], nb.inv_h[2]);
    let u = vel.u.plane_slice(j);
    let w = vel.w.plane_slice(j);
    let vb = vel.v.plane_slice(j);
    let vt = vel.v.plane_slice(j + 1);
    let r = k * nx..(k + 1) * nx;
    let kp = nb.kzp[k];
    let (ur, wr, wn) = (&u[r.clone()], &w[r.clone()], &w[kp * nx..(kp + 1) * nx]);
    let (vbr, vtr) = (&vb[r.clone()], &vt[r]);
    let rows = wr.iter().zip(wn).zip(vbr.iter().zip(vtr)).enumerate();
    for (i, ((w0, w1), (v0, v1))) in rows {
        // u at the next face: i + 1, wrapping to 0 after the last cell.
        let du = if i + 1 < nx {
            ur[i + 1] - ur[i]
        } else {
            ur[0] - ur[i]
        };
        sink(i, du * rx + (v1 - v0) * ry + (w1 - w0) * rz);
    }
}

/// Discrete divergence at cell centres ([`divergence_plane`] on every plane).
pub fn divergence(grid: &Grid, nb: &Neighbours, vel: &Velocity, out: &mut Field) {
    out.data
        .par_chunks_mut(grid.plane())
        .enumerate()
        .for_each(|(j, o)| divergence_plane(grid, nb, vel, j, |p, d| o[p] = d));
}

/// `out -= scale (G p)_c` along row k of the stored plane j of component c, with G the
/// staggered gradient (p[P] - p[P - e_c])/h_c: P - e_c is the cell before the face (periodic in
/// x and z; for v, j is the face between cells j - 1 and j, so 1 ≤ j ≤ ny - 1).
#[inline(always)]
pub fn subtract_gradient_row(
    grid: &Grid,
    nb: &Neighbours,
    p: &[f64],
    scale: f64,
    c: Component,
    j: usize,
    k: usize,
    out: &mut [f64],
) {
    let (nx, plane) = (grid.nx, grid.plane());
    let row = |jj: usize, kk: usize| &p[jj * plane + kk * nx..jj * plane + (kk + 1) * nx];
    let here = row(j, k);
    let s = scale * nb.inv_h[c.index()];
    match c {
        Component::U => {
            out[0] -= s * (here[0] - here[nx - 1]);
            for (o, w) in out[1..].iter_mut().zip(here.windows(2)) {
                *o -= s * (w[1] - w[0]);
            }
        }
        Component::V | Component::W => {
            let before = if c == Component::V {
                row(j - 1, k)
            } else {
                row(j, nb.kzm[k])
            };
            for (o, (h, b)) in out.iter_mut().zip(here.iter().zip(before)) {
                *o -= s * (h - b);
            }
        }
    }
}

/// `f -= scale * (G p)_c` on the stored plane j of component c.
#[inline(always)]
pub fn subtract_gradient_plane(
    grid: &Grid,
    nb: &Neighbours,
    p: &Field,
    scale: f64,
    c: Component,
    j: usize,
    f: &mut [f64],
) {
    for (k, row) in f.chunks_exact_mut(grid.nx).enumerate() {
        subtract_gradient_row(grid, nb, &p.data, scale, c, j, k, row);
    }
}

/// `vel -= scale * G p` on the unknowns. The wall planes of v are not touched: there the
/// normal velocity is prescribed (∂p/∂y = 0).
pub fn subtract_gradient(grid: &Grid, nb: &Neighbours, p: &Field, scale: f64, vel: &mut Velocity) {
    let plane = grid.plane();
    for c in Component::ALL {
        let unknown = c.unknown_planes(grid);
        let start = unknown.start;
        vel.component_mut(c).data[unknown.start * plane..unknown.end * plane]
            .par_chunks_mut(plane)
            .enumerate()
            .for_each(|(jb, f)| subtract_gradient_plane(grid, nb, p, scale, c, start + jb, f));
    }
}

/// Periodic neighbour rows in z and the inverse spacings, built once per grid and shared by
/// every stencil (x-neighbours are adjacent in memory; only the ends of a row wrap).
#[derive(Debug, Clone)]
pub struct Neighbours {
    nx: usize,
    /// 1/Δx, 1/Δy, 1/Δz.
    inv_h: [f64; 3],
    kzm: Vec<usize>,
    kzp: Vec<usize>,
}

impl Neighbours {
    pub fn new(grid: &Grid) -> Neighbours {
        let (kzm, kzp) = periodic_neighbours(grid.nz);
        Neighbours {
            nx: grid.nx,
            inv_h: [1.0 / grid.dx(), 1.0 / grid.dy(), 1.0 / grid.dz()],
            kzm,
            kzp,
        }
    }

    /// The neighbours within a z-slab of `rows` rows that carries its halos
    /// ([`crate::slab::Slabs::halo_grid`]): row k's are k ± 1, not wrapped (the outermost
    /// rows, halo, see themselves), with the whole grid's spacings. Every stencil then gives
    /// the whole grid's values, bit for bit, at the rows at least one row inside the halo.
    pub fn for_slab(grid: &Grid, rows: usize) -> Neighbours {
        Neighbours {
            nx: grid.nx,
            inv_h: [1.0 / grid.dx(), 1.0 / grid.dy(), 1.0 / grid.dz()],
            kzm: (0..rows).map(|k| k.saturating_sub(1)).collect(),
            kzp: (0..rows).map(|k| (k + 1).min(rows - 1)).collect(),
        }
    }
}

/// Flux scratch of [`advection`]: four planes per group of planes processed by one task.
#[derive(Debug, Clone, Default)]
pub struct AdvectionScratch {
    buf: Vec<f64>,
}

/// `out_c = -(∇·(u u))_c` for every component c, on its unknown planes (v wall planes set to 0).
///
/// Each flux F_cd is evaluated once per point: the planes are cut into one contiguous group per
/// thread, and within a group the x- and z-fluxes of a plane and the y-flux of the plane below
/// are kept in `scratch`. Every flux is computed by the same arithmetic whatever the grouping,
/// so the result does not depend on the number of threads.
pub fn advection(
    grid: &Grid,
    nb: &Neighbours,
    vel: &Velocity,
    out: &mut Velocity,
    scratch: &mut AdvectionScratch,
) {
    let groups = rayon::current_num_threads().clamp(1, grid.ny - 1);
    let need = groups * 4 * grid.plane();
    if scratch.buf.len() < need {
        scratch.buf.resize(need, 0.0);
    }
    advect_component::<0>(grid, nb, vel, &mut out.u, groups, &mut scratch.buf);
    advect_component::<1>(grid, nb, vel, &mut out.v, groups, &mut scratch.buf);
    advect_component::<2>(grid, nb, vel, &mut out.w, groups, &mut scratch.buf);
}

/// Row k of plane jj of `field`, displaced by `shift[0]` planes and `shift[1]` z-rows (wrapped).
#[inline(always)]
fn displaced_row<'a>(
    sh: &Neighbours,
    field: &'a [f64],
    jj: isize,
    k: usize,
    shift: [isize; 3],
    plane: usize,
) -> &'a [f64] {
    let kk = match shift[1] {
        1 => sh.kzp[k],
        -1 => sh.kzm[k],
        _ => k,
    };
    let start = (jj + shift[0]) as usize * plane + kk * sh.nx;
    &field[start..start + sh.nx]
}

/// The interior points 1..nx-1 of a row, displaced by `s` ∈ {-1, 0, 1} along x.
#[inline(always)]
fn interior(r: &[f64], s: isize, nx: usize) -> &[f64] {
    &r[(1 + s) as usize..(nx as isize - 1 + s) as usize]
}

/// F_cd over a whole plane `jj` into `f` (layout [k][i]), row by row:
/// F(P) = ¼ (u_d[P+e_d] + u_d[P+e_d-e_c]) (u_c[P] + u_c[P+e_d]); zero on a wall.
///
/// Each factor is a row of u_d or u_c, displaced by at most one plane, one z-row and one
/// x-point: the displacements follow from C and D at compile time.
#[inline(always)]
fn flux_plane<const C: usize, const D: usize>(
    sh: &Neighbours,
    ny: usize,
    nz: usize,
    uc: &[f64],
    ud: &[f64],
    jj: isize,
    f: &mut [f64],
) {
    if D == 1 && C != 1 && (jj < 0 || jj > ny as isize - 2) {
        // The edge lies on a wall, where v = 0: no flux of tangential momentum through it.
        f.fill(0.0);
        return;
    }
    let nx = sh.nx;
    let plane = nx * nz;
    let up = |a: usize| (a == D) as isize;
    let back = |a: usize| (a == C) as isize;
    // (plane, z-row, x) displacement of u_d[P+e_d] (also of u_c[P+e_d]) and of u_d[P+e_d-e_c].
    let a_sh = [up(1), up(2), up(0)];
    let b_sh = [up(1) - back(1), up(2) - back(2), up(0) - back(0)];
    let wrap = |r: &[f64], i: isize| r[i.rem_euclid(nx as isize) as usize];
    for k in 0..nz {
        let at = |field, shift| displaced_row(sh, field, jj, k, shift, plane);
        let (ra, rb, rc, rd) = (at(ud, a_sh), at(ud, b_sh), at(uc, [0, 0, 0]), at(uc, a_sh));
        let (sa, sb) = (a_sh[2], b_sh[2]);
        let out = &mut f[k * nx..(k + 1) * nx];
        for i in [0, nx - 1] {
            let ii = i as isize;
            out[i] = 0.25 * (wrap(ra, ii + sa) + wrap(rb, ii + sb)) * (rc[i] + wrap(rd, ii + sa));
        }
        let points = out[1..nx - 1]
            .iter_mut()
            .zip(interior(ra, sa, nx).iter().zip(interior(rb, sb, nx)))
            .zip(rc[1..nx - 1].iter().zip(interior(rd, sa, nx)));
        for ((o, (a, b)), (c, d)) in points {
            *o = 0.25 * (a + b) * (c + d);
        }
    }
}

fn advect_component<const C: usize>(
    grid: &Grid,
    sh: &Neighbours,
    vel: &Velocity,
    out: &mut Field,
    groups: usize,
    scratch: &mut [f64],
) {
    let (nx, nz, ny, plane) = (grid.nx, grid.nz, grid.ny, grid.plane());
    let c = Component::ALL[C];
    let uc = &vel.component(c).data;
    let (u, v, w) = (&vel.u.data, &vel.v.data, &vel.w.data);
    let unknown = c.unknown_planes(grid);
    let [rx, ry, rz] = sh.inv_h;
    let n = unknown.len();
    let per_group = n.div_ceil(groups);
    out.data[..unknown.start * plane].fill(0.0);
    out.data[unknown.end * plane..].fill(0.0);
    out.data[unknown.start * plane..unknown.end * plane]
        .par_chunks_mut(per_group * plane)
        .zip(scratch.par_chunks_mut(4 * plane))
        .enumerate()
        .for_each(|(gi, (o, s))| {
            let (fx, rest) = s.split_at_mut(plane);
            let (fz, rest) = rest.split_at_mut(plane);
            let (mut fy_below, mut fy_here) = rest.split_at_mut(plane);
            let j0 = unknown.start + gi * per_group;
            flux_plane::<C, 1>(sh, ny, nz, uc, v, j0 as isize - 1, fy_below);
            for (jl, op) in o.chunks_mut(plane).enumerate() {
                let j = (j0 + jl) as isize;
                flux_plane::<C, 0>(sh, ny, nz, uc, u, j, fx);
                flux_plane::<C, 2>(sh, ny, nz, uc, w, j, fz);
                flux_plane::<C, 1>(sh, ny, nz, uc, v, j, fy_here);
                for k in 0..nz {
                    let km = sh.kzm[k];
                    let r = k * nx..(k + 1) * nx;
                    let (fxr, fzr, fzm) =
                        (&fx[r.clone()], &fz[r.clone()], &fz[km * nx..(km + 1) * nx]);
                    let (fyh, fyb) = (&fy_here[r.clone()], &fy_below[r.clone()]);
                    let orow = &mut op[r];
                    orow[0] = -((fxr[0] - fxr[nx - 1]) * rx
                        + (fyh[0] - fyb[0]) * ry
                        + (fzr[0] - fzm[0]) * rz);
                    let points = orow[1..]
                        .iter_mut()
                        .zip(fxr.windows(2))
                        .zip(fyh[1..].iter().zip(&fyb[1..]))
                        .zip(fzr[1..].iter().zip(&fzm[1..]));
                    for (((o, x), (yh, yb)), (z, zm)) in points {
                        *o = -((x[1] - x[0]) * rx + (yh - yb) * ry + (z - zm) * rz);
                    }
                }
                std::mem::swap(&mut fy_below, &mut fy_here);
            }
        });
}
