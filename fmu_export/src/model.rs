//! The FMI co-simulation state machine over a [`Sim`], in safe Rust: what
//! every FMI function of the binary does, with its checks. A bad call
//! (out of the state machine's order, a set of an output, an unknown value
//! reference, a value that is not a number, a communication step that is
//! not a whole number of milliseconds) returns [`Status::Error`] with a
//! message through the logger, and leaves the instance as it was.

use std::path::Path;

use vehicle::Vehicle;

use crate::sim::{FOLLOW_INPUT, Setup, Sim, fits};
use crate::vars::{Causality, Kind, Source, Start, VarType, Variable, variables};
use crate::{Resources, guid};

/// An FMI status (2.0's and 3.0's numbering agree).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
}

/// Where the instance is in FMI's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Instantiated,
    Initialization,
    StepMode,
    Terminated,
}

/// Log categories (the model description lists them).
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    ("logStatusError", "bad calls and what failed"),
    ("logStatusWarning", "what was accepted with a caveat"),
    ("logEvents", "initialisation, the vehicle loaded, termination"),
];

/// The logger: status, category, message.
pub type Logger = Box<dyn FnMut(Status, &'static str, &str)>;

/// One FMU instance.
pub struct Model {
    kind: Kind,
    vars: Vec<Variable>,
    embedded: Vehicle,
    state: State,
    /// Every numeric variable's value (Integer and Boolean exact in `f64`), by value reference.
    vals: Vec<f64>,
    /// Every String variable's value.
    strs: Vec<String>,
    start_time_s: f64,
    ticks: u64,
    sim: Option<Sim>,
    log: Logger,
    debug: bool,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("kind", &self.kind)
            .field("state", &self.state)
            .field("ticks", &self.ticks)
            .finish()
    }
}

/// A type's name with its article.
fn a(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "a Real",
        VarType::Integer => "an Integer",
        VarType::Boolean => "a Boolean",
        VarType::String => "a String",
    }
}

/// The step inside: 1 ms.
const TICK_S: f64 = bus::TICK_S;
/// How far a communication point may be from the FMU's time (float sums of steps drift by far less).
const TIME_TOLERANCE_S: f64 = 1e-6;

impl Model {
    /// An instance of the FMU whose resources are in `resources`; `token` is the GUID (2.0) or instantiation token
    /// (3.0) the importer read from the model description. Errors name what is wrong.
    pub fn new(resources: &Path, fmi: &str, token: &str, log: Logger) -> Result<Model, String> {
        let r = Resources::read(resources)?;
        let expected = guid(r.kind, fmi, &r.vehicle_text);
        if token != expected {
            return Err(format!(
                "the model description's {} is {token}, this binary's for these resources is {expected}: the FMU was \
                 changed after export, or its binary is of another build; export it again",
                if fmi == "2.0" { "guid" } else { "instantiationToken" }
            ));
        }
        let ambient = r.vehicle.spec.engine.thermal.as_ref().map_or(crate::DEFAULT_AMBIENT_DEGC, |t| t.ambient_degc);
        let vars = variables(r.kind, ambient);
        let mut m = Model {
            kind: r.kind,
            vals: vec![0.0; vars.len()],
            strs: vec![String::new(); vars.len()],
            vars,
            embedded: r.vehicle,
            state: State::Instantiated,
            start_time_s: 0.0,
            ticks: 0,
            sim: None,
            log,
            debug: false,
        };
        m.reset();
        Ok(m)
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// The variables, by value reference.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// Debug logging: the info messages (errors and warnings are always sent).
    pub fn set_debug_logging(&mut self, on: bool) -> Status {
        self.debug = on;
        Status::Ok
    }

    /// Refuses a call: logs `text` as an error and returns [`Status::Error`].
    pub fn refuse(&mut self, text: &str) -> Status {
        self.fail(text)
    }

    fn fail(&mut self, text: &str) -> Status {
        (self.log)(Status::Error, "logStatusError", text);
        Status::Error
    }

    fn warn(&mut self, text: &str) {
        (self.log)(Status::Warning, "logStatusWarning", text);
    }

    fn info(&mut self, text: &str) {
        if self.debug {
            (self.log)(Status::Ok, "logEvents", text);
        }
    }

    /// Back to the state after instantiation: start values, no simulation.
    pub fn reset(&mut self) -> Status {
        for (i, v) in self.vars.iter().enumerate() {
            match &v.start {
                Some(Start::Real(x)) => self.vals[i] = *x,
                Some(Start::Integer(x)) => self.vals[i] = f64::from(*x),
                Some(Start::Boolean(b)) => self.vals[i] = f64::from(u8::from(*b)),
                Some(Start::String(s)) => self.strs[i] = s.clone(),
                None => self.vals[i] = 0.0,
            }
        }
        self.state = State::Instantiated;
        self.sim = None;
        self.ticks = 0;
        self.start_time_s = 0.0;
        Status::Ok
    }

    fn require_state(&mut self, call: &str, allowed: &[State]) -> Result<(), Status> {
        if allowed.contains(&self.state) {
            return Ok(());
        }
        let what = match self.state {
            State::Instantiated => "instantiated: call EnterInitializationMode and ExitInitializationMode first",
            State::Initialization => "in initialization mode: call ExitInitializationMode first",
            State::StepMode => "initialized and stepping",
            State::Terminated => "terminated: call Reset to start again",
        };
        Err(self.fail(&format!("{call} is not allowed now: the instance is {what}")))
    }

    /// SetupExperiment (2.0) or the start time of EnterInitializationMode (3.0).
    pub fn setup_experiment(&mut self, start_time_s: f64) -> Status {
        if let Err(s) = self.require_state("SetupExperiment", &[State::Instantiated]) {
            return s;
        }
        if !start_time_s.is_finite() {
            return self.fail(&format!("start time {start_time_s} is not a number"));
        }
        self.start_time_s = start_time_s;
        Status::Ok
    }

    pub fn enter_initialization(&mut self) -> Status {
        if let Err(s) = self.require_state("EnterInitializationMode", &[State::Instantiated]) {
            return s;
        }
        self.state = State::Initialization;
        Status::Ok
    }

    pub fn exit_initialization(&mut self) -> Status {
        if let Err(s) = self.require_state("ExitInitializationMode", &[State::Initialization]) {
            return s;
        }
        if let Err(s) = self.build() {
            return s;
        }
        self.state = State::StepMode;
        let text = format!("initialized: {} of {}", self.kind_text(), self.vehicle_name());
        self.info(&text);
        Status::Ok
    }

    fn kind_text(&self) -> &'static str {
        match self.kind {
            Kind::Plant => "the plant",
            Kind::WholeCar => "the whole car",
        }
    }

