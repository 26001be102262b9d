//! The run's MCAP file: the scene, the versions and the run's settings as metadata records
//! (`scene`, `versions`, `run`), the scene file as the attachment `scene.toml`; per recorded
//! step the filament
//! shapes as `foxglove.SceneUpdate` (a line strip per filament, JSON-encoded, so a run opens in
//! Foxglove's 3D panel) and the diagnostics as JSON (for the Plot panel). Log time is the
//! simulated time in nanoseconds. Chunks are LZ4-compressed (zstd cost 8× more per record here) and closed at every record, so a
//! run that dies leaves a file readable up to its last complete step.

use crate::StepRecord;
use interfaces::ports::Vec3;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

pub const TOPIC_FILAMENTS: &str = "/filaments";
pub const TOPIC_DIAGNOSTICS: &str = "/diagnostics";
pub const TOPIC_MARKERS: &str = "/markers";
/// Every message exchanged between the filaments and the fluid, every iteration (with
/// `record.markers`): what `cosim replay` drives a node with and compares it against.
pub const TOPIC_EXCHANGE: &str = "/exchange";

/// The layout of an `/exchange` message (schema `cosim.Exchange`, encoding `cosim-binary`).
pub const EXCHANGE_LAYOUT: &str = "cosim.Exchange v1, little-endian: u64 step (the step being \
taken; the start step at initialisation), u32 iteration (u32::MAX at initialisation), u32 port \
(0 marker-velocities, 1 marker-forces, 2 markers, 3 nodes), u64 count, then count elements of \
f64 (3 a Vec3, 4 a Marker: position and weight).";

/// The ports of an `/exchange` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exchanged {
    MarkerVelocities = 0,
    MarkerForces = 1,
    Markers = 2,
    Nodes = 3,
}

impl Exchanged {
    pub fn from_code(c: u32) -> Option<Exchanged> {
        [
            Exchanged::MarkerVelocities,
            Exchanged::MarkerForces,
            Exchanged::Markers,
            Exchanged::Nodes,
        ]
        .into_iter()
        .find(|p| *p as u32 == c)
    }
    pub fn name(self) -> &'static str {
        match self {
            Exchanged::MarkerVelocities => interfaces::ports::names::MARKER_VELOCITIES,
            Exchanged::MarkerForces => interfaces::ports::names::MARKER_FORCES,
            Exchanged::Markers => interfaces::ports::names::MARKERS,
            Exchanged::Nodes => interfaces::ports::names::NODES,
        }
    }
    /// Floats per element.
    pub fn width(self) -> usize {
        match self {
            Exchanged::Markers => 4,
            _ => 3,
        }
    }
}

/// The floats of a Vec3 array, as an `/exchange` message carries them.
pub fn vec3_floats(v: &[Vec3]) -> Vec<f64> {
    Vec3::arrays(v).as_flattened().to_vec()
}

/// The floats of a marker array (position and weight of each), as `/exchange` carries them.
pub fn marker_floats(m: &[interfaces::ports::Marker]) -> Vec<f64> {
    m.iter()
        .flat_map(|m| [m.position[0], m.position[1], m.position[2], m.weight])
        .collect()
}

/// Bytes of one `/exchange` message of `count` elements of `width` floats.
pub fn exchange_bytes(count: usize, width: usize) -> u64 {
    (24 + count * width * 8) as u64
}

/// Every step's coupling iterations (JSON: step, iterations, residual, absolute, residuals,
/// columns, converged), at the step's end time.
pub const TOPIC_COUPLING: &str = "/coupling";
/// A node's snapshot of its fields ([`interfaces::snapshot`]: the bytes of the file it wrote),
/// `record.fields_every` steps apart.
pub const TOPIC_SNAPSHOT: &str = "/snapshot";

