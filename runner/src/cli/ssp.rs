//! `runner export-ssp` and the loading of a system for `runner run`: a scenario TOML, or an SSP
//! (`.ssp` archive, bare `.ssd`) read by [`runner::system::ssp`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use runner::system::Scenario;
use runner::system::ssp::{self, Imported};

#[derive(Args)]
pub struct ExportArgs {
    /// The system to export: a scenario file (TOML) or an SSP.
    scenario: PathBuf,
    /// The SSP archive to write (FMUs inside, parameter values as a .ssv).
    out: PathBuf,
}

/// The system in `path`: an SSP by its extension (.ssp, .ssd), else a scenario TOML. With
/// `verbose`, one line per kind of SSP content the runner ignored.
pub fn load_system(path: &Path, verbose: bool) -> Result<Imported> {
    if !ssp::is_ssp(path) {
        return Ok(Imported {
            scenario: Scenario::from_file(path)?,
            notes: Vec::new(),
            extracted: None,
        });
    }
    let imported = ssp::load(path)?;
    if verbose {
        for note in &imported.notes {
            eprintln!("note: {note}");
        }
    }
    Ok(imported)
}

pub fn export(args: ExportArgs, verbose: bool) -> Result<()> {
    let loaded = load_system(&args.scenario, verbose)?;
    if let Some(parent) = args.out.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create the folder {}", parent.display()))?;
    }
    ssp::export(&loaded.scenario, &args.out)?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
