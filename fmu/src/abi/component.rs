//! What the `extern "C"` layer sees of an instance: the part every instance has whatever its
//! model ([`Common`]: interface, state, logger) and the object-safe [`Component`] trait of its
//! operations, which [`super::instance::Instance`] implements generically over the model.
#![forbid(unsafe_code)]

use super::Status;
use super::logger::{Category, Logger};
use super::snapshot::Snapshot;
use super::state::{Interface, State};

/// What every instance has, whatever its model.
pub struct Common {
    pub interface: Interface,
    pub state: State,
    pub logger: Logger,
}

impl Common {
    /// Whether a message of this status can reach the environment at all: messages with status
    /// fmi2OK are sent only with debug logging on (see [`Logger`]). Per-step paths check it before
    /// formatting a message.
    pub fn may_log(&self, status: Status) -> bool {
        !matches!(status, Status::Ok | Status::Pending) || self.logger.logging_on
    }

    pub fn log(&self, status: Status, function: &str, message: &str) {
        if !self.may_log(status) {
            return;
        }
        self.logger.log(
            status,
            Category::for_status(status),
            &format!("{function}: {message}"),
        )
    }

    /// Logs `message` as an error of `function` and returns fmi2Error.
    pub fn error(&self, function: &str, message: &str) -> Status {
        self.log(Status::Error, function, message);
        Status::Error
    }
}

/// Result of fmi2NewDiscreteStates.
#[derive(Debug, Clone, Copy, Default)]
pub struct DiscreteUpdate {
    pub terminate_simulation: bool,
}

/// Result of fmi2CompletedIntegratorStep.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepCompletion {
    pub enter_event_mode: bool,
    pub terminate_simulation: bool,
}

/// The operations of an instance, called by the C layer after it checked the state machine and
/// the pointers. Every method logs why it fails.
pub trait Component {
    fn common(&self) -> &Common;
    fn common_mut(&mut self) -> &mut Common;
    fn model_identifier(&self) -> &'static str;
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status;
    fn enter_initialization_mode(&mut self) -> Status;
    fn exit_initialization_mode(&mut self) -> Status;
    fn terminate(&mut self) -> Status;
    fn reset(&mut self) -> Status;
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Status;
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Status;
    /// Integer, Boolean, String: our models have no such variables.
    fn no_variables_of_type(&mut self, function: &str, type_name: &str, vr: &[u32]) -> Status;
    fn directional_derivative(
        &mut self,
        unknown: &[u32],
        known: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status;
    fn snapshot(&self) -> Snapshot;
    fn restore(&mut self, snapshot: &Snapshot) -> Status;
    fn serialize(&self, snapshot: &Snapshot) -> Vec<u8>;
    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String>;
    // ModelExchange
    fn number_of_states(&self) -> usize;
    fn number_of_event_indicators(&self) -> usize;
    fn enter_event_mode(&mut self) -> Status;
    fn new_discrete_states(&mut self) -> (Status, DiscreteUpdate);
    fn enter_continuous_time_mode(&mut self) -> Status;
    fn completed_integrator_step(&mut self) -> (Status, StepCompletion);
    fn set_time(&mut self, time: f64) -> Status;
    fn set_continuous_states(&mut self, x: &[f64]) -> Status;
    fn get_derivatives(&mut self, dx: &mut [f64]) -> Status;
    fn get_event_indicators(&mut self, z: &mut [f64]) -> Status;
    fn get_continuous_states(&mut self, x: &mut [f64]) -> Status;
    fn get_nominals(&mut self, x: &mut [f64]) -> Status;
    // CoSimulation
    fn do_step(&mut self, current_communication_point: f64, step_size: f64) -> Status;
    fn last_successful_time(&self) -> f64;
    fn terminated(&self) -> bool;
}
