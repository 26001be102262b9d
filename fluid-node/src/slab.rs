//! The fluid split over ranks in z-slabs (../docs/scale-out.md): every rank holds the whole of
//! x and of y (with both walls) and a run of consecutive z-planes. The spectral solves
//! transpose to slabs of x-wavenumbers, also consecutive, for the z-transform and the
//! tridiagonal sweeps in y. Both splits give the first ranks one plane (or wavenumber) more
//! when the count does not divide.

use crate::comm::Communicator;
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

/// Halos in z: a rank's part of a field with `width` rows on each side, layout per y-plane
/// `width` rows below its own, its own rows, `width` rows above (each row nx values).
impl Slabs {
    /// Refused, naming the limit, when a slab is thinner than `width` (its neighbours' halos
    /// would need planes of ranks further away).
    pub fn check_halo(&self, width: usize) -> Result<(), FluidError> {
        let thinnest = self.z.iter().map(|r| r.len()).min().unwrap_or(0);
        if thinnest < width {
            let nz = self.z.last().map_or(0, |r| r.end);
            return Err(FluidError::SlabTooThin {
                ranks: self.ranks(),
                nz,
                planes: thinnest,
                width,
                most: nz / width,
            });
        }
        Ok(())
    }

    /// The grid of rank `rank`'s part with `width` halo rows each side: the whole grid's but
    /// for nz, its rows (and lz, their length), for the stencils with
    /// [`crate::operators::Neighbours::for_slab`], which keep the whole grid's spacings. Its
    /// own dz() (lz / nz) need not equal the whole grid's to the bit: take no spacing, cell
    /// volume or kernel grid from it.
    pub fn halo_grid(&self, grid: &Grid, rank: usize, width: usize) -> Grid {
        let rows = self.z(rank).len() + 2 * width;
        Grid {
            nz: rows,
            lz: grid.dz() * rows as f64,
            ..*grid
        }
    }

    /// Rank `rank`'s part of a whole field with `width` halo rows each side (periodic in z).
    pub fn local_with_halo(
        &self,
        rank: usize,
        full: &[f64],
        nx: usize,
        planes: usize,
        width: usize,
    ) -> Vec<f64> {
        let nz = self.z.last().map_or(0, |r| r.end);
        assert_eq!(full.len(), planes * nz * nx, "slab: field length");
        let z = self.z(rank);
        let mut out = Vec::with_capacity(planes * (z.len() + 2 * width) * nx);
        for j in 0..planes {
            for k in 0..z.len() + 2 * width {
                let zg = (z.start + nz + k - width) % nz;
                out.extend_from_slice(&full[(j * nz + zg) * nx..(j * nz + zg + 1) * nx]);
            }
        }
        out
    }

    /// Fill the `width` halo rows on each side of this rank's part `data` (layout of
    /// [`Self::local_with_halo`]) from its neighbours in z, periodically: two send-receives,
    /// upwards then downwards. Needs [`Self::check_halo`] to hold.
    pub fn fill_halos(
        &self,
        comm: &dyn Communicator,
        data: &mut [f64],
        nx: usize,
        planes: usize,
        width: usize,
    ) {
        let (rank, size) = (comm.rank(), comm.size());
        let nzl = self.z(rank).len();
        let rows = nzl + 2 * width;
        assert_eq!(data.len(), planes * rows * nx, "slab: haloed length");
        assert!(nzl >= width, "slab thinner than its halo (check_halo)");
        if width == 0 {
            return;
        }
        let (up, down) = ((rank + 1) % size, (rank + size - 1) % size);
        let block = |data: &[f64], from: usize| -> Vec<f64> {
            (0..planes)
                .flat_map(|j| {
                    let at = (j * rows + from) * nx;
                    data[at..at + width * nx].iter().copied()
                })
                .collect()
        };
        let put = |data: &mut [f64], to: usize, got: &[f64]| {
            for j in 0..planes {
                let at = (j * rows + to) * nx;
                data[at..at + width * nx]
                    .copy_from_slice(&got[j * width * nx..(j + 1) * width * nx]);
            }
        };
        let count = planes * width * nx;
        // My top own rows become the lower halo of the rank above.
        let got = comm.sendrecv(&block(data, nzl), up, down, count);
        put(data, 0, &got);
        // My bottom own rows become the upper halo of the rank below.
        let got = comm.sendrecv(&block(data, width), down, up, count);
        put(data, width + nzl, &got);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::Threads;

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

    #[test]
    fn halos_filled_from_the_neighbours_are_the_fields_periodic_rows() {
        let g = Grid::new([10, 12, 7], [1.0, 1.0, 1.0]).unwrap();
        let full: Vec<f64> = (0..12 * 7 * 10).map(|i| i as f64).collect();
        for ranks in 1..=3 {
            let s = Slabs::new(&g, ranks).unwrap();
            for width in 0..=2 {
                s.check_halo(width).unwrap();
                let got = Threads::run(ranks, |c| {
                    let r = c.rank();
                    // Own rows from the field, halos unknown until filled.
                    let mut data = s.local_with_halo(r, &full, 10, 12, width);
                    let rows = s.z(r).len() + 2 * width;
                    for j in 0..12 {
                        for k in (0..width).chain(rows - width..rows) {
                            data[(j * rows + k) * 10..(j * rows + k + 1) * 10].fill(f64::NAN);
                        }
                    }
                    s.fill_halos(c, &mut data, 10, 12, width);
                    data
                });
                for (r, data) in got.iter().enumerate() {
                    let expected = s.local_with_halo(r, &full, 10, 12, width);
                    assert_eq!(data, &expected, "{ranks} ranks, width {width}, rank {r}");
                }
            }
        }
        // Three ranks over 7 planes leave slabs of 2: a halo of 3 is refused by name.
        let s = Slabs::new(&g, 3).unwrap();
        let said = s.check_halo(3).unwrap_err().to_string();
        assert!(
            said.contains("2 z-planes") && said.contains("halo of 3") && said.contains("at most 2"),
            "{said}"
        );
    }
}
