//! FMI 2.0 co-simulation: every function of the standard's headers (an
//! importer such as fmpy looks all of them up when it loads the binary);
//! those a co-simulation FMU without FMU state does not have return
//! `fmi2Error` with a message.

use std::ffi::{c_char, c_int, c_uint, c_void};

use fmu_export::model::{Model, Status};
use fmu_export::vars::VarType;

use crate::{
    c_text, free, get_numbers, get_strings, instantiate_guarded, into_handle, set_numbers, set_strings, text,
    unsupported, with,
};

type Component = *mut c_void;
type Fmi2String = *const c_char;
type Fmi2Boolean = c_int;
type Vr = c_uint;

/// FMI 2.0's logger: `(env, instanceName, status, category, message, ...)`, printf-like (we pass "%s" and the text).
type Logger = Option<unsafe extern "C" fn(*mut c_void, Fmi2String, c_int, Fmi2String, Fmi2String, ...)>;

#[repr(C)]
pub struct CallbackFunctions {
    logger: Logger,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    component_environment: *mut c_void,
}

const CO_SIMULATION: c_int = 1;

/// The importer's logger as the model's: `(status, category, message)`.
fn logger(log: Logger, env: *mut c_void, name: &str) -> fmu_export::model::Logger {
    let name = c_text(name);
    Box::new(move |status: Status, category: &str, message: &str| {
        let Some(log) = log else { return };
        let (category, message) = (c_text(category), c_text(message));
        // SAFETY: the importer's logger, called as FMI 2.0 defines it, with its own environment pointer and
        // NUL-terminated strings that outlive the call; the message is passed as the argument of a "%s" format, so
        // no text of ours is read as a format.
        unsafe { log(env, name.as_ptr(), status as c_int, category.as_ptr(), c"%s".as_ptr(), message.as_ptr()) };
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// FMI 2.0's: the strings are NUL-terminated, `functions` points to the callbacks (or is NULL).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Component {
    instantiate_guarded(|| {
        // SAFETY: FMI's promise: NULL or the importer's callbacks, valid for the instance's life; we copy them.
        let (log_fn, env) =
            unsafe { functions.as_ref() }.map_or((None, std::ptr::null_mut()), |f| (f.logger, f.component_environment));
        // SAFETY: FMI's promise: NUL-terminated strings (NULL is refused).
        let (name, guid, location) = unsafe { (text(instance_name), text(guid), text(resource_location)) };
        let name = name.unwrap_or("fmu");
        let mut log = logger(log_fn, env, name);
        if fmu_type != CO_SIMULATION {
            log(
                Status::Error,
                "logStatusError",
                "fmi2Instantiate: this FMU is for co-simulation only (fmi2CoSimulation)",
            );
            return std::ptr::null_mut();
        }
        let made = match (guid, location) {
            (Some(g), Some(l)) => {
                fmu_export::resource_dir(l).and_then(|dir| Model::new(&dir, "2.0", g, logger(log_fn, env, name)))
            }
            _ => Err("the GUID and the resource location are needed".to_string()),
        };
        match made {
            Ok(mut m) => {
                m.set_debug_logging(logging_on != 0);
                into_handle(m, name)
            }
            Err(e) => {
                log(Status::Error, "logStatusError", &format!("fmi2Instantiate: {e}"));
                std::ptr::null_mut()
            }
        }
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2FreeInstance(c: Component) {
    free(c)
}

/// # Safety
/// FMI 2.0's (the categories are not read).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    on: Fmi2Boolean,
    _n: usize,
    _cats: *const Fmi2String,
) -> c_int {
    with(c, |i| i.model.set_debug_logging(on != 0))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tol_defined: Fmi2Boolean,
    _tol: f64,
    start: f64,
    _stop_defined: Fmi2Boolean,
    _stop: f64,
) -> c_int {
    with(c, |i| i.model.setup_experiment(start))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
    with(c, |i| i.model.enter_initialization())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
    with(c, |i| i.model.exit_initialization())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: Component) -> c_int {
    with(c, |i| i.model.terminate())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: Component) -> c_int {
    with(c, |i| i.model.reset())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_set_prior: Fmi2Boolean) -> c_int {
    with(c, |i| i.model.do_step(t, h))
}

/// # Safety
/// FMI 2.0's: `vr` holds `n` references, `value` room for `n` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const Vr, n: usize, value: *mut f64) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { get_numbers(c, "fmi2GetReal", VarType::Real, None, vr, n, value, n, |x| x) }
}

/// # Safety
/// As fmi2GetReal.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const Vr, n: usize, value: *mut c_int) -> c_int {
    // SAFETY: the importer's promise, passed on. Integers are whole numbers within i32 (ticks below 2^31 ms).
    unsafe { get_numbers(c, "fmi2GetInteger", VarType::Integer, None, vr, n, value, n, |x| x as c_int) }
}

/// # Safety
/// As fmi2GetReal.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(c: Component, vr: *const Vr, n: usize, value: *mut Fmi2Boolean) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { get_numbers(c, "fmi2GetBoolean", VarType::Boolean, None, vr, n, value, n, |x| c_int::from(x != 0.0)) }
}

/// # Safety
/// As fmi2GetReal; the strings returned live until the next call on this instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(c: Component, vr: *const Vr, n: usize, value: *mut Fmi2String) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { get_strings(c, "fmi2GetString", vr, n, value, n) }
}

