//! `cosim check SCENE`: validate the scene and print the plan (models, grid, markers, steps,
//! output size, memory), refusing a scene that cannot fit in this machine's memory.

use super::{load, OutputError, SceneError};
use interfaces::scene::Scene;
use std::io::Write;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("{path}: {source}")]
    TooLarge {
        path: std::path::PathBuf,
        source: MemoryError,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for CheckError {
    fn exit_code(&self) -> u8 {
        match self {
            CheckError::Output(_) => super::exit::ENVIRONMENT,
            _ => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, CheckError::Output(o) if o.is_closed_pipe())
    }
}

impl From<std::io::Error> for CheckError {
    fn from(e: std::io::Error) -> CheckError {
        CheckError::Output(OutputError(e))
    }
}

/// Validate `path` and print its plan to `out`, the verdict on the first line ("valid", or
/// "refused: " and why). A refusal is returned whatever became of the output (a closed pipe
/// after the first line does not make it a success).
pub fn check(path: &Path, out: &mut dyn Write) -> Result<Scene, CheckError> {
    let s = load(path)?;
    let a = available(Path::new("."));
    let verdict = fits_in(&s, a);
    let first = match &verdict {
        Ok(()) => "valid".to_string(),
        Err(e) => format!("refused: {e}"),
    };
    let printed = plan(&s, path, &first, a, out);
    verdict.map_err(|source| CheckError::TooLarge {
        path: path.to_path_buf(),
        source,
    })?;
    printed?;
    Ok(s)
}

/// The plan of the scene `s` (read from `path`) after the verdict line.
fn plan(
    s: &Scene,
    path: &Path,
    verdict: &str,
    a: Available,
    out: &mut dyn Write,
) -> std::io::Result<()> {
    writeln!(out, "scene {} ({}): {verdict}", s.run.name, path.display())?;
    writeln!(
        out,
        "  steps {} of Δt = {} (t = 0 .. {})",
        s.run.steps,
        s.run.dt,
        s.run.steps as f64 * s.run.dt
    )?;
    if let Some(f) = &s.fluid {
        let cells: usize = f.cells.iter().product();
        writeln!(
            out,
            "  fluid: Navier–Stokes, {} × {} × {} cells ({cells}) on {:?}, Re = {}, γ̇ = {}",
            f.cells[0], f.cells[1], f.cells[2], f.size, f.reynolds, f.shear_rate
        )?;
        if let Some(r) = (f.ranks > 1)
            .then(|| fluid_node::memory::rank_estimate(s))
            .flatten()
        {
            let list = |v: &[usize]| {
                v.iter()
                    .map(|n| n.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let launcher = f
                .launcher
                .command(f.ranks, &f.launcher_args, "fluid-node")
                .join(" ");
            writeln!(
                out,
                "  fluid ranks: {} ({launcher}): z-slabs of {} planes, x-wavenumbers {} in the \
                 solves; rank 0 holds ≈ {:.1} MB, and {:.1} MB more while it gathers and writes a \
                 checkpoint; every record is the serial run's",
                f.ranks,
                list(&r.planes),
                list(&r.wavenumbers),
                r.per_rank.total() as f64 / 1e6,
                r.gathered_state as f64 / 1e6
            )?;
            if let Err(why) = crate::spawn::Program::for_node(s, path, "fluid").check() {
                writeln!(
                    out,
                    "  warning: {why}: cosim run cannot start the ranks (--transport \
                     in-process runs them as threads)"
                )?;
            }
        }
    }
    if let Some(f) = &s.filaments {
        writeln!(
            out,
            "  filaments: {} × {} nodes, {:?}, L = {}, B = {}, ends {:?}",
            s.filament_count(),
            f.nodes,
            f.model,
            f.length,
            f.bending,
            f.ends
        )?;
    }
    writeln!(out, "  markers: {}", s.marker_count())?;
    writeln!(out, "  models:")?;
    for line in crate::models::summary(s) {
        writeln!(out, "    {line}")?;
    }
    if s.filaments.as_ref().is_some_and(|f| f.fmu.is_some()) {
        let dir = path.parent().unwrap_or(Path::new("."));
        if let Ok(line) = fmu_node::component::inspect(s, dir) {
            writeln!(out, "    filaments: {line}")?;
        }
    }
    let (limits, warnings) = crate::limits::describe(s);
    if !limits.is_empty() {
        writeln!(out, "  time step Δt = {}:", s.run.dt)?;
        for line in limits {
            writeln!(out, "    {line}")?;
        }
    }
    for w in warnings {
        writeln!(out, "  warning: {w}")?;
    }
    let records = s.run.steps.div_ceil(s.record.interval);
    let nodes = s.filaments.as_ref().map_or(0, |f| f.nodes) * s.filament_count();
    // JSON of a line-strip point ≈ 60 bytes, diagnostics ≈ 700 bytes, a marker record 104 bytes
    // (13 f64), before compression.
    let markers = if s.record.markers {
        s.marker_count() as u64
    } else {
        0
    };
    let shapes = s
        .record
        .shapes_interval
        .map_or(records, |k| s.run.steps.div_ceil(k));
    let bytes = records * (700 + markers * 104) + shapes * nodes as u64 * 60;
    writeln!(
        out,
        "  records: {records} (every {} steps{}), ≈ {:.1} MB uncompressed",
        s.record.interval,
        s.record.shapes_interval.map_or(String::new(), |k| format!(
            ", the filaments' shapes every {k}: {shapes}"
        )),
        bytes as f64 / 1e6
    )?;
    if let Some((count, each)) = snapshot_bytes(s) {
        let every = s.record.fields_every.unwrap_or(0);
        if count == 0 {
            writeln!(
                out,
                "  snapshots: none (record.fields_every = {every} is beyond the run's {} steps)",
                s.run.steps
            )?;
        } else {
            writeln!(
                out,
                "  snapshots: {count} (every {every} steps), ≈ {:.2} MB each: ≈ {:.1} MB of VTK \
                 files in snapshots/ and as much in run.mcap; {} free in the current folder",
                each as f64 / 1e6,
                (count * each) as f64 / 1e6,
                a.disk.map_or("unknown".to_string(), |d| format!(
                    "{:.1} GB",
                    d as f64 / 1e9
                ))
            )?;
        }
    }
    if s.record.markers && s.marker_count() > 0 {
        use crate::record::exchange_bytes;
        let m = s.marker_count();
        // The implicit coupling takes about two iterations a step (validation), the explicit one.
        let per: u64 = if s.coupling.is_implicit() { 2 } else { 1 };
        let iteration = exchange_bytes(nodes, 3) + exchange_bytes(m, 4) + 2 * exchange_bytes(m, 3);
        writeln!(
            out,
            "  record.markers: also every message exchanged in every coupling iteration (for \
             `cosim replay`): {:.3} MB an iteration, ≈ {:.1} MB uncompressed over {} steps at \
             {per} iteration(s) a step",
            iteration as f64 / 1e6,
            (per * iteration * s.run.steps) as f64 / 1e6,
            s.run.steps
        )?;
    }
    let mb = |b: u64| b as f64 / 1e6;
    writeln!(out, "  memory:")?;
    for (name, e) in estimates(s) {
        writeln!(
            out,
            "    {name}: ≈ {:.1} MB resident ({:.1} MB own, shared samples {:.1} MB published + {:.1} MB read)",
            mb(e.total()),
            mb(e.own),
            mb(e.shm_published),
            mb(e.shm_read)
        )?;
        for p in &e.parts {
            writeln!(out, "      {p}")?;
        }
    }
    let (total, shm) = need(s);
    let show = |b: Option<u64>| b.map_or("unknown".to_string(), |b| format!("{:.1} MB", mb(b)));
    writeln!(
        out,
        "    the run: at most {:.1} MB, of it {:.1} MB of shared segments; available {}, /dev/shm free {}",
        mb(total),
        mb(shm),
        show(a.memory),
        show(a.shm)
    )
}

/// What a node process needs: its own memory (fields, solver scratch, fixed cost), as its
/// crate estimates it, and the shared memory of the ports it publishes and reads: one sample of
/// each is resident (validation/runtime/memory.md), though each port reserves its whole
/// segment on /dev/shm.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeMemory {
    pub own: u64,
    /// Its own estimate, part by part.
    pub parts: Vec<String>,
    pub shm_published: u64,
    pub shm_read: u64,
}

impl NodeMemory {
    /// The node's resident memory once every shared sample it uses has been touched.
    pub fn total(&self) -> u64 {
        self.own + self.shm_published + self.shm_read
    }
}

/// Shared memory of each data port of `scene`: (port, segment bytes, sample bytes), from the
/// port's maximum length (the command, report and description ports, a few kB each, left out).
pub fn port_memory(scene: &Scene) -> Vec<(&'static str, u64, u64)> {
    use interfaces::ipc::{port_bytes, sample_bytes};
    let port = |name, len, element| (name, port_bytes(len, element), sample_bytes(len, element));
    use interfaces::ports::{names, Marker, Vec3};
    let (vec3, marker) = (std::mem::size_of::<Vec3>(), std::mem::size_of::<Marker>());
    let nodes = scene.filaments.as_ref().map_or(0, |f| f.nodes) * scene.filament_count();
    let m = scene.marker_count();
    let mut ports = vec![];
    if scene.filaments.is_some() {
        ports.push(port(names::NODES, nodes, vec3));
    }
    if m > 0 {
        ports.push(port(names::MARKERS, m, marker));
        ports.push(port(names::MARKER_FORCES, m, vec3));
        ports.push(port(names::MARKER_VELOCITIES, m, vec3));
    }
    ports
}

/// Each node's memory for `scene`.
pub fn estimates(scene: &Scene) -> Vec<(&'static str, NodeMemory)> {
    use interfaces::ports::names;
    let ports = port_memory(scene);
    let sum = |which: &[&str]| -> u64 {
        ports
            .iter()
            .filter(|(p, ..)| which.contains(p))
            .map(|(.., sample)| sample)
            .sum()
    };
    let mut out = vec![];
    if let Some(e) = fluid_node::memory::estimate(scene) {
        out.push((
            "fluid",
            NodeMemory {
                own: e.total(),
                parts: e.lines(),
                shm_published: sum(&[names::MARKER_VELOCITIES]),
                shm_read: sum(&[names::MARKERS, names::MARKER_FORCES]),
            },
        ));
    }
    if let Some(e) = filament_node::memory::estimate(scene) {
        out.push((
            "filaments",
            NodeMemory {
                own: e.total(),
                parts: e.lines(),
                shm_published: sum(&[names::NODES, names::MARKERS, names::MARKER_FORCES]),
                shm_read: sum(&[names::MARKER_VELOCITIES]),
            },
        ));
    }
    out
}

/// What this machine has free: available memory (MemAvailable), free space on /dev/shm, and
/// free space where the run's files go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Available {
    pub memory: Option<u64>,
    pub shm: Option<u64>,
    pub disk: Option<u64>,
}

/// Free bytes on the filesystem of `path` (or of its nearest existing ancestor).
fn free_disk(path: &Path) -> Option<u64> {
    let abs = std::path::absolute(path).ok()?;
    let existing = abs.ancestors().find(|p| p.exists())?;
    rustix::fs::statvfs(existing)
        .ok()
        .map(|s| s.f_bavail * s.f_frsize)
}

/// What this machine has free, for a run writing into `out`.
pub fn available(out: &Path) -> Available {
    let memory = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| crate::spawn::kilobytes(&m, "MemAvailable:"));
    let shm = rustix::fs::statvfs("/dev/shm")
        .ok()
        .map(|s| s.f_bavail * s.f_frsize);
    Available {
        memory,
        shm,
        disk: free_disk(out),
    }
}

