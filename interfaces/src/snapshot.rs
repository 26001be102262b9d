//! A node's snapshot: what a Snapshot command makes it write (`<node>-<step>.snapshot` in its
//! checkpoint folder), what the coordinator records on `/snapshot/<node>` of run.mcap and turns
//! into VTK files for ParaView.
//!
//! The bytes: the magic `COSIMSNP`, the format (u32 LE), the length of a JSON header (u32 LE),
//! the header, then every array's values as f64 LE, in the header's order. The header:
//!
//! ```json
//! {"node": "fluid", "step": 100, "time": 0.1,
//!  "mesh": {"kind": "image", "cells": [nx, ny, nz], "spacing": [dx, dy, dz], "origin": [0, 0, 0]},
//!  "arrays": [{"name": "velocity", "components": 3}, {"name": "pressure", "components": 1}]}
//! ```
//!
//! An `image` mesh holds cell values, x fastest, then y, then z (VTK's order): an array has
//! nx·ny·nz·components values. A `polylines` mesh (`{"kind": "polylines", "lines": [n0, n1,
//! …]}`, the points of each line in turn) holds point values: its array `position`
//! (3 components) is the points, and every array has Σ nᵢ·components values.

use serde::{Deserialize, Serialize};

pub const MAGIC: &[u8; 8] = b"COSIMSNP";
pub const FORMAT: u32 = 1;

/// Where a snapshot's values sit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Mesh {
    /// A uniform grid of cells; values at cell centres.
    Image {
        cells: [usize; 3],
        spacing: [f64; 3],
        origin: [f64; 3],
    },
    /// Lines of points (a filament each); values at the points.
    Polylines { lines: Vec<usize> },
}

impl Mesh {
    /// Values per component of an array on this mesh.
    pub fn entries(&self) -> usize {
        match self {
            // Saturating: a hostile header's sizes fail the length checks, never wrap.
            Mesh::Image { cells, .. } => cells.iter().fold(1, |a, &c| a.saturating_mul(c)),
            Mesh::Polylines { lines } => lines.iter().fold(0, |a, &c| a.saturating_add(c)),
        }
    }
}

/// One named array of a snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub node: String,
    pub step: u64,
    pub time: f64,
    pub mesh: Mesh,
    pub arrays: Vec<Array>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    #[error("not a snapshot (no COSIMSNP magic)")]
    Magic,
    #[error("snapshot format {0}; this build reads {FORMAT}")]
    Format(u32),
    #[error("truncated: {0}")]
    Truncated(String),
    #[error("header: {0}")]
    Header(String),
    #[error("array {name}: {why}")]
    Array { name: String, why: String },
}

#[derive(Serialize, Deserialize)]
struct ArrayHeader {
    name: String,
    components: usize,
}

#[derive(Serialize, Deserialize)]
struct Header {
    node: String,
    step: u64,
    time: f64,
    mesh: Mesh,
    arrays: Vec<ArrayHeader>,
}

impl Snapshot {
    /// The array named `name`.
    pub fn array(&self, name: &str) -> Option<&Array> {
        self.arrays.iter().find(|a| a.name == name)
    }

