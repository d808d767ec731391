//! FMUs kept open for the process, so that opening the same FMU again costs a lookup.
//!
//! A study opens its FMUs again and again in one process: a Python script that calls
//! `fmi_runner.sweep` in an optimisation loop, a Dask worker that runs one chunk of a sweep
//! after another. Each open of an extracted FMU reads its modelDescription.xml and loads its
//! library; when the last user of the previous open is gone the library was unloaded, so the
//! next open loads and relocates it again, and the FMU rebuilds what it made once per load:
//! for the cart-pendulum scenario as long as several samples (BENCHMARKS.md, W6).
//!
//! - Only archives found in the extraction cache ([`super::cache`]) are kept: their files are
//!   named by content and stay on disk. A private temporary extraction is removed when its
//!   last user is gone (kept until the process exits, it would be left on disk: statics are
//!   not dropped), and an extracted folder the user gave may be rebuilt in place.
//! - Keyed by the archive's path, length and modification time, and the cache folder: a
//!   rebuilt FMU at the same path is opened anew.
//! - An FMU one of whose instances returned fmi2Fatal is opened anew: no further call is
//!   allowed to any instance of that library (FMI 2.0 section 2.1.3), a new load starts clean.
//! - At most [`KEPT`] FMUs, the least recently opened dropped first (its library is unloaded
//!   when its last instance is gone).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::SystemTime;

use super::archive::{Extracted, Fmu};

/// How many FMUs stay open (the systems of a study rarely hold more distinct FMUs).
const KEPT: usize = 8;

/// What an open is known by.
#[derive(PartialEq, Eq)]
struct Key {
    path: PathBuf,
    len: u64,
    modified: Option<SystemTime>,
    cache_root: PathBuf,
}

impl Key {
    /// None for what is not kept (a folder, an archive that cannot be read: opened as usual,
    /// which reports what is wrong).
    fn of(path: &Path, cache_root: &Path) -> Option<Key> {
        let metadata = fs::metadata(path).ok()?;
        if !metadata.is_file() {
            return None;
        }
        Some(Key {
            path: fs::canonicalize(path).ok()?,
            len: metadata.len(),
            modified: metadata.modified().ok(),
            cache_root: cache_root.to_owned(),
        })
    }
}

/// Most recently opened last.
static OPENED: Mutex<Vec<(Key, Fmu)>> = Mutex::new(Vec::new());

fn usable(fmu: &Fmu) -> bool {
    [&fmu.model_exchange, &fmu.co_simulation]
        .into_iter()
        .flatten()
        .all(|library| !library.fatal.load(Ordering::Acquire))
}

/// The FMU at `path`, extracted into `cache_root`: the one kept from an earlier open if it is
/// still the same file, else opened by `open` (and kept if its files are in the cache).
pub(super) fn open(
    path: &Path,
    cache_root: &Path,
    open: impl FnOnce() -> Result<Fmu, super::LoadError>,
) -> Result<Fmu, super::LoadError> {
    let Some(key) = Key::of(path, cache_root) else {
        return open();
    };
    {
        let mut opened = OPENED.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(at) = opened.iter().position(|(k, _)| *k == key) {
            let (key, fmu) = opened.remove(at);
            if usable(&fmu) {
                let mut found = fmu.clone();
                // Named as this caller named it (messages quote the path given).
                found.path = path.to_owned();
                opened.push((key, fmu));
                return Ok(found);
            }
        }
    }
    // Opened without the lock held: another thread may open another FMU meanwhile.
    let fmu = open()?;
    if matches!(*fmu.files, Extracted::Cached(_)) {
        let mut opened = OPENED.lock().unwrap_or_else(|p| p.into_inner());
        opened.retain(|(k, _)| *k != key);
        if opened.len() >= KEPT {
            opened.remove(0);
        }
        opened.push((key, fmu.clone()));
    }
    Ok(fmu)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_names_a_file_by_its_length_and_time_and_nothing_else_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.fmu");
        fs::write(&file, b"12345").unwrap();
        let cache = dir.path().join("cache");
        let a = Key::of(&file, &cache).unwrap();
        assert!(a == Key::of(&file, &cache).unwrap());
        assert!(
            a != Key::of(&file, dir.path()).unwrap(),
            "another cache folder"
        );
        fs::write(&file, b"123456").unwrap();
        assert!(a != Key::of(&file, &cache).unwrap(), "rewritten");
        assert!(
            Key::of(dir.path(), &cache).is_none(),
            "a folder is not kept"
        );
        assert!(Key::of(&dir.path().join("missing.fmu"), &cache).is_none());
    }
}
