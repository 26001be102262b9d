//! The fluid as a co-simulation component (interfaces' `Component`): the solver and the IBM
//! transfer behind the ports of ARCHITECTURE.md's step protocol.
//!
//! Ports (M markers): inputs `markers` (Marker × M: the markers of the next step) and
//! `marker-forces` (Vec3 × M: the forces of this step, at the markers received one step
//! earlier); output `marker-velocities` (Vec3 × M: the velocity interpolated at the markers just
//! received). Step n: spread Fⁿ at Xⁿ, advance uⁿ → uⁿ⁺¹, interpolate uⁿ⁺¹ at Xⁿ⁺¹. A scene
//! without filaments has no ports.

use crate::boundary::{Harmonic, Walls};
use crate::error::FluidError;
use crate::field::Velocity;
use crate::grid::{Grid, Location};
use crate::ibm::kernel::WallStencil;
use crate::ibm::{interpolate, spread, validate_markers};
use crate::rows::{force_totals, Rows};
use crate::slab::Slabs;
use crate::timestepper::{Fluctuations, FluidParams, FluidSolver, FluidState, Health};
use interfaces::lifecycle::{
    Capabilities, Causality, Component, Io, LifecycleError, ModelDescription, PortDescription,
    StepFault, StepReport,
};
use interfaces::ports::{names, ElementType, Fault, Vec3};
use interfaces::scene::{FluidScene, InitialFlow, Scene};
use interfaces::state::{StateReader, StateWriter};

const TAG: &str = "fluid-node/1";
/// The diagnostics of every step, in order.
const DIAGNOSTICS: [&str; 9] = [
    "kinetic_energy",
    "cfl",
    "relative_divergence",
    "wall_shear_bottom",
    "wall_shear_top",
    "mean_uv",
    "rms_u",
    "rms_v",
    "rms_w",
];

/// Added with markers: the total force spread into the fluid this step, Σ ΔV f over every
/// face (the wall faces' share of `spread_force_y` is taken by the walls), and the seconds the
/// IBM transfer took (spreading this step's forces; interpolating at the next step's markers),
/// summed over the step's iterations with implicit coupling.
const IBM_DIAGNOSTICS: [&str; 5] = [
    "spread_force_x",
    "spread_force_y",
    "spread_force_z",
    "spread_seconds",
    "interpolate_seconds",
];

/// Added with markers and `record.stress_parts`: what the walls' stresses balance in the
/// discrete x-momentum. `force_moment_xy`: the moment of the spread x-force about the channel's
/// middle ([`crate::ibm::force_moment_xy`]). `inner_velocity_difference`: ⟨u⟩ of the last row
/// of cell centres less that of the first, Δu. Summed by parts over the rows of centres, the
/// steady plane-averaged balance is (L_y − Δy) τ̄_w Re = Δu + Re L_y (F_xy − ⟨uv⟩) (τ̄_w the
/// mean of the two walls' stresses, whose discrete flux is the solver's wall row): the viscous
/// part is the shear between the first and last centres, which differs from γ̇ where the cells
/// next to the walls shear otherwise.
const STRESS_PART_DIAGNOSTICS: [&str; 2] = ["force_moment_xy", "inner_velocity_difference"];

/// What the component asks of the fluid: the serial solver ([`SerialFluid`]), or the slabs of
/// an MPI job driven from its rank 0 ([`crate::distributed`]). Every method is called on
/// the component's side only (rank 0); a distributed backend makes the other ranks follow.
pub trait FluidBackend {
    /// The whole grid.
    fn grid(&self) -> Grid;
    fn dt(&self) -> f64;
    fn set_dt(&mut self, dt: f64) -> Result<(), FluidError>;
    /// The velocity at every marker, in marker order.
    fn interpolate(&mut self, positions: &[[f64; 3]], out: &mut [[f64; 3]]);
    /// Spread the marker forces, replacing the last spread force; Σ ΔV f and the xy moment
    /// of the x-force ([`crate::rows::force_totals`]).
    fn spread(
        &mut self,
        positions: &[[f64; 3]],
        weights: &[f64],
        forces: &[[f64; 3]],
    ) -> ([f64; 3], f64);
    /// One step, with the spread force if `forced`: the health of the new velocity, its
    /// fluctuations and inner velocity difference.
    fn step(&mut self, forced: bool) -> (Health, Fluctuations, f64);
    fn step_count(&self) -> u64;
    fn undo_step(&mut self) -> Result<(), FluidError>;
    fn checkpoint(&self) -> FluidState;
    fn restore(&mut self, state: &FluidState);
    /// The whole velocity, pressure and spread force.
    fn snapshot(&self, step: u64, time: f64) -> interfaces::snapshot::Snapshot;
}

