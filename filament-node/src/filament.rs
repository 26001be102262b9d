//! One inextensible filament and its time step (Huang, Shin & Sung 2007, J. Comput. Phys. 226,
//! §2; the paper's §2.3.3 and eqs. Eul_Ber, Eul_Ber_mod, poi_tension, discrete_Eul):
//!
//! ```text
//!   a X_tt = b X_f,tt + (T X_s)_s - B X_ssss + g + f,     X_s·X_s = 1
//! ```
//!
//! with a = (ρ_f/A_f - ρ)/ρ and b = 0 for a filament of its own inertia (the hanging-filament
//! case), or a = b = 1 for a neutrally buoyant filament, where the fluid-particle acceleration
//! X_f,tt is taken as the filament's acceleration one step earlier (eq. discrete_Eul). g is the
//! gravity term (Δρ/ρ_f) Fr ĝ and f every other force per unit length (-F + F^f from the IBM and
//! the interactions).
//!
//! ```text
//!   nodes      X_0     X_1     X_2    ...    X_N          Δs = L/N
//!   mid-nodes      T_0     T_1    ...   T_{N-1}           (T_m sits at s = (m + 1/2) Δs)
//! ```
//!
//! One step: (1) X* = 2Xⁿ - Xⁿ⁻¹; (2) tension from the discrete Poisson equation
//!
//! ```text
//!   X*_s · (T X*_s)_ss = (a/2Δt²)(1 - 2|X_sⁿ|² + |X_sⁿ⁻¹|²) - a |X_tsⁿ|² - X*_s · (F_ext)_s
//! ```
//!
//! at the mid-nodes (the first term is HSS's penalty form of ½ ∂²(X_s·X_s)/∂t², which pulls
//! |X_s| back to 1; F_ext = b X_f,tt - B X*_ssss + g + f); (3) new positions from
//!
//! ```text
//!   a (Xⁿ⁺¹ - 2Xⁿ + Xⁿ⁻¹)/Δt² = b X_f,tt + (T Xⁿ⁺¹_s)_s - B Xⁿ⁺¹_ssss + g + f
//! ```
//!
//! tension and bending implicit: one penta-diagonal matrix, three right-hand sides.
//!
//! Ends, through ghost nodes: free X_ss = X_sss = 0, T = 0; hinged X fixed, X_ss = 0; clamped X
//! and X_s fixed. At a fixed end the tension obeys the end node's force balance,
//! (T X_s)_s + F_ext = 0; the end node's own F_ext then cancels from the first tension row (the
//! support carries it), so the bending force at a fixed node is never needed.

use crate::banded::{solve_tridiagonal, Penta};
use crate::error::FilamentError;
use crate::vec3::{add, dot, is_finite, norm, scale, sub, V3};

/// Condition at one end of a filament.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// No force, no moment, no tension (suspended filaments).
    Free,
    /// Position fixed, no moment.
    Hinged,
    /// Position fixed and tangent fixed: `direction` is X_s there, pointing along increasing s.
    Clamped { direction: V3 },
}

impl End {
    fn is_fixed(self) -> bool {
        !matches!(self, End::Free)
    }
}

/// The inertia model of the left-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inertia {
    /// a X_tt with a = (ρ_f/A_f - ρ)/ρ > 0 (filament of its own inertia, e.g. in vacuum).
    Inertial { coefficient: f64 },
    /// a = b = 1: the neutrally buoyant modification of eq. Eul_Ber_mod.
    NeutrallyBuoyant,
}

