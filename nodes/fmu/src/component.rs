//! An FMI 3.0 Co-Simulation FMU as the filament node's component: the FMU's Float64 variables
//! mapped to the ports by name (docs/fmi.md), the step as SetFloat64 → DoStep → GetFloat64,
//! checkpoints through Serialize/DeserializeFMUState. Implicit coupling the FMI way
//! (docs/fmi.md, "Implicit coupling"): fmi3GetFMUState at the step's start, per iteration
//! fmi3SetFMUState → the iterate x set as the marker velocities → DoStep, and the slip
//! V − U of the fluid's answer V against the FMU's `structure-velocities` U measured and
//! accelerated (IQN-ILS) here; the FMU knows nothing of either.

use crate::archive::{open, Unpacked};
use crate::fmi::{CallError, Fmu};
use crate::md::{Causality as MdCausality, Dimension, ModelDescription as Md};
use interfaces::coupling::Accelerator;
use interfaces::lifecycle::{
    Capabilities, Causality, Component, Convergence, Io, LifecycleError, ModelDescription,
    PortDescription, StepFault, StepReport,
};
use interfaces::ports::{names, ElementType, Fault, Marker, Vec3};
use interfaces::scene::Scene;
use interfaces::state::{StateReader, StateWriter};
use interfaces::transport::WriteFn;
use std::path::{Path, PathBuf};

/// The prefix of the variables reported as the step's diagnostics.
pub const DIAGNOSTIC_PREFIX: &str = "diagnostics.";
/// The FMU's output of the structure's velocity at each marker, which implicit coupling needs.
pub const STRUCTURE_VELOCITIES: &str = "structure-velocities";
/// The FMU's optional Boolean parameter a host that iterates the steps sets to true.
pub const ITERATED: &str = "iterated";
const TAG: &str = "fmu-node/1";
const ITERATION_TAG: &str = "fmu-node-iteration/1";

fn err(why: impl Into<String>) -> LifecycleError {
    LifecycleError::Component(why.into())
}

fn call(e: CallError) -> LifecycleError {
    err(e.to_string())
}

/// A port and the FMU variable behind it.
#[derive(Debug, Clone)]
pub struct Mapped {
    pub port: PortDescription,
    pub value_reference: u32,
    /// Structural parameters giving its size, read back after initialisation.
    pub structural: Vec<(u32, u64)>,
}

/// How the FMU's variables fill the filament node's ports for `scene`.
#[derive(Debug, Clone)]
pub struct Plan {
    pub ports: Vec<Mapped>,
    pub diagnostics: Vec<(String, u32)>,
    pub md: Md,
}

/// The FMU `scene` names (`filaments.fmu`, relative to the scene's folder `dir`).
pub fn fmu_path(scene: &Scene, dir: &Path) -> Result<PathBuf, String> {
    let f = scene
        .filaments
        .as_ref()
        .and_then(|f| f.fmu.as_ref())
        .ok_or("the scene names no FMU ([filaments] fmu = \"path/to/model.fmu\")")?;
    Ok(dir.join(f))
}

