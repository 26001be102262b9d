//! The scene: what a run computes, read from TOML. Unknown fields are refused, and every value is
//! checked by [`Scene::validate`] before any process starts; an error names the field path, the
//! value and the allowed range.
//!
//! ```toml
//! [run]
//! name = "quickstart"        # letters, digits, '-' and '_' (it names the run's services)
//! steps = 200
//! dt = 0.005
//! pin = { fluid = 0, filaments = 1 }   # optional: cores of the node processes
//!
//! [fluid]                    # optional: a filament-only scene has none
//! cells = [32, 32, 32]       # x (periodic), y (walls), z (periodic)
//! size = [2.0, 2.0, 2.0]
//! reynolds = 0.1
//! shear_rate = 1.0           # plane Couette: walls at ∓ γ̇ Ly/2
//! initial = "couette"        # or "rest"
//! frame_velocity = [0.0, 0.0]  # (u, w) added to both walls and the initial flow
//! wall_stencil = "renormalised"  # or "image": the IBM's wall-normal stencil at the walls
//!
//! [filaments]                # optional: a fluid-only scene has none
//! implementation = "flexible"  # or "rigid" (rigid-fibre-node); or command = ["python3", "x.py"]
//! model = "neutrally-buoyant"  # or "inertial" (with inertia_coefficient, gravity)
//! nodes = 17
//! length = 1.0
//! bending = 150.0
//! ends = ["free", "free"]    # free | hinged | clamped (along the placement direction)
//! diameter = 0.125           # spreading weight per unit length (π/4) d²
//! ghost_radius = 1.0         # in units of the grid spacing Δx
//! thickness = "grid"         # or "nominal": the hydrodynamics of d (see `thickness`)
//! substeps = 1
//! initial_velocity = [0.0, 0.0, 0.0]  # of every node at t = 0
//! [[filaments.placement]]
//! start = [0.5, 1.0, 1.0]
//! direction = [1.0, 0.0, 0.0]
//! # or, instead of placements, a seeded random non-overlapping suspension:
//! # [filaments.suspension]
//! # volume_fraction = 0.053  # φ = n π d² L / (4V), or count = n
//! # seed = 1
//! # min_gap = 0.0            # surface gap at the start, in d
//! # [filaments.interactions] # lubrication, repulsion (defaults: the paper's / this project's)
//!
//! [record]
//! interval = 10              # steps between records
//! contacts = false           # also the contact statistics (needs [filaments.interactions])
//! stress_parts = false       # also the parts of the wall-stress balance (validation/paper/balance)
//! ```

use crate::thickness::Thickness;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub run: Run,
    #[serde(default)]
    pub fluid: Option<FluidScene>,
    #[serde(default)]
    pub filaments: Option<FilamentScene>,
    #[serde(default)]
    pub record: Record,
    #[serde(default)]
    pub coupling: crate::coupling::CouplingScene,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    pub name: String,
    pub steps: u64,
    pub dt: f64,
    /// Cores to run the nodes on (`cosim run --pin` overrides).
    #[serde(default)]
    pub pin: Pin,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Pin {
    pub fluid: Option<usize>,
    pub filaments: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InitialFlow {
    /// u = 0.
    Rest,
    /// The steady Couette profile of the walls (with `frame_velocity`; uniform without shear).
    #[default]
    Couette,
}

/// How the immersed boundary's stencil of the wall-normal velocity v meets a wall (the stencils
/// of u and w drop the points beyond a wall and renormalise in both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallStencil {
    /// The points beyond the wall dropped and the weights renormalised to sum to one: forces are
    /// conserved up to the wall, but a marker on the wall still moves with a fifth of v one cell
    /// in, and is carried through the wall by it.
    #[default]
    Renormalised,
    /// The points beyond the wall taken as odd images of those inside (v(−y) = −v(y) about the
    /// wall): the interpolated v vanishes on the wall and grows with the distance from it, as the
    /// no-penetration condition has it, so that the flow does not carry a marker through a wall
    /// (within half a cell a marker moves at r v₁, r its distance in cells and v₁ the face
    /// inside: it cannot reach the wall in a step while |v₁| Δt < Δy). Forces stay conserved:
    /// the wall takes the part of a wall-normal force the fluid is not given.
    Image,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidScene {
    pub cells: [usize; 3],
    pub size: [f64; 3],
    pub reynolds: f64,
    #[serde(default)]
    pub shear_rate: f64,
    /// Imposed mean pressure gradient (dP/dx, dP/dz).
    #[serde(default)]
    pub pressure_gradient: [f64; 2],
    #[serde(default)]
    pub initial: InitialFlow,
    /// Velocity (u, w) of the channel's frame, added to both walls and to the initial flow: a
    /// Galilean shift (with `shear_rate = 0` and the initial Couette flow, a uniform flow).
    #[serde(default)]
    pub frame_velocity: [f64; 2],
    #[serde(default = "one")]
    pub threads: usize,
    #[serde(default)]
    pub wall_stencil: WallStencil,
    /// Processes of the fluid: z-slabs of an MPI job (more than one needs fluid-node built with
    /// the feature `mpi`), each of `threads` threads.
    #[serde(default = "one")]
    pub ranks: usize,
    /// How `cosim run` starts a fluid of more than one rank.
    #[serde(default)]
    pub launcher: Launcher,
    /// Further arguments to the launcher, before the node's program (e.g. `["--hostfile",
    /// "hosts"]`).
    #[serde(default)]
    pub launcher_args: Vec<String>,
}

/// The MPI launcher of a fluid of several ranks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Launcher {
    /// `mpirun -np N` (Open MPI, MPICH). For Open MPI the run sets, unless already set, its
    /// ranks to yield the core between polls while they wait (`mpi_yield_when_idle`: they
    /// still poll), and with `fluid.threads` > 1 not to bind each rank to one core (Open MPI's
    /// default for 2 ranks or fewer), so that a rank's threads get cores of their own.
    #[default]
    Mpirun,
    /// `srun --ntasks N` inside a SLURM allocation, every task killed if one fails.
    Srun,
}