    /// Every array has a positive number of components and the mesh's count of values; a
    /// polylines mesh has its `position`; names (the node's and the arrays') are unique, of
    /// ASCII letters, digits, `_`, `-` and `.` (they become file names and XML attributes).
    pub fn validate(&self) -> Result<(), SnapshotError> {
        let plain = |s: &str| {
            !s.is_empty()
                && s.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b))
        };
        if !plain(&self.node) {
            return Err(SnapshotError::Header(format!(
                "node name {:?}: letters, digits, _, - and . only",
                self.node
            )));
        }
        if let Some(a) = self.arrays.iter().find(|a| !plain(&a.name)) {
            return Err(SnapshotError::Array {
                name: a.name.clone(),
                why: "a name of letters, digits, _, - and . only".into(),
            });
        }
        let n = self.mesh.entries();
        for (k, a) in self.arrays.iter().enumerate() {
            let bad = |why: String| SnapshotError::Array {
                name: a.name.clone(),
                why,
            };
            if a.components == 0 {
                return Err(bad("0 components".into()));
            }
            if a.values.len() != n * a.components {
                return Err(bad(format!(
                    "{} values; the mesh's {n} entries × {} components are {}",
                    a.values.len(),
                    a.components,
                    n * a.components
                )));
            }
            if self.arrays[..k].iter().any(|b| b.name == a.name) {
                return Err(bad("named twice".into()));
            }
        }
        if let Mesh::Polylines { .. } = self.mesh {
            match self.array("position") {
                Some(p) if p.components == 3 => {}
                _ => {
                    return Err(SnapshotError::Array {
                        name: "position".into(),
                        why: "a polylines mesh needs its points: 3 components".into(),
                    })
                }
            }
        }
        Ok(())
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let header = Header {
            node: self.node.clone(),
            step: self.step,
            time: self.time,
            mesh: self.mesh.clone(),
            arrays: self
                .arrays
                .iter()
                .map(|a| ArrayHeader {
                    name: a.name.clone(),
                    components: a.components,
                })
                .collect(),
        };
        let json = serde_json::to_vec(&header).expect("json");
        let values: usize = self.arrays.iter().map(|a| a.values.len()).sum();
        let mut out = Vec::with_capacity(16 + json.len() + 8 * values);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for a in &self.arrays {
            for v in &a.values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// Read and validate a snapshot's bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Snapshot, SnapshotError> {
        if bytes.len() < 16 || &bytes[..8] != MAGIC {
            return Err(SnapshotError::Magic);
        }
        let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if format != FORMAT {
            return Err(SnapshotError::Format(format));
        }
        let len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
        let json = bytes.get(16..16 + len).ok_or_else(|| {
            SnapshotError::Truncated(format!("a {len}-byte header in {} bytes", bytes.len()))
        })?;
        let h: Header =
            serde_json::from_slice(json).map_err(|e| SnapshotError::Header(e.to_string()))?;
        let n = h.mesh.entries();
        let mut at = 16 + len;
        let mut arrays = Vec::with_capacity(h.arrays.len());
        for a in h.arrays {
            let size = n.checked_mul(a.components).and_then(|c| c.checked_mul(8));
            let end = size.and_then(|b| b.checked_add(at));
            let data = end.and_then(|end| bytes.get(at..end)).ok_or_else(|| {
                SnapshotError::Truncated(format!(
                    "array {} needs {} bytes from byte {at}, of {}",
                    a.name,
                    size.map_or("more than 2^64".to_string(), |b| b.to_string()),
                    bytes.len()
                ))
            })?;
            at += data.len();
            let values = data
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            arrays.push(Array {
                name: a.name,
                components: a.components,
                values,
            });
        }
        if at != bytes.len() {
            return Err(SnapshotError::Truncated(format!(
                "{} bytes after the last array",
                bytes.len() - at
            )));
        }
        let s = Snapshot {
            node: h.node,
            step: h.step,
            time: h.time,
            mesh: h.mesh,
            arrays,
        };
        s.validate()?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines() -> Snapshot {
        Snapshot {
            node: "filaments".into(),
            step: 7,
            time: 0.07,
            mesh: Mesh::Polylines { lines: vec![2, 3] },
            arrays: vec![
                Array {
                    name: "position".into(),
                    components: 3,
                    values: (0..15).map(|k| k as f64 * 0.5).collect(),
                },
                Array {
                    name: "tension".into(),
                    components: 1,
                    values: vec![0.0, 1.5, -2.0, 3.0, f64::MIN_POSITIVE],
                },
            ],
        }
    }

    #[test]
    fn a_snapshot_reads_back_to_the_bit_and_its_bytes_are_as_documented() {
        let s = lines();
        let b = s.to_bytes();
        assert_eq!(&b[..8], b"COSIMSNP");
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 1);
        let len = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        let h: serde_json::Value = serde_json::from_slice(&b[16..16 + len]).unwrap();
        assert_eq!(h["mesh"]["kind"], "polylines");
        assert_eq!(h["arrays"][1]["name"], "tension");
        // 5 points × (3 + 1) values after the header.
        assert_eq!(b.len(), 16 + len + 8 * 20);
        assert_eq!(
            f64::from_le_bytes(b[16 + len + 8..16 + len + 16].try_into().unwrap()),
            0.5
        );
        assert_eq!(Snapshot::from_bytes(&b).unwrap(), s);
    }

    #[test]
    fn a_damaged_or_inconsistent_snapshot_is_refused_naming_what_is_wrong() {
        let b = lines().to_bytes();
        assert_eq!(
            Snapshot::from_bytes(&b[..b.len() - 8]).map(|_| ()),
            Err(SnapshotError::Truncated(
                "array tension needs 40 bytes from byte ".to_string()
                    + &(b.len() - 40).to_string()
                    + ", of "
                    + &(b.len() - 8).to_string()
            ))
        );
        let mut longer = b.clone();
        longer.push(0);
        assert!(matches!(
            Snapshot::from_bytes(&longer),
            Err(SnapshotError::Truncated(_))
        ));
        let mut other = b.clone();
        other[8] = 9;
        assert_eq!(Snapshot::from_bytes(&other), Err(SnapshotError::Format(9)));
        assert_eq!(Snapshot::from_bytes(b"COSIMSN"), Err(SnapshotError::Magic));
        let mut s = lines();
        s.arrays[1].values.pop();
        assert!(
            matches!(s.validate(), Err(SnapshotError::Array { name, .. }) if name == "tension")
        );
        let mut s = lines();
        s.arrays[0].name = "tension".into();
        assert!(
            matches!(s.validate(), Err(SnapshotError::Array { why, .. }) if why == "named twice")
        );
        let mut s = lines();
        s.arrays.remove(0);
        s.arrays[0].values = vec![0.0; 5];
        assert!(
            matches!(s.validate(), Err(SnapshotError::Array { name, .. }) if name == "position")
        );
        let image = Snapshot {
            node: "fluid".into(),
            step: 0,
            time: 0.0,
            mesh: Mesh::Image {
                cells: [2, 3, 4],
                spacing: [1.0; 3],
                origin: [0.0; 3],
            },
            arrays: vec![Array {
                name: "velocity".into(),
                components: 3,
                values: vec![0.0; 72],
            }],
        };
        assert_eq!(image.validate(), Ok(()));
        let mut quoted = image.clone();
        quoted.arrays[0].name = "u\"x".into();
        assert!(matches!(
            quoted.validate(),
            Err(SnapshotError::Array { .. })
        ));
        let mut huge = image.clone();
        huge.mesh = Mesh::Image {
            cells: [usize::MAX, 2, 2],
            spacing: [1.0; 3],
            origin: [0.0; 3],
        };
        let mut bytes = huge.to_bytes();
        bytes.truncate(bytes.len() - 8 * 72);
        assert!(matches!(
            Snapshot::from_bytes(&bytes),
            Err(SnapshotError::Truncated(_))
        ));
        assert_eq!(Snapshot::from_bytes(&image.to_bytes()), Ok(image));
    }
}
