//! `package-fmus`: writes one FMU per registered model into `<target dir>/fmus/`, and the list
//! of their model identifiers (`models.txt`, one a line, in the registry's order).
//!
//! Each FMU (a zip, FMI 2.0 section 2.3) holds `modelDescription.xml` (written from the data
//! model, never by hand), `binaries/linux64/<modelIdentifier>.so` (a copy of the one shared
//! library that holds all models: fmi2Instantiate picks the model by GUID) and
//! `documentation/index.html` generated from the declaration.
//!
//! The shared library is found beside this executable (`target/<profile>/deps/libfmu.so` or
//! `target/<profile>/libfmu.so`, whichever is newer): cargo builds it together with this binary,
//! as the `cdylib` crate type of the same package.

use anyhow::{Context, Result, bail};
use fmu::describe;
use model_description::ModelDescription;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

/// The shared library built with this executable. Cargo writes the `cdylib` of the fmu crate to
/// `target/<profile>/deps/libfmu.so` whenever it builds this binary (one rustc run makes the
/// rlib linked in here and the cdylib), but copies it up to `target/<profile>/libfmu.so` only
/// when the library itself was asked for, so that copy can be stale or missing after
/// `cargo run --bin package-fmus`. The newer of the two is the one matching this executable.
fn shared_library_beside(exe: &Path) -> Result<PathBuf> {
    let dir = exe
        .parent()
        .with_context(|| format!("{} has no parent folder", exe.display()))?;
    let candidates = [dir.join("deps").join("libfmu.so"), dir.join("libfmu.so")];
    let newest = candidates
        .iter()
        .filter_map(|p| {
            let modified = fs::metadata(p).and_then(|m| m.modified()).ok()?;
            Some((modified, p))
        })
        .max_by_key(|(modified, _)| *modified)
        .map(|(_, p)| p.clone());
    newest.with_context(|| {
        format!(
            "neither {} nor {} exists: build the fmu crate first (`cargo build -p fmu`)",
            candidates[0].display(),
            candidates[1].display()
        )
    })
}

/// Writes the archive beside its final name and renames it into place (atomic on one file
/// system), so that a reader (fmpy, the runner, a test) never sees a half-written zip or an XML
/// from one build with the binary of another.
fn write_fmu(
    path: &Path,
    xml: &str,
    library: &[u8],
    model_identifier: &str,
    html: &str,
) -> Result<()> {
    // Unique per process: two packagers running at once must not rename each other's file.
    let partial = path.with_extension(format!("fmu.{}.partial", std::process::id()));
    let file = fs::File::create(&partial)
        .with_context(|| format!("cannot create {}", partial.display()))?;
    let mut zip = ZipWriter::new(file);
    // A fixed timestamp keeps the archive reproducible.
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .last_modified_time(DateTime::default());
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (
            format!("binaries/linux64/{model_identifier}.so"),
            library,
            0o755,
        ),
        ("documentation/index.html".into(), html.as_bytes(), 0o644),
    ];
    for (name, bytes, mode) in entries {
        zip.start_file(name.as_str(), options.unix_permissions(mode))
            .with_context(|| format!("{}: cannot add {name}", path.display()))?;
        zip.write_all(bytes)
            .with_context(|| format!("{}: cannot write {name}", path.display()))?;
    }
    zip.finish()
        .with_context(|| format!("{}: cannot finish the archive", path.display()))?;
    fs::rename(&partial, path)
        .with_context(|| format!("cannot move {} to {}", partial.display(), path.display()))?;
    Ok(())
}

fn main() -> Result<()> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    let library_path = shared_library_beside(&exe)?;
    let library = fs::read(&library_path)
        .with_context(|| format!("cannot read {}", library_path.display()))?;
    // target/<profile>/package-fmus -> target/fmus
    let target = exe
        .parent()
        .and_then(Path::parent)
        .with_context(|| format!("{} is not inside a cargo target folder", exe.display()))?;
    let out_dir = target.join("fmus");
    fs::create_dir_all(&out_dir).with_context(|| format!("cannot create {}", out_dir.display()))?;

    let mut identifiers = String::new();
    for described in describe::all() {
        let info = (described.entry.info)();
        identifiers.push_str(info.model_identifier);
        identifiers.push('\n');
        let md = described
            .description
            .as_ref()
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("cannot describe {}", info.model_identifier))?;
        let xml = md.to_xml().with_context(|| {
            format!(
                "cannot write the modelDescription.xml of {}",
                info.model_identifier
            )
        })?;
        // What we ship must read back as what we meant.
        let back = ModelDescription::from_xml(&xml).with_context(|| {
            format!(
                "the modelDescription.xml of {} does not read back",
                info.model_identifier
            )
        })?;
        if back != *md {
            bail!(
                "the modelDescription.xml of {} does not read back identically",
                info.model_identifier
            );
        }
        let html = describe::documentation(&info, md);
        let path = out_dir.join(format!("{}.fmu", info.model_identifier));
        write_fmu(&path, &xml, &library, info.model_identifier, &html)?;
        println!(
            "{}  {}  ({} variables, {} states, guid {})",
            path.display(),
            info.model_identifier,
            info.variables.len(),
            info.variables
                .iter()
                .filter(|v| v.derivative_of.is_some())
                .count(),
            md.guid
        );
    }
    // The registry's models, in its order: the one list the end-to-end tests parametrize over
    // (tests/conftest.py).
    let list = out_dir.join("models.txt");
    fs::write(&list, identifiers).with_context(|| format!("cannot write {}", list.display()))?;
    Ok(())
}