/// Map the FMU's variables on the ports the scene needs, refusing, by name, a variable that is
/// absent, not Float64, of the wrong causality or of the wrong size.
pub fn plan(md: &Md, scene: &Scene, shown: &str) -> Result<Plan, String> {
    let fs = scene
        .filaments
        .as_ref()
        .ok_or("the scene has no [filaments] section")?;
    let n = scene.filament_count() * fs.nodes;
    let m = scene.marker_count();
    let mut wanted = vec![(names::NODES, Causality::Output, ElementType::Vec3, n, true)];
    if m > 0 {
        wanted.push((
            names::MARKER_VELOCITIES,
            Causality::Input,
            ElementType::Vec3,
            m,
            false,
        ));
        wanted.push((
            names::MARKER_FORCES,
            Causality::Output,
            ElementType::Vec3,
            m,
            false,
        ));
        wanted.push((
            names::MARKERS,
            Causality::Output,
            ElementType::Marker,
            m,
            true,
        ));
    }
    let mut ports = vec![];
    for (name, causality, element, count, initial) in wanted {
        let v = md.variable(name).ok_or_else(|| {
            format!("{shown}: no variable {name} (the port {name} of the filament node)")
        })?;
        let c = match v.causality {
            MdCausality::Input => Causality::Input,
            MdCausality::Output => Causality::Output,
            _ => Causality::Parameter,
        };
        if v.kind != "Float64" || c != causality {
            return Err(format!(
                "{shown}: variable {name} is a {} {:?}; the port needs a Float64 {}",
                v.kind,
                v.causality,
                if causality == Causality::Input {
                    "input"
                } else {
                    "output"
                }
            ));
        }
        let per = match element {
            ElementType::Vec3 => 3,
            ElementType::Marker => 4,
        };
        let values = md.values(v).map_err(|e| format!("{shown}: {e}"))?;
        if values != (per * count) as u64 {
            return Err(format!(
                "{shown}: variable {name} holds {values} values; the scene's {count} {} need {} \
                 ({per} each)",
                if name == names::NODES {
                    "nodes"
                } else {
                    "markers"
                },
                per * count
            ));
        }
        let structural = v
            .dimensions
            .iter()
            .filter_map(|d| match d {
                Dimension::Reference(r) => md
                    .variables
                    .iter()
                    .find(|p| p.value_reference == *r)
                    .and_then(|p| p.start.as_deref()?.parse().ok())
                    .map(|s| (*r, s)),
                Dimension::Start(_) => None,
            })
            .collect();
        ports.push(Mapped {
            port: PortDescription::coupling(name, causality, element, count, initial),
            value_reference: v.value_reference,
            structural,
        });
    }
    let diagnostics = md
        .variables
        .iter()
        .filter(|v| {
            v.kind == "Float64" && v.causality == MdCausality::Output && v.dimensions.is_empty()
        })
        .filter_map(|v| {
            v.name
                .strip_prefix(DIAGNOSTIC_PREFIX)
                .map(|d| (d.to_string(), v.value_reference))
        })
        .collect();
    Ok(Plan {
        ports,
        diagnostics,
        md: md.clone(),
    })
}

/// What `cosim check` verifies of an FMU without running it: it opens, its description maps
/// on the scene's ports, and its library loads with every function the host calls.
pub fn inspect(scene: &Scene, dir: &Path) -> Result<String, String> {
    let path = fmu_path(scene, dir)?;
    let shown = path.display().to_string();
    let u = open(&path)?;
    let p = plan(&u.md, scene, &shown)?;
    crate::fmi::check_library(&u.binary)?;
    let implicit = implicit_needs(&u.md, scene, &shown)?;
    fixed_step(&u.md, scene, &shown)?;
    Ok(format!(
        "FMU {shown}: {} ({}), {} ports, {} diagnostics; get/set state {}, serialize {}; {}",
        u.md.model_name,
        u.md.model_identifier,
        p.ports.len(),
        p.diagnostics.len(),
        u.md.can_get_and_set_state,
        u.md.can_serialize_state,
        match implicit {
            None => "explicit coupling".to_string(),
            Some((_, iterated)) => format!(
                "implicit coupling iterated by the host (slip against {STRUCTURE_VELOCITIES}{})",
                if iterated.is_some() {
                    format!("; {ITERATED} set to true")
                } else {
                    String::new()
                }
            ),
        }
    ))
}

