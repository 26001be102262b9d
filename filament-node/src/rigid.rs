//! Rigid fibres: the filament as a rigid body of six degrees of freedom (centre, unit
//! quaternion), coupled to the fluid through the same markers, direct forcing, ghost points and
//! spin as the flexible filament of [`crate::ibm`], so that the fluid cannot tell the two apart
//! except by the bending the rigid one lacks.
//!
//! The body's equations are the flexible filament's (per unit length, linear density 1 in the
//! filament's units, eq. Eul_Ber_mod) projected on the rigid motions, where tension and bending
//! drop out. With a, b the inertia coefficients (a = b = 1 neutrally buoyant), M = Σ Δsᵢ = L and
//! I = Σ Δsᵢ sᵢ² (I − e eᵀ) the line's inertia about its centre (s the arclength from it, e the
//! axis):
//!
//! ```text
//!   a M (Uⁿ⁺¹ − Uⁿ)/h − b M (Uⁿ − Uⁿ⁻¹)/h = −Σ_m α_m F_m + Σᵢ Δsᵢ F^f_i + M g
//!   a I (Ωⁿ⁺¹ − Ωⁿ)/h − b I (Ωⁿ − Ωⁿ⁻¹)/h = −Σ_m α_m ρ_m × F_m + Σᵢ Δsᵢ (Xᵢ − C) × F^f_i
//!   F_m = (Uⁿ⁺¹ + Ωⁿ⁺¹ × ρ_m + ω∥ᵢ × r_g − u_m)/τ
//! ```
//!
//! over the markers m (node i and its ghosts g, ρ_m = Xᵢ + r_g − C, α_m = Δsᵢ/5 their share
//! of length), with the direct forcing implicit in the new velocity (τ = Δt/gain, as in
//! [`crate::ibm::step_coupled`]). Ω is normal to the axis: the cross-sections spin freely with
//! the flow (ω∥ᵢ of each node's ghosts, as in the flexible model), so the fluid exerts no axial
//! couple on the body and the body carries none. The five unknowns (U, Ω⊥) are one small dense
//! solve (nalgebra, LU) per sub-step; the orientation advances as q ← exp(h Ω/2) q, the nodes
//! are placed at C + sᵢ e, exactly Δs apart.

use crate::error::FilamentError;
use crate::filament::{Diagnostics, End, Filament, Inertia, SHAPE_TOLERANCE};
use crate::ibm::{Frame, MarkerLayout, MARKERS_PER_NODE};
use crate::vec3::V3;
use nalgebra::{Matrix3, SMatrix, SVector, Unit, UnitQuaternion, Vector3};

type V = Vector3<f64>;

fn v(a: V3) -> V {
    V::new(a[0], a[1], a[2])
}

fn a3(x: &V) -> V3 {
    [x[0], x[1], x[2]]
}

/// One rigid fibre: where it is, how it is turned, and how it moved over the last two steps.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidFibre {
    centre: V,
    /// Turns the x axis onto the fibre's axis.
    orientation: UnitQuaternion<f64>,
    /// Uⁿ, Uⁿ⁻¹.
    velocity: [V; 2],
    /// Ωⁿ, Ωⁿ⁻¹.
    angular: [V; 2],
    /// Each node's arclength from the centre, and its share of length (Δs, Δs/2 at the ends).
    arms: Vec<f64>,
    shares: Vec<f64>,
    /// The inertia coefficients a, b of [`Inertia`].
    inertia: (f64, f64),
    gravity: V,
}

/// Values of a fibre's state: centre, quaternion (w, i, j, k), Uⁿ, Uⁿ⁻¹, Ωⁿ, Ωⁿ⁻¹.
pub const STATE_VALUES: usize = 19;

