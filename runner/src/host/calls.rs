//! The FMI calls of a hosted instance: the same signatures as the in-process instance
//! ([`crate::importer::InProcess`]), each encoded into the batch (see [`super::wire`]).
//!
//! Sets, `fmi2SetTime` and `fmi2SetContinuousStates` are queued (they return nothing but their
//! status); every other call sends the batch and waits for its answer.

use super::HostedInstance;
use super::plan::Values;
use super::wire::{Malformed, Put, Reader, op};
use crate::importer::{
    BooleanRef, EventInfo, FmiError, IntegerRef, RealRef, Status, StepEvent, StepResult, StringRef,
    check_len,
};

impl HostedInstance {
    fn malformed(&self, function: &'static str) -> impl Fn(Malformed) -> FmiError + '_ {
        move |Malformed| FmiError {
            instance: self.name().to_owned(),
            function,
            status: Status::Fatal,
            messages: vec!["the host's answer is malformed (a bug in the runner)".to_owned()],
            crashed: false,
        }
    }

    /// Copies the values of a planned read into `out` (other values: a bug in the runner).
    fn fill<T: Copy>(
        &self,
        function: &'static str,
        values: Option<Vec<T>>,
        out: &mut [T],
    ) -> Result<(), FmiError> {
        match values {
            Some(v) if v.len() == out.len() => {
                out.copy_from_slice(&v);
                Ok(())
            }
            _ => Err(self.malformed(function)(Malformed)),
        }
    }

    /// A call without arguments or results, sent now.
    fn plain(&mut self, code: u8) -> Result<(), FmiError> {
        self.push(code);
        self.call().map(|_| ())
    }

    /// Sends the batch and decodes the last call's results with `decode`.
    fn call_with<T>(
        &mut self,
        function: &'static str,
        decode: impl FnOnce(&mut Reader<'_>) -> Result<T, Malformed>,
    ) -> Result<T, FmiError> {
        let decoded = {
            let mut r = self.call()?;
            decode(&mut r)
        };
        decoded.map_err(self.malformed(function))
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), FmiError> {
        let b = self.push(op::SETUP_EXPERIMENT);
        b.put_bool(tolerance.is_some());
        b.put_f64(tolerance.unwrap_or(0.0));
        b.put_f64(start);
        b.put_bool(stop.is_some());
        b.put_f64(stop.unwrap_or(0.0));
        self.call().map(|_| ())
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.plain(op::ENTER_INITIALIZATION_MODE)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.plain(op::EXIT_INITIALIZATION_MODE)
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        self.plain(op::TERMINATE)
    }

    pub fn reset(&mut self) -> Result<(), FmiError> {
        self.plain(op::RESET)
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        let b = self.push(op::SET_DEBUG_LOGGING);
        b.put_bool(on);
        b.put_strs(categories);
        self.call().map(|_| ())
    }

    pub fn get_real(&mut self, vrs: &[RealRef], out: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetReal";
        check_len(self.name(), F, "output buffer", out.len(), vrs.len())?;
        if let Some(values) = self.planned_read(op::GET_REAL, vrs.iter().map(|v| v.0)) {
            let values = match values? {
                Values::Real(v) => Some(v),
                _ => None,
            };
            return self.fill(F, values, out);
        }
        if self.read_ahead(vrs, out) {
            return Ok(());
        }
        self.push(op::GET_REAL).put_u32s(vrs.iter().map(|v| v.0));
        self.call_with(F, |r| r.f64s_to(out))
    }

    pub fn set_real(&mut self, vrs: &[RealRef], values: &[f64]) -> Result<(), FmiError> {
        check_len(
            self.name(),
            "fmi2SetReal",
            "values",
            values.len(),
            vrs.len(),
        )?;
        let b = self.push(op::SET_REAL);
        b.put_u32s(vrs.iter().map(|v| v.0));
        b.put_f64s(values);
        self.queued()
    }

    pub fn get_integer(&mut self, vrs: &[IntegerRef], out: &mut [i32]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetInteger";
        check_len(self.name(), F, "output buffer", out.len(), vrs.len())?;
        if let Some(values) = self.planned_read(op::GET_INTEGER, vrs.iter().map(|v| v.0)) {
            let values = match values? {
                Values::Integer(v) => Some(v),
                _ => None,
            };
            return self.fill(F, values, out);
        }
        self.push(op::GET_INTEGER).put_u32s(vrs.iter().map(|v| v.0));
        self.call_with(F, |r| r.i32s_to(out))
    }

    pub fn set_integer(&mut self, vrs: &[IntegerRef], values: &[i32]) -> Result<(), FmiError> {
        check_len(
            self.name(),
            "fmi2SetInteger",
            "values",
            values.len(),
            vrs.len(),
        )?;
        let b = self.push(op::SET_INTEGER);
        b.put_u32s(vrs.iter().map(|v| v.0));
        b.put_i32s(values);
        self.queued()
    }

    pub fn get_boolean(&mut self, vrs: &[BooleanRef], out: &mut [bool]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetBoolean";
        check_len(self.name(), F, "output buffer", out.len(), vrs.len())?;
        if let Some(values) = self.planned_read(op::GET_BOOLEAN, vrs.iter().map(|v| v.0)) {
            let values = match values? {
                Values::Boolean(v) => Some(v),
                _ => None,
            };
            return self.fill(F, values, out);
        }
        self.push(op::GET_BOOLEAN).put_u32s(vrs.iter().map(|v| v.0));
        self.call_with(F, |r| r.bools_to(out))
    }

    pub fn set_boolean(&mut self, vrs: &[BooleanRef], values: &[bool]) -> Result<(), FmiError> {
        check_len(
            self.name(),
            "fmi2SetBoolean",
            "values",
            values.len(),
            vrs.len(),
        )?;
        let b = self.push(op::SET_BOOLEAN);
        b.put_u32s(vrs.iter().map(|v| v.0));
        b.put_bools(values);
        self.queued()
    }

    pub fn get_string(&mut self, vrs: &[StringRef]) -> Result<Vec<String>, FmiError> {
        self.push(op::GET_STRING).put_u32s(vrs.iter().map(|v| v.0));
        self.call_with("fmi2GetString", |r| r.strings())
    }

    pub fn set_string(&mut self, vrs: &[StringRef], values: &[&str]) -> Result<(), FmiError> {
        check_len(
            self.name(),
            "fmi2SetString",
            "values",
            values.len(),
            vrs.len(),
        )?;
        let b = self.push(op::SET_STRING);
        b.put_u32s(vrs.iter().map(|v| v.0));
        b.put_strs(values);
        self.queued()
    }

    /// fmi2GetFMUstate; the state stays in the host, one per instance as in process.
    pub fn save_state(&mut self) -> Result<(), FmiError> {
        self.plain(op::SAVE_STATE)
    }

    /// fmi2SetFMUstate of the state saved last (in the host).
    pub fn restore_state(&mut self) -> Result<(), FmiError> {
        self.plain(op::RESTORE_STATE)
    }

    pub fn get_directional_derivative(
        &mut self,
        unknown: &[RealRef],
        known: &[RealRef],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        check_len(self.name(), F, "seed", dv_known.len(), known.len())?;
        check_len(
            self.name(),
            F,
            "result buffer",
            dv_unknown.len(),
            unknown.len(),
        )?;
        let b = self.push(op::GET_DIRECTIONAL_DERIVATIVE);
        b.put_u32s(unknown.iter().map(|v| v.0));
        b.put_u32s(known.iter().map(|v| v.0));
        b.put_f64s(dv_known);
        self.call_with(F, |r| r.f64s_to(dv_unknown))
    }

    pub fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        self.plain(op::ENTER_EVENT_MODE)
    }

    pub fn new_discrete_states(&mut self) -> Result<EventInfo, FmiError> {
        self.push(op::NEW_DISCRETE_STATES);
        self.call_with("fmi2NewDiscreteStates", |r| {
            let info = EventInfo {
                new_discrete_states_needed: r.bool()?,
                terminate_simulation: r.bool()?,
                nominals_of_continuous_states_changed: r.bool()?,
                values_of_continuous_states_changed: r.bool()?,
                next_event_time: None,
            };
            let (defined, t) = (r.bool()?, r.f64()?);
            Ok(EventInfo {
                next_event_time: defined.then_some(t),
                ..info
            })
        })
    }

    pub fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        self.plain(op::ENTER_CONTINUOUS_TIME_MODE)
    }

