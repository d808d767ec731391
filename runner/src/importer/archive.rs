//! Opening an FMU: the archive (FMI 2.0 section 2.3), extracted to a private temporary folder
//! (or found in the extraction cache, [`super::cache`]), and its modelDescription.xml.

use std::fs;
use std::io;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use model_description::ModelDescription;

use super::cache::{self, EntryInfo};
use super::library::Library;
use super::{Interface, LoadError};

/// Where the FMU's files are on disk: a private temporary folder (removed when the last user is
/// gone), an entry of the extraction cache, or a folder the user gave (both left alone).
pub(crate) enum Extracted {
    Temp(tempfile::TempDir),
    Cached(PathBuf),
    Folder(PathBuf),
}

impl Extracted {
    pub(crate) fn root(&self) -> &Path {
        match self {
            Extracted::Temp(dir) => dir.path(),
            Extracted::Cached(path) | Extracted::Folder(path) => path,
        }
    }
}

/// An opened FMU: its files extracted, its model description read, its libraries loaded.
///
/// Clones share the extracted files and the loaded libraries: many instances of one FMU (a
/// cascade of a thousand plants) cost one extraction and one `dlopen`.
#[derive(Clone)]
pub struct Fmu {
    pub(crate) path: PathBuf,
    pub(crate) files: Arc<Extracted>,
    pub(crate) model_description: ModelDescription,
    pub(crate) model_exchange: Option<Arc<Library>>,
    pub(crate) co_simulation: Option<Arc<Library>>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("files", &self.files.root())
            .field("model_name", &self.model_description.model_name)
            .finish_non_exhaustive()
    }
}

impl Fmu {
    /// Open a `.fmu` archive (or an already extracted FMU folder), read its modelDescription.xml
    /// and load the shared library of every interface it declares. The archive is extracted into
    /// the process's extraction cache if one is set ([`super::set_extraction_cache`]), else into
    /// a private temporary folder. An archive in the extraction cache is kept open for the
    /// process: opening it again finds it loaded ([`super::kept`]).
    pub fn open(path: &Path) -> Result<Fmu, LoadError> {
        match cache::extraction_cache() {
            Some(root) => {
                super::kept::open(path, &root, || Fmu::open_with_cache(path, Some(&root)))
            }
            None => Fmu::open_with_cache(path, None),
        }
    }

    /// [`Fmu::open`] with the extraction cache given: `Some(folder)` keeps (and finds) the
    /// extracted files there, `None` extracts into a private temporary folder.
    pub fn open_with_cache(path: &Path, cache_root: Option<&Path>) -> Result<Fmu, LoadError> {
        let metadata = match fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(LoadError::NotFound {
                    path: path.to_owned(),
                });
            }
            Err(source) => {
                return Err(LoadError::Io {
                    path: path.to_owned(),
                    source,
                });
            }
        };
        let files = if metadata.is_dir() {
            let folder = fs::canonicalize(path).map_err(|source| LoadError::Io {
                path: path.to_owned(),
                source,
            })?;
            Extracted::Folder(folder)
        } else {
            match cache_root.and_then(|root| extract_cached(path, root)) {
                Some(dir) => Extracted::Cached(dir),
                // No cache, or it could not be used: a private folder (which also reports what
                // is wrong with the archive, if that was the reason).
                None => Extracted::Temp(extract(path)?),
            }
        };
        let files = Arc::new(files);
        let model_description = read_model_description(path, files.root())?;

        let me_id = model_description
            .model_exchange
            .as_ref()
            .map(|me| me.model_identifier.clone());
        let cs_id = model_description
            .co_simulation
            .as_ref()
            .map(|cs| cs.model_identifier.clone());
        if me_id.is_none() && cs_id.is_none() {
            return Err(LoadError::ModelDescription {
                path: path.to_owned(),
                message: "declares neither <ModelExchange> nor <CoSimulation>".to_owned(),
            });
        }
        let (model_exchange, co_simulation) = match (me_id, cs_id) {
            (Some(me), Some(cs)) if me == cs => {
                let library = Arc::new(Library::load(path, files.clone(), &me, true, true)?);
                (Some(library.clone()), Some(library))
            }
            (me, cs) => {
                let me = me
                    .map(|id| Library::load(path, files.clone(), &id, true, false).map(Arc::new))
                    .transpose()?;
                let cs = cs
                    .map(|id| Library::load(path, files.clone(), &id, false, true).map(Arc::new))
                    .transpose()?;
                (me, cs)
            }
        };
        Ok(Fmu {
            path: path.to_owned(),
            files,
            model_description,
            model_exchange,
            co_simulation,
        })
    }

    /// The path this FMU was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The folder the FMU's files were extracted to (or the folder it was opened from).
    pub fn directory(&self) -> &Path {
        self.files.root()
    }

    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// The interfaces this FMU provides, Model Exchange first.
    pub fn interfaces(&self) -> Vec<Interface> {
        let mut interfaces = Vec::new();
        if self.model_exchange.is_some() {
            interfaces.push(Interface::ModelExchange);
        }
        if self.co_simulation.is_some() {
            interfaces.push(Interface::CoSimulation);
        }
        interfaces
    }

    /// The shared library loaded for `interface`, if the FMU provides it.
    pub fn library_path(&self, interface: Interface) -> Option<&Path> {
        self.library(interface).map(|l| l.path.as_path())
    }

    pub(crate) fn library(&self, interface: Interface) -> Option<&Arc<Library>> {
        match interface {
            Interface::ModelExchange => self.model_exchange.as_ref(),
            Interface::CoSimulation => self.co_simulation.as_ref(),
        }
    }
}

