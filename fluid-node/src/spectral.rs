//! Direct solution of (α + β L) x = r on the staggered grid: real FFT in x, complex FFT in z,
//! and a tridiagonal (Thomas) solve in y for every wavenumber pair.
//!
//! After the transforms, mode (k_x, k_z) obeys
//!
//! ```text
//!   β a_j/h² x_{j-1} + (α + β(λ_x + λ_z) + β b_j/h²) x_j + β c_j/h² x_{j+1} = r̂_j
//! ```
//!
//! with λ the modified wavenumbers of the three-point stencil ([`periodic_eigenvalue`]) and
//! (a, b, c) the rows of the [`YStencil`], so the solve inverts exactly the operator that
//! [`crate::operators::apply_laplacian`] applies. The Thomas factors are computed once per
//! (α, β). Poisson with Neumann walls (α = 0) leaves mode (0, 0) defined up to a constant: it is
//! solved with x_0 = 0 and then shifted to zero mean (the gauge: mean pressure zero).
//!
//! Two orders of the same arithmetic (each value is computed by the same operations in both, so
//! the results are bit-identical):
//! - one thread: plane by plane, the forward transform of plane j is followed at once by its
//!   forward elimination, and on the way back each plane is inverse-transformed as soon as its
//!   back-substitution is done; the spectra pass through memory twice instead of four times;
//! - several threads, in three parallel stages: (1) per y-plane, r2c FFT of each x-row,
//!   transpose to [k_x][z], c2c FFT along z; (2) per k_x, Thomas sweeps over j for all k_z at
//!   once; (3) per y-plane, the inverse of (1).

use crate::comm::Communicator;
use crate::grid::Grid;
use crate::operators::{periodic_eigenvalue, YStencil};
use crate::slab::Slabs;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub struct SpectralSolver {
    nx: usize,
    nz: usize,
    nxh: usize,
    n: usize,
    stencil: YStencil,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fz: Arc<dyn Fft<f64>>,
    ifz: Arc<dyn Fft<f64>>,
    lambda_x: Vec<f64>,
    lambda_z: Vec<f64>,
    inv_dy2: f64,
    /// β a_j / h², mode independent.
    lower: Vec<f64>,
    /// The x-wavenumbers whose factors are held (all of them, or a rank's of the split solve).
    kx: std::ops::Range<usize>,
    /// Thomas factors c'_j and 1/(b_j - a_j c'_{j-1}) of the held modes, layout
    /// [j][k_x - kx.start][k_z].
    cprime: Vec<f64>,
    inv: Vec<f64>,
    singular_zero_mode: bool,
    scratch_len: usize,
}

/// Scratch of the spectral solves, shareable by several solvers on the same grid (one is
/// enough for a whole fluid solver: the solves run one after another).
pub struct SpectralWork {
    /// Spectra, layout [j][k_x][k_z].
    spec: Vec<Complex64>,
    /// Solved spectra: layout [k_x][j][k_z] (several threads) or [j][k_x][k_z] (one thread).
    sol: Vec<Complex64>,
    /// Per-plane transpose buffers, layout [j][z][k_x].
    tmp: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl SpectralWork {
    /// Scratch for every solver of `grid` (sized for the largest block, ny planes).
    pub fn new(grid: &Grid) -> SpectralWork {
        let size = grid.ny * (grid.nx / 2 + 1) * grid.nz;
        let solver = SpectralSolver::new(grid, YStencil::NeumannCentre, 0.0, 1.0);
        SpectralWork {
            spec: vec![Complex64::default(); size],
            sol: vec![Complex64::default(); size],
            tmp: vec![Complex64::default(); size],
            scratch: vec![Complex64::default(); grid.ny * solver.scratch_len],
        }
    }
}

/// Forward elimination of one plane over a run of modes:
/// d'_j = (s r_j - a_j d'_{j-1}) / (b_j - a_j c'_{j-1}), with `inv` the reciprocal.
#[inline(always)]
fn eliminate(
    r: &[Complex64],
    below: Option<&[Complex64]>,
    a: f64,
    inv: &[f64],
    scale: f64,
    out: &mut [Complex64],
) {
    match below {
        None => {
            for m in 0..out.len() {
                out[m] = r[m] * (scale * inv[m]);
            }
        }
        Some(xp) => {
            for m in 0..out.len() {
                out[m] = (r[m] * scale - xp[m] * a) * inv[m];
            }
        }
    }
}

/// Back-substitution of one plane over a run of modes: x_j = d'_j - c'_j x_{j+1}.
#[inline(always)]
fn substitute(above: &[Complex64], cp: &[f64], x: &mut [Complex64]) {
    for m in 0..x.len() {
        x[m] -= above[m] * cp[m];
    }
}

impl SpectralSolver {
    /// A solver for `(alpha + beta L) x = r` with wall-normal stencil `stencil`.
    pub fn new(grid: &Grid, stencil: YStencil, alpha: f64, beta: f64) -> SpectralSolver {
        SpectralSolver::for_modes(grid, stencil, alpha, beta, 0..grid.nx / 2 + 1)
    }