    pub fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepEvent, FmiError> {
        self.push(op::COMPLETED_INTEGRATOR_STEP)
            .put_bool(no_set_fmu_state_prior);
        self.call_with("fmi2CompletedIntegratorStep", |r| {
            Ok(StepEvent {
                enter_event_mode: r.bool()?,
                terminate_simulation: r.bool()?,
            })
        })
    }

    pub fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
        self.push(op::SET_TIME).put_f64(t);
        self.queued()
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
        self.push(op::SET_CONTINUOUS_STATES).put_f64s(x);
        self.queued()
    }

    fn get_array(&mut self, code: u8, out: &mut [f64]) -> Result<(), FmiError> {
        self.push(code).put_u32(out.len() as u32);
        self.call_with(super::wire::function_name(code), |r| r.f64s_to(out))
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
        self.get_array(op::GET_CONTINUOUS_STATES, x)
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        self.get_array(op::GET_DERIVATIVES, dx)
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
        self.get_array(op::GET_EVENT_INDICATORS, z)
    }

    pub fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), FmiError> {
        self.get_array(op::GET_NOMINALS, n)
    }

    pub fn do_step(
        &mut self,
        t: f64,
        h: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepResult, FmiError> {
        self.start_do_step(t, h, no_set_fmu_state_prior)?;
        self.finish_do_step()
    }

    /// The first half of [`do_step`](Self::do_step): sends the step (with the queued calls)
    /// and returns at once, so that many hosts step at the same time (a planned step is
    /// taken from the plan, see [`super::plan`]).
    pub fn start_do_step(
        &mut self,
        t: f64,
        h: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<(), FmiError> {
        if let Some(result) = self.planned_step(t, h, no_set_fmu_state_prior) {
            self.planned_result = Some(result);
            return Ok(());
        }
        let b = self.push(op::DO_STEP);
        b.put_f64(t);
        b.put_f64(h);
        b.put_bool(no_set_fmu_state_prior);
        self.queue_read_ahead();
        self.send()
    }

    /// The second half of [`do_step`](Self::do_step): waits for the step's answer.
    pub fn finish_do_step(&mut self) -> Result<StepResult, FmiError> {
        if let Some(result) = self.planned_result.take() {
            return result;
        }
        let at = self.receive()?;
        let mut r = Reader::new(&self.response_bytes()[at..]);
        let decoded = r.step();
        let at = at + r.position();
        let step = decoded.map_err(self.malformed("fmi2DoStep"))?;
        let response = std::mem::take(self.response_mut());
        self.finish_read_ahead(&mut Reader::new(&response[at..]));
        *self.response_mut() = response;
        Ok(step)
    }
}