/// What implicit coupling needs of an FMU, refused by name otherwise: `canGetAndSetFMUState`
/// (each iteration starts again from the step's start) and the Float64 output
/// `structure-velocities` of 3 values a marker (the slip is measured against it). Returns the
/// value references of that output and of the Boolean parameter `iterated` (optional; an
/// `iterated` of another type or causality is refused), or None for explicit coupling.
pub fn implicit_needs(
    md: &Md,
    scene: &Scene,
    shown: &str,
) -> Result<Option<(u32, Option<u32>)>, String> {
    if !scene.coupling.is_implicit() || scene.marker_count() == 0 {
        return Ok(None);
    }
    let how = "docs/fmi.md, \"Implicit coupling\"; or set [coupling] scheme = \"explicit\"";
    if !md.can_get_and_set_state {
        return Err(format!(
            "{shown}: coupling.scheme = \"implicit\" takes each step again from its start, but \
             the FMU's canGetAndSetFMUState is false ({how})"
        ));
    }
    let m = scene.marker_count();
    let u = md
        .variables
        .iter()
        .find(|v| v.name == STRUCTURE_VELOCITIES)
        .ok_or_else(|| {
            format!(
                "{shown}: coupling.scheme = \"implicit\" measures the slip against the FMU's \
                 output {STRUCTURE_VELOCITIES}, which it does not have ({how})"
            )
        })?;
    let values = md.values(u).map_err(|e| format!("{shown}: {e}"))?;
    if u.kind != "Float64" || u.causality != MdCausality::Output || values != 3 * m as u64 {
        return Err(format!(
            "{shown}: variable {STRUCTURE_VELOCITIES} is a {} {:?} of {values} values; implicit \
             coupling needs a Float64 output of {} (3 for each of the {m} markers)",
            u.kind,
            u.causality,
            3 * m
        ));
    }
    let iterated = match md.variables.iter().find(|v| v.name == ITERATED) {
        None => None,
        Some(v) if v.kind == "Boolean" && v.causality == MdCausality::Parameter => {
            Some(v.value_reference)
        }
        Some(v) => {
            return Err(format!(
                "{shown}: variable {ITERATED} is a {} {:?}; a host sets it as a Boolean parameter",
                v.kind, v.causality
            ))
        }
    };
    Ok(Some((u.value_reference, iterated)))
}

/// An FMU with a fixed step runs only at that step.
fn fixed_step(md: &Md, scene: &Scene, shown: &str) -> Result<(), String> {
    match md.fixed_step {
        Some(h) if !md.can_handle_variable_step && (h - scene.run.dt).abs() > 1e-12 * h => {
            Err(format!(
                "{shown}: fixedInternalStepSize = {h} but run.dt = {}: the FMU steps only by \
                 its own step",
                scene.run.dt
            ))
        }
        _ => Ok(()),
    }
}

pub struct FmuComponent {
    // Declared first, dropped first: the instance before the unpacked files.
    fmu: Fmu,
    _unpacked: Unpacked,
    plan: Plan,
    shown: String,
    /// Each port's values.
    buffers: Vec<Vec<f64>>,
    /// A checkpoint's FMU state given during initialisation, set after
    /// ExitInitializationMode (an FMU may recompute its state when it leaves initialisation,
    /// and one that restores its mode with its state would be in Step Mode already).
    pending: Option<Vec<u8>>,
    /// Between EnterInitializationMode and ExitInitializationMode.
    initialising: bool,
    /// Present with implicit coupling.
    iteration: Option<Iteration>,
}

/// The implicit coupling of an FMU, iterated by this host: the unknown is x, the marker
/// velocities the FMU is given (3 a marker); after the FMU's step with x and the fluid's
/// answer V at the step's end, H(x) = x + V − U, with U the FMU's `structure-velocities`.
/// H(x) = x where the fluid moves with the structure at every marker (no slip). The exported
/// filament FMU gives U = x + τ F on the rigid cross-section part of x (docs/fmi.md), so its
/// fixed point is the native node's.
struct Iteration {
    structure: u32,
    accelerator: Accelerator,
    /// The scene's coupling, from which a checkpoint's accelerator is made.
    coupling: interfaces::coupling::CouplingScene,
    /// The velocity scale the slip is measured against (the scene's, or the rms of V).
    scale: f64,
    /// x and U of the iteration just taken, and H(x).
    x: Vec<f64>,
    u: Vec<f64>,
    image: Vec<f64>,
    /// x − U of the last iteration measured: after a commit, the warm start's offset
    /// (x₀ = V + x − U of the step before: the native scheme's P V − τ P F).
    offset: Vec<f64>,
    /// The step is being taken again from its start.
    repeating: bool,
}

