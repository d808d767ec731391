//! One FMU instance: generic over the model, behind the object-safe [`Component`] trait so that
//! the `extern "C"` layer never knows which model it drives. No `unsafe` here: the C layer has
//! already turned pointers into slices (checked: `forbid(unsafe_code)`).
#![forbid(unsafe_code)]

use super::Status;
pub use super::component::{Common, Component, DiscreteUpdate, StepCompletion};
use super::snapshot::Snapshot;
use super::state::{Interface, SetRule, State, set_refusal};
use crate::cosim::{Note, StepOutcome, Stepper, start_values};
use crate::dual::Dual;
use crate::model::{Model, Var};
use dopri5::crossed;

pub struct Instance<M: Model> {
    common: Common,
    guid: &'static str,
    /// The values, the time, the integrator and the communication step.
    stepper: Stepper<M>,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: f64,
    terminated: bool,
    last_successful_time: f64,
    /// ModelExchange: the event indicators where the current continuous-time phase began
    /// (fmi2EnterContinuousTimeMode), and a buffer for them at an event.
    z_phase_start: Vec<f64>,
    z_event: Vec<f64>,
    /// ModelExchange: the current event mode was entered from continuous-time mode (a state,
    /// time or step event the importer found), not after initialization.
    event_from_continuous: bool,
    /// Per value reference: where fmi2SetReal may set it (the model's declarations do not
    /// change, so this is computed once).
    set_rules: Vec<SetRule>,
}

/// How close to zero an event indicator must be, relative to its size at the start of the
/// continuous-time phase, to count as at its root when the importer stopped just short of it.
/// An importer locates a root to a few rounding units of time (CVode, our runner), far inside
/// this; a state this close to its bound is at the bound for any tolerance a user can set.
const AT_ROOT: f64 = 1e-9;

impl<M: Model> Instance<M> {
    pub fn new(common: Common, guid: &'static str) -> Instance<M> {
        let start = M::INFO.default_experiment.start_time;
        let tolerance = Self::default_tolerance();
        Instance {
            common,
            guid,
            stepper: Stepper::new(tolerance),
            start_time: start,
            stop_time: None,
            tolerance,
            terminated: false,
            last_successful_time: start,
            z_phase_start: vec![0.0; M::INFO.number_of_event_indicators],
            z_event: vec![0.0; M::INFO.number_of_event_indicators],
            event_from_continuous: false,
            set_rules: M::INFO.variables.iter().map(SetRule::of).collect(),
        }
    }

    /// ModelExchange, at an event entered from continuous-time mode: the first event indicator
    /// that crossed zero since the phase began, or that the importer stopped just short of
    /// (within [`AT_ROOT`]), with its value. Every event indicator of our models bounds the
    /// validity region (`Model::event_indicators`), so its root is where the simulation ends,
    /// whichever side of it the importer's root finder landed on.
    fn indicator_at_root(&mut self) -> Option<(usize, f64)> {
        if !self.event_from_continuous {
            return None;
        }
        M::event_indicators(self.stepper.evaluated(), &mut self.z_event);
        self.z_phase_start
            .iter()
            .zip(&self.z_event)
            .position(|(&before, &now)| {
                let eps = AT_ROOT * before.abs().max(1.0);
                // An indicator that began the phase at its root (a start on the bound) is not
                // taken as the event's cause.
                before.abs() > eps && (crossed(before, now) || now.abs() <= eps)
            })
            .map(|j| (j, self.z_event[j]))
    }

    fn default_tolerance() -> f64 {
        let t = M::INFO.default_experiment.tolerance;
        if t > 0.0 && t.is_finite() { t } else { 1e-6 }
    }

    /// The first value reference in `vrs` that is not one of the model's.
    fn first_unknown(vrs: &[u32]) -> Option<u32> {
        vrs.iter()
            .copied()
            .find(|&vr| vr as usize >= M::INFO.variables.len())
    }

    /// Logs that `vr` is not a value reference of the model; fmi2Error.
    #[cold]
    fn unknown(&self, function: &str, vr: u32) -> Status {
        let n = M::INFO.variables.len();
        self.common.error(
            function,
            &format!(
                "unknown value reference {vr}: {} has {n} Real variables (value references 0..{})",
                M::INFO.model_identifier,
                n.saturating_sub(1)
            ),
        )
    }

