//! FMI 3.0 co-simulation: its functions, its log callback, its instance.

use super::*;

type Inst = *mut c_void;
type Plain = unsafe extern "C" fn(Inst) -> c_int;
type EnterInit = unsafe extern "C" fn(Inst, bool, f64, f64, bool, f64) -> c_int;
type Set<T> = unsafe extern "C" fn(Inst, *const u32, usize, *const T, usize) -> c_int;
type Get<T> = unsafe extern "C" fn(Inst, *const u32, usize, *mut T, usize) -> c_int;
type DoStep = unsafe extern "C" fn(Inst, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int;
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
    enter_init: EnterInit,
    exit_init: Plain,
    terminate: Plain,
    set_f64: Set<f64>,
    get_f64: Get<f64>,
    set_i32: Set<i32>,
    get_i32: Get<i32>,
    set_bool: Set<bool>,
    get_bool: Get<bool>,
    do_step: DoStep,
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
        let enter_init = sym!(lib, "fmi3EnterInitializationMode", EnterInit, fmu, binary, V);
        let exit_init = sym!(lib, "fmi3ExitInitializationMode", Plain, fmu, binary, V);
        let terminate = sym!(lib, "fmi3Terminate", Plain, fmu, binary, V);
        let set_f64 = sym!(lib, "fmi3SetFloat64", Set<f64>, fmu, binary, V);
        let get_f64 = sym!(lib, "fmi3GetFloat64", Get<f64>, fmu, binary, V);
        let set_i32 = sym!(lib, "fmi3SetInt32", Set<i32>, fmu, binary, V);
        let get_i32 = sym!(lib, "fmi3GetInt32", Get<i32>, fmu, binary, V);
        let set_bool = sym!(lib, "fmi3SetBoolean", Set<bool>, fmu, binary, V);
        let get_bool = sym!(lib, "fmi3GetBoolean", Get<bool>, fmu, binary, V);
        let do_step = sym!(lib, "fmi3DoStep", DoStep, fmu, binary, V);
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
            Kind::Real => ("fmi3SetFloat64", unsafe { (self.set_f64)(self.i, vrs.as_ptr(), n, values.as_ptr(), n) }),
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
            Kind::Real => ("fmi3GetFloat64", unsafe { (self.get_f64)(self.i, vrs.as_ptr(), n, out.as_mut_ptr(), n) }),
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
        check("fmi3EnterInitializationMode", unsafe { (self.enter_init)(self.i, false, 0.0, start_s, false, 0.0) })?;
        check("fmi3ExitInitializationMode", unsafe { (self.exit_init)(self.i) })?;
        self.initialized = true;
        Ok(())
    }

    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), CallError> {
        let (mut event, mut terminate, mut early) = (false, false, false);
        let mut last = 0.0;
        // SAFETY: the instance's own call, with pointers to locals
        let s = unsafe { (self.do_step)(self.i, t_s, h_s, true, &mut event, &mut terminate, &mut early, &mut last) };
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
