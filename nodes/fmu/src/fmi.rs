//! The FMI 3.0 functions a Co-Simulation host calls, loaded by name from the FMU's shared
//! library (hand-written over `libloading`: no bindgen, no libclang). Each call returns the
//! function's name and status on anything but fmi3OK/fmi3Warning; the FMU's log messages go to
//! stderr (the node's log).
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::Path;

type Instance = *mut c_void;
type State = *mut c_void;
type Status = c_int;
type LogFn = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

const STATUS: [&str; 5] = ["OK", "Warning", "Discard", "Error", "Fatal"];
const FATAL: Status = 4;
/// An FMU returned fmi3Fatal: no function of it may be called again, not even
/// fmi3FreeInstance (FMI 3.0 §2.2.3); the process ends soon after.
static FATAL_SEEN: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn status_name(s: Status) -> String {
    usize::try_from(s)
        .ok()
        .and_then(|i| STATUS.get(i))
        .map_or_else(|| format!("status {s}"), |n| format!("fmi3{n}"))
}

/// A call that did not return fmi3OK or fmi3Warning.
#[derive(Debug, Clone, PartialEq)]
pub struct CallError {
    pub function: &'static str,
    pub status: String,
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} returned {} (the FMU's log says why)",
            self.function, self.status
        )
    }
}

unsafe extern "C" fn log_message(
    _env: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU's NUL-terminated strings, valid during the call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    // Never a panic inside an extern "C" callback: a stderr that cannot be written loses
    // the message.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr().lock(),
        "fmu {} [{}]: {}",
        status_name(status),
        text(category),
        text(message)
    );
}

macro_rules! functions {
    ($($field:ident: $name:literal fn($($t:ty),*) $(-> $r:ty)?;)*) => {
        struct Functions {
            $($field: unsafe extern "C" fn($($t),*) $(-> $r)?,)*
        }
        impl Functions {
            /// Every function, or the first missing one by name.
            fn load(lib: &libloading::Library) -> Result<Functions, String> {
                Ok(Functions {
                    $($field: {
                        // SAFETY: the symbol's type is the one of fmi3FunctionTypes.h.
                        let s: libloading::Symbol<unsafe extern "C" fn($($t),*) $(-> $r)?> =
                            unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                                .map_err(|_| format!("the library exports no {}", $name))?;
                        *s
                    },)*
                })
            }
        }
    };
}

functions! {
    instantiate: "fmi3InstantiateCoSimulation" fn(*const c_char, *const c_char, *const c_char,
        bool, bool, bool, bool, *const u32, usize, *mut c_void, Option<LogFn>, *const c_void)
        -> Instance;
    free_instance: "fmi3FreeInstance" fn(Instance);
    enter_initialization: "fmi3EnterInitializationMode" fn(Instance, bool, f64, f64, bool, f64)
        -> Status;
    exit_initialization: "fmi3ExitInitializationMode" fn(Instance) -> Status;
    terminate: "fmi3Terminate" fn(Instance) -> Status;
    get_float64: "fmi3GetFloat64" fn(Instance, *const u32, usize, *mut f64, usize) -> Status;
    set_float64: "fmi3SetFloat64" fn(Instance, *const u32, usize, *const f64, usize) -> Status;
    get_uint64: "fmi3GetUInt64" fn(Instance, *const u32, usize, *mut u64, usize) -> Status;
    set_boolean: "fmi3SetBoolean" fn(Instance, *const u32, usize, *const bool, usize) -> Status;
    do_step: "fmi3DoStep" fn(Instance, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64)
        -> Status;
    get_state: "fmi3GetFMUState" fn(Instance, *mut State) -> Status;
    set_state: "fmi3SetFMUState" fn(Instance, State) -> Status;
    free_state: "fmi3FreeFMUState" fn(Instance, *mut State) -> Status;
    state_size: "fmi3SerializedFMUStateSize" fn(Instance, State, *mut usize) -> Status;
    serialize: "fmi3SerializeFMUState" fn(Instance, State, *mut u8, usize) -> Status;
    deserialize: "fmi3DeserializeFMUState" fn(Instance, *const u8, usize, *mut State) -> Status;
}

