//! The CoSimulation functions (FMI 2.0 section 4.2): stepping an instance with its own
//! solver, its inputs' derivatives, and the status of a step.

use super::*;

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> c_int {
    let f = &state::SET_REAL_INPUT_DERIVATIVES;
    call(c, f, |comp| {
        let _vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let _order = in_arg!(comp, f.name, "order", order, nvr);
        let _value = in_arg!(comp, f.name, "value", value, nvr);
        if nvr == 0 {
            return Status::Ok;
        }
        // Section 4.3.1: canInterpolateInputs = false; inputs are held constant over a step.
        comp.common().error(
            f.name,
            "input derivatives are not supported (canInterpolateInputs=\"false\")",
        )
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_REAL_OUTPUT_DERIVATIVES;
    call(c, f, |comp| {
        let _vr = in_arg!(comp, f.name, "vr", vr, nvr);
        let _order = in_arg!(comp, f.name, "order", order, nvr);
        let _value = out_arg!(comp, f.name, "value", value, nvr);
        if nvr == 0 {
            return Status::Ok;
        }
        comp.common().error(
            f.name,
            "output derivatives are not provided (maxOutputDerivativeOrder=\"0\")",
        )
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> c_int {
    call(c, &state::DO_STEP, |comp| {
        comp.do_step(currentCommunicationPoint, communicationStepSize)
    }) as c_int
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: fmi2Component) -> c_int {
    // fmi2DoStep is synchronous here, never fmi2Pending, so the state mask always refuses this.
    call(c, &state::CANCEL_STEP, |comp| {
        comp.common_mut().state = State::StepCanceled;
        Status::Ok
    }) as c_int
}

fn status_kind_name(kind: c_int) -> String {
    match kind {
        fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2Terminated => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

/// A status query this FMU has no value for: fmi2Discard (section 4.2.3).
fn no_status(comp: &mut dyn Component, f: &Function, kind: c_int) -> Status {
    comp.common().log(
        Status::Discard,
        f.name,
        &format!(
            "{} is not available from {} (fmi2DoStep never returns fmi2Pending)",
            status_kind_name(kind),
            f.name
        ),
    );
    Status::Discard
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: c_int, value: *mut c_int) -> c_int {
    let f = &state::GET_STATUS;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "value", value);
        no_status(comp, f, s)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_REAL_STATUS;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "value", value);
        if s != fmi2LastSuccessfulTime {
            return no_status(comp, f, s);
        }
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { *value = comp.last_successful_time() };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Integer,
) -> c_int {
    let f = &state::GET_INTEGER_STATUS;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "value", value);
        no_status(comp, f, s)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> c_int {
    let f = &state::GET_BOOLEAN_STATUS;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "value", value);
        if s != fmi2Terminated {
            return no_status(comp, f, s);
        }
        // SAFETY: non-NULL and valid for writes (FMI contract).
        unsafe { *value = comp.terminated() as fmi2Boolean };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2String,
) -> c_int {
    let f = &state::GET_STRING_STATUS;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "value", value);
        no_status(comp, f, s)
    }) as c_int
}
