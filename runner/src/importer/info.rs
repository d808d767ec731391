//! What `runner info X.fmu` prints: the model, its interfaces and capability flags, the default
//! experiment and a table of its variables, all from modelDescription.xml.

use std::fmt::Write;

use model_description::{ScalarVariable, VariableKind};

use super::Fmu;
use super::library::{LIBRARY_SUFFIX, PLATFORM};

/// A human-readable description of the FMU.
pub fn describe(fmu: &Fmu) -> String {
    let md = fmu.model_description();
    let mut out = String::new();
    let mut line = |key: &str, value: &str| {
        let _ = writeln!(out, "{key:<20}{value}");
    };
    line("File:", &fmu.path().display().to_string());
    line("Model name:", &md.model_name);
    if let Some(description) = &md.description {
        line("Description:", description);
    }
    line("FMI version:", &md.fmi_version);
    line("GUID:", &md.guid);
    for (key, value) in [
        ("Generation tool:", &md.generation_tool),
        ("Generated:", &md.generation_date_and_time),
        ("Author:", &md.author),
        ("Version:", &md.version),
        ("License:", &md.license),
    ] {
        if let Some(value) = value {
            line(key, value);
        }
    }

    let _ = writeln!(out, "Interfaces:");
    if let Some(me) = &md.model_exchange {
        let _ = writeln!(
            out,
            "  ModelExchange       modelIdentifier {} (binaries/{PLATFORM}/{}.{LIBRARY_SUFFIX})",
            me.model_identifier, me.model_identifier
        );
        let flags = flags(&[
            ("needsExecutionTool", me.needs_execution_tool),
            (
                "completedIntegratorStepNotNeeded",
                me.completed_integrator_step_not_needed,
            ),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                me.can_be_instantiated_only_once_per_process,
            ),
            (
                "canNotUseMemoryManagementFunctions",
                me.can_not_use_memory_management_functions,
            ),
            ("canGetAndSetFMUstate", me.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", me.can_serialize_fmu_state),
            (
                "providesDirectionalDerivative",
                me.provides_directional_derivative,
            ),
        ]);
        let _ = writeln!(out, "    flags: {flags}");
    }
    if let Some(cs) = &md.co_simulation {
        let _ = writeln!(
            out,
            "  CoSimulation        modelIdentifier {} (binaries/{PLATFORM}/{}.{LIBRARY_SUFFIX})",
            cs.model_identifier, cs.model_identifier
        );
        let flags = flags(&[
            ("needsExecutionTool", cs.needs_execution_tool),
            (
                "canHandleVariableCommunicationStepSize",
                cs.can_handle_variable_communication_step_size,
            ),
            ("canInterpolateInputs", cs.can_interpolate_inputs),
            ("canRunAsynchronuously", cs.can_run_asynchronuously),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                cs.can_be_instantiated_only_once_per_process,
            ),
            (
                "canNotUseMemoryManagementFunctions",
                cs.can_not_use_memory_management_functions,
            ),
            ("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", cs.can_serialize_fmu_state),
            (
                "providesDirectionalDerivative",
                cs.provides_directional_derivative,
            ),
        ]);
        let _ = writeln!(
            out,
            "    flags: {flags}; maxOutputDerivativeOrder {}",
            cs.max_output_derivative_order
        );
    }

    match &md.default_experiment {
        Some(de) => {
            let mut parts = Vec::new();
            if let Some(v) = de.start_time {
                parts.push(format!("startTime {v} s"));
            }
            if let Some(v) = de.stop_time {
                parts.push(format!("stopTime {v} s"));
            }
            if let Some(v) = de.tolerance {
                parts.push(format!("tolerance {v}"));
            }
            if let Some(v) = de.step_size {
                parts.push(format!("stepSize {v} s"));
            }
            let text = if parts.is_empty() {
                "(empty)".to_owned()
            } else {
                parts.join(", ")
            };
            let _ = writeln!(out, "{:<20}{text}", "Default experiment:");
        }
        None => {
            let _ = writeln!(out, "{:<20}none", "Default experiment:");
        }
    }

    let states: Vec<&str> = md
        .continuous_states()
        .into_iter()
        .filter_map(|i| md.variable_at(i))
        .map(|v| v.name.as_str())
        .collect();
    let _ = writeln!(
        out,
        "{:<20}{}{}",
        "Continuous states:",
        md.model_structure.derivatives.len(),
        if states.is_empty() {
            String::new()
        } else {
            format!(" ({})", states.join(", "))
        }
    );
    let _ = writeln!(
        out,
        "{:<20}{}",
        "Event indicators:", md.number_of_event_indicators
    );

    if !md.log_categories.is_empty() {
        let names: Vec<&str> = md.log_categories.iter().map(|c| c.name.as_str()).collect();
        let _ = writeln!(out, "{:<20}{}", "Log categories:", names.join(", "));
    }

    let _ = writeln!(out, "Variables ({}):", md.model_variables.len());
    let header = [
        "name",
        "vr",
        "type",
        "causality",
        "variability",
        "initial",
        "start",
        "unit",
        "description",
    ];
    let rows: Vec<[String; 9]> = md
        .model_variables
        .iter()
        .map(|v| {
            [
                v.name.clone(),
                v.value_reference.to_string(),
                type_name(v).to_owned(),
                v.causality.to_string(),
                v.variability.to_string(),
                v.initial.map(|i| i.to_string()).unwrap_or_default(),
                start(v),
                md.unit_of(v).unwrap_or_default().to_owned(),
                v.description.clone().unwrap_or_default(),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut table_line = |cells: &[String]| {
        let mut text = String::from("  ");
        for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
            if i + 1 == cells.len() {
                text.push_str(cell);
            } else {
                let _ = write!(text, "{cell:<w$}  ");
            }
        }
        let _ = writeln!(out, "{}", text.trim_end());
    };
    table_line(&header.map(str::to_owned));
    for row in &rows {
        table_line(row);
    }
    out
}

fn flags(flags: &[(&str, bool)]) -> String {
    let set: Vec<&str> = flags
        .iter()
        .filter(|(_, on)| *on)
        .map(|(name, _)| *name)
        .collect();
    if set.is_empty() {
        "none".to_owned()
    } else {
        set.join(", ")
    }
}

fn type_name(v: &ScalarVariable) -> &'static str {
    match v.kind {
        VariableKind::Real(_) => "Real",
        VariableKind::Integer(_) => "Integer",
        VariableKind::Boolean(_) => "Boolean",
        VariableKind::String(_) => "String",
        VariableKind::Enumeration(_) => "Enumeration",
    }
}

fn start(v: &ScalarVariable) -> String {
    match &v.kind {
        VariableKind::Real(r) => r.start.map(|s| s.to_string()),
        VariableKind::Integer(i) => i.start.map(|s| s.to_string()),
        VariableKind::Boolean(b) => b.start.map(|s| s.to_string()),
        VariableKind::String(s) => s.start.as_ref().map(|s| format!("{s:?}")),
        VariableKind::Enumeration(e) => e.start.map(|s| s.to_string()),
    }
    .unwrap_or_default()
}
