//! Short-range interactions between filaments and with the walls (the paper's §2.3.2): the
//! lubrication correction of Lindström & Uesaka (2008) built from the Yamane (non-parallel) and
//! Kromkamp (parallel) cylinder forces, the Morse repulsion, optional friction. The result is
//! F^f, a force per unit length at every node, in the units of the filament equation.
//!
//! Geometry. Filaments are cylinders of diameter d around their segments. For two segments of
//! different filaments the closest points P (on a, parameter s) and Q (on b, parameter t) give
//! the centreline distance r = |Q − P|, the gap h = r − d, the unit normal n = (Q − P)/r, the
//! contact angle α between the axes and the gap rate ḣ = n·(v_Q − v_P) from the node velocities
//! (Xⁿ − Xⁿ⁻¹)/Δt. x and z are periodic (minimum image), y is bounded by the walls.
//!
//! Which pairs. Every segment a interacts with the closest segment of every other filament B in
//! range, with weight ½, and symmetrically every segment of B with the closest of A, so that a
//! parallel overlap of length ℓ receives the per-length force over ℓ once, and a crossing is
//! shared by the segments at it. No self-interaction (the paper's choice).
//!
//! Forces on a (on b: the opposite), per unit length, along n, acting at P:
//!
//! ```text
//!   lubrication   K(h) = min(K₁/Δs, K₂),  K₁ = 12/(Re sin α h),
//!                 K₂ = 4/(π Re r_p²) (A₀ + A₁ h/r)(h/r)^(−3/2),  A₀ = 3π√2/8, A₁ = 207π√2/160
//!                 F = (K(h) − K(h_a)) ḣ n   for h < h_a (zero, and continuous, at h ≥ h_a)
//!   repulsion     φ(r) = D_e [e^(−2a(r−r_e)) − 2e^(−a(r−r_e))],  F = π d φ'(r) n   for r < r_e
//!   friction      |F| = μ_f |F_repulsion| against the tangential relative velocity (off by default)
//! ```
//!
//! The force on the segment (per length × Δs) goes to its nodes with weights 1 − s and s, divided
//! by each node's share of length: total force and total torque of every pair are zero to
//! round-off (the force is central and the distribution linear). Walls are cylinders of infinite
//! radius with the equivalent radius r_eq = r/2, per node: h = y − r (or L_y − y − r), sin α the
//! tangent's component normal to the wall, and the repulsion with r_e − d/2 for the node's
//! centre.

use crate::error::FilamentError;
use crate::filament::Filament;
use crate::vec3::{add, dot, norm, scale, sub, V3};

/// A₀ and A₁ of the Kromkamp et al. (2005) parallel-cylinder force.
pub const KROMKAMP_A0: f64 = 3.0 * std::f64::consts::PI * std::f64::consts::SQRT_2 / 8.0;
pub const KROMKAMP_A1: f64 = 207.0 * std::f64::consts::PI * std::f64::consts::SQRT_2 / 160.0;

/// The Morse repulsion φ(r) = D_e [e^(−2a(r−r_e)) − 2e^(−a(r−r_e))] (Liu & Wu 2004, the
/// paper's eq. morse), applied below the cut-off r_e only, where it repels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Morse {
    /// D_e, force per unit area times length. The paper gives no value (and reports its results
    /// insensitive to it); this project's default is 1e-3, which with the default width stores
    /// π d D_e (e^(a(r_e−d)) − 1)² ≈ 0.56 per unit length between the cut-off and contact
    /// (d = 1/16): enough to stop two filaments meeting at a relative speed of 1.5 γ̇L.
    pub strength: f64,
    /// a, 1/length. Default 16/d (this project's choice): the potential varies over d/16, a
    /// quarter of the activation gap, so it is felt only close to contact.
    pub width: f64,
    /// r_e, centreline distance (default 1.25 d: repulsion from a gap of d/4, where the
    /// lubrication correction starts).
    pub cutoff: f64,
}

/// Every coefficient of the interactions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InteractionParams {
    /// Filament diameter d.
    pub diameter: f64,
    /// Reynolds number of the fluid (the lubrication forces scale with 1/Re).
    pub reynolds: f64,
    /// r_p = L/d of eq. kromkamp.
    pub aspect_ratio: f64,
    /// Lubrication on (default) or off.
    pub lubrication: bool,
    /// h_a: the correction acts below this gap (default d/4, the paper's; it reports d changes
    /// the viscosity by < 1.5%).
    pub activation_gap: f64,
    /// The repulsion; `None` switches it off.
    pub repulsion: Option<Morse>,
    /// Skin of the pair list (a Verlet list, this project's choice): the list holds the
    /// segment pairs closer than the range plus the skin and is rebuilt once the nodes may
    /// have closed in by the skin ([`Interactions::search`]); 0 rebuilds it every step.
    /// Default d/4.
    pub skin: f64,
    /// γ̇ of the imposed shear u = γ̇ y x̂ (0: none): the part of the nodes' motion it explains
    /// moves neighbours apart only as fast as their y-distance times γ̇, so the pair list
    /// lasts as long as the nodes' motion relative to it allows, not their speed at the walls.
    pub shear_rate: f64,
    /// μ_f of eq. friction (default 0: off, as in the paper).
    pub friction: f64,
    /// Box [L_x, L_y, L_z]: periodic in x and z when `periodic`; walls at y = 0 and L_y when
    /// `walls`. Without either (a scene without fluid) the search covers the filaments' own
    /// extent.
    pub domain: [f64; 3],
    pub periodic: bool,
    pub walls: bool,
}

