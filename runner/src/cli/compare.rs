//! `runner compare A.rrd B.rrd ... --output both.rrd`: runs into one file, each its own
//! recording of one application, plus one recording that overlays them (see
//! `runner::record::compare`).

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct CompareArgs {
    /// The recordings (.rrd), one run each, e.g. of one scenario with different parameters.
    #[arg(required = true, num_args = 2..)]
    pub inputs: Vec<PathBuf>,
    /// The file to write (opens in the viewer with `rerun FILE`).
    #[arg(long, short)]
    pub output: PathBuf,
}

/// Writes the runs of `inputs` into `output` and says what it wrote.
#[cfg(feature = "rerun")]
pub fn write(
    inputs: &[PathBuf],
    output: &Path,
    compression: runner::record::Compression,
) -> Result<()> {
    let compared = runner::record::compare(inputs, output, compression)?;
    eprintln!(
        "wrote {}: {} runs of '{}' ({}), overlaid in '{}'",
        output.display(),
        compared.runs.len(),
        compared.application_id,
        compared.runs.join(" | "),
        compared.overlay_application_id
    );
    Ok(())
}

#[cfg(not(feature = "rerun"))]
pub fn write(_inputs: &[PathBuf], output: &Path, _compression: ()) -> Result<()> {
    anyhow::bail!(
        "{}: this runner was built without the `rerun` feature and cannot write recordings",
        output.display()
    )
}
