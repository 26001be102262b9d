//! The three-point regularised delta of Roma, Peskin & Berger (1999, J. Comput. Phys. 153, eq. 22):
//!
//! ```text
//!   φ(r) = (1 + √(1 - 3r²)) / 3              |r| ≤ 1/2
//!   φ(r) = (5 - 3|r| - √(1 - 3(1 - |r|)²)) / 6   1/2 ≤ |r| ≤ 3/2
//!   φ(r) = 0                                   otherwise
//! ```
//!
//! with r in grid units. Σ_i φ(s - i) = 1 and Σ_i (s - i) φ(s - i) = 0 for every s.

use crate::grid::Grid;
pub use interfaces::scene::WallStencil;

#[inline]
pub fn roma(r: f64) -> f64 {
    let a = r.abs();
    if a <= 0.5 {
        (1.0 + (1.0 - 3.0 * a * a).sqrt()) / 3.0
    } else if a <= 1.5 {
        let b = 1.0 - a;
        (5.0 - 3.0 * a - (1.0 - 3.0 * b * b).max(0.0).sqrt()) / 6.0
    } else {
        0.0
    }
}

/// The three grid points a marker touches along one axis, and their weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stencil1 {
    pub index: [usize; 3],
    pub weight: [f64; 3],
}

/// The three weights around the nearest point, from r = s - round(s) ∈ [-1/2, 1/2]:
/// the points at distances 1 + r, r and 1 - r share one square root q = √(1 - 3r²):
/// φ(r) = (1 + q)/3, φ(1 + r) = (2 - 3r - q)/6, φ(1 - r) = (2 + 3r - q)/6.
#[inline(always)]
fn three_weights(r: f64) -> [f64; 3] {
    let q = (1.0 - 3.0 * r * r).max(0.0).sqrt();
    [
        (2.0 - 3.0 * r - q) / 6.0,
        (1.0 + q) / 3.0,
        (2.0 + 3.0 * r - q) / 6.0,
    ]
}

/// What the kernel needs of the grid, with reciprocals precomputed so that no marker pays a
/// division.
#[derive(Debug, Clone, Copy)]
pub struct KernelGrid {
    n: [usize; 3],
    length: [f64; 3],
    inv_h: [f64; 3],
    wall: WallStencil,
}

impl KernelGrid {
    pub fn new(grid: &Grid, wall: WallStencil) -> KernelGrid {
        KernelGrid {
            n: [grid.nx, grid.ny, grid.nz],
            length: [grid.lx, grid.ly, grid.lz],
            inv_h: [1.0 / grid.dx(), 1.0 / grid.dy(), 1.0 / grid.dz()],
            wall,
        }
    }

    /// Cells along axis `a`.
    #[inline(always)]
    pub fn cells(&self, a: usize) -> usize {
        self.n[a]
    }

    /// 1 / Δ along axis `a`.
    #[inline(always)]
    pub fn inv_h(&self, a: usize) -> f64 {
        self.inv_h[a]
    }

    /// The stencils of coordinate `x` along periodic axis `a` (0 = x, 2 = z) for quantities on
    /// faces and at centres. Any real `x` is wrapped into the box.
    #[inline(always)]
    pub fn periodic(&self, a: usize, x: f64) -> [Stencil1; 2] {
        let (n, length) = (self.n[a], self.length[a]);
        let x = if (0.0..length).contains(&x) {
            x
        } else {
            x.rem_euclid(length)
        };
        let s = x * self.inv_h[a];
        [periodic_one(s, n), periodic_one(s - 0.5, n)]
    }

    /// The stencils of coordinate `y` between the walls for quantities on faces (v) and at
    /// centres (u, w). At centres the points beyond the walls are dropped and the remaining
    /// weights renormalised to sum to one, so that partition of unity, force conservation and
    /// the interpolation/spreading adjointness hold up to the walls (the first moment does not,
    /// within 1.5 cells of a wall). For face-located v the wall faces themselves are kept: there
    /// v = 0 is known, interpolation reads it, and the force spread onto a wall face is taken by
    /// the wall; the points beyond a wall are renormalised away as at centres
    /// ([`WallStencil::Renormalised`]) or taken as odd images of the faces inside
    /// ([`WallStencil::Image`], [`image_one`]).
    #[inline(always)]
    pub fn wall(&self, y: f64) -> [Stencil1; 2] {
        let n = self.n[1];
        let s = y * self.inv_h[1];
        let faces = match self.wall {
            WallStencil::Renormalised => wall_one(s, n),
            WallStencil::Image => image_one(s, n),
        };
        [faces, wall_one(s - 0.5, n - 1)]
    }
}