/// Velocity-dependent forces per unit length that [`Filament::step_with_drag`] takes
/// implicitly in the new node velocity U:
///
/// ```text
///   κ (V_i - U_i)  +  c ∂s² U        (∂s² U_i = (U_{i+1} - 2U_i + U_{i-1})/Δs², one-sided ×2 at ends)
/// ```
///
/// The first is the direct forcing -F = -(U - U_ib)/Δt_fluid with κ = 1/Δt_fluid and V the mean
/// interpolated velocity: taken implicitly it damps the rigid modes of the neutrally buoyant
/// form, which an explicit Uⁿ leaves oscillating with period 6Δt (roots of g² - g + 1). The
/// second is the part of the ghost-point couple that resists the rotation of the cross-sections
/// relative to the flow (see [`crate::ibm`]): a segment turning at ω = X_s × ∂s U feels the couple
/// -c ω, carried to its two nodes as the forces ∓c ∂s U.
#[derive(Debug, Clone, Copy, Default)]
pub struct Drag<'a> {
    pub kappa: f64,
    /// V at the nodes; zero when absent.
    pub target: Option<&'a [V3]>,
    /// c ≥ 0.
    pub rotation: f64,
}

/// (x_{i+1} - 2x_i + x_{i-1})/Δs², and 2(x_1 - x_0)/Δs², 2(x_{N-1} - x_N)/Δs² at the ends (the
/// end node carries half a segment).
fn second_difference(x: &[V3], i: usize, ds: f64) -> V3 {
    let n = x.len();
    let d = if i == 0 {
        scale(sub(x[1], x[0]), 2.0)
    } else if i == n - 1 {
        scale(sub(x[n - 2], x[n - 1]), 2.0)
    } else {
        add(sub(x[i + 1], scale(x[i], 2.0)), x[i - 1])
    };
    scale(d, 1.0 / (ds * ds))
}

/// Parameters of one filament.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilamentParams {
    pub length: f64,
    /// B of eq. Eul_Ber (not B̃: B̃ = (π/4) r_p² Re B, eq. gammadgamma).
    pub bending: f64,
    pub inertia: Inertia,
    /// Gravity force per unit length, (Δρ/ρ_f) Fr ĝ; zero for neutrally buoyant filaments.
    pub gravity: V3,
    /// Conditions at s = 0 and s = L.
    pub ends: [End; 2],
}

impl FilamentParams {
    fn coefficients(&self) -> (f64, f64) {
        match self.inertia {
            Inertia::Inertial { coefficient } => (coefficient, 0.0),
            Inertia::NeutrallyBuoyant => (1.0, 1.0),
        }
    }
    pub fn validate(&self) -> Result<(), FilamentError> {
        if !(self.length.is_finite() && self.length > 0.0) {
            return Err(FilamentError::NonPositiveLength { value: self.length });
        }
        if !(self.bending.is_finite() && self.bending >= 0.0) {
            return Err(FilamentError::InvalidStiffness {
                value: self.bending,
            });
        }
        if let Inertia::Inertial { coefficient } = self.inertia {
            if !(coefficient.is_finite() && coefficient > 0.0) {
                return Err(FilamentError::InvalidInertia { value: coefficient });
            }
        }
        if !is_finite(self.gravity) {
            return Err(FilamentError::NonFinite {
                what: "gravity",
                value: self.gravity,
            });
        }
        for end in self.ends {
            if let End::Clamped { direction } = end {
                if !is_finite(direction) || norm(direction) == 0.0 {
                    return Err(FilamentError::InvalidDirection { value: direction });
                }
            }
        }
        Ok(())
    }
}

/// Health of a filament after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    /// max over segments of |(|ΔX|/Δs)² - 1|.
    pub inextensibility_error: f64,
    /// ∫ |X_ss|² ds (the bending energy is B̃/n times its sum over filaments).
    pub curvature_integral: f64,
    pub end_to_end: f64,
    /// (X_N - X_0) / |X_N - X_0|.
    pub orientation: V3,
    pub finite: bool,
}

/// Smallest node count: the five-point bending stencil with its ghost nodes.
pub const MIN_NODES: usize = 5;

/// Relative segment-length error accepted in an initial shape.
pub const SHAPE_TOLERANCE: f64 = 1e-6;

/// One filament: its state (three time levels, the tension) and the rows of its bending
/// operator. The scratch of a step lives in a [`Workspace`], so that a suspension keeps only
/// the state of each filament in memory and one hot workspace per batch of filaments.
#[derive(Debug, Clone)]
pub struct Filament {
    params: FilamentParams,
    ds: f64,
    /// Xⁿ, Xⁿ⁻¹, Xⁿ⁻².
    x: Vec<V3>,
    x1: Vec<V3>,
    x2: Vec<V3>,
    tension: Vec<f64>,
    anchors: [V3; 2],
    d4: D4Rows,
}