impl RigidFibre {
    /// The rigid body of `filament` (straight, free ends), moving with `velocity`.
    pub fn new(filament: &Filament, velocity: V3) -> Result<RigidFibre, FilamentError> {
        let params = filament.params();
        for (end, e) in params.ends.iter().enumerate() {
            let kind = match e {
                End::Free => continue,
                End::Hinged => "hinged",
                End::Clamped { .. } => "clamped",
            };
            return Err(FilamentError::RigidEnd { end, kind });
        }
        let x = filament.positions();
        let n = x.len();
        let ds = filament.spacing();
        let (first, last) = (v(x[0]), v(x[n - 1]));
        let axis = (last - first).normalize();
        let centre = (first + last) * 0.5;
        let arms: Vec<f64> = (0..n)
            .map(|i| (i as f64 - 0.5 * (n - 1) as f64) * ds)
            .collect();
        let tolerance = SHAPE_TOLERANCE * ds;
        for (node, (p, s)) in x.iter().zip(&arms).enumerate() {
            let distance = (v(*p) - (centre + axis * *s)).norm();
            if distance.is_nan() || distance > tolerance {
                return Err(FilamentError::NotStraight {
                    node,
                    distance,
                    tolerance,
                });
            }
        }
        let orientation = UnitQuaternion::rotation_between(&V::x(), &axis)
            .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&V::y_axis(), std::f64::consts::PI));
        let shares = (0..n)
            .map(|i| if i == 0 || i == n - 1 { 0.5 * ds } else { ds })
            .collect();
        let inertia = match params.inertia {
            Inertia::Inertial { coefficient } => (coefficient, 0.0),
            Inertia::NeutrallyBuoyant => (1.0, 1.0),
        };
        Ok(RigidFibre {
            centre,
            orientation,
            velocity: [v(velocity); 2],
            angular: [V::zeros(); 2],
            arms,
            shares,
            inertia,
            gravity: v(params.gravity),
        })
    }

    /// The unit vector along the fibre.
    pub fn axis(&self) -> V3 {
        a3(&(self.orientation * V::x()))
    }

    pub fn centre(&self) -> V3 {
        a3(&self.centre)
    }

    /// The velocity Uⁿ of the centre and the angular velocity Ωⁿ.
    pub fn motion(&self) -> (V3, V3) {
        (a3(&self.velocity[0]), a3(&self.angular[0]))
    }

    /// The node positions C + sᵢ e into `out`.
    pub fn place(&self, out: &mut [V3]) {
        let e = self.orientation * V::x();
        for (o, s) in out.iter_mut().zip(&self.arms) {
            *o = a3(&(self.centre + e * *s));
        }
    }

    /// The values of [`STATE_VALUES`].
    pub fn state(&self) -> [f64; STATE_VALUES] {
        let q = self.orientation.quaternion();
        let mut s = [0.0; STATE_VALUES];
        let parts = [
            self.centre,
            self.velocity[0],
            self.velocity[1],
            self.angular[0],
            self.angular[1],
        ];
        s[..3].copy_from_slice(parts[0].as_slice());
        s[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        for (k, p) in parts[1..].iter().enumerate() {
            s[7 + 3 * k..10 + 3 * k].copy_from_slice(p.as_slice());
        }
        s
    }

    /// Restore [`RigidFibre::state`] (the quaternion as written: it was a unit one).
    pub fn set_state(&mut self, s: &[f64; STATE_VALUES]) {
        let at = |k: usize| V::new(s[k], s[k + 1], s[k + 2]);
        self.centre = at(0);
        self.orientation =
            UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(s[3], s[4], s[5], s[6]));
        self.velocity = [at(7), at(10)];
        self.angular = [at(13), at(16)];
    }
}

/// Scratch of [`step_rigid`], sized for one fibre.
#[derive(Debug, Clone, Default)]
pub struct RigidScratch {
    start: Vec<V3>,
    previous: Vec<V3>,
    placed: Vec<V3>,
    frames: Vec<Frame>,
    spin: Vec<V3>,
    tension: Vec<f64>,
}