/// 1.5 · 2^52: adding it to a double in [-1/2, 2^51) gives a sum in [2^52, 2^53), where the spacing
/// of doubles is 1, so the double is rounded to an integer, which then sits in the low mantissa
/// bits. This is the nearest point c and its index without a saturating
/// float-to-int conversion (several instructions each, six per marker). At an exact tie either
/// neighbour serves: the point dropped there has weight zero.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// Nearest point of grid coordinate s ∈ [-1/2, 2^51), as (index, s - index).
#[inline(always)]
fn nearest(s: f64) -> (usize, f64) {
    let t = s + ROUND;
    ((t.to_bits() - ROUND.to_bits()) as usize, s - (t - ROUND))
}

/// Stencil at grid coordinate s ≥ -1/2 on a periodic axis of n points.
#[inline(always)]
fn periodic_one(s: f64, n: usize) -> Stencil1 {
    // c ∈ [0, n]; the points c - 1 .. c + 1 lie in [-1, n + 1] and wrap only near the seam.
    let (c, r) = nearest(s);
    let index = if c >= 1 && c + 1 < n {
        [c - 1, c, c + 1]
    } else {
        [(c + n - 1) % n, c % n, (c + 1) % n]
    };
    Stencil1 {
        index,
        weight: three_weights(r),
    }
}

/// Stencil of a face quantity at grid coordinate s ∈ [0, last] between wall faces 0 and `last`
/// on which it vanishes (v), with the point beyond a wall taken as the odd image of the face
/// as far inside: v(−j) = −v(j) about face 0, v(last + j) = −v(last − j) about face `last`.
///
/// Within half a cell of a wall (the only place a stencil reaches past it) the beyond point's
/// weight w_b is subtracted from the face inside, which is already in the stencil, so the
/// stencil keeps its three points; the interpolated v is then r v₁ exactly (r = s − c, v₁ the
/// face inside), 0 on the wall. The odd extension of a profile that vanishes on the wall and is
/// linear over the two cells next to it is that line, which the kernel interpolates exactly (its
/// first moment). The wall face itself, where v = 0 whatever its weight, takes 2 w_b more, so
/// that the weights still sum to one: a spread wall-normal force is conserved, the fluid given
/// its share and the wall the rest (`wall_absorbed_force`), as with the renormalised stencil.
#[inline(always)]
fn image_one(s: f64, last: usize) -> Stencil1 {
    let (c, r) = nearest(s);
    let mut weight = three_weights(r);
    let mut index = [c.wrapping_sub(1), c, c + 1];
    let beyond = if c == 0 {
        // Point −1 is the image of point 1 (index[2]).
        Some((0, 2))
    } else if c == last {
        // Point last + 1 is the image of point last − 1 (index[0]).
        Some((2, 0))
    } else {
        None
    };
    if let Some((b, inside)) = beyond {
        let w = weight[b];
        weight[inside] -= w;
        weight[1] += 2.0 * w;
        index[b] = 0;
        weight[b] = 0.0;
    }
    Stencil1 { index, weight }
}

/// Stencil at grid coordinate s ≥ -1/2 with valid points 0..=last (see [`KernelGrid::wall`]).
#[inline(always)]
fn wall_one(s: f64, last: usize) -> Stencil1 {
    let (c, r) = nearest(s);
    let mut weight = three_weights(r);
    let mut index = [c.wrapping_sub(1), c, c + 1];
    if c == 0 || c + 1 > last {
        let mut total = 0.0;
        for m in 0..3 {
            if index[m] <= last {
                total += weight[m];
            } else {
                index[m] = 0;
                weight[m] = 0.0;
            }
        }
        weight.iter_mut().for_each(|w| *w /= total);
    }
    Stencil1 { index, weight }
}
