//! String forms of the enumerated attributes, exactly as spelled in modelDescription.xml.

use std::fmt;
use std::str::FromStr;

use crate::{Causality, DependencyKind, Initial, Variability};

/// A string that is not one of the allowed values of an enumerated attribute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseEnumError {
    /// The attribute, e.g. "causality".
    pub attribute: &'static str,
    /// The text that was found.
    pub value: String,
    /// The allowed values, e.g. `"parameter", "input", ...`.
    pub expected: String,
}

impl fmt::Display for ParseEnumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}=\"{}\" is not allowed, expected one of {}",
            self.attribute, self.value, self.expected
        )
    }
}

impl std::error::Error for ParseEnumError {}

macro_rules! xml_enum {
    ($ty:ident, $attribute:literal, { $($variant:ident => $text:literal),+ $(,)? }) => {
        impl $ty {
            /// Every value, in the order the standard lists them.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The attribute value as written in modelDescription.xml.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $text),+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $ty {
            type Err = ParseEnumError;

            /// Parses the exact (case-sensitive) spelling of the standard.
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($text => Ok($ty::$variant),)+
                    _ => Err(ParseEnumError {
                        attribute: $attribute,
                        value: s.to_owned(),
                        expected: [$(concat!("\"", $text, "\"")),+].join(", "),
                    }),
                }
            }
        }
    };
}

xml_enum!(Causality, "causality", {
    Parameter => "parameter",
    CalculatedParameter => "calculatedParameter",
    Input => "input",
    Output => "output",
    Local => "local",
    Independent => "independent",
});

xml_enum!(Variability, "variability", {
    Constant => "constant",
    Fixed => "fixed",
    Tunable => "tunable",
    Discrete => "discrete",
    Continuous => "continuous",
});

xml_enum!(Initial, "initial", {
    Exact => "exact",
    Approx => "approx",
    Calculated => "calculated",
});

xml_enum!(DependencyKind, "dependenciesKind", {
    Dependent => "dependent",
    Constant => "constant",
    Fixed => "fixed",
    Tunable => "tunable",
    Discrete => "discrete",
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_round_trips_through_its_string() {
        for c in Causality::ALL {
            assert_eq!(c.as_str().parse::<Causality>(), Ok(*c));
        }
        for v in Variability::ALL {
            assert_eq!(v.as_str().parse::<Variability>(), Ok(*v));
        }
        for i in Initial::ALL {
            assert_eq!(i.as_str().parse::<Initial>(), Ok(*i));
        }
        for d in DependencyKind::ALL {
            assert_eq!(d.as_str().parse::<DependencyKind>(), Ok(*d));
        }
        assert_eq!(
            Causality::CalculatedParameter.as_str(),
            "calculatedParameter"
        );
    }

    #[test]
    fn wrong_spelling_is_refused_with_the_allowed_values() {
        let err = "Output".parse::<Causality>().unwrap_err();
        assert_eq!(err.value, "Output");
        assert!(err.expected.contains("\"output\""), "{}", err.expected);
        assert!("".parse::<Initial>().is_err());
    }
}