/// A scene too large for this machine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MemoryError {
    #[error("needs ≈ {need:.2} GB of memory (fluid, filaments and shared memory), but {available:.2} GB is available (MemAvailable); reduce fluid.cells or the filaments")]
    Memory { need: f64, available: f64 },
    #[error("needs ≈ {need:.3} GB of shared memory for its ports, but /dev/shm has {free:.3} GB free; reduce the markers, or enlarge /dev/shm (e.g. docker --shm-size)")]
    SharedMemory { need: f64, free: f64 },
    #[error("its snapshots (record.fields_every = {every}: {count} of ≈ {each:.1} MB, in VTK files and in run.mcap) need ≈ {need:.2} GB of disk, but {free:.2} GB is free where the run writes (its --out; for `cosim check`, the current folder); raise record.fields_every")]
    Disk {
        every: u64,
        count: u64,
        each: f64,
        need: f64,
        free: f64,
    },
}

/// The snapshots of `scene`: how many, and the bytes of one step's (every node's files).
/// The fluid's: ten f64 a cell (velocity, pressure, vorticity, force density); the filaments':
/// eight f64 a node (position, tension, curvature, velocity) and the lines' connectivity; each
/// with a header of about a kilobyte.
pub fn snapshot_bytes(scene: &Scene) -> Option<(u64, u64)> {
    let every = scene.record.fields_every?;
    let count = scene.run.steps / every;
    let cells = scene
        .fluid
        .as_ref()
        .map_or(0, |f| f.cells.iter().product::<usize>()) as u64;
    let nodes = (scene.filaments.as_ref().map_or(0, |f| f.nodes) * scene.filament_count()) as u64;
    let filaments = scene.filament_count() as u64;
    let fluid = if scene.fluid.is_some() {
        cells * 80 + 1024
    } else {
        0
    };
    let lines = if nodes > 0 {
        nodes * 72 + filaments * 16 + 2048
    } else {
        0
    };
    Some((count, fluid + lines))
}

