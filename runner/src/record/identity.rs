//! Who a recording is: the application it belongs to and the name the viewer lists it under.
//!
//! Rerun groups recordings by application id, and the recordings of one application share one
//! layout (blueprint) in the viewer. So every recording of one scenario (a rerun, a sweep's
//! samples, the parameter sets of a `--compare`) carries the same application id, the
//! scenario's name, and a recording name that says what differs from the scenario as written
//! (`controller.k_beta = 42.5`). Recording ids stay random unless asked for: two runs never
//! merge into one recording by accident.

use std::fmt::Display;
use std::path::Path;

/// The application id and recording name (and optionally id) of one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingIdentity {
    /// One per scenario (its file stem): shared by every run of it.
    pub application_id: String,
    /// What the viewer lists the recording as: what differs, or the application id.
    pub recording_name: String,
    /// None: a fresh random id for every recording.
    pub recording_id: Option<String>,
}

impl RecordingIdentity {
    /// The scenario's own recording: named after the application.
    pub fn new(application_id: impl Into<String>) -> Self {
        let application_id = application_id.into();
        RecordingIdentity {
            recording_name: application_id.clone(),
            application_id,
            recording_id: None,
        }
    }

    /// The application id of a scenario (or FMU) file: its file stem, so that
    /// `scenarios/cart_pendulum.toml` records as `cart_pendulum` wherever it is run from.
    pub fn for_file(path: &Path) -> Self {
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .unwrap_or("runner");
        Self::new(stem)
    }

    /// Names the recording by what differs from the scenario: `controller.k_beta = 42.5`,
    /// several joined by `, `. No changes: the name stays as it is.
    pub fn with_changes<K: Display, V: Display>(
        mut self,
        changes: impl IntoIterator<Item = (K, V)>,
    ) -> Self {
        let name = describe_changes(changes);
        if !name.is_empty() {
            self.recording_name = name;
        }
        self
    }

    /// Another name (a file's, a user's).
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.recording_name = name.into();
        self
    }
}

#[cfg(feature = "rerun")]
impl RecordingIdentity {
    /// A recording stream builder carrying this identity. With an explicit recording id the
    /// properties (name, start time) must be asked for: `recording_id` turns them off.
    pub(crate) fn builder(&self, app: rerun::ApplicationId) -> rerun::RecordingStreamBuilder {
        let builder = rerun::RecordingStreamBuilder::new(app);
        let builder = match &self.recording_id {
            Some(id) => builder.recording_id(id.as_str()).send_properties(true),
            None => builder,
        };
        builder.recording_name(self.recording_name.as_str())
    }
}

/// `name = value` for each change, joined by `, ` (empty for no changes).
pub fn describe_changes<K: Display, V: Display>(
    changes: impl IntoIterator<Item = (K, V)>,
) -> String {
    changes
        .into_iter()
        .map(|(name, value)| format!("{name} = {value}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_say_what_differs() {
        let base = RecordingIdentity::for_file(Path::new("scenarios/cart_pendulum.toml"));
        assert_eq!(base.application_id, "cart_pendulum");
        assert_eq!(base.recording_name, "cart_pendulum");
        let one = base.clone().with_changes([("controller.k_beta", 42.5)]);
        assert_eq!(one.recording_name, "controller.k_beta = 42.5");
        assert_eq!(one.application_id, "cart_pendulum");
        let two = base
            .clone()
            .with_changes([("controller.k_beta", "60"), ("plant.m", "2")]);
        assert_eq!(two.recording_name, "controller.k_beta = 60, plant.m = 2");
        let none = base.clone().with_changes(Vec::<(String, f64)>::new());
        assert_eq!(none, base);
        assert_eq!(
            RecordingIdentity::for_file(Path::new("")).application_id,
            "runner"
        );
    }
}