impl FmuComponent {
    /// Open and instantiate the FMU `scene` names (relative to the scene's folder `dir`).
    pub fn new(scene: &Scene, dir: &Path) -> Result<FmuComponent, LifecycleError> {
        let path = fmu_path(scene, dir).map_err(err)?;
        let shown = path.display().to_string();
        let unpacked = open(&path).map_err(err)?;
        let plan = plan(&unpacked.md, scene, &shown).map_err(err)?;
        let implicit = implicit_needs(&unpacked.md, scene, &shown).map_err(err)?;
        fixed_step(&unpacked.md, scene, &shown).map_err(err)?;
        let mut fmu = Fmu::instantiate(
            &unpacked.binary,
            "filaments",
            &unpacked.md.token,
            &unpacked.resources(),
        )
        .map_err(|e| err(format!("{shown}: {e}")))?;
        let m = 3 * scene.marker_count();
        let iteration = match implicit {
            None => None,
            Some((structure, iterated)) => {
                if let Some(vr) = iterated {
                    fmu.set_boolean(vr, true)
                        .map_err(|e| err(format!("{shown}: {ITERATED}: {e}")))?;
                }
                Some(Iteration {
                    structure,
                    accelerator: Accelerator::new(&scene.coupling),
                    coupling: scene.coupling.clone(),
                    scale: scene.velocity_scale(),
                    x: vec![0.0; m],
                    u: vec![0.0; m],
                    image: vec![0.0; m],
                    offset: vec![0.0; m],
                    repeating: false,
                })
            }
        };
        let buffers = plan
            .ports
            .iter()
            .map(|p| {
                let per = if p.port.element == ElementType::Vec3 {
                    3
                } else {
                    4
                };
                vec![0.0; per * p.port.count]
            })
            .collect();
        Ok(FmuComponent {
            fmu,
            _unpacked: unpacked,
            plan,
            shown,
            buffers,
            pending: None,
            initialising: false,
            iteration,
        })
    }

