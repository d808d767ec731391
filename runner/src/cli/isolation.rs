//! `--isolate`, `--call-timeout` and `--jobs` of `simulate` and `run` (see runner::host).

use clap::Args;

use runner::system::RunSettings;

#[derive(Args, Debug, Clone, Default)]
pub struct IsolationArgs {
    /// Run every FMU instance in a host process of its own: an FMU that crashes (a fatal
    /// signal, exit(), a hang past --call-timeout) ends the run with an error naming the
    /// instance, the function and the simulation time, and every sample before it is recorded.
    #[arg(long)]
    pub isolate: bool,
    /// With --isolate (or `isolate` in the scenario): a call into an FMU that does not return
    /// within SECONDS ends its host and fails the run (default: no limit).
    #[arg(long, value_name = "SECONDS")]
    pub call_timeout: Option<f64>,
    /// Jacobi master: step the instances on N threads (results are those of one thread, bit
    /// for bit). Default 1, or every core with `parallel = true` in the scenario.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

impl IsolationArgs {
    /// The command line over the scenario's settings.
    pub fn apply(&self, settings: &mut RunSettings) -> anyhow::Result<()> {
        settings.isolate_with(self.isolate, self.call_timeout);
        if let Some(n) = self.jobs {
            settings.jobs = n;
        }
        settings
            .check()
            .map_err(|m| anyhow::anyhow!("--call-timeout / --jobs: {m}"))
    }
}
