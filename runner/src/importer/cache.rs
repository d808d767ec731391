//! A cache of extracted FMUs, so that running the same `.fmu` again skips the extraction.
//!
//! Extracting is most of the time an FMU takes to open: inflating a shared library of about a
//! megabyte and writing it to disk costs several milliseconds, as long as a short simulation. A
//! study that runs one FMU many times pays it once with the cache.
//!
//! - Off by default for the library ([`Fmu::open`](super::Fmu::open) then extracts into a
//!   private temporary folder, removed when the FMU is dropped); the command line turns it on
//!   (see `runner --help`: `--no-fmu-cache`, `RUNNER_FMU_CACHE`).
//! - Keyed by the archive's content: the name, CRC-32 and size of every entry (from the zip
//!   central directory, which is read without inflating anything) and the archive's length, plus
//!   this runner's version. A rebuilt FMU at the same path gets a new entry; the same FMU copied
//!   elsewhere shares one.
//! - An entry is extracted into a partial folder next to it and renamed into place when
//!   complete, so a reader never sees half an FMU, and two runners extracting the same FMU at
//!   once both succeed (the second keeps the first's). An entry whose files no longer match the
//!   archive (sizes) is extracted again.
//! - Anything that keeps the cache from working (no home folder, a read-only disk) falls back to
//!   a private temporary folder: the cache only ever saves time.
//!
//! The cached files are the FMU's own files: an FMU that writes into its `resources` folder
//! would write into the cache (FMI 2.0 gives the resources folder for reading, section 2.1.6
//! `fmuResourceLocation`). Run with `--no-fmu-cache` for such FMUs. The cache can be deleted at
//! any time.

use std::fs;
use std::hash::{Hash, Hasher};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::RwLock;

static CACHE_DIR: RwLock<Option<PathBuf>> = RwLock::new(None);

/// Where extracted FMUs are kept (`None`, the default: each open extracts into a private
/// temporary folder). Process-wide, like [`super::set_verbose`].
pub fn set_extraction_cache(dir: Option<PathBuf>) {
    *CACHE_DIR.write().unwrap_or_else(|p| p.into_inner()) = dir;
}

/// The folder set by [`set_extraction_cache`].
pub fn extraction_cache() -> Option<PathBuf> {
    CACHE_DIR.read().unwrap_or_else(|p| p.into_inner()).clone()
}

/// The cache folder a user would expect: `$XDG_CACHE_HOME/fmi-runner/fmus`, else
/// `$HOME/.cache/fmi-runner/fmus` (None without either).
pub fn default_cache_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|v| !v.is_empty())
                .map(|home| PathBuf::from(home).join(".cache"))
        })?;
    Some(base.join("fmi-runner").join("fmus"))
}

/// The cache the user asked for through the environment: `RUNNER_FMU_CACHE` names a folder (or
/// is `off`, `0` or empty: no cache); unset, [`default_cache_dir`]. What the command line and
/// the Python package use.
pub fn cache_dir_from_env() -> Option<PathBuf> {
    match std::env::var_os("RUNNER_FMU_CACHE") {
        Some(v) if v.is_empty() || v == "off" || v == "0" => None,
        Some(v) => Some(PathBuf::from(v)),
        None => default_cache_dir(),
    }
}

/// One entry of the archive as the central directory describes it.
pub(crate) struct EntryInfo {
    pub name: String,
    pub crc32: u32,
    pub size: u64,
    pub is_dir: bool,
}

/// The cache folder name for an archive: its file stem and a hash of its content description.
pub(crate) fn entry_name(archive: &Path, archive_len: u64, entries: &[EntryInfo]) -> String {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    env!("CARGO_PKG_VERSION").hash(&mut hasher);
    archive_len.hash(&mut hasher);
    for e in entries {
        (&e.name, e.crc32, e.size, e.is_dir).hash(&mut hasher);
    }
    let stem: String = archive
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    format!("{stem}-{:016x}", hasher.finish())
}

/// Whether `dir` holds a complete extraction matching `entries` (every file there, its size
/// as in the archive).
pub(crate) fn is_complete(dir: &Path, entries: &[EntryInfo]) -> bool {
    if !dir.join(COMPLETE).is_file() {
        return false;
    }
    entries.iter().filter(|e| !e.is_dir).all(|e| {
        super::archive::safe_relative_path(&e.name)
            .ok()
            .and_then(|relative| fs::metadata(dir.join(relative)).ok())
            .is_some_and(|m| m.is_file() && m.len() == e.size)
    })
}

/// Marks a finished extraction (written last, before the rename).
pub(crate) const COMPLETE: &str = ".runner-complete";

/// Moves a finished extraction `partial` to `dir`. If another process put a complete one there
/// first, that one is kept (and `partial` removed); a stale incomplete one is replaced.
pub(crate) fn publish(partial: &Path, dir: &Path, entries: &[EntryInfo]) -> io::Result<()> {
    fs::write(partial.join(COMPLETE), b"")?;
    match fs::rename(partial, dir) {
        Ok(()) => Ok(()),
        Err(_) if is_complete(dir, entries) => {
            let _ = fs::remove_dir_all(partial);
            Ok(())
        }
        Err(_) => {
            // An incomplete or damaged entry is in the way: replace it.
            let _ = fs::remove_dir_all(dir);
            let renamed = fs::rename(partial, dir);
            if renamed.is_err() && is_complete(dir, entries) {
                let _ = fs::remove_dir_all(partial);
                return Ok(());
            }
            renamed
        }
    }
}
