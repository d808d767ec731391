//! The instance state machine of FMI 2.0 (ModelExchange: section 3.2.3; CoSimulation: section
//! 4.2.4). Each function has a mask of the states it may be called in; a call outside its mask is
//! refused with fmi2Error and a message naming the function and the state.
//!
//! Variables have such masks too ([`SetRule`]): the states in which fmi2SetReal may change each
//! one (section 2.2.7), computed once per instance, so that a call checks one bit per value.
#![forbid(unsafe_code)]

use crate::model::Var;
use model_description::{Causality, Initial, Variability};
use std::fmt;

/// Which interface an instance was instantiated for (`fmi2Type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

impl Interface {
    pub fn name(self) -> &'static str {
        match self {
            Interface::ModelExchange => "ModelExchange",
            Interface::CoSimulation => "CoSimulation",
        }
    }
}

/// The states of the FMI 2.0 state machines (both interfaces), one bit each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum State {
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    /// ModelExchange only.
    EventMode = 1 << 3,
    /// ModelExchange only.
    ContinuousTimeMode = 1 << 4,
    /// CoSimulation only ("slaveInitialized" / step complete).
    StepComplete = 1 << 5,
    /// CoSimulation only (an asynchronous fmi2DoStep returned fmi2Pending; never happens here).
    StepInProgress = 1 << 6,
    /// CoSimulation only (fmi2DoStep returned fmi2Discard).
    StepFailed = 1 << 7,
    /// CoSimulation only (fmi2CancelStep).
    StepCanceled = 1 << 8,
    Terminated = 1 << 9,
    Error = 1 << 10,
    Fatal = 1 << 11,
}

