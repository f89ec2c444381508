//! What an FMU simulates: the plant stepped by the commands set as its
//! inputs, or the whole network in one process; both at 1 ms, the code
//! the network runs.

use std::collections::BTreeMap;
use std::path::Path;

use bus::{BusFrames, FieldRef, FieldType, Frame, TICK_S, UnitId};
use driver::Cycle;
use inprocess::InProcessNetwork;
use plant::{Plant, PlantInputs, PlantTuning};
use vehicle::Vehicle;

use crate::vars::{Kind, Source, Variable};

/// The parameters a simulation is built from (checked when it is built).
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    pub initial_soc_frac: f64,
    pub cold_start: bool,
    pub ambient_degc: f64,
    /// Empty: the embedded vehicle.
    pub vehicle_file: String,
    pub cycle: String,
}

/// A simulation, at tick `k` (FMU time = start + k ms).
#[derive(Debug)]
pub enum Sim {
    Plant {
        plant: Box<Plant>,
        /// The commands the inputs set (the fields the plant does not read stay 0).
        cmds: BusFrames,
    },
    Car {
        net: Box<InProcessNetwork>,
        /// The last tick's frames (before the first step: all zero), `Sensors` the plant's now.
        row: BusFrames,
        fuel_used_g: f64,
        /// The driver follows the target inputs, not a cycle.
        follows_input: bool,
    },
}

/// The cycle parameter's value that makes the driver follow the inputs.
pub const FOLLOW_INPUT: &str = "input";

/// The vehicle a setup asks for: the embedded one, or the file it names,
/// with the ambient temperature of a cold start set; a warning when a cold
/// start asks for a thermal model the vehicle does not have.
fn vehicle_for(setup: &Setup, embedded: &Vehicle) -> Result<(Vehicle, Option<String>), String> {
    let v = if setup.vehicle_file.is_empty() {
        embedded.clone()
    } else {
        Vehicle::load(Path::new(&setup.vehicle_file)).map_err(|e| format!("plant.vehicle_file: {e}"))?
    };
    let Some(thermal) = &v.spec.engine.thermal else {
        let warning = setup.cold_start.then(|| {
            format!("plant.cold_start_flag: vehicle {} has no [engine.thermal]: its engine starts warm", v.name())
        });
        return Ok((v, warning));
    };
    if thermal.ambient_degc == setup.ambient_degc {
        return Ok((v, None));
    }
    let mut spec = v.spec.clone();
    if let Some(t) = spec.engine.thermal.as_mut() {
        t.ambient_degc = setup.ambient_degc;
    }
    let v = Vehicle::from_spec(spec, &v.source).map_err(|e| format!("plant.ambient_temperature_degc: {e}"))?;
    Ok((v, None))
}

impl Sim {
    /// Builds the simulation at tick 0; the error says which parameter is wrong and why. A warning, if any, comes
    /// with it.
    pub fn build(kind: Kind, setup: &Setup, embedded: &Vehicle) -> Result<(Sim, Option<String>), String> {
        let (v, warning) = vehicle_for(setup, embedded)?;
        let soc = setup.initial_soc_frac;
        let b = &v.spec.battery;
        // as the launcher checks a run's
        if !(soc > b.soc_min_frac && soc < b.soc_max_frac) {
            return Err(format!(
                "plant.initial_soc_frac = {soc}: outside the battery's window of {} ({} to {})",
                v.name(),
                b.soc_min_frac,
                b.soc_max_frac
            ));
        }
        let tuning = PlantTuning { cold_start: setup.cold_start };
        let sim = match kind {
            Kind::Plant => Sim::Plant { plant: Box::new(Plant::tuned(&v, soc, &tuning)), cmds: BusFrames::default() },
            Kind::WholeCar => {
                let follows_input = setup.cycle == FOLLOW_INPUT;
                let cycle = if follows_input {
                    Cycle { name: FOLLOW_INPUT.into(), times_s: vec![0.0, 1.0], speeds_mps: vec![0.0, 0.0] }
                } else {
                    Cycle::by_name_or_path(&setup.cycle).map_err(|e| format!("driver.cycle: {e}"))?
                };
                let mut plant = toml::Table::new();
                plant.insert("cold_start".into(), toml::Value::Boolean(setup.cold_start));
                let params = BTreeMap::from([(UnitId::Plant, plant)]);
                let net = InProcessNetwork::with_params(&v, cycle, soc, &params).map_err(|e| e.to_string())?;
                Sim::Car { net: Box::new(net), row: BusFrames::default(), fuel_used_g: 0.0, follows_input }
            }
        };
        Ok((sim, warning))
    }

