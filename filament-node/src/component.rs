//! The filaments as a co-simulation component (interfaces' `Component`).
//!
//! Ports (N nodes in all, M = 5N markers): output `nodes` (Vec3 × N, every filament's nodes one
//! filament after another, for recording); with a fluid, input `marker-velocities` (Vec3 × M)
//! and outputs `marker-forces` (Vec3 × M: this step's forces, at the markers of the step's start)
//! and `markers` (Marker × M: the markers for the next step). Step n: the coupled step of
//! [`crate::ibm::step_coupled`] for every filament in parallel; without a fluid, the plain step
//! of the suspension under gravity.

use crate::filament::shape_from_angle;
use crate::ibm::{
    net_force_moment_xy, step_coupled, stresslet, CouplingScratch, Frame, MarkerLayout, Rigid,
    MARKERS_PER_NODE,
};
use crate::interactions::{InteractionParams, Interactions, Morse};
use crate::rigid::{step_rigid, RigidFibre, RigidScratch, STATE_VALUES};
use crate::suspension::{summarise, Suspension};
use crate::vec3::V3;
use crate::{Diagnostics, End, Filament, FilamentParams, Inertia};
use interfaces::coupling::Accelerator;
use interfaces::lifecycle::{
    Capabilities, Causality, Component, Convergence, Io, LifecycleError, ModelDescription,
    PortDescription, StepFault, StepReport,
};
use interfaces::ports::{names, ElementType, Fault, Marker, Vec3};
use interfaces::scene::{EndKind, FilamentModel, Implementation, Scene};
use interfaces::state::{StateReader, StateWriter};
use interfaces::thickness::Thickness;
use interfaces::transport::WriteFn;
use rayon::prelude::*;

const TAG: &str = "filament-node/3";
/// The state of the rigid model: another layout, so that neither model reads the other's.
const RIGID_TAG: &str = "rigid-fibre-node/1";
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
/// reaction it received). Σ^f_yx − Σ^f_xy is the torque about z the fluid exerts on the
/// filaments, per volume.
const COUPLED_DIAGNOSTICS: [&str; 8] = [
    "filament_stress_xy",
    "filament_stress_yx",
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
    /// The frame (tangent, ghost offsets) of every node where the markers were placed: the
    /// step's start in a step, its end in a Converge (computed once, by
    /// [`FilamentComponent::place_markers`], for every projection of the step).
    frames: Vec<Frame>,
    /// The channel's height: a ghost point that a wall contact has pushed through a wall is
    /// published on the wall ([`FilamentComponent::place_markers`]).
    height: f64,
    /// Present with implicit coupling.
    implicit: Option<Implicit>,
    /// The implicit scheme's forcing gain ([`forcing_gain`]).
    iteration_gain: f64,
    /// Present when a host iterates the steps from outside ([`FilamentComponent::iterate_externally`]).
    external: Option<External>,
}

/// One iteration of the implicit scheme per step, driven by a host that keeps the step's
/// start and measures the slip itself (an FMU's host: docs/fmi.md, "Implicit coupling"). The
/// filaments step with the rigid cross-section part P x of the marker velocities x the host
/// gives (the projection of [`Implicit`]: what a cross-section cannot resist it does not force)
/// and the forcing's time scale τ = Δt/gain of the implicit scheme; the host's fixed point
/// x = x + V − (x + τ F), V the fluid's answer, is then the native scheme's P V = P x + τ P F.
struct External {
    gain: f64,
    rigid: Vec<Rigid>,
}

