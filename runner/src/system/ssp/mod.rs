//! SSP 1.0 (System Structure and Parameterization, Modelica Association): a `.ssp` archive or a
//! bare `.ssd` read into the same [`Scenario`] a TOML file gives ([`load`]), and a scenario
//! written back as a standard `.ssp` ([`export`]).
//!
//! What is read (STD = the SSP 1.0.1 text, section numbers as there):
//! - the archive with `SystemStructure.ssd` at its root (STD 3); other variant SSDs are ignored.
//! - Components whose `source` is an FMU in the archive (or beside a bare .ssd), with
//!   `implementation` any / ModelExchange / CoSimulation (STD 5.4); their Connectors (kind, type,
//!   unit) checked against the FMU (for FMI 2.0 the causality MUST equal the kind, STD 5.2.1).
//! - Connections between components and through system connectors, nested systems flattened:
//!   an instance of `Sub`'s component `c` is named `Sub_c`.
//! - ParameterBindings inline or from `.ssv`, with `prefix`, and `.ssm` mappings (STD 5.2.3);
//!   a value with a unit converted to its variable's unit.
//! - Units on connectors (`ssd:Units`, else the FMU's UnitDefinitions): a connection between
//!   two units of one dimension converts, different dimensions are refused (STD 4.4.2), and the
//!   connection transformations after it (STD 4.5.2).
//! - DefaultExperiment (start, stop), and the runner's own annotation (step, solver, master,
//!   what to record); annotations of other types are ignored, one note per type.
//!
//! Every error names the file (inside the archive), the line, the element and the attribute.

mod params;
mod read;
mod units;
mod write;
mod xml;

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

pub use write::export;

use super::Scenario;

/// The type of the runner's own annotation (experiment settings, recording, animations).
pub const ANNOTATION_TYPE: &str = "org.fmi-runner";
/// The namespace of the elements inside it.
pub const ANNOTATION_NS: &str = "urn:fmi-runner:ssp:1";

/// An SSP that cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// The scenario to export is not valid (exported systems are resolved first).
    #[error(transparent)]
    Scenario(#[from] super::ScenarioError),
    #[error("{file}: {message}")]
    File { file: String, message: String },
    #[error(
        "{file}:{line}: <{element}>{}: {message}",
        attribute.as_ref().map(|a| format!(" attribute '{a}'")).unwrap_or_default()
    )]
    At {
        file: String,
        line: usize,
        element: String,
        attribute: Option<String>,
        message: String,
    },
}

/// A system read from SSP: the scenario, notes on what was ignored (for `--verbose`), and the
/// folder holding the FMUs taken out of the archive (keep it while the scenario is used).
pub struct Imported {
    pub scenario: Scenario,
    pub notes: Vec<String>,
    pub extracted: Option<tempfile::TempDir>,
}

/// Reads a `.ssp` archive or a bare `.ssd` (by its extension; anything else is tried as an
/// archive) into a scenario.
pub fn load(path: &Path) -> Result<Imported, SspError> {
    let mut package = Package::open(path)?;
    let (scenario, notes) = read::read_system(&mut package, path)?;
    Ok(Imported {
        scenario,
        notes,
        extracted: package.into_temp_dir(),
    })
}

/// Whether a path names an SSP file (`.ssp` or `.ssd`), by its extension.
pub fn is_ssp(path: &Path) -> bool {
    matches!(
        path.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("ssp" | "ssd")
    )
}

/// Where the files named by an SSD live: in the archive, or beside a bare SSD.
pub(super) enum Package {
    Archive {
        path: PathBuf,
        zip: zip::ZipArchive<File>,
        /// FMUs are copied out here, for the importer to open by path.
        dir: tempfile::TempDir,
    },
    Folder {
        ssd: PathBuf,
        dir: PathBuf,
    },
}