impl InteractionParams {
    /// The paper's choices for filaments of diameter `d`, aspect ratio `r_p` at Reynolds number
    /// `re` in the box `domain` with walls.
    pub fn paper(d: f64, r_p: f64, re: f64, domain: [f64; 3]) -> InteractionParams {
        InteractionParams {
            diameter: d,
            reynolds: re,
            aspect_ratio: r_p,
            lubrication: true,
            activation_gap: 0.25 * d,
            repulsion: Some(Morse {
                strength: 1e-3,
                width: 16.0 / d,
                cutoff: 1.25 * d,
            }),
            skin: 0.25 * d,
            shear_rate: 0.0,
            friction: 0.0,
            domain,
            periodic: true,
            walls: true,
        }
    }

    pub fn validate(&self) -> Result<(), FilamentError> {
        let positive = [
            ("interactions.diameter", self.diameter),
            ("interactions.reynolds", self.reynolds),
            ("interactions.aspect_ratio", self.aspect_ratio),
            ("interactions.activation_gap", self.activation_gap),
            ("interactions.domain[0]", self.domain[0]),
            ("interactions.domain[1]", self.domain[1]),
            ("interactions.domain[2]", self.domain[2]),
        ];
        for (what, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(FilamentError::InvalidInteraction {
                    what,
                    value,
                    allowed: "finite and > 0",
                });
            }
        }
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return Err(FilamentError::InvalidInteraction {
                what: "interactions.skin",
                value: self.skin,
                allowed: "finite and >= 0",
            });
        }
        if !self.shear_rate.is_finite() {
            return Err(FilamentError::InvalidInteraction {
                what: "interactions.shear_rate",
                value: self.shear_rate,
                allowed: "finite",
            });
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(FilamentError::InvalidInteraction {
                what: "interactions.friction",
                value: self.friction,
                allowed: "finite and >= 0",
            });
        }
        if let Some(m) = self.repulsion {
            for (what, value) in [
                ("interactions.repulsion.strength", m.strength),
                ("interactions.repulsion.width", m.width),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(FilamentError::InvalidInteraction {
                        what,
                        value,
                        allowed: "finite and >= 0",
                    });
                }
            }
            if !(m.cutoff.is_finite() && m.cutoff > self.diameter) {
                return Err(FilamentError::InvalidInteraction {
                    what: "interactions.repulsion.cutoff",
                    value: m.cutoff,
                    allowed: "finite and > the diameter (it is a centreline distance)",
                });
            }
        }
        Ok(())
    }

    /// Largest centreline distance at which anything acts.
    pub fn range(&self) -> f64 {
        let lub = if self.lubrication {
            self.diameter + self.activation_gap
        } else {
            0.0
        };
        let rep = self.repulsion.map_or(0.0, |m| m.cutoff);
        lub.max(rep)
    }

    /// K(h) = min(K₁/Δs, K₂) for a pair of cylinders of radius `radius` at gap h > 0 and
    /// sin α, for segments of length Δs.
    pub fn lubrication_coefficient(&self, h: f64, sin_alpha: f64, ds: f64, radius: f64) -> f64 {
        let re = self.reynolds;
        let k1 = if sin_alpha > 0.0 {
            12.0 / (re * sin_alpha * h) / ds
        } else {
            f64::INFINITY
        };
        let x = h / radius;
        let k2 = 4.0 / (std::f64::consts::PI * re * self.aspect_ratio * self.aspect_ratio)
            * (KROMKAMP_A0 + KROMKAMP_A1 * x)
            / (x * x.sqrt());
        k1.min(k2)
    }

    /// The correction's coefficient K(h) − K(h_a) (zero at and beyond h_a).
    pub fn correction_coefficient(&self, h: f64, sin_alpha: f64, ds: f64, radius: f64) -> f64 {
        if !self.lubrication || h >= self.activation_gap {
            return 0.0;
        }
        let h = h.max(MIN_GAP_FRACTION * radius);
        self.lubrication_coefficient(h, sin_alpha, ds, radius)
            - self.lubrication_coefficient(self.activation_gap, sin_alpha, ds, radius)
    }

    /// π d φ'(r) of the repulsion at centreline distance r with cut-off `cutoff` (≤ 0 below the
    /// cut-off, 0 above it).
    pub fn repulsion_slope(&self, r: f64, cutoff: f64) -> f64 {
        match self.repulsion {
            Some(m) if r < cutoff => {
                let x = (-m.width * (r - cutoff)).exp();
                std::f64::consts::PI * self.diameter * 2.0 * m.width * m.strength * (x - x * x)
            }
            _ => 0.0,
        }
    }
}

/// Index of the neighbour `d` ∈ {−1, 0, 1} of cell `i` of `n` along a direction, and the number
/// of periods its image is shifted by (wrapped when `wraps`, none past the ends otherwise).
fn neighbour(i: usize, d: i64, n: usize, wraps: bool) -> Option<(usize, i64)> {
    let j = i as i64 + d;
    if (0..n as i64).contains(&j) {
        Some((j as usize, 0))
    } else if wraps {
        // Past the high end the neighbour is cell 0 of the next period: its image lies one
        // period further on (+1); past the low end, one period back (−1).
        Some((j.rem_euclid(n as i64) as usize, if j < 0 { -1 } else { 1 }))
    } else {
        None
    }
}

