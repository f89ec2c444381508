//! FMI 2.0 co-simulation: its functions, its variadic logger (in C), its
//! instance.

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
    /// Released before the instance is freed (see [`PythonThread`]).
    python: Option<PythonThread>,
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
        let c =
            unsafe { instantiate(strings[0].as_ptr(), 1, strings[1].as_ptr(), strings[2].as_ptr(), &*callbacks, 0, 1) };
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
            python: None,
            _callbacks: callbacks,
            log,
            _strings: strings,
            _lib: lib,
        })
    }
}

impl Instance for Fmi2 {
    fn keep_python(&mut self, t: PythonThread) {
        self.python = Some(t);
    }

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
        // this thread's Python state goes first: freeing the instance may end Python
        drop(self.python.take());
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
