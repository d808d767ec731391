//! The runner: load FMI 2.0 FMUs from any tool, connect them, simulate, record.
//!
//! Data flows one way: scenario -> system (instances + connection graph) -> master algorithm
//! steps the instances -> observers record.
//!
//! - [`importer`]: opening an archive safely, loading the shared library, the safe instance API.
//! - [`host`]: isolation, an instance in a child process of its own behind shared memory.
//! - [`solve`]: the ModelExchange integrators and event location.
//! - [`system`]: scenario files, the connection graph and its ordering, the master algorithms.
//! - [`record`]: observers (Rerun recording, CSV, in memory).
//! - [`linear`]: linearisation (A, B, C, D), poles, LQR gains.
//!
//! `unsafe` code is denied everywhere but in the importer's FFI modules (`ffi`, `library`,
//! `instance`, `logger`), which allow it explicitly.
#![deny(unsafe_code)]
//! - [`study`]: sweeps over samples of parameters on several threads with warm instances.

pub mod host;
pub mod importer;
pub mod linear;
pub mod record;
pub mod solve;
pub mod study;
pub mod system;

/// A pair of 64-byte cache lines [bytes], the granule of what must not share a line with memory
/// another core writes (the adjacent-line prefetcher fetches lines in pairs): the memory
/// `allocateMemory` gives FMUs, the log environment of an instance and the parallel master's
/// per-thread state (`#[repr(align(128))]` there, a literal the compiler requires; their tests
/// check it against this).
pub(crate) const LINE_PAIR: usize = 128;