    /// The frame of a state of `len` bytes of this FMU.
    fn frame(&self, len: usize) -> Vec<u8> {
        let mut w = StateWriter::new(TAG);
        w.u64(len as u64);
        let mut b = w.finish();
        for s in [&self.plan.md.model_identifier, &self.plan.md.token] {
            b.extend_from_slice(&(s.len() as u64).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        b
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.plan.ports.iter().position(|p| p.port.name == name)
    }

    /// Read every output from the FMU and write the ports' loans.
    /// Read the outputs (only those written in initialisation, with `initial`) from the FMU
    /// and write the ports' loans in place.
    fn outputs(&mut self, io: &mut Io, initial: bool) -> Result<(), LifecycleError> {
        for (k, p) in self.plan.ports.iter().enumerate() {
            if p.port.causality != Causality::Output || (initial && !p.port.initial) {
                continue;
            }
            let b = &mut self.buffers[k];
            self.fmu.get_float64(p.value_reference, b).map_err(call)?;
            match p.port.element {
                ElementType::Vec3 => io.vec3_out(&p.port.name)?.write_fn(|i| Vec3 {
                    v: [b[3 * i], b[3 * i + 1], b[3 * i + 2]],
                }),
                ElementType::Marker => io.markers_out(&p.port.name)?.write_fn(|i| Marker {
                    position: [b[4 * i], b[4 * i + 1], b[4 * i + 2]],
                    weight: b[4 * i + 3],
                }),
            }
        }
        Ok(())
    }
}

fn iterating(it: &mut Option<Iteration>) -> Result<&mut Iteration, LifecycleError> {
    it.as_mut()
        .ok_or_else(|| err("the FMU's coupling is explicit: no step is taken again"))
}

impl Component for FmuComponent {
    fn model_description(&self) -> ModelDescription {
        ModelDescription {
            name: "filaments".into(),
            model: format!(
                "fmu: {} ({}, {})",
                self.plan.md.model_name, self.plan.md.model_identifier, self.shown
            ),
            ports: self.plan.ports.iter().map(|p| p.port.clone()).collect(),
            capabilities: Capabilities {
                can_substep: false,
                can_roll_back: self.plan.md.can_serialize_state,
                can_iterate: self.iteration.is_some(),
                measures_convergence: self.iteration.is_some(),
                can_snapshot: false,
            },
            diagnostics: self.plan.diagnostics.iter().map(|d| d.0.clone()).collect(),
        }
    }

    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        self.fmu.enter_initialization(0.0).map_err(call)?;
        self.initialising = true;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.fmu.exit_initialization().map_err(call)?;
        self.initialising = false;
        if let Some(state) = self.pending.take() {
            self.fmu.deserialize(&state).map_err(call)?;
        }
        for p in &self.plan.ports {
            for &(vr, expected) in &p.structural {
                let got = self.fmu.get_uint64(vr).map_err(call)?;
                if got != expected {
                    return Err(err(format!(
                        "{}: the structural parameter (value reference {vr}) sizing {} is {got} \
                         after initialisation, {expected} in the model description",
                        self.shown, p.port.name
                    )));
                }
            }
        }
        // The initial outputs: the nodes and the markers of step 0.
        self.outputs(io, true)
    }

    fn do_step(
        &mut self,
        _step: u64,
        time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        if let Some(k) = self.index(names::MARKER_VELOCITIES) {
            let given = Vec3::arrays(io.vec3(names::MARKER_VELOCITIES)?).as_flattened();
            let u = &mut self.buffers[k];
            if given.len() != u.len() {
                return Err(LifecycleError::Port {
                    port: names::MARKER_VELOCITIES.into(),
                    why: format!("{} velocities; {} expected", given.len() / 3, u.len() / 3),
                });
            }
            u.copy_from_slice(given);
            if let Some(i) = u.iter().position(|x| !x.is_finite()) {
                return Ok(StepReport {
                    diagnostics: vec![],
                    fault: Some(StepFault {
                        code: Fault::NonFinite,
                        message: format!("marker velocity {} received is not finite", i / 3),
                    }),
                });
            }
            if let Some(it) = &mut self.iteration {
                if std::mem::take(&mut it.repeating) {
                    it.x = it.accelerator.next_iterate().ok_or_else(|| {
                        err("a step taken again without a convergence measure before it")
                    })?;
                } else {
                    // A new step: x₀ = V + (x − U) of the step before.
                    it.accelerator.new_window();
                    for ((x, v), d) in it.x.iter_mut().zip(u.iter()).zip(&it.offset) {
                        *x = v + d;
                    }
                }
                u.copy_from_slice(&it.x);
            }
            let vr = self.plan.ports[k].value_reference;
            self.fmu.set_float64(vr, u).map_err(call)?;
        }
        self.fmu.do_step(time, dt).map_err(call)?;
        self.outputs(io, false)?;
        if let Some(it) = &mut self.iteration {
            self.fmu
                .get_float64(it.structure, &mut it.u)
                .map_err(call)?;
        }
        let mut diagnostics = Vec::with_capacity(self.plan.diagnostics.len());
        for (name, vr) in &self.plan.diagnostics {
            let mut v = [0.0];
            self.fmu.get_float64(*vr, &mut v).map_err(call)?;
            diagnostics.push((name.clone(), v[0]));
        }
        Ok(StepReport {
            diagnostics,
            fault: None,
        })
    }

    /// The FMU's serialized state, after a frame naming this node, the FMU's model
    /// identifier and instantiation token, and the state's length.
    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        if !self.plan.md.can_serialize_state {
            return Err(err(format!(
                "{}: canSerializeFMUState is false: no checkpoint",
                self.shown
            )));
        }
        let fmu = self.fmu.serialize().map_err(call)?;
        let mut b = self.frame(fmu.len());
        b.extend_from_slice(&fmu);
        if let Some(it) = &self.iteration {
            let mut w = StateWriter::new(ITERATION_TAG);
            it.accelerator.save(&mut w);
            w.f64s(&it.offset);
            b.extend_from_slice(&w.finish());
        }
        Ok(b)
    }

