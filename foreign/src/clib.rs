//! A controller as a C shared library, built against the header `launch
//! bindings c` writes (`hev_contract.h`): for the unit `mg1_ecu` it exports
//!
//! ```c
//! const uint64_t hev_mg1_ecu_interface_hash = HEV_INTERFACE_HASH;
//! void *hev_mg1_ecu_init(const hev_param *params, size_t n_params, char *error, size_t error_len);
//! int hev_mg1_ecu_step(void *handle, const hev_inputs *inputs, hev_mg1_cmd *output);
//! void hev_mg1_ecu_free(void *handle);
//! ```
//!
//! `init` returns NULL (and says why in `error`) when it cannot use its
//! parameters; `step` returns 0, anything else ends the unit.
//!
//! Every `unsafe` is a call of those four, with what the header promises
//! them: the frames' `#[repr(C)]` layout (the header asserts its sizes and
//! offsets, and the library exports the interface hash it was built with,
//! checked before any call), pointers valid for the call.

use std::ffi::{CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};

use bus::{DriverCmd, EngineCmd, HvcCmd, INTERFACE_HASH, Inputs, Mg1Cmd, Mg2Cmd, Sensors, UnitId};
use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};

/// `hev_param`.
#[repr(C)]
struct CParam {
    name: *const c_char,
    value: f64,
}

/// `hev_inputs`: what a controller reads for tick k.
#[repr(C)]
struct CInputs {
    sensors: *const Sensors,
    driver: *const DriverCmd,
    hvc: *const HvcCmd,
    engine: *const EngineCmd,
    mg1: *const Mg1Cmd,
    mg2: *const Mg2Cmd,
}

/// A library that cannot be used (bad input: status 2 before tick 0).
#[derive(Debug, thiserror::Error)]
pub enum LibError {
    #[error("{}: cannot load it: {why}", path.display())]
    Open { path: PathBuf, why: String },
    #[error("{}: it has no `{symbol}`{hint}: a unit library exports hev_{unit}_interface_hash, hev_{unit}_init, hev_{unit}_step and hev_{unit}_free (see `launch bindings c`)", path.display())]
    Symbol { path: PathBuf, symbol: String, unit: &'static str, hint: String },
    #[error("{}: built against another interface (hash {theirs:#018x}, this network's is {ours:#018x}): rebuild it with the header of `launch bindings c` of this build", path.display())]
    Interface { path: PathBuf, theirs: u64, ours: u64 },
    #[error("{}: hev_{unit}_init refused its parameters: {why}", path.display())]
    Init { path: PathBuf, unit: &'static str, why: String },
}

/// A loaded unit library with its handle.
pub struct CUnit {
    handle: *mut c_void,
    step: unsafe extern "C" fn(*mut c_void, *const CInputs, *mut c_void) -> c_int,
    free: unsafe extern "C" fn(*mut c_void),
    _lib: Library,
}

impl std::fmt::Debug for CUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CUnit").finish_non_exhaustive()
    }
}

/// The other units whose entry points a library has: a hint for a library
/// built for another unit.
fn built_for(lib: &Library, unit: UnitId) -> String {
    let others: Vec<&str> = UnitId::CONTROLLERS
        .iter()
        .filter(|u| **u != unit)
        // SAFETY: only looks the symbol up (its type is never used)
        .filter(|u| unsafe { lib.get::<*const c_void>(format!("hev_{}_step\0", u.name()).as_bytes()) }.is_ok())
        .map(|u| u.name())
        .collect();
    if others.is_empty() {
        String::new()
    } else {
        format!(" (it has {}'s entry points: built for that unit?)", others.join(", "))
    }
}

