//! The fluid's time step on one z-slab of a split grid ([`crate::slab`]): the serial
//! [`crate::FluidSolver::step`] (AB2 advection, Crank–Nicolson diffusion, incremental pressure
//! correction) assembled from the slab parts, so that each rank's own rows get the serial
//! step's bits. The fields are held with 2 halo rows each side (the immersed boundary's
//! interpolation needs 2, the stencils 1), filled before every stencil that reads across the
//! slab's edges; the direct solves run on the own rows through
//! [`crate::spectral::SpectralSolver::solve_slabs`]. The undo of a step, the diagnostics (by
//! rows, [`crate::diagnostics`]) and the whole state for a checkpoint are the serial solver's,
//! with the same bits.

use crate::comm::Communicator;
use crate::diagnostics::Measured;
use crate::error::FluidError;
use crate::field::{Field, Velocity};
use crate::grid::{Component, Grid};
use crate::operators::{
    advection, divergence, subtract_gradient_plane, AdvectionScratch, Neighbours, YStencil,
};
use crate::rows::Rows;
use crate::slab::Slabs;
use crate::spectral::SpectralSolver;
use crate::timestepper::{
    right_hand_side, Explicit, Fluctuations, FluidParams, FluidState, Health,
};

/// Halo rows each side of every field.
pub const HALO: usize = 2;

/// One rank's part of the fluid and what its step needs.
pub struct SlabFluid {
    grid: Grid,
    slabs: Slabs,
    rank: usize,
    /// The part's own grid (nz = its rows with the halos) and neighbours.
    local: Grid,
    nb: Neighbours,
    params: FluidParams,
    vel: Velocity,
    p: Field,
    conv: Velocity,
    conv_old: Velocity,
    has_old: bool,
    star: Velocity,
    /// p^{n-1/2} after a step, so that the step can be undone (as the serial solver's).
    p_start: Field,
    /// The step count, time and AB2 flag of the last step's start, while it can be undone.
    undo: Option<(u64, f64, bool)>,
    /// `conv` holds C(u^n) of the current velocity: the step was undone, and is taken again.
    advection_current: bool,
    phi: Field,
    div: Field,
    scratch: AdvectionScratch,
    helmholtz_centre: SpectralSolver,
    helmholtz_face: SpectralSolver,
    poisson: SpectralSolver,
    time: f64,
    step: u64,
}

impl SlabFluid {
    /// Rank `rank`'s part of a fluid at rest at t = 0 (`slabs.check_halo(HALO)` must hold).
    pub fn new(grid: Grid, params: FluidParams, slabs: Slabs, rank: usize) -> SlabFluid {
        let local = slabs.halo_grid(&grid, rank, HALO);
        let a = params.dt / (2.0 * params.reynolds);
        SlabFluid {
            nb: Neighbours::for_slab(&grid, local.nz),
            vel: Velocity::zeros(&local),
            p: Field::centred(&local),
            conv: Velocity::zeros(&local),
            conv_old: Velocity::zeros(&local),
            has_old: false,
            star: Velocity::zeros(&local),
            p_start: Field::centred(&local),
            undo: None,
            advection_current: false,
            phi: Field::centred(&local),
            div: Field::centred(&local),
            scratch: AdvectionScratch::default(),
            helmholtz_centre: SpectralSolver::for_modes(
                &grid,
                YStencil::DirichletCentre,
                1.0,
                -a,
                slabs.kx(rank),
            ),
            helmholtz_face: SpectralSolver::for_modes(
                &grid,
                YStencil::DirichletFace,
                1.0,
                -a,
                slabs.kx(rank),
            ),
            poisson: SpectralSolver::for_modes(
                &grid,
                YStencil::NeumannCentre,
                0.0,
                1.0,
                slabs.kx(rank),
            ),
            time: 0.0,
            step: 0,
            grid,
            slabs,
            rank,
            local,
            params,
        }
    }

    /// The velocity, this rank's part with its halos (layout of [`Slabs::local_with_halo`]),
    /// current: filled after every step.
    pub fn velocity(&self) -> &Velocity {
        &self.vel
    }

