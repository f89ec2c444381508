//! FMI 3.0 co-simulation: every function of the standard's headers (fmpy
//! looks all of them up); the value types this FMU has are Float64 (a
//! frame's `f64` fields and the parameters), UInt32 (`u32` fields),
//! UInt64 (the ticks), Boolean and String; the others, model exchange,
//! scheduled execution, clocks, FMU state and derivatives return
//! `fmi3Error` with a message.

use std::ffi::{c_char, c_int, c_void};

use bus::FieldType;
use fmu_export::model::{Model, Status};
use fmu_export::vars::VarType;

use crate::{
    c_text, free, get_numbers, get_strings, instantiate_guarded, into_handle, set_numbers, set_strings, text,
    unsupported, with,
};

type Instance = *mut c_void;
type Fmi3String = *const c_char;
type Vr = u32;

/// FMI 3.0's logger: `(env, status, category, message)`.
type LogMessage = Option<unsafe extern "C" fn(*mut c_void, c_int, Fmi3String, Fmi3String)>;

fn logger(log: LogMessage, env: *mut c_void) -> fmu_export::model::Logger {
    Box::new(move |status: Status, category: &str, message: &str| {
        let Some(log) = log else { return };
        let (category, message) = (c_text(category), c_text(message));
        // SAFETY: the importer's callback, called as FMI 3.0 defines it, with its own environment pointer and
        // NUL-terminated strings that outlive the call.
        unsafe { log(env, status as c_int, category.as_ptr(), message.as_ptr()) };
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// FMI 3.0's: the strings are NUL-terminated (or NULL).
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: Fmi3String,
    token: Fmi3String,
    resource_path: Fmi3String,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const Vr,
    _n_required: usize,
    env: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: *mut c_void,
) -> Instance {
    instantiate_guarded(|| {
        // SAFETY: FMI's promise: NUL-terminated strings (NULL is refused).
        let (name, token, path) = unsafe { (text(instance_name), text(token), text(resource_path)) };
        let name = name.unwrap_or("fmu");
        let mut log = logger(log_message, env);
        if event_mode_used {
            log(
                Status::Error,
                "logStatusError",
                "fmi3InstantiateCoSimulation: this FMU has no event mode (eventModeUsed must be false)",
            );
            return std::ptr::null_mut();
        }
        let made = match (token, path) {
            (Some(t), Some(p)) => {
                fmu_export::resource_dir(p).and_then(|dir| Model::new(&dir, "3.0", t, logger(log_message, env)))
            }
            _ => Err("the instantiation token and the resource path are needed".to_string()),
        };
        match made {
            Ok(mut m) => {
                m.set_debug_logging(logging_on);
                into_handle(m, name)
            }
            Err(e) => {
                log(Status::Error, "logStatusError", &format!("fmi3InstantiateCoSimulation: {e}"));
                std::ptr::null_mut()
            }
        }
    })
}

/// Model exchange: not this FMU's.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3InstantiateModelExchange(
    _name: Fmi3String,
    _token: Fmi3String,
    _path: Fmi3String,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log_message: LogMessage,
) -> Instance {
    logger(log_message, env)(Status::Error, "logStatusError", "this FMU is for co-simulation only");
    std::ptr::null_mut()
}

/// Scheduled execution: not this FMU's.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _name: Fmi3String,
    _token: Fmi3String,
    _path: Fmi3String,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log_message: LogMessage,
    _clock_update: *mut c_void,
    _lock: *mut c_void,
    _unlock: *mut c_void,
) -> Instance {
    logger(log_message, env)(Status::Error, "logStatusError", "this FMU is for co-simulation only");
    std::ptr::null_mut()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3FreeInstance(c: Instance) {
    free(c)
}

/// # Safety
/// FMI 3.0's (the categories are not read).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(c: Instance, on: bool, _n: usize, _cats: *const Fmi3String) -> c_int {
    with(c, |i| i.model.set_debug_logging(on))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterInitializationMode(
    c: Instance,
    _tol_defined: bool,
    _tol: f64,
    start: f64,
    _stop_defined: bool,
    _stop: f64,
) -> c_int {
    with(c, |i| match i.model.setup_experiment(start) {
        Status::Ok => i.model.enter_initialization(),
        s => s,
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3ExitInitializationMode(c: Instance) -> c_int {
    with(c, |i| i.model.exit_initialization())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Terminate(c: Instance) -> c_int {
    with(c, |i| i.model.terminate())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Reset(c: Instance) -> c_int {
    with(c, |i| i.model.reset())
}

/// # Safety
/// FMI 3.0's: the out-pointers are NULL or writable.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: Instance,
    t: f64,
    h: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> c_int {
    with(c, |i| {
        let s = i.model.do_step(t, h);
        let now = i.model.time_s();
        // SAFETY: FMI's promise: each is NULL or points to a writable value.
        unsafe {
            for p in [event_handling_needed, terminate, early_return] {
                if let Some(p) = p.as_mut() {
                    *p = false;
                }
            }
            if let Some(p) = last_successful_time.as_mut() {
                *p = now;
            }
        }
        s
    })
}

/// The getters and setters of the types this FMU has.
macro_rules! accessors {
    ($($get:ident, $set:ident, $t:ty, $ty:expr, $int:expr, $from:expr, $to:expr;)*) => { $(
        /// # Safety
        /// FMI 3.0's: `vr` holds `n` references, `values` `n_values` values.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(c: Instance, vr: *const Vr, n: usize, values: *mut $t, n_values: usize) -> c_int {
            // SAFETY: the importer's promise, passed on.
            unsafe { get_numbers(c, stringify!($get), $ty, $int, vr, n, values, n_values, $from) }
        }

        /// # Safety
        /// As the getter.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(c: Instance, vr: *const Vr, n: usize, values: *const $t, n_values: usize) -> c_int {
            // SAFETY: the importer's promise, passed on.
            unsafe { set_numbers(c, stringify!($set), $ty, $int, vr, n, values, n_values, $to) }
        }
    )* };
}

accessors! {
    fmi3GetFloat64, fmi3SetFloat64, f64, VarType::Real, None, |x| x, |x| x;
    fmi3GetUInt32, fmi3SetUInt32, u32, VarType::Integer, Some(FieldType::U32), |x| x as u32, f64::from;
    fmi3GetUInt64, fmi3SetUInt64, u64, VarType::Integer, Some(FieldType::U64), |x| x as u64, |x| x as f64;
    fmi3GetBoolean, fmi3SetBoolean, bool, VarType::Boolean, None, |x| x != 0.0, |b| f64::from(u8::from(b));
}

/// # Safety
/// FMI 3.0's; the strings returned live until the next call on this instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    c: Instance,
    vr: *const Vr,
    n: usize,
    values: *mut Fmi3String,
    n_values: usize,
) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { get_strings(c, "fmi3GetString", vr, n, values, n_values) }
}

/// # Safety
/// FMI 3.0's; every string NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetString(
    c: Instance,
    vr: *const Vr,
    n: usize,
    values: *const Fmi3String,
    n_values: usize,
) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { set_strings(c, "fmi3SetString", vr, n, values, n_values) }
}

