//! A foreign controller as a [`Controller`]: an FMU or a C library behind
//! the same trait a Rust unit implements, so the transport's runner gives
//! it the same announce, contract checks, faults, calibration and restarts.
//!
//! Per tick k: the FMU's inputs are set from `Sensors(k)` and the frames of
//! k-1, `doStep(k x 1 ms, 1 ms)`, and the unit's frame of k is made from its
//! outputs (the tick is the host's). A step that fails ends the unit (the
//! runner's `fail`, which exits): in lockstep the run ends naming it, in
//! real time its restart policy applies.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use bus::{
    CalibrationError, Controller, DriverCmd, EngineCmd, Frame, HvcCmd, Inputs, MAX_FIELDS, Mg1Cmd, Mg2Cmd, ParamSpec,
    TICK_S, UnitId,
};

use crate::bind::{Binding, FieldRef, Kind, Tunable, bind};
use crate::clib::{CUnit, LibError};
use crate::desc::{FmuError, FmuFile};
use crate::fmi::{self, Instance, LoadError, Log};

/// A controller's command frame, and the unit that sends it.
pub trait CmdFrame: Frame {
    const UNIT: UnitId;
    fn set_tick(&mut self, k: u64);
}

macro_rules! cmd_frame {
    ($($t:ty => $u:ident),*) => {$(
        impl CmdFrame for $t {
            const UNIT: UnitId = UnitId::$u;
            fn set_tick(&mut self, k: u64) {
                self.tick = k;
            }
        }
    )*};
}
cmd_frame!(DriverCmd => Driver, HvcCmd => HvcEcu, EngineCmd => EngineEcu, Mg1Cmd => Mg1Ecu, Mg2Cmd => Mg2Ecu);