/// Extract every entry of the archive into a new private temporary folder, refusing entries that
/// would land outside it.
fn extract(path: &Path) -> Result<tempfile::TempDir, LoadError> {
    let io_error = |source| LoadError::Io {
        path: path.to_owned(),
        source,
    };
    let file = fs::File::open(path).map_err(io_error)?;
    let mut archive =
        zip::ZipArchive::new(io::BufReader::new(file)).map_err(|e| corrupt(path, e))?;
    let dir = tempfile::Builder::new()
        .prefix("runner-fmu-")
        .tempdir()
        .map_err(io_error)?;
    extract_into(path, &mut archive, dir.path())?;
    Ok(dir)
}

/// The archive's folder in the extraction cache under `root`, extracted now if it is not there
/// yet; None when the cache cannot be used for any reason (the caller extracts privately).
fn extract_cached(path: &Path, root: &Path) -> Option<PathBuf> {
    let file = fs::File::open(path).ok()?;
    let length = file.metadata().ok()?.len();
    let mut archive = zip::ZipArchive::new(io::BufReader::new(file)).ok()?;
    let entries = (0..archive.len())
        .map(|i| {
            archive.by_index_raw(i).map(|e| EntryInfo {
                name: e.name().to_owned(),
                crc32: e.crc32(),
                size: e.size(),
                is_dir: e.is_dir(),
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .ok()?;
    let dir = root.join(cache::entry_name(path, length, &entries));
    if cache::is_complete(&dir, &entries) {
        return Some(dir);
    }
    fs::create_dir_all(root).ok()?;
    let partial = tempfile::Builder::new()
        .prefix(".partial-")
        .tempdir_in(root)
        .ok()?;
    extract_into(path, &mut archive, partial.path()).ok()?;
    let partial = partial.keep();
    match cache::publish(&partial, &dir, &entries) {
        Ok(()) => Some(dir),
        Err(_) => {
            let _ = fs::remove_dir_all(&partial);
            None
        }
    }
}

fn corrupt(path: &Path, e: zip::result::ZipError) -> LoadError {
    LoadError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Extract every entry of the archive into `dir`, refusing entries that would land outside it.
fn extract_into<R: io::Read + io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
    dir: &Path,
) -> Result<(), LoadError> {
    for index in 0..archive.len() {
        let mut entry = archive.by_index(index).map_err(|e| corrupt(path, e))?;
        let name = entry.name().to_owned();
        let relative = safe_relative_path(&name).map_err(|reason| LoadError::UnsafeEntry {
            path: path.to_owned(),
            entry: name.clone(),
            reason,
        })?;
        if entry.is_symlink() {
            return Err(LoadError::UnsafeEntry {
                path: path.to_owned(),
                entry: name,
                reason: "symbolic links are not allowed in an FMU",
            });
        }
        let target = dir.join(&relative);
        let extract_error = |source| LoadError::Extract {
            path: path.to_owned(),
            entry: name.clone(),
            source,
        };
        if entry.is_dir() {
            fs::create_dir_all(&target).map_err(extract_error)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::create_dir_all(parent).map_err(extract_error)?;
        }
        let mut out = fs::File::create(&target).map_err(extract_error)?;
        io::copy(&mut entry, &mut out).map_err(extract_error)?;
    }
    Ok(())
}

/// The entry name as a relative path that stays inside the extraction folder, or why not.
/// Checked on the raw name (not a sanitised one) so that nothing is silently rewritten.
pub(crate) fn safe_relative_path(name: &str) -> Result<PathBuf, &'static str> {
    if name.is_empty() {
        return Err("empty entry name");
    }
    if name.contains('\0') {
        return Err("NUL character in entry name");
    }
    let unified = name.replace('\\', "/");
    if unified.starts_with('/') {
        return Err("absolute path");
    }
    let bytes = unified.as_bytes();
    if bytes.len() >= 2 && bytes[1] == b':' && bytes[0].is_ascii_alphabetic() {
        return Err("absolute path (drive letter)");
    }
    let mut relative = PathBuf::new();
    for part in unified.split('/') {
        match part {
            "" | "." => {}
            ".." => return Err("path escapes the FMU folder ('..')"),
            part => relative.push(part),
        }
    }
    // Belt and braces: what was built has only normal components.
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_)))
    {
        return Err("path escapes the FMU folder");
    }
    Ok(relative)
}

