//! One time step of the fractional-step method (the paper's §2.3.3, after Kim & Moin and CaNS):
//!
//! ```text
//!   1. C^n = -∇·(u^n u^n)                                   (advection, explicit)
//!   2. (I - a L) u* = (I + a L) u^n + dt [3/2 C^n - 1/2 C^{n-1} + f + g(t^{n+1/2})]
//!                     - dt G p^{n-1/2},          a = dt/(2 Re), wall values at t^n and t^{n+1}
//!   3. L φ = D u* / dt                                      (pressure Poisson, Neumann walls)
//!   4. u^{n+1} = u* - dt G φ
//!   5. p^{n+1/2} = p^{n-1/2} + φ - a L φ                    (L φ = D u*/dt: no extra solve)
//! ```
//!
//! AB2 for advection, Crank–Nicolson for diffusion (one direct Helmholtz solve per component),
//! incremental pressure correction. The first step has no C^{n-1}: it takes C^{-1} = C^0, an
//! Euler step whose O(dt²) local error keeps the scheme second order overall. f is the explicit
//! body force (spread from the markers), g the imposed mean pressure gradient, -dP/dx.

use crate::boundary::{Harmonic, Walls};
use crate::diagnostics::Measured;
use crate::error::FluidError;
use crate::field::{Field, Velocity};
use crate::grid::{Component, Grid};
use crate::operators::{
    add_wall_terms, advection, apply_laplacian_then, divergence, subtract_gradient_plane,
    subtract_gradient_row, AdvectionScratch, Neighbours, YStencil,
};
use crate::rows::Rows;
use crate::slab::Slabs;
use crate::spectral::{SpectralSolver, SpectralWork};
use rayon::prelude::*;

/// Physical and numerical parameters of the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidParams {
    /// Re = ρ γ̇ L²/μ; the viscous term is ∇²u / Re.
    pub reynolds: f64,
    pub dt: f64,
    pub walls: Walls,
    /// Imposed mean pressure gradient (dP/dx, dP/dz); it drives the flow as a body force -dP/dx.
    pub pressure_gradient: [Harmonic; 2],
}

impl FluidParams {
    pub fn new(reynolds: f64, dt: f64, walls: Walls) -> FluidParams {
        FluidParams {
            reynolds,
            dt,
            walls,
            pressure_gradient: [Harmonic::default(); 2],
        }
    }
    pub fn validate(&self) -> Result<(), FluidError> {
        if !(self.reynolds.is_finite() && self.reynolds > 0.0) {
            return Err(FluidError::NonPositiveReynolds {
                value: self.reynolds,
            });
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(FluidError::NonPositiveTimeStep { value: self.dt });
        }
        self.walls.validate()?;
        self.pressure_gradient[0].validate("pressure_gradient.x")?;
        self.pressure_gradient[1].validate("pressure_gradient.z")
    }
}

/// Mean viscous wall shear stress (1/Re) ∂(u, w)/∂y on one wall, averaged over x and z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WallShear {
    pub bottom: [f64; 2],
    pub top: [f64; 2],
}

/// The first non-finite value found, if any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFinite {
    pub component: Component,
    pub index: [usize; 3],
    pub value: f64,
}

/// Health of the solution after a step, for the driver to act on.
/// Volume means of products of velocity fluctuations (see [`FluidSolver::fluctuations`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Fluctuations {
    pub uv: f64,
    pub uu: f64,
    pub vv: f64,
    pub ww: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Health {
    pub step: u64,
    pub time: f64,
    /// max |D u| at cell centres.
    pub max_divergence: f64,
    /// max |D u| Δx / max |u|: the divergence relative to the velocity scale of the grid.
    pub relative_divergence: f64,
    /// Δt (max|u|/Δx + max|v|/Δy + max|w|/Δz).
    pub cfl: f64,
    /// ½ Σ |u|² ΔV over the stored points.
    pub kinetic_energy: f64,
    pub wall_shear: WallShear,
    pub non_finite: Option<NonFinite>,
}

impl Health {
    pub fn is_finite(&self) -> bool {
        self.non_finite.is_none()
    }
}