/// Why a foreign unit cannot start (bad input: status 2 before tick 0).
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error("{0}")]
    Fmu(#[from] FmuError),
    #[error("{}: {why}", path.display())]
    Bind { path: PathBuf, why: String },
    #[error("{0}")]
    Load(#[from] LoadError),
    #[error("{}: {call} failed{}", path.display(), log_text(log))]
    Init { path: PathBuf, call: String, log: Vec<String> },
    #[error("{0}")]
    Lib(#[from] LibError),
    #[error("{}: {why}", path.display())]
    Python { path: PathBuf, why: String },
}

fn log_text(log: &[String]) -> String {
    if log.is_empty() { String::new() } else { format!("; its last log lines: {}", log.join(" | ")) }
}

/// How an FMU is hosted.
#[derive(Debug, Clone, Default)]
pub struct FmuOptions {
    /// `[units.UNIT.fmu_map]`: FMU variable → `frame.field`.
    pub map: BTreeMap<String, String>,
    /// `[units.UNIT.params]`.
    pub params: toml::Table,
    /// Where the archive is unpacked (a directory of its own).
    pub unpack_dir: PathBuf,
    /// The interpreter whose libpython an FMU that needs one (pythonfmu's)
    /// is given.
    pub python: Option<PathBuf>,
    /// Started during a run (a restart): the experiment starts at the
    /// first tick it steps, not at 0.
    pub restarted: bool,
}

/// The values of one type crossing in one call.
#[derive(Debug)]
struct Group<T> {
    vrs: Vec<u32>,
    at: Vec<T>,
}

impl<T> Default for Group<T> {
    fn default() -> Self {
        Group { vrs: Vec::new(), at: Vec::new() }
    }
}

#[derive(Debug)]
struct FmuEngine {
    inst: Box<dyn Instance>,
    /// Per kind (Real, Integer, Boolean): inputs from fields, outputs to the frame's fields.
    inputs: [Group<FieldRef>; 3],
    outputs: [Group<usize>; 3],
    /// Which of the six frames the inputs read.
    reads: [bool; 6],
    tunables: Vec<Tunable>,
    pending_init: bool,
    scratch: Vec<f64>,
    /// The unit's `u32` fields made by a Real (field, `frame.field`).
    whole: Vec<(usize, String)>,
}

#[derive(Debug)]
enum Engine {
    Fmu(Box<FmuEngine>),
    Lib(CUnit),
}

/// A foreign controller of the unit that sends `O`.
#[derive(Debug)]
pub struct Hosted<O: CmdFrame> {
    engine: Engine,
    /// `FMU path` or `library path`, for messages.
    what: String,
    /// What it announces as its build.
    build: String,
    specs: &'static [ParamSpec],
    values: Vec<f64>,
    fail: fn(String) -> !,
    _frame: PhantomData<O>,
}

const KINDS: [Kind; 3] = [Kind::Real, Kind::Integer, Kind::Boolean];

/// The interpreter's libpython and its module path (one line each).
fn python_runtime(python: &Path) -> Result<(PathBuf, String), String> {
    let script = "import os, sys, sysconfig\n\
                  v = sysconfig.get_config_var\n\
                  print(os.path.join(v('LIBDIR'), v('INSTSONAME') or v('LDLIBRARY')))\n\
                  print(os.pathsep.join(p for p in sys.path if p))";
    let out = std::process::Command::new(python)
        .args(["-c", script])
        .output()
        .map_err(|e| format!("running {} to find its libpython: {e}", python.display()))?;
    if !out.status.success() {
        return Err(format!("{} failed: {}", python.display(), String::from_utf8_lossy(&out.stderr).trim()));
    }
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut lines = text.lines();
    let lib = lines.next().unwrap_or_default().trim().to_string();
    let path = lines.next().unwrap_or_default().trim().to_string();
    Ok((PathBuf::from(lib), path))
}

/// Whether loading failed for want of libpython's symbols.
fn wants_python(e: &LoadError) -> bool {
    matches!(e, LoadError::Open { why, .. } if why.contains("undefined symbol: _Py") || why.contains("undefined symbol: Py"))
}

fn leak_specs(t: &[Tunable]) -> &'static [ParamSpec] {
    let specs: Vec<ParamSpec> = t
        .iter()
        .map(|t| ParamSpec {
            // one list per process, made once: leaked to be `'static` as the trait wants
            name: Box::leak(t.name.clone().into_boxed_str()),
            min: t.min,
            max: t.max,
            min_exclusive: false,
            doc: Box::leak(t.doc.clone().into_boxed_str()),
        })
        .collect();
    Box::leak(specs.into_boxed_slice())
}

impl<O: CmdFrame> Hosted<O> {
    /// Opens, checks, unpacks, loads and instantiates an FMU for `O`'s unit,
    /// with its parameters set and (unless restarted) initialised.
    pub fn fmu(path: &Path, o: &FmuOptions, fail: fn(String) -> !) -> Result<Hosted<O>, HostError> {
        let unit = O::UNIT;
        let file = FmuFile::open(path)?;
        let binding = bind(&file.desc, unit, &o.map, &o.params)
            .map_err(|why| HostError::Bind { path: path.to_path_buf(), why })?;
        let binary = file.unpack(&o.unpack_dir)?;
        let make = || fmi::instantiate(&file, &o.unpack_dir, &binary, unit.name(), Box::new(Log::new(unit.name())));
        let mut inst = match make() {
            Err(e) if wants_python(&e) => {
                let python = o.python.clone().unwrap_or_else(|| PathBuf::from("python3"));
                let py_err = |why| HostError::Python { path: path.to_path_buf(), why };
                let (lib, module_path) = python_runtime(&python).map_err(py_err)?;
                // SAFETY: this process has no other threads yet (the unit
                // host loads its unit before it opens the network), so no
                // one reads the environment while it changes
                unsafe { std::env::set_var("PYTHONPATH", &module_path) };
                fmi::preload_global(&lib)
                    .map_err(|why| py_err(format!("the FMU needs libpython; loading {}: {why}", lib.display())))?;
                let mut inst = make()?;
                // this thread steps the FMU: a Python state that lasts spares each call making one
                match fmi::PythonThread::hold(&lib) {
                    Ok(t) => inst.keep_python(t),
                    Err(why) => tracing::debug!("no lasting Python thread state ({why}): each call makes one"),
                }
                inst
            }
            r => r?,
        };
        let init_err = |call: String, inst: &dyn Instance| HostError::Init {
            path: path.to_path_buf(),
            call,
            log: inst.log().last_lines(),
        };
        for p in binding.params.iter().filter(|p| p.value.is_some()) {
            let v = p.value.unwrap_or_default();
            inst.set(p.kind, &[p.vr], &[v])
                .map_err(|e| init_err(format!("setting parameter {} = {v}: {e}", p.name), inst.as_ref()))?;
        }
        if !o.restarted {
            inst.initialize(0.0).map_err(|e| init_err(e.to_string(), inst.as_ref()))?;
        }
        let specs = leak_specs(&binding.tunables);
        let values = binding.tunables.iter().map(|t| t.value).collect();
        Ok(Hosted {
            engine: Engine::Fmu(Box::new(FmuEngine::new(inst, &binding, o.restarted))),
            what: format!("FMU {}", path.display()),
            build: file.desc.build_label(),
            specs,
            values,
            fail,
            _frame: PhantomData,
        })
    }

    /// Loads a C library for `O`'s unit and calls its `init` with `params`.
    pub fn library(path: &Path, params: &toml::Table, fail: fn(String) -> !) -> Result<Hosted<O>, HostError> {
        let mut given = Vec::new();
        for (k, v) in params {
            let x = match v {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                toml::Value::Boolean(b) => f64::from(u8::from(*b)),
                other => {
                    return Err(HostError::Bind {
                        path: path.to_path_buf(),
                        why: format!("params: `{k}` = {other}: a library's parameters are numbers"),
                    });
                }
            };
            given.push((k.clone(), x));
        }
        let lib = CUnit::load(path, O::UNIT, &given)?;
        Ok(Hosted {
            engine: Engine::Lib(lib),
            what: format!("library {}", path.display()),
            build: format!("library {}", path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()),
            specs: &[],
            values: Vec::new(),
            fail,
            _frame: PhantomData,
        })
    }

    /// What the unit announces as its build: the FMU's model name, version
    /// and GUID (or token), or the library's file name.
    pub fn build(&self) -> &str {
        &self.build
    }

    /// Ends the unit: `why` with what failed and its last log lines.
    fn failed(&self, k: u64, why: String) -> ! {
        let log = match &self.engine {
            Engine::Fmu(f) => log_text(&f.inst.log().last_lines()),
            Engine::Lib(_) => String::new(),
        };
        (self.fail)(format!("{}: {why} at tick {k} ({}){log}", O::UNIT.name(), self.what))
    }
}

impl FmuEngine {
    fn new(inst: Box<dyn Instance>, b: &Binding, restarted: bool) -> FmuEngine {
        let mut inputs: [Group<FieldRef>; 3] = Default::default();
        let mut outputs: [Group<usize>; 3] = Default::default();
        let mut reads = [false; 6];
        for i in &b.inputs {
            let g = &mut inputs[KINDS.iter().position(|k| *k == i.kind).unwrap_or(0)];
            g.vrs.push(i.vr);
            g.at.push(i.from);
            reads[i.from.frame] = true;
        }
        let own = b.unit.index();
        let mut whole = Vec::new();
        for o in &b.outputs {
            let g = &mut outputs[KINDS.iter().position(|k| *k == o.kind).unwrap_or(0)];
            g.vrs.push(o.vr);
            g.at.push(o.field);
            let f = crate::bind::FieldRef { frame: own, field: o.field };
            if o.kind == Kind::Real && f.info().ty != bus::FieldType::F64 {
                whole.push((o.field, f.name()));
            }
        }
        FmuEngine {
            inst,
            inputs,
            outputs,
            reads,
            tunables: b.tunables.clone(),
            pending_init: restarted,
            scratch: Vec::with_capacity(MAX_FIELDS),
            whole,
        }
    }

    /// One step: the values of the unit's frame of tick k, into `out`.
    fn step(&mut self, inputs: &Inputs<'_>, out: &mut [f64; MAX_FIELDS]) -> Result<(), String> {
        self.exchange(inputs, out).map_err(|e| e.to_string())?;
        // a Real carrying a u32 field: a whole number in range, or the step fails
        for (field, name) in &self.whole {
            let v = out[*field];
            if !(v.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&v)) {
                return Err(format!("output {name} = {v}: not a whole number from 0 to {}", u32::MAX));
            }
        }
        Ok(())
    }

    fn exchange(&mut self, inputs: &Inputs<'_>, out: &mut [f64; MAX_FIELDS]) -> Result<(), fmi::CallError> {
        let k = inputs.sensors.tick;
        let t_s = k as f64 * TICK_S;
        if self.pending_init {
            self.inst.initialize(t_s)?;
            self.pending_init = false;
        }
        let mut frames = [[0.0; MAX_FIELDS]; 6];
        for (i, buf) in frames.iter_mut().enumerate().filter(|(i, _)| self.reads[*i]) {
            inputs.write_frame_values(i, buf);
        }
        for (kind, g) in KINDS.iter().zip(&self.inputs) {
            self.scratch.clear();
            self.scratch.extend(g.at.iter().map(|f| frames[f.frame][f.field]));
            self.inst.set(*kind, &g.vrs, &self.scratch)?;
        }
        self.inst.do_step(t_s, TICK_S)?;
        out[0] = k as f64;
        for (kind, g) in KINDS.iter().zip(&self.outputs) {
            self.scratch.clear();
            self.scratch.resize(g.vrs.len(), 0.0);
            self.inst.get(*kind, &g.vrs, &mut self.scratch)?;
            for (field, v) in g.at.iter().zip(&self.scratch) {
                out[*field] = *v;
            }
        }
        Ok(())
    }
}