/// Gaps below this fraction of the radius are taken at it in the lubrication force (an overlap
/// is reported in the diagnostics, never turned into an infinite force).
pub const MIN_GAP_FRACTION: f64 = 1e-3;

/// Closest points of the segments p1–q1 and p2–q2: parameters (s, t) in [0, 1]. For (nearly)
/// parallel segments the middle of their overlap is taken, so that the force acts there.
pub fn closest_points(p1: V3, q1: V3, p2: V3, q2: V3) -> (f64, f64) {
    let (d1, d2, r) = (sub(q1, p1), sub(q2, p2), sub(p1, p2));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let clamp = |v: f64| v.clamp(0.0, 1.0);
    let eps = 1e-30;
    if a <= eps && e <= eps {
        return (0.0, 0.0);
    }
    if a <= eps {
        return (0.0, clamp(f / e));
    }
    let c = dot(d1, r);
    if e <= eps {
        return (clamp(-c / a), 0.0);
    }
    let b = dot(d1, d2);
    let denom = a * e - b * b;
    let s = if denom > 1e-12 * a * e {
        clamp((b * f - c * e) / denom)
    } else {
        // Parallel: the middle of the overlap of b's projection on a.
        let (u0, u1) = (-c / a, (b - c) / a);
        let (lo, hi) = (clamp(u0.min(u1)), clamp(u0.max(u1)));
        0.5 * (lo + hi)
    };
    let t = (b * s + f) / e;
    if t < 0.0 {
        (clamp(-c / a), 0.0)
    } else if t > 1.0 {
        (clamp((b - c) / a), 1.0)
    } else {
        (s, t)
    }
}

fn lerp(a: V3, b: V3, s: f64) -> V3 {
    add(a, scale(sub(b, a), s))
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The centre of length of a filament's nodes `x` (equally spaced): each node weighted by its
/// share of length, Δs inside and Δs/2 at the ends, as the filament's markers are.
fn centre_of_length(x: &[V3]) -> V3 {
    let m = x.len();
    let mut c = [0.0; 3];
    for (i, xi) in x.iter().enumerate() {
        let w = if i == 0 || i == m - 1 { 0.5 } else { 1.0 };
        c = add(c, scale(*xi, w));
    }
    scale(c, 1.0 / (m as f64 - 1.0).max(1.0))
}

/// What the forces need of a segment besides its ends: the filament's Δs, 1/(length share)
/// of its two nodes (Δs inside, Δs/2 at a filament's end), its first node (global).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SegmentInfo {
    ds: f64,
    inv_share: [f64; 2],
    node: u32,
}

/// A pair of segments (global indices) within range, with the image shift that brings b next
/// to a, their closest points and distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPair {
    pub a: usize,
    pub b: usize,
    pub shift: V3,
    pub s: f64,
    pub t: f64,
    pub distance: f64,
}

/// What one evaluation found.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InteractionReport {
    /// Segment pairs within range, and in the pair list (within range plus the skin).
    pub pairs: usize,
    pub listed: usize,
    /// Whether the last search rebuilt the pair list.
    pub rebuilt: bool,
    /// Acting pairs with a lubrication correction, with repulsion; (node, wall) contacts.
    pub lubricated: usize,
    pub repelled: usize,
    pub wall_contacts: usize,
    /// Smallest gap between filaments (+∞ when none in range) and to a wall.
    pub min_gap: f64,
    pub min_wall_gap: f64,
    /// Pairs whose gap was ≤ 0 (overlap).
    pub overlaps: usize,
    /// Distinct pairs of filaments closer than the activation gap h_a somewhere (whether the
    /// lubrication correction is on or not: the range in which it would act).
    pub contact_filaments: usize,
    /// The acting segment pairs with 0 < h < h_a, by quarter of h_a (`[0]`: h < h_a/4, ...,
    /// `[3]`: 3h_a/4 ≤ h < h_a); with `overlaps`, the distribution of the gaps within h_a.
    pub gap_quarters: [usize; 4],
    /// The stress the filament pairs' forces carry from one filament's centre to the other's,
    /// xy component: −Σ_pairs F_x (c_a − c_b)_y over the pairs (F on a, −F on b; c the
    /// filaments' centres of length, b's moved by the pair's image shift), for the repulsion
    /// (with the friction, `[0]`) and the lubrication correction (`[1]`), in the units of the
    /// forces times length. A filament's stresslet about its own centre leaves out its net
    /// force's moment about the channel; without inertia that net force is the pair forces',
    /// so these are what the filaments' stresslets miss of the momentum balance (the walls'
    /// forces are normal to them and carry no x-force).
    pub centre_virial_xy: [f64; 2],
}

