//! The ModelExchange functions (FMI 2.0 section 3.2): time, continuous states, derivatives,
//! event indicators and the event iteration of an instance the environment integrates.

use super::*;

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> c_int {
    call(c, &state::ENTER_EVENT_MODE, |comp| comp.enter_event_mode()) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    fmi2eventInfo: *mut fmi2EventInfo,
) -> c_int {
    let f = &state::NEW_DISCRETE_STATES;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "eventInfo", fmi2eventInfo);
        let (status, update) = comp.new_discrete_states();
        let info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2False,
            terminateSimulation: if update.terminate_simulation {
                fmi2True
            } else {
                fmi2False
            },
            nominalsOfContinuousStatesChanged: fmi2False,
            valuesOfContinuousStatesChanged: fmi2False,
            nextEventTimeDefined: fmi2False,
            nextEventTime: 0.0,
        };
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { fmi2eventInfo.write(info) };
        status
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> c_int {
    call(c, &state::ENTER_CONTINUOUS_TIME_MODE, |comp| {
        comp.enter_continuous_time_mode()
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> c_int {
    let f = &state::COMPLETED_INTEGRATOR_STEP;
    call(c, f, |comp| {
        if enterEventMode.is_null() || terminateSimulation.is_null() {
            return comp.common().error(
                f.name,
                "argument enterEventMode or terminateSimulation is NULL",
            );
        }
        let (status, done) = comp.completed_integrator_step();
        // SAFETY: both non-NULL and valid for writes (FMI contract).
        unsafe {
            *enterEventMode = done.enter_event_mode as fmi2Boolean;
            *terminateSimulation = done.terminate_simulation as fmi2Boolean;
        }
        status
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> c_int {
    call(c, &state::SET_TIME, |comp| comp.set_time(time)) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::SET_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = in_arg!(comp, f.name, "x", x, nx);
        comp.set_continuous_states(x)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_DERIVATIVES;
    call(c, f, |comp| {
        let dx = out_arg!(comp, f.name, "derivatives", derivatives, nx);
        comp.get_derivatives(dx)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    eventIndicators: *mut fmi2Real,
    ni: usize,
) -> c_int {
    let f = &state::GET_EVENT_INDICATORS;
    call(c, f, |comp| {
        let z = out_arg!(comp, f.name, "eventIndicators", eventIndicators, ni);
        comp.get_event_indicators(z)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = out_arg!(comp, f.name, "x", x, nx);
        comp.get_continuous_states(x)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> c_int {
    let f = &state::GET_NOMINALS_OF_CONTINUOUS_STATES;
    call(c, f, |comp| {
        let x = out_arg!(comp, f.name, "x_nominal", x_nominal, nx);
        comp.get_nominals(x)
    }) as c_int
}