/// The serial solver and its spread force.
pub struct SerialFluid {
    solver: FluidSolver,
    wall: WallStencil,
    force: Velocity,
    /// The whole grid as one slab, for the sums by rows.
    whole: Slabs,
}

impl SerialFluid {
    pub fn new(solver: FluidSolver, wall: WallStencil) -> Result<SerialFluid, FluidError> {
        let g = *solver.grid();
        Ok(SerialFluid {
            force: Velocity::zeros(&g),
            whole: Slabs::new(&g, 1)?,
            solver,
            wall,
        })
    }

    pub fn solver(&self) -> &FluidSolver {
        &self.solver
    }
}

impl FluidBackend for SerialFluid {
    fn grid(&self) -> Grid {
        *self.solver.grid()
    }
    fn dt(&self) -> f64 {
        self.solver.params().dt
    }
    fn set_dt(&mut self, dt: f64) -> Result<(), FluidError> {
        self.solver.set_dt(dt)
    }
    fn interpolate(&mut self, positions: &[[f64; 3]], out: &mut [[f64; 3]]) {
        interpolate(
            self.solver.grid(),
            self.wall,
            self.solver.velocity(),
            positions,
            out,
        );
    }
    fn spread(
        &mut self,
        positions: &[[f64; 3]],
        weights: &[f64],
        forces: &[[f64; 3]],
    ) -> ([f64; 3], f64) {
        for c in [&mut self.force.u, &mut self.force.v, &mut self.force.w] {
            c.data.fill(0.0);
        }
        let grid = *self.solver.grid();
        spread(
            &grid,
            self.wall,
            positions,
            weights,
            forces,
            &mut self.force,
        );
        force_totals(&Rows::serial(&self.whole, grid.nx), &grid, &self.force)
    }
    fn step(&mut self, forced: bool) -> (Health, Fluctuations, f64) {
        self.solver.step_measured(forced.then_some(&self.force))
    }
    fn step_count(&self) -> u64 {
        self.solver.step_count()
    }
    fn undo_step(&mut self) -> Result<(), FluidError> {
        self.solver.undo_step()
    }
    fn checkpoint(&self) -> FluidState {
        self.solver.checkpoint()
    }
    fn restore(&mut self, state: &FluidState) {
        self.solver.restore(state)
    }
    fn snapshot(&self, step: u64, time: f64) -> interfaces::snapshot::Snapshot {
        crate::snapshot::snapshot(
            self.solver.grid(),
            self.solver.velocity(),
            self.solver.pressure(),
            &self.force,
            step,
            time,
        )
    }
}

/// The fluid of a scene as a component, on a [`FluidBackend`] (serial unless told).
pub struct FluidComponent<B: FluidBackend = SerialFluid> {
    fluid: B,
    markers: usize,
    /// Markers of the current step (where this step's forces act).
    positions: Vec<[f64; 3]>,
    weights: Vec<f64>,
    forces: Vec<[f64; 3]>,
    velocities: Vec<[f64; 3]>,
    /// Whether the moment of the spread force is recorded (`record.stress_parts`).
    stress_parts: bool,
    /// The start of a step that may be repeated (implicit coupling): the solver's step count
    /// then (the solver undoes its step itself) and the markers its forces act at.
    start: Option<(u64, Vec<[f64; 3]>, Vec<f64>)>,
    /// Spreading and interpolation seconds of the step's iterations so far (reported summed,
    /// as the step's compute is), and whether the step is being taken again.
    ibm_seconds: [f64; 2],
    repeating: bool,
}

fn component_error(e: impl std::fmt::Display) -> LifecycleError {
    LifecycleError::Component(e.to_string())
}

