//! Loading an FMU's shared library and resolving its fmi2 functions once.

use std::ffi::CStr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize};

use super::LoadError;
use super::archive::Extracted;
use super::ffi::*;

/// The platform folder of `binaries/` for this build (FMI 2.0 section 2.3).
pub(crate) const PLATFORM: &str = if cfg!(all(target_os = "linux", target_pointer_width = "64")) {
    "linux64"
} else if cfg!(all(target_os = "linux", target_pointer_width = "32")) {
    "linux32"
} else if cfg!(all(target_os = "macos", target_pointer_width = "64")) {
    "darwin64"
} else if cfg!(all(target_os = "windows", target_pointer_width = "64")) {
    "win64"
} else {
    "win32"
};

/// The shared-library suffix of this platform.
pub(crate) const LIBRARY_SUFFIX: &str = if cfg!(target_os = "macos") {
    "dylib"
} else if cfg!(target_os = "windows") {
    "dll"
} else {
    "so"
};

/// Functions every FMU exports (section 2.1).
pub(crate) struct CommonFns {
    pub get_types_platform: GetTypesPlatform,
    pub get_version: GetVersion,
    pub set_debug_logging: SetDebugLogging,
    pub instantiate: Instantiate,
    pub free_instance: FreeInstance,
    pub setup_experiment: SetupExperiment,
    pub enter_initialization_mode: ComponentFn,
    pub exit_initialization_mode: ComponentFn,
    pub terminate: ComponentFn,
    pub reset: ComponentFn,
    pub get_real: GetReal,
    pub get_integer: GetInteger,
    pub get_boolean: GetBoolean,
    pub get_string: GetString,
    pub set_real: SetReal,
    pub set_integer: SetInteger,
    pub set_boolean: SetBoolean,
    pub set_string: SetString,
    /// Optional: only FMUs with providesDirectionalDerivative="true" must export it.
    pub get_directional_derivative: Option<GetDirectionalDerivative>,
}

/// Model Exchange functions (section 3.2).
pub(crate) struct MeFns {
    pub enter_event_mode: ComponentFn,
    pub new_discrete_states: NewDiscreteStates,
    pub enter_continuous_time_mode: ComponentFn,
    pub completed_integrator_step: CompletedIntegratorStep,
    pub set_time: SetTime,
    pub set_continuous_states: SetContinuousStates,
    pub get_derivatives: GetRealArray,
    pub get_event_indicators: GetRealArray,
    pub get_continuous_states: GetRealArray,
    pub get_nominals_of_continuous_states: GetRealArray,
}

/// Co-Simulation functions (section 4.2). The status queries are only needed after
/// fmi2Discard; a library without them still loads.
pub(crate) struct CsFns {
    pub do_step: DoStep,
    pub get_real_status: Option<GetRealStatus>,
    pub get_boolean_status: Option<GetBooleanStatus>,
}

/// fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate (section 2.1.8): resolved when the library
/// exports all three; used to roll a system back to the start of a rejected step.
pub(crate) struct StateFns {
    pub get: GetFmuState,
    pub set: SetFmuState,
    pub free: FreeFmuState,
}

