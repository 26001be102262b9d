//! `cosim fmu export SCENE OUT.fmu`: the filaments of SCENE as an FMI 3.0 Co-Simulation FMU —
//! `modelDescription.xml` generated from the component's model description
//! (filament_fmu::description), `resources/scene.toml`, and the shared library
//! `binaries/x86_64-linux/filament_fmu.so` (the `filament-fmu` crate's cdylib, found beside
//! `cosim` or given with `--library`). Everything is checked before the file is written, and the
//! file is written under a temporary name and renamed, so a failed export leaves nothing.

use super::OutputError;
use filament_fmu::description::{Layout, MODEL_IDENTIFIER, SCENE_FILE};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The library's file name as cargo builds it.
pub const LIBRARY: &str = "libfilament_fmu.so";
/// The FMI 3.0 platform folder of this binary.
pub const PLATFORM: &str = "x86_64-linux";

#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("{path}: {why}")]
    Scene { path: PathBuf, why: String },
    #[error(
        "{path}: the FMU's library is missing ({why}); it is built with `cargo build --release \
         --workspace`, or name it with --library"
    )]
    Library { path: PathBuf, why: String },
    #[error("{path}: {why}")]
    OutPath { path: PathBuf, why: String },
    #[error("{path}: {why}")]
    Write { path: PathBuf, why: String },
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl super::CommandError for FmuError {
    fn exit_code(&self) -> u8 {
        match self {
            FmuError::Write { .. } | FmuError::Output(_) => super::exit::ENVIRONMENT,
            _ => super::exit::INVALID,
        }
    }
    fn closed_pipe(&self) -> bool {
        matches!(self, FmuError::Output(o) if o.is_closed_pipe())
    }
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The scene whose filaments the FMU computes (a [filaments] section; thickness "grid").
    pub scene: PathBuf,
    /// The FMU to write (a .fmu file; refused if it exists).
    pub out: PathBuf,
    /// The shared library to pack (default: libfilament_fmu.so beside cosim).
    #[arg(long)]
    pub library: Option<PathBuf>,
}

/// The library beside the running `cosim`.
fn sibling_library() -> Result<PathBuf, FmuError> {
    let exe = std::env::current_exe().map_err(|e| FmuError::Library {
        path: LIBRARY.into(),
        why: e.to_string(),
    })?;
    Ok(exe.parent().unwrap_or(Path::new(".")).join(LIBRARY))
}

pub fn export(a: &ExportArgs, out: &mut impl Write) -> Result<(), FmuError> {
    let text = std::fs::read_to_string(&a.scene).map_err(|e| FmuError::Scene {
        path: a.scene.clone(),
        why: e.to_string(),
    })?;
    let layout = Layout::new(&text).map_err(|why| FmuError::Scene {
        path: a.scene.clone(),
        why,
    })?;
    if a.out.extension().and_then(|e| e.to_str()) != Some("fmu") {
        return Err(FmuError::OutPath {
            path: a.out.clone(),
            why: "an FMU's name ends in .fmu".into(),
        });
    }
    if a.out.exists() {
        return Err(FmuError::OutPath {
            path: a.out.clone(),
            why: "exists: remove it or name another".into(),
        });
    }
    let library = match &a.library {
        Some(p) => p.clone(),
        None => sibling_library()?,
    };
    let binary = std::fs::read(&library).map_err(|e| FmuError::Library {
        path: library.clone(),
        why: e.to_string(),
    })?;
    if !binary.starts_with(b"\x7fELF") {
        return Err(FmuError::Library {
            path: library,
            why: "not an ELF shared library".into(),
        });
    }
    let xml = layout.model_description_xml();
    let entries: [(String, &[u8]); 3] = [
        ("modelDescription.xml".into(), xml.as_bytes()),
        (format!("resources/{SCENE_FILE}"), text.as_bytes()),
        (
            format!("binaries/{PLATFORM}/{MODEL_IDENTIFIER}.so"),
            &binary,
        ),
    ];
    let partial = a.out.with_extension("fmu.partial");
    let written = write_zip(&partial, &entries).and_then(|()| {
        std::fs::rename(&partial, &a.out).map_err(|e| FmuError::Write {
            path: a.out.clone(),
            why: e.to_string(),
        })
    });
    if written.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    written?;
    let vars = &layout.variables;
    let arrays: Vec<String> = vars
        .iter()
        .filter(|v| v.array)
        .map(|v| format!("{} ({})", v.name, v.values))
        .collect();
    writeln!(
        out,
        "{}: FMI 3.0 Co-Simulation FMU of the filaments of {} ({}), {} variables: arrays {}, \
         {} diagnostics; step {} (fixed), token {}",
        a.out.display(),
        layout.scene.run.name,
        layout.description.model,
        vars.len(),
        arrays.join(", "),
        layout.description.diagnostics.len(),
        layout.scene.run.dt,
        layout.token
    )
    .map_err(OutputError)?;
    Ok(())
}

fn write_zip(path: &Path, entries: &[(String, &[u8])]) -> Result<(), FmuError> {
    let err = |why: String| FmuError::Write {
        path: path.to_path_buf(),
        why,
    };
    let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
    let mut zip = zip::ZipWriter::new(file);
    // Stored, not compressed: the zip crate without its default features has no deflate, and
    // FMI allows either.
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .unix_permissions(0o644);
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), options)
            .map_err(|e| err(e.to_string()))?;
        zip.write_all(bytes).map_err(|e| err(e.to_string()))?;
    }
    zip.finish().map_err(|e| err(e.to_string()))?;
    Ok(())
}