impl Launcher {
    /// The command line that starts `program` on `ranks` ranks, `extra` before the program.
    pub fn command(self, ranks: usize, extra: &[String], program: &str) -> Vec<String> {
        let n = ranks.to_string();
        let mut argv: Vec<String> = match self {
            Launcher::Mpirun => ["mpirun", "-np", &n].map(String::from).to_vec(),
            Launcher::Srun => ["srun", "--ntasks", &n, "--kill-on-bad-exit=1"]
                .map(String::from)
                .to_vec(),
        };
        argv.extend(extra.iter().cloned());
        argv.push(program.into());
        argv
    }

    /// The environment the launcher is started with for ranks of `threads` threads (Open MPI's
    /// MCA variables, which MPICH and SLURM ignore); a variable already set is left as it is.
    pub fn environment(self, threads: usize) -> Vec<(String, String)> {
        let mut env = vec![("OMPI_MCA_mpi_yield_when_idle", "1")];
        if threads > 1 {
            env.push(("OMPI_MCA_hwloc_base_binding_policy", "none"));
        }
        env.into_iter()
            .filter(|(k, _)| std::env::var_os(k).is_none())
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }
}

/// The most ranks a grid of `cells` can be split over in z-slabs: every rank holds 2 z-planes
/// at least (the immersed boundary's halo) and one x-wavenumber of the transposed solves.
pub fn max_fluid_ranks(cells: [usize; 3]) -> usize {
    (cells[2] / 2).min(cells[0] / 2 + 1).max(1)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilamentModel {
    /// The neutrally buoyant form of eq. Eul_Ber_mod: needs the fluid.
    NeutrallyBuoyant,
    /// A filament of its own inertia: a X_tt = ... with a = `inertia_coefficient`.
    Inertial,
}

/// Which filament model runs (each its own node binary, the same ports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Implementation {
    /// Inextensible Euler–Bernoulli filaments (`filament-node`).
    #[default]
    Flexible,
    /// Rigid fibres, six degrees of freedom each (`rigid-fibre-node`): straight, free ends,
    /// coupled to a fluid.
    Rigid,
}