impl State {
    pub const fn bit(self) -> u32 {
        self as u32
    }

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::EventMode => "EventMode",
            State::ContinuousTimeMode => "ContinuousTimeMode",
            State::StepComplete => "StepComplete",
            State::StepInProgress => "StepInProgress",
            State::StepFailed => "StepFailed",
            State::StepCanceled => "StepCanceled",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    /// Every state, in the order of their bits.
    pub const ALL: [State; 11] = [
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::ContinuousTimeMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub fn from_bits(bits: u32) -> Option<State> {
        State::ALL.into_iter().find(|s| s.bit() == bits)
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

const INST: u32 = State::Instantiated.bit();
const INIT: u32 = State::InitializationMode.bit();
const EVENT: u32 = State::EventMode.bit();
const CONT: u32 = State::ContinuousTimeMode.bit();
const DONE: u32 = State::StepComplete.bit();
const PROG: u32 = State::StepInProgress.bit();
const FAIL: u32 = State::StepFailed.bit();
const CANC: u32 = State::StepCanceled.bit();
const TERM: u32 = State::Terminated.bit();
const ERR: u32 = State::Error.bit();
const FATAL: u32 = State::Fatal.bit();

/// Every state of a living instance except Fatal and StepInProgress.
const ALIVE: u32 = INST | INIT | EVENT | CONT | DONE | FAIL | CANC | TERM | ERR;

/// Which interface a function belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    Both,
    ModelExchangeOnly,
    CoSimulationOnly,
}

/// An FMI function: its C name, the interface it belongs to and the states it is allowed in.
#[derive(Debug, Clone, Copy)]
pub struct Function {
    pub name: &'static str,
    pub scope: Scope,
    pub mask: u32,
}

const fn both(name: &'static str, mask: u32) -> Function {
    Function {
        name,
        scope: Scope::Both,
        mask,
    }
}
const fn me(name: &'static str, mask: u32) -> Function {
    Function {
        name,
        scope: Scope::ModelExchangeOnly,
        mask,
    }
}
const fn cs(name: &'static str, mask: u32) -> Function {
    Function {
        name,
        scope: Scope::CoSimulationOnly,
        mask,
    }
}

// Common functions (tables of sections 3.2.3 and 4.2.4).
pub const SET_DEBUG_LOGGING: Function = both("fmi2SetDebugLogging", ALIVE);
/// After fmi2Fatal only fmi2FreeInstance may be called.
pub const FREE_INSTANCE: Function = both("fmi2FreeInstance", ALIVE | FATAL);
pub const SETUP_EXPERIMENT: Function = both("fmi2SetupExperiment", INST);
pub const ENTER_INITIALIZATION_MODE: Function = both("fmi2EnterInitializationMode", INST);
pub const EXIT_INITIALIZATION_MODE: Function = both("fmi2ExitInitializationMode", INIT);
pub const TERMINATE: Function = both("fmi2Terminate", EVENT | CONT | DONE | FAIL);
pub const RESET: Function = both("fmi2Reset", ALIVE);
const GET_MASK: u32 = INIT | EVENT | CONT | DONE | FAIL | CANC | TERM | ERR;
const SET_MASK: u32 = INST | INIT | EVENT | CONT | DONE;
pub const GET_REAL: Function = both("fmi2GetReal", GET_MASK);
pub const GET_INTEGER: Function = both("fmi2GetInteger", GET_MASK);
pub const GET_BOOLEAN: Function = both("fmi2GetBoolean", GET_MASK);
pub const GET_STRING: Function = both("fmi2GetString", GET_MASK);
pub const SET_REAL: Function = both("fmi2SetReal", SET_MASK);
pub const SET_INTEGER: Function = both("fmi2SetInteger", SET_MASK);
pub const SET_BOOLEAN: Function = both("fmi2SetBoolean", SET_MASK);
pub const SET_STRING: Function = both("fmi2SetString", SET_MASK);
pub const GET_FMU_STATE: Function = both("fmi2GetFMUstate", ALIVE);
pub const SET_FMU_STATE: Function = both("fmi2SetFMUstate", ALIVE);
pub const FREE_FMU_STATE: Function = both("fmi2FreeFMUstate", ALIVE);
pub const SERIALIZED_FMU_STATE_SIZE: Function = both("fmi2SerializedFMUstateSize", ALIVE);
pub const SERIALIZE_FMU_STATE: Function = both("fmi2SerializeFMUstate", ALIVE);
pub const DESERIALIZE_FMU_STATE: Function = both("fmi2DeSerializeFMUstate", ALIVE);
pub const GET_DIRECTIONAL_DERIVATIVE: Function = both("fmi2GetDirectionalDerivative", GET_MASK);

// ModelExchange (section 3.2.3).
pub const ENTER_EVENT_MODE: Function = me("fmi2EnterEventMode", EVENT | CONT);
pub const NEW_DISCRETE_STATES: Function = me("fmi2NewDiscreteStates", EVENT);
pub const ENTER_CONTINUOUS_TIME_MODE: Function = me("fmi2EnterContinuousTimeMode", EVENT);
pub const COMPLETED_INTEGRATOR_STEP: Function = me("fmi2CompletedIntegratorStep", CONT);
pub const SET_TIME: Function = me("fmi2SetTime", EVENT | CONT);
pub const SET_CONTINUOUS_STATES: Function = me("fmi2SetContinuousStates", CONT);
pub const GET_DERIVATIVES: Function = me("fmi2GetDerivatives", INIT | EVENT | CONT | TERM | ERR);
pub const GET_EVENT_INDICATORS: Function =
    me("fmi2GetEventIndicators", INIT | EVENT | CONT | TERM | ERR);
pub const GET_CONTINUOUS_STATES: Function =
    me("fmi2GetContinuousStates", INIT | EVENT | CONT | TERM | ERR);
pub const GET_NOMINALS_OF_CONTINUOUS_STATES: Function = me(
    "fmi2GetNominalsOfContinuousStates",
    INST | INIT | EVENT | CONT | TERM | ERR,
);

// CoSimulation (section 4.2.4).
pub const SET_REAL_INPUT_DERIVATIVES: Function =
    cs("fmi2SetRealInputDerivatives", INST | INIT | DONE);
pub const GET_REAL_OUTPUT_DERIVATIVES: Function = cs(
    "fmi2GetRealOutputDerivatives",
    DONE | FAIL | CANC | TERM | ERR,
);
pub const DO_STEP: Function = cs("fmi2DoStep", DONE);
pub const CANCEL_STEP: Function = cs("fmi2CancelStep", PROG);
const STATUS_MASK: u32 = DONE | PROG | FAIL | CANC | TERM;
pub const GET_STATUS: Function = cs("fmi2GetStatus", STATUS_MASK);
pub const GET_REAL_STATUS: Function = cs("fmi2GetRealStatus", STATUS_MASK);
pub const GET_INTEGER_STATUS: Function = cs("fmi2GetIntegerStatus", STATUS_MASK);
pub const GET_BOOLEAN_STATUS: Function = cs("fmi2GetBooleanStatus", STATUS_MASK);
pub const GET_STRING_STATUS: Function = cs("fmi2GetStringStatus", STATUS_MASK);

impl Function {
    /// Whether this function may be called on an instance of `interface` in `state`; the error
    /// text says why not.
    #[inline]
    pub fn check(&self, interface: Interface, state: State) -> Result<(), String> {
        let right_interface = match self.scope {
            Scope::Both => true,
            Scope::ModelExchangeOnly => interface == Interface::ModelExchange,
            Scope::CoSimulationOnly => interface == Interface::CoSimulation,
        };
        if right_interface && self.mask & state.bit() != 0 {
            Ok(())
        } else {
            Err(self.refusal(interface, state))
        }
    }

    /// Why [`Function::check`] refuses the call (formatted only then).
    #[cold]
    fn refusal(&self, interface: Interface, state: State) -> String {
        let belongs = match self.scope {
            Scope::ModelExchangeOnly if interface != Interface::ModelExchange => {
                Some("ModelExchange")
            }
            Scope::CoSimulationOnly if interface != Interface::CoSimulation => Some("CoSimulation"),
            _ => None,
        };
        if let Some(belongs) = belongs {
            return format!(
                "{} is a {belongs} function; this instance was instantiated for {}",
                self.name,
                interface.name()
            );
        }
        let hint = if state == State::Fatal {
            " (after fmi2Fatal only fmi2FreeInstance may be called)"
        } else {
            ""
        };
        format!(
            "{} may not be called in state {}{hint}",
            self.name,
            state.name()
        )
    }
}

/// Section 2.2.7 (which variables may be set in which state): why fmi2SetReal may not change
/// `var` in `state`, or `None` when it may. The one statement of the rule; [`SetRule`] is its
/// table.
pub fn set_refusal(var: &Var, state: State) -> Option<&'static str> {
    if var.variability == Variability::Constant {
        return Some("it is a constant");
    }
    if var.causality == Causality::Independent {
        return Some("the independent variable is set with fmi2SetTime / fmi2DoStep");
    }
    let initial = var.effective_initial();
    let input = var.causality == Causality::Input;
    let tunable_parameter =
        var.causality == Causality::Parameter && var.variability == Variability::Tunable;
    match state {
        State::Instantiated => match (input, initial) {
            (true, _) | (_, Some(Initial::Exact | Initial::Approx)) => None,
            _ => Some(
                "only variables with initial=\"exact\" or \"approx\" and inputs can be set before initialization",
            ),
        },
        State::InitializationMode => match (input, initial) {
            (true, _) | (_, Some(Initial::Exact)) => None,
            _ => Some(
                "only variables with initial=\"exact\" and inputs can be set in initialization mode",
            ),
        },
        State::EventMode | State::StepComplete => (!(input || tunable_parameter))
            .then_some("after initialization only inputs and tunable parameters can be set"),
        State::ContinuousTimeMode => (!(input && var.variability == Variability::Continuous))
            .then_some("in continuous-time mode only continuous inputs can be set"),
        _ => Some("no variable can be set in this state"),
    }
}

/// What fmi2SetReal checks of one variable on every call, computed once from [`set_refusal`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetRule {
    /// The states the variable may be set in (bits of [`State`]).
    states: u32,
    /// A parameter: a change after initialization goes through the model's parameter check.
    pub parameter: bool,
}