/// Rows of D⁴ = ∂⁴/∂s⁴ with the end conditions substituted ([`Filament::d4_row`]), fixed in
/// time: the two first and two last rows; every other row is the plain five-point stencil.
#[derive(Debug, Clone, Copy)]
struct D4Rows {
    ends: [([f64; 5], V3); 4],
    /// [1, -4, 6, -4, 1]/Δs⁴.
    interior: [f64; 5],
    n: usize,
}

impl D4Rows {
    #[inline]
    fn row(&self, i: usize) -> ([f64; 5], V3) {
        if i < 2 {
            self.ends[i]
        } else if i + 2 >= self.n {
            self.ends[i + 4 - self.n]
        } else {
            (self.interior, [0.0; 3])
        }
    }
}

/// Scratch of a filament step, sized on first use for a node count and reused without
/// allocating for that count or smaller ones.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    predicted: Vec<V3>,
    external: Vec<V3>,
    fluid_acc: Vec<V3>,
    rhs: Vec<V3>,
    lower: Vec<f64>,
    diag: Vec<f64>,
    upper: Vec<f64>,
    rhs_t: Vec<f64>,
    matrix: Penta,
}

impl Workspace {
    fn fit(&mut self, n: usize) {
        for v in [
            &mut self.predicted,
            &mut self.external,
            &mut self.fluid_acc,
            &mut self.rhs,
        ] {
            v.resize(n, [0.0; 3]);
        }
        for v in [
            &mut self.lower,
            &mut self.diag,
            &mut self.upper,
            &mut self.rhs_t,
        ] {
            v.resize(n - 1, 0.0);
        }
        self.matrix.rows.resize(n, [0.0; 5]);
    }
}

impl Filament {
    /// A filament at rest in the shape `positions` (N + 1 nodes, equally spaced by L/N).
    pub fn new(params: FilamentParams, positions: &[V3]) -> Result<Filament, FilamentError> {
        params.validate()?;
        let n = positions.len();
        if n < MIN_NODES {
            return Err(FilamentError::TooFewNodes {
                nodes: n,
                min: MIN_NODES,
            });
        }
        for (node, &p) in positions.iter().enumerate() {
            if !is_finite(p) {
                return Err(FilamentError::NonFinitePosition { node, position: p });
            }
        }
        let ds = params.length / (n - 1) as f64;
        for (segment, w) in positions.windows(2).enumerate() {
            let length = norm(sub(w[1], w[0]));
            if ((length / ds) - 1.0).abs() > SHAPE_TOLERANCE {
                return Err(FilamentError::NotInextensible {
                    segment,
                    length,
                    ds,
                    tolerance: SHAPE_TOLERANCE,
                });
            }
        }
        let h4 = ds.powi(4);
        let mut f = Filament {
            params,
            ds,
            x: positions.to_vec(),
            x1: positions.to_vec(),
            x2: positions.to_vec(),
            tension: vec![0.0; n - 1],
            anchors: [positions[0], positions[n - 1]],
            d4: D4Rows {
                ends: [([0.0; 5], [0.0; 3]); 4],
                interior: [1.0, -4.0, 6.0, -4.0, 1.0].map(|c| c / h4),
                n,
            },
        };
        f.d4.ends = [0, 1, n - 2, n - 1].map(|i| f.d4_row(i));
        Ok(f)
    }

    /// Give the filament the nodal velocities `velocity` (a past consistent with them, for a
    /// scheme that carries positions only).
    pub fn set_velocity(&mut self, velocity: &[V3], dt: f64) -> Result<(), FilamentError> {
        self.check_len("velocity", velocity.len())?;
        for i in 0..self.x.len() {
            self.x1[i] = sub(self.x[i], scale(velocity[i], dt));
            self.x2[i] = sub(self.x[i], scale(velocity[i], 2.0 * dt));
        }
        Ok(())
    }