/// The filaments as one Foxglove `SceneUpdate` (JSON): an entity "filaments" with a line strip
/// of its nodes for each filament. Serialised from borrowed slices, with no tree of values
/// built first (the nodes are most of a record's bytes); keys in alphabetical order.
fn scene_update(nodes: &[Vec3], per_filament: usize, time: f64) -> Vec<u8> {
    use serde::ser::{Serialize, Serializer};
    type None0 = [(); 0];
    #[derive(serde::Serialize)]
    struct Stamp {
        nsec: u64,
        sec: u64,
    }
    #[derive(serde::Serialize)]
    struct Xyz<T> {
        x: T,
        y: T,
        z: T,
    }
    #[derive(serde::Serialize)]
    struct Rgba {
        a: f64,
        b: f64,
        g: f64,
        r: f64,
    }
    #[derive(serde::Serialize)]
    struct Orientation {
        w: u8,
        x: u8,
        y: u8,
        z: u8,
    }
    #[derive(serde::Serialize)]
    struct Pose {
        orientation: Orientation,
        position: Xyz<u8>,
    }
    struct Points<'a>(&'a [Vec3]);
    impl Serialize for Points<'_> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(self.0.iter().map(|p| Xyz {
                x: p.v[0],
                y: p.v[1],
                z: p.v[2],
            }))
        }
    }
    #[derive(serde::Serialize)]
    struct Line<'a> {
        color: Rgba,
        colors: None0,
        indices: None0,
        points: Points<'a>,
        pose: Pose,
        scale_invariant: bool,
        thickness: f64,
        #[serde(rename = "type")]
        kind: u8,
    }
    struct Lines<'a>(&'a [Vec3], usize);
    impl Serialize for Lines<'_> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(self.0.chunks(self.1).map(|f| Line {
                color: Rgba {
                    a: 1.0,
                    b: 0.9,
                    g: 0.4,
                    r: 0.1,
                },
                colors: [],
                indices: [],
                points: Points(f),
                pose: Pose {
                    orientation: Orientation {
                        w: 1,
                        x: 0,
                        y: 0,
                        z: 0,
                    },
                    position: Xyz { x: 0, y: 0, z: 0 },
                },
                scale_invariant: false,
                thickness: 0.02,
                kind: 0,
            }))
        }
    }
    #[derive(serde::Serialize)]
    struct Entity<'a> {
        arrows: None0,
        cubes: None0,
        cylinders: None0,
        frame_id: &'static str,
        frame_locked: bool,
        id: &'static str,
        lifetime: Stamp,
        lines: Lines<'a>,
        metadata: None0,
        models: None0,
        spheres: None0,
        texts: None0,
        timestamp: Stamp,
        triangles: None0,
    }
    let sec = time.floor();
    let entity = Entity {
        arrows: [],
        cubes: [],
        cylinders: [],
        frame_id: "world",
        frame_locked: false,
        id: "filaments",
        lifetime: Stamp { nsec: 0, sec: 0 },
        lines: Lines(nodes, per_filament),
        metadata: [],
        models: [],
        spheres: [],
        texts: [],
        timestamp: Stamp {
            nsec: ((time - sec) * 1e9) as u64,
            sec: sec as u64,
        },
        triangles: [],
    };
    #[derive(serde::Serialize)]
    struct SceneUpdate<'a> {
        deletions: None0,
        entities: [Entity<'a>; 1],
    }
    let mut out = Vec::with_capacity(nodes.len() * 80 + 1024);
    let update = SceneUpdate {
        deletions: [],
        entities: [entity],
    };
    serde_json::to_writer(&mut out, &update).expect("json");
    out
}

/// The layout of a `/markers` message (schema `cosim.Markers`, encoding `cosim-binary`).
pub const MARKERS_LAYOUT: &str = "cosim.Markers v1, little-endian: u64 step, u64 count M, then \
M records of 13 f64: position x y z, weight w, velocity u v w (interpolated at this step's \
markers), force fx fy fz (of the step just taken, acting at the previous record's markers), \
and 3 f64 reserved (0).";

pub struct Recorder {
    writer: Writer<BufWriter<File>>,
    filaments: u16,
    diagnostics: u16,
    markers: u16,
    coupling: u16,
    exchange: u16,
    snapshot: u16,
    sequence: u32,
    nodes_per_filament: usize,
    pub records: u64,
}

