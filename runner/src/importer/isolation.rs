//! The instance the master drives: in this process ([`InProcess`]) or in a host process of its
//! own ([`HostedInstance`], see [`crate::host`]). Both have the same calls with the same
//! results, bit for bit: values cross the channel as their bytes.

use super::{
    BooleanRef, EventInfo, FmiError, Fmu, InProcess, IntegerRef, Interface, LogMessage, RealRef,
    StepEvent, StepResult, StringRef,
};
use crate::host::{HostOptions, HostedInstance};

/// One live FMU instance, in process or isolated.
#[derive(Debug)]
pub enum Instance {
    InProcess(InProcess),
    /// Boxed: the channel's buffers and the child handle make it several times the size of an
    /// instance in process.
    Hosted(Box<HostedInstance>),
}

impl Fmu {
    /// Create an instance in this process (`fmi2Instantiate`, section 2.1.5), with the GUID from
    /// modelDescription.xml and the extracted `resources` folder as a file:// URI.
    ///
    /// `logging_on` is fmi2Instantiate's `loggingOn` (the FMU's debug logging). It is also on
    /// whenever [`set_verbose`](super::set_verbose) is: verbose output is there to show the
    /// FMU's messages, and some FMUs (PythonFMU exports) log nothing at all without it.
    pub fn instantiate(
        &self,
        instance_name: &str,
        interface: Interface,
        logging_on: bool,
    ) -> Result<Instance, FmiError> {
        self.instantiate_in_process(instance_name, interface, logging_on)
            .map(Instance::InProcess)
    }

    /// [`Fmu::instantiate`], in a host process of its own when `isolate` is given.
    pub fn instantiate_with(
        &self,
        instance_name: &str,
        interface: Interface,
        logging_on: bool,
        isolate: Option<&HostOptions>,
    ) -> Result<Instance, FmiError> {
        match isolate {
            None => self.instantiate(instance_name, interface, logging_on),
            Some(options) => {
                HostedInstance::start(self, instance_name, interface, logging_on, options)
                    .map(|h| Instance::Hosted(Box::new(h)))
            }
        }
    }
}

/// Forwards each method to the variant's own.
macro_rules! forward {
    ($( $(#[$doc:meta])* fn $name:ident(&mut self $(, $arg:ident: $ty:ty)*) -> $ret:ty; )*) => {
        $(
            $(#[$doc])*
            #[inline]
            pub fn $name(&mut self $(, $arg: $ty)*) -> $ret {
                match self {
                    Instance::InProcess(i) => i.$name($($arg),*),
                    Instance::Hosted(h) => h.$name($($arg),*),
                }
            }
        )*
    };
}

impl Instance {
    pub fn name(&self) -> &str {
        match self {
            Instance::InProcess(i) => i.name(),
            Instance::Hosted(h) => h.name(),
        }
    }

    pub fn interface(&self) -> Interface {
        match self {
            Instance::InProcess(i) => i.interface(),
            Instance::Hosted(h) => h.interface(),
        }
    }

    /// The FMU's recent messages (at most the last 64), oldest first.
    pub fn last_messages(&self) -> Vec<LogMessage> {
        match self {
            Instance::InProcess(i) => i.last_messages(),
            Instance::Hosted(h) => h.last_messages(),
        }
    }

    /// Whether the FMU can get and set its state (canGetAndSetFMUstate, and the functions).
    pub fn can_get_and_set_state(&self) -> bool {
        match self {
            Instance::InProcess(i) => i.can_get_and_set_state(),
            Instance::Hosted(h) => h.can_get_and_set_state(),
        }
    }

    /// Whether the FMU's library exports fmi2GetDirectionalDerivative.
    pub fn has_directional_derivative(&self) -> bool {
        match self {
            Instance::InProcess(i) => i.has_directional_derivative(),
            Instance::Hosted(h) => h.has_directional_derivative(),
        }
    }

    /// The communication points a CoSimulation master will step this instance through, with
    /// the same reads after each, nothing set in between (see [`crate::host::StepPlan`]): a
    /// hosted instance then steps ahead in chunks; one in process ignores it.
    pub fn plan_steps(&mut self, plan: crate::host::StepPlan) {
        if let Instance::Hosted(h) = self {
            h.plan_steps(plan);
        }
    }

    /// Whether the instance lives in a host process of its own.
    pub fn is_hosted(&self) -> bool {
        matches!(self, Instance::Hosted(_))
    }

    forward! {
        /// `fmi2SetupExperiment`: `tolerance` and `stop` are "defined" when `Some`.
        fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError>;
        fn enter_initialization_mode(&mut self) -> Result<(), FmiError>;
        fn exit_initialization_mode(&mut self) -> Result<(), FmiError>;
        fn terminate(&mut self) -> Result<(), FmiError>;
        fn reset(&mut self) -> Result<(), FmiError>;
        /// `fmi2SetDebugLogging` for the given categories (all when empty).
        fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError>;
        fn get_real(&mut self, vrs: &[RealRef], out: &mut [f64]) -> Result<(), FmiError>;
        fn set_real(&mut self, vrs: &[RealRef], values: &[f64]) -> Result<(), FmiError>;
        fn get_integer(&mut self, vrs: &[IntegerRef], out: &mut [i32]) -> Result<(), FmiError>;
        fn set_integer(&mut self, vrs: &[IntegerRef], values: &[i32]) -> Result<(), FmiError>;
        fn get_boolean(&mut self, vrs: &[BooleanRef], out: &mut [bool]) -> Result<(), FmiError>;
        fn set_boolean(&mut self, vrs: &[BooleanRef], values: &[bool]) -> Result<(), FmiError>;
        fn get_string(&mut self, vrs: &[StringRef]) -> Result<Vec<String>, FmiError>;
        fn set_string(&mut self, vrs: &[StringRef], values: &[&str]) -> Result<(), FmiError>;
        fn enter_event_mode(&mut self) -> Result<(), FmiError>;
        fn new_discrete_states(&mut self) -> Result<EventInfo, FmiError>;
        fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError>;
        fn completed_integrator_step(&mut self, no_set_fmu_state_prior: bool) -> Result<StepEvent, FmiError>;
        fn set_time(&mut self, t: f64) -> Result<(), FmiError>;
        fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError>;
        fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError>;
        fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError>;
        fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError>;
        fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), FmiError>;
        /// Saves the FMU's state (fmi2GetFMUstate), one per instance, kept where the instance is.
        fn save_state(&mut self) -> Result<(), FmiError>;
        /// Puts the FMU back into the state saved last (fmi2SetFMUstate).
        fn restore_state(&mut self) -> Result<(), FmiError>;
        /// `fmi2GetDirectionalDerivative`: `dv_unknown = J dv_known` at the current point.
        fn get_directional_derivative(&mut self, unknown: &[RealRef], known: &[RealRef], dv_known: &[f64], dv_unknown: &mut [f64]) -> Result<(), FmiError>;
        /// `fmi2DoStep` from `t` over `h`; fmi2Discard is a value (see [`StepResult`]).
        fn do_step(&mut self, t: f64, h: f64, no_set_fmu_state_prior: bool) -> Result<StepResult, FmiError>;
    }
}
