//! ParameterBindings (STD 5.2.3): parameter sets inline or from `.ssv` files (STD 6), with a
//! `prefix`, optionally through a parameter mapping inline or from an `.ssm` file (STD 7),
//! applied as start values of the instances before initialisation.
//!
//! Precedence (STD 5.2.3): on one level a later binding wins; a system's bindings win over
//! those of its subsystems and components. The walk records binding sites inner first, so
//! applying them in order and letting each overwrite gives exactly that.

use super::SspError;
use super::read::Walk;
use super::units::{UnitDef, fmu_units, read_transformation, read_units};
use super::xml::{Doc, Node, SSD, SSM, SSV};
use crate::system::scenario::{LinkMap, Value};
use model_description::ModelDescription;

/// One parameter of a set: its name (prefix applied), its value and unit, the mapping's
/// transformation, where it was written.
#[derive(Clone)]
struct Parameter {
    name: String,
    value: Value,
    unit: Option<UnitDef>,
    map: Option<LinkMap>,
    /// The mapping entry's suppressUnitConversion.
    suppress_units: bool,
    /// The value's element, for errors found when it is applied.
    file: String,
    line: usize,
    element: String,
}

impl Parameter {
    fn err(&self, message: String) -> SspError {
        SspError::At {
            file: self.file.clone(),
            line: self.line,
            element: self.element.clone(),
            attribute: None,
            message,
        }
    }

    /// The value for `var` of `md`: converted from the parameter's unit to the variable's
    /// (STD 4.5.1.1; unless the mapping suppresses it), then through the mapping's
    /// transformation (STD 7.1.1).
    fn value_for(&self, md: &ModelDescription, var: &str) -> Result<Value, SspError> {
        let mut value = self.value.clone();
        let target_unit = md
            .variable_by_name(var)
            .and_then(|(_, v)| md.unit_of(v))
            .and_then(|u| fmu_units(md).remove(u));
        if !self.suppress_units
            && let (Some(from), Some(to)) = (&self.unit, &target_unit)
        {
            let conversion = from
                .conversion_to(to)
                .map_err(|m| self.err(format!("for {var}: {m} (STD 4.4.2)")))?;
            if let Some(map) = conversion {
                value = transformed(&map, &value)
                    .ok_or_else(|| self.err(format!("{value} has a unit but is not a number")))?;
            }
        }
        if let Some(map) = &self.map {
            value = transformed(map, &value).ok_or_else(|| {
                self.err(format!(
                    "the mapping's {} transformation cannot map the value {value}",
                    map.family()
                ))
            })?;
        }
        Ok(value)
    }
}

pub(super) fn apply_bindings(walk: &mut Walk<'_, '_>) -> Result<(), SspError> {
    let doc = walk.doc;
    for s in 0..walk.sites.len() {
        let (site_path, component, node) = {
            let site = &walk.sites[s];
            (site.path.clone(), site.component, site.node)
        };
        for binding in node.listed(SSD, "ParameterBindings") {
            if !binding.is(SSD, "ParameterBinding") {
                continue;
            }
            let parameters = binding_parameters(walk, doc, binding)?;
            for parameter in parameters {
                let targets = targets(walk, &site_path, component, &parameter.name);
                if targets.is_empty() {
                    // STD 5.2.3: names that match nothing are ignored.
                    walk.notes.push(format!(
                        "{}:{}: parameter '{}' matches no variable of {} (ignored)",
                        doc.file,
                        binding.line,
                        parameter.name,
                        if site_path.is_empty() {
                            "the system".to_string()
                        } else {
                            format!("'{}'", site_path.join("."))
                        }
                    ));
                }
                for (c, variable) in targets {
                    let value = parameter.value_for(&walk.components[c].md, &variable)?;
                    walk.components[c].start.insert(variable, value);
                }
            }
        }
    }
    Ok(())
}

/// The (component, variable) pairs a name given at `site` denotes: a variable name at a
/// component; at a system `Elem.var`, recursively `Sub.Elem.var` (STD 5.2.3). A name matching
/// several variables sets them all.
fn targets(
    walk: &Walk<'_, '_>,
    site: &[String],
    component: bool,
    name: &str,
) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (c, comp) in walk.components.iter().enumerate() {
        if !comp.path.starts_with(site) || (component && comp.path.len() != site.len()) {
            continue;
        }
        let relative = comp.path[site.len()..].join(".");
        let variable = if relative.is_empty() {
            Some(name)
        } else {
            name.strip_prefix(relative.as_str())
                .and_then(|r| r.strip_prefix('.'))
        };
        if let Some(v) = variable
            && comp.md.variable_by_name(v).is_some()
        {
            out.push((c, v.to_string()));
        }
    }
    out
}

/// The parameters of one ParameterBinding: its set (inline or `source`), the prefix, the
/// mapping.
fn binding_parameters(
    walk: &mut Walk<'_, '_>,
    doc: &Doc,
    binding: &Node,
) -> Result<Vec<Parameter>, SspError> {
    doc.mime_type(
        binding,
        "application/x-ssp-parameter-set",
        "parameter sources",
    )?;
    if binding.attr("sourceBase") == Some("component") {
        return Err(doc.err(
            binding,
            Some("sourceBase"),
            "sources inside a component are not supported",
        ));
    }
    let prefix = binding.attr("prefix").unwrap_or("");
    let values = binding.child(SSD, "ParameterValues");
    let mut parameters = content(walk, doc, binding, values, SSV, "ParameterSet", |d, set| {
        read_set(d, set, prefix)
    })?
    .unwrap_or_default();
    if let Some(mapping) = binding.child(SSD, "ParameterMapping") {
        doc.mime_type(
            mapping,
            "application/x-ssp-parameter-mapping",
            "parameter mappings",
        )?;
        let mapped = content(
            walk,
            doc,
            mapping,
            Some(mapping),
            SSM,
            "ParameterMapping",
            |d, m| apply_mapping(d, m, &parameters),
        )?;
        parameters = mapped.unwrap_or_default();
    }
    Ok(parameters)
}

