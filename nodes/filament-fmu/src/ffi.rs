//! The FMI 3.0 C interface: all 75 `fmi3*` functions of `fmi3FunctionTypes.h`, over
//! [`crate::instance::Instance`]. Co-Simulation only: Model Exchange and Scheduled Execution
//! instantiation return NULL; the functions of events, clocks, configuration mode, derivatives
//! and Model Exchange log why and return `fmi3Error`. Every entry point runs inside
//! `catch_unwind` (a panic is logged and returns `fmi3Fatal`: none crosses into the host).
//!
//! The raw pointers are the host's, under the FMI 3.0 contract (instance pointers made by
//! `fmi3InstantiateCoSimulation`, arrays of the lengths passed with them); each dereference
//! below is one such pointer, checked for NULL first.
#![allow(unsafe_code)]
#![allow(clippy::missing_safety_doc)]

use crate::description::SCENE_FILE;
use crate::instance::{FmiError, Instance};
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

pub type Fmi3Status = c_int;
pub const FMI3_OK: Fmi3Status = 0;
pub const FMI3_ERROR: Fmi3Status = 3;
pub const FMI3_FATAL: Fmi3Status = 4;

type Fmi3Instance = *mut c_void;
type Fmi3FmuState = *mut c_void;
type LogMessage = Option<
    unsafe extern "C" fn(
        env: *mut c_void,
        status: Fmi3Status,
        category: *const c_char,
        message: *const c_char,
    ),
>;

/// What the host holds as an `fmi3Instance`.
struct Handle {
    instance: Instance,
    name: String,
    env: *mut c_void,
    log: LogMessage,
    logging_on: bool,
    /// A call panicked: the instance's state is unknown, every later call returns fmi3Fatal.
    poisoned: bool,
}

impl Handle {
    /// Errors and fatal errors are always logged; anything less only with logging on.
    fn log(&self, status: Fmi3Status, category: &str, message: &str) {
        if status < FMI3_ERROR && !self.logging_on {
            return;
        }
        log(
            self.log,
            self.env,
            status,
            category,
            &format!("{}: {message}", self.name),
        );
    }
}

fn log(log: LogMessage, env: *mut c_void, status: Fmi3Status, category: &str, message: &str) {
    let Some(f) = log else { return };
    let clean = |s: &str| CString::new(s.replace('\0', " ")).expect("no NUL left");
    let (c, m) = (clean(category), clean(message));
    // SAFETY: the host's callback, given NUL-terminated strings that outlive the call.
    unsafe { f(env, status, c.as_ptr(), m.as_ptr()) };
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// Run `f` on the instance: Ok → fmi3OK, an error → logged, fmi3Error; a panic → logged,
/// fmi3Fatal.
fn with(
    instance: Fmi3Instance,
    call: &str,
    f: impl FnOnce(&mut Instance) -> Result<(), FmiError>,
) -> Fmi3Status {
    if instance.is_null() {
        return FMI3_ERROR;
    }
    let h = instance.cast::<Handle>();
    // SAFETY: a non-NULL instance is one fmi3InstantiateCoSimulation made (FMI 3.0 §2.3.1),
    // used by one thread at a time.
    if unsafe { (*h).poisoned } {
        unsafe { &*h }.log(
            FMI3_FATAL,
            "logStatusError",
            &format!("{call}: an earlier call panicked; only fmi3FreeInstance is left"),
        );
        return FMI3_FATAL;
    }
    let r = catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut (*h).instance })));
    if r.is_err() {
        // SAFETY: as above; the closure's borrow has ended.
        unsafe { (*h).poisoned = true };
    }
    // SAFETY: as above.
    let h = unsafe { &*h };
    match r {
        Ok(Ok(())) => FMI3_OK,
        Ok(Err(e)) => {
            h.log(FMI3_ERROR, "logStatusError", &format!("{call}: {e}"));
            FMI3_ERROR
        }
        Err(p) => {
            h.log(
                FMI3_FATAL,
                "logStatusError",
                &format!("{call}: panicked: {}", panic_text(&*p)),
            );
            FMI3_FATAL
        }
    }
}