/// The functions the standard requires every FMU to export (fmi2Functions.h, sections 2.1, 3.2,
/// 4.2) that the runner resolves only when it calls them, or never: a library lacking one still
/// loads, with a warning naming it (fmpy refuses such an FMU outright).
const REQUIRED_COMMON: &[&str] = &[
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
];
const REQUIRED_CS: &[&str] = &[
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// One loaded shared library with its resolved functions. Instances hold it in an `Arc`, so it
/// stays loaded (and its extracted folder on disk) while any instance lives.
pub(crate) struct Library {
    pub path: PathBuf,
    pub common: CommonFns,
    pub me: Option<MeFns>,
    pub cs: Option<CsFns>,
    pub fmu_state: Option<StateFns>,
    /// Set when any instance returned fmi2Fatal: "it is not possible to call any other function
    /// for any of the FMU instances" (section 2.1.3), not even fmi2FreeInstance.
    pub fatal: AtomicBool,
    /// Live instances, for canBeInstantiatedOnlyOncePerProcess.
    pub live_instances: AtomicUsize,
    // Field order matters: the library is unloaded before the folder holding it is removed.
    _library: libloading::Library,
    _files: Arc<Extracted>,
}

impl Library {
    /// Load `binaries/<platform>/<model_identifier>.<suffix>` and resolve the functions of the
    /// common API plus those of the requested interfaces.
    pub(crate) fn load(
        fmu_path: &Path,
        files: Arc<Extracted>,
        model_identifier: &str,
        model_exchange: bool,
        co_simulation: bool,
    ) -> Result<Library, LoadError> {
        let binaries = files.root().join("binaries");
        let path = binaries
            .join(PLATFORM)
            .join(format!("{model_identifier}.{LIBRARY_SUFFIX}"));
        if !path.is_file() {
            return Err(LoadError::MissingBinary {
                path: fmu_path.to_owned(),
                expected: format!("binaries/{PLATFORM}/{model_identifier}.{LIBRARY_SUFFIX}"),
                available: available_binaries(&binaries),
            });
        }
        let library = open_library(&path).map_err(|e| LoadError::Library {
            path: fmu_path.to_owned(),
            library: path.clone(),
            message: explain_load_failure(e.to_string()),
        })?;

        let resolver = Resolver {
            fmu_path,
            library_path: &path,
            library: &library,
        };
        // SAFETY (for every `resolver.get::<T>` below): each symbol is resolved with the function
        // type the FMI 2.0 header fmi2FunctionTypes.h declares for it, for the "default" types
        // platform, which is checked right after (fmi2GetTypesPlatform).
        let common = unsafe {
            CommonFns {
                get_types_platform: resolver.get("fmi2GetTypesPlatform")?,
                get_version: resolver.get("fmi2GetVersion")?,
                set_debug_logging: resolver.get("fmi2SetDebugLogging")?,
                instantiate: resolver.get("fmi2Instantiate")?,
                free_instance: resolver.get("fmi2FreeInstance")?,
                setup_experiment: resolver.get("fmi2SetupExperiment")?,
                enter_initialization_mode: resolver.get("fmi2EnterInitializationMode")?,
                exit_initialization_mode: resolver.get("fmi2ExitInitializationMode")?,
                terminate: resolver.get("fmi2Terminate")?,
                reset: resolver.get("fmi2Reset")?,
                get_real: resolver.get("fmi2GetReal")?,
                get_integer: resolver.get("fmi2GetInteger")?,
                get_boolean: resolver.get("fmi2GetBoolean")?,
                get_string: resolver.get("fmi2GetString")?,
                set_real: resolver.get("fmi2SetReal")?,
                set_integer: resolver.get("fmi2SetInteger")?,
                set_boolean: resolver.get("fmi2SetBoolean")?,
                set_string: resolver.get("fmi2SetString")?,
                get_directional_derivative: resolver.get_optional("fmi2GetDirectionalDerivative"),
            }
        };
        let me = if model_exchange {
            // SAFETY: as above, types from fmi2FunctionTypes.h.
            Some(unsafe {
                MeFns {
                    enter_event_mode: resolver.get("fmi2EnterEventMode")?,
                    new_discrete_states: resolver.get("fmi2NewDiscreteStates")?,
                    enter_continuous_time_mode: resolver.get("fmi2EnterContinuousTimeMode")?,
                    completed_integrator_step: resolver.get("fmi2CompletedIntegratorStep")?,
                    set_time: resolver.get("fmi2SetTime")?,
                    set_continuous_states: resolver.get("fmi2SetContinuousStates")?,
                    get_derivatives: resolver.get("fmi2GetDerivatives")?,
                    get_event_indicators: resolver.get("fmi2GetEventIndicators")?,
                    get_continuous_states: resolver.get("fmi2GetContinuousStates")?,
                    get_nominals_of_continuous_states: resolver
                        .get("fmi2GetNominalsOfContinuousStates")?,
                }
            })
        } else {
            None
        };
        let cs = if co_simulation {
            // SAFETY: as above, types from fmi2FunctionTypes.h.
            Some(unsafe {
                CsFns {
                    do_step: resolver.get("fmi2DoStep")?,
                    get_real_status: resolver.get_optional("fmi2GetRealStatus"),
                    get_boolean_status: resolver.get_optional("fmi2GetBooleanStatus"),
                }
            })
        } else {
            None
        };

        // SAFETY: the types of fmi2FunctionTypes.h, as above.
        let fmu_state = unsafe {
            match (
                resolver.get_optional("fmi2GetFMUstate"),
                resolver.get_optional("fmi2SetFMUstate"),
                resolver.get_optional("fmi2FreeFMUstate"),
            ) {
                (Some(get), Some(set), Some(free)) => Some(StateFns { get, set, free }),
                _ => None,
            }
        };
        let required = REQUIRED_COMMON
            .iter()
            .chain(if co_simulation { REQUIRED_CS } else { &[] });
        let missing: Vec<&str> = required
            .copied()
            .filter(|name| !resolver.exports(name))
            .collect();
        if !missing.is_empty() {
            eprintln!(
                "warning: {}: binaries/{PLATFORM}/{model_identifier}.{LIBRARY_SUFFIX} does not \
                 export {}, which FMI 2.0 requires of every FMU (fmi2Functions.h); the run goes \
                 on without {}",
                fmu_path.display(),
                missing.join(", "),
                if missing.len() == 1 { "it" } else { "them" }
            );
        }

        // Section 2.1.2/2.1.4: the library must implement the standard's "default" platform
        // types and version "2.0" of the API.
        // SAFETY: both functions take no argument and return a static NUL-terminated string.
        let version = unsafe { static_text((common.get_version)()) };
        if version != "2.0" {
            return Err(LoadError::WrongPlatform {
                path: fmu_path.to_owned(),
                library: path,
                function: "fmi2GetVersion",
                found: version,
                expected: "2.0",
            });
        }
        // SAFETY: as above.
        let types_platform = unsafe { static_text((common.get_types_platform)()) };
        if types_platform != "default" {
            return Err(LoadError::WrongPlatform {
                path: fmu_path.to_owned(),
                library: path,
                function: "fmi2GetTypesPlatform",
                found: types_platform,
                expected: "default",
            });
        }

        Ok(Library {
            path,
            common,
            me,
            cs,
            fmu_state,
            fatal: AtomicBool::new(false),
            live_instances: AtomicUsize::new(0),
            _library: library,
            _files: files,
        })
    }
}

/// Open with RTLD_NOW (undefined symbols fail here, with the loader's message, rather than at
/// the first call) and RTLD_LOCAL (two FMUs exporting the same fmi2 names do not collide).
#[cfg(unix)]
fn open_library(path: &Path) -> Result<libloading::Library, libloading::Error> {
    use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};
    // SAFETY: loading a library runs its initialisers; that is the point of loading an FMU, and
    // the runner trusts the FMU it is asked to run as much as any tool does (fmpy, Dymola).
    unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }.map(Into::into)
}