/// # Safety
/// FMI 2.0's: `vr` and `value` hold `n` elements each.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const Vr, n: usize, value: *const f64) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { set_numbers(c, "fmi2SetReal", VarType::Real, None, vr, n, value, n, |x| x) }
}

/// # Safety
/// As fmi2SetReal.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const Vr, n: usize, value: *const c_int) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { set_numbers(c, "fmi2SetInteger", VarType::Integer, None, vr, n, value, n, f64::from) }
}

/// # Safety
/// As fmi2SetReal.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(c: Component, vr: *const Vr, n: usize, value: *const Fmi2Boolean) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe {
        set_numbers(c, "fmi2SetBoolean", VarType::Boolean, None, vr, n, value, n, |b| f64::from(u8::from(b != 0)))
    }
}

/// # Safety
/// As fmi2SetReal; every string NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(c: Component, vr: *const Vr, n: usize, value: *const Fmi2String) -> c_int {
    // SAFETY: the importer's promise, passed on.
    unsafe { set_strings(c, "fmi2SetString", vr, n, value, n) }
}

/// The functions a co-simulation FMU without FMU state, derivatives or
/// asynchronous steps does not have: each refuses with a message.
macro_rules! unsupported {
    ($($name:ident($($ty:ty),*);)*) => { $(
        #[unsafe(no_mangle)]
        pub extern "C" fn $name(c: Component $(, _: $ty)*) -> c_int {
            unsupported(c, stringify!($name))
        }
    )* };
}

unsupported! {
    fmi2GetFMUstate(*mut *mut c_void);
    fmi2SetFMUstate(*mut c_void);
    fmi2FreeFMUstate(*mut *mut c_void);
    fmi2SerializedFMUstateSize(*mut c_void, *mut usize);
    fmi2SerializeFMUstate(*mut c_void, *mut c_char, usize);
    fmi2DeSerializeFMUstate(*const c_char, usize, *mut *mut c_void);
    fmi2GetDirectionalDerivative(*const Vr, usize, *const Vr, usize, *const f64, *mut f64);
    fmi2EnterEventMode();
    fmi2NewDiscreteStates(*mut c_void);
    fmi2EnterContinuousTimeMode();
    fmi2CompletedIntegratorStep(Fmi2Boolean, *mut Fmi2Boolean, *mut Fmi2Boolean);
    fmi2SetTime(f64);
    fmi2SetContinuousStates(*const f64, usize);
    fmi2GetDerivatives(*mut f64, usize);
    fmi2GetEventIndicators(*mut f64, usize);
    fmi2GetContinuousStates(*mut f64, usize);
    fmi2GetNominalsOfContinuousStates(*mut f64, usize);
    fmi2SetRealInputDerivatives(*const Vr, usize, *const c_int, *const f64);
    fmi2GetRealOutputDerivatives(*const Vr, usize, *const c_int, *mut f64);
    fmi2CancelStep();
    fmi2GetStatus(c_int, *mut c_int);
    fmi2GetRealStatus(c_int, *mut f64);
    fmi2GetIntegerStatus(c_int, *mut c_int);
    fmi2GetBooleanStatus(c_int, *mut Fmi2Boolean);
    fmi2GetStringStatus(c_int, *mut Fmi2String);
}