    /// The validity of the current values, the warnings it raised logged: `Some(message)`
    /// if the model is outside its validity region.
    fn validity(&mut self, function: &str) -> Option<String> {
        let invalid = self.stepper.check_validity();
        self.log_notes(function);
        invalid
    }

    /// Logs what the stepper noted (validity warnings, event-indicator crossings).
    fn log_notes(&mut self, function: &str) {
        let Instance {
            common, stepper, ..
        } = self;
        for note in stepper.take_notes() {
            match note {
                Note::Warning { t, message } => common.log(
                    Status::Warning,
                    function,
                    &format!("at t = {t} s: {message}"),
                ),
                Note::Crossing { t } => common.log(
                    Status::Ok,
                    function,
                    &format!("event indicator zero crossing at t = {t} s"),
                ),
            }
        }
    }

    /// Why fmi2SetReal refuses `var` in the current state (section 2.2.7, [`set_refusal`]).
    #[cold]
    fn not_settable(&self, var: &Var) -> String {
        let state = self.common.state;
        format!(
            "variable {} (causality {:?}, variability {:?}) cannot be set in state {state}: {}",
            var.name,
            var.causality,
            var.variability,
            set_refusal(var, state).unwrap_or("it cannot be set now")
        )
    }

    fn initialized(&self) -> bool {
        !matches!(
            self.common.state,
            State::Instantiated | State::InitializationMode
        )
    }

    fn reset_values(&mut self) {
        let start = M::INFO.default_experiment.start_time;
        self.start_time = start;
        self.stop_time = None;
        self.tolerance = Self::default_tolerance();
        let values = start_values(M::INFO.variables);
        self.stepper
            .restart(Some(&values), start, self.tolerance, None, false);
        self.terminated = false;
        self.last_successful_time = start;
    }
}

fn check_len(function: &str, what: &str, got: usize, expected: usize) -> Result<(), String> {
    if got == expected {
        Ok(())
    } else {
        Err(format!(
            "{function}: {what} = {got}, but the model has {expected}"
        ))
    }
}

impl<M: Model> Component for Instance<M> {
    fn common(&self) -> &Common {
        &self.common
    }
    fn common_mut(&mut self) -> &mut Common {
        &mut self.common
    }
    fn model_identifier(&self) -> &'static str {
        M::INFO.model_identifier
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status {
        const FN: &str = "fmi2SetupExperiment";
        if !start_time.is_finite() {
            return self
                .common
                .error(FN, &format!("startTime = {start_time} is not finite"));
        }
        if let Some(tol) = tolerance
            && !(tol > 0.0 && tol.is_finite())
        {
            return self.common.error(
                FN,
                &format!("tolerance = {tol} must be positive and finite"),
            );
        }
        if let Some(stop) = stop_time
            && !(stop.is_finite() && stop >= start_time)
        {
            return self.common.error(
                FN,
                &format!("stopTime = {stop} must be finite and >= startTime = {start_time}"),
            );
        }
        self.tolerance = tolerance.unwrap_or_else(Self::default_tolerance);
        let warning_active = self.stepper.warning_active();
        self.stepper
            .restart(None, start_time, self.tolerance, None, warning_active);
        self.start_time = start_time;
        self.last_successful_time = start_time;
        self.stop_time = stop_time;
        Status::Ok
    }

    fn enter_initialization_mode(&mut self) -> Status {
        self.common.state = State::InitializationMode;
        self.stepper.values_changed();
        Status::Ok
    }

    fn exit_initialization_mode(&mut self) -> Status {
        const FN: &str = "fmi2ExitInitializationMode";
        // Parameters and start values are checked here, once all of them are set.
        if let Err(e) = M::check_parameters(self.stepper.values()) {
            return self.common.error(FN, &e.to_string());
        }
        if let Some(message) = self.validity(FN) {
            self.common.log(
                Status::Warning,
                FN,
                &format!("the initial values lie outside the validity region: {message}"),
            );
        }
        self.common.state = match self.common.interface {
            Interface::ModelExchange => State::EventMode,
            Interface::CoSimulation => State::StepComplete,
        };
        Status::Ok
    }

