//! What `runner info X.fmu` prints.

use super::Fmu;

/// A human-readable description of the FMU: model, interfaces, experiment, variables.
pub fn describe(fmu: &Fmu) -> String {
    let _ = fmu;
    todo!()
}