/// What a checkpoint must hold to continue bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct FluidState {
    pub velocity: Velocity,
    pub pressure: Field,
    pub advection_old: Velocity,
    pub has_old: bool,
    pub time: f64,
    pub step: u64,
}

impl FluidState {
    /// Its fields, in the order the slab code sends them: u, v, w, p, then C^{n-1} u, v, w.
    pub fn fields(&self) -> [&Field; 7] {
        let (v, c) = (&self.velocity, &self.advection_old);
        [&v.u, &v.v, &v.w, &self.pressure, &c.u, &c.v, &c.w]
    }

    /// A fluid at rest at t = 0 on `grid` (the shape a checkpoint's fields are read into).
    pub fn zeros(grid: &Grid) -> FluidState {
        FluidState {
            velocity: Velocity::zeros(grid),
            pressure: Field::centred(grid),
            advection_old: Velocity::zeros(grid),
            has_old: false,
            time: 0.0,
            step: 0,
        }
    }
}

/// The scalars a step changes, as they were at its start.
#[derive(Debug, Clone, Copy)]
struct Undo {
    has_old: bool,
    time: f64,
    step: u64,
}

/// The Navier–Stokes solver: owns the fields, the direct solvers and every scratch buffer.
pub struct FluidSolver {
    grid: Grid,
    params: FluidParams,
    nb: Neighbours,
    vel: Velocity,
    p: Field,
    conv: Velocity,
    conv_old: Velocity,
    advection_scratch: AdvectionScratch,
    /// The whole grid as one slab, for the diagnostics by rows.
    whole: Slabs,
    has_old: bool,
    star: Velocity,
    /// p^{n-1/2} after a step (the step writes p^{n+1/2} here and swaps), so that the step can
    /// be undone.
    p_start: Field,
    /// What a step changed besides the swapped buffers, while it can be undone.
    undo: Option<Undo>,
    /// `conv` holds C(u^n) of the current velocity: the step was undone, and is taken again.
    advection_current: bool,
    phi: Field,
    div: Field,
    helmholtz_centre: SpectralSolver,
    helmholtz_face: SpectralSolver,
    poisson: SpectralSolver,
    work: SpectralWork,
    /// Scratch of the second concurrent Helmholtz solve, made on the first multi-threaded step.
    work_second: Option<SpectralWork>,
    time: f64,
    step: u64,
}

