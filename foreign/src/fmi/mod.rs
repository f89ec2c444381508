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
    /// Keeps a Python thread state for this thread until the instance is
    /// freed (pythonfmu's FMUs, [`PythonThread`]); an FMU without Python
    /// has no use for it.
    fn keep_python(&mut self, _t: PythonThread) {}
}

/// A Python thread state for this thread, kept (not holding the GIL) from
/// [`PythonThread::hold`] to its drop.
///
/// pythonfmu's binary takes and releases the GIL around every call
/// (`PyGILState_Ensure`/`Release`). On a thread Python has no state for,
/// each such pair makes and destroys a thread state, with its 16 KB frame
/// stack mapped and unmapped: about 40 us a call here, five calls a tick.
/// While this thread has a state that lasts, each pair is a plain lock and
/// unlock of the GIL.
pub struct PythonThread {
    gstate: c_int,
    saved: *mut c_void,
    restore: unsafe extern "C" fn(*mut c_void),
    release: unsafe extern "C" fn(c_int),
    _lib: Library,
}

impl std::fmt::Debug for PythonThread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PythonThread").finish_non_exhaustive()
    }
}

impl PythonThread {
    /// Gives this thread a lasting Python thread state, from the libpython
    /// at `lib` (loaded already, and initialised by an FMU).
    pub fn hold(lib: &Path) -> Result<PythonThread, String> {
        type Ensure = unsafe extern "C" fn() -> c_int;
        type Save = unsafe extern "C" fn() -> *mut c_void;
        // SAFETY: the library is already loaded (preload_global): opening it
        // again only counts a reference and runs no initialiser
        let l = unsafe { Library::open(Some(lib), RTLD_NOW | RTLD_GLOBAL) }.map_err(|e| e.to_string())?;
        // SAFETY: these are the C API's functions of these signatures
        // (Python 3's `Python.h`: PyGILState_STATE is a C enum, an int)
        let (is_init, ensure, save, restore, release) = unsafe {
            (
                *l.get::<Ensure>(b"Py_IsInitialized\0").map_err(|e| e.to_string())?,
                *l.get::<Ensure>(b"PyGILState_Ensure\0").map_err(|e| e.to_string())?,
                *l.get::<Save>(b"PyEval_SaveThread\0").map_err(|e| e.to_string())?,
                *l.get::<unsafe extern "C" fn(*mut c_void)>(b"PyEval_RestoreThread\0").map_err(|e| e.to_string())?,
                *l.get::<unsafe extern "C" fn(c_int)>(b"PyGILState_Release\0").map_err(|e| e.to_string())?,
            )
        };
        // SAFETY: Py_IsInitialized may be called at any time; Ensure (which
        // takes the GIL, making this thread a state if it has none) and
        // SaveThread (which releases it, keeping the state) are called on
        // an initialised interpreter, as a pair; Drop undoes them on this
        // thread (the type is not Send: it holds a raw pointer)
        unsafe {
            if is_init() == 0 {
                return Err("Python is not initialised".into());
            }
            let gstate = ensure();
            let saved = save();
            Ok(PythonThread { gstate, saved, restore, release, _lib: l })
        }
    }
}

impl Drop for PythonThread {
    fn drop(&mut self) {
        // SAFETY: the pair of `hold`, undone in reverse on the same thread
        // (not Send), before the FMU that initialised Python is freed
        unsafe {
            (self.restore)(self.saved);
            (self.release)(self.gstate);
        }
    }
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

mod v2;
mod v3;
