//! The options of `simulate` and `run` for watching a run live: `--real-time [FACTOR]`,
//! `--connect [ADDR]`, `--spawn`, and `--set NAME=VALUE` (what differs from the scenario, which
//! also names the recording).

use clap::Args;

#[derive(Args, Debug, Clone, Default)]
pub struct LiveArgs {
    /// Pace the run against the wall clock at FACTOR x real time (default 1): each output point
    /// waits for start + (t - t0) / FACTOR. Overrides the scenario's `real_time`.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
    pub real_time: Option<f64>,
    /// Stream the recording to a running Rerun viewer at ADDR (HOST:PORT or
    /// rerun+http://HOST:PORT/proxy; default rerun+http://127.0.0.1:9876/proxy, where `rerun`
    /// listens). With --rrd/--output too, the file is written all the same; a viewer that is not
    /// there or goes away is a warning.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub connect: Option<String>,
    /// Start the Rerun viewer (`rerun` from PATH) and stream the recording to it; on the port
    /// of --connect's address if given, else on 9876 (a viewer already listening there is used).
    #[arg(long)]
    pub spawn: bool,
}

#[cfg(feature = "rerun")]
impl LiveArgs {
    pub fn viewer(&self) -> anyhow::Result<Option<runner::record::Viewer>> {
        use runner::record::Viewer;
        Ok(match (&self.connect, self.spawn) {
            (None, true) => Some(Viewer::Spawn {
                port: Viewer::DEFAULT_PORT,
            }),
            (Some(address), true) => Some(Viewer::Spawn {
                port: Viewer::url(address)?.origin.port,
            }),
            (Some(address), false) => Some(Viewer::Connect(address.clone())),
            (None, false) => None,
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_default_address_is_rerun_s() {
        // clap needs a literal; it must stay the SDK's own default.
        #[cfg(feature = "rerun")]
        assert_eq!(
            runner::record::Viewer::DEFAULT_ADDRESS,
            "rerun+http://127.0.0.1:9876/proxy"
        );
    }
}