/// The neighbour search and the forces, with their buffers (nothing allocated per step once
/// warm).
#[derive(Debug, Clone)]
pub struct Interactions {
    params: InteractionParams,
    /// Segment endpoints (global segment k = filament f, segment i), filament of each, and what
    /// the forces need (its nodes' velocities are in `node_vel`).
    seg: Vec<(V3, V3)>,
    /// Node velocities (Xⁿ − Xⁿ⁻¹)/Δt, all filaments one after another.
    node_vel: Vec<V3>,
    /// Every filament's centre of length (nodes weighted by their share of length).
    centres: Vec<V3>,
    owner: Vec<u32>,
    info: Vec<SegmentInfo>,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_fill: Vec<u32>,
    /// Item ranges of a cell's neighbourhood, with their image shifts.
    ranges: Vec<(usize, usize, V3)>,
    cells: [usize; 3],
    origin: [f64; 3],
    cell_size: [f64; 3],
    pairs: Vec<SegmentPair>,
    /// The pair list: pairs closer than the range plus the skin when it was built, at the node
    /// positions `reference`; how often it was built, and whether by the last search.
    list: Vec<SegmentPair>,
    list_scratch: Vec<SegmentPair>,
    sort_start: Vec<u32>,
    sort_fill: Vec<u32>,
    reference: Vec<V3>,
    /// Time since the list was built (the steps searched since, each of the Δt passed to the
    /// search before it), and the Δt of the last search.
    elapsed: f64,
    last_dt: f64,
    rebuilds: u64,
    rebuilt: bool,
    sorted_mid: Vec<V3>,
    sorted_offset: Vec<V3>,
    sorted_wrapped: Vec<V3>,
    sorted_owner: Vec<u32>,
    side_start: Vec<u32>,
    side_fill: Vec<u32>,
    side_items: Vec<(f64, u32, u32)>,
    weight: Vec<f64>,
    /// The filament pairs closer than h_a found by the last evaluation (sorted, distinct).
    contact_pairs: Vec<(u32, u32)>,
}

impl Interactions {
    pub fn new(params: InteractionParams) -> Result<Interactions, FilamentError> {
        params.validate()?;
        Ok(Interactions {
            params,
            seg: vec![],
            node_vel: vec![],
            centres: vec![],
            owner: vec![],
            info: vec![],
            cell_of: vec![],
            cell_start: vec![],
            cell_items: vec![],
            cell_fill: vec![],
            ranges: Vec::with_capacity(18),
            cells: [1; 3],
            origin: [0.0; 3],
            cell_size: [1.0; 3],
            pairs: vec![],
            list: vec![],
            list_scratch: vec![],
            sort_start: vec![],
            sort_fill: vec![],
            reference: vec![],
            elapsed: 0.0,
            last_dt: 0.0,
            rebuilds: 0,
            rebuilt: false,
            sorted_mid: vec![],
            sorted_offset: vec![],
            sorted_wrapped: vec![],
            sorted_owner: vec![],
            side_start: vec![],
            side_fill: vec![],
            contact_pairs: vec![],
            side_items: vec![],
            weight: vec![],
        })
    }

    pub fn params(&self) -> &InteractionParams {
        &self.params
    }

    /// The pairs found by the last search.
    pub fn pairs(&self) -> &[SegmentPair] {
        &self.pairs
    }

    /// Minimum-image shift (in x and z) bringing point `b` nearest to point `a`.
    fn image_shift(&self, a: V3, b: V3) -> V3 {
        if !self.params.periodic {
            return [0.0; 3];
        }
        let [lx, _, lz] = self.params.domain;
        let d = sub(a, b);
        [lx * (d[0] / lx).round(), 0.0, lz * (d[2] / lz).round()]
    }

    /// Load the segments and node velocities of `filaments` (step Δt).
    fn load(&mut self, filaments: &[Filament], dt: f64) {
        self.seg.clear();
        self.node_vel.clear();
        self.centres.clear();
        self.owner.clear();
        self.info.clear();
        let mut node = 0;
        for (k, f) in filaments.iter().enumerate() {
            let (x, x1) = (f.positions(), f.previous_positions());
            node += x.len();
            let v = |j: usize| scale(sub(x[j], x1[j]), 1.0 / dt);
            self.node_vel.extend((0..x.len()).map(v));
            let (m, ds) = (x.len(), f.spacing());
            self.centres.push(centre_of_length(x));
            let inv_share = |j: usize| {
                if j == 0 || j == m - 1 {
                    2.0 / ds
                } else {
                    1.0 / ds
                }
            };
            for i in 0..m - 1 {
                self.seg.push((x[i], x[i + 1]));
                self.owner.push(k as u32);
                self.info.push(SegmentInfo {
                    ds,
                    inv_share: [inv_share(i), inv_share(i + 1)],
                    node: (node - m + i) as u32,
                });
            }
        }
    }

    /// Segment pairs of different filaments whose centrelines come closer than the range: from
    /// the pair list (a Verlet list), rebuilt by the cell-list search when the nodes may have
    /// closed in by the skin since it was built ([`Interactions::list_is_stale`]). O(N)
    /// either way. Called once a step, with the positions of the step's start and its Δt.
    pub fn search(&mut self, filaments: &[Filament], dt: f64) {
        self.load(filaments, dt);
        self.pairs.clear();
        self.elapsed += self.last_dt;
        self.last_dt = dt;
        self.rebuilt = self.list_is_stale(filaments);
        if self.rebuilt {
            self.elapsed = 0.0;
            self.build_list();
            self.sort_list();
            self.reference.clear();
            for f in filaments {
                self.reference.extend_from_slice(f.positions());
            }
            self.rebuilds += 1;
        }
        // Every listed pair at the current positions, computed as the brute force does.
        let range = self.params.range();
        for q in &self.list {
            let (pa, qa) = self.seg[q.a];
            let (pb, qb) = self.seg[q.b];
            let (pb, qb) = (add(pb, q.shift), add(qb, q.shift));
            let (s, t) = closest_points(pa, qa, pb, qb);
            let distance = norm(sub(lerp(pb, qb, t), lerp(pa, qa, s)));
            if distance < range {
                self.pairs.push(SegmentPair {
                    s,
                    t,
                    distance,
                    ..*q
                });
            }
        }
    }

