//! The filaments as a co-simulation component (interfaces' `Component`).
//!
//! Ports (N nodes in all, M = 5N markers): output `nodes` (Vec3 × N, every filament's nodes one
//! filament after another, for recording); with a fluid, input `marker-velocities` (Vec3 × M)
//! and outputs `marker-forces` (Vec3 × M: this step's forces, at the markers of the step's start)
//! and `markers` (Marker × M: the markers for the next step). Step n: the coupled step of
//! [`crate::ibm::step_coupled`] for every filament in parallel; without a fluid, the plain step
//! of the suspension under gravity.

use crate::filament::shape_from_angle;
use crate::ibm::{step_coupled, stresslet, CouplingScratch, MarkerLayout, MARKERS_PER_NODE};
use crate::interactions::{InteractionParams, Interactions, Morse};
use crate::suspension::{summarise, Suspension};
use crate::vec3::V3;
use crate::{Diagnostics, End, Filament, FilamentParams, Inertia};
use interfaces::lifecycle::{
    Capabilities, Causality, Component, Io, LifecycleError, ModelDescription, PortDescription,
    StepFault, StepReport,
};
use interfaces::ports::{names, ElementType, Fault, Marker, Vec3};
use interfaces::scene::{EndKind, FilamentModel, Scene};
use interfaces::state::{StateReader, StateWriter};
use interfaces::transport::WriteFn;
use rayon::prelude::*;

const TAG: &str = "filament-node/1";
/// The diagnostics of every step, in order.
const DIAGNOSTICS: [&str; 4] = [
    "max_inextensibility_error",
    "curvature_integral",
    "mean_end_to_end",
    "mean_orientation_deg",
];

/// Added when coupled: the filament stress Σ^f_ij = S_ij / V (the stresslet per volume, in the
/// fluid's stress units), before the paper's factor Re: η − 1 = Re Σ^f_xy / γ̇; and the total
/// force the fluid exerts on the filaments, −Σ_k w_k F_k (the fluid's `spread_force` is the
/// reaction it received).
const COUPLED_DIAGNOSTICS: [&str; 7] = [
    "filament_stress_xy",
    "filament_stress_xx",
    "filament_stress_yy",
    "filament_stress_zz",
    "fluid_force_x",
    "fluid_force_y",
    "fluid_force_z",
];
pub use interfaces::ports::names::NODES;

struct Coupling {
    layout: MarkerLayout,
    substeps: usize,
    scratch: Vec<CouplingScratch>,
    /// Marker velocities received, forces to send, markers of the next step.
    u_ib: Vec<V3>,
    forces: Vec<V3>,
    positions: Vec<V3>,
    weights: Vec<f64>,
}

pub struct FilamentComponent {
    suspension: Suspension,
    diagnostics: Vec<Diagnostics>,
    /// F^f per node (all filaments): zero without interactions.
    extra: Vec<V3>,
    coupling: Option<Coupling>,
    interactions: Option<Interactions>,
    /// Volume of the fluid's box (1 without a fluid).
    volume: f64,
}