impl Implementation {
    /// Its name in a scene.
    pub fn name(self) -> &'static str {
        match self {
            Implementation::Flexible => "flexible",
            Implementation::Rigid => "rigid",
        }
    }

    /// The node binary that runs it.
    pub fn binary(self) -> &'static str {
        match self {
            Implementation::Flexible => "filament-node",
            Implementation::Rigid => "rigid-fibre-node",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndKind {
    Free,
    Hinged,
    /// Clamped along the placement direction.
    Clamped,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    pub start: [f64; 3],
    /// Direction of the straight initial filament (normalised when used).
    pub direction: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilamentScene {
    /// The filament model: `flexible` (the default) or `rigid`.
    #[serde(default)]
    pub implementation: Implementation,
    /// An external program to run as the filament node instead (e.g.
    /// `["python3", "../nodes/python/rigid_fibres.py"]`): started with the node arguments
    /// (`--scene S --run-id ID ...`, docs/ports.md) appended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<Vec<String>>,
    /// An FMI 3.0 Co-Simulation FMU to run as the filament node instead (a `.fmu` file or an
    /// unpacked folder, relative to the scene's folder), hosted by `fmu-node`: its variables
    /// are mapped to the ports by name (docs/fmi.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu: Option<String>,
    pub model: FilamentModel,
    #[serde(default)]
    pub inertia_coefficient: Option<f64>,
    #[serde(default)]
    pub gravity: [f64; 3],
    pub nodes: usize,
    pub length: f64,
    pub bending: f64,
    #[serde(default = "free_ends")]
    pub ends: [EndKind; 2],
    /// Filament diameter d: spreading weight per unit length (π/4) d².
    #[serde(default)]
    pub diameter: Option<f64>,
    /// Ghost-point radius in units of Δx.
    #[serde(default = "unit")]
    pub ghost_radius: f64,
    /// How the hydrodynamic thickness is set: `grid` (the markers' own, the default) or
    /// `nominal` (d, by a calibrated slip; implicit coupling and ghosts at Δx/2 only). See
    /// [`crate::thickness`].
    #[serde(default = "grid_thickness")]
    pub thickness: Thickness,
    /// The `nominal` rule's constants [d⊥, d∥ (the layout's diameters in Δx), k_r]; the
    /// calibrated [`crate::thickness::CALIBRATED`] when absent. For calibrations
    /// (validation/thickness), not for production.
    #[serde(default)]
    pub thickness_constants: Option<[f64; 3]>,
    #[serde(default = "one")]
    pub substeps: usize,
    #[serde(default = "one")]
    pub threads: usize,
    /// Velocity of every node at t = 0 (at rest by default).
    #[serde(default)]
    pub initial_velocity: [f64; 3],
    /// Short-range interactions between filaments and with the walls; none when absent.
    #[serde(default)]
    pub interactions: Option<InteractionScene>,
    /// Explicit straight filaments, or (instead) `suspension`.
    #[serde(default)]
    pub placement: Vec<Placement>,
    #[serde(default)]
    pub suspension: Option<SuspensionScene>,
}

/// `[filaments.suspension]`: straight filaments at random positions and orientations (seeded,
/// non-overlapping: random sequential addition), as many as `count` or as the paper's volume
/// fraction φ = n π d² L / (4 V) gives in the fluid's box; one of the two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionScene {
    #[serde(default)]
    pub count: Option<usize>,
    #[serde(default)]
    pub volume_fraction: Option<f64>,
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// Smallest surface gap between filaments and to the walls at the start, in units of d.
    #[serde(default)]
    pub min_gap: f64,
}

fn one_u64() -> u64 {
    1
}

/// Filaments of a box: φ = n π d² L / (4 V) (the paper's eq. volf with L = 1, d = r_p).
pub fn volume_fraction(count: usize, length: f64, diameter: f64, size: [f64; 3]) -> f64 {
    count as f64 * std::f64::consts::PI * diameter * diameter * length
        / (4.0 * size[0] * size[1] * size[2])
}

impl FilamentScene {
    /// How many filaments: the placements, or the suspension's count (given, or the nearest to
    /// its volume fraction in the box `size`).
    pub fn count(&self, size: Option<[f64; 3]>) -> usize {
        match (&self.suspension, self.diameter, size) {
            (Some(SuspensionScene { count: Some(n), .. }), _, _) => *n,
            (
                Some(SuspensionScene {
                    volume_fraction: Some(phi),
                    ..
                }),
                Some(d),
                Some(size),
            ) => (phi / volume_fraction(1, self.length, d, size)).round() as usize,
            _ => self.placement.len(),
        }
    }
}

/// `[filaments.interactions]`: lengths in units of the diameter d. Defaults: the paper's
/// (activation gap d/4, friction off) and this project's for the Morse repulsion, which the
/// paper does not give (see filament-node's `interactions.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InteractionScene {
    #[serde(default = "yes")]
    pub lubrication: bool,
    #[serde(default = "quarter")]
    pub activation_gap: f64,
    #[serde(default = "yes")]
    pub repulsion: bool,
    #[serde(default = "morse_strength")]
    pub repulsion_strength: f64,
    /// a d.
    #[serde(default = "morse_width")]
    pub repulsion_width: f64,
    /// r_e / d.
    #[serde(default = "morse_cutoff")]
    pub repulsion_cutoff: f64,
    #[serde(default)]
    pub friction: f64,
    /// Skin of the pair list / d: the list of segment pairs within range plus the skin is
    /// rebuilt once a node has moved by half the skin (0: every step).
    #[serde(default = "quarter")]
    pub skin: f64,
    /// Reynolds number of the lubrication forces when the scene has no fluid (with a fluid,
    /// the fluid's).
    #[serde(default)]
    pub reynolds: Option<f64>,
}

fn yes() -> bool {
    true
}
fn quarter() -> f64 {
    0.25
}
fn morse_strength() -> f64 {
    1e-3
}
fn morse_width() -> f64 {
    16.0
}
fn morse_cutoff() -> f64 {
    1.25
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Steps between records (the last step is always recorded).
    #[serde(default = "ten")]
    pub interval: u64,
    /// Also record the marker arrays (positions, velocities, forces).
    #[serde(default)]
    pub markers: bool,
    /// Steps between records of the filaments' shapes, a multiple of `interval` (default: every
    /// record). A shape record of a suspension is a few hundred kB, the diagnostics a few: a
    /// long run records its shapes more rarely. The last step is always recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shapes_interval: Option<u64>,
    /// Steps between snapshots of the fields for viewing (each node that can: the fluid's
    /// velocity, pressure, vorticity and force density at cell centres, the filaments' nodes),
    /// recorded in run.mcap and written as VTK files with a run.pvd for ParaView. None: no
    /// snapshots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fields_every: Option<u64>,
    /// Also record the contact statistics of the filament node's short-range interactions
    /// (`filaments.contact_pairs`, the gaps by quarter of the lubrication range, the smallest
    /// gap between filaments): how often and how closely filaments meet,
    /// against the range h_a where the lubrication correction acts. Needs
    /// `[filaments.interactions]`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub contacts: bool,
    /// Also record the parts of the momentum balance that the filaments' stresslets about
    /// their own centres leave out (`filaments.net_force_moment_xy`, and with
    /// `[filaments.interactions]` the pair forces' part of it, `filaments.contact_stress_xy`
    /// and `filaments.lubrication_stress_xy`), and the fluid's side of the wall-stress
    /// balance (`fluid.force_moment_xy`, `fluid.inner_velocity_difference`;
    /// validation/paper/balance). Needs a fluid and this project's filament node.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stress_parts: bool,
}

