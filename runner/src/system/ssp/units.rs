//! Units (`ssc:Unit` with `ssc:BaseUnit`) and the connection transformations
//! (`ssc:LinearTransformation`, `ssc:BooleanMappingTransformation`,
//! `ssc:IntegerMappingTransformation`), both turned into the [`LinkMap`] a link applies.

use std::collections::HashMap;

use model_description::ModelDescription;

use super::SspError;
use super::xml::{Doc, Node, SSC};
use crate::system::scenario::LinkMap;

/// The SI base units of a BaseUnit, in the order of its attributes (STD 4.4.2.1, FMI 2.0 2.2.2).
const BASE: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

/// A unit: its SI exponents, and `BaseUnit_value = factor * value + offset` (fmi2Unit.xsd).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct UnitDef {
    pub name: String,
    pub exponents: [i32; 8],
    pub factor: f64,
    pub offset: f64,
}

impl UnitDef {
    /// The dimension as text, e.g. `m.s-2` (`1` when dimensionless).
    pub fn dimension(&self) -> String {
        let parts: Vec<String> = BASE
            .iter()
            .zip(self.exponents)
            .filter(|(_, e)| *e != 0)
            .map(|(b, e)| {
                if e == 1 {
                    b.to_string()
                } else {
                    format!("{b}{e}")
                }
            })
            .collect();
        if parts.is_empty() {
            "1".into()
        } else {
            parts.join(".")
        }
    }

    /// The map from a value in `self` to the same quantity in `to`: None when it is the
    /// identity, an error when the dimensions differ. SSP gives no formula; from the BaseUnit
    /// definition, `v_to = (f_from v_from + o_from - o_to) / f_to`.
    pub fn conversion_to(&self, to: &UnitDef) -> Result<Option<LinkMap>, String> {
        if self.exponents != to.exponents {
            return Err(format!(
                "unit '{}' ({}) and unit '{}' ({}) have different dimensions",
                self.name,
                self.dimension(),
                to.name,
                to.dimension()
            ));
        }
        if self.factor == to.factor && self.offset == to.offset {
            return Ok(None);
        }
        Ok(Some(LinkMap::Linear {
            factor: self.factor / to.factor,
            offset: (self.offset - to.offset) / to.factor,
        }))
    }
}

/// The units of an FMU (UnitDefinitions with a BaseUnit).
pub(super) fn fmu_units(md: &ModelDescription) -> HashMap<String, UnitDef> {
    md.unit_definitions
        .iter()
        .filter_map(|u| {
            let b = u.base_unit.as_ref()?;
            Some((
                u.name.clone(),
                UnitDef {
                    name: u.name.clone(),
                    exponents: [b.kg, b.m, b.s, b.a, b.k, b.mol, b.cd, b.rad],
                    factor: b.factor,
                    offset: b.offset,
                },
            ))
        })
        .collect()
}

/// The `ssc:Unit` children of a Units container (`ssd:Units`, `ssv:Units`), by name.
pub(super) fn read_units(
    doc: &Doc,
    container: Option<&Node>,
) -> Result<HashMap<String, UnitDef>, SspError> {
    let mut units = HashMap::new();
    let Some(container) = container else {
        return Ok(units);
    };
    for node in container.children(SSC, "Unit") {
        let name = doc.required(node, "name")?.to_string();
        let base = node
            .child(SSC, "BaseUnit")
            .ok_or_else(|| doc.err(node, None, "ssc:Unit needs an ssc:BaseUnit"))?;
        let mut exponents = [0; 8];
        for (e, b) in exponents.iter_mut().zip(BASE) {
            *e = doc.i32_attr(base, b)?.unwrap_or(0);
        }
        let factor = doc.f64_attr(base, "factor")?.unwrap_or(1.0);
        if factor == 0.0 || !factor.is_finite() {
            return Err(doc.err(base, Some("factor"), "must be finite and non-zero"));
        }
        let offset = doc.f64_attr(base, "offset")?.unwrap_or(0.0);
        let unit = UnitDef {
            name: name.clone(),
            exponents,
            factor,
            offset,
        };
        if units.insert(name.clone(), unit).is_some() {
            return Err(doc.err(
                node,
                Some("name"),
                format!("unit '{name}' is defined twice in this file"),
            ));
        }
    }
    Ok(units)
}

/// The transformation child of a Connection or MappingEntry, if any (at most one, STD 4.5.2).
pub(super) fn read_transformation(doc: &Doc, owner: &Node) -> Result<Option<LinkMap>, SspError> {
    let mut found = None;
    for node in owner.children.iter().filter(|c| c.ns == SSC) {
        let map = match node.local.as_str() {
            "LinearTransformation" => {
                let factor = doc.f64_attr(node, "factor")?.unwrap_or(1.0);
                let offset = doc.f64_attr(node, "offset")?.unwrap_or(0.0);
                LinkMap::Linear { factor, offset }
            }
            "BooleanMappingTransformation" => {
                LinkMap::Boolean(map_entries(doc, node, Doc::bool_attr)?)
            }
            "IntegerMappingTransformation" => {
                LinkMap::Integer(map_entries(doc, node, Doc::i32_attr)?)
            }
            "EnumerationMappingTransformation" => {
                return Err(doc.err(
                    node,
                    None,
                    "enumeration mappings (by item name) are not supported; map the values with \
                     an ssc:IntegerMappingTransformation",
                ));
            }
            _ => continue,
        };
        if found.is_some() {
            return Err(doc.err(node, None, "at most one transformation is allowed here"));
        }
        found = Some(map);
    }
    Ok(found)
}

