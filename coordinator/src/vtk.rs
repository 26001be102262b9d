//! Snapshots ([`interfaces::snapshot`]) as VTK XML files for ParaView, and the `.pvd` series that
//! opens a whole run with its times.
//!
//! VTK XML rather than VTKHDF: it needs no HDF5 library (the build stays pure Rust), ParaView,
//! VisIt and the `vtk` Python package read it natively, and an image (`.vti`: origin and
//! spacing, no coordinates stored) is exactly the fluid's uniform grid. The arrays are raw
//! binary in the appended section (no base64: the file is the values' size plus a header
//! of a few hundred bytes), Float64 as computed, each block prefixed by its byte count as UInt64.
//! The fluid's values are cell data of the image; the filaments are a `.vtp` of polylines with
//! point data (and the filament's index as cell data). Each file also carries its time as the
//! field `TimeValue`.

use interfaces::snapshot::{Mesh, Snapshot};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The appended section of a file being written: the blocks and the XML that refers to them.
struct Appended {
    data: Vec<u8>,
}

impl Appended {
    /// Append a block and return its offset.
    fn block(&mut self, bytes: impl IntoIterator<Item = [u8; 8]>, count: usize) -> usize {
        let offset = self.data.len();
        self.data
            .extend_from_slice(&((8 * count) as u64).to_le_bytes());
        for b in bytes {
            self.data.extend_from_slice(&b);
        }
        offset
    }
    fn f64s(&mut self, v: &[f64]) -> usize {
        self.block(v.iter().map(|x| x.to_le_bytes()), v.len())
    }
    fn i64s(&mut self, v: &[i64]) -> usize {
        self.block(v.iter().map(|x| x.to_le_bytes()), v.len())
    }
}

fn time_field(time: f64) -> String {
    format!(
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" \
         NumberOfTuples=\"1\" format=\"ascii\">{time:e}</DataArray>\n    </FieldData>\n"
    )
}

fn finish(kind: &str, xml: String, appended: Appended) -> Vec<u8> {
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\">\n{xml}  <AppendedData \
         encoding=\"raw\">\n_"
    )
    .into_bytes();
    out.extend_from_slice(&appended.data);
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    out
}

/// The `DataArray` elements of the snapshot's arrays but `skip`, their blocks appended.
fn arrays(s: &Snapshot, skip: &str, a: &mut Appended) -> String {
    let mut xml = String::new();
    for array in s.arrays.iter().filter(|x| x.name != skip) {
        let offset = a.f64s(&array.values);
        let _ = writeln!(
            xml,
            "        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" \
             format=\"appended\" offset=\"{offset}\"/>",
            array.name, array.components
        );
    }
    xml
}

/// The first array with 1 and with 3 components: ParaView's default scalars and vectors.
fn defaults(s: &Snapshot, skip: &str) -> String {
    let first = |c: usize| {
        s.arrays
            .iter()
            .find(|a| a.components == c && a.name != skip)
            .map(|a| a.name.clone())
    };
    let mut attrs = String::new();
    if let Some(n) = first(1) {
        let _ = write!(attrs, " Scalars=\"{n}\"");
    }
    if let Some(n) = first(3) {
        let _ = write!(attrs, " Vectors=\"{n}\"");
    }
    attrs
}