impl Default for Record {
    fn default() -> Record {
        Record {
            interval: ten(),
            markers: false,
            shapes_interval: None,
            fields_every: None,
            contacts: false,
            stress_parts: false,
        }
    }
}

impl Record {
    /// Whether the fields are snapshot after step `step` (counted from 1).
    pub fn fields_at(&self, step: u64) -> bool {
        self.fields_every.is_some_and(|k| step.is_multiple_of(k))
    }

    /// Whether the record after step `step` (counted from 1) holds the filaments' shapes.
    pub fn shapes_at(&self, step: u64, last: u64) -> bool {
        step == last || step.is_multiple_of(self.shapes_interval.unwrap_or(self.interval))
    }
}

fn one() -> usize {
    1
}
fn ten() -> u64 {
    10
}
fn unit() -> f64 {
    1.0
}
fn grid_thickness() -> Thickness {
    Thickness::Grid
}

fn free_ends() -> [EndKind; 2] {
    [EndKind::Free, EndKind::Free]
}

/// Why a scene cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("scene is not valid TOML for this schema: {0}")]
    Parse(String),
    #[error("{path} = {value}: {allowed}")]
    Invalid {
        path: String,
        value: String,
        allowed: String,
    },
    #[error("{0}")]
    Missing(String),
}

fn invalid(
    path: impl Into<String>,
    value: impl fmt::Debug,
    allowed: impl Into<String>,
) -> SceneError {
    SceneError::Invalid {
        path: path.into(),
        value: format!("{value:?}"),
        allowed: allowed.into(),
    }
}

/// Largest node count, grid size, step count and sub-step count accepted (guards against typos).
pub const MAX_NODES: usize = 100_000;
pub const MAX_CELLS: usize = 4096;
pub const MAX_STEPS: u64 = 1_000_000_000;
pub const MAX_SUBSTEPS: usize = 1000;
pub const MAX_THREADS: usize = 256;
/// Smallest cell count per direction: the three-point kernel must not meet itself.
pub const MIN_CELLS: usize = 4;
/// The Roma kernel's support, in cells.
pub const KERNEL_SUPPORT: f64 = 3.0;

fn positive(path: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(path, v, "must be finite and > 0"))
    }
}

fn finite(path: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(path, v, "must be finite"))
    }
}

fn within<T: PartialOrd + fmt::Debug + fmt::Display>(
    path: &str,
    v: T,
    lo: T,
    hi: T,
) -> Result<(), SceneError> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        let allowed = format!("must be in [{lo}, {hi}]");
        Err(invalid(path, v, allowed))
    }
}

impl Scene {
    /// Parse and validate.
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// Grid spacing in x, when there is a fluid.
    pub fn dx(&self) -> Option<f64> {
        self.fluid.as_ref().map(|f| f.size[0] / f.cells[0] as f64)
    }

