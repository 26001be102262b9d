//! Seeded random, non-overlapping placement of straight filaments in the channel: random
//! sequential addition (a filament at a uniformly random position and orientation is kept when
//! it stays clear of the walls and of every filament placed before it, else drawn again).
//!
//! The volume fraction is the paper's (eq. volf): φ = n π d² L / (4 V) for n filaments of length
//! L and diameter d in a box of volume V (with L = 1, d/L = r_p: φ = n π r_p² / (4 V)).
//!
//! Pure numerics: filaments are straight rods here (one segment each), so the clearance between
//! two of them is the exact distance between their centrelines; a cell list over the rods'
//! midpoints (cells at least L + the clearance wide) keeps each trial O(1).

use crate::interactions::closest_points;
use crate::vec3::{add, dot, norm, scale, sub, V3};
use interfaces::scene::{Placement, Scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementSpec {
    pub count: usize,
    pub length: f64,
    pub diameter: f64,
    /// Box [L_x, L_y, L_z], periodic in x and z, walls at y = 0 and L_y.
    pub domain: [f64; 3],
    /// Smallest surface gap allowed between two filaments and between a filament and a wall
    /// (0: touching allowed, never overlapping).
    pub min_gap: f64,
    /// Smallest distance of the centreline from a wall besides d/2 + `min_gap` (the coupled
    /// filament's ghost markers must stay inside the channel).
    pub wall_clearance: f64,
    pub seed: u64,
    /// Trials allowed per filament on average before giving up.
    pub trials_per_filament: usize,
}

/// A straight filament: its first node and unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    pub start: V3,
    pub direction: V3,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    #[error("{what} is {value}; it must be {allowed}")]
    Invalid {
        what: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error(
        "volume fraction φ = {requested:.4} ({count} filaments) could not be reached: random \
         sequential addition placed {placed} filaments (φ = {reached:.4}) in {trials} trials; \
         lower the volume fraction or the minimum gap, or enlarge the box"
    )]
    Unreachable {
        requested: f64,
        count: usize,
        placed: usize,
        reached: f64,
        trials: usize,
    },
}

/// φ = n π d² L / (4 V), as the scene defines it.
pub use interfaces::scene::volume_fraction;

/// The number of filaments nearest to volume fraction φ.
pub fn count_for(phi: f64, length: f64, diameter: f64, domain: [f64; 3]) -> usize {
    (phi / volume_fraction(1, length, diameter, domain)).round() as usize
}

impl PlacementSpec {
    pub fn validate(&self) -> Result<(), PlacementError> {
        let checks = [
            ("length", self.length),
            ("diameter", self.diameter),
            ("domain[0]", self.domain[0]),
            ("domain[1]", self.domain[1]),
            ("domain[2]", self.domain[2]),
        ];
        for (what, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(PlacementError::Invalid {
                    what,
                    value,
                    allowed: "finite and > 0",
                });
            }
        }
        if !(self.min_gap.is_finite() && self.min_gap >= 0.0) {
            return Err(PlacementError::Invalid {
                what: "min_gap",
                value: self.min_gap,
                allowed: "finite and >= 0",
            });
        }
        if !(self.wall_clearance.is_finite() && self.wall_clearance >= 0.0) {
            return Err(PlacementError::Invalid {
                what: "wall_clearance",
                value: self.wall_clearance,
                allowed: "finite and >= 0",
            });
        }
        let wall = (0.5 * self.diameter + self.min_gap).max(self.wall_clearance);
        if self.domain[1] < 2.0 * wall {
            return Err(PlacementError::Invalid {
                what: "domain[1]",
                value: self.domain[1],
                allowed: "at least twice the clearance from the walls (d/2 + the minimum gap)",
            });
        }
        if self.trials_per_filament == 0 {
            return Err(PlacementError::Invalid {
                what: "trials_per_filament",
                value: 0.0,
                allowed: ">= 1",
            });
        }
        Ok(())
    }
}