    /// `n` ticks; `vals` holds the inputs' values (by value reference).
    pub fn step(&mut self, n: u64, vars: &[Variable], vals: &[f64]) {
        match self {
            Sim::Plant { plant, cmds } => {
                for (v, x) in vars.iter().zip(vals) {
                    if let (crate::vars::Causality::Input, Source::Field(at)) = (v.causality, v.source) {
                        set_field(cmds, at, *x);
                    }
                }
                let u = PlantInputs { hvc: &cmds.hvc, engine: &cmds.engine, mg1: &cmds.mg1, mg2: &cmds.mg2 };
                for _ in 0..n {
                    plant.step(&u);
                }
            }
            Sim::Car { net, row, fuel_used_g, follows_input } => {
                let target = |s: Source| vars.iter().position(|v| v.source == s).map_or(0.0, |i| vals[i]);
                let reference = follows_input.then(|| (target(Source::TargetSpeed), target(Source::TargetAccel)));
                for _ in 0..n {
                    *row = *net.tick_toward(reference);
                    // as the run's summary sums it (record::summary), tick by tick
                    *fuel_used_g += row.sensors.engine_fuel_rate_gps * TICK_S;
                }
            }
        }
    }

    /// The outputs now into `vals` (by value reference).
    pub fn outputs(&self, vars: &[Variable], vals: &mut [f64]) {
        let (frames, fuel) = match self {
            Sim::Plant { plant, cmds } => (BusFrames { sensors: *plant.sensors(), ..*cmds }, 0.0),
            Sim::Car { net, row, fuel_used_g, .. } => {
                (BusFrames { sensors: *net.plant.sensors(), ..*row }, *fuel_used_g)
            }
        };
        let mut buf = [[0.0; bus::MAX_FIELDS]; 6];
        let all = frames.inputs(&frames.sensors);
        for (i, b) in buf.iter_mut().enumerate() {
            all.write_frame_values(i, b);
        }
        for (v, x) in vars.iter().zip(vals.iter_mut()) {
            if v.causality != crate::vars::Causality::Output {
                continue;
            }
            match v.source {
                Source::Field(at) => *x = buf[at.frame][at.field],
                Source::FuelUsed => *x = fuel,
                _ => {}
            }
        }
    }
}

/// Sets one field of `frames` to `x` (as its storage type holds it).
fn set_field(frames: &mut BusFrames, at: FieldRef, x: f64) {
    fn set<F: Frame>(f: &mut F, i: usize, x: f64) {
        let mut buf = [0.0; bus::MAX_FIELDS];
        f.write_values(&mut buf);
        buf[i] = x;
        if let Some(new) = F::from_values(&buf[..F::FIELDS.len()]) {
            *f = new;
        }
    }
    match at.frame {
        0 => set(&mut frames.sensors, at.field, x),
        1 => set(&mut frames.driver, at.field, x),
        2 => set(&mut frames.hvc, at.field, x),
        3 => set(&mut frames.engine, at.field, x),
        4 => set(&mut frames.mg1, at.field, x),
        _ => set(&mut frames.mg2, at.field, x),
    }
}

/// Whether `x` fits the field type behind a variable (a `u32` field takes a whole number from 0 to 2^32 - 1).
pub fn fits(field_type: Option<FieldType>, x: f64) -> bool {
    match field_type {
        Some(FieldType::U32) => x >= 0.0 && x <= u32::MAX as f64 && x.fract() == 0.0,
        Some(FieldType::U64) => x >= 0.0 && x.fract() == 0.0,
        _ => true,
    }
}