    /// Every check, in the order of the file; the first failure is returned.
    pub fn validate(&self) -> Result<(), SceneError> {
        let run = &self.run;
        let name_ok = !run.name.is_empty()
            && run.name.len() <= 64
            && run
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !name_ok {
            return Err(invalid(
                "run.name",
                &run.name,
                "must be 1 to 64 letters, digits, '-' or '_'",
            ));
        }
        within("run.steps", run.steps, 1, MAX_STEPS)?;
        for (key, core) in [("fluid", run.pin.fluid), ("filaments", run.pin.filaments)] {
            if let Some(c) = core {
                within(&format!("run.pin.{key}"), c, 0, MAX_THREADS - 1)?;
            }
        }
        positive("run.dt", run.dt)?;
        if self.fluid.is_none() && self.filaments.is_none() {
            return Err(SceneError::Missing(
                "the scene has neither [fluid] nor [filaments]: nothing to run".into(),
            ));
        }
        if let Some(f) = &self.fluid {
            for a in 0..3 {
                within(
                    &format!("fluid.cells[{a}]"),
                    f.cells[a],
                    MIN_CELLS,
                    MAX_CELLS,
                )?;
                positive(&format!("fluid.size[{a}]"), f.size[a])?;
            }
            // The fluid's direct solves transform x and z with FFTs of sizes 2^a 3^b 5^c 7^d.
            for a in [0, 2] {
                if !fft_friendly(f.cells[a]) {
                    let next = (f.cells[a]..)
                        .find(|&m| fft_friendly(m))
                        .unwrap_or(f.cells[a]);
                    return Err(invalid(
                        format!("fluid.cells[{a}]"),
                        f.cells[a],
                        format!(
                            "must have no prime factor above 7 (an FFT direction); {next} does"
                        ),
                    ));
                }
            }
            positive("fluid.reynolds", f.reynolds)?;
            finite("fluid.shear_rate", f.shear_rate)?;
            for a in 0..2 {
                finite(
                    &format!("fluid.pressure_gradient[{a}]"),
                    f.pressure_gradient[a],
                )?;
                finite(&format!("fluid.frame_velocity[{a}]"), f.frame_velocity[a])?;
            }
            within("fluid.threads", f.threads, 1, MAX_THREADS)?;
            let most = max_fluid_ranks(f.cells);
            if f.ranks == 0 || f.ranks > most {
                return Err(invalid(
                    "fluid.ranks",
                    f.ranks,
                    format!(
                        "1 … {most}: the grid's {} z-planes and {} x-cells split in z-slabs of \
                         2 planes at least (the immersed boundary's halo) and one x-wavenumber \
                         at least",
                        f.cells[2], f.cells[0]
                    ),
                ));
            }
            if let Some(k) = f.launcher_args.iter().position(|a| a.is_empty()) {
                return Err(invalid(
                    format!("fluid.launcher_args[{k}]"),
                    "\"\"",
                    "a non-empty argument",
                ));
            }
        }
        if let Some(fs) = &self.filaments {
            self.validate_filaments(fs)?;
        }
        within("record.interval", self.record.interval, 1, MAX_STEPS)?;
        if let Some(k) = self.record.shapes_interval {
            if k == 0 || !k.is_multiple_of(self.record.interval) {
                return Err(invalid(
                    "record.shapes_interval",
                    k,
                    format!(
                        "must be a positive multiple of record.interval = {}",
                        self.record.interval
                    ),
                ));
            }
        }
        if let Some(k) = self.record.fields_every {
            within("record.fields_every", k, 1, MAX_STEPS)?;
        }
        if self.record.contacts {
            let fs = self.filaments.as_ref();
            let allowed = if fs.is_none_or(|f| f.interactions.is_none() || f.diameter.is_none()) {
                Some("must come with [filaments.interactions] and filaments.diameter: the statistics are those of the filaments' short-range interactions")
            } else if fs.and_then(|f| f.interactions.as_ref()).is_some_and(|it| {
                let reach = it.repulsion && it.repulsion_cutoff >= 1.0 + it.activation_gap;
                !(it.lubrication || reach)
            }) {
                Some("must have the short-range search reach a gap of h_a (lubrication on, or the repulsion's cut-off ≥ 1 + activation_gap diameters): pairs closer than h_a would go uncounted")
            } else if fs.is_some_and(|f| f.command.is_some()) {
                Some("must be recorded by this project's filament node (implementation = \"flexible\" or \"rigid\"): a filaments.command node does not report them")
            } else {
                None
            };
            if let Some(allowed) = allowed {
                return Err(invalid("record.contacts", true, allowed));
            }
        }
        if self.record.stress_parts {
            let fs = self.filaments.as_ref();
            let allowed = if self.fluid.is_none() || fs.is_none() {
                Some("must come with a [fluid] and [filaments]: the parts are those of the coupled filaments' stress")
            } else if fs.is_some_and(|f| f.command.is_some() || f.fmu.is_some()) {
                Some("must be recorded by this project's filament node (implementation = \"flexible\" or \"rigid\"): a filaments.command or filaments.fmu node does not report them")
            } else {
                None
            };
            if let Some(allowed) = allowed {
                return Err(invalid("record.stress_parts", true, allowed));
            }
        }
        self.coupling.validate()?;
        Ok(())
    }