    /// A checkpoint's state: checked against this FMU, and set after ExitInitializationMode
    /// when given during initialisation (the nodes' restart), at once otherwise.
    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        if !self.plan.md.can_serialize_state {
            return Err(err(format!(
                "{}: canSerializeFMUState is false: no restart from a checkpoint",
                self.shown
            )));
        }
        // The frame's length field follows its tag (StateWriter: u64 length, then the tag).
        let at = 8 + TAG.len();
        let n = state.get(at..at + 8).map_or(0, |b| {
            u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize
        });
        let (fmu, rest) = state
            .strip_prefix(self.frame(n).as_slice())
            .filter(|body| body.len() >= n)
            .map(|body| body.split_at(n))
            .ok_or_else(|| {
                err(format!(
                    "the state is not one of {} {} (another node's or another FMU's \
                     checkpoint)",
                    self.plan.md.model_identifier, self.plan.md.token
                ))
            })?;
        match &mut self.iteration {
            Some(_) if rest.is_empty() => {
                return Err(err(
                    "the state holds the FMU's alone: a checkpoint of an explicit run, \
                     restarted with implicit coupling (restart it with scheme = \"explicit\")",
                ))
            }
            Some(it) => {
                // Read whole before anything is applied.
                let mut r = StateReader::new(rest, ITERATION_TAG)?;
                let mut accelerator = Accelerator::new(&it.coupling);
                accelerator.load(&mut r)?;
                let mut offset = vec![0.0; it.offset.len()];
                r.f64s_into(&mut offset, "the warm start's offset")?;
                r.finish()?;
                it.accelerator = accelerator;
                it.offset = offset;
            }
            None if !rest.is_empty() => {
                return Err(err(format!(
                    "the state holds {} bytes after the FMU's: a checkpoint of an implicit \
                     run, restarted with explicit coupling",
                    rest.len()
                )))
            }
            None => {}
        }
        if self.initialising {
            self.pending = Some(fmu.to_vec());
            Ok(())
        } else {
            self.fmu.deserialize(fmu).map_err(call)
        }
    }

    fn keep_step_start(&mut self) -> Result<(), LifecycleError> {
        iterating(&mut self.iteration)?;
        self.fmu.keep().map_err(call)
    }

    /// Back to the state kept at the step's start (an error if none was: [`Fmu::restore`]).
    fn return_to_step_start(&mut self) -> Result<(), LifecycleError> {
        let it = iterating(&mut self.iteration)?;
        self.fmu.restore().map_err(call)?;
        it.repeating = true;
        Ok(())
    }

    /// The slip of the iteration just taken: with V the marker velocities the fluid answered
    /// and U the FMU's structure velocities, r = V − U; the residual is the rms of |r| over the
    /// markers against the velocity scale (the scene's, or the rms of |V| where larger).
    fn converge(&mut self, io: &Io) -> Result<Convergence, LifecycleError> {
        let it = iterating(&mut self.iteration)?;
        let v = Vec3::arrays(io.vec3(names::MARKER_VELOCITIES)?).as_flattened();
        if v.len() != it.x.len() {
            return Err(LifecycleError::Port {
                port: names::MARKER_VELOCITIES.into(),
                why: format!("{} velocities; {} expected", v.len() / 3, it.x.len() / 3),
            });
        }
        let (mut slip, mut speed) = (0.0, 0.0);
        for (((h, x), u), v) in it.image.iter_mut().zip(&it.x).zip(&it.u).zip(v) {
            let r = v - u;
            *h = x + r;
            slip += r * r;
            speed += v * v;
        }
        for ((d, x), u) in it.offset.iter_mut().zip(&it.x).zip(&it.u) {
            *d = x - u;
        }
        let count = (it.x.len() / 3).max(1) as f64;
        let absolute = (slip / count).sqrt();
        let scale = it.scale.max((speed / count).sqrt());
        let finite = v.iter().all(|x| x.is_finite());
        it.accelerator.observe(&it.x, &it.image);
        Ok(Convergence {
            residual: if finite { absolute / scale } else { f64::NAN },
            absolute,
            columns: it.accelerator.columns_used(),
        })
    }

    fn terminate(&mut self) -> Result<(), LifecycleError> {
        self.fmu.terminate().map_err(call)
    }
}