impl FluidSolver {
    /// A fluid at rest at t = 0.
    pub fn new(grid: Grid, params: FluidParams) -> Result<FluidSolver, FluidError> {
        params.validate()?;
        let a = params.dt / (2.0 * params.reynolds);
        Ok(FluidSolver {
            nb: Neighbours::new(&grid),
            vel: Velocity::zeros(&grid),
            p: Field::centred(&grid),
            conv: Velocity::zeros(&grid),
            conv_old: Velocity::zeros(&grid),
            advection_scratch: AdvectionScratch::default(),
            whole: Slabs::new(&grid, 1)?,
            has_old: false,
            star: Velocity::zeros(&grid),
            p_start: Field::centred(&grid),
            undo: None,
            advection_current: false,
            phi: Field::centred(&grid),
            div: Field::centred(&grid),
            helmholtz_centre: SpectralSolver::new(&grid, YStencil::DirichletCentre, 1.0, -a),
            helmholtz_face: SpectralSolver::new(&grid, YStencil::DirichletFace, 1.0, -a),
            poisson: SpectralSolver::new(&grid, YStencil::NeumannCentre, 0.0, 1.0),
            work: SpectralWork::new(&grid),
            work_second: None,
            time: 0.0,
            step: 0,
            grid,
            params,
        })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    pub fn params(&self) -> &FluidParams {
        &self.params
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn step_count(&self) -> u64 {
        self.step
    }
    pub fn velocity(&self) -> &Velocity {
        &self.vel
    }
    pub fn pressure(&self) -> &Field {
        &self.p
    }

    /// Set the velocity (and restart the AB2 history); the wall planes of v are set to zero.
    pub fn set_velocity(&mut self, vel: &Velocity) {
        self.vel.clone_from(vel);
        let (plane, ny) = (self.grid.plane(), self.grid.ny);
        self.vel.v.data[..plane].fill(0.0);
        self.vel.v.data[ny * plane..].fill(0.0);
        self.has_old = false;
        self.forget_step();
    }
    /// Set the pressure p^{n-1/2} that the next step starts from.
    pub fn set_pressure(&mut self, p: &Field) {
        self.p.clone_from(p);
        self.forget_step();
    }

    /// After a change of the state, the last step can no longer be undone.
    fn forget_step(&mut self) {
        self.undo = None;
        self.advection_current = false;
    }

    /// Undo the last step: the state is again, bit for bit, that of its start (nothing is
    /// copied: the step's buffers are swapped back). The advection term of that state is kept,
    /// so that the step taken again (with another force: implicit coupling) does not recompute
    /// it. Only the last step, and only once, can be undone.
    pub fn undo_step(&mut self) -> Result<(), FluidError> {
        let undo = self.undo.take().ok_or(FluidError::NoStepToUndo)?;
        std::mem::swap(&mut self.vel, &mut self.star);
        std::mem::swap(&mut self.p, &mut self.p_start);
        std::mem::swap(&mut self.conv_old, &mut self.conv);
        self.has_old = undo.has_old;
        self.time = undo.time;
        self.step = undo.step;
        self.advection_current = true;
        Ok(())
    }

    /// Change the time step: the Helmholtz factors depend on it. The AB2 history is kept with
    /// constant coefficients, so a change costs one step of first-order accuracy.
    pub fn set_dt(&mut self, dt: f64) -> Result<(), FluidError> {
        retime(
            &mut self.params,
            dt,
            [&mut self.helmholtz_centre, &mut self.helmholtz_face],
        )
    }

    pub fn checkpoint(&self) -> FluidState {
        FluidState {
            velocity: self.vel.clone(),
            pressure: self.p.clone(),
            advection_old: self.conv_old.clone(),
            has_old: self.has_old,
            time: self.time,
            step: self.step,
        }
    }
    pub fn restore(&mut self, state: &FluidState) {
        self.vel.clone_from(&state.velocity);
        self.p.clone_from(&state.pressure);
        self.conv_old.clone_from(&state.advection_old);
        self.has_old = state.has_old;
        self.time = state.time;
        self.step = state.step;
        self.forget_step();
    }

    /// Advance from t^n to t^{n+1} with the explicit body force `force` (at the velocity
    /// locations; v on the wall planes is ignored), and report the health of u^{n+1}.
    pub fn step(&mut self, force: Option<&Velocity>) -> Health {
        self.advance(force);
        self.health()
    }

    /// [`Self::step`], with the fluctuations and the inner velocity difference of u^{n+1}
    /// too ([`Self::fluctuations_and_inner_difference`]), in two passes over the fields.
    pub fn step_measured(&mut self, force: Option<&Velocity>) -> (Health, Fluctuations, f64) {
        self.advance(force);
        self.diagnostics()
    }

    /// The health, fluctuations and inner velocity difference of the current velocity, in two
    /// passes (what [`Self::health`] and [`Self::fluctuations_and_inner_difference`] give, for
    /// the cost of three).
    pub fn diagnostics(&self) -> (Health, Fluctuations, f64) {
        self.measured().measure(&self.params, self.time, self.step)
    }

    fn advance(&mut self, force: Option<&Velocity>) {
        let g = self.grid;
        let FluidParams { reynolds, dt, .. } = self.params;
        let a = dt / (2.0 * reynolds);
        let t1 = self.time + dt;
        let plane = g.plane();

        // 1. Advection at t^n (already in `conv` when the step is taken again after an undo).
        if !std::mem::take(&mut self.advection_current) {
            advection(
                &g,
                &self.nb,
                &self.vel,
                &mut self.conv,
                &mut self.advection_scratch,
            );
        }
        let undo = Undo {
            has_old: self.has_old,
            time: self.time,
            step: self.step,
        };

        // 2. Right-hand side and Helmholtz solves for u*.
        for c in Component::ALL {
            // The first step has no C^{n-1}: C^n serves (`conv_old` is left as it is, so that
            // the step can be undone).
            let old = if self.has_old {
                &self.conv_old
            } else {
                &self.conv
            };
            let parts = Explicit {
                vel: &self.vel,
                conv: &self.conv,
                conv_old: old,
                p: &self.p,
                force,
            };
            right_hand_side(
                &g,
                &self.nb,
                &self.params,
                self.time,
                c,
                &parts,
                &mut self.star,
            );
        }
        let Velocity { u, v, w } = &mut self.star;
        let v_unknowns = &mut v.data[plane..g.ny * plane];
        if rayon::current_num_threads() == 1 {
            self.helmholtz_centre.solve(&mut u.data, &mut self.work);
            self.helmholtz_face.solve(v_unknowns, &mut self.work);
            self.helmholtz_centre.solve(&mut w.data, &mut self.work);
        } else {
            // u* and w* are independent: solve them side by side, each plane by plane (the
            // order that moves the least memory), then v* with all threads. Both orders give the
            // same bits, so the result does not depend on the thread count.
            let second = self
                .work_second
                .get_or_insert_with(|| SpectralWork::new(&g));
            let (hc, work) = (&self.helmholtz_centre, &mut self.work);
            rayon::join(
                || hc.solve_serial(&mut u.data, work),
                || hc.solve_serial(&mut w.data, second),
            );
            self.helmholtz_face.solve(v_unknowns, &mut self.work);
        }
        self.star.v.data[..plane].fill(0.0);
        self.star.v.data[g.ny * plane..].fill(0.0);

        // 3. Pressure Poisson equation.
        divergence(&g, &self.nb, &self.star, &mut self.div);
        let inv_dt = 1.0 / dt;
        self.phi
            .data
            .par_iter_mut()
            .zip(self.div.data.par_iter())
            .for_each(|(phi, d)| *phi = d * inv_dt);
        self.poisson.solve(&mut self.phi.data, &mut self.work);

        // 4. Projection and 5. pressure update, p^{n+1/2} = p^{n-1/2} + φ - a L φ with
        // L φ = D u*/dt, in one pass; p^{n+1/2} goes to `p_start` and the two are swapped.
        let k = a * inv_dt;
        let (nb, phi, div) = (&self.nb, &self.phi, &self.div);
        let Velocity { u, v, w } = &mut self.star;
        u.data
            .par_chunks_mut(plane)
            .zip(w.data.par_chunks_mut(plane))
            .zip(v.data[..g.ny * plane].par_chunks_mut(plane))
            .zip(self.p.data.par_chunks(plane))
            .zip(self.p_start.data.par_chunks_mut(plane))
            .enumerate()
            .for_each(|(j, ((((u, w), v), p), p_new))| {
                subtract_gradient_plane(&g, nb, phi, dt, Component::U, j, u);
                subtract_gradient_plane(&g, nb, phi, dt, Component::W, j, w);
                if j > 0 {
                    subtract_gradient_plane(&g, nb, phi, dt, Component::V, j, v);
                }
                let (phi, div) = (phi.plane_slice(j), div.plane_slice(j));
                for q in 0..plane {
                    p_new[q] = p[q] + (phi[q] - k * div[q]);
                }
            });
        std::mem::swap(&mut self.vel, &mut self.star);
        std::mem::swap(&mut self.p, &mut self.p_start);
        self.undo = Some(undo);

        std::mem::swap(&mut self.conv_old, &mut self.conv);
        self.has_old = true;
        self.time = t1;
        self.step += 1;
    }

    /// The diagnostics' view of the fluid: the whole grid as one slab.
    fn measured(&self) -> Measured<'_> {
        Measured {
            rows: Rows::serial(&self.whole, self.grid.nx),
            grid: &self.grid,
            stored: &self.grid,
            nb: &self.nb,
            vel: &self.vel,
        }
    }

    /// Diagnostics of the current velocity, in one pass over the rows
    /// ([`crate::diagnostics`]; the same bits as on any number of slabs).
    pub fn health(&self) -> Health {
        self.measured().health(&self.params, self.time, self.step)
    }

    /// Volume means of the velocity fluctuations about the plane (x–z) means of each y-cell:
    /// ⟨u′v′⟩ with both at cell centres (the Reynolds shear stress is −⟨u′v′⟩), and ⟨u′²⟩,
    /// ⟨v′²⟩, ⟨w′²⟩ on each component's own points (v at the interior faces).
    pub fn fluctuations(&self) -> Fluctuations {
        self.measured().fluctuations().0
    }

    /// [`Self::fluctuations`], and ⟨u⟩ of the last row of cell centres less that of the first.
    pub fn fluctuations_and_inner_difference(&self) -> (Fluctuations, f64) {
        self.measured().fluctuations()
    }
}

/// A new Δt in `params`, validated, and the Helmholtz solvers' factors, which depend on it
/// (the serial solver's and a slab's).
pub(crate) fn retime(
    params: &mut FluidParams,
    dt: f64,
    helmholtz: [&mut SpectralSolver; 2],
) -> Result<(), FluidError> {
    let new = FluidParams { dt, ..*params };
    new.validate()?;
    *params = new;
    let a = dt / (2.0 * new.reynolds);
    for solver in helmholtz {
        solver.set_coefficients(1.0, -a);
    }
    Ok(())
}

/// What the explicit part of a step's right-hand side reads, each on the grid it is stored on
/// (the whole grid, or a slab with its halos).
pub(crate) struct Explicit<'a> {
    pub vel: &'a Velocity,
    pub conv: &'a Velocity,
    /// C^{n-1}, or C^n on the first step.
    pub conv_old: &'a Velocity,
    pub p: &'a Field,
    pub force: Option<&'a Velocity>,
}