impl SetRule {
    pub fn of(var: &Var) -> SetRule {
        let states = State::ALL
            .into_iter()
            .filter(|&s| set_refusal(var, s).is_none())
            .fold(0, |mask, s| mask | s.bit());
        SetRule {
            states,
            parameter: var.causality == Causality::Parameter,
        }
    }

    #[inline]
    pub fn allows(self, state: State) -> bool {
        self.states & state.bit() != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_follow_the_standard_tables() {
        use Interface::*;
        assert!(DO_STEP.check(CoSimulation, State::StepComplete).is_ok());
        let e = DO_STEP
            .check(CoSimulation, State::Instantiated)
            .unwrap_err();
        assert!(
            e.contains("fmi2DoStep") && e.contains("Instantiated"),
            "{e}"
        );
        let e = GET_DERIVATIVES
            .check(CoSimulation, State::StepComplete)
            .unwrap_err();
        assert!(e.contains("ModelExchange function"), "{e}");
        assert!(SET_TIME.check(CoSimulation, State::StepComplete).is_err());
        assert!(TERMINATE.check(ModelExchange, State::Terminated).is_err());
        assert!(GET_REAL.check(ModelExchange, State::Terminated).is_ok());
        assert!(FREE_INSTANCE.check(ModelExchange, State::Fatal).is_ok());
        assert!(RESET.check(ModelExchange, State::Fatal).is_err());
        assert!(GET_REAL.check(CoSimulation, State::Fatal).is_err());
        assert_eq!(
            State::from_bits(State::StepFailed.bit()),
            Some(State::StepFailed)
        );
        assert_eq!(State::from_bits(3), None);
    }

    fn var(causality: Causality, variability: Variability, initial: Option<Initial>) -> Var {
        Var {
            name: "v",
            vr: 0,
            description: "",
            causality,
            variability,
            initial,
            unit: "1",
            start: Some(0.0),
            derivative_of: None,
            nominal: None,
            min: None,
            max: None,
        }
    }

    /// The table fmi2SetReal checks says what section 2.2.7 says, state by state.
    #[test]
    fn set_rules_follow_the_standard_table() {
        use Causality::*;
        use State::*;
        use Variability::*;
        let settable_in = |v: &Var| -> Vec<State> {
            let rule = SetRule::of(v);
            State::ALL.into_iter().filter(|&s| rule.allows(s)).collect()
        };
        assert_eq!(
            settable_in(&var(Input, Continuous, None)),
            [
                Instantiated,
                InitializationMode,
                EventMode,
                ContinuousTimeMode,
                StepComplete
            ]
        );
        assert_eq!(
            settable_in(&var(Input, Discrete, None)),
            [Instantiated, InitializationMode, EventMode, StepComplete]
        );
        assert_eq!(
            settable_in(&var(Parameter, Fixed, Some(Initial::Exact))),
            [Instantiated, InitializationMode]
        );
        assert_eq!(
            settable_in(&var(Parameter, Tunable, Some(Initial::Exact))),
            [Instantiated, InitializationMode, EventMode, StepComplete]
        );
        assert_eq!(
            settable_in(&var(Local, Continuous, Some(Initial::Approx))),
            [Instantiated]
        );
        assert!(settable_in(&var(Output, Continuous, Some(Initial::Calculated))).is_empty());
        assert!(settable_in(&var(Output, Constant, Some(Initial::Exact))).is_empty());
        assert!(settable_in(&var(Independent, Continuous, None)).is_empty());
        assert!(SetRule::of(&var(Parameter, Fixed, Some(Initial::Exact))).parameter);
        assert!(!SetRule::of(&var(Input, Continuous, None)).parameter);
        // Refused: the reason names the rule.
        let why = set_refusal(&var(Parameter, Fixed, Some(Initial::Exact)), StepComplete);
        assert_eq!(
            why,
            Some("after initialization only inputs and tunable parameters can be set")
        );
    }
}