/// The environment variable naming libraries (colon-separated) to load with RTLD_GLOBAL
/// before an FMU's own: what an FMU that embeds an interpreter needs from its host (a
/// pythonfmu3 FMU: libpython, whose symbols its binary expects to find in the process).
pub const PRELOAD: &str = "COSIM_FMU_PRELOAD";

/// Load the libraries of [`PRELOAD`] (once a process: they stay loaded) and then `binary`.
fn load(binary: &Path) -> Result<libloading::Library, String> {
    static PRELOADED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    PRELOADED
        .get_or_init(|| {
            let Some(list) = std::env::var_os(PRELOAD) else {
                return Ok(());
            };
            for lib in std::env::split_paths(&list) {
                use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_NOW};
                // SAFETY: a library the user named to preload, kept for the process's life.
                let l = unsafe { Library::open(Some(&lib), RTLD_NOW | RTLD_GLOBAL) }
                    .map_err(|e| format!("{PRELOAD}: {}: {e}", lib.display()))?;
                std::mem::forget(l);
            }
            Ok(())
        })
        .clone()?;
    // SAFETY: loading runs the library's initialisers; an FMU is trusted code by design.
    unsafe { libloading::Library::new(binary) }.map_err(|e| {
        format!(
            "{}: cannot load: {e}{}",
            binary.display(),
            if e.to_string().contains("undefined symbol: _Py") {
                format!(" (an FMU that embeds Python: set {PRELOAD} to the path of libpython)")
            } else {
                String::new()
            }
        )
    })
}

/// Load `binary` and find every function the host calls, without instantiating it.
pub fn check_library(binary: &Path) -> Result<(), String> {
    let lib = load(binary)?;
    Functions::load(&lib)
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", binary.display()))
}

/// One instance of a loaded FMU. Freed (its states too) when dropped.
pub struct Fmu {
    f: Functions,
    instance: Instance,
    /// The state [`Fmu::keep`] got (null until then), freed with the instance.
    kept: State,
    _lib: libloading::Library,
}

