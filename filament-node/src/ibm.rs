//! The filament side of the immersed-boundary coupling (the paper's §2.3.1): the markers the
//! fluid sees, the direct forcing F = (U - U_ib)/Δt (eq. force) from the fluid velocity
//! interpolated at them, and the couple of the ghost points (eqs. shear_moment, Eul_Ber_mod2).
//!
//! Each node carries `MARKERS_PER_NODE` markers: the node itself and four ghost points at
//! X ± r n₁, X ± r n₂ (n₁, n₂ unit normals to the node tangent t, r ≈ Δx), which sample the flow
//! across the filament's cross-section. The node's spreading weight w = (π/4) r_p² Δs (eq.
//! spread; half at the two end nodes, so Σ w = (π/4) r_p² L) is shared equally by its markers.
//!
//! Marker velocities. The node marker moves with the node, U; a ghost at offset r_g with
//! U + ω × r_g, the cross-section turning at ω = ω⊥ + ω∥: ω⊥ from the centreline (the mean over the
//! node's segments of t_k × ∂s U, the rotation the filament model resolves) and ω∥ the free spin,
//! ω∥ = t (t·s)/(4r²) with s = Σ_g r_g × u_g, for which the fluid exerts no axial couple (the
//! model has no twist: an inertia-less, torque-free rod spins with the flow).
//!
//! Couple. The filament feels, per unit length at node i, minus the mean over its markers of
//! r × F (eq. shear_moment with the sign of action and reaction):
//!
//! ```text
//!   m_i = (1/5Δt) Σ_g r_g × (u_g - U - ω × r_g) = (s⊥ - 2r² ω⊥)/(5Δt)
//! ```
//!
//! (Σ_g r_g = 0; the spin cancels s∥). A couple per unit length m on a rod is the force
//! ∂s(X_s × m) with no internal force at a free end — the paper's -∂s D(M) "introduced as forces
//! normal to the filament axis", with its end treatment M = -r × F, which makes the moment vanish
//! at the ends. Discretely, segment k carries μ_k = (m_k + m_{k+1})/2 and passes it to its nodes
//! as the pair ∓μ_k × t_k, so the couples exert no net force and exactly the torque Σ Δs μ_k⊥.
//! The flow part s⊥ is explicit (the marker velocities are held over the step); the part -2r²ω⊥
//! is the rotational drag c ∂s² U, c = 2r²/(5Δt), taken implicitly with the node velocity
//! ([`Drag`]). For a straight filament the torque the filament receives is minus the torque spread
//! to the fluid, to round-off (tested); on a curved one the two differ by the axial parts lost
//! between node and segment tangents.

use crate::error::FilamentError;
use crate::filament::{Diagnostics, Drag, Filament, Workspace};
use crate::vec3::{add, dot, norm, scale, sub, V3};

/// Node plus four ghost points.
pub const MARKERS_PER_NODE: usize = 5;
/// Ghost points per node.
const GHOSTS: usize = MARKERS_PER_NODE - 1;

/// How a filament presents itself to the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerLayout {
    /// (π/4) r_p²: the marker weight per unit length.
    pub weight_per_length: f64,
    /// Ghost-point radius r, ≈ Δx of the fluid grid.
    pub ghost_radius: f64,
}

#[inline]
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// Unit tangent at node i (central difference; one-sided at the ends).
fn tangent(x: &[V3], i: usize) -> V3 {
    let n = x.len();
    let (a, b) = if i == 0 {
        (x[0], x[1])
    } else if i == n - 1 {
        (x[n - 2], x[n - 1])
    } else {
        (x[i - 1], x[i + 1])
    };
    unit(sub(b, a))
}

