//! The subcommands beyond `info`, `simulate` and `run`, one file each: its clap arguments and the
//! function that carries it out over the runner library (no logic of its own beyond the CLI).

pub mod compare;
pub mod isolation;
pub mod linear;
pub mod live;
pub mod ssp;
pub mod sweep;
