//! An FMU's binary loaded and instantiated for co-simulation: FMI 2.0 and
//! FMI 3.0, behind one [`Instance`] the unit host steps. The FMU's log goes
//! to this process's log (its category and status with it) and its last
//! lines are kept for the message when it fails.
//!
//! Every `unsafe` here is a call into the FMU's binary through the
//! functions the FMI standard defines, with the arguments the standard
//! asks for: pointers this module owns and keeps alive (the instance name,
//! token, resource location and callbacks live as long as the instance),
//! arrays whose lengths are passed with them.

use std::collections::VecDeque;
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};

use crate::bind::Kind;
use crate::desc::{FmiVersion, FmuFile};

/// How many of the FMU's log lines are kept for an error message.
pub const KEPT_LOG_LINES: usize = 8;

/// A call into the FMU that failed: which, and its status.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{call} returned {status}")]
pub struct CallError {
    pub call: &'static str,
    pub status: &'static str,
}

/// Loading or instantiating an FMU's binary failed (the unit's input is
/// bad: status 2 before tick 0).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{}: loading its binary {}: {why}", fmu.display(), binary.display())]
    Open { fmu: PathBuf, binary: PathBuf, why: String },
    #[error("{}: its binary {} has no `{symbol}`: not an {version} co-simulation binary", fmu.display(), binary.display())]
    Symbol { fmu: PathBuf, binary: PathBuf, symbol: &'static str, version: &'static str },
    #[error("{}: {call} failed{}", fmu.display(), log_text(log))]
    Instantiate { fmu: PathBuf, call: String, log: Vec<String> },
}

fn log_text(log: &[String]) -> String {
    if log.is_empty() { String::new() } else { format!("; its last log lines: {}", log.join(" | ")) }
}

/// The FMU's log: lines go to this process's log, the last ones are kept.
#[derive(Debug)]
pub struct Log {
    unit: String,
    last: Mutex<VecDeque<String>>,
}

impl Log {
    pub fn new(unit: &str) -> Log {
        Log { unit: unit.to_string(), last: Mutex::new(VecDeque::new()) }
    }

    /// The last lines the FMU logged (oldest first).
    pub fn last_lines(&self) -> Vec<String> {
        self.last.lock().map(|l| l.iter().cloned().collect()).unwrap_or_default()
    }

    fn line(&self, status: &str, category: &str, message: &str) {
        let line = format!("[{status}] [{category}] {message}");
        match status {
            "Error" | "Fatal" => tracing::error!("{} (FMU): {line}", self.unit),
            "Warning" | "Discard" => tracing::warn!("{} (FMU): {line}", self.unit),
            _ => tracing::info!("{} (FMU): {line}", self.unit),
        }
        if let Ok(mut l) = self.last.lock() {
            if l.len() == KEPT_LOG_LINES {
                l.pop_front();
            }
            l.push_back(line);
        }
    }
}

fn status_name(s: c_int) -> &'static str {
    match s {
        0 => "OK",
        1 => "Warning",
        2 => "Discard",
        3 => "Error",
        4 => "Fatal",
        5 => "Pending",
        _ => "an unknown status",
    }
}

/// A status that lets the run go on: OK and Warning.
fn check(call: &'static str, s: c_int) -> Result<(), CallError> {
    if s == 0 || s == 1 { Ok(()) } else { Err(CallError { call, status: status_name(s) }) }
}

/// A string of the C side's, as text (empty for a null pointer).
///
/// # Safety
/// `p` is null or points to a NUL-terminated string that lives for the call.
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the caller's contract: a NUL-terminated string
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// An instantiated FMU, in step mode after [`Instance::initialize`].
pub trait Instance: std::fmt::Debug {
    /// Sets variables of one type (values as `f64`; integers and booleans are exact).
    fn set(&mut self, kind: Kind, vrs: &[u32], values: &[f64]) -> Result<(), CallError>;
    fn get(&mut self, kind: Kind, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError>;
    /// Initialisation (parameters set before it hold), the experiment starting at `start_s`.
    fn initialize(&mut self, start_s: f64) -> Result<(), CallError>;
    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), CallError>;
    fn log(&self) -> &Log;
}

/// Loads libpython into the process, for FMUs that need it and do not
/// link it (pythonfmu's): `lib` is its path.
pub fn preload_global(lib: &Path) -> Result<(), String> {
    // SAFETY: loading a shared library runs its initialisers; libpython's
    // only set up its own state. It stays loaded for the process's life.
    let l = unsafe { Library::open(Some(lib), RTLD_NOW | RTLD_GLOBAL) }.map_err(|e| e.to_string())?;
    std::mem::forget(l);
    Ok(())
}

