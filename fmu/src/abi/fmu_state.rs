//! The FMU state functions (FMI 2.0 section 2.1.8): get, set, free, serialize and deserialize
//! a snapshot of an instance ([`super::snapshot`]), behind an `fmi2FMUstate` pointer.

use super::*;

/// The snapshot behind an `fmi2FMUstate`, if it is one of ours.
///
/// # Safety
/// `s` must be NULL or a pointer created by fmi2GetFMUstate / fmi2DeSerializeFMUstate and not
/// yet freed.
unsafe fn state_box<'a>(s: fmi2FMUstate) -> Option<&'a mut StateBox> {
    if s.is_null() {
        return None;
    }
    // SAFETY: per the contract above it came from Box::into_raw(Box<StateBox>).
    let b = unsafe { &mut *(s as *mut StateBox) };
    (b.magic == STATE_MAGIC).then_some(b)
}

/// The snapshot behind the `fmi2FMUstate` argument `$s`, or an early fmi2Error when it is NULL
/// or not one of ours.
macro_rules! state_arg {
    ($comp:expr, $fname:expr, $s:expr) => {
        // SAFETY: NULL or a state from fmi2GetFMUstate / fmi2DeSerializeFMUstate (FMI
        // contract); anything else is refused by the magic check.
        match unsafe { state_box($s) } {
            Some(b) => b,
            None => {
                return $comp
                    .common()
                    .error($fname, "FMUstate is NULL or not an FMU state of this FMU");
            }
        }
    };
}

/// Stores `snapshot` in `*out`, reusing the state already there (section 2.1.8).
///
/// # Safety
/// `out` must be non-NULL and valid for reads and writes; `*out` NULL or one of our states.
unsafe fn store_state(out: *mut fmi2FMUstate, snapshot: Snapshot) -> Result<(), &'static str> {
    // SAFETY: `out` is non-NULL and valid (caller).
    let current = unsafe { *out };
    if current.is_null() {
        let b = Box::new(StateBox {
            magic: STATE_MAGIC,
            snapshot,
        });
        // SAFETY: as above.
        unsafe { *out = Box::into_raw(b) as fmi2FMUstate };
        return Ok(());
    }
    // SAFETY: `*out` is non-NULL and, per the FMI contract, a state of this FMU.
    match unsafe { state_box(current) } {
        Some(b) => {
            b.snapshot = snapshot;
            Ok(())
        }
        None => Err("*FMUstate is neither NULL nor an FMU state of this FMU"),
    }
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> c_int {
    let f = &state::GET_FMU_STATE;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "FMUstate", FMUstate);
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        match unsafe { store_state(FMUstate, comp.snapshot()) } {
            Ok(()) => Status::Ok,
            Err(e) => comp.common().error(f.name, e),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> c_int {
    let f = &state::SET_FMU_STATE;
    call(c, f, |comp| {
        let b = state_arg!(comp, f.name, FMUstate);
        comp.restore(&b.snapshot)
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> c_int {
    let f = &state::FREE_FMU_STATE;
    call(c, f, |comp| {
        nonnull_arg!(comp, f.name, "FMUstate", FMUstate);
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        let s = unsafe { *FMUstate };
        if s.is_null() {
            return Status::Ok; // nothing to free
        }
        // SAFETY: a state of ours or foreign (then refused by the magic check).
        let Some(b) = (unsafe { state_box(s) }) else {
            return comp
                .common()
                .error(f.name, "*FMUstate is not an FMU state of this FMU");
        };
        b.magic = 0;
        // SAFETY: `s` came from Box::into_raw(Box<StateBox>) (magic checked) and is freed once:
        // the environment's pointer is set to NULL right after.
        drop(unsafe { Box::from_raw(s as *mut StateBox) });
        // SAFETY: FMUstate is valid for writes (FMI contract).
        unsafe { *FMUstate = std::ptr::null_mut() };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> c_int {
    let f = &state::SERIALIZED_FMU_STATE_SIZE;
    call(c, f, |comp| {
        let b = state_arg!(comp, f.name, FMUstate);
        nonnull_arg!(comp, f.name, "size", size);
        let n = comp.serialize(&b.snapshot).len();
        // SAFETY: non-NULL, valid for writes (FMI contract).
        unsafe { *size = n };
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> c_int {
    let f = &state::SERIALIZE_FMU_STATE;
    call(c, f, |comp| {
        let b = state_arg!(comp, f.name, FMUstate);
        let bytes = comp.serialize(&b.snapshot);
        if size < bytes.len() {
            return comp.common().error(
                f.name,
                &format!(
                    "size = {size} is smaller than fmi2SerializedFMUstateSize = {}",
                    bytes.len()
                ),
            );
        }
        let out = out_arg!(
            comp,
            f.name,
            "serializedState",
            serializedState as *mut u8,
            size
        );
        out[..bytes.len()].copy_from_slice(&bytes);
        Status::Ok
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> c_int {
    let f = &state::DESERIALIZE_FMU_STATE;
    call(c, f, |comp| {
        let bytes = in_arg!(
            comp,
            f.name,
            "serializedState",
            serializedState as *const u8,
            size
        );
        nonnull_arg!(comp, f.name, "FMUstate", FMUstate);
        let snapshot = match comp.deserialize(bytes) {
            Ok(s) => s,
            Err(e) => return comp.common().error(f.name, &e),
        };
        // SAFETY: FMUstate is non-NULL and points at an fmi2FMUstate variable (FMI contract).
        match unsafe { store_state(FMUstate, snapshot) } {
            Ok(()) => Status::Ok,
            Err(e) => comp.common().error(f.name, e),
        }
    }) as c_int
}

/// # Safety
/// Arguments as in the FMI 2.0 standard.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> c_int {
    let f = &state::GET_DIRECTIONAL_DERIVATIVE;
    call(c, f, |comp| {
        let unknown = in_arg!(comp, f.name, "vUnknown_ref", vUnknown_ref, nUnknown);
        let known = in_arg!(comp, f.name, "vKnown_ref", vKnown_ref, nKnown);
        let dv_known = in_arg!(comp, f.name, "dvKnown", dvKnown, nKnown);
        let dv_unknown = out_arg!(comp, f.name, "dvUnknown", dvUnknown, nUnknown);
        comp.directional_derivative(unknown, known, dv_known, dv_unknown)
    }) as c_int
}