    /// [`Self::new`] holding the Thomas factors of the x-wavenumbers `kx` only: a rank's solver
    /// for [`Self::solve_slabs`] (with `kx` its [`Slabs::kx`]), whose factors then take
    /// 1/ranks of the whole grid's. The serial solves need them all.
    pub fn for_modes(
        grid: &Grid,
        stencil: YStencil,
        alpha: f64,
        beta: f64,
        kx: std::ops::Range<usize>,
    ) -> SpectralSolver {
        let (nx, nz) = (grid.nx, grid.nz);
        let nxh = nx / 2 + 1;
        assert!(
            kx.start < kx.end && kx.end <= nxh,
            "spectral solver: wavenumbers {kx:?} of {nxh}"
        );
        let n = stencil.unknowns(grid.ny);
        let mut rp = RealFftPlanner::<f64>::new();
        let r2c = rp.plan_fft_forward(nx);
        let c2r = rp.plan_fft_inverse(nx);
        let mut cp = FftPlanner::<f64>::new();
        let fz = cp.plan_fft_forward(nz);
        let ifz = cp.plan_fft_inverse(nz);
        let scratch_len = [
            r2c.get_scratch_len(),
            c2r.get_scratch_len(),
            fz.get_inplace_scratch_len(),
            ifz.get_inplace_scratch_len(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0)
        .max(1);
        let modes = kx.len() * nz;
        let mut s = SpectralSolver {
            nx,
            nz,
            nxh,
            n,
            stencil,
            r2c,
            c2r,
            fz,
            ifz,
            lambda_x: (0..nxh)
                .map(|k| periodic_eigenvalue(k, nx, grid.dx()))
                .collect(),
            lambda_z: (0..nz)
                .map(|k| periodic_eigenvalue(k, nz, grid.dz()))
                .collect(),
            inv_dy2: 1.0 / (grid.dy() * grid.dy()),
            lower: vec![0.0; n],
            kx,
            cprime: vec![0.0; n * modes],
            inv: vec![0.0; n * modes],
            singular_zero_mode: false,
            scratch_len,
        };
        s.set_coefficients(alpha, beta);
        s
    }

    /// Recompute the Thomas factors for new (α, β), e.g. after a change of time step.
    pub fn set_coefficients(&mut self, alpha: f64, beta: f64) {
        let (n, nz, stencil, h2) = (self.n, self.nz, self.stencil, self.inv_dy2);
        self.singular_zero_mode = alpha == 0.0 && stencil == YStencil::NeumannCentre;
        for j in 0..n {
            self.lower[j] = beta * stencil.row(j, n).0 * h2;
        }
        let held = self.kx.clone();
        let modes = held.len() * nz;
        for kx in held.clone() {
            for kz in 0..nz {
                let shift = alpha + beta * (self.lambda_x[kx] + self.lambda_z[kz]);
                let mut prev_c = 0.0;
                for j in 0..n {
                    let (a, b, c) = stencil.row(j, n);
                    let (a, b, c) = (beta * a * h2, shift + beta * b * h2, beta * c * h2);
                    let (a, b, c) = if self.singular_zero_mode && kx == 0 && kz == 0 && j == 0 {
                        // Pin x_0 = 0: row 0 becomes the identity.
                        (0.0, 1.0, 0.0)
                    } else {
                        (a, b, c)
                    };
                    let d = 1.0 / (b - a * prev_c);
                    prev_c = c * d;
                    let at = j * modes + (kx - held.start) * nz + kz;
                    self.inv[at] = d;
                    self.cprime[at] = prev_c;
                }
            }
        }
    }

    /// r2c along x of every row, transpose to [k_x][z], c2c along z: `real` is destroyed.
    fn forward_plane(
        &self,
        real: &mut [f64],
        spec: &mut [Complex64],
        tmp: &mut [Complex64],
        scratch: &mut [Complex64],
    ) {
        let (nx, nz, nxh) = (self.nx, self.nz, self.nxh);
        for (row, out) in real.chunks_exact_mut(nx).zip(tmp.chunks_exact_mut(nxh)) {
            // Lengths are fixed at planning, so the transform cannot fail.
            let _ =
                self.r2c
                    .process_with_scratch(row, out, &mut scratch[..self.r2c.get_scratch_len()]);
        }
        for k in 0..nz {
            for kx in 0..nxh {
                spec[kx * nz + k] = tmp[k * nxh + kx];
            }
        }
        self.fz
            .process_with_scratch(spec, &mut scratch[..self.fz.get_inplace_scratch_len()]);
    }

    /// The inverse of [`Self::forward_plane`] (unnormalised): `spec` is destroyed.
    fn inverse_plane(
        &self,
        spec: &mut [Complex64],
        real: &mut [f64],
        tmp: &mut [Complex64],
        scratch: &mut [Complex64],
    ) {
        let (nx, nz, nxh) = (self.nx, self.nz, self.nxh);
        self.ifz
            .process_with_scratch(spec, &mut scratch[..self.ifz.get_inplace_scratch_len()]);
        let nyquist = nx.is_multiple_of(2).then_some(nx / 2);
        for k in 0..nz {
            for kx in 0..nxh {
                tmp[k * nxh + kx] = spec[kx * nz + k];
            }
            // A real signal has real mean and Nyquist coefficients; drop round-off.
            tmp[k * nxh].im = 0.0;
            if let Some(q) = nyquist {
                tmp[k * nxh + q].im = 0.0;
            }
        }
        for (row, inp) in real.chunks_exact_mut(nx).zip(tmp.chunks_exact_mut(nxh)) {
            let _ =
                self.c2r
                    .process_with_scratch(inp, row, &mut scratch[..self.c2r.get_scratch_len()]);
        }
    }

    /// Gauge of the singular (0, 0) mode, stored at `x[j * stride]`: back-substitute it, then
    /// shift it to zero mean (the mean pressure is zero).
    fn assert_all_modes(&self) {
        assert_eq!(
            self.kx,
            0..self.nxh,
            "spectral solve: this solver holds the factors of some wavenumbers only"
        );
    }

    fn zero_mode_gauge(&self, x: &mut [Complex64], stride: usize, cp: impl Fn(usize) -> f64) {
        let n = self.n;
        for j in (0..n - 1).rev() {
            let above = x[(j + 1) * stride];
            x[j * stride] -= above * cp(j);
        }
        let mean = (0..n).map(|j| x[j * stride]).sum::<Complex64>() / n as f64;
        for j in 0..n {
            x[j * stride] -= mean;
        }
    }

    /// Solve in place: `data` holds r (n planes of nx·nz, x fastest) on entry and x on return.
    /// `work` must come from [`SpectralWork::new`] for the same grid.
    pub fn solve(&self, data: &mut [f64], work: &mut SpectralWork) {
        self.assert_all_modes();
        assert_eq!(
            data.len(),
            self.n * self.nx * self.nz,
            "spectral solve: data has the wrong length"
        );
        if rayon::current_num_threads() == 1 {
            self.solve_serial(data, work);
        } else {
            self.solve_in_stages(data, work);
        }
    }

    /// [`Self::solve`] on the calling thread alone, plane by plane (for solves run side by side).
    pub fn solve_serial(&self, data: &mut [f64], work: &mut SpectralWork) {
        self.assert_all_modes();
        assert_eq!(
            data.len(),
            self.n * self.nx * self.nz,
            "spectral solve: data has the wrong length"
        );
        let (nx, nz, nxh, n) = (self.nx, self.nz, self.nxh, self.n);
        let (plane_r, modes) = (nx * nz, nxh * nz);
        let scale = 1.0 / (nx * nz) as f64;
        let cur = &mut work.spec[..modes];
        let tmp = &mut work.tmp[..modes];
        let scratch = &mut work.scratch[..self.scratch_len];
        let d = &mut work.sol[..n * modes];
        for (j, real) in data.chunks_exact_mut(plane_r).enumerate() {
            self.forward_plane(real, cur, tmp, scratch);
            let (done, rest) = d.split_at_mut(j * modes);
            let below = (j > 0).then(|| &done[(j - 1) * modes..]);
            eliminate(
                cur,
                below,
                self.lower[j],
                &self.inv[j * modes..(j + 1) * modes],
                scale,
                &mut rest[..modes],
            );
            if j == 0 && self.singular_zero_mode {
                // The pinned row of mode (0, 0): x_0 = 0.
                rest[0] = Complex64::default();
            }
        }
        let first = if self.singular_zero_mode {
            self.zero_mode_gauge(d, modes, |j| self.cprime[j * modes]);
            1
        } else {
            0
        };
        for (j, real) in data.chunks_exact_mut(plane_r).enumerate().rev() {
            let (lo, hi) = d.split_at_mut((j + 1) * modes);
            let x = &mut lo[j * modes..];
            if j + 1 < n {
                substitute(
                    &hi[first..modes],
                    &self.cprime[j * modes + first..(j + 1) * modes],
                    &mut x[first..],
                );
            }
            cur.copy_from_slice(x);
            self.inverse_plane(cur, real, tmp, scratch);
        }
    }

    /// [`Self::solve`] with the field split in z-slabs over the ranks of `comm`: `local` holds
    /// this rank's part (n planes of its z-rows of nx, x fastest; [`Slabs::local`]). The
    /// r2c transforms in x run on the z-slabs, an all-to-all moves the spectra to slabs of
    /// k_x, the z-transforms and the sweeps in y run there, and the way back is the mirror.
    /// Each value is computed by the same operations as in [`Self::solve`], so the result is
    /// the serial solve's to the bit on any number of ranks.
    pub fn solve_slabs(&self, local: &mut [f64], slabs: &Slabs, comm: &dyn Communicator) {
        let (nx, nz, nxh, n) = (self.nx, self.nz, self.nxh, self.n);
        let (me, size) = (comm.rank(), comm.size());
        assert_eq!(slabs.ranks(), size, "spectral solve: one slab per rank");
        assert_eq!(
            slabs.z(size - 1).end,
            nz,
            "spectral solve: slabs of another grid"
        );
        assert_eq!(
            slabs.kx(size - 1).end,
            nxh,
            "spectral solve: slabs of another grid"
        );
        let (zr, kr) = (slabs.z(me), slabs.kx(me));
        assert!(
            self.kx.start <= kr.start && kr.end <= self.kx.end,
            "spectral solve: rank {me} solves wavenumbers {kr:?}, this solver holds {:?}",
            self.kx
        );
        let (nzl, nkl) = (zr.len(), kr.len());
        assert_eq!(
            local.len(),
            n * nzl * nx,
            "spectral solve: local data has the wrong length"
        );
        let mut scratch = vec![Complex64::default(); self.scratch_len];
        let mut rows = vec![Complex64::default(); n * nzl * nxh];
        for (row, out) in local.chunks_exact_mut(nx).zip(rows.chunks_exact_mut(nxh)) {
            let _ =
                self.r2c
                    .process_with_scratch(row, out, &mut scratch[..self.r2c.get_scratch_len()]);
        }
        // To k_x slabs: rank q gets, for every plane and every z-row here, its wavenumbers.
        let counts = |z: usize, k: usize| 2 * n * z * k;
        let send_counts: Vec<usize> = (0..size).map(|q| counts(nzl, slabs.kx(q).len())).collect();
        let recv_counts: Vec<usize> = (0..size).map(|p| counts(slabs.z(p).len(), nkl)).collect();
        let mut send = Vec::with_capacity(send_counts.iter().sum());
        for q in 0..size {
            for row in rows.chunks_exact(nxh) {
                for c in &row[slabs.kx(q)] {
                    send.extend([c.re, c.im]);
                }
            }
        }
        let recv = comm.alltoallv(&send, &send_counts, &recv_counts);
        // Lines along z, layout [j][k_x here][z].
        let mut lines = vec![Complex64::default(); n * nkl * nz];
        let mut values = recv.chunks_exact(2).map(|c| Complex64::new(c[0], c[1]));
        for p in 0..size {
            for j in 0..n {
                for z in slabs.z(p) {
                    for kxl in 0..nkl {
                        lines[(j * nkl + kxl) * nz + z] = values.next().expect("counts");
                    }
                }
            }
        }
        // The first all-to-all's buffers are done with: freed before the solution's.
        drop(send);
        drop(recv);
        self.fz.process_with_scratch(
            &mut lines,
            &mut scratch[..self.fz.get_inplace_scratch_len()],
        );
        // The sweeps in y, layout [k_x here][j][k_z].
        let mut sol = vec![Complex64::default(); nkl * n * nz];
        for (kxl, x) in sol.chunks_exact_mut(n * nz).enumerate() {
            let line = |j: usize| &lines[(j * nkl + kxl) * nz..(j * nkl + kxl + 1) * nz];
            self.sweep_y(kr.start + kxl, line, x);
        }
        drop(lines);
        self.ifz
            .process_with_scratch(&mut sol, &mut scratch[..self.ifz.get_inplace_scratch_len()]);
        // Back to z slabs: rank p gets, for every plane and each of its z-rows, these k_x.
        let send_counts = recv_counts;
        let recv_counts: Vec<usize> = (0..size).map(|q| counts(nzl, slabs.kx(q).len())).collect();
        let mut send = Vec::with_capacity(send_counts.iter().sum());
        for p in 0..size {
            for j in 0..n {
                for z in slabs.z(p) {
                    for kxl in 0..nkl {
                        let c = sol[(kxl * n + j) * nz + z];
                        send.extend([c.re, c.im]);
                    }
                }
            }
        }
        let recv = comm.alltoallv(&send, &send_counts, &recv_counts);
        let mut values = recv.chunks_exact(2).map(|c| Complex64::new(c[0], c[1]));
        for q in 0..size {
            for row in rows.chunks_exact_mut(nxh) {
                for c in &mut row[slabs.kx(q)] {
                    *c = values.next().expect("counts");
                }
            }
        }
        let nyquist = nx.is_multiple_of(2).then_some(nx / 2);
        for (row, inp) in local.chunks_exact_mut(nx).zip(rows.chunks_exact_mut(nxh)) {
            // A real signal has real mean and Nyquist coefficients; drop round-off.
            inp[0].im = 0.0;
            if let Some(q) = nyquist {
                inp[q].im = 0.0;
            }
            let _ =
                self.c2r
                    .process_with_scratch(inp, row, &mut scratch[..self.c2r.get_scratch_len()]);
        }
    }

    /// The Thomas sweeps in y of wavenumber k_x for all k_z at once: `spec(j)` is plane j's
    /// transformed right-hand side (nz values), `x` the solution, layout [j][k_z].
    fn sweep_y<'s>(&self, kx: usize, spec: impl Fn(usize) -> &'s [Complex64], x: &mut [Complex64]) {
        let (nz, n, modes) = (self.nz, self.n, self.kx.len() * self.nz);
        let scale = 1.0 / (self.nx * nz) as f64;
        let k = kx - self.kx.start;
        let at = |j: usize| j * modes + k * nz..j * modes + (k + 1) * nz;
        for j in 0..n {
            let (done, rest) = x.split_at_mut(j * nz);
            let below = (j > 0).then(|| &done[(j - 1) * nz..]);
            eliminate(
                spec(j),
                below,
                self.lower[j],
                &self.inv[at(j)],
                scale,
                &mut rest[..nz],
            );
            if j == 0 && kx == 0 && self.singular_zero_mode {
                rest[0] = Complex64::default();
            }
        }
        let first = if kx == 0 && self.singular_zero_mode {
            self.zero_mode_gauge(x, nz, |j| self.cprime[j * modes]);
            1
        } else {
            0
        };
        for j in (0..n.saturating_sub(1)).rev() {
            let (lo, hi) = x.split_at_mut((j + 1) * nz);
            let r = at(j);
            substitute(
                &hi[first..nz],
                &self.cprime[r.start + first..r.end],
                &mut lo[j * nz + first..],
            );
        }
    }