/// The element `ns:root` of the file `holder`'s `source` names, else the child `ns:root` of
/// `inline` (STD 5.2.3: one or the other), given to `f` with its document; None when neither.
fn content<T>(
    walk: &mut Walk<'_, '_>,
    doc: &Doc,
    holder: &Node,
    inline: Option<&Node>,
    ns: &str,
    root: &str,
    f: impl FnOnce(&Doc, &Node) -> Result<T, SspError>,
) -> Result<Option<T>, SspError> {
    if let Some(source) = holder.attr("source") {
        let bytes = walk
            .package
            .read(source)
            .map_err(|m| doc.err(holder, Some("source"), m))?;
        let file = Doc::parse(walk.package.display(source), &bytes, ns, root)?;
        return f(&file, &file.root).map(Some);
    }
    let Some(inline) = inline else {
        return Ok(None);
    };
    match inline.child(ns, root) {
        Some(node) => f(doc, node).map(Some),
        None => Err(doc.err(
            inline,
            None,
            format!("needs a source attribute or an inline {root} ({ns})"),
        )),
    }
}

/// The parameters of an `ssv:ParameterSet` (STD 6.2), their names prefixed.
fn read_set(doc: &Doc, set: &Node, prefix: &str) -> Result<Vec<Parameter>, SspError> {
    // Units are file-scoped (STD 4.5.1.1): a value's unit names one of this set's ssv:Units.
    let units = read_units(doc, set.child(SSV, "Units"))?;
    let mut out: Vec<Parameter> = Vec::new();
    for node in set.listed(SSV, "Parameters") {
        if !node.is(SSV, "Parameter") {
            continue;
        }
        let name = doc.required(node, "name")?;
        let Some(typed) = node.children.iter().find(|c| c.ns == SSV) else {
            return Err(doc.err(
                node,
                None,
                "the parameter has no value (ssv:Real, ssv:Integer, ...)",
            ));
        };
        let value = match typed.local.as_str() {
            "Real" => Value::Real(doc.present(typed, "value", doc.f64_attr(typed, "value")?)?),
            "Integer" => Value::Integer(i64::from(doc.present(
                typed,
                "value",
                doc.i32_attr(typed, "value")?,
            )?)),
            "Boolean" => {
                Value::Bool(doc.present(typed, "value", doc.bool_attr(typed, "value")?)?)
            }
            "String" | "Enumeration" => Value::String(doc.required(typed, "value")?.to_string()),
            other => {
                return Err(doc.err(
                    typed,
                    None,
                    format!("parameters of type {other} are not supported"),
                ));
            }
        };
        if out.iter().any(|p| p.name == format!("{prefix}{name}")) {
            return Err(doc.err(
                node,
                Some("name"),
                format!("parameter '{name}' is given twice in this set"),
            ));
        }
        let unit = match typed.attr("unit") {
            Some(u) if typed.local == "Real" => Some(units.get(u).cloned().ok_or_else(|| {
                doc.err(
                    typed,
                    Some("unit"),
                    format!("unit '{u}' is not defined in the ssv:Units of this file"),
                )
            })?),
            _ => None,
        };
        out.push(Parameter {
            name: format!("{prefix}{name}"),
            value,
            unit,
            map: None,
            suppress_units: false,
            file: doc.file.clone(),
            line: typed.line,
            element: typed.qname.clone(),
        });
    }
    Ok(out)
}

/// STD 7.1: with a mapping only the mapped parameters apply, under their target names, each
/// through the entry's transformation. Several sources must not map to one target.
fn apply_mapping(
    doc: &Doc,
    mapping: &Node,
    parameters: &[Parameter],
) -> Result<Vec<Parameter>, SspError> {
    let mut out: Vec<Parameter> = Vec::new();
    for entry in mapping.children(SSM, "MappingEntry") {
        let source = doc.required(entry, "source")?;
        let target = doc.required(entry, "target")?;
        if out.iter().any(|p| p.name == target) {
            return Err(doc.err(
                entry,
                Some("target"),
                format!("a second parameter maps to '{target}'"),
            ));
        }
        let Some(parameter) = parameters.iter().find(|p| p.name == source) else {
            continue;
        };
        out.push(Parameter {
            name: target.to_string(),
            map: read_transformation(doc, entry)?,
            suppress_units: doc
                .bool_attr(entry, "suppressUnitConversion")?
                .unwrap_or(false),
            ..parameter.clone()
        });
    }
    Ok(out)
}

fn transformed(map: &LinkMap, value: &Value) -> Option<Value> {
    Some(match (map, value) {
        (LinkMap::Linear { .. }, Value::Real(x)) => Value::Real(map.apply(*x)),
        (LinkMap::Linear { .. }, Value::Integer(i)) => Value::Real(map.apply(*i as f64)),
        (LinkMap::Boolean(_), Value::Bool(b)) => {
            Value::Bool(map.apply(if *b { 1.0 } else { 0.0 }) != 0.0)
        }
        (LinkMap::Integer(_), Value::Integer(i)) => Value::Integer(map.apply(*i as f64) as i64),
        _ => return None,
    })
}
