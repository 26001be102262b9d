//! The coordinator's master algorithm: the step protocol of ARCHITECTURE.md in lockstep, here
//! with both components in this process (the in-process path). Step n:
//!
//! ```text
//!   filaments.do_step(n):  marker-velocities(n)          → marker-forces(n), markers(n+1), nodes
//!   fluid.do_step(n):      marker-forces(n), markers(n+1) → marker-velocities(n+1)
//! ```
//!
//! after an initialisation in which the filaments publish markers(0) and the fluid answers
//! with marker-velocities(0). One round trip per step with the explicit scheme; with the
//! implicit one (the default) the pair is taken again from the step's start, and the
//! filaments measure the slip of each iterate ([`coupling`]), until it holds the tolerance.

pub mod bench;
pub mod checkpoint;
pub mod commands;
pub mod coupling;
pub mod limits;
pub mod master;
pub mod models;
pub mod record;
pub mod report;
pub mod spawn;
pub mod sweep;
pub mod vtk;

use filament_node::component::{FilamentComponent, NODES};
use fluid_node::component::FluidComponent;
use interfaces::lifecycle::{
    check_connections, Convergence, Io, LifecycleError, Lifecycled, PortSlice, PortSliceMut,
    StepReport,
};
use interfaces::ports::{names, Marker, Vec3};
use interfaces::scene::{Scene, SceneError};

/// Write `bytes` to `path` whole: into a sibling file first, then renamed into place, so that a
/// reader (another process, or a restart after a crash) sees the old file or the new one, never
/// part of it.
/// The data reach the disk before the rename (a checkpoint must survive the machine's crash, not
/// only the process's).
pub fn write_whole(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let mut file = std::fs::File::create(&partial)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&partial, path)
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("scene: {0}")]
    Scene(#[from] SceneError),
    #[error("{node} at step {step}: {error}")]
    Component {
        node: &'static str,
        step: u64,
        error: LifecycleError,
    },
    #[error("{node} at step {step}: {message}")]
    Fault {
        node: &'static str,
        step: u64,
        message: String,
    },
    #[error("ports: {0}")]
    Ports(LifecycleError),
}

/// What one step reported.
/// A node's times, seconds: the wall time it waited for its inputs, computed and published
/// (transfer), and the CPU time its process used computing and publishing. Under a shared core
/// a node's wall interval also holds the time it was descheduled, in which the other node may
/// compute; its CPU time does not.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    pub wait: f64,
    pub compute: f64,
    pub publish: f64,
    pub compute_cpu: f64,
    pub publish_cpu: f64,
}

impl Timing {
    /// The times a report carries.
    pub fn of(r: &interfaces::ports::Report) -> Timing {
        let s = |ns: u64| ns as f64 * 1e-9;
        Timing {
            wait: s(r.wait_ns),
            compute: s(r.compute_ns),
            publish: s(r.publish_ns),
            compute_cpu: s(r.compute_cpu_ns),
            publish_cpu: s(r.publish_cpu_ns),
        }
    }
}

impl std::ops::AddAssign for Timing {
    fn add_assign(&mut self, o: Timing) {
        self.wait += o.wait;
        self.compute += o.compute;
        self.publish += o.publish;
        self.compute_cpu += o.compute_cpu;
        self.publish_cpu += o.publish_cpu;
    }
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepRecord {
    pub step: u64,
    pub time: f64,
    pub fluid: Vec<(String, f64)>,
    pub filaments: Vec<(String, f64)>,
    /// Per node: the step's times (summed over its coupling iterations).
    pub timings: Vec<(String, Timing)>,
    /// The coupling's iterations (coupled scenes).
    pub coupling: Option<coupling::CouplingStep>,
}

/// A run in progress: both components, the port buffers between them, and time.
pub struct Run {
    scene: Scene,
    fluid: Option<Lifecycled<FluidComponent>>,
    filaments: Option<Lifecycled<FilamentComponent>>,
    markers: Vec<Marker>,
    forces: Vec<Vec3>,
    velocities: Vec<Vec3>,
    nodes: Vec<Vec3>,
    step: u64,
}

/// The states of both components and the coordinator's step.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub step: u64,
    pub fluid: Option<Vec<u8>>,
    pub filaments: Option<Vec<u8>>,
    pub markers: Vec<Marker>,
    pub velocities: Vec<Vec3>,
    pub nodes: Vec<Vec3>,
}

fn wrap(node: &'static str, step: u64) -> impl Fn(LifecycleError) -> RunError {
    move |error| RunError::Component { node, step, error }
}