fn check(function: &'static str, s: Status) -> Result<(), CallError> {
    if s == FATAL {
        FATAL_SEEN.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    if s == 0 || s == 1 {
        Ok(())
    } else {
        Err(CallError {
            function,
            status: status_name(s),
        })
    }
}

impl Fmu {
    /// Load `binary` and instantiate it for Co-Simulation (no event mode, no early return).
    pub fn instantiate(
        binary: &Path,
        name: &str,
        token: &str,
        resources: &str,
    ) -> Result<Fmu, String> {
        let lib = load(binary)?;
        let f = Functions::load(&lib).map_err(|e| format!("{}: {e}", binary.display()))?;
        let c = |s: &str| CString::new(s).map_err(|_| format!("{s:?} holds a NUL"));
        let (name, token, resources) = (c(name)?, c(token)?, c(resources)?);
        // SAFETY: strings outlive the call; no intermediate variables; a NULL environment.
        let instance = unsafe {
            (f.instantiate)(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                false,
                true,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message),
                std::ptr::null(),
            )
        };
        if instance.is_null() {
            return Err(
                "fmi3InstantiateCoSimulation returned NULL (the FMU's log says why)".into(),
            );
        }
        Ok(Fmu {
            f,
            instance,
            kept: std::ptr::null_mut(),
            _lib: lib,
        })
    }

    pub fn enter_initialization(&mut self, start: f64) -> Result<(), CallError> {
        // SAFETY: our live instance.
        check("fmi3EnterInitializationMode", unsafe {
            (self.f.enter_initialization)(self.instance, false, 0.0, start, false, 0.0)
        })
    }

    pub fn exit_initialization(&mut self) -> Result<(), CallError> {
        // SAFETY: our live instance.
        check("fmi3ExitInitializationMode", unsafe {
            (self.f.exit_initialization)(self.instance)
        })
    }

    pub fn terminate(&mut self) -> Result<(), CallError> {
        // SAFETY: our live instance.
        check("fmi3Terminate", unsafe {
            (self.f.terminate)(self.instance)
        })
    }

    pub fn get_float64(&mut self, vr: u32, values: &mut [f64]) -> Result<(), CallError> {
        // SAFETY: one reference and a buffer of the length passed.
        check("fmi3GetFloat64", unsafe {
            (self.f.get_float64)(self.instance, &vr, 1, values.as_mut_ptr(), values.len())
        })
    }

    pub fn set_float64(&mut self, vr: u32, values: &[f64]) -> Result<(), CallError> {
        // SAFETY: one reference and a buffer of the length passed.
        check("fmi3SetFloat64", unsafe {
            (self.f.set_float64)(self.instance, &vr, 1, values.as_ptr(), values.len())
        })
    }

    pub fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), CallError> {
        // SAFETY: one reference, one value.
        check("fmi3SetBoolean", unsafe {
            (self.f.set_boolean)(self.instance, &vr, 1, &value, 1)
        })
    }

    /// Keep the FMU's state now (fmi3GetFMUState, into the one state this host keeps: the
    /// FMU overwrites it after the first time).
    pub fn keep(&mut self) -> Result<(), CallError> {
        // SAFETY: our instance and the state it made (or null the first time).
        check("fmi3GetFMUState", unsafe {
            (self.f.get_state)(self.instance, &mut self.kept)
        })
    }

    /// Return to the state [`Fmu::keep`] kept (fmi3SetFMUState).
    pub fn restore(&mut self) -> Result<(), CallError> {
        if self.kept.is_null() {
            return Err(CallError {
                function: "fmi3SetFMUState",
                status: "not called: no state was kept".into(),
            });
        }
        // SAFETY: a state of our instance.
        check("fmi3SetFMUState", unsafe {
            (self.f.set_state)(self.instance, self.kept)
        })
    }

    pub fn get_uint64(&mut self, vr: u32) -> Result<u64, CallError> {
        let mut v = 0u64;
        // SAFETY: one reference, one value.
        check("fmi3GetUInt64", unsafe {
            (self.f.get_uint64)(self.instance, &vr, 1, &mut v, 1)
        })?;
        Ok(v)
    }

    /// DoStep from `t` by `h`; an FMU that asks to terminate or returns early is an error.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), CallError> {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: our live instance and out-parameters.
        let s = unsafe {
            (self.f.do_step)(
                self.instance,
                t,
                h,
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        check("fmi3DoStep", s)?;
        if terminate || early {
            return Err(CallError {
                function: "fmi3DoStep",
                status: format!(
                    "fmi3OK with {} at t = {last}",
                    if terminate {
                        "terminateSimulation"
                    } else {
                        "an early return"
                    }
                ),
            });
        }
        Ok(())
    }

    /// The FMU's state now, serialized.
    pub fn serialize(&self) -> Result<Vec<u8>, CallError> {
        let mut s: State = std::ptr::null_mut();
        // SAFETY: a fresh state of our instance, freed below on every path.
        check("fmi3GetFMUState", unsafe {
            (self.f.get_state)(self.instance, &mut s)
        })?;
        let mut size = 0usize;
        let r = check("fmi3SerializedFMUStateSize", unsafe {
            (self.f.state_size)(self.instance, s, &mut size)
        })
        .and_then(|()| {
            let mut bytes = vec![0u8; size];
            check("fmi3SerializeFMUState", unsafe {
                (self.f.serialize)(self.instance, s, bytes.as_mut_ptr(), size)
            })
            .map(|()| bytes)
        });
        // SAFETY: the state made above.
        unsafe { (self.f.free_state)(self.instance, &mut s) };
        r
    }

    /// Set the FMU to a serialized state.
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<(), CallError> {
        let mut s: State = std::ptr::null_mut();
        // SAFETY: the bytes' buffer and length; the state made is freed on every path.
        check("fmi3DeserializeFMUState", unsafe {
            (self.f.deserialize)(self.instance, bytes.as_ptr(), bytes.len(), &mut s)
        })?;
        let r = check("fmi3SetFMUState", unsafe {
            (self.f.set_state)(self.instance, s)
        });
        unsafe { (self.f.free_state)(self.instance, &mut s) };
        r
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if FATAL_SEEN.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        // SAFETY: our instance and its kept state, freed once, before the library unloads.
        unsafe {
            if !self.kept.is_null() {
                (self.f.free_state)(self.instance, &mut self.kept);
            }
            (self.f.free_instance)(self.instance)
        };
    }
}