impl Package {
    fn open(path: &Path) -> Result<Package, SspError> {
        let fail = |message: String| SspError::File {
            file: path.display().to_string(),
            message,
        };
        let is_ssd = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ssd"));
        if is_ssd {
            if !path.is_file() {
                return Err(fail("no such file".into()));
            }
            return Ok(Package::Folder {
                ssd: path.to_path_buf(),
                dir: path.parent().unwrap_or(Path::new("")).to_path_buf(),
            });
        }
        let file = File::open(path).map_err(|e| fail(format!("cannot open: {e}")))?;
        let zip = zip::ZipArchive::new(file)
            .map_err(|e| fail(format!("not a valid SSP archive (ZIP): {e}")))?;
        let dir = tempfile::Builder::new()
            .prefix("runner-ssp-")
            .tempdir()
            .map_err(|e| fail(format!("cannot create a temporary folder: {e}")))?;
        Ok(Package::Archive {
            path: path.to_path_buf(),
            zip,
            dir,
        })
    }

    fn into_temp_dir(self) -> Option<tempfile::TempDir> {
        match self {
            Package::Archive { dir, .. } => Some(dir),
            Package::Folder { .. } => None,
        }
    }

    /// The name of the SSD for messages (`sys.ssp: SystemStructure.ssd`, or its path).
    pub(super) fn ssd_name(&self) -> String {
        match self {
            Package::Archive { .. } => self.display("SystemStructure.ssd"),
            Package::Folder { ssd, .. } => ssd.display().to_string(),
        }
    }

    /// A file named by the SSD, for messages.
    pub(super) fn display(&self, name: &str) -> String {
        match self {
            Package::Archive { path, .. } => format!("{}: {name}", path.display()),
            Package::Folder { dir, .. } => dir.join(name).display().to_string(),
        }
    }

    /// The entry name of a relative URI inside the archive (STD 3: `/` separated; a leading
    /// `./` refers to the same entry). Absolute URIs and `..` are refused (Zip Slip).
    fn entry_name(name: &str) -> Result<String, String> {
        let trimmed = name.trim_start_matches("./");
        if trimmed.is_empty()
            || trimmed.starts_with('/')
            || trimmed.contains(':')
            || trimmed.split('/').any(|part| part == "..")
        {
            return Err(format!(
                "'{name}' must be a relative path inside the archive (no '..', no scheme)"
            ));
        }
        Ok(trimmed.to_string())
    }

    /// The bytes of the SSD (`SystemStructure.ssd` of an archive).
    pub(super) fn read_ssd(&mut self) -> Result<Vec<u8>, SspError> {
        match self {
            Package::Archive { .. } => {
                self.read("SystemStructure.ssd")
                    .map_err(|message| SspError::File {
                        file: self.ssd_name(),
                        message,
                    })
            }
            Package::Folder { ssd, .. } => std::fs::read(&*ssd).map_err(|e| SspError::File {
                file: ssd.display().to_string(),
                message: format!("cannot read: {e}"),
            }),
        }
    }

    /// The bytes of a file named relative to the SSD.
    pub(super) fn read(&mut self, name: &str) -> Result<Vec<u8>, String> {
        match self {
            Package::Archive { zip, .. } => {
                let entry = Self::entry_name(name)?;
                let mut file = zip.by_name(&entry).map_err(|e| match e {
                    zip::result::ZipError::FileNotFound => {
                        format!("the archive has no entry '{entry}'")
                    }
                    e => format!("cannot read the entry '{entry}': {e}"),
                })?;
                let mut bytes = Vec::new();
                file.read_to_end(&mut bytes)
                    .map_err(|e| format!("cannot read the entry '{entry}': {e}"))?;
                Ok(bytes)
            }
            Package::Folder { dir, .. } => {
                let path = dir.join(name);
                std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))
            }
        }
    }

    /// A path to open the FMU named relative to the SSD (taken out of the archive once).
    pub(super) fn fmu_path(&mut self, name: &str) -> Result<PathBuf, String> {
        match self {
            Package::Folder { dir, .. } => {
                let path = dir.join(name);
                if path.is_file() {
                    Ok(path)
                } else {
                    Err(format!("{} does not exist", path.display()))
                }
            }
            Package::Archive { .. } => {
                let entry = Self::entry_name(name)?;
                let Package::Archive { dir, .. } = &*self else {
                    unreachable!()
                };
                let target = dir.path().join(&entry);
                if target.is_file() {
                    return Ok(target);
                }
                let bytes = self.read(&entry)?;
                if let Some(parent) = target.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
                }
                std::fs::write(&target, bytes)
                    .map_err(|e| format!("cannot copy '{entry}' out of the archive: {e}"))?;
                Ok(target)
            }
        }
    }
}
