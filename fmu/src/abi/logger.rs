//! The FMU side of the `fmi2CallbackLogger`: log categories, filtering, and the C-variadic call.

use super::Status;
use super::types::{fmi2CallbackLogger, fmi2ComponentEnvironment};
use std::ffi::{CStr, CString};

/// The log categories declared in the modelDescription.xml (section 2.2.4), with descriptions.
pub const CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Events: validity region crossings, mode changes, time events",
    ),
    (
        "logStatusWarning",
        "Messages of calls returning fmi2Warning",
    ),
    (
        "logStatusDiscard",
        "Messages of calls returning fmi2Discard",
    ),
    ("logStatusError", "Messages of calls returning fmi2Error"),
    ("logStatusFatal", "Messages of calls returning fmi2Fatal"),
    ("logAll", "Every message"),
];

/// A category of a message, an index into [`CATEGORIES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    StatusWarning = 1,
    StatusDiscard = 2,
    StatusError = 3,
    StatusFatal = 4,
    All = 5,
}

impl Category {
    fn c_name(self) -> &'static CStr {
        match self {
            Category::Events => c"logEvents",
            Category::StatusWarning => c"logStatusWarning",
            Category::StatusDiscard => c"logStatusDiscard",
            Category::StatusError => c"logStatusError",
            Category::StatusFatal => c"logStatusFatal",
            Category::All => c"logAll",
        }
    }

    /// The category a message of this status is filed under.
    pub fn for_status(status: Status) -> Category {
        match status {
            Status::Warning => Category::StatusWarning,
            Status::Discard => Category::StatusDiscard,
            Status::Error => Category::StatusError,
            Status::Fatal => Category::StatusFatal,
            Status::Ok | Status::Pending => Category::Events,
        }
    }

    pub fn from_name(name: &str) -> Option<Category> {
        CATEGORIES
            .iter()
            .position(|(n, _)| *n == name)
            .map(|i| match i {
                0 => Category::Events,
                1 => Category::StatusWarning,
                2 => Category::StatusDiscard,
                3 => Category::StatusError,
                4 => Category::StatusFatal,
                _ => Category::All,
            })
    }
}

/// The logger of one instance.
///
/// Filtering: messages with status fmi2OK (events, information) are sent only when debug
/// logging is on (`loggingOn` of fmi2Instantiate / fmi2SetDebugLogging) and their category is
/// enabled. Warnings and discards are sent when their category is enabled (all are, unless the
/// environment switched them off with fmi2SetDebugLogging). Errors and fatal errors are always
/// sent, so that a refused call is never silent.
pub struct Logger {
    callback: Option<fmi2CallbackLogger>,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    pub logging_on: bool,
    /// One bit per category of [`CATEGORIES`].
    enabled: u32,
}

const ALL_CATEGORIES: u32 = (1 << CATEGORIES.len()) - 1;

impl Logger {
    pub fn new(
        callback: Option<fmi2CallbackLogger>,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Logger {
            callback,
            environment,
            instance_name: c_string(instance_name),
            logging_on,
            enabled: ALL_CATEGORIES,
        }
    }

    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// fmi2SetDebugLogging: with no categories, `logging_on` applies to all of them (section
    /// 2.1.5); otherwise to the listed ones. An unknown category name is an error.
    pub fn set_debug_logging(
        &mut self,
        logging_on: bool,
        categories: &[&str],
    ) -> Result<(), String> {
        let mut bits = 0u32;
        for name in categories {
            match Category::from_name(name) {
                Some(c) => bits |= 1 << c as u32,
                None => {
                    let known: Vec<&str> = CATEGORIES.iter().map(|(n, _)| *n).collect();
                    return Err(format!(
                        "unknown log category \"{name}\" (declared: {})",
                        known.join(", ")
                    ));
                }
            }
        }
        if categories.is_empty() {
            bits = ALL_CATEGORIES;
            self.logging_on = logging_on;
        } else if logging_on {
            self.logging_on = true;
        }
        if logging_on {
            self.enabled |= bits;
        } else {
            self.enabled &= !bits;
        }
        Ok(())
    }

    fn wants(&self, status: Status, category: Category) -> bool {
        let enabled = self.enabled & (1 << category as u32 | 1 << Category::All as u32) != 0;
        match status {
            Status::Error | Status::Fatal => true,
            Status::Warning | Status::Discard => enabled,
            Status::Ok | Status::Pending => self.logging_on && enabled,
        }
    }

    /// Sends `message` (prefixed with the instance name) to the environment's logger.
    pub fn log(&self, status: Status, category: Category, message: &str) {
        let Some(callback) = self.callback else {
            return;
        };
        if !self.wants(status, category) {
            return;
        }
        let text = c_string(&format!("[{}] {message}", self.instance_name()));
        // SAFETY: the callback was given by the environment in fmi2CallbackFunctions for this
        // instance and is called with the signature of fmi2CallbackLogger. All string arguments
        // are valid NUL-terminated C strings that outlive the call. The message is passed as the
        // single argument of the format "%s", so '%' characters in it are never interpreted.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status as i32,
                category.c_name().as_ptr(),
                c"%s".as_ptr(),
                text.as_ptr(),
            );
        }
    }
}

/// A C string of `text`, with interior NUL characters replaced.
pub fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\u{2400}")).unwrap_or_default()
}
