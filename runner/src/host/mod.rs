//! Isolation: an FMU instance in a child process, so that a crashing FMU costs only itself.
//!
//! The runner binary has a hidden mode, `runner __host ...` ([`serve`]), in which it loads the
//! FMU and serves one instance; another program can serve the same way by calling [`serve`]
//! (the Python package's interpreter: see [`set_program_with_args`]). The runner talks to it through shared memory ([`shm`]: a mapped
//! region and a futex handshake, no socket), in batches of calls ([`wire`]); the runner's side
//! is [`HostedInstance`], which the master sees through [`crate::importer::Instance`] like an
//! instance in process. A host that dies (a fatal signal, an exit) or overruns the call timeout
//! becomes an error naming the instance, the function and the cause; the run ends cleanly with
//! every sample before it recorded.
//!
//! [`plan`]: the steps of an instance nothing feeds, run a chunk per round trip.
//!
//! [`parallel`]: stepping the instances of a Jacobi master on several cores at once.

mod calls;
mod child;
mod client;
pub mod parallel;
mod plan;
// The mmap / futex / exec edge: the only module of `host` allowed `unsafe` code (each block
// with its SAFETY comment).
#[allow(unsafe_code)]
mod shm;
mod wire;

pub use child::serve;
pub use client::{HostOptions, HostedInstance, set_program, set_program_with_args};
pub use plan::{PlanStats, StepPlan, stats};

/// The argument that starts the host mode of the runner binary.
pub const HOST_MODE: &str = "__host";