/// Mean angle of the end-to-end vectors in the shear plane (x, y) from the flow direction, in
/// degrees in (−90, 90] (a filament has no head).
fn mean_orientation(filaments: &[Filament]) -> f64 {
    let sum: f64 = filaments
        .iter()
        .map(|f| {
            let x = f.positions();
            let (a, b) = (x[0], x[x.len() - 1]);
            let t = (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees();
            if t > 90.0 {
                t - 180.0
            } else if t <= -90.0 {
                t + 180.0
            } else {
                t
            }
        })
        .sum();
    sum / filaments.len().max(1) as f64
}

/// Diagnostics added by the interactions (`pair_list_rebuilds`: times the pair list was built
/// so far).
const INTERACTION_DIAGNOSTICS: [&str; 5] = [
    "interaction_pairs",
    "min_gap",
    "search_seconds",
    "interaction_force_seconds",
    "pair_list_rebuilds",
];

fn component_error(e: impl std::fmt::Display) -> LifecycleError {
    LifecycleError::Component(e.to_string())
}

fn unit(a: V3) -> V3 {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    a.map(|v| v / n)
}

/// A unit vector normal to the unit vector t.
fn normal_to(t: V3) -> V3 {
    let axis = if t[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let c = [
        t[1] * axis[2] - t[2] * axis[1],
        t[2] * axis[0] - t[0] * axis[2],
        t[0] * axis[1] - t[1] * axis[0],
    ];
    unit(c)
}

impl FilamentComponent {
    /// The filaments of `scene` (which must have a [filaments] section).
    pub fn new(scene: &Scene) -> Result<FilamentComponent, LifecycleError> {
        let fs = scene
            .filaments
            .as_ref()
            .ok_or_else(|| component_error("the scene has no [filaments] section"))?;
        let inertia = match fs.model {
            FilamentModel::NeutrallyBuoyant => Inertia::NeutrallyBuoyant,
            FilamentModel::Inertial => Inertia::Inertial {
                coefficient: fs.inertia_coefficient.unwrap_or(1.0),
            },
        };
        let placement = crate::placement::resolve(scene).map_err(component_error)?;
        let mut filaments = Vec::with_capacity(placement.len());
        for p in &placement {
            let t = unit(p.direction);
            let end = |e: EndKind| match e {
                EndKind::Free => End::Free,
                EndKind::Hinged => End::Hinged,
                EndKind::Clamped => End::Clamped { direction: t },
            };
            let params = FilamentParams {
                length: fs.length,
                bending: fs.bending,
                inertia,
                gravity: fs.gravity,
                ends: [end(fs.ends[0]), end(fs.ends[1])],
            };
            let x = shape_from_angle(fs.nodes, fs.length, p.start, t, normal_to(t), |_| 0.0);
            let mut f = Filament::new(params, &x).map_err(component_error)?;
            if fs.initial_velocity != [0.0; 3] {
                // The history of the (sub-)step the scheme advances with.
                let h = scene.run.dt / fs.substeps as f64;
                f.set_velocity(&vec![fs.initial_velocity; fs.nodes], h)
                    .map_err(component_error)?;
            }
            filaments.push(f);
        }
        let nodes = fs.nodes * filaments.len();
        let coupling = match (scene.dx(), fs.diameter) {
            (Some(dx), Some(d)) => {
                let m = nodes * MARKERS_PER_NODE;
                Some(Coupling {
                    layout: MarkerLayout {
                        weight_per_length: std::f64::consts::FRAC_PI_4 * d * d,
                        ghost_radius: fs.ghost_radius * dx,
                    },
                    substeps: fs.substeps,
                    scratch: (0..filaments.len())
                        .map(|_| CouplingScratch::default())
                        .collect(),
                    u_ib: vec![[0.0; 3]; m],
                    forces: vec![[0.0; 3]; m],
                    positions: vec![[0.0; 3]; m],
                    weights: vec![0.0; m],
                })
            }
            _ => None,
        };
        let interactions = match (&fs.interactions, fs.diameter) {
            (Some(it), Some(d)) => {
                let re = scene
                    .fluid
                    .as_ref()
                    .map(|f| f.reynolds)
                    .or(it.reynolds)
                    .unwrap_or(1.0);
                let domain = scene.fluid.as_ref().map_or([1.0; 3], |f| f.size);
                let params = InteractionParams {
                    diameter: d,
                    reynolds: re,
                    aspect_ratio: fs.length / d,
                    lubrication: it.lubrication,
                    activation_gap: it.activation_gap * d,
                    repulsion: it.repulsion.then_some(Morse {
                        strength: it.repulsion_strength,
                        width: it.repulsion_width / d,
                        cutoff: it.repulsion_cutoff * d,
                    }),
                    friction: it.friction,
                    skin: it.skin * d,
                    domain,
                    periodic: scene.fluid.is_some(),
                    walls: scene.fluid.is_some(),
                };
                Some(Interactions::new(params).map_err(component_error)?)
            }
            _ => None,
        };
        let diagnostics = filaments.iter().map(Filament::diagnostics).collect();
        Ok(FilamentComponent {
            suspension: Suspension::new(filaments),
            diagnostics,
            extra: vec![[0.0; 3]; nodes],
            coupling,
            interactions,
            volume: scene
                .fluid
                .as_ref()
                .map_or(1.0, |f| f.size[0] * f.size[1] * f.size[2]),
        })
    }

    fn diagnostic_names(&self) -> Vec<String> {
        let extra: &[&str] = if self.interactions.is_some() {
            &INTERACTION_DIAGNOSTICS
        } else {
            &[]
        };
        let coupled: &[&str] = if self.coupling.is_some() {
            &COUPLED_DIAGNOSTICS
        } else {
            &[]
        };
        DIAGNOSTICS
            .iter()
            .chain(coupled)
            .chain(extra)
            .map(|d| d.to_string())
            .collect()
    }

    pub fn filaments(&self) -> &[Filament] {
        self.suspension.filaments()
    }

    fn markers(&self) -> usize {
        self.coupling.as_ref().map_or(0, |c| c.positions.len())
    }

    /// Write the node positions and, coupled, the markers of the current positions.
    /// The markers (and weights) of the filaments as they are now.
    fn place_markers(&mut self) -> Result<(), LifecycleError> {
        if let Some(c) = &mut self.coupling {
            let per = self.suspension.filaments()[0].nodes() * MARKERS_PER_NODE;
            for (f, (x, w)) in self
                .suspension
                .filaments()
                .iter()
                .zip(c.positions.chunks_mut(per).zip(c.weights.chunks_mut(per)))
            {
                c.layout.markers(f, x, w).map_err(component_error)?;
            }
        }
        Ok(())
    }

    fn write_outputs(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        // `write_fn` asks for the elements in order: the nodes of filament 0, then 1, ...
        let mut nodes = self
            .suspension
            .filaments()
            .iter()
            .flat_map(|f| f.positions().iter());
        io.vec3_out(NODES)?.write_fn(|_| Vec3 {
            v: *nodes.next().expect("the port holds every node"),
        });
        self.place_markers()?;
        if let Some(c) = &self.coupling {
            io.markers_out(names::MARKERS)?.write_fn(|k| Marker {
                position: c.positions[k],
                weight: c.weights[k],
            });
        }
        Ok(())
    }
}

impl Component for FilamentComponent {
    fn model_description(&self) -> ModelDescription {
        let n = self.suspension.nodes();
        let m = self.markers();
        let mut ports = vec![PortDescription::coupling(
            NODES,
            Causality::Output,
            ElementType::Vec3,
            n,
            true,
        )];
        if m > 0 {
            let (i, o) = (Causality::Input, Causality::Output);
            ports.push(PortDescription::coupling(
                names::MARKER_VELOCITIES,
                i,
                ElementType::Vec3,
                m,
                false,
            ));
            ports.push(PortDescription::coupling(
                names::MARKER_FORCES,
                o,
                ElementType::Vec3,
                m,
                false,
            ));
            ports.push(PortDescription::coupling(
                names::MARKERS,
                o,
                ElementType::Marker,
                m,
                true,
            ));
        }
        ModelDescription {
            name: "filaments".into(),
            ports,
            capabilities: Capabilities {
                can_substep: true,
                can_roll_back: true,
            },
            diagnostics: self.diagnostic_names(),
        }
    }

    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }

    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.write_outputs(io)
    }

    fn do_step(
        &mut self,
        _step: u64,
        _time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        // F^f from the positions and velocities at the start of the step.
        let mut interaction_values = vec![];
        if let Some(it) = &mut self.interactions {
            let t0 = std::time::Instant::now();
            it.search(self.suspension.filaments(), dt);
            let t1 = std::time::Instant::now();
            let r = it.forces(self.suspension.filaments(), &mut self.extra);
            interaction_values = vec![
                r.pairs as f64,
                r.min_gap.min(r.min_wall_gap),
                (t1 - t0).as_secs_f64(),
                t1.elapsed().as_secs_f64(),
                it.rebuilds() as f64,
            ];
        }
        match &mut self.coupling {
            None => {
                self.suspension
                    .step(dt, &self.extra, &mut self.diagnostics)
                    .map_err(component_error)?;
            }
            Some(c) => {
                let u = io.vec3(names::MARKER_VELOCITIES)?;
                if u.len() != c.u_ib.len() {
                    return Err(LifecycleError::Port {
                        port: names::MARKER_VELOCITIES.into(),
                        why: format!("{} velocities; {} expected", u.len(), c.u_ib.len()),
                    });
                }
                for (a, b) in c.u_ib.iter_mut().zip(u) {
                    *a = b.v;
                }
                if let Some(k) = c.u_ib.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
                    return Ok(StepReport {
                        diagnostics: vec![],
                        fault: Some(StepFault {
                            code: Fault::NonFinite,
                            message: format!("marker velocity {k} received is {:?}", c.u_ib[k]),
                        }),
                    });
                }
                let per = self.suspension.filaments()[0].nodes() * MARKERS_PER_NODE;
                let (layout, substeps) = (c.layout, c.substeps);
                let nodes = per / MARKERS_PER_NODE;
                self.suspension
                    .filaments_mut()
                    .par_iter_mut()
                    .zip(c.scratch.par_iter_mut())
                    .zip(c.u_ib.par_chunks(per))
                    .zip(c.forces.par_chunks_mut(per))
                    .zip(self.diagnostics.par_iter_mut())
                    .zip(self.extra.par_chunks(nodes))
                    .try_for_each(|(((((f, s), u), out), d), extra)| {
                        *d = step_coupled(f, &layout, dt, substeps, u, extra, out, s)?;
                        Ok::<(), crate::FilamentError>(())
                    })
                    .map_err(component_error)?;
                io.vec3_out(names::MARKER_FORCES)?
                    .write_slice(Vec3::cast(&c.forces))
                    .map_err(component_error)?;
            }
        }
        let s = summarise(&self.diagnostics);
        let values = [
            s.max_inextensibility_error,
            s.curvature_integral,
            s.mean_end_to_end,
            mean_orientation(self.suspension.filaments()),
        ];
        let fault = s.non_finite.map(|k| StepFault {
            code: Fault::NonFinite,
            message: format!("filament {k} has a non-finite position"),
        });
        // The fluid spreads this step's forces at the markers of the step's start, which
        // `c.positions` holds until the outputs are written.
        let coupled_values = match (&self.coupling, &fault) {
            (Some(c), None) => {
                let per = self.suspension.filaments()[0].nodes() * MARKERS_PER_NODE;
                let s = stresslet(&c.positions, &c.weights, &c.forces, per);
                let v = self.volume;
                let mut on_filaments = [0.0; 3];
                for (f, w) in c.forces.iter().zip(&c.weights) {
                    for k in 0..3 {
                        on_filaments[k] -= w * f[k];
                    }
                }
                let stress = [s[0][1] / v, s[0][0] / v, s[1][1] / v, s[2][2] / v];
                stress.into_iter().chain(on_filaments).collect()
            }
            (Some(_), Some(_)) => vec![f64::NAN; COUPLED_DIAGNOSTICS.len()],
            (None, _) => vec![],
        };
        if fault.is_none() {
            self.write_outputs(io)?;
        }
        Ok(StepReport {
            diagnostics: self
                .diagnostic_names()
                .into_iter()
                .zip(
                    values
                        .into_iter()
                        .chain(coupled_values)
                        .chain(interaction_values),
                )
                .collect(),
            fault,
        })
    }

    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        let mut w = StateWriter::new(TAG);
        let fs = self.suspension.filaments();
        w.u64(fs.len() as u64);
        for f in fs {
            for level in f.state() {
                w.f64s(level.as_flattened());
            }
            w.f64s(f.tension());
        }
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        let mut r = StateReader::new(state, TAG)?;
        let count = r.u64()? as usize;
        let fs = self.suspension.filaments();
        if count != fs.len() {
            return Err(component_error(format!(
                "state of {count} filaments; {} expected",
                fs.len()
            )));
        }
        // Read everything first: a bad state changes nothing.
        let mut read = Vec::with_capacity(count);
        for f in fs {
            let n = f.nodes();
            let mut levels = vec![vec![[0.0; 3]; n]; 3];
            for l in levels.iter_mut() {
                r.f64s_into(l.as_flattened_mut(), "filament positions")?;
            }
            let mut tension = vec![0.0; n - 1];
            r.f64s_into(&mut tension, "filament tension")?;
            read.push((levels, tension));
        }
        r.finish()?;
        for (f, (levels, tension)) in self.suspension.filaments_mut().iter_mut().zip(&read) {
            f.restore([&levels[0], &levels[1], &levels[2]], tension)
                .map_err(component_error)?;
        }
        self.diagnostics = self
            .suspension
            .filaments()
            .iter()
            .map(Filament::diagnostics)
            .collect();
        // The markers of the restored step's start, where its forces will act.
        self.place_markers()
    }

    fn terminate(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }
}