fn fault(node: &'static str, step: u64, r: &StepReport) -> Result<(), RunError> {
    match &r.fault {
        Some(f) => Err(RunError::Fault {
            node,
            step,
            message: f.message.clone(),
        }),
        None => Ok(()),
    }
}

impl Run {
    /// Validate `scene`, build its components, check their ports agree and initialise them.
    pub fn new(scene: &Scene) -> Result<Run, RunError> {
        scene.validate()?;
        let fluid = match &scene.fluid {
            Some(_) => Some(Lifecycled::new(
                FluidComponent::new(scene).map_err(wrap("fluid", 0))?,
            )),
            None => None,
        };
        let filaments = match &scene.filaments {
            Some(_) => Some(Lifecycled::new(
                FilamentComponent::new(scene).map_err(wrap("filaments", 0))?,
            )),
            None => None,
        };
        let descriptions: Vec<_> = fluid
            .iter()
            .map(|c| c.model_description())
            .chain(filaments.iter().map(|c| c.model_description()))
            .collect();
        check_connections(&descriptions.iter().collect::<Vec<_>>()).map_err(RunError::Ports)?;
        let m = scene.marker_count();
        let n = scene.filaments.as_ref().map_or(0, |f| f.nodes) * scene.filament_count();
        let mut run = Run {
            scene: scene.clone(),
            fluid,
            filaments,
            markers: vec![Marker::default(); m],
            forces: vec![Vec3::default(); m],
            velocities: vec![Vec3::default(); m],
            nodes: vec![Vec3::default(); n],
            step: 0,
        };
        run.initialise()?;
        Ok(run)
    }

    fn initialise(&mut self) -> Result<(), RunError> {
        let coupled = !self.markers.is_empty();
        if let Some(f) = &mut self.filaments {
            f.enter_initialization_mode()
                .map_err(wrap("filaments", 0))?;
            let mut outputs = vec![(NODES, PortSliceMut::Vec3(&mut self.nodes))];
            if coupled {
                outputs.push((names::MARKERS, PortSliceMut::Marker(&mut self.markers)));
            }
            let mut io = Io {
                inputs: vec![],
                outputs,
            };
            f.exit_initialization_mode(&mut io)
                .map_err(wrap("filaments", 0))?;
        }
        if let Some(f) = &mut self.fluid {
            f.enter_initialization_mode().map_err(wrap("fluid", 0))?;
            let mut io = Io::default();
            if coupled {
                io.inputs
                    .push((names::MARKERS, PortSlice::Marker(&self.markers)));
                io.outputs.push((
                    names::MARKER_VELOCITIES,
                    PortSliceMut::Vec3(&mut self.velocities),
                ));
            }
            f.exit_initialization_mode(&mut io)
                .map_err(wrap("fluid", 0))?;
        }
        Ok(())
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }
    pub fn time(&self) -> f64 {
        self.step as f64 * self.scene.run.dt
    }
    /// Every filament's nodes, one filament after another.
    pub fn nodes(&self) -> &[Vec3] {
        &self.nodes
    }
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }
    pub fn marker_velocities(&self) -> &[Vec3] {
        &self.velocities
    }
    /// The marker forces of the last step (what the fluid spread).
    pub fn marker_forces(&self) -> &[Vec3] {
        &self.forces
    }
    pub fn fluid(&self) -> Option<&FluidComponent> {
        self.fluid.as_ref().map(|f| f.inner())
    }

    /// One lockstep step: its iterations under the scene's coupling scheme.
    pub fn step(&mut self) -> Result<StepRecord, RunError> {
        let (n, dt) = (self.step, self.scene.run.dt);
        let coupled = !self.markers.is_empty();
        let implicit = coupled && self.scene.coupling.is_implicit();
        let config = self.scene.coupling.clone();
        let mut step = InProcessStep {
            run: self,
            record: StepRecord {
                step: n,
                time: n as f64 * dt,
                ..StepRecord::default()
            },
            implicit,
        };
        let c = coupling::run_step(&config, implicit, &mut step)?;
        let mut record = step.record;
        if coupled {
            record.coupling = Some(c);
        }
        self.step += 1;
        Ok(record)
    }

    /// One iteration of step `self.step`: the filaments, then the fluid.
    fn iteration(&mut self, k: u32, implicit: bool) -> Result<StepRecord, RunError> {
        let (n, dt) = (self.step, self.scene.run.dt);
        let t = n as f64 * dt;
        let coupled = !self.markers.is_empty();
        let mut record = StepRecord {
            step: n,
            time: t,
            ..StepRecord::default()
        };
        if let Some(f) = &mut self.filaments {
            if k > 0 {
                f.return_to_step_start().map_err(wrap("filaments", n))?;
            } else if implicit {
                f.keep_step_start().map_err(wrap("filaments", n))?;
            }
            let mut io = Io {
                inputs: vec![],
                outputs: vec![(NODES, PortSliceMut::Vec3(&mut self.nodes))],
            };
            if coupled {
                io.inputs
                    .push((names::MARKER_VELOCITIES, PortSlice::Vec3(&self.velocities)));
                io.outputs
                    .push((names::MARKER_FORCES, PortSliceMut::Vec3(&mut self.forces)));
                io.outputs
                    .push((names::MARKERS, PortSliceMut::Marker(&mut self.markers)));
            }
            let r = f.do_step(n, t, dt, &mut io).map_err(wrap("filaments", n))?;
            fault("filaments", n, &r)?;
            record.filaments = r.diagnostics;
        }
        if let Some(f) = &mut self.fluid {
            if k > 0 {
                f.return_to_step_start().map_err(wrap("fluid", n))?;
            } else if implicit {
                f.keep_step_start().map_err(wrap("fluid", n))?;
            }
            let mut io = Io::default();
            if coupled {
                io.inputs
                    .push((names::MARKER_FORCES, PortSlice::Vec3(&self.forces)));
                io.inputs
                    .push((names::MARKERS, PortSlice::Marker(&self.markers)));
                io.outputs.push((
                    names::MARKER_VELOCITIES,
                    PortSliceMut::Vec3(&mut self.velocities),
                ));
            }
            let r = f.do_step(n, t, dt, &mut io).map_err(wrap("fluid", n))?;
            fault("fluid", n, &r)?;
            record.fluid = r.diagnostics;
        }
        Ok(record)
    }

    pub fn checkpoint(&self) -> Result<Checkpoint, RunError> {
        let n = self.step;
        Ok(Checkpoint {
            step: n,
            fluid: match &self.fluid {
                Some(f) => Some(f.get_state().map_err(wrap("fluid", n))?),
                None => None,
            },
            filaments: match &self.filaments {
                Some(f) => Some(f.get_state().map_err(wrap("filaments", n))?),
                None => None,
            },
            markers: self.markers.clone(),
            velocities: self.velocities.clone(),
            nodes: self.nodes.clone(),
        })
    }

    /// Go back (or forward) to a checkpoint of this run.
    pub fn restore(&mut self, c: &Checkpoint) -> Result<(), RunError> {
        let n = self.step;
        if let (Some(f), Some(s)) = (&mut self.fluid, &c.fluid) {
            f.set_state(s).map_err(wrap("fluid", n))?;
        }
        if let (Some(f), Some(s)) = (&mut self.filaments, &c.filaments) {
            f.set_state(s).map_err(wrap("filaments", n))?;
        }
        self.markers.clone_from(&c.markers);
        self.velocities.clone_from(&c.velocities);
        self.nodes.clone_from(&c.nodes);
        self.step = c.step;
        Ok(())
    }
}