    fn validate_filaments(&self, fs: &FilamentScene) -> Result<(), SceneError> {
        match fs.model {
            FilamentModel::Inertial => match fs.inertia_coefficient {
                Some(a) => positive("filaments.inertia_coefficient", a)?,
                None => {
                    return Err(SceneError::Missing(
                        "filaments.inertia_coefficient is required by model = \"inertial\" \
                         (finite and > 0)"
                            .into(),
                    ))
                }
            },
            FilamentModel::NeutrallyBuoyant => {
                if let Some(a) = fs.inertia_coefficient {
                    return Err(invalid(
                        "filaments.inertia_coefficient",
                        a,
                        "only with model = \"inertial\"",
                    ));
                }
                if fs.gravity != [0.0; 3] {
                    return Err(invalid(
                        "filaments.gravity",
                        fs.gravity,
                        "must be [0, 0, 0] for a neutrally buoyant filament",
                    ));
                }
                if self.fluid.is_none() {
                    return Err(invalid(
                        "filaments.model",
                        "neutrally-buoyant",
                        "needs a [fluid] section: the neutrally buoyant form has no inertia of \
                         its own and is unstable alone",
                    ));
                }
            }
        }
        for a in 0..3 {
            finite(&format!("filaments.gravity[{a}]"), fs.gravity[a])?;
            finite(
                &format!("filaments.initial_velocity[{a}]"),
                fs.initial_velocity[a],
            )?;
        }
        if fs.ends.iter().all(|e| *e != EndKind::Free) {
            // Anchored at both ends exactly L apart, a straight inextensible filament has no
            // determined tension (any uniform tension balances): the tension system is singular.
            return Err(invalid(
                "filaments.ends",
                fs.ends,
                "must leave at least one end free: anchored at both ends, an inextensible \
                 filament's tension is undetermined",
            ));
        }
        if fs.implementation == Implementation::Rigid {
            if fs.ends != [EndKind::Free; 2] {
                return Err(invalid(
                    "filaments.ends",
                    fs.ends,
                    "must be [\"free\", \"free\"] with implementation = \"rigid\": a rigid fibre \
                     is a free body",
                ));
            }
            if self.fluid.is_none() {
                return Err(invalid(
                    "filaments.implementation",
                    fs.implementation,
                    "\"rigid\" needs a [fluid] section: the rigid fibres are moved by the fluid",
                ));
            }
        }
        if let Some(c) = &fs.command {
            if c.first().is_none_or(|p| p.trim().is_empty()) {
                return Err(invalid(
                    "filaments.command",
                    c,
                    "must name a program, e.g. [\"python3\", \"../nodes/python/rigid_fibres.py\"]",
                ));
            }
            if fs.implementation != Implementation::Flexible {
                return Err(invalid(
                    "filaments.implementation",
                    fs.implementation,
                    "not with filaments.command: the command is the implementation",
                ));
            }
        }
        if let Some(f) = &fs.fmu {
            if f.trim().is_empty() {
                return Err(invalid(
                    "filaments.fmu",
                    f,
                    "must name an FMU file or folder",
                ));
            }
            if fs.command.is_some() {
                return Err(invalid(
                    "filaments.fmu",
                    f,
                    "not with filaments.command: name one program for the node",
                ));
            }
            if fs.implementation != Implementation::Flexible {
                return Err(invalid(
                    "filaments.implementation",
                    fs.implementation,
                    "not with filaments.fmu: the FMU is the implementation",
                ));
            }
        }
        within("filaments.nodes", fs.nodes, 5, MAX_NODES)?;
        positive("filaments.length", fs.length)?;
        if !(fs.bending.is_finite() && fs.bending >= 0.0) {
            return Err(invalid(
                "filaments.bending",
                fs.bending,
                "must be finite and >= 0",
            ));
        }
        within("filaments.substeps", fs.substeps, 1, MAX_SUBSTEPS)?;
        within("filaments.threads", fs.threads, 1, MAX_THREADS)?;
        match (&fs.suspension, fs.placement.is_empty()) {
            (None, true) => {
                return Err(SceneError::Missing(
                    "filaments.placement is empty: give at least one [[filaments.placement]] \
                     or a [filaments.suspension]"
                        .into(),
                ))
            }
            (Some(_), false) => {
                return Err(invalid(
                    "filaments.suspension",
                    "with [[filaments.placement]]",
                    "give either explicit placements or a random suspension, not both",
                ))
            }
            (Some(sp), true) => {
                if self.fluid.is_none() {
                    return Err(SceneError::Missing(
                        "filaments.suspension needs a [fluid] section (its box)".into(),
                    ));
                }
                match (sp.count, sp.volume_fraction) {
                    (Some(n), None) => within("filaments.suspension.count", n, 1, 1_000_000)?,
                    (None, Some(phi)) => {
                        if !(phi.is_finite() && phi > 0.0 && phi <= 0.3) {
                            return Err(invalid(
                                "filaments.suspension.volume_fraction",
                                phi,
                                "must be in (0, 0.3]",
                            ));
                        }
                    }
                    _ => {
                        return Err(invalid(
                            "filaments.suspension",
                            "count and volume_fraction",
                            "give exactly one of count and volume_fraction",
                        ))
                    }
                }
                within("filaments.suspension.min_gap", sp.min_gap, 0.0, 4.0)?;
            }
            (None, false) => {}
        }
        for (k, p) in fs.placement.iter().enumerate() {
            for a in 0..3 {
                finite(&format!("filaments.placement[{k}].start[{a}]"), p.start[a])?;
                finite(
                    &format!("filaments.placement[{k}].direction[{a}]"),
                    p.direction[a],
                )?;
            }
            if p.direction == [0.0; 3] {
                return Err(invalid(
                    format!("filaments.placement[{k}].direction"),
                    p.direction,
                    "must be a non-zero vector",
                ));
            }
        }
        if let Some(it) = &fs.interactions {
            let d = fs.diameter.ok_or_else(|| {
                SceneError::Missing(
                    "filaments.diameter is required by [filaments.interactions] (finite and > 0)"
                        .into(),
                )
            })?;
            positive("filaments.diameter", d)?;
            within(
                "filaments.interactions.activation_gap",
                it.activation_gap,
                1e-3,
                4.0,
            )?;
            if !(it.repulsion_strength.is_finite() && it.repulsion_strength >= 0.0) {
                return Err(invalid(
                    "filaments.interactions.repulsion_strength",
                    it.repulsion_strength,
                    "must be finite and >= 0",
                ));
            }
            within(
                "filaments.interactions.repulsion_width",
                it.repulsion_width,
                0.1,
                1e4,
            )?;
            within(
                "filaments.interactions.repulsion_cutoff",
                it.repulsion_cutoff,
                1.0001,
                4.0,
            )?;
            within("filaments.interactions.friction", it.friction, 0.0, 10.0)?;
            within("filaments.interactions.skin", it.skin, 0.0, 4.0)?;
            match (self.fluid.is_some(), it.reynolds) {
                (true, Some(re)) => {
                    return Err(invalid(
                        "filaments.interactions.reynolds",
                        re,
                        "only without a [fluid] section (with one, the fluid's Reynolds number is used)",
                    ))
                }
                (false, None) => {
                    return Err(SceneError::Missing(
                        "filaments.interactions.reynolds is required without a [fluid] section"
                            .into(),
                    ))
                }
                (false, Some(re)) => positive("filaments.interactions.reynolds", re)?,
                (true, None) => {}
            }
        }
        let Some(fluid) = &self.fluid else {
            if fs.diameter.is_some() && fs.interactions.is_none() {
                return Err(invalid(
                    "filaments.diameter",
                    fs.diameter,
                    "only with a [fluid] section or [filaments.interactions]",
                ));
            }
            return Ok(());
        };
        match fs.diameter {
            Some(d) => positive("filaments.diameter", d)?,
            None => {
                return Err(SceneError::Missing(
                    "filaments.diameter is required with a [fluid] section (finite and > 0)".into(),
                ))
            }
        }
        let dx = fluid.size[0] / fluid.cells[0] as f64;
        let h_all: Vec<f64> = fluid
            .size
            .iter()
            .zip(fluid.cells)
            .map(|(l, n)| l / n as f64)
            .collect();
        let hmax = h_all.iter().copied().fold(0.0, f64::max);
        within("filaments.ghost_radius", fs.ghost_radius, 0.25, 2.0)?;
        if fs.thickness == Thickness::Grid && fs.thickness_constants.is_some() {
            return Err(invalid(
                "filaments.thickness_constants",
                fs.thickness_constants,
                "apply to thickness = \"nominal\" only: the grid rule has no constants",
            ));
        }
        if fs.thickness == Thickness::Nominal {
            if !self.coupling.is_implicit() {
                return Err(invalid(
                    "filaments.thickness",
                    fs.thickness,
                    "\"nominal\" needs implicit coupling ([coupling] scheme = \"implicit\"): the \
                     explicit forcing's slip is a Δt-dependent penalty of its own",
                ));
            }
            if let Some(c) = fs.thickness_constants {
                for (k, (v, hi)) in c.iter().zip([8.0, 8.0, 100.0]).enumerate() {
                    within(&format!("filaments.thickness_constants[{k}]"), *v, 0.0, hi)?;
                }
            }
            let tolerance = crate::thickness::DIAMETER_TOLERANCE * dx;
            let cubic = h_all.iter().all(|h| (h - dx).abs() <= tolerance);
            if !cubic {
                return Err(invalid(
                    "fluid.cells",
                    fluid.cells,
                    format!(
                        "must give cubic cells (Δx = Δy = Δz; here {h_all:?}) for the nominal \
                         thickness rule, which is calibrated on them"
                    ),
                ));
            }
            let d = fs.diameter.unwrap_or(f64::NAN);
            crate::thickness::compliance(
                d,
                dx,
                fluid.reynolds,
                fs.ghost_radius,
                fs.thickness_constants,
            )
            .map_err(|e| SceneError::Missing(e.to_string()))?;
        }
        let r = fs.ghost_radius * dx;
        // The filament and its kernel support must fit in the periodic box, or it meets its image.
        for (a, axis) in [(0, "x"), (2, "z")] {
            let need = fs.length + KERNEL_SUPPORT * hmax;
            if fluid.size[a] < need {
                return Err(invalid(
                    format!("fluid.size[{a}]"),
                    fluid.size[a],
                    format!(
                        "must be at least the filament length plus the kernel support \
                         ({} + 3 Δ = {need}) along {axis}: the grid is too small for the markers",
                        fs.length
                    ),
                ));
            }
        }
        let (lx, ly, lz) = (fluid.size[0], fluid.size[1], fluid.size[2]);
        for (k, p) in fs.placement.iter().enumerate() {
            let path = format!("filaments.placement[{k}].start");
            if !(0.0..lx).contains(&p.start[0]) || !(0.0..lz).contains(&p.start[2]) {
                return Err(invalid(
                    path,
                    p.start,
                    format!("x must be in [0, {lx}) and z in [0, {lz}): the start lies outside the domain"),
                ));
            }
            let n = norm(p.direction);
            let end_y = p.start[1] + fs.length * p.direction[1] / n;
            for (what, y) in [("start", p.start[1]), ("end", end_y)] {
                if y < r || y > ly - r {
                    return Err(invalid(
                        format!("filaments.placement[{k}]"),
                        p.start,
                        format!(
                            "its {what} is at y = {y}; every node and its ghosts must lie \
                             between the walls, y in [{r}, {}]",
                            ly - r
                        ),
                    ));
                }
            }
        }
        // Two filaments placed closer than d (their axes, periodic images in x and z
        // included) would start inside each other.
        if let Some(d) = fs.diameter {
            let axis = |p: &Placement| {
                let n = norm(p.direction);
                let end = [0, 1, 2].map(|a| p.start[a] + fs.length * p.direction[a] / n);
                (p.start, end)
            };
            for (i, p) in fs.placement.iter().enumerate() {
                for (j, q) in fs.placement.iter().enumerate().skip(i + 1) {
                    let (a0, a1) = axis(p);
                    let (b0, b1) = axis(q);
                    let gap = [-lx, 0.0, lx]
                        .iter()
                        .flat_map(|sx| [-lz, 0.0, lz].map(|sz| [*sx, 0.0, sz]))
                        .map(|s| {
                            let shift = |v: [f64; 3]| [v[0] + s[0], v[1], v[2] + s[2]];
                            segment_distance(a0, a1, shift(b0), shift(b1))
                        })
                        .fold(f64::INFINITY, f64::min);
                    if gap < d {
                        return Err(invalid(
                            format!("filaments.placement[{j}]"),
                            q.start,
                            format!(
                                "its axis comes within {gap:.4} of filaments.placement[{i}]'s, \
                                 less than the diameter d = {d}: the filaments would overlap"
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Number of markers the fluid sees (node plus four ghosts per node), 0 without a fluid.
    /// Filaments of the scene (see [`FilamentScene::count`]).
    pub fn filament_count(&self) -> usize {
        self.filaments
            .as_ref()
            .map_or(0, |f| f.count(self.fluid.as_ref().map(|f| f.size)))
    }

    /// The velocity scale of the scene, against which the coupling's slip is measured: the
    /// wall speed |γ̇| Ly/2 plus the frame's speed, or the filaments' initial speed; 1 when the
    /// scene sets none (a fluid at rest with filaments under gravity).
    pub fn velocity_scale(&self) -> f64 {
        let mut v = 0.0f64;
        if let Some(f) = &self.fluid {
            let frame = (f.frame_velocity[0].powi(2) + f.frame_velocity[1].powi(2)).sqrt();
            v = v.max(f.shear_rate.abs() * f.size[1] / 2.0 + frame);
        }
        if let Some(f) = &self.filaments {
            v = v.max(norm(f.initial_velocity));
        }
        if v > 0.0 {
            v
        } else {
            1.0
        }
    }

    pub fn marker_count(&self) -> usize {
        match (&self.fluid, &self.filaments) {
            (Some(_), Some(f)) => self.filament_count() * f.nodes * MARKERS_PER_NODE,
            _ => 0,
        }
    }
}

/// Node plus four ghost points, as the filament side lays them out.
pub const MARKERS_PER_NODE: usize = 5;

fn fft_friendly(mut n: usize) -> bool {
    for p in [2, 3, 5, 7] {
        while n > 0 && n.is_multiple_of(p) {
            n /= p;
        }
    }
    n == 1
}

/// The least distance between the segments p0–p1 and q0–q1 (the clamped closest points of
/// the two lines; Ericson, Real-Time Collision Detection, §5.1.9).
fn segment_distance(p0: [f64; 3], p1: [f64; 3], q0: [f64; 3], q1: [f64; 3]) -> f64 {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (d1, d2, r) = (sub(p1, p0), sub(q1, q0), sub(p0, q0));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let (c, b) = (dot(d1, r), dot(d1, d2));
    let denom = a * e - b * b;
    let mut s = if denom > 1e-14 * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    let cp = [0, 1, 2].map(|k| p0[k] + d1[k] * s);
    let cq = [0, 1, 2].map(|k| q0[k] + d2[k] * t);
    norm(sub(cp, cq))
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::segment_distance;

    /// The least distance by brute force: both segments sampled at 401 points each.
    fn sampled(p0: [f64; 3], p1: [f64; 3], q0: [f64; 3], q1: [f64; 3]) -> f64 {
        let at = |a: [f64; 3], b: [f64; 3], s: f64| [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * s);
        let mut best = f64::INFINITY;
        for i in 0..=400 {
            for j in 0..=400 {
                let (x, y) = (at(p0, p1, i as f64 / 400.0), at(q0, q1, j as f64 / 400.0));
                let d =
                    ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt();
                best = best.min(d);
            }
        }
        best
    }

    #[test]
    fn the_segment_distance_is_the_least_distance_between_their_points() {
        // Crossing, skew, parallel, collinear apart, end to middle: the sampled minimum is
        // within half a sample spacing of the exact one (and never below it).
        let cases = [
            (
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.5, -1.0, 0.3],
                [0.5, 1.0, 0.3],
            ),
            (
                [0.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.5],
                [1.0, 0.0, 0.7],
            ),
            (
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.2, 0.3, 0.0],
                [1.2, 0.3, 0.0],
            ),
            (
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.5, 0.0, 0.0],
                [2.5, 0.0, 0.0],
            ),
            (
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.3, 2.0, 0.5],
                [0.1, 0.1, 0.5],
            ),
        ];
        for (p0, p1, q0, q1) in cases {
            let exact = segment_distance(p0, p1, q0, q1);
            let brute = sampled(p0, p1, q0, q1);
            assert!(
                exact <= brute + 1e-12 && brute - exact < 5e-3,
                "{p0:?}–{p1:?} and {q0:?}–{q1:?}: {exact} against {brute}"
            );
        }
        assert!(
            (segment_distance(cases[2].0, cases[2].1, cases[2].2, cases[2].3) - 0.3).abs() < 1e-15
        );
        assert!(
            (segment_distance(cases[3].0, cases[3].1, cases[3].2, cases[3].3) - 0.5).abs() < 1e-15
        );
    }
}