    fn vehicle_name(&self) -> String {
        let file = &self.strs[self.index_of(Source::VehicleFile)];
        if file.is_empty() { format!("{} (embedded)", self.embedded.name()) } else { file.clone() }
    }

    fn index_of(&self, s: Source) -> usize {
        self.vars.iter().position(|v| v.source == s).unwrap_or(0)
    }

    fn setup(&self) -> Setup {
        let val = |s: Source| self.vals[self.index_of(s)];
        Setup {
            initial_soc_frac: val(Source::InitialSoc),
            cold_start: val(Source::ColdStart) != 0.0,
            ambient_degc: val(Source::Ambient),
            vehicle_file: self.strs[self.index_of(Source::VehicleFile)].clone(),
            cycle: match self.kind {
                Kind::Plant => FOLLOW_INPUT.into(),
                Kind::WholeCar => self.strs[self.index_of(Source::Cycle)].clone(),
            },
        }
    }

    /// The simulation from the parameters (at tick 0), its outputs in `vals`.
    fn build(&mut self) -> Result<(), Status> {
        if self.sim.is_some() {
            return Ok(());
        }
        match Sim::build(self.kind, &self.setup(), &self.embedded) {
            Ok((sim, warning)) => {
                sim.outputs(&self.vars, &mut self.vals);
                self.sim = Some(sim);
                if let Some(w) = warning {
                    self.warn(&w);
                }
                Ok(())
            }
            Err(e) => Err(self.fail(&e)),
        }
    }

    /// The variable behind value reference `vr`, checked against the type asked for.
    fn var(&mut self, call: &str, vr: u32, ty: VarType) -> Result<usize, Status> {
        let i = vr as usize;
        match self.vars.get(i) {
            None => {
                Err(self.fail(&format!("{call}: no variable has value reference {vr} (there are {})", self.vars.len())))
            }
            Some(v) if v.ty != ty => {
                let text = format!("{call}: {} (value reference {vr}) is {}, not {}", v.name, a(v.ty), a(ty));
                Err(self.fail(&text))
            }
            Some(_) => Ok(i),
        }
    }

    /// Whether variable `i` may be set now.
    fn settable(&mut self, call: &str, i: usize) -> Result<(), Status> {
        let v = &self.vars[i];
        let why = match (v.causality, self.state) {
            (Causality::Output, _) => Some(format!("{} is an output: only inputs and parameters are set", v.name)),
            (_, State::Terminated) => Some(format!("{} cannot be set: the instance is terminated", v.name)),
            (Causality::Parameter, State::StepMode) => {
                Some(format!("{} is a fixed parameter: set it before ExitInitializationMode (or Reset)", v.name))
            }
            _ => None,
        };
        match why {
            Some(w) => Err(self.fail(&format!("{call}: {w}"))),
            None => Ok(()),
        }
    }

