//! Errors of reading, writing and checking a model description.

use std::fmt;
use std::path::PathBuf;

/// Where in an XML text an error was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct XmlPosition {
    /// 0-based byte offset into the text.
    pub byte: u64,
    /// 1-based line number.
    pub line: u32,
    /// 1-based column (in characters) on that line.
    pub column: u32,
}

impl XmlPosition {
    /// The position of byte offset `byte` in `text` (clamped to the text's length).
    pub fn in_text(text: &str, byte: u64) -> Self {
        let end = usize::try_from(byte).unwrap_or(usize::MAX).min(text.len());
        // Back off to a character boundary so slicing cannot panic.
        let mut end = end;
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let before = &text[..end];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        XmlPosition {
            byte,
            line: u32::try_from(line).unwrap_or(u32::MAX),
            column: u32::try_from(column).unwrap_or(u32::MAX),
        }
    }
}

impl fmt::Display for XmlPosition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {} (byte {})",
            self.line, self.column, self.byte
        )
    }
}

/// One broken rule of the FMI 2.0 standard, found by [`crate::ModelDescription::validate`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RuleViolation {
    /// The variable at fault: its 1-based index in ModelVariables and its name.
    /// `None` for rules about the description as a whole (guid, interfaces, ...).
    pub variable: Option<(u32, String)>,
    /// The rule broken, in words, with the section of the standard that states it.
    pub rule: String,
}

impl RuleViolation {
    pub(crate) fn global(rule: impl Into<String>) -> Self {
        RuleViolation {
            variable: None,
            rule: rule.into(),
        }
    }

    pub(crate) fn variable(index: u32, name: &str, rule: impl Into<String>) -> Self {
        RuleViolation {
            variable: Some((index, name.to_owned())),
            rule: rule.into(),
        }
    }
}

impl fmt::Display for RuleViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.variable {
            Some((index, name)) => write!(f, "variable {index} \"{name}\": {}", self.rule),
            None => f.write_str(&self.rule),
        }
    }
}

fn list_violations(violations: &[RuleViolation]) -> String {
    let mut text = format!(
        "the model description breaks {} rule{} of FMI 2.0:",
        violations.len(),
        if violations.len() == 1 { "" } else { "s" }
    );
    for v in violations {
        text.push_str("\n  - ");
        text.push_str(&v.to_string());
    }
    text
}

/// Everything that can go wrong reading, writing or checking a model description.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read or written.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("malformed XML at {position}: {message}")]
    Xml {
        position: XmlPosition,
        message: String,
    },
    /// A required attribute is absent. `element` says which element, e.g. `ScalarVariable 3 "h"`.
    #[error("{element} has no attribute {attribute}, which FMI 2.0 requires")]
    MissingAttribute { element: String, attribute: String },
    /// An attribute's value cannot be parsed or is not one of the allowed values.
    #[error("{element}: attribute {attribute}=\"{value}\" is invalid, expected {expected}")]
    InvalidValue {
        element: String,
        attribute: String,
        value: String,
        expected: String,
    },
    /// `fmiVersion` is not "2.0" (this crate reads FMI 2.0 only).
    #[error("fmiVersion=\"{0}\" is not supported: only FMI 2.0 model descriptions can be read")]
    UnsupportedVersion(String),
    /// The description breaks rules of the standard (from `validate` or `to_xml`).
    #[error("{}", list_violations(.0))]
    Rules(Vec<RuleViolation>),
    /// An error in a file read by [`crate::ModelDescription::from_file`]: wraps one of the
    /// other variants and names the file. Use [`Error::innermost`] to match on the cause.
    #[error("{}: {source}", path.display())]
    InFile {
        path: PathBuf,
        #[source]
        source: Box<Error>,
    },
}

impl Error {
    /// The error without any [`Error::InFile`] wrapper, for matching on the cause
    /// (e.g. `UnsupportedVersion`) regardless of whether the text came from a file.
    pub fn innermost(&self) -> &Error {
        match self {
            Error::InFile { source, .. } => source.innermost(),
            other => other,
        }
    }
}
