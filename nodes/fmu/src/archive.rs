//! An FMU on disk: a `.fmu` zip (unpacked into a temporary folder, removed when dropped) or an
//! unpacked folder; its model description read and its binary for this platform found.

use crate::md::ModelDescription;
use std::path::{Path, PathBuf};

/// The FMI 3.0 platform folder of this build.
pub const PLATFORM: &str = "x86_64-linux";

#[derive(Debug)]
pub struct Unpacked {
    pub dir: PathBuf,
    /// The temporary folder a zip was unpacked into (removed when dropped; a node killed
    /// outright leaves it in the system's temporary directory, named `cosim-fmu-*`).
    _temporary: Option<tempfile::TempDir>,
    pub md: ModelDescription,
    pub binary: PathBuf,
}

impl Unpacked {
    /// The `resources/` folder (FMI 3.0: passed with a trailing separator).
    pub fn resources(&self) -> String {
        format!("{}/", self.dir.join("resources").display())
    }
}

/// Open the FMU at `path`, every refusal naming the file and what is wrong.
pub fn open(path: &Path) -> Result<Unpacked, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: {e}"))?;
    let (dir, temporary) = if meta.is_dir() {
        // FMI 3.0 asks for an absolute resource path.
        let dir = path.canonicalize().map_err(|e| format!("{shown}: {e}"))?;
        (dir, None)
    } else {
        let t = unzip(path)?;
        (t.path().to_path_buf(), Some(t))
    };
    let mut u = Unpacked {
        dir,
        _temporary: temporary,
        md: ModelDescription {
            model_name: String::new(),
            token: String::new(),
            model_identifier: String::new(),
            can_get_and_set_state: false,
            can_serialize_state: false,
            can_handle_variable_step: false,
            fixed_step: None,
            variables: vec![],
        },
        binary: PathBuf::new(),
    };
    let xml_path = u.dir.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&xml_path)
        .map_err(|e| format!("{shown}: no readable modelDescription.xml ({e})"))?;
    u.md =
        ModelDescription::parse(&xml).map_err(|e| format!("{shown}: modelDescription.xml: {e}"))?;
    u.binary = u
        .dir
        .join("binaries")
        .join(PLATFORM)
        .join(format!("{}.so", u.md.model_identifier));
    if !u.binary.is_file() {
        return Err(format!(
            "{shown}: no binary for {PLATFORM}: binaries/{PLATFORM}/{}.so is missing",
            u.md.model_identifier
        ));
    }
    Ok(u)
}

/// Unpack into a new folder of random name, readable by this user only (so that nobody can
/// swap the library between the unpacking and its loading).
fn unzip(path: &Path) -> Result<tempfile::TempDir, String> {
    let shown = path.display();
    let file = std::fs::File::open(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| format!("{shown}: not a zip: {e}"))?;
    let dir = tempfile::Builder::new()
        .prefix("cosim-fmu-")
        .tempdir()
        .map_err(|e| format!("{shown}: no temporary folder to unpack into: {e}"))?;
    zip.extract(dir.path())
        .map_err(|e| format!("{shown}: cannot unpack: {e}"))?;
    Ok(dir)
}