/// Every other function of FMI 3.0: each refuses with a message.
macro_rules! unsupported {
    ($($name:ident($($ty:ty),*);)*) => { $(
        #[unsafe(no_mangle)]
        pub extern "C" fn $name(c: Instance $(, _: $ty)*) -> c_int {
            unsupported(c, stringify!($name))
        }
    )* };
}

unsupported! {
    fmi3EnterEventMode();
    fmi3GetFloat32(*const Vr, usize, *mut f32, usize);
    fmi3GetInt8(*const Vr, usize, *mut i8, usize);
    fmi3GetUInt8(*const Vr, usize, *mut u8, usize);
    fmi3GetInt16(*const Vr, usize, *mut i16, usize);
    fmi3GetUInt16(*const Vr, usize, *mut u16, usize);
    fmi3GetInt32(*const Vr, usize, *mut i32, usize);
    fmi3GetInt64(*const Vr, usize, *mut i64, usize);
    fmi3GetBinary(*const Vr, usize, *mut usize, *mut *const u8, usize);
    fmi3GetClock(*const Vr, usize, *mut bool);
    fmi3SetFloat32(*const Vr, usize, *const f32, usize);
    fmi3SetInt8(*const Vr, usize, *const i8, usize);
    fmi3SetUInt8(*const Vr, usize, *const u8, usize);
    fmi3SetInt16(*const Vr, usize, *const i16, usize);
    fmi3SetUInt16(*const Vr, usize, *const u16, usize);
    fmi3SetInt32(*const Vr, usize, *const i32, usize);
    fmi3SetInt64(*const Vr, usize, *const i64, usize);
    fmi3SetBinary(*const Vr, usize, *const usize, *const *const u8, usize);
    fmi3SetClock(*const Vr, usize, *const bool);
    fmi3GetNumberOfVariableDependencies(Vr, *mut usize);
    fmi3GetVariableDependencies(Vr, *mut usize, *mut Vr, *mut usize, *mut c_int, usize);
    fmi3GetFMUState(*mut *mut c_void);
    fmi3SetFMUState(*mut c_void);
    fmi3FreeFMUState(*mut *mut c_void);
    fmi3SerializedFMUStateSize(*mut c_void, *mut usize);
    fmi3SerializeFMUState(*mut c_void, *mut u8, usize);
    fmi3DeserializeFMUState(*const u8, usize, *mut *mut c_void);
    fmi3GetDirectionalDerivative(*const Vr, usize, *const Vr, usize, *const f64, usize, *mut f64, usize);
    fmi3GetAdjointDerivative(*const Vr, usize, *const Vr, usize, *const f64, usize, *mut f64, usize);
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3GetIntervalDecimal(*const Vr, usize, *mut f64, *mut c_int);
    fmi3GetIntervalFraction(*const Vr, usize, *mut u64, *mut u64, *mut c_int);
    fmi3GetShiftDecimal(*const Vr, usize, *mut f64);
    fmi3GetShiftFraction(*const Vr, usize, *mut u64, *mut u64);
    fmi3SetIntervalDecimal(*const Vr, usize, *const f64);
    fmi3SetIntervalFraction(*const Vr, usize, *const u64, *const u64);
    fmi3SetShiftDecimal(*const Vr, usize, *const f64);
    fmi3SetShiftFraction(*const Vr, usize, *const u64, *const u64);
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(*mut bool, *mut bool, *mut bool, *mut bool, *mut bool, *mut f64);
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(bool, *mut bool, *mut bool);
    fmi3SetTime(f64);
    fmi3SetContinuousStates(*const f64, usize);
    fmi3GetContinuousStateDerivatives(*mut f64, usize);
    fmi3GetEventIndicators(*mut f64, usize);
    fmi3GetContinuousStates(*mut f64, usize);
    fmi3GetNominalsOfContinuousStates(*mut f64, usize);
    fmi3GetNumberOfEventIndicators(*mut usize);
    fmi3GetNumberOfContinuousStates(*mut usize);
    fmi3EnterStepMode();
    fmi3GetOutputDerivatives(*const Vr, usize, *const i32, *mut f64, usize);
    fmi3ActivateModelPartition(Vr, f64);
}