impl CUnit {
    /// Loads `path` as `unit`'s library and calls its `init` with `params`.
    pub fn load(path: &Path, unit: UnitId, params: &[(String, f64)]) -> Result<CUnit, LibError> {
        let p = || path.to_path_buf();
        let name = unit.name();
        // SAFETY: loading the library runs its initialisers: foreign code
        // this process was asked to host (its crash is this unit's)
        let lib = unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }
            .map_err(|e| LibError::Open { path: p(), why: e.to_string() })?;
        let missing = |symbol: String, lib: &Library| LibError::Symbol {
            path: p(),
            symbol,
            unit: name,
            hint: built_for(lib, unit),
        };
        let hash_name = format!("hev_{name}_interface_hash");
        // SAFETY: the symbol is the `const uint64_t` the header declares;
        // it is read once, while the library is loaded
        let theirs = match unsafe { lib.get::<*const u64>(format!("{hash_name}\0").as_bytes()) } {
            Ok(s) => unsafe { std::ptr::read(*s) },
            Err(_) => return Err(missing(hash_name, &lib)),
        };
        if theirs != INTERFACE_HASH {
            return Err(LibError::Interface { path: p(), theirs, ours: INTERFACE_HASH });
        }
        type Init = unsafe extern "C" fn(*const CParam, usize, *mut c_char, usize) -> *mut c_void;
        type Step = unsafe extern "C" fn(*mut c_void, *const CInputs, *mut c_void) -> c_int;
        type Free = unsafe extern "C" fn(*mut c_void);
        // SAFETY: the signatures the header declares for these names
        let init: Init = match unsafe { lib.get::<Init>(format!("hev_{name}_init\0").as_bytes()) } {
            Ok(s) => *s,
            Err(_) => return Err(missing(format!("hev_{name}_init"), &lib)),
        };
        let step: Step = match unsafe { lib.get::<Step>(format!("hev_{name}_step\0").as_bytes()) } {
            Ok(s) => *s,
            Err(_) => return Err(missing(format!("hev_{name}_step"), &lib)),
        };
        let free: Free = match unsafe { lib.get::<Free>(format!("hev_{name}_free\0").as_bytes()) } {
            Ok(s) => *s,
            Err(_) => return Err(missing(format!("hev_{name}_free"), &lib)),
        };
        let names: Vec<CString> = params.iter().map(|(n, _)| CString::new(n.as_str()).unwrap_or_default()).collect();
        let cparams: Vec<CParam> =
            names.iter().zip(params).map(|(n, (_, v))| CParam { name: n.as_ptr(), value: *v }).collect();
        let mut error = vec![0u8; 512];
        // SAFETY: `cparams` (with the names it points to) and `error` live
        // through the call; their lengths are passed with them
        let handle = unsafe { init(cparams.as_ptr(), cparams.len(), error.as_mut_ptr().cast(), error.len()) };
        if handle.is_null() {
            let end = error.iter().position(|b| *b == 0).unwrap_or(error.len());
            let why = String::from_utf8_lossy(&error[..end]).into_owned();
            let why = if why.is_empty() { "(it said nothing)".into() } else { why };
            return Err(LibError::Init { path: p(), unit: name, why });
        }
        Ok(CUnit { handle, step, free, _lib: lib })
    }

    /// Steps the library for tick k: `out` is the unit's frame (the type
    /// of `unit`'s command frame; the caller's generic code guarantees it).
    /// Returns the library's status (0: fine).
    pub fn step<O: bus::Frame>(&mut self, inputs: &Inputs<'_>, out: &mut O) -> c_int {
        let c = CInputs {
            sensors: inputs.sensors,
            driver: inputs.driver,
            hvc: inputs.hvc,
            engine: inputs.engine,
            mg1: inputs.mg1,
            mg2: inputs.mg2,
        };
        // SAFETY: the inputs point to the frames of this tick (alive for
        // the call), `out` to a frame of the unit's type, whose layout the
        // library's header asserts and whose interface hash it matched
        unsafe { (self.step)(self.handle, &c, (out as *mut O).cast()) }
    }
}

impl Drop for CUnit {
    fn drop(&mut self) {
        // SAFETY: the handle `init` gave, freed once, before the library
        unsafe { (self.free)(self.handle) }
    }
}