    fn solve_in_stages(&self, data: &mut [f64], work: &mut SpectralWork) {
        let (nx, nz, nxh, n) = (self.nx, self.nz, self.nxh, self.n);
        let (plane_r, modes) = (nx * nz, nxh * nz);
        let sl = self.scratch_len;
        let size = n * modes;
        let SpectralWork {
            spec,
            sol,
            tmp,
            scratch,
        } = work;
        let (spec, sol, tmp, scratch) = (
            &mut spec[..size],
            &mut sol[..size],
            &mut tmp[..size],
            &mut scratch[..n * sl],
        );

        // Stage 1: forward transforms, plane by plane.
        data.par_chunks_mut(plane_r)
            .zip(spec.par_chunks_mut(modes))
            .zip(tmp.par_chunks_mut(modes))
            .zip(scratch.par_chunks_mut(sl))
            .for_each(|(((real, spec), tmp), scratch)| {
                self.forward_plane(real, spec, tmp, scratch)
            });

        // Stage 2: Thomas sweeps in y, one k_x at a time, all k_z together.
        let spec_r = &*spec;
        sol.par_chunks_mut(n * nz).enumerate().for_each(|(kx, x)| {
            self.sweep_y(
                kx,
                |j| &spec_r[j * modes + kx * nz..j * modes + (kx + 1) * nz],
                x,
            )
        });

        // Stage 3: inverse transforms, plane by plane.
        let sol = &*sol;
        data.par_chunks_mut(plane_r)
            .zip(spec.par_chunks_mut(modes))
            .zip(tmp.par_chunks_mut(modes))
            .zip(scratch.par_chunks_mut(sl))
            .enumerate()
            .for_each(|(j, (((real, spec), tmp), scratch))| {
                for kx in 0..nxh {
                    spec[kx * nz..(kx + 1) * nz]
                        .copy_from_slice(&sol[(kx * n + j) * nz..(kx * n + j + 1) * nz]);
                }
                self.inverse_plane(spec, real, tmp, scratch);
            });
    }
}