    /// Sets numeric variables (Real, Integer as `f64`, Boolean as 0/1).
    pub fn set_numbers(&mut self, call: &str, ty: VarType, vrs: &[u32], values: &[f64]) -> Status {
        if vrs.len() != values.len() {
            return self.fail(&format!("{call}: {} value references but {} values", vrs.len(), values.len()));
        }
        let mut status = Status::Ok;
        for (&vr, &x) in vrs.iter().zip(values) {
            let i = match self.var(call, vr, ty).and_then(|i| self.settable(call, i).map(|()| i)) {
                Ok(i) => i,
                Err(s) => return s,
            };
            let v = &self.vars[i];
            if !x.is_finite() {
                if v.causality == Causality::Input {
                    // as the network does with such a frame: the plant uses 0 and flags it
                    let text = format!(
                        "{call}: {} = {x} is not a finite number: the plant uses 0 instead and flags it in \
                         sensors.fault_bits (BAD_COMMAND, bit 8), as it does on the network",
                        v.name
                    );
                    self.vals[i] = x;
                    status = status.max(self.fail(&text));
                    continue;
                }
                let text = format!("{call}: {} = {x} is not a finite number; refused", v.name);
                return self.fail(&text);
            }
            if !fits(v.field_type, x) {
                let text = format!("{call}: {} = {x}: the field holds a whole number from 0 to 4294967295", v.name);
                return self.fail(&text);
            }
            self.vals[i] = x;
            if v.causality == Causality::Parameter {
                self.sim = None;
            }
        }
        status
    }

    pub fn set_strings(&mut self, vrs: &[u32], values: &[&str]) -> Status {
        if vrs.len() != values.len() {
            return self.fail(&format!("SetString: {} value references but {} values", vrs.len(), values.len()));
        }
        for (&vr, s) in vrs.iter().zip(values) {
            let i = match self
                .var("SetString", vr, VarType::String)
                .and_then(|i| self.settable("SetString", i).map(|()| i))
            {
                Ok(i) => i,
                Err(s) => return s,
            };
            self.strs[i] = (*s).to_string();
            self.sim = None;
        }
        Status::Ok
    }

    /// Whether outputs can be read now (in initialization mode, the simulation is built from the parameters so far).
    fn readable(&mut self, call: &str, i: usize) -> Result<(), Status> {
        if self.vars[i].causality != Causality::Output {
            return Ok(());
        }
        match self.state {
            State::Instantiated => {
                let text = format!("{call}: {} is known from EnterInitializationMode on", self.vars[i].name);
                Err(self.fail(&text))
            }
            State::Initialization => self.build(),
            _ => Ok(()),
        }
    }

    pub fn get_numbers(&mut self, call: &str, ty: VarType, vrs: &[u32], out: &mut [f64]) -> Status {
        if vrs.len() != out.len() {
            return self.fail(&format!("{call}: {} value references but room for {} values", vrs.len(), out.len()));
        }
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            match self.var(call, vr, ty).and_then(|i| self.readable(call, i).map(|()| i)) {
                Ok(i) => *o = self.vals[i],
                Err(s) => return s,
            }
        }
        Status::Ok
    }

    pub fn get_strings(&mut self, vrs: &[u32]) -> Result<Vec<&str>, Status> {
        let mut idx = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            idx.push(self.var("GetString", vr, VarType::String)?);
        }
        Ok(idx.into_iter().map(|i| self.strs[i].as_str()).collect())
    }

    /// DoStep from `t_s` over `h_s`: a whole number of 1 ms ticks, from where the FMU is.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        if let Err(s) = self.require_state("DoStep", &[State::StepMode]) {
            return s;
        }
        let now_s = self.start_time_s + self.ticks as f64 * TICK_S;
        if !t_s.is_finite() || (t_s - now_s).abs() > TIME_TOLERANCE_S {
            return self.fail(&format!(
                "DoStep at t = {t_s} s, but the FMU is at {now_s} s: each step starts where the last one ended"
            ));
        }
        let n = (h_s / TICK_S).round();
        if !(h_s.is_finite() && n >= 1.0 && (h_s - n * TICK_S).abs() <= 1e-9 * n.max(1.0)) {
            return self.fail(&format!(
                "DoStep: a communication step of {h_s} s is not a whole number of milliseconds: the physics steps \
                 at 1 ms inside, so give 0.001 s or a multiple of it"
            ));
        }
        let Some(sim) = self.sim.as_mut() else {
            return self.fail("DoStep: no simulation (internal: initialization did not build one)");
        };
        sim.step(n as u64, &self.vars, &self.vals);
        sim.outputs(&self.vars, &mut self.vals);
        self.ticks += n as u64;
        Status::Ok
    }

    pub fn terminate(&mut self) -> Status {
        if let Err(s) = self.require_state("Terminate", &[State::StepMode, State::Initialization]) {
            return s;
        }
        self.state = State::Terminated;
        let text =
            format!("terminated at t = {} s ({} ticks)", self.start_time_s + self.ticks as f64 * TICK_S, self.ticks);
        self.info(&text);
        Status::Ok
    }

    /// The FMU's time now.
    pub fn time_s(&self) -> f64 {
        self.start_time_s + self.ticks as f64 * TICK_S
    }
}