    fn terminate(&mut self) -> Status {
        self.common.state = State::Terminated;
        Status::Ok
    }

    fn reset(&mut self) -> Status {
        self.reset_values();
        self.common.state = State::Instantiated;
        Status::Ok
    }

    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Status {
        if let Some(r) = Self::first_unknown(vr) {
            return self.unknown("fmi2GetReal", r);
        }
        // ModelExchange: states, inputs and parameters are read as set, without evaluating; a
        // master sets inputs after reading them and then reads the derivatives, which need an
        // evaluation after that set anyway. CoSimulation: the next fmi2DoStep starts from
        // evaluated values, so leaving the evaluation to it saves nothing.
        let all = match self.common.interface {
            Interface::ModelExchange => self.stepper.evaluated_for(vr),
            Interface::CoSimulation => self.stepper.evaluated(),
        };
        for (out, &r) in values.iter_mut().zip(vr) {
            *out = all[r as usize];
        }
        Status::Ok
    }

    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Status {
        const FN: &str = "fmi2SetReal";
        // Validate everything first: a refused call changes nothing.
        let state = self.common.state;
        let mut tunable_changed = false;
        for (&r, &value) in vr.iter().zip(values) {
            let rule = match self.set_rules.get(r as usize) {
                Some(&rule) => rule,
                None => return self.unknown(FN, r),
            };
            if !rule.allows(state) {
                let message = self.not_settable(&M::INFO.variables[r as usize]);
                return self.common.error(FN, &message);
            }
            if !value.is_finite() {
                let name = M::INFO.variables[r as usize].name;
                return self.common.error(
                    FN,
                    &format!("{name} = {value} is not allowed: the value must be finite"),
                );
            }
            tunable_changed |= rule.parameter;
        }
        if tunable_changed && self.initialized() {
            // A tunable parameter changed after initialization: check before accepting it.
            let mut trial = self.stepper.values().to_vec();
            for (&r, &value) in vr.iter().zip(values) {
                trial[r as usize] = value;
            }
            if let Err(e) = M::check_parameters(&trial) {
                return self.common.error(FN, &e.to_string());
            }
        }
        // A value set to what it already is (bit for bit) changes nothing (`Stepper::set`).
        for (&r, &value) in vr.iter().zip(values) {
            self.stepper.set(r as usize, value);
        }
        Status::Ok
    }

    fn no_variables_of_type(&mut self, function: &str, type_name: &str, vr: &[u32]) -> Status {
        match vr.first() {
            None => Status::Ok,
            Some(r) => self.common.error(
                function,
                &format!(
                    "unknown value reference {r}: {} has no {type_name} variables",
                    M::INFO.model_identifier
                ),
            ),
        }
    }

    fn directional_derivative(
        &mut self,
        unknown: &[u32],
        known: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status {
        const FN: &str = "fmi2GetDirectionalDerivative";
        if let Some(r) = Self::first_unknown(unknown).or_else(|| Self::first_unknown(known)) {
            return self.unknown(FN, r);
        }
        let mut v: Vec<Dual> = self
            .stepper
            .values()
            .iter()
            .map(|&x| Dual::constant(x))
            .collect();
        for (&r, &dv) in known.iter().zip(dv_known) {
            v[r as usize].du += dv;
        }
        M::evaluate(self.stepper.time(), &mut v);
        for (out, &r) in dv_unknown.iter_mut().zip(unknown) {
            *out = v[r as usize].du;
        }
        Status::Ok
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            model_identifier: M::INFO.model_identifier.to_string(),
            guid: self.guid.to_string(),
            interface: self.common.interface,
            state: self.common.state,
            time: self.stepper.time(),
            start_time: self.start_time,
            stop_time: self.stop_time,
            tolerance: self.tolerance,
            h_next: self.stepper.solver().h_next,
            terminated: self.terminated,
            last_successful_time: self.last_successful_time,
            warning_active: self.stepper.warning_active(),
            values: self.stepper.values().to_vec(),
        }
    }

