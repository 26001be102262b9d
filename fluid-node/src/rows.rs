//! Sums over the grid with the same bits on any number of z-slabs ([`crate::slab`]). Every sum
//! over the fluid is taken as per-row partials (a row: one z-plane k, over the y-planes and x
//! in order), gathered to every rank in the order of k and summed in that order. The serial
//! solver takes its diagnostics through the same code with one rank, so that 1, 2 and 3 ranks
//! give the serial node's bits.
//!
//! One all-gather of n values per z-plane and reduction: for the health diagnostics n = 15
//! (1.2 kB on the paper's 80 z-planes), for the plane means of the fluctuations 3 ny + 1 (the
//! means of every y-plane need every (y, z) row's sum: 250 kB on the paper's grid).

use crate::comm::{Communicator, Serial};
use crate::field::Field;
use crate::grid::Grid;
use crate::slab::Slabs;
use rayon::prelude::*;
use std::ops::Range;

/// Where this rank's rows are: the split, the rank's place in it and its fields' halo width.
#[derive(Clone, Copy)]
pub struct Rows<'a> {
    pub comm: &'a dyn Communicator,
    pub slabs: &'a Slabs,
    /// Rows of halo each side of the own rows in the fields read.
    pub halo: usize,
    pub nx: usize,
}

impl<'a> Rows<'a> {
    /// The whole grid on one rank, fields without halos.
    pub fn serial(slabs: &'a Slabs, nx: usize) -> Rows<'a> {
        debug_assert_eq!(slabs.ranks(), 1);
        Rows {
            comm: &Serial,
            slabs,
            halo: 0,
            nx,
        }
    }

    /// The global z-planes of this rank's own rows.
    pub fn own(&self) -> Range<usize> {
        self.slabs.z(self.comm.rank())
    }

    /// z-planes of the whole grid.
    pub fn nz(&self) -> usize {
        self.slabs.z(self.slabs.ranks() - 1).end
    }

    /// The stored row (index among the stored rows of a plane, halos included) of global z-plane
    /// `k`, which must be an own row.
    pub fn local(&self, k: usize) -> usize {
        k - self.own().start + self.halo
    }

    /// Row k (global, own) of y-plane j of `f`.
    pub fn row<'f>(&self, f: &'f Field, j: usize, k: usize) -> &'f [f64] {
        let at = j * f.plane + self.local(k) * self.nx;
        &f.data[at..at + self.nx]
    }

    /// `n` values of every z-plane of the grid, in the order of k, on every rank: `part(k, out)`
    /// writes those of own row k (in parallel over the rows).
    pub fn gather(&self, n: usize, part: impl Fn(usize, &mut [f64]) + Sync) -> Vec<f64> {
        let own = self.own();
        let mut mine = vec![0.0; own.len() * n];
        mine.par_chunks_mut(n.max(1))
            .enumerate()
            .for_each(|(r, out)| part(own.start + r, out));
        let counts: Vec<usize> = (0..self.slabs.ranks())
            .map(|p| self.slabs.z(p).len() * n)
            .collect();
        self.comm.allgatherv(&mine, &counts)
    }

    /// The sums over the z-planes of [`Self::gather`]'s `n` values, in the order of k.
    pub fn sums(&self, n: usize, part: impl Fn(usize, &mut [f64]) + Sync) -> Vec<f64> {
        totals(&self.gather(n, part), n)
    }
}

/// The sum over the rows of `all` (rows of `n` values) of each value, in row order.
pub fn totals(all: &[f64], n: usize) -> Vec<f64> {
    let mut t = vec![0.0; n];
    for row in all.chunks_exact(n.max(1)) {
        for (t, x) in t.iter_mut().zip(row) {
            *t += x;
        }
    }
    t
}

/// Σ ΔV f of each component of a force field and the moment of its x-part about the channel's
/// middle (see [`crate::ibm::force_moment_xy`]), by rows.
pub fn force_totals(rows: &Rows, grid: &Grid, force: &crate::field::Velocity) -> ([f64; 3], f64) {
    let middle = 0.5 * grid.ly;
    let dy = grid.dy();
    let s = rows.sums(4, |k, out| {
        let (mut fu, mut fv, mut fw, mut m) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..grid.ny {
            let su: f64 = rows.row(&force.u, j, k).iter().sum();
            fu += su;
            m += su * ((j as f64 + 0.5) * dy - middle);
            fw += rows.row(&force.w, j, k).iter().sum::<f64>();
        }
        for j in 0..=grid.ny {
            fv += rows.row(&force.v, j, k).iter().sum::<f64>();
        }
        out.copy_from_slice(&[fu, fv, fw, m]);
    });
    let dv = grid.cell_volume();
    (
        [s[0] * dv, s[1] * dv, s[2] * dv],
        -s[3] * dv / (grid.lx * grid.ly * grid.lz),
    )
}