/// What a scene's fluid starts from: its grid, parameters (validated), the IBM's wall stencil,
/// and u and w of each y-plane for the Couette start (uniform on planes; None: at rest).
pub struct FluidStart {
    pub grid: Grid,
    pub params: FluidParams,
    pub wall: WallStencil,
    pub planes: Option<Vec<[f64; 2]>>,
}

impl FluidStart {
    /// The start of a scene's fluid (which must have a [fluid] section).
    pub fn of(scene: &Scene) -> Result<FluidStart, LifecycleError> {
        let f: &FluidScene = scene
            .fluid
            .as_ref()
            .ok_or_else(|| component_error("the scene has no [fluid] section"))?;
        let grid = Grid::new(f.cells, f.size).map_err(component_error)?;
        let [fu, fw] = f.frame_velocity;
        let mut walls = Walls::couette(f.shear_rate, f.size[1]);
        for wall in [&mut walls.bottom, &mut walls.top] {
            wall.u.mean += fu;
            wall.w.mean += fw;
        }
        let mut params = FluidParams::new(f.reynolds, scene.run.dt, walls);
        params.pressure_gradient = f.pressure_gradient.map(Harmonic::constant);
        params.validate().map_err(component_error)?;
        let planes = (f.initial == InitialFlow::Couette).then(|| {
            (0..grid.ny)
                .map(|j| {
                    let y = Location::Centre.offset() * grid.dy() + j as f64 * grid.dy();
                    [fu + f.shear_rate * (y - 0.5 * grid.ly), fw]
                })
                .collect()
        });
        Ok(FluidStart {
            grid,
            params,
            wall: f.wall_stencil,
            planes,
        })
    }

    /// The initial velocity on storage grid `g` (the whole grid, or a slab's rows with their
    /// halos: the start is uniform on y-planes); None at rest.
    pub fn velocity(&self, g: &Grid) -> Option<Velocity> {
        let planes = self.planes.as_ref()?;
        let mut vel = Velocity::zeros(g);
        let plane = g.plane();
        for (j, [u, w]) in planes.iter().enumerate() {
            vel.u.data[j * plane..(j + 1) * plane].fill(*u);
            vel.w.data[j * plane..(j + 1) * plane].fill(*w);
        }
        Some(vel)
    }

    /// The serial solver at this start.
    pub fn solver(&self) -> Result<FluidSolver, LifecycleError> {
        let mut solver = FluidSolver::new(self.grid, self.params).map_err(component_error)?;
        if let Some(v) = self.velocity(&self.grid) {
            solver.set_velocity(&v);
        }
        Ok(solver)
    }
}

impl FluidComponent {
    /// The fluid of `scene` (which must have a [fluid] section), seeing `scene.marker_count()`
    /// markers, on the serial solver.
    pub fn new(scene: &Scene) -> Result<FluidComponent, LifecycleError> {
        let start = FluidStart::of(scene)?;
        let fluid = SerialFluid::new(start.solver()?, start.wall).map_err(component_error)?;
        Ok(FluidComponent::on(fluid, scene))
    }

    pub fn solver(&self) -> &FluidSolver {
        self.fluid.solver()
    }
}

impl<B: FluidBackend> FluidComponent<B> {
    /// The component of `scene` on the backend `fluid`.
    pub fn on(fluid: B, scene: &Scene) -> FluidComponent<B> {
        let m = scene.marker_count();
        FluidComponent {
            fluid,
            stress_parts: scene.record.stress_parts,
            markers: m,
            positions: vec![[0.0; 3]; m],
            weights: vec![0.0; m],
            forces: vec![[0.0; 3]; m],
            velocities: vec![[0.0; 3]; m],
            start: None,
            ibm_seconds: [0.0; 2],
            repeating: false,
        }
    }

    pub fn backend(&self) -> &B {
        &self.fluid
    }