/// Place `spec.count` filaments, or say how far random sequential addition got.
pub fn random_placement(spec: &PlacementSpec) -> Result<Vec<Placed>, PlacementError> {
    spec.validate()?;
    let [lx, ly, lz] = spec.domain;
    let (l, d) = (spec.length, spec.diameter);
    // Centrelines closer than this overlap (or come closer than the gap).
    let clear = d + spec.min_gap;
    // Centre of the cross-section at least this far from a wall.
    let wall = (0.5 * d + spec.min_gap).max(spec.wall_clearance);
    let reach = l + clear;
    let cells = [lx, ly, lz].map(|e| ((e / reach).floor() as usize).max(1));
    // Along a direction with fewer than three cells every cell is a neighbour; the images of a
    // box shorter than twice the reach are all checked.
    let images = |e: f64| -> &'static [f64] {
        if e < 2.0 * reach {
            &[-1.0, 0.0, 1.0]
        } else {
            &[0.0]
        }
    };
    let (images_x, images_z) = (images(lx), images(lz));
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); cells[0] * cells[1] * cells[2]];
    let cell_of = |m: V3| -> [usize; 3] {
        let index =
            |k: usize| ((m[k] / spec.domain[k] * cells[k] as f64) as usize).min(cells[k] - 1);
        [index(0), index(1), index(2)]
    };
    // Neighbour cells along x or z (periodic) and along y (bounded).
    let around = |i: usize, n: usize, periodic: bool| -> Vec<usize> {
        if n < 3 && periodic {
            (0..n).collect()
        } else if periodic {
            vec![(i + n - 1) % n, i, (i + 1) % n]
        } else {
            (i.saturating_sub(1)..(i + 2).min(n)).collect()
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut placed: Vec<Placed> = Vec::with_capacity(spec.count);
    let mut mids: Vec<V3> = Vec::with_capacity(spec.count);
    let budget = spec.count.saturating_mul(spec.trials_per_filament);
    let mut trials = 0;
    while placed.len() < spec.count {
        if trials >= budget {
            return Err(PlacementError::Unreachable {
                requested: volume_fraction(spec.count, l, d, spec.domain),
                count: spec.count,
                placed: placed.len(),
                reached: volume_fraction(placed.len(), l, d, spec.domain),
                trials,
            });
        }
        trials += 1;
        // Uniform direction on the sphere, uniform midpoint in the box.
        let (c, phi): (f64, f64) = (
            rng.gen_range(-1.0..1.0),
            rng.gen_range(0.0..std::f64::consts::TAU),
        );
        let s = (1.0 - c * c).sqrt();
        let e = [s * phi.cos(), c, s * phi.sin()];
        let m = [
            rng.gen_range(0.0..lx),
            rng.gen_range(0.0..ly),
            rng.gen_range(0.0..lz),
        ];
        let half = 0.5 * l * e[1].abs();
        if m[1] - half < wall || m[1] + half > ly - wall {
            continue;
        }
        let start = sub(m, scale(e, 0.5 * l));
        let end = add(start, scale(e, l));
        let [ix, iy, iz] = cell_of(m);
        let (xs, ys, zs) = (
            around(ix, cells[0], true),
            around(iy, cells[1], false),
            around(iz, cells[2], true),
        );
        let xs = &xs;
        let neighbourhood = zs.iter().flat_map(|&jz| {
            ys.iter().flat_map(move |&jy| {
                xs.iter()
                    .map(move |&jx| (jz * cells[1] + jy) * cells[0] + jx)
            })
        });
        let clashes = neighbourhood.into_iter().any(|cell| {
            grid[cell].iter().any(|&k| {
                let other = placed[k as usize];
                let (p, q) = (other.start, add(other.start, scale(other.direction, l)));
                let gap = sub(m, mids[k as usize]);
                let base = [lx * (gap[0] / lx).round(), 0.0, lz * (gap[2] / lz).round()];
                images_x.iter().any(|&sx| {
                    images_z.iter().any(|&sz| {
                        let shift = add(base, [sx * lx, 0.0, sz * lz]);
                        let (p, q) = (add(p, shift), add(q, shift));
                        let (u, v) = closest_points(start, end, p, q);
                        let r = sub(
                            add(p, scale(sub(q, p), v)),
                            add(start, scale(sub(end, start), u)),
                        );
                        dot(r, r) < clear * clear
                    })
                })
            })
        });
        if clashes {
            continue;
        }
        grid[(iz * cells[1] + iy) * cells[0] + ix].push(placed.len() as u32);
        mids.push(m);
        placed.push(Placed {
            start,
            direction: scale(e, 1.0 / norm(e)),
        });
    }
    Ok(placed)
}

/// The straight filaments of a scene: its explicit placements, or its random suspension
/// (starts brought into the periodic box).
pub fn resolve(scene: &Scene) -> Result<Vec<Placement>, PlacementError> {
    let Some(fs) = &scene.filaments else {
        return Ok(vec![]);
    };
    let (Some(sp), Some(fluid), Some(d)) = (&fs.suspension, &scene.fluid, fs.diameter) else {
        return Ok(fs.placement.clone());
    };
    let spec = PlacementSpec {
        count: fs.count(Some(fluid.size)),
        length: fs.length,
        diameter: d,
        domain: fluid.size,
        min_gap: sp.min_gap * d,
        wall_clearance: scene.dx().map_or(0.0, |dx| fs.ghost_radius * dx),
        seed: sp.seed,
        trials_per_filament: 1000,
    };
    let [lx, _, lz] = fluid.size;
    Ok(random_placement(&spec)?
        .into_iter()
        .map(|p| Placement {
            start: [
                p.start[0].rem_euclid(lx),
                p.start[1],
                p.start[2].rem_euclid(lz),
            ],
            direction: p.direction,
        })
        .collect())
}