    fn restore(&mut self, s: &Snapshot) -> Status {
        const FN: &str = "fmi2SetFMUstate";
        if s.model_identifier != M::INFO.model_identifier || s.guid != self.guid {
            return self.common.error(
                FN,
                &format!(
                    "the FMU state belongs to {} (guid {}), not to {} (guid {})",
                    s.model_identifier,
                    s.guid,
                    M::INFO.model_identifier,
                    self.guid
                ),
            );
        }
        if s.interface != self.common.interface || s.values.len() != self.stepper.values().len() {
            return self.common.error(
                FN,
                &format!(
                    "the FMU state was taken from a {} instance with {} values; this is a {} instance with {}",
                    s.interface.name(),
                    s.values.len(),
                    self.common.interface.name(),
                    self.stepper.values().len()
                ),
            );
        }
        self.stepper.restart(
            Some(&s.values),
            s.time,
            s.tolerance,
            s.h_next,
            s.warning_active,
        );
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.tolerance = s.tolerance;
        self.terminated = s.terminated;
        self.last_successful_time = s.last_successful_time;
        self.common.state = s.state;
        Status::Ok
    }

    fn serialize(&self, snapshot: &Snapshot) -> Vec<u8> {
        snapshot.to_bytes()
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String> {
        let s = Snapshot::from_bytes(bytes)?;
        if s.model_identifier != M::INFO.model_identifier || s.guid != self.guid {
            return Err(format!(
                "the serialized FMU state belongs to {} (guid {}), not to {} (guid {})",
                s.model_identifier,
                s.guid,
                M::INFO.model_identifier,
                self.guid
            ));
        }
        if s.values.len() != self.stepper.values().len() {
            return Err(format!(
                "the serialized FMU state holds {} values; {} has {}",
                s.values.len(),
                M::INFO.model_identifier,
                self.stepper.values().len()
            ));
        }
        Ok(s)
    }

    fn number_of_states(&self) -> usize {
        self.stepper.state_vrs().len()
    }

    fn number_of_event_indicators(&self) -> usize {
        M::INFO.number_of_event_indicators
    }

    fn enter_event_mode(&mut self) -> Status {
        self.event_from_continuous = self.common.state == State::ContinuousTimeMode;
        self.common.state = State::EventMode;
        Status::Ok
    }

    fn new_discrete_states(&mut self) -> (Status, DiscreteUpdate) {
        const FN: &str = "fmi2NewDiscreteStates";
        let t = self.stepper.time();
        // A validity region left ends the simulation at this event (the crossing). So does an
        // event at a validity indicator's root (section 3.1: the event is its sign change),
        // where the importer may have stopped a rounding error short and the values are valid.
        let why = match self.validity(FN) {
            Some(message) => Some(format!(
                "the model left its validity region at t = {t} s: {message}"
            )),
            None => self.indicator_at_root().map(|(j, z)| {
                format!(
                    "event indicator {j} = {z:e} is at its root at t = {t} s: the model reaches the bound of its validity region"
                )
            }),
        };
        let mut update = DiscreteUpdate::default();
        if let Some(why) = why {
            update.terminate_simulation = true;
            self.terminated = true;
            self.common.log(
                Status::Warning,
                FN,
                &format!("{why}; terminateSimulation = fmi2True"),
            );
        }
        (Status::Ok, update)
    }

    fn enter_continuous_time_mode(&mut self) -> Status {
        M::event_indicators(self.stepper.evaluated(), &mut self.z_phase_start);
        self.event_from_continuous = false;
        self.common.state = State::ContinuousTimeMode;
        Status::Ok
    }

    fn completed_integrator_step(&mut self) -> (Status, StepCompletion) {
        const FN: &str = "fmi2CompletedIntegratorStep";
        let mut completion = StepCompletion::default();
        if self.validity(FN).is_some() {
            // Let the event iteration (fmi2NewDiscreteStates) report the termination.
            completion.enter_event_mode = true;
        }
        (Status::Ok, completion)
    }

    fn set_time(&mut self, time: f64) -> Status {
        if !time.is_finite() {
            return self
                .common
                .error("fmi2SetTime", &format!("time = {time} is not finite"));
        }
        self.stepper.set_time(time);
        Status::Ok
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Status {
        const FN: &str = "fmi2SetContinuousStates";
        let state_vrs = self.stepper.state_vrs();
        if let Err(e) = check_len(FN, "nx", x.len(), state_vrs.len()) {
            return self.common.error(FN, &e);
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = M::INFO.variables[state_vrs[i] as usize].name;
            return self
                .common
                .error(FN, &format!("x[{i}] ({name}) = {} is not finite", x[i]));
        }
        self.stepper.set_states(x);
        Status::Ok
    }

    fn get_derivatives(&mut self, dx: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetDerivatives";
        if let Err(e) = check_len(FN, "nx", dx.len(), self.stepper.derivative_vrs().len()) {
            return self.common.error(FN, &e);
        }
        self.stepper.evaluated();
        let (all, vrs) = (self.stepper.values(), self.stepper.derivative_vrs());
        for (out, &vr) in dx.iter_mut().zip(vrs) {
            *out = all[vr as usize];
        }
        Status::Ok
    }

    fn get_event_indicators(&mut self, z: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetEventIndicators";
        if let Err(e) = check_len(FN, "ni", z.len(), M::INFO.number_of_event_indicators) {
            return self.common.error(FN, &e);
        }
        M::event_indicators(self.stepper.evaluated(), z);
        Status::Ok
    }

    fn get_continuous_states(&mut self, x: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetContinuousStates";
        if let Err(e) = check_len(FN, "nx", x.len(), self.stepper.state_vrs().len()) {
            return self.common.error(FN, &e);
        }
        let (all, vrs) = (self.stepper.values(), self.stepper.state_vrs());
        for (out, &vr) in x.iter_mut().zip(vrs) {
            *out = all[vr as usize];
        }
        Status::Ok
    }

    fn get_nominals(&mut self, x: &mut [f64]) -> Status {
        const FN: &str = "fmi2GetNominalsOfContinuousStates";
        if let Err(e) = check_len(FN, "nx", x.len(), self.stepper.state_vrs().len()) {
            return self.common.error(FN, &e);
        }
        x.copy_from_slice(self.stepper.nominals());
        Status::Ok
    }

    fn do_step(&mut self, t: f64, h: f64) -> Status {
        const FN: &str = "fmi2DoStep";
        if !(h > 0.0 && h.is_finite()) {
            return self.common.error(
                FN,
                &format!("communicationStepSize = {h} must be positive and finite"),
            );
        }
        if !t.is_finite() {
            return self.common.error(
                FN,
                &format!("currentCommunicationPoint = {t} is not finite"),
            );
        }
        // The master's communication point must be where the last step ended (section 4.2.2).
        let time = self.stepper.time();
        let slack = 1e-9 * time.abs().max(h).max(1.0);
        if (t - time).abs() > slack {
            return self.common.error(
                FN,
                &format!(
                    "currentCommunicationPoint = {t} s does not match the time of the FMU, {time} s"
                ),
            );
        }
        let t_end = t + h;
        if let Some(stop) = self.stop_time
            && t_end > stop + 1e-9 * stop.abs().max(1.0)
        {
            return self.common.error(
                FN,
                &format!("the step to t = {t_end} s goes past the stop time {stop} s set in fmi2SetupExperiment"),
            );
        }
        self.stepper.note_crossings = self.common.may_log(Status::Ok);
        let outcome = self.stepper.do_step(t, h);
        self.log_notes(FN);
        match outcome {
            StepOutcome::Completed => {
                self.last_successful_time = self.stepper.time();
                Status::Ok
            }
            StepOutcome::LeftValidity { t, message } => {
                // Section 4.2.3: fmi2Discard with fmi2Terminated true ends the simulation at
                // the last successful time.
                self.last_successful_time = t;
                self.terminated = true;
                self.common.state = State::StepFailed;
                self.common.log(
                    Status::Discard,
                    FN,
                    &format!("the model left its validity region at t = {t} s: {message}; the simulation ends here"),
                );
                Status::Discard
            }
            StepOutcome::Failed(e) => {
                self.common.state = State::Error;
                self.common
                    .error(FN, &format!("the integrator failed: {e}"))
            }
        }
    }

    fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    fn terminated(&self) -> bool {
        self.terminated
    }
}

#[cfg(test)]
#[path = "instance_tests.rs"]
mod tests;