    /// Take the markers of the next step from `io` and interpolate the velocity there.
    fn receive_markers_and_interpolate(&mut self, io: &mut Io) -> Result<f64, LifecycleError> {
        if self.markers == 0 {
            return Ok(0.0);
        }
        let markers = io.markers(names::MARKERS)?;
        if markers.len() != self.markers {
            return Err(LifecycleError::Port {
                port: names::MARKERS.into(),
                why: format!("{} markers; {} expected", markers.len(), self.markers),
            });
        }
        for (k, m) in markers.iter().enumerate() {
            self.positions[k] = m.position;
            self.weights[k] = m.weight;
        }
        validate_markers(&self.fluid.grid(), &self.positions, &self.weights)
            .map_err(component_error)?;
        let started = std::time::Instant::now();
        self.fluid
            .interpolate(&self.positions, &mut self.velocities);
        io.vec3_out(names::MARKER_VELOCITIES)?
            .write_slice(Vec3::cast(&self.velocities))
            .map_err(component_error)?;
        Ok(started.elapsed().as_secs_f64())
    }

    fn diagnostic_names(&self) -> Vec<String> {
        let ibm: &[&str] = if self.markers > 0 {
            &IBM_DIAGNOSTICS
        } else {
            &[]
        };
        let parts: &[&str] = if self.markers > 0 && self.stress_parts {
            &STRESS_PART_DIAGNOSTICS
        } else {
            &[]
        };
        DIAGNOSTICS
            .iter()
            .chain(ibm)
            .chain(parts)
            .map(|d| d.to_string())
            .collect()
    }
}