/// Two unit normals completing t to a right-handed frame.
pub(crate) fn normals(t: V3) -> (V3, V3) {
    // Cross with the coordinate axis least aligned with t: never degenerate.
    let axis = if t[0].abs() <= t[1].abs() && t[0].abs() <= t[2].abs() {
        [1.0, 0.0, 0.0]
    } else if t[1].abs() <= t[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let n1 = unit(cross(t, axis));
    (n1, cross(t, n1))
}

/// Without the part along the unit vector t.
fn normal_part(a: V3, t: V3) -> V3 {
    sub(a, scale(t, dot(a, t)))
}

impl MarkerLayout {
    pub fn validate(&self) -> Result<(), FilamentError> {
        let r = self.ghost_radius;
        if !(r.is_finite() && r > 0.0) {
            return Err(FilamentError::InvalidGhostRadius { value: r });
        }
        let w = self.weight_per_length;
        if !(w.is_finite() && w > 0.0) {
            return Err(FilamentError::InvalidMarkerWeight { value: w });
        }
        Ok(())
    }

    /// Node tangent and the offsets r_g of the four ghosts of node i: +r n₁, -r n₁, +r n₂, -r n₂.
    pub(crate) fn ghosts(&self, x: &[V3], i: usize) -> Frame {
        let t = tangent(x, i);
        let (n1, n2) = normals(t);
        let r = self.ghost_radius;
        let (a, b) = (scale(n1, r), scale(n2, r));
        (t, [a, scale(a, -1.0), b, scale(b, -1.0)])
    }

    /// c of the rotational drag c ∂s² U for a fluid step `dt`: 2r²/(5Δt).
    pub fn rotational_drag(&self, dt: f64) -> f64 {
        2.0 * self.ghost_radius * self.ghost_radius / (MARKERS_PER_NODE as f64 * dt)
    }

    /// The frames ([`MarkerLayout::ghosts`]) of every node of `x` into `out`.
    pub fn frames(&self, x: &[V3], out: &mut [Frame]) -> Result<(), FilamentError> {
        check_len("node frames", out.len(), x.len())?;
        for (i, f) in out.iter_mut().enumerate() {
            *f = self.ghosts(x, i);
        }
        Ok(())
    }

    /// Marker positions and spreading weights of `filament`, node by node (node, +n₁, -n₁, +n₂,
    /// -n₂), into slices of `MARKERS_PER_NODE × nodes` entries.
    pub fn markers(
        &self,
        filament: &Filament,
        positions: &mut [V3],
        weights: &mut [f64],
    ) -> Result<(), FilamentError> {
        let mut frames = vec![Frame::default(); filament.nodes()];
        self.frames(filament.positions(), &mut frames)?;
        self.markers_in(filament, &frames, positions, weights)
    }

    /// [`MarkerLayout::markers`] on the node frames of the filament's positions.
    pub fn markers_in(
        &self,
        filament: &Filament,
        frames: &[Frame],
        positions: &mut [V3],
        weights: &mut [f64],
    ) -> Result<(), FilamentError> {
        let x = filament.positions();
        let n = x.len();
        let count = n * MARKERS_PER_NODE;
        check_len("node frames", frames.len(), n)?;
        check_len("marker positions", positions.len(), count)?;
        check_len("marker weights", weights.len(), count)?;
        let ds = filament.spacing();
        for (i, (_, offsets)) in frames.iter().enumerate() {
            let node_weight =
                self.weight_per_length * if i == 0 || i == n - 1 { 0.5 * ds } else { ds };
            let k = i * MARKERS_PER_NODE;
            positions[k] = x[i];
            for (g, r) in offsets.iter().enumerate() {
                positions[k + 1 + g] = add(x[i], *r);
            }
            weights[k..k + MARKERS_PER_NODE].fill(node_weight / MARKERS_PER_NODE as f64);
        }
        Ok(())
    }

    /// The flow part of the ghost-point couple per unit length at each node, s⊥/(5Δt) with
    /// s = Σ_g r_g × u_g over the node's ghosts and ⊥ normal to the node tangent; and the free
    /// spin ω∥ = t (t·s)/(4r²) of each node's cross-section.
    pub fn flow_couples(
        &self,
        x: &[V3],
        u_ib: &[V3],
        dt: f64,
        couples: &mut [V3],
        spin: &mut [V3],
    ) -> Result<(), FilamentError> {
        let frames: Vec<Frame> = (0..x.len()).map(|i| self.ghosts(x, i)).collect();
        self.couples_in(&frames, u_ib, dt, couples, spin)
    }

    /// [`MarkerLayout::flow_couples`] on the node frames of [`MarkerLayout::ghosts`].
    fn couples_in(
        &self,
        frames: &[Frame],
        u_ib: &[V3],
        dt: f64,
        couples: &mut [V3],
        spin: &mut [V3],
    ) -> Result<(), FilamentError> {
        let n = frames.len();
        check_len("marker velocities", u_ib.len(), n * MARKERS_PER_NODE)?;
        check_len("couples", couples.len(), n)?;
        check_len("spin", spin.len(), n)?;
        let r2 = self.ghost_radius * self.ghost_radius;
        for (i, (t, offsets)) in frames.iter().enumerate() {
            let mut s = [0.0; 3];
            for (g, r) in offsets.iter().enumerate() {
                s = add(s, cross(*r, u_ib[i * MARKERS_PER_NODE + 1 + g]));
            }
            let axial = dot(s, *t);
            couples[i] = scale(
                sub(s, scale(*t, axial)),
                1.0 / (MARKERS_PER_NODE as f64 * dt),
            );
            spin[i] = scale(*t, axial / (GHOSTS as f64 * r2));
        }
        Ok(())
    }
}

/// A node's unit tangent and the offsets of its ghosts.
pub type Frame = (V3, [V3; GHOSTS]);

/// Values per node of the rigid motions of a cross-section: the translation and the
/// rotation times the ghost radius (both in the units of the marker values).
pub type Rigid = [V3; 2];

impl MarkerLayout {
    /// The rigid cross-section motion nearest to the marker values `a` at each node of `x`
    /// (the orthogonal projection, equal weights, of the node's five markers on the
    /// translations and rotations of its cross-section): the mean ā and r ω with
    /// ω = G⁻¹ Σ_g r_g × a_g, G = Σ_g [r_g]ₓᵀ[r_g]ₓ = 2r²(I + t tᵀ), so ω = s⊥/(2r²) + t (t·s)/(4r²).
    /// What a filament feels of the marker values (the mean and the ghosts' moment) depends
    /// on this projection alone; the rest (strain and squeeze of the cross-section) it
    /// cannot resist.
    /// The nodes are given by their frames ([`MarkerLayout::frames`]).
    pub fn reduce(
        &self,
        frames: &[Frame],
        a: &[V3],
        out: &mut [Rigid],
    ) -> Result<(), FilamentError> {
        let n = frames.len();
        check_len("marker values", a.len(), n * MARKERS_PER_NODE)?;
        check_len("rigid motions", out.len(), n)?;
        let r = self.ghost_radius;
        let r2 = r * r;
        for (i, &(t, offsets)) in frames.iter().enumerate() {
            let k = i * MARKERS_PER_NODE;
            let mut mean = [0.0; 3];
            for v in &a[k..k + MARKERS_PER_NODE] {
                mean = add(mean, *v);
            }
            let mut s = [0.0; 3];
            for (g, rg) in offsets.iter().enumerate() {
                s = add(s, cross(*rg, a[k + 1 + g]));
            }
            let axial = dot(s, t);
            let omega = add(
                scale(normal_part(s, t), 1.0 / (2.0 * r2)),
                scale(t, axial / (4.0 * r2)),
            );
            out[i] = [scale(mean, 1.0 / MARKERS_PER_NODE as f64), scale(omega, r)];
        }
        Ok(())
    }

    /// The marker values of the rigid cross-section motions `rigid` at each node of `x`:
    /// ā at the node, ā + ω × r_g at its ghosts (the inverse of [`MarkerLayout::reduce`] on
    /// rigid motions).
    pub fn expand(
        &self,
        frames: &[Frame],
        rigid: &[Rigid],
        out: &mut [V3],
    ) -> Result<(), FilamentError> {
        let n = frames.len();
        check_len("rigid motions", rigid.len(), n)?;
        check_len("marker values", out.len(), n * MARKERS_PER_NODE)?;
        let r = self.ghost_radius;
        for (i, (_, offsets)) in frames.iter().enumerate() {
            let [mean, rw] = rigid[i];
            let omega = scale(rw, 1.0 / r);
            let k = i * MARKERS_PER_NODE;
            out[k] = mean;
            for (g, rg) in offsets.iter().enumerate() {
                out[k + 1 + g] = add(mean, cross(omega, *rg));
            }
        }
        Ok(())
    }
}

impl MarkerLayout {
    /// The slip of the `nominal` thickness rule ([`interfaces::thickness`]) at each node of
    /// `x`, from the rigid cross-section parts `force` of the marker forces F on the fluid
    /// ([`MarkerLayout::reduce`] of them), in the same units (translation, rotation times the
    /// ghost radius). The force per unit length is f = w ā (w the weight per length), the
    /// couple per unit length normal to the tangent m⊥ = (w/5) Σ_g (r_g × F_g)⊥ = (2r²w/5) ω⊥;
    /// the slip is λ⊥ f⊥ + λ∥ f∥ in translation and r λ_r m⊥ in rotation. The spin about the
    /// tangent, free in this model, does not slip.
    pub fn slip(
        &self,
        frames: &[Frame],
        c: &interfaces::thickness::Compliance,
        force: &[Rigid],
        out: &mut [Rigid],
    ) -> Result<(), FilamentError> {
        let n = frames.len();
        check_len("rigid forces", force.len(), n)?;
        check_len("slips", out.len(), n)?;
        let w = self.weight_per_length;
        let r = self.ghost_radius;
        let rotation = c.rotation * 2.0 * r * r * w / MARKERS_PER_NODE as f64;
        for (i, &(t, _)) in frames.iter().enumerate() {
            let [f, rw] = force[i];
            let along = dot(f, t);
            let normal = normal_part(f, t);
            out[i] = [
                add(
                    scale(normal, w * c.perpendicular),
                    scale(t, w * c.axial * along),
                ),
                scale(normal_part(rw, t), rotation),
            ];
        }
        Ok(())
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), FilamentError> {
    if got != expected {
        return Err(FilamentError::LengthMismatch {
            what,
            got,
            expected,
        });
    }
    Ok(())
}

/// The force per unit length at the nodes of `x` (spacing Δs) of the couples per unit length
/// `couples` at the nodes, written to `out`: segment k carries μ_k = (m_k + m_{k+1})/2 and passes
/// the pair -μ_k × t_k, +μ_k × t_k to its nodes k, k+1 (t_k its unit tangent); a node's force is
/// divided by its share of length (Δs, Δs/2 at the ends). No internal force at either end.
pub fn couple_force(
    x: &[V3],
    ds: f64,
    couples: &[V3],
    out: &mut [V3],
) -> Result<(), FilamentError> {
    let n = x.len();
    check_len("couples", couples.len(), n)?;
    check_len("couple forces", out.len(), n)?;
    out.fill([0.0; 3]);
    for k in 0..n - 1 {
        let t = unit(sub(x[k + 1], x[k]));
        let mu = scale(add(couples[k], couples[k + 1]), 0.5);
        let pair = cross(mu, t);
        out[k] = sub(out[k], pair);
        out[k + 1] = add(out[k + 1], pair);
    }
    for (i, f) in out.iter_mut().enumerate() {
        let share = if i == 0 || i == n - 1 { 0.5 * ds } else { ds };
        *f = scale(*f, 1.0 / share);
    }
    Ok(())
}

/// The arguments of a coupled step of a filament of `n` nodes ([`step_coupled`],
/// [`crate::rigid::step_rigid`]): the layout, the slices' lengths, Δt > 0, at least one
/// sub-step, a forcing gain ≥ 1.
pub(crate) fn check_coupled_step(
    layout: &MarkerLayout,
    n: usize,
    dt: f64,
    gain: f64,
    substeps: usize,
    u_ib: &[V3],
    extra: &[V3],
    spread: &[V3],
) -> Result<(), FilamentError> {
    layout.validate()?;
    let count = n * MARKERS_PER_NODE;
    check_len("marker velocities", u_ib.len(), count)?;
    check_len("spread forces", spread.len(), count)?;
    check_len("extra forces", extra.len(), n)?;
    if substeps == 0 {
        return Err(FilamentError::NoSubsteps);
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(FilamentError::NonPositiveTimeStep { value: dt });
    }
    if !(gain.is_finite() && gain >= 1.0) {
        return Err(FilamentError::InvalidDrag {
            what: "forcing gain",
            value: gain,
        });
    }
    Ok(())
}

/// Scratch of [`step_coupled`], sized for one filament.
#[derive(Debug, Clone, Default)]
pub struct CouplingScratch {
    /// Positions at the start of the granted step, where the markers were placed, and the
    /// node frames there.
    start: Vec<V3>,
    frames: Vec<Frame>,
    mean_velocity: Vec<V3>,
    couples: Vec<V3>,
    spin: Vec<V3>,
    force: Vec<V3>,
    marker_force: Vec<V3>,
    work: Workspace,
}

/// Direct forcing on every marker after a (sub-)step h, F_m = (U_m - U_ib,m)/Δt, with the marker
/// velocities of the module documentation (ghost offsets and tangents those of `frame`, the
/// positions the markers were placed at).
fn marker_forces(
    frames: &[Frame],
    frame: &[V3],
    f: &Filament,
    h: f64,
    dt: f64,
    spin: &[V3],
    u_ib: &[V3],
    out: &mut [V3],
) {
    let (x0, x1, x) = (frame, f.previous_positions(), f.positions());
    let n = x0.len();
    let velocity = |i: usize| scale(sub(x[i], x1[i]), 1.0 / h);
    // Angular velocity of segment k: t_k × ∂s U, with t_k of the start positions.
    let segment = |k: usize| {
        let d = sub(x0[k + 1], x0[k]);
        let l = norm(d);
        cross(
            scale(d, 1.0 / l),
            scale(sub(velocity(k + 1), velocity(k)), 1.0 / l),
        )
    };
    // Walk the nodes carrying the segment on the left, so each segment is computed once.
    let mut left = segment(0);
    for i in 0..n {
        let u = velocity(i);
        let (t, offsets) = frames[i];
        let right = if i + 1 < n { segment(i) } else { left };
        let centreline = match i {
            0 => right,
            _ if i == n - 1 => left,
            _ => scale(add(left, right), 0.5),
        };
        left = right;
        let omega = add(normal_part(centreline, t), spin[i]);
        let k = i * MARKERS_PER_NODE;
        out[k] = scale(sub(u, u_ib[k]), 1.0 / dt);
        for (g, r) in offsets.iter().enumerate() {
            let target = add(u, cross(omega, *r));
            out[k + 1 + g] = scale(sub(target, u_ib[k + 1 + g]), 1.0 / dt);
        }
    }
}

/// One granted fluid step Δt of a filament coupled to the fluid, taken as `substeps` sub-steps
/// of Δt/k with the interpolated marker velocities `u_ib` (at the markers of `layout` placed on
/// the current positions) held. Each sub-step applies `extra` (F^f, per node), the ghost-point
/// couple and the direct forcing -F, the mean over the node's markers of -(U_m - U_ib,m)/Δt,
/// with the node velocity implicit ([`Filament::step_with_drag`]); `spread` receives the marker
/// forces averaged over the sub-steps, which is what the fluid must be given for the momentum
/// exchanged to balance. `gain` ≥ 1 divides the forcing's time scale: F = (U - U_ib)/(Δt/gain)
/// (1: the paper's one-shot forcing; larger in the implicit coupling's iterations, where the
/// fixed point does not depend on it, only how fast it is reached).
pub fn step_coupled(
    f: &mut Filament,
    layout: &MarkerLayout,
    dt: f64,
    gain: f64,
    substeps: usize,
    u_ib: &[V3],
    extra: &[V3],
    spread: &mut [V3],
    scratch: &mut CouplingScratch,
) -> Result<Diagnostics, FilamentError> {
    let n = f.nodes();
    check_coupled_step(layout, n, dt, gain, substeps, u_ib, extra, spread)?;
    let count = n * MARKERS_PER_NODE;
    // The forcing's time scale.
    let tau = dt / gain;
    for v in [
        &mut scratch.mean_velocity,
        &mut scratch.couples,
        &mut scratch.spin,
        &mut scratch.force,
    ] {
        v.resize(n, [0.0; 3]);
    }
    scratch.marker_force.resize(count, [0.0; 3]);
    scratch.start.clear();
    scratch.start.extend_from_slice(f.positions());
    for i in 0..n {
        let mut sum = [0.0; 3];
        for m in 0..MARKERS_PER_NODE {
            sum = add(sum, u_ib[i * MARKERS_PER_NODE + m]);
        }
        scratch.mean_velocity[i] = scale(sum, 1.0 / MARKERS_PER_NODE as f64);
    }
    scratch.frames.clear();
    let start = &scratch.start;
    scratch
        .frames
        .extend((0..n).map(|i| layout.ghosts(start, i)));
    layout.couples_in(
        &scratch.frames,
        u_ib,
        tau,
        &mut scratch.couples,
        &mut scratch.spin,
    )?;
    couple_force(
        &scratch.start,
        f.spacing(),
        &scratch.couples,
        &mut scratch.force,
    )?;
    for (c, e) in scratch.force.iter_mut().zip(extra) {
        *c = add(*c, *e);
    }
    spread.fill([0.0; 3]);
    let h = dt / substeps as f64;
    let drag = Drag {
        kappa: 1.0 / tau,
        target: Some(&scratch.mean_velocity),
        rotation: layout.rotational_drag(tau),
    };
    let mut diagnostics = None;
    for _ in 0..substeps {
        diagnostics = Some(f.step_with_drag(h, &scratch.force, drag, &mut scratch.work)?);
        let out = &mut scratch.marker_force;
        marker_forces(
            &scratch.frames,
            &scratch.start,
            f,
            h,
            tau,
            &scratch.spin,
            u_ib,
            out,
        );
        for (s, m) in spread.iter_mut().zip(out.iter()) {
            *s = add(*s, scale(*m, 1.0 / substeps as f64));
        }
    }
    diagnostics.ok_or(FilamentError::NoSubsteps)
}

/// First moment of the forces exerted on the fluid by one filament's markers about their
/// (weighted) centre, with the sign of the particle stress: S_ij = −Σ_k w_k F_k,i (x_k,j − x̄_j)
/// (Batchelor's stresslet, the paper's eq. batchelor1 before its factor Re/V: the force the
/// fluid exerts on the filament is −w_k F_k). Summed over all filaments of `positions` (groups
/// of `per` markers). Zero for forces that are a uniform translation's or a rigid rotation's
/// reaction only when they vanish: a filament that resists the strain gives S_xy > 0 in shear.
pub fn stresslet(positions: &[V3], weights: &[f64], forces: &[V3], per: usize) -> [[f64; 3]; 3] {
    let mut s = [[0.0; 3]; 3];
    for ((x, w), f) in positions
        .chunks(per)
        .zip(weights.chunks(per))
        .zip(forces.chunks(per))
    {
        let total: f64 = w.iter().sum();
        let mut centre = [0.0; 3];
        for (xk, wk) in x.iter().zip(w) {
            centre = add(centre, scale(*xk, wk / total));
        }
        for ((xk, wk), fk) in x.iter().zip(w).zip(f) {
            let r = sub(*xk, centre);
            for i in 0..3 {
                for j in 0..3 {
                    s[i][j] -= wk * fk[i] * r[j];
                }
            }
        }
    }
    s
}

/// The xy moment the stresslets about the filaments' own centres ([`stresslet`]) leave out:
/// −Σ_f F_f,x (c_f,y − `middle`), with F_f = Σ_k w_k F_k the force filament f's markers exert on
/// the fluid and c_f their weighted centre. [`stresslet`]'s S_xy plus this is the markers' first
/// moment about the plane y = `middle`, −Σ_k w_k F_k,x (y_k − middle), which the wall stresses
/// balance (a plane average of the fluid's x-momentum); the two differ wherever a filament's
/// net force on the fluid has an x part (pair forces, its own inertia; the walls' contact
/// forces are normal to them and enter the yx and yy parts only).
pub fn net_force_moment_xy(
    positions: &[V3],
    weights: &[f64],
    forces: &[V3],
    per: usize,
    middle: f64,
) -> f64 {
    let mut moment = 0.0;
    for ((x, w), f) in positions
        .chunks(per)
        .zip(weights.chunks(per))
        .zip(forces.chunks(per))
    {
        let total: f64 = w.iter().sum();
        let centre: f64 = x.iter().zip(w).map(|(xk, wk)| xk[1] * wk).sum::<f64>() / total;
        let force: f64 = f.iter().zip(w).map(|(fk, wk)| wk * fk[0]).sum();
        moment -= force * (centre - middle);
    }
    moment
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{End, FilamentParams, Inertia};

    #[test]
    fn the_thickness_slip_is_the_compliance_times_the_force_and_couple_per_length() {
        // A straight filament along (0.6, 0.8, 0): per node a marker force with parts along
        // and across the tangent, and a rotation with parts about the tangent and a normal.
        let layout = MarkerLayout {
            weight_per_length: 0.3,
            ghost_radius: 0.05,
        };
        let t = [0.6, 0.8, 0.0];
        let x: Vec<V3> = (0..4).map(|i| scale(t, 0.1 * i as f64)).collect();
        let c = interfaces::thickness::Compliance {
            perpendicular: 2.0,
            axial: 5.0,
            rotation: 7.0,
        };
        let along = scale(t, 1.5);
        let across = [0.0, 0.0, -0.4];
        let normal = [0.8, -0.6, 0.0];
        let force: Vec<Rigid> = (0..4)
            .map(|i| {
                let k = 1.0 + i as f64;
                [
                    add(scale(along, k), across),
                    add(scale(t, 3.0), scale(normal, k)),
                ]
            })
            .collect();
        let mut out = vec![[[0.0; 3]; 2]; 4];
        layout
            .slip(&frames_of(&layout, &x), &c, &force, &mut out)
            .unwrap();
        for (i, [v, w]) in out.iter().enumerate() {
            let k = 1.0 + i as f64;
            // w (λ⊥ f⊥ + λ∥ f∥); rotation: λ_r (2 r² w / 5) × the normal part only.
            let want_v = add(scale(across, 0.3 * 2.0), scale(along, 0.3 * 5.0 * k));
            let want_w = scale(normal, 7.0 * 2.0 * 0.05 * 0.05 * 0.3 / 5.0 * k);
            for a in 0..3 {
                assert!(
                    (v[a] - want_v[a]).abs() < 1e-14,
                    "node {i}: {v:?} {want_v:?}"
                );
                assert!(
                    (w[a] - want_w[a]).abs() < 1e-14,
                    "node {i}: {w:?} {want_w:?}"
                );
            }
        }
        assert!(layout
            .slip(&frames_of(&layout, &x), &c, &force[..3], &mut out)
            .is_err());
    }

    #[test]
    fn the_ghost_frame_is_built_on_the_axis_least_aligned_with_the_tangent() {
        // n₁ = t × e / |t × e| with e the coordinate axis of the smallest |t_i| (the first of
        // equals): never near-parallel to t, so the frame is as well conditioned as it can be;
        // n₂ = t × n₁. The convention fixes where the ghosts sit about the axis, so that runs
        // and records compare bit for bit across versions.
        let s = 1.0 / 3f64.sqrt();
        for (t, e) in [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
            ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
            ([0.6, 0.8, 0.0], [0.0, 0.0, 1.0]),
            ([0.8, 0.0, 0.6], [0.0, 1.0, 0.0]),
            ([0.0, 0.6, 0.8], [1.0, 0.0, 0.0]),
            ([0.48, 0.6, 0.64], [1.0, 0.0, 0.0]),
            ([0.6, 0.48, 0.64], [0.0, 1.0, 0.0]),
            ([0.6, 0.64, 0.48], [0.0, 0.0, 1.0]),
            ([s, s, s], [1.0, 0.0, 0.0]),
        ] {
            let (n1, n2) = normals(t);
            let want = unit(cross(t, e));
            for k in 0..3 {
                assert!(
                    (n1[k] - want[k]).abs() < 1e-15,
                    "t = {t:?}: n₁ = {n1:?}, not {want:?}"
                );
            }
            let t_n1 = cross(t, n1);
            for k in 0..3 {
                assert!((n2[k] - t_n1[k]).abs() < 1e-15, "t = {t:?}: n₂ = {n2:?}");
            }
            assert!(dot(n1, t).abs() < 1e-15 && dot(n2, t).abs() < 1e-15);
        }
    }

    fn frames_of(layout: &MarkerLayout, x: &[V3]) -> Vec<Frame> {
        let mut f = vec![Frame::default(); x.len()];
        layout.frames(x, &mut f).unwrap();
        f
    }

    /// A bent filament (so that the node frames differ) of `n` nodes.
    fn bent(n: usize) -> Vec<V3> {
        (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64;
                [
                    0.3 + 0.8 * s,
                    0.5 + 0.2 * s * s,
                    0.4 + 0.1 * (3.0 * s).sin(),
                ]
            })
            .collect()
    }

    #[test]
    fn reduce_recovers_rigid_cross_section_motions_and_is_a_projection() {
        // Marker values of a rigid motion per node (translation U_i, rotation ω_i) are
        // U_i at the node and U_i + ω_i × r_g at the ghosts; reduce must return (U_i, r ω_i)
        // exactly (to round-off), and expand must rebuild the values. For any other values
        // the remainder a − expand(reduce(a)) must be orthogonal to every rigid motion of the
        // node (a projection), which is checked against the six basis motions.
        let n = 7;
        let x = bent(n);
        let layout = MarkerLayout {
            weight_per_length: 1e-3,
            ghost_radius: 0.03,
        };
        let r = layout.ghost_radius;
        let rigid: Vec<Rigid> = (0..n)
            .map(|i| {
                let f = i as f64;
                [
                    [0.1 * f, -0.3, 0.2 + f],
                    [r * (1.0 - f), r * 0.5 * f, r * 2.0],
                ]
            })
            .collect();
        let m = n * MARKERS_PER_NODE;
        let mut a = vec![[0.0; 3]; m];
        // Built here from the definition, not with expand.
        for i in 0..n {
            let (_, offsets) = layout.ghosts(&x, i);
            let omega = scale(rigid[i][1], 1.0 / r);
            a[i * MARKERS_PER_NODE] = rigid[i][0];
            for (g, rg) in offsets.iter().enumerate() {
                a[i * MARKERS_PER_NODE + 1 + g] = add(rigid[i][0], cross(omega, *rg));
            }
        }
        let mut back = vec![[[0.0; 3]; 2]; n];
        layout
            .reduce(&frames_of(&layout, &x), &a, &mut back)
            .unwrap();
        for i in 0..n {
            for j in 0..2 {
                for c in 0..3 {
                    assert!(
                        (back[i][j][c] - rigid[i][j][c]).abs() < 1e-13,
                        "node {i}: {:?} against {:?}",
                        back[i],
                        rigid[i]
                    );
                }
            }
        }
        let mut again = vec![[0.0; 3]; m];
        layout
            .expand(&frames_of(&layout, &x), &back, &mut again)
            .unwrap();
        for (p, q) in again.iter().zip(&a) {
            for c in 0..3 {
                assert!((p[c] - q[c]).abs() < 1e-13);
            }
        }
        // Arbitrary values: the remainder is orthogonal to the rigid motions.
        let b: Vec<V3> = (0..m)
            .map(|k| {
                let f = k as f64;
                [(1.3 * f).sin(), (0.7 * f).cos(), (2.1 * f + 0.3).sin()]
            })
            .collect();
        layout
            .reduce(&frames_of(&layout, &x), &b, &mut back)
            .unwrap();
        layout
            .expand(&frames_of(&layout, &x), &back, &mut again)
            .unwrap();
        for i in 0..n {
            let (_, offsets) = layout.ghosts(&x, i);
            let k = i * MARKERS_PER_NODE;
            for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                let mut translation = 0.0;
                let mut rotation = 0.0;
                for q in 0..MARKERS_PER_NODE {
                    let rem = sub(b[k + q], again[k + q]);
                    translation += dot(rem, e);
                    if q > 0 {
                        rotation += dot(rem, cross(e, offsets[q - 1]));
                    }
                }
                assert!(translation.abs() < 1e-13, "node {i}: {translation}");
                assert!(rotation.abs() < 1e-15, "node {i}: {rotation}");
            }
        }
    }

    #[test]
    fn ghost_targets_turn_with_the_centreline_rotation_of_their_node() {
        // A straight filament along x (L = 1, 9 nodes, Δs = 1/8) moving in a bending mode
        // U(s) = (0, c s², 0): segment k turns at ω_k = t × ∂s U = 2c s_k+½ ẑ (s_k+½ its
        // midpoint). A node's cross-section turns at the mean of its two segments' rotations,
        // 2c s ẑ exactly for this quadratic, and at its one segment's at an end (c Δs at
        // s = 0, 2c (1 − Δs/2) at s = 1). In a fluid at rest with no spin, a ghost at offset r
        // is forced by (U + ω × r)/Δt and the node marker by U/Δt.
        let (n, c, h, dt) = (9, 0.3, 1e-3, 2e-3);
        let ds = 1.0 / (n - 1) as f64;
        let x: Vec<V3> = (0..n).map(|i| [0.2 + i as f64 * ds, 0.5, 0.4]).collect();
        let params = FilamentParams {
            length: 1.0,
            bending: 0.1,
            inertia: Inertia::NeutrallyBuoyant,
            gravity: [0.0; 3],
            ends: [End::Free, End::Free],
        };
        let mut f = Filament::new(params, &x).unwrap();
        let u: Vec<V3> = (0..n)
            .map(|i| [0.0, c * (i as f64 * ds).powi(2), 0.0])
            .collect();
        f.set_velocity(&u, h).unwrap();
        let layout = MarkerLayout {
            weight_per_length: 1e-3,
            ghost_radius: 0.05,
        };
        let frames: Vec<Frame> = (0..n).map(|i| layout.ghosts(&x, i)).collect();
        let m = n * MARKERS_PER_NODE;
        let mut out = vec![[0.0; 3]; m];
        let still = vec![[0.0; 3]; m];
        marker_forces(&frames, &x, &f, h, dt, &vec![[0.0; 3]; n], &still, &mut out);
        for i in 0..n {
            let s = i as f64 * ds;
            let omega_z = match i {
                0 => c * ds,
                _ if i == n - 1 => 2.0 * c * (1.0 - 0.5 * ds),
                _ => 2.0 * c * s,
            };
            let k = i * MARKERS_PER_NODE;
            let (_, offsets) = frames[i];
            // Round-off: velocities are differences of positions ≈ 1 over h = 1e-3.
            let tol = 1e-10 / dt;
            for (g, r) in std::iter::once(None)
                .chain(offsets.iter().map(Some))
                .enumerate()
            {
                let target = match r {
                    None => u[i],
                    Some(r) => add(u[i], cross([0.0, 0.0, omega_z], *r)),
                };
                for j in 0..3 {
                    let want = target[j] / dt;
                    assert!(
                        (out[k + g][j] - want).abs() < tol,
                        "node {i}, marker {g}, component {j}: {} against {want}",
                        out[k + g][j]
                    );
                }
            }
        }
    }
}