type Attr<T> = fn(&Doc, &Node, &str) -> Result<Option<T>, SspError>;

/// The `ssc:MapEntry source= target=` pairs of a mapping; they must be unambiguous (STD
/// 4.5.2.2-3): one target per source.
fn map_entries<T: PartialEq + Copy + std::fmt::Display>(
    doc: &Doc,
    mapping: &Node,
    read: Attr<T>,
) -> Result<Vec<(T, T)>, SspError> {
    let mut entries: Vec<(T, T)> = Vec::new();
    for entry in mapping.children(SSC, "MapEntry") {
        let source = doc.present(entry, "source", read(doc, entry, "source")?)?;
        let target = doc.present(entry, "target", read(doc, entry, "target")?)?;
        match entries.iter().find(|(s, _)| *s == source) {
            Some((_, t)) if *t != target => {
                return Err(doc.err(
                    entry,
                    Some("source"),
                    format!("source {source} is mapped twice (to {t} and to {target})"),
                ));
            }
            Some(_) => {}
            None => entries.push((source, target)),
        }
    }
    Ok(entries)
}

/// `first` then `next`, either absent.
pub(super) fn compose(
    first: Option<LinkMap>,
    next: Option<LinkMap>,
) -> Result<Option<LinkMap>, String> {
    match (first, next) {
        (None, n) => Ok(n),
        (f, None) => Ok(f),
        (Some(f), Some(n)) => f.then(&n).map(Some).ok_or_else(|| {
            format!(
                "a {} map cannot be followed by a {} map",
                f.family(),
                n.family()
            )
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(name: &str, exponents: [i32; 8], factor: f64, offset: f64) -> UnitDef {
        UnitDef {
            name: name.into(),
            exponents,
            factor,
            offset,
        }
    }

    #[test]
    fn conversions_between_units_of_one_dimension() {
        let kelvin = unit("K", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 0.0);
        let deg_c = unit("degC", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 273.15);
        let deg_f = unit(
            "degF",
            [0, 0, 0, 0, 1, 0, 0, 0],
            5.0 / 9.0,
            273.15 - 32.0 * 5.0 / 9.0,
        );
        let mm = unit("mm", [0, 1, 0, 0, 0, 0, 0, 0], 1e-3, 0.0);
        let m = unit("m", [0, 1, 0, 0, 0, 0, 0, 0], 1.0, 0.0);
        let s = unit("s", [0, 0, 1, 0, 0, 0, 0, 0], 1.0, 0.0);
        let apply = |from: &UnitDef, to: &UnitDef, v: f64| {
            from.conversion_to(to).unwrap().map_or(v, |m| m.apply(v))
        };
        assert_eq!(apply(&deg_c, &kelvin, 20.0), 293.15);
        assert!((apply(&kelvin, &deg_c, 293.15) - 20.0).abs() < 1e-12);
        assert!((apply(&deg_c, &deg_f, 100.0) - 212.0).abs() < 1e-9);
        assert_eq!(apply(&mm, &m, 1500.0), 1.5);
        assert_eq!(m.conversion_to(&m.clone()).unwrap(), None);
        let e = mm.conversion_to(&s).unwrap_err();
        assert!(e.contains("'mm' (m)") && e.contains("'s' (s)"), "{e}");
    }

    #[test]
    fn maps_compose() {
        let mm_to_m = LinkMap::Linear {
            factor: 1e-3,
            offset: 0.0,
        };
        let gain = LinkMap::Linear {
            factor: 2.0,
            offset: 1.0,
        };
        let both = compose(Some(mm_to_m), Some(gain)).unwrap().unwrap();
        assert_eq!(both.apply(1000.0), 3.0);
        let not = LinkMap::Boolean(vec![(true, false), (false, true)]);
        let twice = not.then(&not).unwrap();
        assert_eq!(twice.apply(1.0), 1.0);
        assert_eq!(twice.apply(0.0), 0.0);
        let shift = LinkMap::Integer(vec![(1, 2), (2, 3)]);
        let shifted = shift.then(&shift).unwrap();
        assert_eq!(shifted.apply(1.0), 3.0);
        assert_eq!(shifted.apply(2.0), 3.0);
        assert_eq!(shifted.apply(7.0), 7.0, "unmapped values pass unchanged");
        assert!(compose(Some(not), Some(shift)).is_err());
    }
}