/// The memory the whole run needs at most: every node's own memory, every shared segment once
/// and whole, and the coordinator's fixed cost; and, of it, the shared memory.
pub fn need(scene: &Scene) -> (u64, u64) {
    const COORDINATOR: u64 = 32 << 20;
    let shm: u64 = port_memory(scene)
        .iter()
        .map(|(_, segment, _)| segment)
        .sum();
    let own: u64 = estimates(scene).iter().map(|(_, e)| e.own).sum();
    (own + shm + COORDINATOR, shm)
}

/// Refuse `scene` if it cannot fit in what this machine has available now; `shared`: its
/// nodes talk through shared memory (not so for threads over the in-process transport).
pub fn fits(scene: &Scene, shared: bool, out: &Path) -> Result<(), MemoryError> {
    let a = available(out);
    fits_in(
        scene,
        Available {
            shm: a.shm.filter(|_| shared),
            ..a
        },
    )
}

pub fn fits_in(scene: &Scene, a: Available) -> Result<(), MemoryError> {
    let (total, shm) = need(scene);
    let gb = |b: u64| b as f64 / 1e9;
    if let Some(m) = a.memory.filter(|&m| total > m) {
        return Err(MemoryError::Memory {
            need: gb(total),
            available: gb(m),
        });
    }
    if let Some(s) = a.shm.filter(|&s| shm > s) {
        return Err(MemoryError::SharedMemory {
            need: gb(shm),
            free: gb(s),
        });
    }
    if let (Some((count, each)), Some(free)) = (snapshot_bytes(scene), a.disk) {
        // Each snapshot twice: its VTK file and its copy in run.mcap.
        let need = 2 * count * each;
        if need > free {
            return Err(MemoryError::Disk {
                every: scene.record.fields_every.unwrap_or(0),
                count,
                each: each as f64 / 1e6,
                need: gb(need),
                free: gb(free),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quickstart() -> Scene {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/quickstart.toml"
        ))
        .unwrap();
        Scene::from_toml(&text).unwrap()
    }

    #[test]
    fn a_scene_is_refused_by_memory_or_by_dev_shm_and_the_message_says_which() {
        let s = quickstart();
        let (total, shm) = need(&s);
        // The quickstart's ports: 4 segments, each 11 samples of its slice and header.
        assert_eq!(port_memory(&s).len(), 4);
        assert!(shm > 11 * 85 * 24 && shm < total);
        let plenty = Some(total * 10);
        assert_eq!(
            fits_in(
                &s,
                Available {
                    memory: plenty,
                    shm: plenty,
                    disk: None,
                }
            ),
            Ok(())
        );
        assert_eq!(
            fits_in(
                &s,
                Available {
                    memory: None,
                    shm: None,
                    disk: None,
                }
            ),
            Ok(())
        );
        let e = fits_in(
            &s,
            Available {
                memory: Some(total - 1),
                shm: plenty,
                disk: None,
            },
        )
        .unwrap_err();
        assert!(matches!(e, MemoryError::Memory { .. }), "{e}");
        assert!(e.to_string().contains("MemAvailable"), "{e}");
        let e = fits_in(
            &s,
            Available {
                memory: plenty,
                shm: Some(shm - 1),
                disk: None,
            },
        )
        .unwrap_err();
        assert!(matches!(e, MemoryError::SharedMemory { .. }), "{e}");
        assert!(e.to_string().contains("/dev/shm"), "{e}");
        assert_eq!(
            fits_in(
                &s,
                Available {
                    memory: Some(total),
                    shm: Some(shm),
                    disk: None,
                }
            ),
            Ok(())
        );
    }

    #[test]
    fn snapshots_beyond_the_free_disk_are_refused_and_within_it_are_not() {
        let mut s = quickstart();
        s.record.fields_every = Some(100);
        let (count, each) = snapshot_bytes(&s).unwrap();
        // 400 steps: 4 snapshots; the fluid's 32³ cells of ten f64 dominate one.
        assert_eq!(count, 4);
        assert!(
            each > 32 * 32 * 32 * 80 && each < 32 * 32 * 32 * 81,
            "{each}"
        );
        let free = |disk| Available {
            memory: None,
            shm: None,
            disk: Some(disk),
        };
        // Each twice: the VTK file and its copy in run.mcap.
        assert_eq!(fits_in(&s, free(2 * count * each)), Ok(()));
        let e = fits_in(&s, free(2 * count * each - 1)).unwrap_err();
        assert!(
            matches!(
                e,
                MemoryError::Disk {
                    every: 100,
                    count: 4,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("raise record.fields_every"), "{e}");
        s.record.fields_every = None;
        assert_eq!(snapshot_bytes(&s), None);
        assert_eq!(fits_in(&s, free(0)), Ok(()));
    }

    #[test]
    fn each_node_keeps_one_sample_of_the_ports_it_writes_or_reads() {
        use interfaces::ipc::sample_bytes;
        let s = quickstart();
        let (m, n) = (s.marker_count(), 17);
        let e = estimates(&s);
        let fluid = &e.iter().find(|(n, _)| *n == "fluid").unwrap().1;
        let filaments = &e.iter().find(|(n, _)| *n == "filaments").unwrap().1;
        assert_eq!(fluid.shm_published, sample_bytes(m, 24));
        assert_eq!(fluid.shm_read, sample_bytes(m, 32) + sample_bytes(m, 24));
        assert_eq!(
            filaments.shm_published,
            sample_bytes(n, 24) + sample_bytes(m, 32) + sample_bytes(m, 24)
        );
        assert_eq!(filaments.shm_read, sample_bytes(m, 24));
        assert_eq!(
            fluid.total(),
            fluid.own + fluid.shm_published + fluid.shm_read
        );
    }
}