/// Loads an unpacked FMU's binary and instantiates it for co-simulation.
/// `unpacked` is the directory the archive was unpacked into, `binary` the
/// library in it.
pub fn instantiate(
    fmu: &FmuFile,
    unpacked: &Path,
    binary: &Path,
    instance_name: &str,
    log: Box<Log>,
) -> Result<Box<dyn Instance>, LoadError> {
    let open_err = |why: String| LoadError::Open { fmu: fmu.path.clone(), binary: binary.to_path_buf(), why };
    // SAFETY: loading the FMU's binary runs its initialisers: what an FMU
    // is, foreign code this process was asked to host (a crash in it is
    // this unit's crash, which the launcher contains).
    let lib = unsafe { Library::open(Some(binary), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| open_err(e.to_string()))?;
    let resources = unpacked.join("resources");
    match fmu.desc.version {
        FmiVersion::V2 => v2::Fmi2::new(fmu, binary, lib, &resources, instance_name, log).map(|i| Box::new(i) as _),
        FmiVersion::V3 => v3::Fmi3::new(fmu, binary, lib, &resources, instance_name, log).map(|i| Box::new(i) as _),
    }
}

/// A function of the library, copied out as a plain function pointer
/// (valid while the library stays loaded: the instance holds it).
macro_rules! sym {
    ($lib:expr, $name:literal, $ty:ty, $fmu:expr, $binary:expr, $version:expr) => {{
        // SAFETY: `$ty` is the signature the FMI standard gives `$name`.
        let s: Result<libloading::os::unix::Symbol<$ty>, _> = unsafe { $lib.get(concat!($name, "\0").as_bytes()) };
        match s {
            Ok(s) => *s,
            Err(_) => {
                return Err(LoadError::Symbol {
                    fmu: $fmu.path.clone(),
                    binary: $binary.to_path_buf(),
                    symbol: $name,
                    version: $version,
                });
            }
        }
    }};
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

mod v2 {
    use super::*;

    unsafe extern "C" {
        /// The logger of `c/fmi2_logger.c`: formats, then calls the sink.
        fn hev_fmi2_logger(
            env: *mut c_void,
            instance: *const c_char,
            status: c_int,
            category: *const c_char,
            message: *const c_char,
            ...
        );
        fn hev_fmi2_set_log_sink(
            sink: unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
        );
        fn calloc(n: usize, size: usize) -> *mut c_void;
        fn free(p: *mut c_void);
    }

    type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

    /// `fmi2CallbackFunctions`.
    #[repr(C)]
    struct Callbacks {
        logger: Logger,
        allocate: unsafe extern "C" fn(usize, usize) -> *mut c_void,
        free: unsafe extern "C" fn(*mut c_void),
        step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
        env: *mut c_void,
    }

    /// Where the C logger hands a formatted line: `env` is the instance's [`Log`].
    unsafe extern "C" fn sink(
        env: *mut c_void,
        _instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
    ) {
        if env.is_null() {
            return;
        }
        // SAFETY: `env` is the `Log` the instance's callbacks carry, boxed
        // and alive as long as the instance; the strings are the FMU's
        // NUL-terminated arguments (the message is our formatted buffer).
        let (log, category, message) = unsafe { (&*(env as *const Log), text(category), text(message)) };
        log.line(status_name(status), &category, &message);
    }

    type Comp = *mut c_void;

    pub(super) struct Fmi2 {
        c: Comp,
        free_instance: unsafe extern "C" fn(Comp),
        setup: unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> c_int,
        enter_init: unsafe extern "C" fn(Comp) -> c_int,
        exit_init: unsafe extern "C" fn(Comp) -> c_int,
        terminate: unsafe extern "C" fn(Comp) -> c_int,
        set_real: unsafe extern "C" fn(Comp, *const c_uint, usize, *const f64) -> c_int,
        get_real: unsafe extern "C" fn(Comp, *const c_uint, usize, *mut f64) -> c_int,
        set_int: unsafe extern "C" fn(Comp, *const c_uint, usize, *const c_int) -> c_int,
        get_int: unsafe extern "C" fn(Comp, *const c_uint, usize, *mut c_int) -> c_int,
        set_bool: unsafe extern "C" fn(Comp, *const c_uint, usize, *const c_int) -> c_int,
        get_bool: unsafe extern "C" fn(Comp, *const c_uint, usize, *mut c_int) -> c_int,
        do_step: unsafe extern "C" fn(Comp, f64, f64, c_int) -> c_int,
        ints: Vec<c_int>,
        initialized: bool,
        // kept alive for the instance, dropped after it (fields drop in order)
        _callbacks: Box<Callbacks>,
        log: Box<Log>,
        _strings: [CString; 3],
        _lib: Library,
    }

    impl std::fmt::Debug for Fmi2 {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("Fmi2").field("initialized", &self.initialized).finish_non_exhaustive()
        }
    }

    impl Fmi2 {
        pub(super) fn new(
            fmu: &FmuFile,
            binary: &Path,
            lib: Library,
            resources: &Path,
            name: &str,
            log: Box<Log>,
        ) -> Result<Fmi2, LoadError> {
            const V: &str = "FMI 2.0";
            type Instantiate = unsafe extern "C" fn(
                *const c_char,
                c_int,
                *const c_char,
                *const c_char,
                *const Callbacks,
                c_int,
                c_int,
            ) -> Comp;
            let instantiate = sym!(lib, "fmi2Instantiate", Instantiate, fmu, binary, V);
            let free_instance = sym!(lib, "fmi2FreeInstance", unsafe extern "C" fn(Comp), fmu, binary, V);
            let setup = sym!(
                lib,
                "fmi2SetupExperiment",
                unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> c_int,
                fmu,
                binary,
                V
            );
            type Plain = unsafe extern "C" fn(Comp) -> c_int;
            let enter_init = sym!(lib, "fmi2EnterInitializationMode", Plain, fmu, binary, V);
            let exit_init = sym!(lib, "fmi2ExitInitializationMode", Plain, fmu, binary, V);
            let terminate = sym!(lib, "fmi2Terminate", Plain, fmu, binary, V);
            type SetR = unsafe extern "C" fn(Comp, *const c_uint, usize, *const f64) -> c_int;
            type GetR = unsafe extern "C" fn(Comp, *const c_uint, usize, *mut f64) -> c_int;
            type SetI = unsafe extern "C" fn(Comp, *const c_uint, usize, *const c_int) -> c_int;
            type GetI = unsafe extern "C" fn(Comp, *const c_uint, usize, *mut c_int) -> c_int;
            let set_real = sym!(lib, "fmi2SetReal", SetR, fmu, binary, V);
            let get_real = sym!(lib, "fmi2GetReal", GetR, fmu, binary, V);
            let set_int = sym!(lib, "fmi2SetInteger", SetI, fmu, binary, V);
            let get_int = sym!(lib, "fmi2GetInteger", GetI, fmu, binary, V);
            let set_bool = sym!(lib, "fmi2SetBoolean", SetI, fmu, binary, V);
            let get_bool = sym!(lib, "fmi2GetBoolean", GetI, fmu, binary, V);
            let do_step = sym!(lib, "fmi2DoStep", unsafe extern "C" fn(Comp, f64, f64, c_int) -> c_int, fmu, binary, V);
            // SAFETY: sets the C logger's sink to a function of this module
            // (one sink for every instance: the Log is the env pointer)
            unsafe { hev_fmi2_set_log_sink(sink) };
            let callbacks = Box::new(Callbacks {
                logger: hev_fmi2_logger,
                allocate: calloc,
                free,
                step_finished: None,
                env: &*log as *const Log as *mut c_void,
            });
            let uri = format!("file://{}/", resources.display());
            let strings = [cstring(name), cstring(&fmu.desc.token), cstring(&uri)];
            // SAFETY: fmi2Instantiate with NUL-terminated strings and the
            // callbacks, all kept alive in the instance; 1 = fmi2CoSimulation
            let c = unsafe {
                instantiate(strings[0].as_ptr(), 1, strings[1].as_ptr(), strings[2].as_ptr(), &*callbacks, 0, 1)
            };
            if c.is_null() {
                return Err(LoadError::Instantiate {
                    fmu: fmu.path.clone(),
                    call: "fmi2Instantiate".into(),
                    log: log.last_lines(),
                });
            }
            Ok(Fmi2 {
                c,
                free_instance,
                setup,
                enter_init,
                exit_init,
                terminate,
                set_real,
                get_real,
                set_int,
                get_int,
                set_bool,
                get_bool,
                do_step,
                ints: Vec::new(),
                initialized: false,
                _callbacks: callbacks,
                log,
                _strings: strings,
                _lib: lib,
            })
        }
    }

    impl Instance for Fmi2 {
        fn set(&mut self, kind: Kind, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
            let n = vrs.len().min(values.len());
            if n == 0 {
                return Ok(());
            }
            // SAFETY: `n` value references and `n` values, valid for the call
            let s = match kind {
                Kind::Real => unsafe { (self.set_real)(self.c, vrs.as_ptr(), n, values.as_ptr()) },
                Kind::Integer | Kind::Boolean => {
                    self.ints.clear();
                    self.ints.extend(values[..n].iter().map(|v| *v as c_int));
                    let f = if kind == Kind::Integer { self.set_int } else { self.set_bool };
                    unsafe { f(self.c, vrs.as_ptr(), n, self.ints.as_ptr()) }
                }
            };
            check(
                match kind {
                    Kind::Real => "fmi2SetReal",
                    Kind::Integer => "fmi2SetInteger",
                    Kind::Boolean => "fmi2SetBoolean",
                },
                s,
            )
        }

        fn get(&mut self, kind: Kind, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError> {
            let n = vrs.len().min(out.len());
            if n == 0 {
                return Ok(());
            }
            let (call, s) = match kind {
                // SAFETY: `n` value references, room for `n` values
                Kind::Real => ("fmi2GetReal", unsafe { (self.get_real)(self.c, vrs.as_ptr(), n, out.as_mut_ptr()) }),
                Kind::Integer | Kind::Boolean => {
                    self.ints.clear();
                    self.ints.resize(n, 0);
                    let (call, f) = if kind == Kind::Integer {
                        ("fmi2GetInteger", self.get_int)
                    } else {
                        ("fmi2GetBoolean", self.get_bool)
                    };
                    // SAFETY: as above, into this instance's buffer of `n`
                    let s = unsafe { f(self.c, vrs.as_ptr(), n, self.ints.as_mut_ptr()) };
                    for (o, i) in out.iter_mut().zip(&self.ints) {
                        *o = if kind == Kind::Boolean { (*i != 0) as u32 as f64 } else { *i as f64 };
                    }
                    (call, s)
                }
            };
            check(call, s)
        }

        fn initialize(&mut self, start_s: f64) -> Result<(), CallError> {
            // SAFETY: the instance's own calls, in the order FMI 2.0 asks
            check("fmi2SetupExperiment", unsafe { (self.setup)(self.c, 0, 0.0, start_s, 0, 0.0) })?;
            check("fmi2EnterInitializationMode", unsafe { (self.enter_init)(self.c) })?;
            check("fmi2ExitInitializationMode", unsafe { (self.exit_init)(self.c) })?;
            self.initialized = true;
            Ok(())
        }

        fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), CallError> {
            // SAFETY: the instance's own call; 1 = fmi2True (no state rolled back)
            check("fmi2DoStep", unsafe { (self.do_step)(self.c, t_s, h_s, 1) })
        }

        fn log(&self) -> &Log {
            &self.log
        }
    }

    impl Drop for Fmi2 {
        fn drop(&mut self) {
            // SAFETY: the instance is freed once, before its library and
            // callbacks (dropped after this)
            unsafe {
                if self.initialized {
                    let _ = (self.terminate)(self.c);
                }
                (self.free_instance)(self.c);
            }
        }
    }
}

mod v3 {
    use super::*;

    type Inst = *mut c_void;
    type LogMessage = unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

    /// FMI 3.0's log callback (not variadic): `env` is the instance's [`Log`].
    unsafe extern "C" fn log_message(env: *mut c_void, status: c_int, category: *const c_char, message: *const c_char) {
        if env.is_null() {
            return;
        }
        // SAFETY: `env` is the boxed `Log` alive as long as the instance;
        // the strings are the FMU's NUL-terminated arguments
        let (log, category, message) = unsafe { (&*(env as *const Log), text(category), text(message)) };
        log.line(status_name(status), &category, &message);
    }

    pub(super) struct Fmi3 {
        i: Inst,
        free_instance: unsafe extern "C" fn(Inst),
        enter_init: unsafe extern "C" fn(Inst, bool, f64, f64, bool, f64) -> c_int,
        exit_init: unsafe extern "C" fn(Inst) -> c_int,
        terminate: unsafe extern "C" fn(Inst) -> c_int,
        set_f64: unsafe extern "C" fn(Inst, *const u32, usize, *const f64, usize) -> c_int,
        get_f64: unsafe extern "C" fn(Inst, *const u32, usize, *mut f64, usize) -> c_int,
        set_i32: unsafe extern "C" fn(Inst, *const u32, usize, *const i32, usize) -> c_int,
        get_i32: unsafe extern "C" fn(Inst, *const u32, usize, *mut i32, usize) -> c_int,
        set_bool: unsafe extern "C" fn(Inst, *const u32, usize, *const bool, usize) -> c_int,
        get_bool: unsafe extern "C" fn(Inst, *const u32, usize, *mut bool, usize) -> c_int,
        do_step: unsafe extern "C" fn(Inst, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int,
        ints: Vec<i32>,
        bools: Vec<bool>,
        initialized: bool,
        log: Box<Log>,
        _strings: [CString; 3],
        _lib: Library,
    }

    impl std::fmt::Debug for Fmi3 {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("Fmi3").field("initialized", &self.initialized).finish_non_exhaustive()
        }
    }

    impl Fmi3 {
        pub(super) fn new(
            fmu: &FmuFile,
            binary: &Path,
            lib: Library,
            resources: &Path,
            name: &str,
            log: Box<Log>,
        ) -> Result<Fmi3, LoadError> {
            const V: &str = "FMI 3.0";
            type Instantiate = unsafe extern "C" fn(
                *const c_char,
                *const c_char,
                *const c_char,
                bool,
                bool,
                bool,
                bool,
                *const u32,
                usize,
                *mut c_void,
                Option<LogMessage>,
                *const c_void,
            ) -> Inst;
            let instantiate = sym!(lib, "fmi3InstantiateCoSimulation", Instantiate, fmu, binary, V);
            let free_instance = sym!(lib, "fmi3FreeInstance", unsafe extern "C" fn(Inst), fmu, binary, V);
            let enter_init = sym!(
                lib,
                "fmi3EnterInitializationMode",
                unsafe extern "C" fn(Inst, bool, f64, f64, bool, f64) -> c_int,
                fmu,
                binary,
                V
            );
            type Plain = unsafe extern "C" fn(Inst) -> c_int;
            let exit_init = sym!(lib, "fmi3ExitInitializationMode", Plain, fmu, binary, V);
            let terminate = sym!(lib, "fmi3Terminate", Plain, fmu, binary, V);
            let set_f64 = sym!(
                lib,
                "fmi3SetFloat64",
                unsafe extern "C" fn(Inst, *const u32, usize, *const f64, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let get_f64 = sym!(
                lib,
                "fmi3GetFloat64",
                unsafe extern "C" fn(Inst, *const u32, usize, *mut f64, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let set_i32 = sym!(
                lib,
                "fmi3SetInt32",
                unsafe extern "C" fn(Inst, *const u32, usize, *const i32, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let get_i32 = sym!(
                lib,
                "fmi3GetInt32",
                unsafe extern "C" fn(Inst, *const u32, usize, *mut i32, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let set_bool = sym!(
                lib,
                "fmi3SetBoolean",
                unsafe extern "C" fn(Inst, *const u32, usize, *const bool, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let get_bool = sym!(
                lib,
                "fmi3GetBoolean",
                unsafe extern "C" fn(Inst, *const u32, usize, *mut bool, usize) -> c_int,
                fmu,
                binary,
                V
            );
            let do_step = sym!(
                lib,
                "fmi3DoStep",
                unsafe extern "C" fn(Inst, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int,
                fmu,
                binary,
                V
            );
            // FMI 3.0's resource path is a directory path ending in a separator, not a URI
            let path = format!("{}/", resources.display());
            let strings = [cstring(name), cstring(&fmu.desc.token), cstring(&path)];
            // SAFETY: fmi3InstantiateCoSimulation with NUL-terminated strings
            // kept alive in the instance, no intermediate variables, the
            // boxed Log as the environment of the log callback
            let i = unsafe {
                instantiate(
                    strings[0].as_ptr(),
                    strings[1].as_ptr(),
                    strings[2].as_ptr(),
                    false,
                    true,
                    false,
                    false,
                    std::ptr::null(),
                    0,
                    &*log as *const Log as *mut c_void,
                    Some(log_message),
                    std::ptr::null(),
                )
            };
            if i.is_null() {
                return Err(LoadError::Instantiate {
                    fmu: fmu.path.clone(),
                    call: "fmi3InstantiateCoSimulation".into(),
                    log: log.last_lines(),
                });
            }
            Ok(Fmi3 {
                i,
                free_instance,
                enter_init,
                exit_init,
                terminate,
                set_f64,
                get_f64,
                set_i32,
                get_i32,
                set_bool,
                get_bool,
                do_step,
                ints: Vec::new(),
                bools: Vec::new(),
                initialized: false,
                log,
                _strings: strings,
                _lib: lib,
            })
        }
    }

    impl Instance for Fmi3 {
        fn set(&mut self, kind: Kind, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
            let n = vrs.len().min(values.len());
            if n == 0 {
                return Ok(());
            }
            let (call, s) = match kind {
                // SAFETY: `n` value references and `n` values (scalars), valid for the call
                Kind::Real => {
                    ("fmi3SetFloat64", unsafe { (self.set_f64)(self.i, vrs.as_ptr(), n, values.as_ptr(), n) })
                }
                Kind::Integer => {
                    self.ints.clear();
                    self.ints.extend(values[..n].iter().map(|v| *v as i32));
                    // SAFETY: as above, from this instance's buffer of `n`
                    ("fmi3SetInt32", unsafe { (self.set_i32)(self.i, vrs.as_ptr(), n, self.ints.as_ptr(), n) })
                }
                Kind::Boolean => {
                    self.bools.clear();
                    self.bools.extend(values[..n].iter().map(|v| *v != 0.0));
                    // SAFETY: as above
                    ("fmi3SetBoolean", unsafe { (self.set_bool)(self.i, vrs.as_ptr(), n, self.bools.as_ptr(), n) })
                }
            };
            check(call, s)
        }

        fn get(&mut self, kind: Kind, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError> {
            let n = vrs.len().min(out.len());
            if n == 0 {
                return Ok(());
            }
            let (call, s) = match kind {
                // SAFETY: `n` value references, room for `n` values
                Kind::Real => {
                    ("fmi3GetFloat64", unsafe { (self.get_f64)(self.i, vrs.as_ptr(), n, out.as_mut_ptr(), n) })
                }
                Kind::Integer => {
                    self.ints.clear();
                    self.ints.resize(n, 0);
                    // SAFETY: as above, into this instance's buffer of `n`
                    let s = unsafe { (self.get_i32)(self.i, vrs.as_ptr(), n, self.ints.as_mut_ptr(), n) };
                    out.iter_mut().zip(&self.ints).for_each(|(o, i)| *o = *i as f64);
                    ("fmi3GetInt32", s)
                }
                Kind::Boolean => {
                    self.bools.clear();
                    self.bools.resize(n, false);
                    // SAFETY: as above
                    let s = unsafe { (self.get_bool)(self.i, vrs.as_ptr(), n, self.bools.as_mut_ptr(), n) };
                    out.iter_mut().zip(&self.bools).for_each(|(o, b)| *o = *b as u32 as f64);
                    ("fmi3GetBoolean", s)
                }
            };
            check(call, s)
        }

        fn initialize(&mut self, start_s: f64) -> Result<(), CallError> {
            // SAFETY: the instance's own calls, in the order FMI 3.0 asks
            check("fmi3EnterInitializationMode", unsafe {
                (self.enter_init)(self.i, false, 0.0, start_s, false, 0.0)
            })?;
            check("fmi3ExitInitializationMode", unsafe { (self.exit_init)(self.i) })?;
            self.initialized = true;
            Ok(())
        }

        fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), CallError> {
            let (mut event, mut terminate, mut early) = (false, false, false);
            let mut last = 0.0;
            // SAFETY: the instance's own call, with pointers to locals
            let s =
                unsafe { (self.do_step)(self.i, t_s, h_s, true, &mut event, &mut terminate, &mut early, &mut last) };
            check("fmi3DoStep", s)?;
            if terminate {
                return Err(CallError { call: "fmi3DoStep", status: "OK with terminateSimulation set" });
            }
            Ok(())
        }

        fn log(&self) -> &Log {
            &self.log
        }
    }

    impl Drop for Fmi3 {
        fn drop(&mut self) {
            // SAFETY: freed once, before its library (dropped after this)
            unsafe {
                if self.initialized {
                    let _ = (self.terminate)(self.i);
                }
                (self.free_instance)(self.i);
            }
        }
    }
}