/// The implicit coupling of the filaments: the fixed point of the step on the velocity x
/// (per node, a rigid cross-section motion, [`crate::ibm::Rigid`]) the direct forcing acts
/// against. The filaments step with u_ib = expand(x) and send F = (U − u_ib)/τ; the fluid
/// answers V = J u at the step's end, and H(x) = P V − τ P F + S P F (τ = Δt/gain, P:
/// [`MarkerLayout::reduce`]; S the `nominal` thickness rule's slip, [`MarkerLayout::slip`], or
/// zero). H(x) − x = P V + S P F − (x + τ P F) is the departure of the rigid cross-section
/// motions from the fluid's plus the rule's slip, zero at the fixed point, where the filaments
/// move with the fluid (slipping by S P F) and F is the force that makes them. Every
/// iterate is consistent (the filaments feel −F, the fluid is given F), so action and reaction
/// balance in every iteration, the committed one included.
struct Implicit {
    config: interfaces::coupling::CouplingScene,
    /// The velocity scale the slip is measured against.
    scale: f64,
    acceleration: Accelerator,
    /// The filaments (and rigid bodies) at the step's start.
    start: Vec<Filament>,
    start_bodies: Vec<RigidFibre>,
    /// The iterate of the step's last iteration.
    x: Vec<f64>,
    /// P F of the last iteration: between steps, of the committed one (the warm start).
    force: Vec<f64>,
    /// The `nominal` thickness rule's slip mobilities, when the scene asks for it.
    compliance: Option<interfaces::thickness::Compliance>,
    /// The slip S P F of the thickness rule for `force` (zero without one), per node.
    slip: Vec<Rigid>,
    /// The marker velocities a Converge command read, for the following step.
    held: Option<Vec<V3>>,
    /// The step is being taken again (from its start).
    repeating: bool,
    /// The forcing's time scale Δt/gain.
    dt: f64,
    /// The forcing's gain in the iterations (see [`step_coupled`]).
    gain: f64,
    /// Scratch: per-node rigid motions.
    rigid: Vec<Rigid>,
    /// Scratch reused every iteration: the marker velocities a Converge reads (the buffer the
    /// step gave back), and H(x).
    spare: Vec<V3>,
    image: Vec<f64>,
}

fn flat(r: &[Rigid]) -> &[f64] {
    r.as_flattened().as_flattened()
}