fn refuse(instance: Fmi3Instance, call: &str, why: &str) -> Fmi3Status {
    with(instance, call, |_| Err(FmiError(why.into())))
}

/// A slice of the host's array (an empty one for a NULL pointer with length 0).
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], FmiError> {
    match (p.is_null(), n) {
        (_, 0) => Ok(&[]),
        (true, _) => Err(FmiError(format!("a NULL array of length {n}"))),
        // SAFETY: the host's array of n elements (FMI 3.0 §2.2.6).
        (false, _) => Ok(unsafe { std::slice::from_raw_parts(p, n) }),
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], FmiError> {
    match (p.is_null(), n) {
        (_, 0) => Ok(&mut []),
        (true, _) => Err(FmiError(format!("a NULL array of length {n}"))),
        // SAFETY: the host's array of n elements, ours to write during the call.
        (false, _) => Ok(unsafe { std::slice::from_raw_parts_mut(p, n) }),
    }
}

unsafe fn text(p: *const c_char, what: &str) -> Result<String, FmiError> {
    if p.is_null() {
        return Err(FmiError(format!("{what} is NULL")));
    }
    // SAFETY: a NUL-terminated string of the host.
    Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: Fmi3Instance,
    logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Fmi3Status {
    if instance.is_null() {
        return FMI3_ERROR;
    }
    // SAFETY: an instance of ours (see `with`).
    unsafe { (*instance.cast::<Handle>()).logging_on = logging_on };
    FMI3_OK
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log_message: LogMessage,
) -> Fmi3Instance {
    log(
        log_message,
        env,
        FMI3_ERROR,
        "logStatusError",
        "fmi3InstantiateModelExchange: this FMU is for Co-Simulation only",
    );
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log_message: LogMessage,
    _clock_update: *const c_void,
    _lock_preemption: *const c_void,
    _unlock_preemption: *const c_void,
) -> Fmi3Instance {
    log(
        log_message,
        env,
        FMI3_ERROR,
        "logStatusError",
        "fmi3InstantiateScheduledExecution: this FMU is for Co-Simulation only",
    );
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const u32,
    _n_required_intermediate_variables: usize,
    env: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: *const c_void,
) -> Fmi3Instance {
    let made = catch_unwind(AssertUnwindSafe(|| -> Result<Handle, FmiError> {
        // SAFETY: the host's strings (FMI 3.0 §2.3.1).
        let name = unsafe { text(instance_name, "instanceName") }?;
        let token = unsafe { text(token, "instantiationToken") }?;
        let resources = unsafe { text(resource_path, "resourcePath") }?;
        if event_mode_used {
            return Err(FmiError(
                "eventModeUsed = true: this FMU has no event mode (hasEventMode = false)".into(),
            ));
        }
        let path = std::path::Path::new(&resources).join(SCENE_FILE);
        let scene = std::fs::read_to_string(&path)
            .map_err(|e| FmiError(format!("{}: {e}", path.display())))?;
        let instance = Instance::new(&scene, &token)?;
        Ok(Handle {
            instance,
            name,
            env,
            log: log_message,
            logging_on,
            poisoned: false,
        })
    }));
    let why = match made {
        Ok(Ok(h)) => return Box::into_raw(Box::new(h)).cast(),
        Ok(Err(e)) => e.0,
        Err(p) => format!("panicked: {}", panic_text(&*p)),
    };
    log(
        log_message,
        env,
        FMI3_ERROR,
        "logStatusError",
        &format!("fmi3InstantiateCoSimulation: {why}"),
    );
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Fmi3Instance) {
    if !instance.is_null() {
        // SAFETY: made by Box::into_raw in fmi3InstantiateCoSimulation, freed once (§2.3.1).
        let h = unsafe { Box::from_raw(instance.cast::<Handle>()) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(h)));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Fmi3Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Fmi3Status {
    with(instance, "fmi3EnterInitializationMode", |i| {
        i.enter_initialization_mode(start_time)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Fmi3Instance) -> Fmi3Status {
    with(instance, "fmi3ExitInitializationMode", |i| {
        i.exit_initialization_mode()
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: Fmi3Instance) -> Fmi3Status {
    with(instance, "fmi3Terminate", |i| i.terminate())
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: Fmi3Instance) -> Fmi3Status {
    with(instance, "fmi3Reset", |i| i.reset())
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut f64,
    n_values: usize,
) -> Fmi3Status {
    with(instance, "fmi3GetFloat64", |i| {
        // SAFETY: the host's arrays of the lengths given.
        let refs = unsafe { slice(value_references, n_value_references) }?;
        let values = unsafe { slice_mut(values, n_values) }?;
        i.get_float64(refs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *const f64,
    n_values: usize,
) -> Fmi3Status {
    with(instance, "fmi3SetFloat64", |i| {
        // SAFETY: the host's arrays of the lengths given.
        let refs = unsafe { slice(value_references, n_value_references) }?;
        let values = unsafe { slice(values, n_values) }?;
        i.set_float64(refs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut bool,
    n_values: usize,
) -> Fmi3Status {
    with(instance, "fmi3GetBoolean", |i| {
        // SAFETY: the host's arrays of the lengths given.
        let refs = unsafe { slice(value_references, n_value_references) }?;
        let values = unsafe { slice_mut(values, n_values) }?;
        i.get_boolean(refs, values)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *const u8,
    n_values: usize,
) -> Fmi3Status {
    with(instance, "fmi3SetBoolean", |i| {
        // SAFETY: the host's arrays of the lengths given; fmi3Boolean is C's bool, read as
        // bytes (any non-zero byte is true) so that no byte a host writes is undefined here.
        let refs = unsafe { slice(value_references, n_value_references) }?;
        let bytes = unsafe { slice(values, n_values) }?;
        let values: Vec<bool> = bytes.iter().map(|&b| b != 0).collect();
        i.set_boolean(refs, &values)
    })
}

/// Get and Set of the types this FMU has no variable of: fine for no value reference, an
/// error naming the first otherwise.
macro_rules! no_variables {
    ($($name:ident, $kind:literal, ($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: Fmi3Instance,
            value_references: *const u32,
            n_value_references: usize,
            $($arg: $ty),*
        ) -> Fmi3Status {
            $(let _ = $arg;)*
            with(instance, stringify!($name), |_| {
                // SAFETY: the host's array of the length given.
                match unsafe { slice(value_references, n_value_references) }?.first() {
                    None => Ok(()),
                    Some(r) => Err(FmiError(format!(
                        "value reference {r}: this FMU has no {} variable (all are Float64 but the Boolean iterated)",
                        $kind
                    ))),
                }
            })
        }
    )*};
}

no_variables! {
    fmi3GetFloat32, "Float32", (values: *mut f32, n_values: usize);
    fmi3GetInt8, "Int8", (values: *mut i8, n_values: usize);
    fmi3GetUInt8, "UInt8", (values: *mut u8, n_values: usize);
    fmi3GetInt16, "Int16", (values: *mut i16, n_values: usize);
    fmi3GetUInt16, "UInt16", (values: *mut u16, n_values: usize);
    fmi3GetInt32, "Int32", (values: *mut i32, n_values: usize);
    fmi3GetUInt32, "UInt32", (values: *mut u32, n_values: usize);
    fmi3GetInt64, "Int64", (values: *mut i64, n_values: usize);
    fmi3GetUInt64, "UInt64", (values: *mut u64, n_values: usize);
    fmi3GetString, "String", (values: *mut *const c_char, n_values: usize);
    fmi3GetBinary, "Binary", (value_sizes: *mut usize, values: *mut *const u8, n_values: usize);
    fmi3GetClock, "Clock", (values: *mut bool);
    fmi3SetFloat32, "Float32", (values: *const f32, n_values: usize);
    fmi3SetInt8, "Int8", (values: *const i8, n_values: usize);
    fmi3SetUInt8, "UInt8", (values: *const u8, n_values: usize);
    fmi3SetInt16, "Int16", (values: *const i16, n_values: usize);
    fmi3SetUInt16, "UInt16", (values: *const u16, n_values: usize);
    fmi3SetInt32, "Int32", (values: *const i32, n_values: usize);
    fmi3SetUInt32, "UInt32", (values: *const u32, n_values: usize);
    fmi3SetInt64, "Int64", (values: *const i64, n_values: usize);
    fmi3SetUInt64, "UInt64", (values: *const u64, n_values: usize);
    fmi3SetString, "String", (values: *const *const c_char, n_values: usize);
    fmi3SetBinary, "Binary", (value_sizes: *const usize, values: *const *const u8, n_values: usize);
    fmi3SetClock, "Clock", (values: *const bool);
}

/// The functions of what this FMU does not have: logged, fmi3Error.
macro_rules! unsupported {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: Fmi3Instance, $($arg: $ty),*) -> Fmi3Status {
            $(let _ = $arg;)*
            refuse(
                instance,
                stringify!($name),
                "not supported: a Co-Simulation FMU without event mode, clocks, \
                 configuration mode, dependencies or derivatives",
            )
        }
    )*};
}

unsupported! {
    fmi3EnterEventMode();
    fmi3GetNumberOfVariableDependencies(value_reference: u32, n: *mut usize);
    fmi3GetVariableDependencies(dependent: u32, element_indices_of_dependent: *mut usize,
        independents: *mut u32, element_indices_of_independents: *mut usize,
        dependency_kinds: *mut c_int, n: usize);
    fmi3GetDirectionalDerivative(unknowns: *const u32, n_unknowns: usize, knowns: *const u32,
        n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64,
        n_sensitivity: usize);
    fmi3GetAdjointDerivative(unknowns: *const u32, n_unknowns: usize, knowns: *const u32,
        n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64,
        n_sensitivity: usize);
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3GetIntervalDecimal(refs: *const u32, n: usize, intervals: *mut f64,
        qualifiers: *mut c_int);
    fmi3GetIntervalFraction(refs: *const u32, n: usize, counters: *mut u64,
        resolutions: *mut u64, qualifiers: *mut c_int);
    fmi3GetShiftDecimal(refs: *const u32, n: usize, shifts: *mut f64);
    fmi3GetShiftFraction(refs: *const u32, n: usize, counters: *mut u64,
        resolutions: *mut u64);
    fmi3SetIntervalDecimal(refs: *const u32, n: usize, intervals: *const f64);
    fmi3SetIntervalFraction(refs: *const u32, n: usize, counters: *const u64,
        resolutions: *const u64);
    fmi3SetShiftDecimal(refs: *const u32, n: usize, shifts: *const f64);
    fmi3SetShiftFraction(refs: *const u32, n: usize, counters: *const u64,
        resolutions: *const u64);
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(discrete_states_need_update: *mut bool,
        terminate_simulation: *mut bool, nominals_changed: *mut bool,
        values_changed: *mut bool, next_event_time_defined: *mut bool,
        next_event_time: *mut f64);
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(no_set_fmu_state_prior: bool, enter_event_mode: *mut bool,
        terminate_simulation: *mut bool);
    fmi3SetTime(time: f64);
    fmi3SetContinuousStates(states: *const f64, n: usize);
    fmi3GetContinuousStateDerivatives(derivatives: *mut f64, n: usize);
    fmi3GetEventIndicators(indicators: *mut f64, n: usize);
    fmi3GetContinuousStates(states: *mut f64, n: usize);
    fmi3GetNominalsOfContinuousStates(nominals: *mut f64, n: usize);
    fmi3GetNumberOfEventIndicators(n: *mut usize);
    fmi3GetNumberOfContinuousStates(n: *mut usize);
    fmi3EnterStepMode();
    fmi3GetOutputDerivatives(refs: *const u32, n: usize, orders: *const i32,
        values: *mut f64, n_values: usize);
    fmi3ActivateModelPartition(clock_reference: u32, activation_time: f64);
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Fmi3Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Fmi3Status {
    with(instance, "fmi3DoStep", |i| {
        let r = i.do_step(current_communication_point, communication_step_size);
        // SAFETY: the host's out-parameters, each checked for NULL.
        unsafe {
            for flag in [event_handling_needed, terminate_simulation, early_return] {
                if !flag.is_null() {
                    *flag = false;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.time();
            }
        }
        r
    })
}

/// An FMU state: the bytes of [`Instance::save`], boxed.
type StateBox = Vec<u8>;

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: Fmi3Instance,
    state: *mut Fmi3FmuState,
) -> Fmi3Status {
    with(instance, "fmi3GetFMUState", |i| {
        if state.is_null() {
            return Err(FmiError("FMUState is NULL".into()));
        }
        let bytes = i.save()?;
        // SAFETY: the host's out-parameter; a non-NULL state in it is one of ours, reused
        // (FMI 3.0 §2.2.11).
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(bytes)).cast();
            } else {
                *(*state).cast::<StateBox>() = bytes;
            }
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: Fmi3Instance,
    state: Fmi3FmuState,
) -> Fmi3Status {
    with(instance, "fmi3SetFMUState", |i| {
        if state.is_null() {
            return Err(FmiError("FMUState is NULL".into()));
        }
        // SAFETY: a state made by fmi3GetFMUState or fmi3DeserializeFMUState.
        i.restore(unsafe { &*state.cast::<StateBox>() })
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: Fmi3Instance,
    state: *mut Fmi3FmuState,
) -> Fmi3Status {
    with(instance, "fmi3FreeFMUState", |_| {
        // SAFETY: the host's pointer to a state of ours (or to NULL: nothing to free).
        unsafe {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw((*state).cast::<StateBox>()));
                *state = std::ptr::null_mut();
            }
        }
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: Fmi3Instance,
    state: Fmi3FmuState,
    size: *mut usize,
) -> Fmi3Status {
    with(instance, "fmi3SerializedFMUStateSize", |_| {
        if state.is_null() || size.is_null() {
            return Err(FmiError("FMUState or size is NULL".into()));
        }
        // SAFETY: a state of ours; the host's out-parameter.
        unsafe { *size = (*state.cast::<StateBox>()).len() };
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: Fmi3Instance,
    state: Fmi3FmuState,
    serialized_state: *mut u8,
    size: usize,
) -> Fmi3Status {
    with(instance, "fmi3SerializeFMUState", |_| {
        if state.is_null() {
            return Err(FmiError("FMUState is NULL".into()));
        }
        // SAFETY: a state of ours; the host's buffer of `size` bytes.
        let bytes = unsafe { &*state.cast::<StateBox>() };
        if size != bytes.len() {
            return Err(FmiError(format!(
                "size = {size}: the FMU state has {} bytes (fmi3SerializedFMUStateSize)",
                bytes.len()
            )));
        }
        unsafe { slice_mut(serialized_state, size) }?.copy_from_slice(bytes);
        Ok(())
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: Fmi3Instance,
    serialized_state: *const u8,
    size: usize,
    state: *mut Fmi3FmuState,
) -> Fmi3Status {
    with(instance, "fmi3DeserializeFMUState", |_| {
        if state.is_null() {
            return Err(FmiError("FMUState is NULL".into()));
        }
        // SAFETY: the host's buffer of `size` bytes; its out-parameter (a non-NULL state in it
        // is one of ours, overwritten in place so the host's pointer stays valid).
        let bytes = unsafe { slice(serialized_state, size) }?.to_vec();
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(bytes)).cast();
            } else {
                *(*state).cast::<StateBox>() = bytes;
            }
        }
        Ok(())
    })
}