/// The snapshot as a VTK file: `.vti` of an image mesh, `.vtp` of polylines (its extension).
pub fn file(s: &Snapshot) -> (&'static str, Vec<u8>) {
    let mut a = Appended { data: vec![] };
    match &s.mesh {
        Mesh::Image {
            cells,
            spacing,
            origin,
        } => {
            let extent = format!("0 {} 0 {} 0 {}", cells[0], cells[1], cells[2]);
            let data = arrays(s, "", &mut a);
            let xml = format!(
                "  <ImageData WholeExtent=\"{extent}\" Origin=\"{:e} {:e} {:e}\" \
                 Spacing=\"{:e} {:e} {:e}\" Direction=\"1 0 0 0 1 0 0 0 1\">\n{}    \
                 <Piece Extent=\"{extent}\">\n      <CellData{}>\n{data}      </CellData>\n    \
                 </Piece>\n  </ImageData>\n",
                origin[0],
                origin[1],
                origin[2],
                spacing[0],
                spacing[1],
                spacing[2],
                time_field(s.time),
                defaults(s, ""),
            );
            ("vti", finish("ImageData", xml, a))
        }
        Mesh::Polylines { lines } => {
            let points: usize = lines.iter().sum();
            let data = arrays(s, "position", &mut a);
            let position = s
                .array("position")
                .expect("validated: polylines have positions");
            let p = a.f64s(&position.values);
            let connectivity: Vec<i64> = (0..points as i64).collect();
            let offsets: Vec<i64> = lines
                .iter()
                .scan(0i64, |end, &n| {
                    *end += n as i64;
                    Some(*end)
                })
                .collect();
            let (c, o) = (a.i64s(&connectivity), a.i64s(&offsets));
            let index: Vec<i64> = (0..lines.len() as i64).collect();
            let f = a.i64s(&index);
            let xml = format!(
                "  <PolyData>\n{}    <Piece NumberOfPoints=\"{points}\" NumberOfVerts=\"0\" \
                 NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n      \
                 <PointData{}>\n{data}      </PointData>\n      <CellData Scalars=\"filament\">\n        \
                 <DataArray type=\"Int64\" Name=\"filament\" format=\"appended\" offset=\"{f}\"/>\n      \
                 </CellData>\n      <Points>\n        <DataArray type=\"Float64\" Name=\"position\" \
                 NumberOfComponents=\"3\" format=\"appended\" offset=\"{p}\"/>\n      </Points>\n      \
                 <Lines>\n        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" \
                 offset=\"{c}\"/>\n        <DataArray type=\"Int64\" Name=\"offsets\" \
                 format=\"appended\" offset=\"{o}\"/>\n      </Lines>\n    </Piece>\n  </PolyData>\n",
                time_field(s.time),
                lines.len(),
                defaults(s, "position"),
            );
            ("vtp", finish("PolyData", xml, a))
        }
    }
}

/// The folder of a run's VTK files, beside its run.pvd.
pub const FOLDER: &str = "snapshots";

/// Write `s` into `dir/snapshots/<node>-<step>.<ext>` (the step zero-padded to 9 digits, so
/// that names sort by step); returns the path.
pub fn write(dir: &Path, s: &Snapshot) -> std::io::Result<PathBuf> {
    let folder = dir.join(FOLDER);
    std::fs::create_dir_all(&folder)?;
    let (ext, bytes) = file(s);
    let path = folder.join(format!("{}-{:09}.{ext}", s.node, s.step));
    crate::write_whole(&path, &bytes)?;
    Ok(path)
}

/// One entry of a series: the file (relative to the .pvd), its time and its part (node).
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub file: String,
    pub time: f64,
    pub part: usize,
}