/// The iterations of one in-process step.
struct InProcessStep<'a> {
    run: &'a mut Run,
    record: StepRecord,
    implicit: bool,
}

impl coupling::Iterations for InProcessStep<'_> {
    type Error = RunError;
    fn take(&mut self, k: u32) -> Result<(), RunError> {
        self.record = self.run.iteration(k, self.implicit)?;
        Ok(())
    }
    fn converge(&mut self) -> Result<Convergence, RunError> {
        let n = self.run.step;
        let f = self
            .run
            .filaments
            .as_mut()
            .expect("a coupled scene has filaments");
        let io = Io {
            inputs: vec![(
                names::MARKER_VELOCITIES,
                PortSlice::Vec3(&self.run.velocities),
            )],
            outputs: vec![],
        };
        f.converge(&io).map_err(wrap("filaments", n))
    }
    fn diverged(&self, step: &coupling::CouplingStep, tolerance: f64) -> RunError {
        RunError::Fault {
            node: "filaments",
            step: self.run.step,
            message: coupling::divergence_message(step, tolerance),
        }
    }
}

#[cfg(test)]
mod write_whole_tests {
    #[test]
    fn a_file_written_whole_replaces_the_old_one_and_leaves_no_partial() {
        let d = std::env::temp_dir().join(format!("cosim-whole-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("summary.json");
        super::write_whole(&p, b"first").unwrap();
        super::write_whole(&p, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second, longer");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["summary.json"], "a partial file was left");
        // Into a directory that is gone: an error, nothing made.
        assert!(super::write_whole(&d.join("missing/summary.json"), b"x").is_err());
    }
}