/// Read `modelDescription.xml` from the root of the extracted FMU, checking the FMI version
/// before the full parse so that an FMI 1.0 or 3.0 file gets a clear message.
fn read_model_description(fmu_path: &Path, root: &Path) -> Result<ModelDescription, LoadError> {
    let file = root.join("modelDescription.xml");
    if !file.is_file() {
        return Err(LoadError::NoModelDescription {
            path: fmu_path.to_owned(),
        });
    }
    let bytes = fs::read(&file).map_err(|source| LoadError::Io {
        path: fmu_path.to_owned(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| LoadError::ModelDescription {
        path: fmu_path.to_owned(),
        message: format!("not UTF-8 text ({e})"),
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    match sniff_fmi_version(text) {
        Some(version) if version == "2.0" => {}
        Some(version) => {
            return Err(LoadError::UnsupportedVersion {
                path: fmu_path.to_owned(),
                version,
            });
        }
        // No readable root element: let the reader say what is wrong with the XML.
        None => {}
    }
    let model_description = ModelDescription::from_xml(text).map_err(|e| match e.innermost() {
        model_description::Error::UnsupportedVersion(version) => LoadError::UnsupportedVersion {
            path: fmu_path.to_owned(),
            version: version.clone(),
        },
        _ => LoadError::ModelDescription {
            path: fmu_path.to_owned(),
            message: e.to_string(),
        },
    })?;
    if model_description.fmi_version != "2.0" {
        return Err(LoadError::UnsupportedVersion {
            path: fmu_path.to_owned(),
            version: model_description.fmi_version,
        });
    }
    Ok(model_description)
}

/// The `fmiVersion` attribute of the root `fmiModelDescription` element, if there is one.
fn sniff_fmi_version(text: &str) -> Option<String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    loop {
        match reader.read_event().ok()? {
            Event::Start(e) | Event::Empty(e) => {
                if e.local_name().as_ref() != b"fmiModelDescription" {
                    return None;
                }
                return e.attributes().flatten().find_map(|a| {
                    (a.key.local_name().as_ref() == b"fmiVersion")
                        .then(|| String::from_utf8_lossy(&a.value).trim().to_owned())
                });
            }
            Event::Eof => return None,
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_names_that_escape_are_refused() {
        assert!(safe_relative_path("../evil.txt").is_err());
        assert!(safe_relative_path("resources/../../evil.txt").is_err());
        assert!(safe_relative_path("/abs.txt").is_err());
        assert!(safe_relative_path("\\abs.txt").is_err());
        assert!(safe_relative_path("C:/abs.txt").is_err());
        assert!(safe_relative_path("..\\evil.txt").is_err());
        assert_eq!(
            safe_relative_path("binaries/linux64/a.so").unwrap(),
            PathBuf::from("binaries/linux64/a.so")
        );
        assert_eq!(
            safe_relative_path("./resources/").unwrap(),
            PathBuf::from("resources")
        );
    }

    #[test]
    fn version_is_sniffed_from_the_root_element() {
        let xml = r#"<?xml version="1.0"?><!-- c --><fmiModelDescription fmiVersion="3.0" modelName="x"/>"#;
        assert_eq!(sniff_fmi_version(xml).as_deref(), Some("3.0"));
        assert_eq!(sniff_fmi_version("<other/>"), None);
        assert_eq!(sniff_fmi_version("not xml at all <"), None);
    }
}