/// One granted fluid step Δt of a rigid fibre coupled to the fluid: the counterpart of
/// [`crate::ibm::step_coupled`] with the same arguments (the markers of `layout` placed on the
/// fibre's current nodes, their interpolated velocities `u_ib` held over the `substeps`
/// sub-steps, F^f per node in `extra`), advancing `body` and the node positions of `filament`
/// (its three time levels, for the interactions) and writing into `spread` the marker forces
/// averaged over the sub-steps.
pub fn step_rigid(
    body: &mut RigidFibre,
    filament: &mut Filament,
    layout: &MarkerLayout,
    dt: f64,
    gain: f64,
    substeps: usize,
    u_ib: &[V3],
    extra: &[V3],
    spread: &mut [V3],
    scratch: &mut RigidScratch,
) -> Result<Diagnostics, FilamentError> {
    let n = filament.nodes();
    crate::ibm::check_coupled_step(layout, n, dt, gain, substeps, u_ib, extra, spread)?;
    if body.arms.len() != n {
        return Err(FilamentError::LengthMismatch {
            what: "rigid fibre nodes",
            got: body.arms.len(),
            expected: n,
        });
    }
    let tau = dt / gain;
    let r2 = layout.ghost_radius * layout.ghost_radius;
    scratch.start.clear();
    scratch.start.extend_from_slice(filament.positions());
    scratch.previous.clear();
    scratch
        .previous
        .extend_from_slice(filament.previous_positions());
    scratch.frames.clear();
    let start = &scratch.start;
    scratch
        .frames
        .extend((0..n).map(|i| layout.ghosts(start, i)));
    // The free spin of each cross-section, and the sums over the markers (at the step's start)
    // of the forcing's drag and of its target.
    scratch.spin.clear();
    let c0 = body.centre;
    let e = body.orientation * V::x();
    // Σ α, Σ α ρ ρᵀ and Σ α |ρ|² make the drag Σ α [[I, −[ρ]ₓ], [[ρ]ₓ, −[ρ]ₓ²]]
    // ([ρ]ₓ² = ρ ρᵀ − |ρ|² I); its off-diagonal blocks [Σ α ρ]ₓ vanish, the centre being the
    // middle of the nodes (arms ±sᵢ with equal shares) and each node's ghosts in ± pairs.
    let (mut sum_alpha, mut sum_outer, mut sum_square) = (0.0, Matrix3::zeros(), 0.0);
    let mut target = SVector::<f64, 6>::zeros();
    let mut external = SVector::<f64, 6>::zeros();
    let mut line = 0.0;
    let mut mass = 0.0;
    for i in 0..n {
        let (t, offsets) = scratch.frames[i];
        let k = i * MARKERS_PER_NODE;
        let mut s = V::zeros();
        for (g, r) in offsets.iter().enumerate() {
            s += v(*r).cross(&v(u_ib[k + 1 + g]));
        }
        let t = v(t);
        let spin = t * (t.dot(&s) / (4.0 * r2));
        scratch.spin.push(a3(&spin));
        let alpha = body.shares[i] / MARKERS_PER_NODE as f64;
        let arm = v(start[i]) - c0;
        for m in 0..MARKERS_PER_NODE {
            let r = if m == 0 {
                V::zeros()
            } else {
                v(offsets[m - 1])
            };
            let rho = arm + r;
            // The free spin's velocities ω∥ × r_g at the ghosts would enter the target only
            // in the axial torque, which the rotation normal to the axis does not see.
            let u = v(u_ib[k + m]);
            sum_alpha += alpha;
            sum_outer += rho * rho.transpose() * alpha;
            sum_square += rho.norm_squared() * alpha;
            target.fixed_rows_mut::<3>(0).axpy(alpha, &u, 1.0);
            target
                .fixed_rows_mut::<3>(3)
                .axpy(alpha, &rho.cross(&u), 1.0);
        }
        let f = v(extra[i]) * body.shares[i];
        let mut force = external.fixed_rows_mut::<3>(0);
        force += f;
        let mut torque = external.fixed_rows_mut::<3>(3);
        torque += arm.cross(&f);
        line += body.shares[i] * body.arms[i] * body.arms[i];
        mass += body.shares[i];
    }
    let mut force = external.fixed_rows_mut::<3>(0);
    force += body.gravity * mass;
    // The line's inertia I = Σ Δsᵢ sᵢ² (I − e eᵀ), of which only the part normal to the axis
    // enters (the rotation is normal to it).
    let inertia_line = Matrix3::identity() * line;
    let mut drag = SMatrix::<f64, 6, 6>::zeros();
    drag.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * sum_alpha));
    drag.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Matrix3::identity() * sum_square - sum_outer));
    // The unknowns: U and the two components of Ω normal to the axis.
    let (n1, n2) = {
        let (a, b) = crate::ibm::normals(a3(&e));
        (v(a), v(b))
    };
    let mut basis = SMatrix::<f64, 6, 5>::zeros();
    basis.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
    basis.fixed_view_mut::<3, 1>(3, 3).copy_from(&n1);
    basis.fixed_view_mut::<3, 1>(3, 4).copy_from(&n2);
    let (a, b) = body.inertia;
    let h = dt / substeps as f64;
    spread.fill([0.0; 3]);
    for _ in 0..substeps {
        let mut inertia = SMatrix::<f64, 6, 6>::zeros();
        inertia
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * mass));
        inertia
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&inertia_line);
        let [u0, u1] = body.velocity;
        let [w0, w1] = body.angular;
        let mut momentum = SVector::<f64, 6>::zeros();
        momentum
            .fixed_rows_mut::<3>(0)
            .copy_from(&(u0 * a + (u0 - u1) * b));
        momentum
            .fixed_rows_mut::<3>(3)
            .copy_from(&(w0 * a + (w0 - w1) * b));
        let matrix = inertia * (a / h) + drag / tau;
        let rhs = inertia * momentum / h + target / tau + external;
        let reduced = basis.transpose() * matrix * basis;
        let lu = reduced.lu();
        let y = lu
            .solve(&(basis.transpose() * rhs))
            .filter(|y| y.iter().all(|c| c.is_finite()))
            .ok_or(FilamentError::SingularRigid {
                pivot: reduced.determinant(),
            })?;
        let motion = basis * y;
        let u: V = motion.fixed_rows::<3>(0).into();
        let w: V = motion.fixed_rows::<3>(3).into();
        body.velocity = [u, u0];
        body.angular = [w, w0];
        body.centre += u * h;
        body.orientation = UnitQuaternion::from_scaled_axis(w * h) * body.orientation;
        for i in 0..n {
            let (_, offsets) = scratch.frames[i];
            let spin = v(scratch.spin[i]);
            let arm = v(start[i]) - c0;
            let k = i * MARKERS_PER_NODE;
            for m in 0..MARKERS_PER_NODE {
                let r = if m == 0 {
                    V::zeros()
                } else {
                    v(offsets[m - 1])
                };
                let velocity = u + w.cross(&(arm + r)) + spin.cross(&r);
                let force = (velocity - v(u_ib[k + m])) / tau;
                let s = &mut spread[k + m];
                for c in 0..3 {
                    s[c] += force[c] / substeps as f64;
                }
            }
        }
    }
    // Keep the axis a unit vector to round-off over any number of steps.
    body.orientation = Unit::new_normalize(body.orientation.into_inner());
    scratch.placed.resize(n, [0.0; 3]);
    body.place(&mut scratch.placed);
    scratch.tension.clear();
    scratch.tension.resize(n - 1, 0.0);
    filament.restore(
        [&scratch.placed, &scratch.start, &scratch.previous],
        &scratch.tension,
    )?;
    Ok(filament.diagnostics())
}