impl<B: FluidBackend> Component for FluidComponent<B> {
    fn model_description(&self) -> ModelDescription {
        let m = self.markers;
        let ports = if m == 0 {
            vec![]
        } else {
            vec![
                PortDescription::coupling(
                    names::MARKERS,
                    Causality::Input,
                    ElementType::Marker,
                    m,
                    true,
                ),
                PortDescription::coupling(
                    names::MARKER_FORCES,
                    Causality::Input,
                    ElementType::Vec3,
                    m,
                    false,
                ),
                PortDescription::coupling(
                    names::MARKER_VELOCITIES,
                    Causality::Output,
                    ElementType::Vec3,
                    m,
                    true,
                ),
            ]
        };
        ModelDescription {
            name: "fluid".into(),
            model: "staggered-grid Navier–Stokes, FFT direct solves, IBM transfer".into(),
            ports,
            capabilities: Capabilities {
                can_substep: false,
                can_roll_back: true,
                can_iterate: true,
                measures_convergence: false,
                can_snapshot: true,
            },
            diagnostics: self.diagnostic_names(),
        }
    }

    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }

    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.receive_markers_and_interpolate(io).map(|_| ())
    }

    fn do_step(
        &mut self,
        _step: u64,
        _time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        if dt != self.fluid.dt() {
            self.fluid.set_dt(dt).map_err(component_error)?;
        }
        // A step's first iteration starts the sums of its IBM seconds.
        if !std::mem::take(&mut self.repeating) {
            self.ibm_seconds = [0.0; 2];
        }
        let (mut spread_seconds, mut spread_force, mut moment) = (0.0, [0.0; 3], 0.0);
        let forced = if self.markers > 0 {
            let forces = io.vec3(names::MARKER_FORCES)?;
            if forces.len() != self.markers {
                return Err(LifecycleError::Port {
                    port: names::MARKER_FORCES.into(),
                    why: format!("{} forces; {} expected", forces.len(), self.markers),
                });
            }
            for (f, v) in self.forces.iter_mut().zip(forces) {
                *f = v.v;
            }
            if let Some(k) = self
                .forces
                .iter()
                .position(|f| f.iter().any(|v| !v.is_finite()))
            {
                return Ok(StepReport {
                    diagnostics: vec![],
                    fault: Some(StepFault {
                        code: Fault::NonFinite,
                        message: format!("marker force {k} received is {:?}", self.forces[k]),
                    }),
                });
            }
            let started = std::time::Instant::now();
            (spread_force, moment) =
                self.fluid
                    .spread(&self.positions, &self.weights, &self.forces);
            spread_seconds = started.elapsed().as_secs_f64();
            true
        } else {
            false
        };
        let (health, fluctuations, inner_difference) = self.fluid.step(forced);
        let values = [
            health.kinetic_energy,
            health.cfl,
            health.relative_divergence,
            health.wall_shear.bottom[0],
            health.wall_shear.top[0],
            fluctuations.uv,
            fluctuations.uu.sqrt(),
            fluctuations.vv.sqrt(),
            fluctuations.ww.sqrt(),
        ];
        if let Some(nf) = health.non_finite {
            return Ok(StepReport {
                diagnostics: self
                    .diagnostic_names()
                    .into_iter()
                    .zip(
                        values.into_iter().chain(
                            [f64::NAN; IBM_DIAGNOSTICS.len() + STRESS_PART_DIAGNOSTICS.len()],
                        ),
                    )
                    .collect(),
                fault: Some(StepFault {
                    code: Fault::NonFinite,
                    message: format!("fluid velocity is non-finite: {nf:?}"),
                }),
            });
        }
        let parts = if self.stress_parts {
            [moment, inner_difference]
        } else {
            [f64::NAN; 2]
        };
        let interpolate_seconds = self.receive_markers_and_interpolate(io)?;
        self.ibm_seconds[0] += spread_seconds;
        self.ibm_seconds[1] += interpolate_seconds;
        let [spread_seconds, interpolate_seconds] = self.ibm_seconds;
        let ibm = [
            spread_force[0],
            spread_force[1],
            spread_force[2],
            spread_seconds,
            interpolate_seconds,
        ];
        Ok(StepReport {
            diagnostics: self
                .diagnostic_names()
                .into_iter()
                .zip(values.into_iter().chain(ibm).chain(parts))
                .collect(),
            fault: None,
        })
    }

    fn snapshot(
        &self,
        step: u64,
        time: f64,
        _dt: f64,
    ) -> Result<interfaces::snapshot::Snapshot, LifecycleError> {
        Ok(self.fluid.snapshot(step, time))
    }

    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        let s = self.fluid.checkpoint();
        let mut w = StateWriter::new(TAG);
        w.u64(s.step);
        w.f64s(&[s.time, if s.has_old { 1.0 } else { 0.0 }]);
        for v in [&s.velocity, &s.advection_old] {
            for c in [&v.u, &v.v, &v.w] {
                w.f64s(&c.data);
            }
        }
        w.f64s(&s.pressure.data);
        w.f64s(self.positions.as_flattened());
        w.f64s(&self.weights);
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        // Read everything into copies first: a bad state changes nothing.
        let mut s = FluidState::zeros(&self.fluid.grid());
        let mut r = StateReader::new(state, TAG)?;
        s.step = r.u64()?;
        let mut scalars = [0.0; 2];
        r.f64s_into(&mut scalars, "time")?;
        s.time = scalars[0];
        s.has_old = scalars[1] != 0.0;
        for v in [&mut s.velocity, &mut s.advection_old] {
            for c in [&mut v.u, &mut v.v, &mut v.w] {
                r.f64s_into(&mut c.data, "velocity")?;
            }
        }
        r.f64s_into(&mut s.pressure.data, "pressure")?;
        let mut positions = self.positions.clone();
        let mut weights = self.weights.clone();
        r.f64s_into(positions.as_flattened_mut(), "marker positions")?;
        r.f64s_into(&mut weights, "marker weights")?;
        r.finish()?;
        self.fluid.restore(&s);
        self.positions = positions;
        self.weights = weights;
        // A step kept before is not this state's: it cannot be repeated.
        self.start = None;
        self.repeating = false;
        self.ibm_seconds = [0.0; 2];
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }

    fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        let step = self.fluid.step_count();
        match &mut self.start {
            Some((kept, positions, weights)) => {
                *kept = step;
                positions.clone_from(&self.positions);
                weights.clone_from(&self.weights);
            }
            None => self.start = Some((step, self.positions.clone(), self.weights.clone())),
        }
        Ok(())
    }

    /// The solver's step is undone (its buffers swapped back: nothing of the fluid's state is
    /// copied), and the markers of the step's start are put back.
    fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        let (kept, positions, weights) = self
            .start
            .as_ref()
            .ok_or_else(|| component_error("asked to repeat a step whose start was not kept"))?;
        match self.fluid.step_count().checked_sub(*kept) {
            Some(0) => {}
            Some(1) => {
                self.fluid.undo_step().map_err(component_error)?;
                self.repeating = true;
            }
            _ => {
                return Err(component_error(format!(
                    "asked to repeat the step from {kept}, but the fluid is at step {}",
                    self.fluid.step_count()
                )))
            }
        }
        self.positions.clone_from(positions);
        self.weights.clone_from(weights);
        Ok(())
    }
}
