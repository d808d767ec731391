//! Instances kept loaded between runs of one system, and the flag that stops a run.
//!
//! A study runs one system many times with different values. Opening the FMU (unzip, dlopen)
//! happens once when the scenario is resolved; [`WarmInstances`] also saves the
//! fmi2Instantiate of every run after the first: the instances of the previous run are put back
//! to their just-instantiated state with fmi2Reset (FMI 2.0 section 2.1.6: "the FMU goes into
//! the same state as if fmi2Instantiate would have been called"), then get the same calls a
//! fresh instance gets. An instance whose run failed is not reused (the standard allows a reset
//! after fmi2Error, but an FMU that just failed is not trusted to forget it): the next run
//! instantiates a new one.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::RunSettings;
use crate::importer::{FmiError, Instance};
use crate::system::graph::{Resolved, UnitSpec};

/// Stops a run at its next output (or communication) point: the run ends with
/// [`crate::system::RunError::Cancelled`], its observers finished with every sample up to there.
/// Clones share the flag (set it from another thread, a signal handler, Python's Ctrl-C).
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    pub fn new() -> Cancel {
        Cancel::default()
    }

    /// Asks every run watching this flag to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Release);
    }

    /// The flag itself, for whoever sets it without a `Cancel` (a signal handler).
    pub fn flag(&self) -> Arc<AtomicBool> {
        self.0.clone()
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }
}

/// The instances of one resolved system (one per unit) kept between runs. Give the same
/// `WarmInstances` to every run of the same [`Resolved`] (see [`super::RunOptions`]); it starts
/// empty and fills at the first run.
#[derive(Debug, Default)]
pub struct WarmInstances {
    kept: Vec<Instance>,
    /// How many instances were created and how many reused (for statistics and tests).
    pub instantiated: u64,
    pub reused: u64,
}

impl WarmInstances {
    pub fn new() -> WarmInstances {
        WarmInstances::default()
    }

    /// The number of instances held now.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    /// One instance per unit: the kept ones reset, new ones where none is kept (or its reset
    /// failed).
    pub(super) fn take(
        &mut self,
        resolved: &Resolved,
        settings: &RunSettings,
    ) -> Result<Vec<Instance>, FmiError> {
        let mut kept = std::mem::take(&mut self.kept);
        if kept.len() != resolved.units.len()
            || kept.iter().zip(&resolved.units).any(|(i, u)| {
                i.name() != u.name
                    || i.interface() != u.interface
                    || i.is_hosted() != (settings.isolate || u.isolate)
            })
        {
            // Not this system's instances (or none yet).
            kept.clear();
        }
        let mut kept = kept.into_iter();
        let mut instances = Vec::with_capacity(resolved.units.len());
        for spec in &resolved.units {
            let reset = kept.next().and_then(|mut i| i.reset().ok().map(|_| i));
            match reset {
                Some(instance) => {
                    self.reused += 1;
                    instances.push(instance);
                }
                None => {
                    self.instantiated += 1;
                    instances.push(instantiate(spec, settings)?);
                }
            }
        }
        Ok(instances)
    }

    /// Keeps the instances of a run for the next one (only when the run did not fail).
    pub(super) fn keep(&mut self, instances: Vec<Instance>, run_succeeded: bool) {
        if run_succeeded {
            self.kept = instances;
        }
    }
}

/// A new instance of one unit (fmi2Instantiate), in a host process of its own when the unit or
/// the settings say so.
pub(super) fn instantiate(spec: &UnitSpec, settings: &RunSettings) -> Result<Instance, FmiError> {
    let hosting = crate::host::HostOptions {
        call_timeout: settings
            .call_timeout
            .map(std::time::Duration::from_secs_f64),
    };
    let isolate = (settings.isolate || spec.isolate).then_some(&hosting);
    spec.fmu
        .instantiate_with(&spec.name, spec.interface, settings.logging, isolate)
}