    fn check_len(&self, what: &'static str, got: usize) -> Result<(), FilamentError> {
        if got != self.x.len() {
            return Err(FilamentError::LengthMismatch {
                what,
                got,
                expected: self.x.len(),
            });
        }
        Ok(())
    }

    pub fn params(&self) -> &FilamentParams {
        &self.params
    }
    pub fn nodes(&self) -> usize {
        self.x.len()
    }
    pub fn spacing(&self) -> f64 {
        self.ds
    }
    pub fn positions(&self) -> &[V3] {
        &self.x
    }
    /// Xⁿ⁻¹: the positions one step back.
    pub fn previous_positions(&self) -> &[V3] {
        &self.x1
    }
    /// The state that determines the next steps: Xⁿ, Xⁿ⁻¹, Xⁿ⁻² and the last tension.
    pub fn state(&self) -> [&[V3]; 3] {
        [&self.x, &self.x1, &self.x2]
    }

    /// Restore a state of [`Filament::state`] and the tension (lengths must match).
    pub fn restore(&mut self, levels: [&[V3]; 3], tension: &[f64]) -> Result<(), FilamentError> {
        for l in levels {
            self.check_len("restored positions", l.len())?;
        }
        if tension.len() != self.tension.len() {
            return Err(FilamentError::LengthMismatch {
                what: "restored tension",
                got: tension.len(),
                expected: self.tension.len(),
            });
        }
        self.x.copy_from_slice(levels[0]);
        self.x1.copy_from_slice(levels[1]);
        self.x2.copy_from_slice(levels[2]);
        self.tension.copy_from_slice(tension);
        Ok(())
    }

    /// Tension at the mid-nodes, from the last step.
    pub fn tension(&self) -> &[f64] {
        &self.tension
    }

    /// Row of D⁴ = ∂⁴/∂s⁴ at node i: coefficients of X_{i-2} .. X_{i+2} (1/Δs⁴ included) after
    /// the ghost nodes are replaced by the end conditions, and a constant (clamped ends). Rows of
    /// fixed nodes are not used.
    fn d4_row(&self, i: usize) -> ([f64; 5], V3) {
        let n = self.x.len();
        let last = n - 1;
        let h4 = self.ds.powi(4);
        let mut c = [1.0, -4.0, 6.0, -4.0, 1.0];
        let mut k = [0.0; 3];
        // Ghost X_{-g} (g = 1, 2) at the start, X_{N+g} at the end, in terms of real nodes:
        // free:    X_{-1} = 2X_0 - X_1,    X_{-2} = 4X_0 - 4X_1 + X_2   (X_ss = X_sss = 0)
        // hinged:  X_{-1} = 2X_0 - X_1                                  (X_ss = 0)
        // clamped: X_{-1} = X_1 - 2Δs t                                  (X_s = t)
        for o in 0..5 {
            let j = i as isize + o as isize - 2;
            let (g, at_start) = if j < 0 {
                ((-j) as usize, true)
            } else if j > last as isize {
                ((j - last as isize) as usize, false)
            } else {
                continue;
            };
            let w = c[o];
            c[o] = 0.0;
            let end = self.params.ends[if at_start { 0 } else { 1 }];
            // Offset (in this row) of the node r steps into the filament from the end.
            let inner = |r: usize| -> usize {
                if at_start {
                    (r as isize - i as isize + 2) as usize
                } else {
                    (last as isize - r as isize - i as isize + 2) as usize
                }
            };
            match (end, g) {
                (End::Free, 1) | (End::Hinged, 1) => {
                    c[inner(0)] += 2.0 * w;
                    c[inner(1)] -= w;
                }
                (End::Free, 2) => {
                    c[inner(0)] += 4.0 * w;
                    c[inner(1)] -= 4.0 * w;
                    c[inner(2)] += w;
                }
                (End::Clamped { direction }, 1) => {
                    let t = scale(direction, 1.0 / norm(direction));
                    c[inner(1)] += w;
                    // X_{-1} = X_1 - 2Δs t at the start; X_{N+1} = X_{N-1} + 2Δs t at the end.
                    let sign = if at_start { -2.0 } else { 2.0 };
                    k = add(k, scale(t, sign * self.ds * w));
                }
                // Second ghosts of fixed ends only enter rows of fixed nodes, never used.
                _ => {}
            }
        }
        (c.map(|v| v / h4), scale(k, 1.0 / h4))
    }

