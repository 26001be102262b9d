//! The fluid's time step on one z-slab of a split grid ([`crate::slab`]): the serial
//! [`crate::FluidSolver::step`] (AB2 advection, Crank–Nicolson diffusion, incremental pressure
//! correction) assembled from the slab parts, so that each rank's own rows get the serial
//! step's bits. The fields are held with 2 halo rows each side (the immersed boundary's
//! interpolation needs 2, the stencils 1), filled before every stencil that reads across the
//! slab's edges; the direct solves run on the own rows through
//! [`crate::spectral::SpectralSolver::solve_slabs`]. Not yet: the undo of a step, the health
//! diagnostics and checkpoints (the serial solver's; issue 30).

use crate::comm::Communicator;
use crate::field::{Field, Velocity};
use crate::grid::{Component, Grid};
use crate::operators::{
    advection, divergence, subtract_gradient_plane, AdvectionScratch, Neighbours, YStencil,
};
use crate::slab::Slabs;
use crate::spectral::SpectralSolver;
use crate::timestepper::{right_hand_side, Explicit, FluidParams};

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
    phi: Field,
    div: Field,
    scratch: AdvectionScratch,
    helmholtz_centre: SpectralSolver,
    helmholtz_face: SpectralSolver,
    poisson: SpectralSolver,
    time: f64,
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
            phi: Field::centred(&local),
            div: Field::centred(&local),
            scratch: AdvectionScratch::default(),
            helmholtz_centre: SpectralSolver::new(&grid, YStencil::DirichletCentre, 1.0, -a),
            helmholtz_face: SpectralSolver::new(&grid, YStencil::DirichletFace, 1.0, -a),
            poisson: SpectralSolver::new(&grid, YStencil::NeumannCentre, 0.0, 1.0),
            time: 0.0,
            grid,
            slabs,
            rank,
            local,
            params,
        }
    }

    /// The velocity, this rank's part with its halos (layout of [`Slabs::local_with_halo`]).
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

    /// Set the velocity from the whole field (each rank takes its part).
    pub fn set_velocity(&mut self, whole: &Velocity) {
        for c in Component::ALL {
            let f = whole.component(c);
            self.vel.component_mut(c).data =
                self.slabs
                    .local_with_halo(self.rank, &f.data, self.grid.nx, f.planes, HALO);
        }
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

        // 1. Advection at t^n, from the velocity with its halos.
        for c in Component::ALL {
            fill(&self.slabs, comm, self.vel.component_mut(c), nx);
        }
        advection(&lg, &self.nb, &self.vel, &mut self.conv, &mut self.scratch);
        fill(&self.slabs, comm, &mut self.p, nx);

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
            let (phi, div) = (phi.plane_slice(j), div.plane_slice(j));
            for (q, pn) in self.p.data[r].iter_mut().enumerate() {
                *pn += phi[q] - k * div[q];
            }
        }
        std::mem::swap(&mut self.vel, &mut self.star);
        std::mem::swap(&mut self.conv_old, &mut self.conv);
        self.has_old = true;
        self.time = t1;
    }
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