pub struct FilamentComponent {
    implementation: Implementation,
    suspension: Suspension,
    /// The rigid bodies of the filaments (the rigid model), whose nodes `suspension` holds.
    rigid: Option<Vec<RigidFibre>>,
    rigid_scratch: Vec<RigidScratch>,
    diagnostics: Vec<Diagnostics>,
    /// F^f per node (all filaments): zero without interactions.
    extra: Vec<V3>,
    coupling: Option<Coupling>,
    interactions: Option<Interactions>,
    /// Volume of the fluid's box (1 without a fluid).
    volume: f64,
    /// The interactions' diagnostics of the step (kept for its repeats).
    interaction_values: Vec<f64>,
    /// Whether the contact statistics are recorded (`record.contacts`).
    contacts: bool,
    /// Whether the parts of the stress balance are recorded (`record.stress_parts`).
    stress_parts: bool,
    /// The pair forces' centre-to-centre moments of the step ([`STRESS_PART_DIAGNOSTICS`]'s
    /// last two, kept for its repeats).
    centre_virial: [f64; 2],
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

/// With `record.contacts`: what the interactions found, each evaluation. `contact_pairs`: the
/// pairs of filaments closer than h_a; `gap_pairs_q1` … `q4`: the segment pairs with
/// 0 < h < h_a by quarter of h_a, and `overlaps` those with h ≤ 0; `min_pair_gap`: the
/// smallest gap between filaments (`min_gap` is the smaller of it and the walls'). With
/// [`STRESS_PART_DIAGNOSTICS`] as well, a coupled filament node with interactions reports 27
/// values, within what a report carries (`interfaces::ports::REPORT_VALUES`).
const CONTACT_DIAGNOSTICS: [&str; 7] = [
    "contact_pairs",
    "overlaps",
    "gap_pairs_q1",
    "gap_pairs_q2",
    "gap_pairs_q3",
    "gap_pairs_q4",
    "min_pair_gap",
];

/// Added with `record.stress_parts` (coupled, with interactions for the last two): what the
/// filaments' stresslets about their own centres leave out of the momentum balance, in the
/// filament stress's units (η's share: Re times it over γ̇).
/// - `net_force_moment_xy`: −(1/V) Σ_f F_f,x (c_f,y − L_y/2), the x-force each filament exerts
///   on the fluid (over its markers, −w_k F_k's reaction) times its centre's height from the
///   channel's middle. With it, the filament stress is the markers' first moment about the
///   channel, −(1/V) Σ_k w_k F_k,x (y_k − L_y/2), which the mean of the two walls' stresses
///   balances with the viscous and Reynolds stresses.
/// - `contact_stress_xy`, `lubrication_stress_xy`: the same moment of the pair forces, the
///   repulsion (with the friction) and the lubrication correction, between the pairs'
///   centres ([`crate::interactions::InteractionReport::centre_virial_xy`], times the markers'
///   weight per length over V): the net-force moment's part the contacts transmit, filament to
///   filament.
const STRESS_PART_DIAGNOSTICS: [&str; 3] = [
    "net_force_moment_xy",
    "contact_stress_xy",
    "lubrication_stress_xy",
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

/// The gain of the forcing in the implicit coupling's iterations: 1 + ν Δt/Δx², so that the
/// forcing's time scale follows the fluid's response to it over a step, which viscous diffusion
/// spreads over √(ν Δt) (an estimate, measured in validation/coupling-convergence).
pub fn forcing_gain(scene: &Scene) -> f64 {
    match (&scene.fluid, scene.dx()) {
        (Some(f), Some(dx)) => 1.0 + scene.run.dt / (f.reynolds * dx * dx),
        _ => 1.0,
    }
}

/// The marker velocities of the input port into `u_ib`.
fn read_velocities(io: &Io, u_ib: &mut [V3]) -> Result<(), LifecycleError> {
    let u = io.vec3(names::MARKER_VELOCITIES)?;
    if u.len() != u_ib.len() {
        return Err(LifecycleError::Port {
            port: names::MARKER_VELOCITIES.into(),
            why: format!("{} velocities; {} expected", u.len(), u_ib.len()),
        });
    }
    for (a, b) in u_ib.iter_mut().zip(u) {
        *a = b.v;
    }
    Ok(())
}

/// [`MarkerLayout::reduce`] for every filament (`nodes` each) of the node frames `x`.
fn reduce_all(
    layout: &MarkerLayout,
    x: &[Frame],
    nodes: usize,
    a: &[V3],
    out: &mut [Rigid],
) -> Result<(), LifecycleError> {
    let per = nodes * MARKERS_PER_NODE;
    x.par_chunks(nodes)
        .zip(a.par_chunks(per))
        .zip(out.par_chunks_mut(nodes))
        .with_min_len(8)
        .try_for_each(|((x, a), o)| layout.reduce(x, a, o).map_err(component_error))
}

/// [`MarkerLayout::expand`] for every filament.
fn expand_all(
    layout: &MarkerLayout,
    x: &[Frame],
    nodes: usize,
    rigid: &[Rigid],
    out: &mut [V3],
) -> Result<(), LifecycleError> {
    let per = nodes * MARKERS_PER_NODE;
    x.par_chunks(nodes)
        .zip(rigid.par_chunks(nodes))
        .zip(out.par_chunks_mut(per))
        .with_min_len(8)
        .try_for_each(|((x, r), o)| layout.expand(x, r, o).map_err(component_error))
}

impl FilamentComponent {
    /// The filaments of `scene` (which must have a [filaments] section), in the model the
    /// scene names.
    pub fn new(scene: &Scene) -> Result<FilamentComponent, LifecycleError> {
        let model = scene
            .filaments
            .as_ref()
            .map_or(Implementation::Flexible, |f| f.implementation);
        FilamentComponent::with_model(scene, model)
    }

    /// The filaments of `scene` in the model `implementation`, whatever the scene names (a
    /// node binary runs its own model; replay runs another against a record).
    pub fn with_model(
        scene: &Scene,
        implementation: Implementation,
    ) -> Result<FilamentComponent, LifecycleError> {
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
                let compliance = match fs.thickness {
                    Thickness::Nominal => Some(
                        interfaces::thickness::compliance(
                            d,
                            dx,
                            scene.fluid.as_ref().map_or(f64::NAN, |f| f.reynolds),
                            fs.ghost_radius,
                            fs.thickness_constants,
                        )
                        .map_err(component_error)?,
                    ),
                    Thickness::Grid => None,
                };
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
                    frames: vec![Frame::default(); nodes],
                    height: scene.fluid.as_ref().map_or(f64::INFINITY, |f| f.size[1]),
                    implicit: scene.coupling.is_implicit().then(|| Implicit {
                        config: scene.coupling.clone(),
                        scale: scene.velocity_scale(),
                        acceleration: Accelerator::new(&scene.coupling),
                        start: vec![],
                        start_bodies: vec![],
                        x: vec![0.0; 6 * nodes],
                        force: vec![0.0; 6 * nodes],
                        compliance,
                        slip: vec![[[0.0; 3]; 2]; nodes],
                        held: None,
                        repeating: false,
                        dt: scene.run.dt,
                        gain: forcing_gain(scene),
                        rigid: vec![[[0.0; 3]; 2]; nodes],
                        spare: vec![],
                        image: vec![],
                    }),
                    iteration_gain: forcing_gain(scene),
                    external: None,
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
                    shear_rate: scene.fluid.as_ref().map_or(0.0, |f| f.shear_rate),
                    domain,
                    periodic: scene.fluid.is_some(),
                    walls: scene.fluid.is_some(),
                };
                Some(Interactions::new(params).map_err(component_error)?)
            }
            _ => None,
        };
        let rigid = match implementation {
            Implementation::Flexible => None,
            Implementation::Rigid => {
                if coupling.is_none() {
                    return Err(component_error(
                        "the rigid fibre model needs a fluid (a [fluid] section and \
                         filaments.diameter)",
                    ));
                }
                Some(
                    filaments
                        .iter()
                        .map(|f| RigidFibre::new(f, fs.initial_velocity))
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(component_error)?,
                )
            }
        };
        let diagnostics = filaments.iter().map(Filament::diagnostics).collect();
        Ok(FilamentComponent {
            implementation,
            rigid_scratch: vec![RigidScratch::default(); rigid.as_ref().map_or(0, Vec::len)],
            rigid,
            suspension: Suspension::new(filaments),
            diagnostics,
            extra: vec![[0.0; 3]; nodes],
            coupling,
            interactions,
            volume: scene
                .fluid
                .as_ref()
                .map_or(1.0, |f| f.size[0] * f.size[1] * f.size[2]),
            interaction_values: vec![],
            contacts: scene.record.contacts,
            stress_parts: scene.record.stress_parts,
            centre_virial: [0.0; 2],
        })
    }

    fn diagnostic_names(&self) -> Vec<String> {
        let extra: &[&str] = if self.interactions.is_some() {
            &INTERACTION_DIAGNOSTICS
        } else {
            &[]
        };
        let contacts: &[&str] = if self.interactions.is_some() && self.contacts {
            &CONTACT_DIAGNOSTICS
        } else {
            &[]
        };
        let coupled: &[&str] = if self.coupling.is_some() {
            &COUPLED_DIAGNOSTICS
        } else {
            &[]
        };
        let parts: &[&str] = match (
            self.stress_parts && self.coupling.is_some(),
            &self.interactions,
        ) {
            (false, _) => &[],
            (true, None) => &STRESS_PART_DIAGNOSTICS[..1],
            (true, Some(_)) => &STRESS_PART_DIAGNOSTICS,
        };
        DIAGNOSTICS
            .iter()
            .chain(coupled)
            .chain(extra)
            .chain(contacts)
            .chain(parts)
            .map(|d| d.to_string())
            .collect()
    }

    pub fn filaments(&self) -> &[Filament] {
        self.suspension.filaments()
    }

    /// The rigid bodies, with the rigid model.
    pub fn rigid_fibres(&self) -> Option<&[RigidFibre]> {
        self.rigid.as_deref()
    }

    fn state_tag(&self) -> &'static str {
        match self.implementation {
            Implementation::Flexible => TAG,
            Implementation::Rigid => RIGID_TAG,
        }
    }

    fn markers(&self) -> usize {
        self.coupling.as_ref().map_or(0, |c| c.positions.len())
    }

    /// Step as one iteration of the implicit scheme for a host that iterates the steps itself
    /// ([`External`]), or again as the explicit scheme (`on` false). The scene's coupling must
    /// be explicit (the host's, not the node's, iteration). Returns τ/Δt, the forcing's time
    /// scale per Δt (1/gain when on, 1 when off), with which the structure's marker velocities
    /// are x + τ F for the marker velocities x given and the forces F sent.
    pub fn set_external_iteration(&mut self, on: bool) -> Result<f64, LifecycleError> {
        let nodes = self
            .suspension
            .filaments()
            .iter()
            .map(Filament::nodes)
            .sum();
        let c = self
            .coupling
            .as_mut()
            .ok_or_else(|| component_error("the filaments are not coupled to a fluid"))?;
        if c.implicit.is_some() {
            return Err(component_error(
                "the node iterates its own steps (coupling.scheme = \"implicit\"): a host \
                 cannot iterate them too",
            ));
        }
        if !on {
            c.external = None;
            return Ok(1.0);
        }
        c.external = Some(External {
            gain: c.iteration_gain,
            rigid: vec![[[0.0; 3]; 2]; nodes],
        });
        Ok(1.0 / c.iteration_gain)
    }

    /// The markers (and weights) of the filaments as they are now. A node closer to a wall than
    /// the ghost radius (a wall contact under compression: the wall's repulsion is soft) has a
    /// ghost point beyond the wall, where the fluid has no velocity; that ghost is published on
    /// the wall, so the filament's surface is flattened against the wall by at most the ghost
    /// radius. A node itself beyond a wall is left there, and the fluid refuses it.
    fn place_markers(&mut self) -> Result<(), LifecycleError> {
        if let Some(c) = &mut self.coupling {
            let per = self.suspension.filaments()[0].nodes() * MARKERS_PER_NODE;
            let (layout, height) = (&c.layout, c.height);
            let nodes = per / MARKERS_PER_NODE;
            self.suspension
                .filaments()
                .par_iter()
                .zip(c.frames.par_chunks_mut(nodes))
                .zip(
                    c.positions
                        .par_chunks_mut(per)
                        .zip(c.weights.par_chunks_mut(per)),
                )
                .with_min_len(8)
                .try_for_each(|((f, frames), (x, w))| {
                    layout
                        .frames(f.positions(), frames)
                        .and_then(|()| layout.markers_in(f, frames, x, w))
                        .map_err(component_error)?;
                    for (k, p) in x.iter_mut().enumerate() {
                        if k % MARKERS_PER_NODE != 0 {
                            p[1] = p[1].clamp(0.0, height);
                        }
                    }
                    Ok::<(), LifecycleError>(())
                })?;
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
            model: match self.implementation {
                Implementation::Flexible => {
                    "flexible: inextensible Euler–Bernoulli filaments (Huang, Shin & Sung 2007)"
                }
                Implementation::Rigid => "rigid: 6-DOF rigid fibres (unit quaternions)",
            }
            .into(),
            ports,
            capabilities: Capabilities {
                can_substep: true,
                can_roll_back: true,
                can_iterate: true,
                measures_convergence: m > 0,
                can_snapshot: true,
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
        let repeating = self
            .coupling
            .as_ref()
            .and_then(|c| c.implicit.as_ref())
            .is_some_and(|i| i.repeating);
        // F^f depends on the step's start alone: a repeated step keeps it.
        if let (Some(it), false) = (&mut self.interactions, repeating) {
            let t0 = std::time::Instant::now();
            it.search(self.suspension.filaments(), dt);
            let t1 = std::time::Instant::now();
            let r = it.forces(self.suspension.filaments(), &mut self.extra);
            self.centre_virial = r.centre_virial_xy;
            self.interaction_values = vec![
                r.pairs as f64,
                r.min_gap.min(r.min_wall_gap),
                (t1 - t0).as_secs_f64(),
                t1.elapsed().as_secs_f64(),
                it.rebuilds() as f64,
            ];
            if self.contacts {
                let q = r.gap_quarters;
                self.interaction_values.extend([
                    r.contact_filaments as f64,
                    r.overlaps as f64,
                    q[0] as f64,
                    q[1] as f64,
                    q[2] as f64,
                    q[3] as f64,
                    r.min_gap,
                ]);
            }
        }
        match &mut self.coupling {
            None => {
                self.suspension
                    .step(dt, &self.extra, &mut self.diagnostics)
                    .map_err(component_error)?;
            }
            Some(c) => {
                // With implicit coupling the velocities were read by the Converge before.
                match c.implicit.as_mut().and_then(|i| i.held.take()) {
                    Some(v) => {
                        let old = std::mem::replace(&mut c.u_ib, v);
                        if let Some(imp) = c.implicit.as_mut() {
                            imp.spare = old;
                        }
                    }
                    None => read_velocities(io, &mut c.u_ib)?,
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
                // The implicit coupling's projections are on the node frames of the step's
                // start, where the markers were placed.
                let start = &c.frames;
                let gain = match (&c.implicit, &c.external) {
                    (Some(i), _) => i.gain,
                    (None, Some(e)) => e.gain,
                    (None, None) => 1.0,
                };
                if let Some(e) = &mut c.external {
                    reduce_all(&layout, start, nodes, &c.u_ib, &mut e.rigid)?;
                    expand_all(&layout, start, nodes, &e.rigid, &mut c.u_ib)?;
                }
                if let Some(imp) = &mut c.implicit {
                    imp.dt = dt / imp.gain;
                    if !std::mem::take(&mut imp.repeating) {
                        // A new step: the warm start x₀ = P V − τ P F + S P F of the last
                        // committed step's force, with V the velocities at this step's markers.
                        imp.acceleration.new_window();
                        reduce_all(&layout, start, nodes, &c.u_ib, &mut imp.rigid)?;
                        let tau = imp.dt;
                        for (((x, v), f), s) in imp
                            .x
                            .iter_mut()
                            .zip(flat(&imp.rigid))
                            .zip(&imp.force)
                            .zip(flat(&imp.slip))
                        {
                            *x = v - tau * f + s;
                        }
                    } else {
                        // The acceleration's least squares is solved here, only for a step
                        // taken again: a committed iteration needs none.
                        imp.x = imp.acceleration.next_iterate().ok_or_else(|| {
                            component_error("a repeated step without a converge before it")
                        })?;
                    }
                    for (r, x) in imp.rigid.iter_mut().zip(imp.x.chunks_exact(6)) {
                        *r = [[x[0], x[1], x[2]], [x[3], x[4], x[5]]];
                    }
                    expand_all(&layout, start, nodes, &imp.rigid, &mut c.u_ib)?;
                }
                let work = self
                    .suspension
                    .filaments_mut()
                    .par_iter_mut()
                    .zip(c.u_ib.par_chunks(per))
                    .zip(c.forces.par_chunks_mut(per))
                    .zip(self.diagnostics.par_iter_mut())
                    .zip(self.extra.par_chunks(nodes));
                match &mut self.rigid {
                    None => work.zip(c.scratch.par_iter_mut()).try_for_each(
                        |(((((f, u), out), d), extra), s)| {
                            *d = step_coupled(f, &layout, dt, gain, substeps, u, extra, out, s)?;
                            Ok::<(), crate::FilamentError>(())
                        },
                    ),
                    Some(bodies) => work
                        .zip(bodies.par_iter_mut().zip(self.rigid_scratch.par_iter_mut()))
                        .try_for_each(|(((((f, u), out), d), extra), (b, s))| {
                            *d = step_rigid(b, f, &layout, dt, gain, substeps, u, extra, out, s)?;
                            Ok::<(), crate::FilamentError>(())
                        }),
                }
                .map_err(component_error)?;
                if let Some(imp) = &mut c.implicit {
                    reduce_all(&layout, start, nodes, &c.forces, &mut imp.rigid)?;
                    imp.force.copy_from_slice(flat(&imp.rigid));
                    if let Some(compliance) = &imp.compliance {
                        start
                            .par_chunks_exact(nodes)
                            .zip(imp.rigid.par_chunks_exact(nodes))
                            .zip(imp.slip.par_chunks_exact_mut(nodes))
                            .with_min_len(8)
                            .try_for_each(|((x, f), o)| {
                                layout.slip(x, compliance, f, o).map_err(component_error)
                            })?;
                    }
                }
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
                let stress = [
                    s[0][1] / v,
                    s[1][0] / v,
                    s[0][0] / v,
                    s[1][1] / v,
                    s[2][2] / v,
                ];
                stress.into_iter().chain(on_filaments).collect()
            }
            (Some(_), Some(_)) => vec![f64::NAN; COUPLED_DIAGNOSTICS.len()],
            (None, _) => vec![],
        };
        let parts = match (&self.coupling, self.stress_parts) {
            (Some(c), true) => {
                let per = self.suspension.filaments()[0].nodes() * MARKERS_PER_NODE;
                let v = self.volume;
                let moment =
                    net_force_moment_xy(&c.positions, &c.weights, &c.forces, per, 0.5 * c.height);
                let w = c.layout.weight_per_length;
                let pairs = self.centre_virial.map(|m| w * m / v);
                let all = [moment / v, pairs[0], pairs[1]];
                let n = if self.interactions.is_some() { 3 } else { 1 };
                let nan = fault.is_some();
                all[..n]
                    .iter()
                    .map(|&x| if nan { f64::NAN } else { x })
                    .collect()
            }
            _ => vec![],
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
                        .chain(self.interaction_values.iter().copied())
                        .chain(parts),
                )
                .collect(),
            fault,
        })
    }

    fn snapshot(
        &self,
        step: u64,
        time: f64,
        dt: f64,
    ) -> Result<interfaces::snapshot::Snapshot, LifecycleError> {
        Ok(crate::snapshot::snapshot(
            self.suspension.filaments(),
            step,
            time,
            dt,
        ))
    }

    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        let mut w = StateWriter::new(self.state_tag());
        let fs = self.suspension.filaments();
        w.u64(fs.len() as u64);
        for f in fs {
            for level in f.state() {
                w.f64s(level.as_flattened());
            }
            w.f64s(f.tension());
        }
        for b in self.rigid.iter().flatten() {
            w.f64s(&b.state());
        }
        if let Some(imp) = self.coupling.as_ref().and_then(|c| c.implicit.as_ref()) {
            w.f64s(&imp.force);
            w.f64s(flat(&imp.slip));
            imp.acceleration.save(&mut w);
        }
        Ok(w.finish())
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        let mut r = StateReader::new(state, self.state_tag())?;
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
        let mut bodies = Vec::new();
        for _ in self.rigid.iter().flatten() {
            let mut b = [0.0; STATE_VALUES];
            r.f64s_into(&mut b, "rigid fibre")?;
            bodies.push(b);
        }
        let mut implicit = None;
        if let Some(imp) = self.coupling.as_ref().and_then(|c| c.implicit.as_ref()) {
            let mut force = vec![0.0; imp.force.len()];
            r.f64s_into(&mut force, "committed coupling force")?;
            let mut slip = vec![[[0.0; 3]; 2]; imp.slip.len()];
            r.f64s_into(
                slip.as_flattened_mut().as_flattened_mut(),
                "committed thickness slip",
            )?;
            let mut acceleration = Accelerator::new(&imp.config);
            acceleration.load(&mut r)?;
            implicit = Some((force, slip, acceleration));
        }
        r.finish()?;
        if let (Some((force, slip, acceleration)), Some(imp)) = (
            implicit,
            self.coupling.as_mut().and_then(|c| c.implicit.as_mut()),
        ) {
            imp.force = force;
            imp.slip = slip;
            imp.acceleration = acceleration;
            imp.held = None;
            imp.repeating = false;
        }
        for (b, s) in self.rigid.iter_mut().flatten().zip(&bodies) {
            b.set_state(s);
        }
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

    fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        let imp = implicit(&mut self.coupling)?;
        imp.start.clear();
        imp.start.extend_from_slice(self.suspension.filaments());
        imp.start_bodies.clear();
        imp.start_bodies
            .extend(self.rigid.iter().flatten().cloned());
        Ok(())
    }

    fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        let imp = implicit(&mut self.coupling)?;
        if imp.start.len() != self.suspension.filaments().len() {
            return Err(component_error(
                "asked to repeat a step whose start was not kept",
            ));
        }
        self.suspension.filaments_mut().clone_from_slice(&imp.start);
        if let Some(bodies) = &mut self.rigid {
            bodies.clone_from_slice(&imp.start_bodies);
        }
        imp.repeating = true;
        // The markers of the step's start again: this step's forces act there (and its
        // stresslet is taken about them).
        self.place_markers()
    }

    /// The slip of the iteration just taken: with V the velocities the fluid answered (at the
    /// markers of the step's end), H(x) = P V − τ P F + S P F (τ = Δt/gain, S the thickness
    /// rule's slip or zero) and the slip per node |H(x) − x| = |P V + S P F − P U| over its
    /// rigid cross-section motion (translation, and rotation times the ghost radius); the residual is its rms over the nodes against the velocity
    /// scale (the scene's, or the rms of P V where that is larger). The acceleration learns
    /// from the iterate; the next one is computed if the step is taken again.
    fn converge(&mut self, io: &Io) -> Result<Convergence, LifecycleError> {
        let nodes = self
            .suspension
            .filaments()
            .first()
            .map_or(0, Filament::nodes);
        let markers = self.markers();
        let c = self
            .coupling
            .as_mut()
            .ok_or_else(|| component_error("converge: the filaments are not coupled"))?;
        let layout = c.layout;
        // The markers of the step's end, where the fluid answered, were placed on these frames.
        let end = &c.frames;
        let imp = c
            .implicit
            .as_mut()
            .ok_or_else(|| component_error("the filaments' coupling is not implicit"))?;
        let mut v = std::mem::take(&mut imp.spare);
        v.clear();
        v.resize(markers, [0.0; 3]);
        read_velocities(io, &mut v)?;
        let finite = v.iter().all(|u| u.iter().all(|x| x.is_finite()));
        reduce_all(&layout, end, nodes, &v, &mut imp.rigid)?;
        imp.image.clear();
        imp.image.extend(
            flat(&imp.rigid)
                .iter()
                .zip(&imp.force)
                .zip(flat(&imp.slip))
                .map(|((v, f), s)| v - imp.dt * f + s),
        );
        let h = &imp.image;
        let slip: f64 = h.iter().zip(&imp.x).map(|(a, b)| (a - b) * (a - b)).sum();
        let speed: f64 = imp
            .rigid
            .iter()
            .map(|r| r[0].iter().map(|c| c * c).sum::<f64>())
            .sum();
        let count = imp.rigid.len().max(1) as f64;
        let absolute = (slip / count).sqrt();
        let scale = imp.scale.max((speed / count).sqrt());
        let residual = if finite { absolute / scale } else { f64::NAN };
        imp.acceleration.observe(&imp.x, &imp.image);
        imp.held = Some(v);
        Ok(Convergence {
            residual,
            absolute,
            columns: imp.acceleration.columns_used(),
        })
    }
}

/// The implicit coupling, or why there is none.
fn implicit(c: &mut Option<Coupling>) -> Result<&mut Implicit, LifecycleError> {
    c.as_mut()
        .and_then(|c| c.implicit.as_mut())
        .ok_or_else(|| component_error("the filaments' coupling is not implicit"))
}