    /// The pressure p^{n-1/2}, as [`Self::velocity`].
    pub fn pressure(&self) -> &Field {
        &self.p
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn step_count(&self) -> u64 {
        self.step
    }

    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    /// The whole grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The grid of this rank's part, with its halos (see [`Slabs::halo_grid`]).
    pub fn stored_grid(&self) -> &Grid {
        &self.local
    }

    pub fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    /// Set the velocity from the whole field (each rank takes its part), as
    /// [`crate::FluidSolver::set_velocity`]: the AB2 history restarts, the wall planes of v are
    /// zero.
    pub fn set_velocity(&mut self, whole: &Velocity) {
        let part = self.part(whole);
        self.set_velocity_part(part);
    }

    /// [`Self::set_velocity`] from this rank's part, with its halos.
    pub fn set_velocity_part(&mut self, part: Velocity) {
        self.vel = part;
        let plane = self.local.plane();
        self.vel.v.data[..plane].fill(0.0);
        self.vel.v.data[self.grid.ny * plane..].fill(0.0);
        self.has_old = false;
        self.forget_step();
    }

    /// This rank's part, with its halos, of a whole velocity field.
    fn part(&self, whole: &Velocity) -> Velocity {
        let mut part = Velocity::zeros(&self.local);
        for c in Component::ALL {
            let f = whole.component(c);
            part.component_mut(c).data =
                self.slabs
                    .local_with_halo(self.rank, &f.data, self.grid.nx, f.planes, HALO);
        }
        part
    }

    /// After a change of the state, the last step can no longer be undone.
    fn forget_step(&mut self) {
        self.undo = None;
        self.advection_current = false;
    }

    /// Whether the last step can be undone.
    pub fn can_undo(&self) -> bool {
        self.undo.is_some()
    }

    /// Undo the last step, as [`crate::FluidSolver::undo_step`]: buffers swapped back, the
    /// advection of the start kept for the step taken again.
    pub fn undo_step(&mut self) -> Result<(), FluidError> {
        let (step, time, has_old) = self.undo.take().ok_or(FluidError::NoStepToUndo)?;
        std::mem::swap(&mut self.vel, &mut self.star);
        std::mem::swap(&mut self.p, &mut self.p_start);
        std::mem::swap(&mut self.conv_old, &mut self.conv);
        (self.step, self.time, self.has_old) = (step, time, has_old);
        self.advection_current = true;
        Ok(())
    }

    /// Change the time step, as [`crate::FluidSolver::set_dt`].
    pub fn set_dt(&mut self, dt: f64) -> Result<(), FluidError> {
        crate::timestepper::retime(
            &mut self.params,
            dt,
            [&mut self.helmholtz_centre, &mut self.helmholtz_face],
        )
    }

    /// The diagnostics' view of this rank's part.
    fn measured<'a>(&'a self, comm: &'a dyn Communicator) -> Measured<'a> {
        Measured {
            rows: Rows {
                comm,
                slabs: &self.slabs,
                halo: HALO,
                nx: self.grid.nx,
            },
            grid: &self.grid,
            stored: &self.local,
            nb: &self.nb,
            vel: &self.vel,
        }
    }

    /// [`crate::FluidSolver::health`], collective, with the serial solver's bits.
    pub fn health(&self, comm: &dyn Communicator) -> Health {
        self.measured(comm)
            .health(&self.params, self.time, self.step)
    }

    /// [`crate::FluidSolver::step_measured`]'s diagnostics, collective.
    pub fn measure(&self, comm: &dyn Communicator) -> (Health, Fluctuations, f64) {
        self.measured(comm)
            .measure(&self.params, self.time, self.step)
    }

    /// [`crate::FluidSolver::fluctuations_and_inner_difference`], collective.
    pub fn fluctuations_and_inner_difference(
        &self,
        comm: &dyn Communicator,
    ) -> (Fluctuations, f64) {
        self.measured(comm).fluctuations()
    }

    /// The whole state, as [`crate::FluidSolver::checkpoint`], on rank 0 (collective: every
    /// rank's own rows are gathered there; the others get None).
    pub fn checkpoint(&self, comm: &dyn Communicator) -> Option<FluidState> {
        let velocity = self.whole(comm, &self.vel);
        let pressure = self.whole_field(comm, &self.p);
        let advection_old = self.whole(comm, &self.conv_old);
        Some(FluidState {
            velocity: velocity?,
            pressure: pressure?,
            advection_old: advection_old?,
            has_old: self.has_old,
            time: self.time,
            step: self.step,
        })
    }

    /// Continue from a whole state every rank holds, as [`crate::FluidSolver::restore`].
    pub fn restore(&mut self, state: &FluidState) {
        self.vel = self.part(&state.velocity);
        self.p.data = self.slabs.local_with_halo(
            self.rank,
            &state.pressure.data,
            self.grid.nx,
            self.grid.ny,
            HALO,
        );
        self.conv_old = self.part(&state.advection_old);
        self.has_old = state.has_old;
        self.time = state.time;
        self.step = state.step;
        self.forget_step();
    }

    /// Continue from a whole state rank 0 holds (`Some` there, ignored elsewhere): each rank
    /// gets its own rows (collective), and its halos from its neighbours.
    pub fn restore_from_root(&mut self, comm: &dyn Communicator, state: Option<&FluidState>) {
        let mut scalars = state.map_or([0.0; 3], |s| {
            [s.step as f64, s.time, f64::from(u8::from(s.has_old))]
        });
        comm.bcast(&mut scalars, 0);
        let from = state.map(FluidState::fields);
        let nx = self.grid.nx;
        let nzl = self.slabs.z(self.rank).len();
        let targets = [
            &mut self.vel.u,
            &mut self.vel.v,
            &mut self.vel.w,
            &mut self.p,
            &mut self.conv_old.u,
            &mut self.conv_old.v,
            &mut self.conv_old.w,
        ];
        for (q, f) in targets.into_iter().enumerate() {
            let planes = f.planes;
            let counts: Vec<usize> = (0..self.slabs.ranks())
                .map(|r| self.slabs.z(r).len() * nx * planes)
                .collect();
            // The root's send: each rank's own rows in turn.
            let send: Vec<f64> = from.map_or_else(Vec::new, |whole| {
                (0..self.slabs.ranks())
                    .flat_map(|r| self.slabs.local(r, &whole[q].data, nx, planes))
                    .collect()
            });
            let own = comm.scatterv(&send, &counts, 0);
            put_own_rows(&own, &mut f.data, nx, nzl, planes);
            fill(&self.slabs, comm, f, nx);
        }
        self.step = scalars[0] as u64;
        self.time = scalars[1];
        self.has_old = scalars[2] != 0.0;
        self.forget_step();
    }

    /// The whole of a velocity field of which every rank holds its part, on rank 0
    /// (collective; None elsewhere).
    pub fn whole(&self, comm: &dyn Communicator, part: &Velocity) -> Option<Velocity> {
        let (u, v, w) = (
            self.whole_field(comm, &part.u),
            self.whole_field(comm, &part.v),
            self.whole_field(comm, &part.w),
        );
        Some(Velocity {
            u: u?,
            v: v?,
            w: w?,
        })
    }

    /// The whole of a field of which every rank holds its part with halos, on rank 0
    /// (collective; None elsewhere).
    pub fn whole_field(&self, comm: &dyn Communicator, part: &Field) -> Option<Field> {
        let own = own_rows(
            &part.data,
            self.grid.nx,
            self.slabs.z(self.rank).len(),
            part.planes,
        );
        gather_own(comm, &self.slabs, &self.grid, &own, part.planes)
    }

    /// One step, as [`crate::FluidSolver::step`]: `force` is this rank's part of the spread
    /// force (layout of [`Self::velocity`]; its halos are not read).
    pub fn step(&mut self, comm: &dyn Communicator, force: Option<&Velocity>) {
        let (g, lg) = (self.grid, self.local);
        let FluidParams { reynolds, dt, .. } = self.params;
        let a = dt / (2.0 * reynolds);
        let t1 = self.time + dt;
        let plane = lg.plane();
        let (nx, nzl) = (g.nx, self.slabs.z(self.rank).len());

        // 1. Advection at t^n, from the velocity with its halos (already in `conv` when the
        // step is taken again after an undo).
        if !std::mem::take(&mut self.advection_current) {
            advection(&lg, &self.nb, &self.vel, &mut self.conv, &mut self.scratch);
        }
        fill(&self.slabs, comm, &mut self.p, nx);
        let undo = (self.step, self.time, self.has_old);

        // 2. Right-hand side and Helmholtz solves for u*, on the own rows.
        for c in Component::ALL {
            let parts = Explicit {
                vel: &self.vel,
                conv: &self.conv,
                conv_old: if self.has_old {
                    &self.conv_old
                } else {
                    &self.conv
                },
                p: &self.p,
                force,
            };
            right_hand_side(
                &lg,
                &self.nb,
                &self.params,
                self.time,
                c,
                &parts,
                &mut self.star,
            );
            let planes = c.unknown_planes(&g);
            let rhs =
                &mut self.star.component_mut(c).data[planes.start * plane..planes.end * plane];
            // The solve on the own rows, and back.
            let solver = match c {
                Component::V => &self.helmholtz_face,
                _ => &self.helmholtz_centre,
            };
            let mut own = own_rows(rhs, nx, nzl, planes.len());
            solver.solve_slabs(&mut own, &self.slabs, comm);
            put_own_rows(&own, rhs, nx, nzl, planes.len());
        }
        self.star.v.data[..plane].fill(0.0);
        self.star.v.data[g.ny * plane..].fill(0.0);

        // 3. Pressure Poisson equation.
        fill(&self.slabs, comm, &mut self.star.w, nx);
        divergence(&lg, &self.nb, &self.star, &mut self.div);
        let inv_dt = 1.0 / dt;
        for (phi, d) in self.phi.data.iter_mut().zip(&self.div.data) {
            *phi = d * inv_dt;
        }
        let mut own = own_rows(&self.phi.data, nx, nzl, g.ny);
        self.poisson.solve_slabs(&mut own, &self.slabs, comm);
        put_own_rows(&own, &mut self.phi.data, nx, nzl, g.ny);
        fill(&self.slabs, comm, &mut self.phi, nx);

        // 4. Projection and 5. pressure update, p^{n+1/2} = p^{n-1/2} + φ - a L φ.
        let k = a * inv_dt;
        let (nb, phi, div) = (&self.nb, &self.phi, &self.div);
        let Velocity { u, v, w } = &mut self.star;
        for j in 0..g.ny {
            let r = j * plane..(j + 1) * plane;
            subtract_gradient_plane(&lg, nb, phi, dt, Component::U, j, &mut u.data[r.clone()]);
            subtract_gradient_plane(&lg, nb, phi, dt, Component::W, j, &mut w.data[r.clone()]);
            if j > 0 {
                subtract_gradient_plane(&lg, nb, phi, dt, Component::V, j, &mut v.data[r.clone()]);
            }
            let (phi, div, p) = (
                phi.plane_slice(j),
                div.plane_slice(j),
                &self.p.data[r.clone()],
            );
            for (q, pn) in self.p_start.data[r].iter_mut().enumerate() {
                *pn = p[q] + (phi[q] - k * div[q]);
            }
        }
        std::mem::swap(&mut self.vel, &mut self.star);
        // The velocity's halos are kept current (set, restored, or filled here), for the
        // next step's stencils, the diagnostics and the interpolation at the markers.
        for c in Component::ALL {
            fill(&self.slabs, comm, self.vel.component_mut(c), nx);
        }
        std::mem::swap(&mut self.p, &mut self.p_start);
        self.undo = Some(undo);
        std::mem::swap(&mut self.conv_old, &mut self.conv);
        self.has_old = true;
        self.time = t1;
        self.step += 1;
    }
}

/// The whole field of `planes` y-planes on rank 0 from every rank's own rows `own` (compact,
/// no halos); None on the other ranks.
pub fn gather_own(
    comm: &dyn Communicator,
    slabs: &Slabs,
    grid: &Grid,
    own: &[f64],
    planes: usize,
) -> Option<Field> {
    let nx = grid.nx;
    let counts: Vec<usize> = (0..slabs.ranks())
        .map(|r| slabs.z(r).len() * nx * planes)
        .collect();
    let all = comm.gatherv(own, &counts, 0);
    if comm.rank() != 0 {
        return None;
    }
    let mut whole = vec![0.0; planes * grid.plane()];
    let mut at = 0;
    for (r, n) in counts.iter().enumerate() {
        slabs.put(r, &all[at..at + n], &mut whole, nx, planes);
        at += n;
    }
    Some(Field {
        data: whole,
        planes,
        plane: grid.plane(),
    })
}

/// Fill the halos of `f` from the neighbouring ranks.
fn fill(slabs: &Slabs, comm: &dyn Communicator, f: &mut Field, nx: usize) {
    let planes = f.planes;
    slabs.fill_halos(comm, &mut f.data, nx, planes, HALO);
}

/// The own rows (between the halos) of `planes` y-planes of a haloed slab, compact.
fn own_rows(data: &[f64], nx: usize, nzl: usize, planes: usize) -> Vec<f64> {
    let rows = nzl + 2 * HALO;
    (0..planes)
        .flat_map(|j| data[(j * rows + HALO) * nx..(j * rows + HALO + nzl) * nx].iter())
        .copied()
        .collect()
}

/// The inverse of [`own_rows`]: the halos are left as they are.
fn put_own_rows(own: &[f64], data: &mut [f64], nx: usize, nzl: usize, planes: usize) {
    let rows = nzl + 2 * HALO;
    for j in 0..planes {
        data[(j * rows + HALO) * nx..(j * rows + HALO + nzl) * nx]
            .copy_from_slice(&own[j * nzl * nx..(j + 1) * nzl * nx]);
    }
}