/// The `.pvd` collection of `entries`.
pub fn pvd(entries: &[Entry]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
         byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for e in entries {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" file=\"{}\"/>",
            e.time, e.part, e.file
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// The series of every snapshot file in `dir/snapshots/` (named by [`write`]; time = step ×
/// `dt`), sorted by step and node; the parts are the nodes in name order.
pub fn series(dir: &Path, dt: f64) -> std::io::Result<Vec<Entry>> {
    let mut found: Vec<(u64, String, String)> = vec![];
    let folder = dir.join(FOLDER);
    if !folder.is_dir() {
        return Ok(vec![]);
    }
    for e in std::fs::read_dir(&folder)? {
        let name = e?.file_name().to_string_lossy().to_string();
        let Some((stem, _)) = name
            .rsplit_once('.')
            .filter(|(_, x)| *x == "vti" || *x == "vtp")
        else {
            continue;
        };
        let Some((node, step)) = stem.rsplit_once('-') else {
            continue;
        };
        if let Ok(step) = step.parse::<u64>() {
            found.push((step, node.to_string(), name));
        }
    }
    found.sort();
    let mut nodes: Vec<&str> = found.iter().map(|f| f.1.as_str()).collect();
    nodes.sort();
    nodes.dedup();
    Ok(found
        .iter()
        .map(|(step, node, name)| Entry {
            file: format!("{FOLDER}/{name}"),
            time: *step as f64 * dt,
            part: nodes.iter().position(|n| n == node).expect("listed"),
        })
        .collect())
}

/// Rewrite `dir/run.pvd` from the files in `dir/snapshots/`; returns how many it lists.
pub fn write_pvd(dir: &Path, dt: f64) -> std::io::Result<usize> {
    let entries = series(dir, dt)?;
    crate::write_whole(&dir.join("run.pvd"), pvd(&entries).as_bytes())?;
    Ok(entries.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::snapshot::Array;

    fn read_u64(b: &[u8], at: usize) -> u64 {
        u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
    }

    /// The appended block at `offset` of a file: (its declared byte count, its bytes).
    fn block(file: &[u8], offset: usize) -> (u64, Vec<u8>) {
        let start = file.windows(2).position(|w| w == b"\n_").unwrap() + 2;
        let n = read_u64(file, start + offset);
        (
            n,
            file[start + offset + 8..start + offset + 8 + n as usize].to_vec(),
        )
    }

    fn offset_of(xml: &str, name: &str) -> usize {
        let at = xml.find(&format!("Name=\"{name}\"")).unwrap();
        let rest = &xml[at..];
        let o = rest.find("offset=\"").unwrap() + 8;
        rest[o..o + rest[o..].find('"').unwrap()].parse().unwrap()
    }

    #[test]
    fn an_image_holds_every_cell_value_at_its_declared_offset() {
        let s = Snapshot {
            node: "fluid".into(),
            step: 40,
            time: 0.4,
            mesh: Mesh::Image {
                cells: [2, 1, 3],
                spacing: [0.5, 1.0, 0.25],
                origin: [0.0; 3],
            },
            arrays: vec![
                Array {
                    name: "pressure".into(),
                    components: 1,
                    values: (0..6).map(|k| k as f64 - 2.5).collect(),
                },
                Array {
                    name: "velocity".into(),
                    components: 3,
                    values: (0..18).map(|k| 1.0 / (k as f64 + 1.0)).collect(),
                },
            ],
        };
        let (ext, bytes) = file(&s);
        assert_eq!(ext, "vti");
        let text = String::from_utf8_lossy(&bytes).to_string();
        assert!(text.contains("WholeExtent=\"0 2 0 1 0 3\""), "{text}");
        assert!(text.contains("Spacing=\"5e-1 1e0 2.5e-1\""), "{text}");
        assert!(text.contains("Scalars=\"pressure\" Vectors=\"velocity\""));
        assert!(text.contains(">4e-1</DataArray>"));
        for a in &s.arrays {
            let (n, data) = block(&bytes, offset_of(&text, &a.name));
            assert_eq!(n as usize, 8 * a.values.len());
            let back: Vec<f64> = data
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            assert_eq!(back, a.values);
        }
        assert!(bytes.ends_with(b"</AppendedData>\n</VTKFile>\n"));
    }

    #[test]
    fn polylines_hold_their_points_and_each_line_ends_where_the_next_begins() {
        let s = Snapshot {
            node: "filaments".into(),
            step: 3,
            time: 0.03,
            mesh: Mesh::Polylines { lines: vec![3, 2] },
            arrays: vec![
                Array {
                    name: "position".into(),
                    components: 3,
                    values: (0..15).map(|k| k as f64).collect(),
                },
                Array {
                    name: "tension".into(),
                    components: 1,
                    values: vec![0.0, 2.0, 0.0, 0.0, 0.0],
                },
            ],
        };
        let (ext, bytes) = file(&s);
        assert_eq!(ext, "vtp");
        let text = String::from_utf8_lossy(&bytes).to_string();
        assert!(text.contains("NumberOfPoints=\"5\"") && text.contains("NumberOfLines=\"2\""));
        let i64s = |name| {
            let (_, d) = block(&bytes, offset_of(&text, name));
            d.chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
                .collect::<Vec<i64>>()
        };
        assert_eq!(i64s("connectivity"), vec![0, 1, 2, 3, 4]);
        assert_eq!(i64s("offsets"), vec![3, 5]);
        assert_eq!(i64s("filament"), vec![0, 1]);
        let (n, _) = block(&bytes, offset_of(&text, "position"));
        assert_eq!(n, 15 * 8);
        // The points are not repeated as point data.
        assert_eq!(text.matches("Name=\"position\"").count(), 1);
    }

    #[test]
    fn the_series_lists_every_snapshot_by_step_with_its_time_and_node() {
        let dir = std::env::temp_dir().join(format!("cosim-vtk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(FOLDER)).unwrap();
        for name in [
            "fluid-000000020.vti",
            "filaments-000000020.vtp",
            "fluid-000000010.vti",
            "notes.txt",
        ] {
            std::fs::write(dir.join(FOLDER).join(name), b"").unwrap();
        }
        assert_eq!(write_pvd(&dir, 0.5).unwrap(), 3);
        let e = series(&dir, 0.5).unwrap();
        assert_eq!(
            e.iter()
                .map(|e| (e.file.as_str(), e.time, e.part))
                .collect::<Vec<_>>(),
            vec![
                ("snapshots/fluid-000000010.vti", 5.0, 1),
                ("snapshots/filaments-000000020.vtp", 10.0, 0),
                ("snapshots/fluid-000000020.vti", 10.0, 1),
            ]
        );
        let text = std::fs::read_to_string(dir.join("run.pvd")).unwrap();
        assert!(text.contains(
            "<DataSet timestep=\"1e1\" group=\"\" part=\"0\" file=\"snapshots/filaments-000000020.vtp\"/>"
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
