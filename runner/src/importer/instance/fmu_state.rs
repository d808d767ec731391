//! The FMU state of one instance (fmi2GetFMUstate / fmi2SetFMUstate / fmi2FreeFMUstate, FMI 2.0
//! section 2.1.8): one saved state per instance, owned by it and freed before the instance, so
//! that a master can roll the system back to the start of a rejected step.

use super::super::ffi::fmi2FMUstate;
use super::InProcess;
use crate::importer::FmiError;

impl InProcess {
    /// Whether the FMU says it can get and set its state (canGetAndSetFMUstate of the interface
    /// in use) and its library exports the three functions.
    pub fn can_get_and_set_state(&self) -> bool {
        self.library.fmu_state.is_some() && self.state_capability
    }

    /// Saves the FMU's current state (fmi2GetFMUstate, reusing the previous saved state's
    /// memory as the standard allows), replacing the saved one.
    pub fn save_state(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2GetFMUstate";
        let get = self.state_fns(F)?.get;
        let mark = self.guard(F)?;
        let mut saved: fmi2FMUstate = self.saved;
        // SAFETY: live component; `saved` is NULL or a state this instance got from the FMU
        // and has not freed; the FMU writes the (possibly new) pointer into the local.
        let raw = unsafe { get(self.component, &mut saved) };
        self.saved = saved;
        self.check(F, mark, raw, false).map(|_| ())
    }

    /// Puts the FMU back into the state saved last (fmi2SetFMUstate).
    pub fn restore_state(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2SetFMUstate";
        let set = self.state_fns(F)?.set;
        if self.saved.is_null() {
            return Err(self.refuse(F, "no FMU state was saved before".to_owned()));
        }
        let mark = self.guard(F)?;
        // SAFETY: live component; `saved` is a live state of this instance (not NULL).
        let raw = unsafe { set(self.component, self.saved) };
        self.check(F, mark, raw, false).map(|_| ())
    }

    /// Frees the saved state, if any (fmi2FreeFMUstate); called before the instance is freed.
    pub(super) fn free_saved_state(&mut self) {
        if self.saved.is_null() {
            return;
        }
        if let Some(fns) = &self.library.fmu_state {
            let mut saved = self.saved;
            // SAFETY: live component; `saved` is a live state of this instance, freed once
            // (the field is cleared below); the status does not matter while freeing.
            unsafe { (fns.free)(self.component, &mut saved) };
        }
        self.saved = std::ptr::null_mut();
    }

    fn state_fns(
        &self,
        function: &'static str,
    ) -> Result<&crate::importer::library::StateFns, FmiError> {
        match &self.library.fmu_state {
            Some(fns) if self.state_capability => Ok(fns),
            Some(_) => Err(self.refuse(
                function,
                "the FMU does not declare canGetAndSetFMUstate".to_owned(),
            )),
            None => Err(self.refuse(
                function,
                "the FMU's library does not export fmi2GetFMUstate, fmi2SetFMUstate and \
                 fmi2FreeFMUstate"
                    .to_owned(),
            )),
        }
    }
}