    /// Whether the pair list must be rebuilt: never built, other filaments, no skin, or two
    /// segments may have closed in by the skin since. With R the range, γ̇ the shear rate, t
    /// the time since the build, e_i = X_i − X_i⁰ − γ̇ t y_i⁰ x̂ each node's displacement less
    /// the shear's, and E half the diagonal of the box that holds every e_i (so that
    /// |e_a − e_b| ≤ 2E, whatever common translation the nodes share): every point of a
    /// segment moves as a convex combination of its nodes, so two points' distance changes by
    /// at most γ̇ t |Δy⁰| + 2E; two points within range now have |Δy⁰| < R + 2E; a pair not
    /// listed (farther than R + skin at the build) is therefore out of range while
    /// γ̇ t (R + 2E) + 2E < skin.
    fn list_is_stale(&self, filaments: &[Filament]) -> bool {
        let skin = self.params.skin;
        let nodes: usize = filaments.iter().map(Filament::nodes).sum();
        if self.rebuilds == 0 || skin == 0.0 || nodes != self.reference.len() {
            return true;
        }
        let shift = self.params.shear_rate * self.elapsed;
        let mut reference = self.reference.iter();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for x in filaments.iter().flat_map(|f| f.positions()) {
            let r = reference.next().expect("one reference per node");
            let mut d = sub(*x, *r);
            d[0] -= shift * r[1];
            for k in 0..3 {
                lo[k] = lo[k].min(d[k]);
                hi[k] = hi[k].max(d[k]);
            }
        }
        let half = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
        let e = dot(half, half).sqrt();
        // A NaN position (a diverged filament) rebuilds too.
        let closing = shift.abs() * (self.params.range() + 2.0 * e) + 2.0 * e;
        closing.is_nan() || closing >= skin
    }

    /// Mark the pair list stale: the next search rebuilds it.
    pub fn invalidate(&mut self) {
        self.reference.clear();
    }

    /// The list in canonical order (a, then b), so that the pairs, and so the sums of the
    /// forces, do not depend on when it was built (a restored run repeats the original): a
    /// counting sort by a, then each a's few pairs by b.
    fn sort_list(&mut self) {
        let n = self.seg.len();
        self.sort_start.clear();
        self.sort_start.resize(n + 1, 0);
        for p in &self.list {
            self.sort_start[p.a + 1] += 1;
        }
        for g in 0..n {
            self.sort_start[g + 1] += self.sort_start[g];
        }
        let Some(&first) = self.list.first() else {
            return;
        };
        self.list_scratch.clear();
        self.list_scratch.resize(self.list.len(), first);
        self.sort_fill.clear();
        self.sort_fill.extend_from_slice(&self.sort_start[..n]);
        for p in &self.list {
            self.list_scratch[self.sort_fill[p.a] as usize] = *p;
            self.sort_fill[p.a] += 1;
        }
        for g in 0..n {
            let (lo, hi) = (self.sort_start[g] as usize, self.sort_start[g + 1] as usize);
            if hi - lo > 1 {
                self.list_scratch[lo..hi].sort_unstable_by_key(|p| p.b);
            }
        }
        std::mem::swap(&mut self.list, &mut self.list_scratch);
    }

