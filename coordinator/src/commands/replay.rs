//! `cosim replay RUN.mcap --node filaments [--implementation MODEL] [--csv FILE]`: take one
//! node through the run again, alone, driven by the inputs the record holds for it (every
//! marker-velocities message the fluid sent, every iteration: a run recorded with
//! `[record] markers = true`), and compare each of its outputs (marker forces, markers, nodes)
//! and each convergence measure with the record, bit for bit. With the model that made the
//! record the outputs are identical (exit status 0); otherwise the first step, iteration, port
//! and element that differ are named (exit status 1), and the divergence over time is printed
//! (and written to the CSV): the largest node displacement and the relative difference of the
//! marker forces at each step, open loop (the inputs stay the recorded ones).
//!
//! Another model than the record's (`--implementation`) is taken one iteration a step, its
//! warm start, from the velocities that began each recorded step, and compared with the
//! record's committed iteration: the recorded flow cannot answer its forces, so coupling
//! iterations would have nothing to converge to.

use crate::record::{
    marker_floats, vec3_floats as flat, Exchanged, TOPIC_COUPLING, TOPIC_EXCHANGE,
};
use filament_node::component::FilamentComponent;
use interfaces::lifecycle::{Io, Lifecycled, PortSlice, PortSliceMut};
use interfaces::ports::{names, Marker, Vec3};
use interfaces::scene::{Implementation, Scene};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    pub file: PathBuf,
    /// The node to replay (only the filaments' can be, for now).
    #[arg(long, default_value = "filaments")]
    pub node: String,
    /// Replay with this model instead of the one the record's scene names.
    #[arg(long, value_enum)]
    pub implementation: Option<Implementation>,
    /// Write the divergence per step (step, time, largest node displacement, relative marker
    /// force difference) to this CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    NotMcap(#[from] super::inspect::NotMcap),
    /// The record cannot be replayed (and why).
    #[error("{0}")]
    Record(String),
    #[error("--node {0}: only the filaments' node can be replayed (replaying the fluid, whose inputs the record holds too, is not implemented)")]
    Node(String),
    #[error("the replayed node: {0}")]
    Component(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing the output: {0}")]
    Output(#[from] std::io::Error),
    /// The replay ran and its outputs are not the record's.
    #[error("the outputs differ from the record: {0}")]
    Differs(String),
}

impl super::CommandError for ReplayError {
    fn exit_code(&self) -> u8 {
        match self {
            ReplayError::Differs(_) | ReplayError::Component(_) => super::exit::FAILED,
            ReplayError::Io { .. } | ReplayError::Output(_) => super::exit::ENVIRONMENT,
            _ => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, ReplayError::Output(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// Key of an exchanged message: (step, iteration or None at initialisation, port).
type Key = (u64, Option<u32>, u32);

struct Recorded {
    scene: Scene,
    /// Every exchanged message's floats.
    exchange: HashMap<Key, Vec<f64>>,
    /// Per step in order: the step, its iterations and the measure after each.
    steps: Vec<(u64, u32, Vec<f64>)>,
    start: Option<u64>,
}

fn read(path: &Path) -> Result<Recorded, ReplayError> {
    let bytes = std::fs::read(path).map_err(|source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |why: String| ReplayError::Record(format!("{}: {why}", path.display()));
    let mut scene = None;
    for record in mcap::read::LinearReader::new(&bytes).map_err(|e| bad(e.to_string()))? {
        let Ok(record) = record else { break };
        if let mcap::records::Record::Metadata(m) = record {
            if m.name == "scene" {
                if let Some(t) = m.metadata.get("toml") {
                    scene = Some(Scene::from_toml(t).map_err(|e| bad(e.to_string()))?);
                }
            }
        }
    }
    let scene = scene.ok_or_else(|| bad("no scene recorded".into()))?;
    let mut out = Recorded {
        scene,
        exchange: HashMap::new(),
        steps: vec![],
        start: None,
    };
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| bad(e.to_string()))?;
    for m in stream {
        // A record cut short (its run died) replays up to its last complete message.
        let Ok(m) = m else { break };
        if m.channel.topic == TOPIC_EXCHANGE {
            let d = &m.data;
            if d.len() < 24 {
                return Err(bad("an /exchange message shorter than its header".into()));
            }
            let u64_at = |k: usize| u64::from_le_bytes(d[k..k + 8].try_into().expect("8"));
            let u32_at = |k: usize| u32::from_le_bytes(d[k..k + 4].try_into().expect("4"));
            let (step, iteration, port, count) = (u64_at(0), u32_at(8), u32_at(12), u64_at(16));
            let port = Exchanged::from_code(port)
                .ok_or_else(|| bad(format!("an /exchange message of port {port}")))?;
            let floats = count as usize * port.width();
            if d.len() != 24 + 8 * floats {
                return Err(bad(format!(
                    "an /exchange message of {} bytes for {count} elements",
                    d.len()
                )));
            }
            let values = d[24..]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
                .collect();
            let iteration = (iteration != u32::MAX).then_some(iteration);
            if iteration.is_none() {
                out.start = Some(step);
            }
            out.exchange.insert((step, iteration, port as u32), values);
        } else if m.channel.topic == TOPIC_COUPLING {
            let v: serde_json::Value =
                serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
            // Recorded after step n with "step": n + 1.
            let step = v["step"].as_u64().unwrap_or(0).saturating_sub(1);
            let iterations = v["iterations"].as_u64().unwrap_or(1) as u32;
            let residuals = v["residuals"]
                .as_array()
                .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default();
            out.steps.push((step, iterations, residuals));
        }
    }
    Ok(out)
}

/// The first element where `got` and `want` differ in their bits.
fn first_difference(got: &[f64], want: &[f64]) -> Option<usize> {
    if got.len() != want.len() {
        return Some(got.len().min(want.len()));
    }
    got.iter()
        .zip(want)
        .position(|(a, b)| a.to_bits() != b.to_bits())
}

fn vec3s(values: &[f64]) -> Vec<Vec3> {
    values
        .chunks_exact(3)
        .map(|c| Vec3 {
            v: [c[0], c[1], c[2]],
        })
        .collect()
}

/// Divergence of one step's outputs from the record: the largest node displacement and the
/// rms marker force difference over the rms recorded force.
fn divergence(nodes: &[f64], want_nodes: &[f64], forces: &[f64], want_forces: &[f64]) -> [f64; 2] {
    let moved = nodes
        .chunks_exact(3)
        .zip(want_nodes.chunks_exact(3))
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    let diff: f64 = forces
        .iter()
        .zip(want_forces)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    let size: f64 = want_forces.iter().map(|b| b * b).sum();
    [moved, (diff / size.max(f64::MIN_POSITIVE)).sqrt()]
}

pub fn replay(a: &ReplayArgs, out: &mut dyn Write) -> Result<(), ReplayError> {
    super::inspect::require_mcap(&a.file)?;
    if a.node != "filaments" {
        return Err(ReplayError::Node(a.node.clone()));
    }
    let rec = read(&a.file)?;
    let scene = &rec.scene;
    let fs = scene
        .filaments
        .as_ref()
        .ok_or_else(|| ReplayError::Record("the recorded scene has no filaments".into()))?;
    let start = rec.start.ok_or_else(|| {
        ReplayError::Record(format!(
            "{} holds no exchanged messages: record the run with [record] markers = true \
             (every marker velocity, force and position of every iteration; `cosim check` \
             states the size)",
            a.file.display()
        ))
    })?;
    if start != 0 {
        return Err(ReplayError::Record(format!(
            "the record starts at step {start} (a restart): replay needs the run from step 0"
        )));
    }
    // A record of an external program replays only as another model, open loop.
    if let (Some(c), None) = (&fs.command, a.implementation) {
        return Err(ReplayError::Record(format!(
            "the record's filaments are an external program ({}): replay runs the built-in \
             models, so give --implementation flexible|rigid to compare one with it",
            c.join(" ")
        )));
    }
    let model = a.implementation.unwrap_or(fs.implementation);
    let open_loop = model != fs.implementation || fs.command.is_some();
    let component = FilamentComponent::with_model(scene, model)
        .map_err(|e| ReplayError::Component(e.to_string()))?;
    let mut c = Lifecycled::new(component);
    let dt = scene.run.dt;
    let implicit = scene.coupling.is_implicit();
    let m = scene.marker_count();
    let n = fs.nodes * scene.filament_count();
    let mut nodes = vec![Vec3::default(); n];
    let mut markers = vec![Marker::default(); m];
    let mut forces = vec![Vec3::default(); m];
    let component_error = |e: interfaces::LifecycleError| ReplayError::Component(e.to_string());
    let missing = |step: u64, k: Option<u32>, port: Exchanged| {
        ReplayError::Record(format!(
            "no recorded {} for step {step}{}",
            port.name(),
            k.map_or(" (initialisation)".into(), |k| format!(", iteration {k}"))
        ))
    };
    let get = |step: u64, k: Option<u32>, port: Exchanged| {
        rec.exchange
            .get(&(step, k, port as u32))
            .ok_or_else(|| missing(step, k, port))
    };
    writeln!(
        out,
        "replaying the filaments of {} ({} steps recorded) with the {} model",
        a.file.display(),
        rec.steps.len(),
        model.name()
    )?;
    let mut first: Option<String> = None;
    let mut note = |what: String| {
        first.get_or_insert(what);
    };
    c.enter_initialization_mode().map_err(component_error)?;
    {
        let mut io = Io {
            inputs: vec![],
            outputs: vec![
                (names::NODES, PortSliceMut::Vec3(&mut nodes)),
                (names::MARKERS, PortSliceMut::Marker(&mut markers)),
            ],
        };
        c.exit_initialization_mode(&mut io)
            .map_err(component_error)?;
    }
    for (port, got) in [
        (Exchanged::Nodes, flat(&nodes)),
        (Exchanged::Markers, marker_floats(&markers)),
    ] {
        if let Some(e) = first_difference(&got, get(start, None, port)?) {
            note(format!(
                "at initialisation, {} element {}",
                port.name(),
                e / port.width()
            ));
        }
    }
    let mut velocities = vec3s(get(start, None, Exchanged::MarkerVelocities)?);
    let mut series = vec![];
    for (step, iterations, residuals) in &rec.steps {
        let (step, t) = (*step, *step as f64 * dt);
        let mut last = [0.0; 2];
        let taken = if open_loop { 1 } else { *iterations };
        let committed = iterations.saturating_sub(1);
        for k in 0..taken {
            if k > 0 {
                c.return_to_step_start().map_err(component_error)?;
            } else if implicit && !open_loop {
                c.keep_step_start().map_err(component_error)?;
            }
            // The record this iteration answers to (the committed one, open loop).
            let kr = if open_loop { committed } else { k };
            {
                let mut io = Io {
                    inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&velocities))],
                    outputs: vec![
                        (names::NODES, PortSliceMut::Vec3(&mut nodes)),
                        (names::MARKER_FORCES, PortSliceMut::Vec3(&mut forces)),
                        (names::MARKERS, PortSliceMut::Marker(&mut markers)),
                    ],
                };
                let r = c.do_step(step, t, dt, &mut io).map_err(|e| {
                    ReplayError::Component(format!("step {step}, iteration {k}: {e}"))
                })?;
                if let Some(f) = r.fault {
                    return Err(ReplayError::Component(format!(
                        "step {step}, iteration {k}: {}",
                        f.message
                    )));
                }
            }
            let (got_nodes, got_forces) = (flat(&nodes), flat(&forces));
            let (want_nodes, want_forces) = (
                get(step, Some(kr), Exchanged::Nodes)?,
                get(step, Some(kr), Exchanged::MarkerForces)?,
            );
            for (port, got, want) in [
                (Exchanged::MarkerForces, &got_forces, want_forces),
                (
                    Exchanged::Markers,
                    &marker_floats(&markers),
                    get(step, Some(kr), Exchanged::Markers)?,
                ),
                (Exchanged::Nodes, &got_nodes, want_nodes),
            ] {
                if let Some(e) = first_difference(got, want) {
                    let w = port.width();
                    let (i, c0) = (e / w, (e / w) * w);
                    note(format!(
                        "at step {step}, iteration {kr}: {} element {i} is {:?}, recorded {:?}",
                        port.name(),
                        got.get(c0..c0 + w).unwrap_or(&[]),
                        want.get(c0..c0 + w).unwrap_or(&[])
                    ));
                }
            }
            last = divergence(&got_nodes, want_nodes, &got_forces, want_forces);
            velocities = vec3s(get(step, Some(kr), Exchanged::MarkerVelocities)?);
            if implicit && !open_loop {
                let io = Io {
                    inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&velocities))],
                    outputs: vec![],
                };
                let conv = c.converge(&io).map_err(component_error)?;
                if let Some(want) = residuals.get(k as usize) {
                    if conv.residual.to_bits() != want.to_bits() {
                        note(format!(
                            "at step {step}, iteration {k}: the convergence measure is {}, \
                             recorded {want}",
                            conv.residual
                        ));
                    }
                }
            }
        }
        series.push((step, t + dt, last));
    }
    if let Some(path) = &a.csv {
        let mut text = String::from("step,time,max_node_displacement,force_difference\n");
        for (s, t, [d, f]) in &series {
            text.push_str(&format!("{s},{t},{d:e},{f:e}\n"));
        }
        std::fs::write(path, text).map_err(|source| ReplayError::Io {
            path: path.clone(),
            source,
        })?;
    }
    let marks = series.len().div_ceil(10).max(1);
    if first.is_some() {
        writeln!(
            out,
            "{:>8} {:>10} {:>24} {:>24}",
            "step", "time", "largest node offset", "marker force difference"
        )?;
        for (k, (s, t, [d, f])) in series.iter().enumerate() {
            if k % marks == 0 || k + 1 == series.len() {
                writeln!(out, "{s:>8} {t:>10.4} {d:>24.3e} {f:>24.3e}")?;
            }
        }
    }
    match first {
        Some(what) => Err(ReplayError::Differs(what)),
        None => {
            writeln!(
                out,
                "identical: every output of {} steps (their iterations, the markers, forces, \
                 nodes and convergence measures) equals the record to the bit",
                series.len()
            )?;
            Ok(())
        }
    }
}