impl<O: CmdFrame> Controller for Hosted<O> {
    type Output = O;
    const UNIT: UnitId = O::UNIT;

    fn step(&mut self, inputs: &Inputs<'_>) -> O {
        let k = inputs.sensors.tick;
        match &mut self.engine {
            Engine::Fmu(f) => {
                let mut out = [0.0; MAX_FIELDS];
                if let Err(e) = f.step(inputs, &mut out) {
                    self.failed(k, e);
                }
                let n = O::FIELDS.len();
                if let Some(bad) = out[..n].iter().position(|v| !v.is_finite()) {
                    // the plant would flag and zero it; a unit under test that
                    // computes NaN is worth a warning naming the field
                    tracing::warn!(
                        "{}: output {}.{} is {} at tick {k}",
                        O::UNIT.name(),
                        O::NAME,
                        O::FIELDS[bad].name,
                        out[bad]
                    );
                }
                O::from_values(&out[..n]).unwrap_or_default()
            }
            Engine::Lib(l) => {
                let mut out = O::default();
                let status = l.step(inputs, &mut out);
                if status != 0 {
                    self.failed(k, format!("hev_{}_step returned {status}", O::UNIT.name()));
                }
                // the host writes the tick, as for an FMU
                out.set_tick(k);
                out
            }
        }
    }

    fn params(&self) -> &'static [ParamSpec] {
        self.specs
    }

    fn param(&self, index: usize) -> Option<f64> {
        self.values.get(index).copied()
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), CalibrationError> {
        let Engine::Fmu(f) = &mut self.engine else {
            return Err(CalibrationError::NotSettable { unit: O::UNIT.name(), index });
        };
        let Some(t) = f.tunables.get(index) else {
            return Err(CalibrationError::NotSettable { unit: O::UNIT.name(), index });
        };
        f.inst
            .set(Kind::Real, &[t.vr], &[value])
            .map_err(|_| CalibrationError::NotSettable { unit: O::UNIT.name(), index })?;
        self.values[index] = value;
        Ok(())
    }
}