/// The versions of cosim and of the crates that shape its results or its files, as built.
pub fn versions() -> BTreeMap<String, String> {
    let mut v = BTreeMap::from([
        ("cosim".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        (
            "git_commit".to_string(),
            env!("COSIM_GIT_COMMIT").to_string(),
        ),
    ]);
    for pair in env!("COSIM_CRATE_VERSIONS")
        .split(',')
        .filter(|p| !p.is_empty())
    {
        if let Some((name, version)) = pair.split_once('=') {
            v.insert(name.to_string(), version.to_string());
        }
    }
    v
}

fn json_object_schema(title: &str) -> Vec<u8> {
    format!(r#"{{"title":"{title}","type":"object"}}"#).into_bytes()
}

impl Recorder {
    /// A new record at `path` of the scene `scene_toml`, with the run's settings `run` (scene
    /// hash, commit, machine, threads, pins, ...) as the metadata record `run`.
    pub fn create(
        path: &Path,
        scene_toml: &str,
        nodes_per_filament: usize,
        run: &BTreeMap<String, String>,
    ) -> Result<Recorder, mcap::McapError> {
        let file = BufWriter::new(File::create(path)?);
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Lz4))
            .profile("cosim")
            .create(file)?;
        let scene_schema = writer.add_schema(
            "foxglove.SceneUpdate",
            "jsonschema",
            &json_object_schema("foxglove.SceneUpdate"),
        )?;
        let diag_schema = writer.add_schema(
            "cosim.Diagnostics",
            "jsonschema",
            &json_object_schema("cosim.Diagnostics"),
        )?;
        let none = BTreeMap::new();
        let filaments = writer.add_channel(scene_schema, TOPIC_FILAMENTS, "json", &none)?;
        let diagnostics = writer.add_channel(diag_schema, TOPIC_DIAGNOSTICS, "json", &none)?;
        let marker_schema =
            writer.add_schema("cosim.Markers", "cosim-layout", MARKERS_LAYOUT.as_bytes())?;
        let markers = writer.add_channel(marker_schema, TOPIC_MARKERS, "cosim-binary", &none)?;
        let coupling_schema = writer.add_schema(
            "cosim.Coupling",
            "jsonschema",
            &json_object_schema("cosim.Coupling"),
        )?;
        let coupling = writer.add_channel(coupling_schema, TOPIC_COUPLING, "json", &none)?;
        let exchange_schema =
            writer.add_schema("cosim.Exchange", "cosim-layout", EXCHANGE_LAYOUT.as_bytes())?;
        let exchange =
            writer.add_channel(exchange_schema, TOPIC_EXCHANGE, "cosim-binary", &none)?;
        let snapshot_schema = writer.add_schema(
            "cosim.Snapshot",
            "cosim-layout",
            b"interfaces::snapshot: COSIMSNP, format u32, header length u32, JSON header, f64 LE arrays",
        )?;
        let snapshot =
            writer.add_channel(snapshot_schema, TOPIC_SNAPSHOT, "cosim-snapshot", &none)?;
        writer.write_metadata(&Metadata {
            name: "scene".into(),
            metadata: BTreeMap::from([("toml".into(), scene_toml.into())]),
        })?;
        writer.write_metadata(&Metadata {
            name: "versions".into(),
            metadata: versions(),
        })?;
        writer.write_metadata(&Metadata {
            name: "run".into(),
            metadata: run.clone(),
        })?;
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "scene.toml".into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(scene_toml.as_bytes()),
        })?;
        writer.flush()?;
        Ok(Recorder {
            writer,
            filaments,
            diagnostics,
            markers,
            coupling,
            exchange,
            snapshot,
            sequence: 0,
            nodes_per_filament,
            records: 0,
        })
    }

    fn write(&mut self, channel: u16, time: f64, data: &[u8]) -> Result<(), mcap::McapError> {
        let t = (time * 1e9).round() as u64;
        self.sequence += 1;
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: t,
                publish_time: t,
            },
            data,
        )
    }

    /// Record the state after `record` (time t + Δt): the diagnostics, and the shapes when
    /// `shapes` (`scene::Record::shapes_at`); then close the chunk.
    pub fn record(
        &mut self,
        record: &StepRecord,
        time: f64,
        nodes: &[Vec3],
        shapes: bool,
        wall: &serde_json::Value,
    ) -> Result<(), mcap::McapError> {
        if shapes && self.nodes_per_filament > 0 {
            let data = scene_update(nodes, self.nodes_per_filament, time);
            self.write(self.filaments, time, &data)?;
        }
        let map = |v: &[(String, f64)]| -> serde_json::Map<String, serde_json::Value> {
            v.iter()
                .map(|(k, x)| (k.clone(), serde_json::json!(x)))
                .collect()
        };
        let timings: serde_json::Map<String, serde_json::Value> = record
            .timings
            .iter()
            .map(|(n, t)| {
                let v = serde_json::json!({
                    "wait_s": t.wait, "compute_s": t.compute, "transfer_s": t.publish,
                    "compute_cpu_s": t.compute_cpu, "transfer_cpu_s": t.publish_cpu,
                });
                (n.clone(), v)
            })
            .collect();
        let diag = serde_json::json!({
            "step": record.step + 1, "time": time,
            "fluid": map(&record.fluid), "filaments": map(&record.filaments),
            "timings": timings, "coordinator": wall
        });
        let data = serde_json::to_vec(&diag).expect("json");
        self.write(self.diagnostics, time, &data)?;
        self.writer.flush()?;
        self.records += 1;
        Ok(())
    }

    /// Record the marker arrays in the compact layout [`MARKERS_LAYOUT`].
    pub fn record_markers(
        &mut self,
        time: f64,
        step: u64,
        markers: &[interfaces::ports::Marker],
        velocities: &[Vec3],
        forces: &[Vec3],
    ) -> Result<(), mcap::McapError> {
        let m = markers.len();
        let mut data = Vec::with_capacity(16 + m * 13 * 8);
        data.extend_from_slice(&step.to_le_bytes());
        data.extend_from_slice(&(m as u64).to_le_bytes());
        let zero = Vec3::default();
        for k in 0..m {
            let (mk, u, f) = (
                markers[k],
                velocities.get(k).unwrap_or(&zero),
                forces.get(k).unwrap_or(&zero),
            );
            let p = mk.position;
            let values = [
                p[0], p[1], p[2], mk.weight, u.v[0], u.v[1], u.v[2], f.v[0], f.v[1], f.v[2], 0.0,
                0.0, 0.0,
            ];
            for v in values {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        self.write(self.markers, time, &data)?;
        self.writer.flush()
    }

    /// Record one message exchanged (the layout [`EXCHANGE_LAYOUT`]): `values` are the
    /// elements' floats, `iteration` None at initialisation.
    pub fn record_exchange(
        &mut self,
        time: f64,
        step: u64,
        iteration: Option<u32>,
        port: Exchanged,
        values: &[f64],
    ) -> Result<(), mcap::McapError> {
        let count = values.len() / port.width();
        let mut data = Vec::with_capacity(exchange_bytes(count, port.width()) as usize);
        data.extend_from_slice(&step.to_le_bytes());
        data.extend_from_slice(&iteration.unwrap_or(u32::MAX).to_le_bytes());
        data.extend_from_slice(&(port as u32).to_le_bytes());
        data.extend_from_slice(&(count as u64).to_le_bytes());
        for v in values {
            data.extend_from_slice(&v.to_le_bytes());
        }
        self.write(self.exchange, time, &data)
    }

    /// Record one step's coupling (every step; the chunk is closed with the next record).
    pub fn record_coupling(
        &mut self,
        time: f64,
        step: u64,
        c: &crate::coupling::CouplingStep,
    ) -> Result<(), mcap::McapError> {
        let mut v = serde_json::to_value(c).expect("json");
        v["step"] = serde_json::json!(step);
        let data = serde_json::to_vec(&v).expect("json");
        self.write(self.coupling, time, &data)
    }

    /// Record a node's snapshot (its file's bytes) at `time`.
    pub fn record_snapshot(&mut self, time: f64, bytes: &[u8]) -> Result<(), mcap::McapError> {
        self.write(self.snapshot, time, bytes)?;
        self.writer.flush()
    }

    pub fn finish(mut self) -> Result<(), mcap::McapError> {
        self.writer.finish()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SceneUpdate as a tree of JSON values, the way Foxglove's schema spells it.
    fn scene_update_as_values(nodes: &[Vec3], per_filament: usize, time: f64) -> Vec<u8> {
        let sec = time.floor();
        let lines: Vec<serde_json::Value> = nodes
            .chunks(per_filament)
            .map(|f| {
                let points: Vec<_> = f
                    .iter()
                    .map(|p| serde_json::json!({"x": p.v[0], "y": p.v[1], "z": p.v[2]}))
                    .collect();
                serde_json::json!({
                    "type": 0,
                    "pose": {"position": {"x": 0, "y": 0, "z": 0},
                             "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                    "thickness": 0.02, "scale_invariant": false, "points": points,
                    "color": {"r": 0.1, "g": 0.4, "b": 0.9, "a": 1.0},
                    "colors": [], "indices": []
                })
            })
            .collect();
        serde_json::to_vec(&serde_json::json!({
            "deletions": [],
            "entities": [{
                "timestamp": {"sec": sec as u64, "nsec": ((time - sec) * 1e9) as u64},
                "frame_id": "world", "id": "filaments",
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": lines,
                "triangles": [], "texts": [], "models": []
            }]
        }))
        .unwrap()
    }

    #[test]
    fn the_streamed_scene_update_has_the_bytes_of_the_value_tree() {
        // Three filaments of four nodes, coordinates of every kind JSON writes differently.
        let nodes: Vec<Vec3> = (0..12)
            .map(|k| Vec3 {
                v: [
                    k as f64 / 7.0,
                    -1e-300 * k as f64,
                    if k == 5 { f64::NAN } else { 3.0 + k as f64 },
                ],
            })
            .collect();
        for time in [0.0, 2.75, 1234.000125] {
            let streamed = scene_update(&nodes, 4, time);
            assert_eq!(
                String::from_utf8(streamed).unwrap(),
                String::from_utf8(scene_update_as_values(&nodes, 4, time)).unwrap()
            );
        }
        let v: serde_json::Value = serde_json::from_slice(&scene_update(&nodes, 4, 1.5)).unwrap();
        let lines = v["entities"][0]["lines"].as_array().unwrap();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[1]["points"][0]["x"].as_f64(), Some(4.0 / 7.0));
        assert!(
            lines[1]["points"][1]["z"].is_null(),
            "NaN is written as null"
        );
    }
}