/// The right-hand side of component c's Helmholtz solve into `star` on its unknown planes:
/// u^n + a L u^n + Δt (3/2 C^n − 1/2 C^{n−1} + body + f) − Δt G p^{n−1/2}, plus the walls'
/// terms, row by row, on storage grid `g` (whose nz may be a slab's rows with halos) with
/// neighbours `nb`. One code for the whole grid and the slabs, so that both have the same bits.
pub(crate) fn right_hand_side(
    g: &Grid,
    nb: &Neighbours,
    params: &FluidParams,
    time: f64,
    c: Component,
    parts: &Explicit,
    star: &mut Velocity,
) {
    let FluidParams {
        reynolds,
        dt,
        walls,
        pressure_gradient,
    } = *params;
    let a = dt / (2.0 * reynolds);
    let (t0, t1, th) = (time, time + dt, time + 0.5 * dt);
    let plane = g.plane();
    let stencil = YStencil::of(c);
    let planes = c.unknown_planes(g);
    let range = planes.start * plane..planes.end * plane;
    let un = &parts.vel.component(c).data[range.clone()];
    let rhs = &mut star.component_mut(c).data[range.clone()];
    let body = match c {
        Component::U => -pressure_gradient[0].at(th),
        Component::W => -pressure_gradient[1].at(th),
        Component::V => 0.0,
    };
    let cn = &parts.conv.component(c).data[range.clone()];
    let co = &parts.conv_old.component(c).data[range.clone()];
    // Explicit part, row by row: AB2 advection, body forces, and -G p^{n-1/2}
    // (incremental pressure correction).
    let (p_old, j0, nx) = (&parts.p.data, planes.start, g.nx);
    let f = parts.force.map(|f| &f.component(c).data[range.clone()]);
    apply_laplacian_then(g, nb, stencil, un, rhs, 1.0, a, |jb, k, row| {
        let q = jb * plane + k * nx;
        let (cn, co) = (&cn[q..q + nx], &co[q..q + nx]);
        match f {
            Some(f) => {
                let terms = row.iter_mut().zip(cn.iter().zip(co)).zip(&f[q..q + nx]);
                for ((r, (n, o)), f) in terms {
                    *r += dt * (1.5 * n - 0.5 * o + body + f);
                }
            }
            None => {
                for (r, (n, o)) in row.iter_mut().zip(cn.iter().zip(co)) {
                    *r += dt * (1.5 * n - 0.5 * o + body);
                }
            }
        }
        subtract_gradient_row(g, nb, p_old, dt, c, j0 + jb, k, row);
    });
    let (bottom, top) = match c {
        Component::U => (walls.bottom.u, walls.top.u),
        Component::W => (walls.bottom.w, walls.top.w),
        Component::V => (Harmonic::default(), Harmonic::default()),
    };
    add_wall_terms(
        g,
        stencil,
        rhs,
        a,
        bottom.at(t0) + bottom.at(t1),
        top.at(t0) + top.at(t1),
    );
}