    /// Times the pair list was built.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// The cell-list search over segment midpoints (periodic in x and z): every pair of
    /// segments of different filaments closer than the range plus the skin, into `list`.
    fn build_list(&mut self) {
        self.list.clear();
        let n = self.seg.len();
        if n == 0 {
            return;
        }
        let range = self.params.range() + self.params.skin;
        // Midpoints farther apart than the range plus both half-lengths cannot be in range:
        // the longest segment as it is (stretched by the inextensibility error), not Δs.
        let len_max = self
            .seg
            .iter()
            .fold(0.0_f64, |m, (p, q)| {
                let d = sub(*q, *p);
                m.max(dot(d, d))
            })
            .sqrt();
        let reach = len_max + range;
        // The extent of the cell grid: the periodic box in x and z and the walls in y, or the
        // midpoints' own extent along a direction without them.
        let mut lo = [0.0; 3];
        let mut extent = self.params.domain;
        let bounded = [
            self.params.periodic,
            self.params.walls,
            self.params.periodic,
        ];
        for k in 0..3 {
            if !bounded[k] {
                let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
                for (p, q) in &self.seg {
                    let m = 0.5 * (p[k] + q[k]);
                    a = a.min(m);
                    b = b.max(m);
                }
                lo[k] = a;
                extent[k] = (b - a).max(reach);
            }
        }
        for k in 0..3 {
            self.cells[k] = ((extent[k] / reach).floor() as usize).clamp(1, 1 << 10);
            self.cell_size[k] = extent[k] / self.cells[k] as f64;
        }
        self.origin = lo;
        let periodic = self.params.periodic;
        let (lx, lz) = (extent[0], extent[2]);
        let [cx, cy, cz] = self.cells;
        let count = cx * cy * cz;
        let cell_index = |p: V3, size: [f64; 3], o: [f64; 3]| -> [usize; 3] {
            let wrap = |v: f64, l: f64| {
                if periodic {
                    v - l * (v / l).floor()
                } else {
                    v
                }
            };
            let ix = (((wrap(p[0], lx) - o[0]) / size[0]).max(0.0) as usize).min(cx - 1);
            let iy = (((p[1] - o[1]) / size[1]).max(0.0) as usize).min(cy - 1);
            let iz = (((wrap(p[2], lz) - o[2]) / size[2]).max(0.0) as usize).min(cz - 1);
            [ix, iy, iz]
        };
        // Counting sort of the segments by cell.
        self.cell_of.clear();
        self.cell_start.clear();
        self.cell_start.resize(count + 1, 0);
        for (a, b) in &self.seg {
            let [ix, iy, iz] = cell_index(scale(add(*a, *b), 0.5), self.cell_size, self.origin);
            let c = (iz * cy + iy) * cx + ix;
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..count {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start[..count]);
        for (k, &c) in self.cell_of.iter().enumerate() {
            self.cell_items[self.cell_fill[c as usize] as usize] = k as u32;
            self.cell_fill[c as usize] += 1;
        }
        // Segments in cell order, with their midpoints and owners side by side.
        self.sorted_mid.clear();
        self.sorted_mid.extend(self.cell_items.iter().map(|&k| {
            let (p, q) = self.seg[k as usize];
            scale(add(p, q), 0.5)
        }));
        // How far each segment lies from the box's own image (filaments are not wrapped), and
        // the midpoints brought into the box, with the owners, in cell order.
        self.sorted_offset.clear();
        self.sorted_offset.extend(self.sorted_mid.iter().map(|m| {
            if periodic {
                [lx * (m[0] / lx).floor(), 0.0, lz * (m[2] / lz).floor()]
            } else {
                [0.0; 3]
            }
        }));
        self.sorted_wrapped.clear();
        self.sorted_wrapped.extend(
            self.sorted_mid
                .iter()
                .zip(&self.sorted_offset)
                .map(|(m, o)| sub(*m, *o)),
        );
        self.sorted_owner.clear();
        self.sorted_owner
            .extend(self.cell_items.iter().map(|&k| self.owner[k as usize]));
        // Cell by cell against the cells of its neighbourhood (each neighbour once, with the
        // periodic shift of its image), pairs counted once (b after a in cell order).
        let reach2 = reach * reach;
        let (period_x, period_z) = (lx, lz);
        // With fewer than three cells along a periodic direction a neighbour cell can be
        // reached both ways: then every pair is tested, with the image taken per pair (a box
        // that small holds few segments).
        let exact_shift = periodic && (cx < 3 || cz < 3);
        let (items, mids, offsets) = (
            &self.cell_items[..],
            &self.sorted_mid[..],
            &self.sorted_offset[..],
        );
        let (wrapped, owners) = (&self.sorted_wrapped[..], &self.sorted_owner[..]);
        let (seg, starts) = (&self.seg[..], &self.cell_start[..]);
        let pairs = &mut self.list;
        let image = |a: V3, b: V3| {
            let d = sub(a, b);
            [
                period_x * (d[0] / period_x).round(),
                0.0,
                period_z * (d[2] / period_z).round(),
            ]
        };
        // Ranges of the sorted items in the neighbourhood of a cell, each with the periodic
        // shift of its image: a row of three cells along x is one contiguous range (two where
        // it wraps around the seam).
        let ranges = &mut self.ranges;
        for c in 0..count {
            let (lo_c, hi_c) = (starts[c] as usize, starts[c + 1] as usize);
            if lo_c == hi_c {
                continue;
            }
            ranges.clear();
            if exact_shift {
                ranges.push((0, n, [0.0; 3]));
            } else {
                let (ix, iy, iz) = (c % cx, (c / cx) % cy, c / (cx * cy));
                for dz in [-1_i64, 0, 1] {
                    let Some((jz, sz)) = neighbour(iz, dz, cz, periodic) else {
                        continue;
                    };
                    for dy in [-1_i64, 0, 1] {
                        let Some((jy, _)) = neighbour(iy, dy, cy, false) else {
                            continue;
                        };
                        let row = (jz * cy + jy) * cx;
                        let shift_z = sz as f64 * period_z;
                        let span = |first: usize, last: usize, sx: i64| {
                            (
                                starts[row + first] as usize,
                                starts[row + last + 1] as usize,
                                [sx as f64 * period_x, 0.0, shift_z],
                            )
                        };
                        let (x0, x1) = (ix.saturating_sub(1), (ix + 1).min(cx - 1));
                        ranges.push(span(x0, x1, 0));
                        if periodic && ix == 0 {
                            ranges.push(span(cx - 1, cx - 1, -1));
                        }
                        if periodic && ix == cx - 1 {
                            ranges.push(span(0, 0, 1));
                        }
                    }
                }
            }
            for ka in lo_c..hi_c {
                let a = items[ka] as usize;
                let (ma, off_a, owner_a) = (mids[ka], offsets[ka], owners[ka]);
                let (pa, qa) = seg[a];
                for &(lo, hi, cell_shift) in ranges.iter() {
                    // b after a in the sorted order: each pair once.
                    let first = lo.max(ka + 1);
                    if first >= hi {
                        continue;
                    }
                    let wa_cell = sub(wrapped[ka], cell_shift);
                    let base = add(cell_shift, off_a);
                    for kb in first..hi {
                        if owners[kb] == owner_a {
                            continue;
                        }
                        let shift = if exact_shift {
                            let shift = image(ma, mids[kb]);
                            let gap = sub(ma, add(mids[kb], shift));
                            if dot(gap, gap) > reach2 {
                                continue;
                            }
                            shift
                        } else {
                            // |(m_a − o_a) − (m_b − o_b) − cell shift|, on the wrapped midpoints.
                            let gap = sub(wa_cell, wrapped[kb]);
                            if dot(gap, gap) > reach2 {
                                continue;
                            }
                            sub(base, offsets[kb])
                        };
                        let b = items[kb] as usize;
                        let (pb, qb) = seg[b];
                        let (pb, qb) = (add(pb, shift), add(qb, shift));
                        let (s, t) = closest_points(pa, qa, pb, qb);
                        let distance = norm(sub(lerp(pb, qb, t), lerp(pa, qa, s)));
                        if distance < range {
                            // Keep a before b in global order, as the brute force does.
                            pairs.push(if a < b {
                                SegmentPair {
                                    a,
                                    b,
                                    shift,
                                    s,
                                    t,
                                    distance,
                                }
                            } else {
                                SegmentPair {
                                    a: b,
                                    b: a,
                                    shift: scale(shift, -1.0),
                                    s: t,
                                    t: s,
                                    distance,
                                }
                            });
                        }
                    }
                }
            }
        }
    }

    /// The same pairs by checking every pair of segments (for tests: O(N²)).
    pub fn search_brute_force(&mut self, filaments: &[Filament], dt: f64) {
        self.load(filaments, dt);
        self.pairs.clear();
        // The next search builds its list afresh.
        self.list.clear();
        self.reference.clear();
        self.rebuilt = false;
        let range = self.params.range();
        for a in 0..self.seg.len() {
            for b in a + 1..self.seg.len() {
                if self.owner[a] == self.owner[b] {
                    continue;
                }
                let (pa, qa) = self.seg[a];
                let (pb, qb) = self.seg[b];
                let shift = self.image_shift(scale(add(pa, qa), 0.5), scale(add(pb, qb), 0.5));
                let (pb, qb) = (add(pb, shift), add(qb, shift));
                let (s, t) = closest_points(pa, qa, pb, qb);
                let distance = norm(sub(lerp(pb, qb, t), lerp(pa, qa, s)));
                if distance < range {
                    self.pairs.push(SegmentPair {
                        a,
                        b,
                        shift,
                        s,
                        t,
                        distance,
                    });
                }
            }
        }
    }

    /// F^f per unit length at every node (all filaments, one after another) from the pairs of
    /// the last [`Interactions::search`] and the walls. `forces` is overwritten.
    pub fn forces(&mut self, filaments: &[Filament], forces: &mut [V3]) -> InteractionReport {
        let p = self.params;
        let (d, r) = (p.diameter, 0.5 * p.diameter);
        forces.fill([0.0; 3]);
        self.contact_pairs.clear();
        let mut report = InteractionReport {
            pairs: self.pairs.len(),
            listed: self.list.len(),
            rebuilt: self.rebuilt,
            min_gap: f64::INFINITY,
            min_wall_gap: f64::INFINITY,
            ..InteractionReport::default()
        };
        // The closest segment of every other filament, for each segment: side (a, filament of b)
        // and side (b, filament of a), each with weight ½ (ties: the lower pair). The pairs are
        // in (a, b) order, so a segment's pairs with one filament are consecutive on side a; on
        // side b they are gathered per b (CSR, in pair order: again consecutive per filament of
        // a). One pass each: linear in the number of pairs.
        let (pairs, owner) = (&self.pairs, &self.owner);
        debug_assert!(pairs
            .windows(2)
            .all(|w| (w[0].a, w[0].b) < (w[1].a, w[1].b)));
        self.weight.clear();
        self.weight.resize(pairs.len(), 0.0);
        let mut k = 0;
        while k < pairs.len() {
            let (a, fb) = (pairs[k].a, owner[pairs[k].b]);
            let mut best = k;
            let mut j = k + 1;
            while j < pairs.len() && pairs[j].a == a && owner[pairs[j].b] == fb {
                if pairs[j].distance < pairs[best].distance {
                    best = j;
                }
                j += 1;
            }
            self.weight[best] += 0.5;
            k = j;
        }
        let nseg = self.seg.len();
        self.side_start.clear();
        self.side_start.resize(nseg + 1, 0);
        for q in pairs {
            self.side_start[q.b + 1] += 1;
        }
        for g in 0..nseg {
            self.side_start[g + 1] += self.side_start[g];
        }
        // Side b's entries: (distance, pair, filament of a).
        self.side_items.clear();
        self.side_items.resize(pairs.len(), (0.0, 0, 0));
        self.side_fill.clear();
        self.side_fill.extend_from_slice(&self.side_start[..nseg]);
        for (k, q) in pairs.iter().enumerate() {
            self.side_items[self.side_fill[q.b] as usize] = (q.distance, k as u32, owner[q.a]);
            self.side_fill[q.b] += 1;
        }
        for g in 0..nseg {
            let list =
                &self.side_items[self.side_start[g] as usize..self.side_start[g + 1] as usize];
            let mut i = 0;
            while i < list.len() {
                let mut best = i;
                let mut j = i + 1;
                while j < list.len() && list[j].2 == list[i].2 {
                    if list[j].0 < list[best].0 {
                        best = j;
                    }
                    j += 1;
                }
                self.weight[list[best].1 as usize] += 0.5;
                i = j;
            }
        }
        for k in 0..self.pairs.len() {
            let weight = self.weight[k];
            if weight == 0.0 {
                continue; // not the closest segment of that filament on either side
            }
            let q = self.pairs[k];
            let (pa, qa) = self.seg[q.a];
            let (pb, qb) = self.seg[q.b];
            let (pb, qb) = (add(pb, q.shift), add(qb, q.shift));
            let (pp, pq) = (lerp(pa, qa, q.s), lerp(pb, qb, q.t));
            let dist = q.distance;
            let h = dist - d;
            report.min_gap = report.min_gap.min(h);
            if h <= 0.0 {
                report.overlaps += 1;
            } else if h < p.activation_gap {
                let quarter = ((4.0 * h / p.activation_gap) as usize).min(3);
                report.gap_quarters[quarter] += 1;
            }
            if h < p.activation_gap {
                let (fa, fb) = (self.owner[q.a], self.owner[q.b]);
                self.contact_pairs.push((fa.min(fb), fa.max(fb)));
            }
            let n = scale(sub(pq, pp), 1.0 / dist.max(1e-300));
            let (ia, ib) = (self.info[q.a], self.info[q.b]);
            let (na, nb) = (ia.node as usize, ib.node as usize);
            let vel = &self.node_vel;
            let vp = lerp(vel[na], vel[na + 1], q.s);
            let vq = lerp(vel[nb], vel[nb + 1], q.t);
            let hdot = dot(n, sub(vq, vp));
            let (ta, tb) = (sub(qa, pa), sub(qb, pb));
            let sin_alpha = norm(cross(ta, tb)) / (norm(ta) * norm(tb));
            let ds = ia.ds;
            let kc = p.correction_coefficient(h, sin_alpha, ds, r);
            let slope = p.repulsion_slope(dist, p.repulsion.map_or(0.0, |m| m.cutoff));
            if kc > 0.0 {
                report.lubricated += 1;
            }
            if slope != 0.0 {
                report.repelled += 1;
            }
            // Force per unit length on a's side, along n.
            let mut f = scale(n, kc * hdot + slope);
            let mut friction = [0.0; 3];
            if p.friction > 0.0 && slope != 0.0 {
                let rel = sub(vp, vq);
                let tangential = sub(rel, scale(n, dot(rel, n)));
                let speed = norm(tangential);
                if speed > 0.0 {
                    let mag = p.friction * slope.abs();
                    friction = scale(tangential, -mag / speed);
                    f = add(f, friction);
                }
            }
            // The moments of the repulsion (with the friction) and of the lubrication, apart.
            let (fa, fb) = (self.owner[q.a] as usize, self.owner[q.b] as usize);
            let dy = self.centres[fa][1] - (self.centres[fb][1] + q.shift[1]);
            let parts = [n[0] * slope + friction[0], n[0] * kc * hdot];
            for (moment, part) in report.centre_virial_xy.iter_mut().zip(parts) {
                *moment -= weight * ds * part * dy;
            }
            // The contact's share, as force (per length × Δs), to the four nodes, each divided
            // by its share of length.
            let total = scale(f, weight * ds);
            for (node, w) in [
                (na, (1.0 - q.s) * ia.inv_share[0]),
                (na + 1, q.s * ia.inv_share[1]),
                (nb, -(1.0 - q.t) * ib.inv_share[0]),
                (nb + 1, -q.t * ib.inv_share[1]),
            ] {
                forces[node] = add(forces[node], scale(total, w));
            }
        }
        self.contact_pairs.sort_unstable();
        self.contact_pairs.dedup();
        report.contact_filaments = self.contact_pairs.len();
        if p.walls {
            self.wall_forces(filaments, forces, &mut report);
        }
        report
    }

    fn wall_forces(
        &self,
        filaments: &[Filament],
        forces: &mut [V3],
        report: &mut InteractionReport,
    ) {
        let p = self.params;
        let (d, r) = (p.diameter, 0.5 * p.diameter);
        let r_eq = 0.5 * r;
        let cutoff = p.repulsion.map_or(0.0, |m| m.cutoff) - 0.5 * d;
        let ly = p.domain[1];
        let mut node = 0;
        for f in filaments {
            let x = f.positions();
            let m = x.len();
            for i in 0..m {
                let y = x[i][1];
                // Most nodes are far from both walls.
                let near = (y - r).min(ly - y - r);
                if near >= p.activation_gap && near + r >= cutoff {
                    continue;
                }
                let vy = self.node_vel[node + i][1];
                let t = {
                    let (a, b) = if i == 0 {
                        (x[0], x[1])
                    } else if i == m - 1 {
                        (x[m - 2], x[m - 1])
                    } else {
                        (x[i - 1], x[i + 1])
                    };
                    let t = sub(b, a);
                    scale(t, 1.0 / norm(t))
                };
                let sin_alpha = t[1].abs();
                // (centre-to-wall distance, normal towards the wall, gap rate).
                for (dist, toward, hdot) in [(y, -1.0, vy), (ly - y, 1.0, -vy)] {
                    let h = dist - r;
                    if h >= p.activation_gap && dist >= cutoff {
                        continue;
                    }
                    report.wall_contacts += 1;
                    report.min_wall_gap = report.min_wall_gap.min(h);
                    let kc = p.correction_coefficient(h, sin_alpha, f.spacing(), r_eq);
                    let slope = p.repulsion_slope(dist, cutoff);
                    let along = kc * hdot + slope;
                    forces[node + i][1] += toward * along;
                }
            }
            node += m;
        }
    }
}
