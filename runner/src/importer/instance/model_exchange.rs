//! The ModelExchange calls of one instance (FMI 2.0 section 3.2): event and continuous-time
//! modes, time and states in, derivatives, event indicators and nominals out.

use super::super::ffi::*;
use super::InProcess;
use crate::importer::{EventInfo, FmiError, StepEvent};

impl InProcess {
    pub fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        let f = self.me("fmi2EnterEventMode")?.enter_event_mode;
        let state = self.state;
        self.simple("fmi2EnterEventMode", f, state)
    }

    pub fn new_discrete_states(&mut self) -> Result<EventInfo, FmiError> {
        const F: &str = "fmi2NewDiscreteStates";
        let f = self.me(F)?.new_discrete_states;
        let mut info = fmi2EventInfo::default();
        let mark = self.guard(F)?;
        // SAFETY: `info` is a valid fmi2EventInfo for the FMU to fill.
        let raw = unsafe { f(self.component, &mut info) };
        self.check(F, mark, raw, false)?;
        Ok(EventInfo {
            new_discrete_states_needed: info.newDiscreteStatesNeeded != fmi2False,
            terminate_simulation: info.terminateSimulation != fmi2False,
            nominals_of_continuous_states_changed: info.nominalsOfContinuousStatesChanged
                != fmi2False,
            values_of_continuous_states_changed: info.valuesOfContinuousStatesChanged != fmi2False,
            next_event_time: (info.nextEventTimeDefined != fmi2False).then_some(info.nextEventTime),
        })
    }

    pub fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        let f = self
            .me("fmi2EnterContinuousTimeMode")?
            .enter_continuous_time_mode;
        let state = self.state;
        self.simple("fmi2EnterContinuousTimeMode", f, state)
    }

    pub fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepEvent, FmiError> {
        const F: &str = "fmi2CompletedIntegratorStep";
        let f = self.me(F)?.completed_integrator_step;
        let mut enter_event_mode = fmi2False;
        let mut terminate_simulation = fmi2False;
        let mark = self.guard(F)?;
        // SAFETY: the two out-pointers point at live locals.
        let raw = unsafe {
            f(
                self.component,
                no_set_fmu_state_prior as fmi2Boolean,
                &mut enter_event_mode,
                &mut terminate_simulation,
            )
        };
        self.check(F, mark, raw, false)?;
        Ok(StepEvent {
            enter_event_mode: enter_event_mode != fmi2False,
            terminate_simulation: terminate_simulation != fmi2False,
        })
    }

    pub fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
        const F: &str = "fmi2SetTime";
        let f = self.me(F)?.set_time;
        let mark = self.guard(F)?;
        // SAFETY: live component, plain value.
        let raw = unsafe { f(self.component, t) };
        self.check(F, mark, raw, false).map(|_| ())
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetContinuousStates";
        let f = self.me(F)?.set_continuous_states;
        self.check_len(F, "continuous states", x.len(), self.number_of_states)?;
        let mark = self.guard(F)?;
        // SAFETY: `x` holds nx = x.len() values, only read.
        let raw = unsafe { f(self.component, x.as_ptr(), x.len()) };
        self.check(F, mark, raw, false).map(|_| ())
    }

    fn get_array(
        &mut self,
        function: &'static str,
        f: GetRealArray,
        what: &str,
        out: &mut [f64],
        expected: usize,
    ) -> Result<(), FmiError> {
        self.check_len(function, what, out.len(), expected)?;
        let mark = self.guard(function)?;
        // SAFETY: `out` has room for the `out.len()` values the FMU is told to write.
        let raw = unsafe { f(self.component, out.as_mut_ptr(), out.len()) };
        self.check(function, mark, raw, false).map(|_| ())
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetContinuousStates";
        let f = self.me(F)?.get_continuous_states;
        let n = self.number_of_states;
        self.get_array(F, f, "continuous states", x, n)
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetDerivatives";
        let f = self.me(F)?.get_derivatives;
        let n = self.number_of_states;
        self.get_array(F, f, "derivatives", dx, n)
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetEventIndicators";
        let f = self.me(F)?.get_event_indicators;
        let n = self.number_of_event_indicators;
        self.get_array(F, f, "event indicators", z, n)
    }

    pub fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetNominalsOfContinuousStates";
        let f = self.me(F)?.get_nominals_of_continuous_states;
        let expected = self.number_of_states;
        self.get_array(F, f, "nominals", n, expected)
    }
}