#[cfg(not(unix))]
fn open_library(path: &Path) -> Result<libloading::Library, libloading::Error> {
    // SAFETY: as above: running the FMU's initialisers is what loading it means.
    unsafe { libloading::Library::new(path) }
}

struct Resolver<'a> {
    fmu_path: &'a Path,
    library_path: &'a Path,
    library: &'a libloading::Library,
}

impl Resolver<'_> {
    /// # Safety
    /// `T` must be the function-pointer type of the symbol `name`.
    unsafe fn get<T: Copy>(&self, name: &'static str) -> Result<T, LoadError> {
        // SAFETY: forwarded to the caller (the type); the pointer is copied out of the Symbol
        // but the library it points into lives as long as the `Library` struct holding both.
        unsafe { self.get_optional(name) }.ok_or_else(|| LoadError::MissingSymbol {
            path: self.fmu_path.to_owned(),
            library: self.library_path.to_owned(),
            symbol: name,
        })
    }

    /// # Safety
    /// `T` must be the function-pointer type of the symbol `name`.
    unsafe fn get_optional<T: Copy>(&self, name: &'static str) -> Option<T> {
        // SAFETY: forwarded to the caller.
        unsafe { self.library.get::<T>(name.as_bytes()) }
            .ok()
            .map(|symbol| *symbol)
    }
}

impl Resolver<'_> {
    /// Whether the library exports `name` (looked up, never called).
    fn exports(&self, name: &str) -> bool {
        // SAFETY: only the symbol's address is read (as an untyped pointer); nothing is called.
        unsafe { self.library.get::<*const std::ffi::c_void>(name.as_bytes()) }.is_ok()
    }
}

/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn static_text(p: *const std::ffi::c_char) -> String {
    if p.is_null() {
        "(NULL)".to_owned()
    } else {
        // SAFETY: non-NULL and NUL-terminated by the caller's guarantee.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// The loader's message, with a hint for the one common case a user can fix: a library built to
/// run inside a Python process (PythonFMU exports on Linux do not link libpython but use the
/// interpreter's symbols), which needs libpython preloaded into the runner.
fn explain_load_failure(message: String) -> String {
    if message.contains("undefined symbol: Py") || message.contains("undefined symbol: _Py") {
        format!(
            "{message} (the library expects the Python runtime in the process, as PythonFMU \
             exports do: run with LD_PRELOAD set to the libpython shared library of the Python the \
             FMU was built for, e.g. LD_PRELOAD=$(python3 -c \"import sysconfig as s; \
             print(s.get_config_var('LIBDIR') + '/' + s.get_config_var('INSTSONAME'))\"))"
        )
    } else {
        message
    }
}

/// What binaries/ holds, e.g. "darwin64 (Lag.dylib), win64 (Lag.dll)", or "none".
fn available_binaries(binaries: &Path) -> String {
    let mut platforms: Vec<String> = std::fs::read_dir(binaries)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|entry| entry.path().is_dir())
        .map(|entry| {
            let mut files: Vec<String> = std::fs::read_dir(entry.path())
                .into_iter()
                .flatten()
                .flatten()
                .map(|f| f.file_name().to_string_lossy().into_owned())
                .collect();
            files.sort();
            let platform = entry.file_name().to_string_lossy().into_owned();
            if files.is_empty() {
                format!("{platform} (empty)")
            } else {
                format!("{platform} ({})", files.join(", "))
            }
        })
        .collect();
    platforms.sort();
    if platforms.is_empty() {
        "none (no binaries/ folder: a source-only FMU?)".to_owned()
    } else {
        platforms.join(", ")
    }
}