    /// Advance by `dt` under the force per unit length `force` at the nodes (-F + F^f).
    pub fn step(
        &mut self,
        dt: f64,
        force: &[V3],
        work: &mut Workspace,
    ) -> Result<Diagnostics, FilamentError> {
        self.step_with_drag(dt, force, Drag::default(), work)
    }

    /// As [`Filament::step`], with the velocity-dependent forces of `drag` taken implicitly in
    /// the new node velocity Uⁿ⁺¹ = (Xⁿ⁺¹ - Xⁿ)/Δt (they join the matrix) and, in the tension
    /// equation, from the predicted velocity (X* - Xⁿ)/Δt.
    pub fn step_with_drag(
        &mut self,
        dt: f64,
        force: &[V3],
        drag: Drag,
        work: &mut Workspace,
    ) -> Result<Diagnostics, FilamentError> {
        let Drag {
            kappa,
            target,
            rotation,
        } = drag;
        for (what, value) in [
            ("drag coefficient κ", kappa),
            ("rotational drag c", rotation),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(FilamentError::InvalidDrag { what, value });
            }
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FilamentError::NonPositiveTimeStep { value: dt });
        }
        self.check_len("force", force.len())?;
        if let Some(t) = target {
            self.check_len("drag target velocities", t.len())?;
        }
        let n = self.x.len();
        let m = n - 1;
        let (a, b) = self.params.coefficients();
        let (ds, dt2) = (self.ds, dt * dt);
        let inv_ds2 = 1.0 / (ds * ds);
        let [start, end] = self.params.ends;
        let (gravity, bending) = (self.params.gravity, self.params.bending);
        let zeros = [[0.0; 3]; 0];
        let (target, kappa) = match target {
            Some(t) => (t, kappa),
            None => (&zeros[..], 0.0),
        };
        // Disjoint borrows of the state and scratch, cut to their lengths so that the loops
        // below index without bounds checks.
        work.fit(n);
        let Filament {
            x,
            x1,
            x2,
            tension,
            anchors,
            d4,
            ..
        } = self;
        let d4 = *d4;
        let Workspace {
            predicted,
            external,
            fluid_acc,
            rhs,
            lower,
            diag,
            upper,
            rhs_t,
            matrix,
        } = work;
        let force = &force[..n];
        let (predicted, external, fluid_acc) =
            (&mut predicted[..n], &mut external[..n], &mut fluid_acc[..n]);
        let (lower, diag, upper, rhs_t) = (
            &mut lower[..m],
            &mut diag[..m],
            &mut upper[..m],
            &mut rhs_t[..m],
        );
        let rhs = &mut rhs[..n];

        // 1. Predicted position and the fluid-particle acceleration (b = 1 only).
        {
            let (x, x1, x2) = (&x[..n], &x1[..n], &x2[..n]);
            for i in 0..n {
                predicted[i] = sub(scale(x[i], 2.0), x1[i]);
                let acc = add(sub(x[i], scale(x1[i], 2.0)), x2[i]);
                fluid_acc[i] = scale(acc, b / dt2);
            }
        }

        // 2. F_ext = b X_f,tt - B X*_ssss + g + f (+ the drag at the predicted velocity).
        bending_term(&d4, bending, predicted, external);
        {
            let x = &x[..n];
            for i in 0..n {
                let mut f_ext = add(add(sub(fluid_acc[i], external[i]), gravity), force[i]);
                if kappa != 0.0 {
                    let u_star = scale(sub(predicted[i], x[i]), 1.0 / dt);
                    f_ext = add(f_ext, scale(sub(target[i], u_star), kappa));
                }
                if rotation != 0.0 {
                    let d2 = sub(
                        second_difference(predicted, i, ds),
                        second_difference(x, i, ds),
                    );
                    f_ext = add(f_ext, scale(d2, rotation / dt));
                }
                external[i] = f_ext;
            }
        }

        // 3. Tension at the mid-nodes.
        {
            let (x, x1) = (&x[..n], &x1[..n]);
            let tangent = |x: &[V3], k: usize| scale(sub(x[k + 1], x[k]), 1.0 / ds);
            // The off-diagonal X*_s,k · X*_s,k-1 is shared by rows k (lower) and k-1 (upper).
            let mut before = [0.0; 3];
            for k in 0..m {
                let d = tangent(predicted, k);
                let (dn, d1) = (tangent(x, k), tangent(x1, k));
                let rate = scale(sub(dn, d1), 1.0 / dt);
                let penalty = 0.5 * a * (1.0 - 2.0 * dot(dn, dn) + dot(d1, d1)) / dt2;
                let df = scale(sub(external[k + 1], external[k]), 1.0 / ds);
                rhs_t[k] = penalty - a * dot(rate, rate) - dot(d, df);
                diag[k] = -2.0 * dot(d, d) * inv_ds2;
                let c = dot(d, before) * inv_ds2;
                lower[k] = c;
                if k > 0 {
                    upper[k - 1] = c;
                }
                before = d;
            }
            upper[m - 1] = 0.0;
            // Ends: T = 0 at a free end, (T X_s)_{-1/2} = -(T X_s)_{1/2}; at a fixed end the end
            // node's balance (T X_s)_s + F_ext = 0 gives (T X_s)_{-1/2} = (T X_s)_{1/2} + Δs F_ext.
            for (which, kk, node) in [(start, 0, 0), (end, m - 1, n - 1)] {
                let d = tangent(predicted, kk);
                let dd = dot(d, d) * inv_ds2;
                if which.is_fixed() {
                    diag[kk] += dd;
                    let sign = if node == 0 { -1.0 } else { 1.0 };
                    rhs_t[kk] += sign * dot(d, external[node]) / ds;
                } else {
                    diag[kk] -= dd;
                }
            }
            tension.copy_from_slice(rhs_t);
            solve_tridiagonal(lower, diag, upper, tension);
        }

        // 4. Penta-diagonal position update: (a/Δt²) X - (T X_s)_s + B X_ssss = rhs.
        {
            let (x, x1, tension) = (&x[..n], &x1[..n], &tension[..m]);
            let rows = &mut matrix.rows[..n];
            for i in 0..n {
                let fixed = (i == 0 && start.is_fixed()) || (i == n - 1 && end.is_fixed());
                if fixed {
                    rows[i] = [0.0, 0.0, 1.0, 0.0, 0.0];
                    rhs[i] = anchors[if i == 0 { 0 } else { 1 }];
                    continue;
                }
                let (c4, k4) = d4.row(i);
                let mut row = c4.map(|c| bending * c);
                row[2] += a / dt2 + kappa / dt;
                // -(T X_s)_s: T_{i+1/2}(X_{i+1} - X_i) - T_{i-1/2}(X_i - X_{i-1}), over Δs²; at a
                // free end the mirrored half doubles the one segment there. The rotational drag
                // c ∂s²Uⁿ⁺¹ has the same stencil as a tension c/Δt.
                let (tp, tm) = if i == 0 {
                    (2.0 * (tension[0] + rotation / dt), 0.0)
                } else if i == m {
                    (0.0, 2.0 * (tension[m - 1] + rotation / dt))
                } else {
                    (tension[i] + rotation / dt, tension[i - 1] + rotation / dt)
                };
                row[3] -= tp * inv_ds2;
                row[1] -= tm * inv_ds2;
                row[2] += (tp + tm) * inv_ds2;
                rows[i] = row;
                let mut known = add(add(fluid_acc[i], gravity), force[i]);
                if kappa != 0.0 {
                    known = add(known, scale(add(target[i], scale(x[i], 1.0 / dt)), kappa));
                }
                if rotation != 0.0 {
                    known = sub(known, scale(second_difference(x, i, ds), rotation / dt));
                }
                let inertia = scale(sub(scale(x[i], 2.0), x1[i]), a / dt2);
                rhs[i] = sub(add(inertia, known), scale(k4, bending));
            }
        }
        matrix.factor();
        matrix.solve3(rhs);

        // 5. Shift the time levels.
        std::mem::swap(x2, x1);
        std::mem::swap(x1, x);
        x.copy_from_slice(rhs);
        Ok(self.diagnostics())
    }

    /// Diagnostics of the current shape.
    pub fn diagnostics(&self) -> Diagnostics {
        let x = &self.x[..];
        let n = x.len();
        let inv_ds2 = 1.0 / (self.ds * self.ds);
        // v·0 is 0 for finite v and NaN otherwise: one NaN test for the whole filament.
        let probe = x.iter().flatten().fold(0.0, |s, v| s + v * 0.0);
        // Strain per segment, and ∫ |X_ss|² ds over the interior nodes (X_ss = (d_k - d_{k-1})/Δs²
        // from the segment vectors d; it vanishes at free and hinged ends, which are left out).
        let mut inext = 0.0_f64;
        let mut curv = 0.0;
        let mut before = sub(x[1], x[0]);
        for k in 0..n - 1 {
            let d = sub(x[k + 1], x[k]);
            let e = (dot(d, d) * inv_ds2 - 1.0).abs();
            if e > inext {
                inext = e;
            }
            let xss = sub(d, before);
            curv += dot(xss, xss);
            before = d;
        }
        curv *= inv_ds2 * inv_ds2 * self.ds;
        let e2e = sub(x[n - 1], x[0]);
        let len = norm(e2e);
        Diagnostics {
            inextensibility_error: inext,
            curvature_integral: curv,
            end_to_end: len,
            orientation: if len > 0.0 {
                scale(e2e, 1.0 / len)
            } else {
                [0.0; 3]
            },
            finite: probe == 0.0,
        }
    }
}

