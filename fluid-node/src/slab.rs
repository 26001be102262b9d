//! The fluid split over ranks in z-slabs (../docs/scale-out.md): every rank holds the whole of
//! x and of y (with both walls) and a run of consecutive z-planes. The spectral solves
//! transpose to slabs of x-wavenumbers, also consecutive, for the z-transform and the
//! tridiagonal sweeps in y. Both splits give the first ranks one plane (or wavenumber) more
//! when the count does not divide.

use crate::error::FluidError;
use crate::grid::Grid;
use std::ops::Range;

/// `0..n` in `parts` consecutive runs, the first `n % parts` one longer.
pub fn split(n: usize, parts: usize) -> Vec<Range<usize>> {
    let (q, r) = (n / parts, n % parts);
    let mut at = 0;
    (0..parts)
        .map(|p| {
            let len = q + usize::from(p < r);
            let run = at..at + len;
            at += len;
            run
        })
        .collect()
}

/// Which z-planes and which x-wavenumbers each rank holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slabs {
    z: Vec<Range<usize>>,
    kx: Vec<Range<usize>>,
}

impl Slabs {
    /// The split of `grid` over `ranks`: refused, naming the limit, when a rank would hold no
    /// z-plane or no x-wavenumber.
    pub fn new(grid: &Grid, ranks: usize) -> Result<Slabs, FluidError> {
        let nxh = grid.nx / 2 + 1;
        let limit = grid.nz.min(nxh);
        if ranks == 0 || ranks > limit {
            return Err(FluidError::RanksUnsupported {
                ranks,
                limit,
                nz: grid.nz,
                nxh,
            });
        }
        Ok(Slabs {
            z: split(grid.nz, ranks),
            kx: split(nxh, ranks),
        })
    }

    pub fn ranks(&self) -> usize {
        self.z.len()
    }

    /// The z-planes of `rank`.
    pub fn z(&self, rank: usize) -> Range<usize> {
        self.z[rank].clone()
    }

    /// The x-wavenumbers of `rank` (of nx/2 + 1) in the transposed layout.
    pub fn kx(&self, rank: usize) -> Range<usize> {
        self.kx[rank].clone()
    }

    /// Rank `rank`'s part of a field of `planes` y-planes of `nz` rows of `nx` (x fastest,
    /// then z, then y): its own z-rows of every plane, in the same order.
    pub fn local(&self, rank: usize, full: &[f64], nx: usize, planes: usize) -> Vec<f64> {
        let nz = self.z.last().map_or(0, |r| r.end);
        assert_eq!(full.len(), planes * nz * nx, "slab: field length");
        let z = self.z(rank);
        (0..planes)
            .flat_map(|j| full[(j * nz + z.start) * nx..(j * nz + z.end) * nx].iter())
            .copied()
            .collect()
    }

    /// Write rank `rank`'s part `local` back into the whole field (the inverse of
    /// [`Self::local`]).
    pub fn put(&self, rank: usize, local: &[f64], full: &mut [f64], nx: usize, planes: usize) {
        let nz = self.z.last().map_or(0, |r| r.end);
        let z = self.z(rank);
        let rows = z.len() * nx;
        assert_eq!(local.len(), planes * rows, "slab: local length");
        for j in 0..planes {
            full[(j * nz + z.start) * nx..(j * nz + z.end) * nx]
                .copy_from_slice(&local[j * rows..(j + 1) * rows]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_covers_the_range_in_order_with_the_longer_runs_first() {
        for n in 1..12 {
            for parts in 1..=n {
                let runs = split(n, parts);
                assert_eq!(runs.len(), parts);
                assert_eq!(runs[0].start, 0);
                assert_eq!(runs[parts - 1].end, n);
                for w in runs.windows(2) {
                    assert_eq!(w[0].end, w[1].start);
                    assert!(w[0].len() >= w[1].len() && w[0].len() <= w[1].len() + 1);
                }
            }
        }
        assert_eq!(split(7, 3), vec![0..3, 3..5, 5..7]);
    }

    #[test]
    fn a_rank_count_the_grid_cannot_take_is_refused_naming_the_limit() {
        let g = Grid::new([10, 12, 7], [1.0, 1.0, 1.0]).unwrap();
        assert!(Slabs::new(&g, 6).is_ok());
        let e = Slabs::new(&g, 7).unwrap_err();
        let said = e.to_string();
        assert!(
            said.contains("7 ranks") && said.contains("at most 6"),
            "{said}"
        );
        assert!(Slabs::new(&g, 0).is_err());
    }

    #[test]
    fn local_parts_put_back_give_the_field() {
        let g = Grid::new([10, 12, 7], [1.0, 1.0, 1.0]).unwrap();
        let full: Vec<f64> = (0..12 * 7 * 10).map(|i| i as f64).collect();
        for ranks in 1..=3 {
            let s = Slabs::new(&g, ranks).unwrap();
            let mut back = vec![f64::NAN; full.len()];
            for r in 0..ranks {
                let l = s.local(r, &full, 10, 12);
                assert_eq!(l.len(), 12 * s.z(r).len() * 10);
                s.put(r, &l, &mut back, 10, 12);
            }
            assert_eq!(back, full);
        }
    }
}