/// B X_ssss at every node of `x`, from the rows `d4`. At a fixed end the value is not used (see
/// the module notes: that node's force cancels from the tension equation).
fn bending_term(d4: &D4Rows, b: f64, x: &[V3], out: &mut [V3]) {
    let n = x.len();
    let out = &mut out[..n];
    let row = |i: usize| {
        let (c, k) = d4.row(i);
        let mut acc = k;
        for o in 0..5 {
            let j = i as isize + o as isize - 2;
            if (0..n as isize).contains(&j) && c[o] != 0.0 {
                acc = add(acc, scale(x[j as usize], c[o]));
            }
        }
        scale(acc, b)
    };
    for i in [0, 1, n - 2, n - 1] {
        out[i] = row(i);
    }
    // Interior: the plain (symmetric) stencil, on real nodes only.
    let c = d4.interior.map(|v| v * b);
    for (o, w) in out[2..n - 2].iter_mut().zip(x.windows(5)) {
        let (a, b) = (add(w[0], w[4]), add(w[1], w[3]));
        *o = add(add(scale(a, c[0]), scale(b, c[1])), scale(w[2], c[2]));
    }
}

/// The inextensible planar shape of `nodes` nodes and length `length` that starts at `start`
/// with tangent cos θ(s) e₁ + sin θ(s) e₂, θ evaluated at the segment midpoints: every segment
/// is exactly Δs long.
pub fn shape_from_angle(
    nodes: usize,
    length: f64,
    start: V3,
    e1: V3,
    e2: V3,
    angle: impl Fn(f64) -> f64,
) -> Vec<V3> {
    let ds = length / (nodes.max(2) - 1) as f64;
    let mut x = vec![start; nodes];
    for i in 1..nodes {
        let th = angle((i as f64 - 0.5) * ds);
        x[i] = add(
            x[i - 1],
            add(scale(e1, ds * th.cos()), scale(e2, ds * th.sin())),
        );
    }
    x
}
