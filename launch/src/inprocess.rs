//! The whole network in one process: the plant and the five controllers
//! stepped by the tick contract of `bus` (each controller sees `Sensors(k)`
//! and the other controllers' frames of `k - 1`), recorded as the plant's
//! process records a network.

use std::collections::BTreeMap;
use std::time::Instant;

use bus::{BusFrames, Controller, INTERFACE_HASH, UnitId};
use driver::{Cycle, Driver};
use engine_ecu::EngineEcu;
use hvc_ecu::HvcEcu;
use mg1_ecu::Mg1Ecu;
use mg2_ecu::Mg2Ecu;
use plant::{Plant, PlantInputs};
use record::Summary;
use record::run::{RecordSetup, RunRecord};
use record::summary::{ProcessInfo, RunInfo, write_json};
use transport::calibration::{self, CalEvent, CalTable, Characteristic, Schedule};
use vehicle::Vehicle;

use crate::Failure;
use crate::spec::{Output, RunSpec};

/// A controller's calibratable parameters, as this workspace builds it.
pub fn unit_params(u: UnitId) -> &'static [bus::ParamSpec] {
    match u {
        UnitId::Plant => &[],
        UnitId::Driver => driver::PARAMS,
        UnitId::HvcEcu => hvc_ecu::PARAMS,
        UnitId::EngineEcu => engine_ecu::PARAMS,
        UnitId::Mg1Ecu => mg1_ecu::PARAMS,
        UnitId::Mg2Ecu => mg2_ecu::PARAMS,
    }
}

/// The ECMS build of the HVC (`hvc_ecu/src/bin/hvc_ecu_ecms.rs`).
pub const HVC_ECMS: &str = "hvc_ecu_ecms";

/// Alternate builds of this workspace's units that one process steps as
/// well: the unit and the binary's name (next to `launch`).
pub const IN_LAUNCH_BUILDS: &[(UnitId, &str)] = &[(UnitId::HvcEcu, HVC_ECMS)];

/// The in-launch build a unit's binary is: one of [`IN_LAUNCH_BUILDS`],
/// the very file next to this `launch` (another copy may be another build).
pub fn in_launch_build(u: UnitId, binary: &std::path::Path) -> Option<&'static str> {
    let real = std::fs::canonicalize(binary).ok()?;
    let dir = crate::supervise::default_binary(u).parent()?.to_path_buf();
    IN_LAUNCH_BUILDS
        .iter()
        .find(|(bu, name)| *bu == u && std::fs::canonicalize(dir.join(name)).is_ok_and(|p| p == real))
        .map(|(_, name)| *name)
}

/// The six units of a network, in one process.
#[derive(Debug)]
pub struct InProcessNetwork {
    pub plant: Plant,
    pub driver: Driver,
    pub hvc: HvcEcu,
    pub engine: EngineEcu,
    pub mg1: Mg1Ecu,
    pub mg2: Mg2Ecu,
    /// The controller frames of the last tick (all zero before tick 0).
    prev: BusFrames,
}

impl InProcessNetwork {
    /// Every unit with its default parameters.
    pub fn new(v: &Vehicle, cycle: Cycle, initial_soc_frac: f64) -> InProcessNetwork {
        InProcessNetwork {
            plant: Plant::new(v, initial_soc_frac),
            driver: Driver::new(driver::DriverParams::for_vehicle(v), cycle),
            hvc: HvcEcu::new(v),
            engine: EngineEcu::new(v),
            mg1: Mg1Ecu::new(v),
            mg2: Mg2Ecu::new(v),
            prev: BusFrames::default(),
        }
    }

    /// Every unit with the network's `[units.X.params]`; an `Err` names the
    /// unit and the parameter that is wrong.
    pub fn with_params(
        v: &Vehicle,
        cycle: Cycle,
        initial_soc_frac: f64,
        params: &BTreeMap<UnitId, toml::Table>,
    ) -> Result<InProcessNetwork, String> {
        InProcessNetwork::with_builds(v, cycle, initial_soc_frac, params, &BTreeMap::new())
    }

    /// As [`InProcessNetwork::with_params`], with some units of another
    /// build of [`IN_LAUNCH_BUILDS`] (by its binary's name).
    pub fn with_builds(
        v: &Vehicle,
        cycle: Cycle,
        initial_soc_frac: f64,
        params: &BTreeMap<UnitId, toml::Table>,
        builds: &BTreeMap<UnitId, &'static str>,
    ) -> Result<InProcessNetwork, String> {
        let empty = toml::Table::new();
        let p = |u: UnitId| params.get(&u).unwrap_or(&empty);
        let tuning: plant::PlantTuning = input::params(UnitId::Plant.name(), p(UnitId::Plant))?;
        let hvc = match builds.get(&UnitId::HvcEcu) {
            Some(&HVC_ECMS) => HvcEcu::ecms_from_params(v, p(UnitId::HvcEcu))?,
            Some(other) => return Err(format!("hvc_ecu: no build {other} in this process")),
            None => HvcEcu::from_params(v, p(UnitId::HvcEcu))?,
        };
        if let Some((u, b)) = builds.iter().find(|(u, _)| **u != UnitId::HvcEcu) {
            return Err(format!("{}: no build {b} in this process", u.name()));
        }
        Ok(InProcessNetwork {
            plant: Plant::tuned(v, initial_soc_frac, &tuning),
            driver: Driver::from_params(v, cycle, p(UnitId::Driver))?,
            hvc,
            engine: EngineEcu::from_params(v, p(UnitId::EngineEcu))?,
            mg1: Mg1Ecu::from_params(v, p(UnitId::Mg1Ecu))?,
            mg2: Mg2Ecu::from_params(v, p(UnitId::Mg2Ecu))?,
            prev: BusFrames::default(),
        })
    }

    /// Every controller's calibratable parameters, with their values now.
    pub fn characteristics(&self) -> Vec<Characteristic> {
        let mut v = Characteristic::of(&self.driver);
        v.extend(Characteristic::of(&self.hvc));
        v.extend(Characteristic::of(&self.engine));
        v.extend(Characteristic::of(&self.mg1));
        v.extend(Characteristic::of(&self.mg2));
        v
    }

    /// Applies calibration events to their units (as each unit's runner does
    /// before it steps their tick).
    pub fn calibrate(&mut self, events: &[CalEvent]) -> Result<(), String> {
        for e in events {
            let mut one = vec![*e];
            let k = e.tick;
            match UnitId::ALL.get(e.unit as usize) {
                Some(UnitId::Driver) => calibration::apply(&mut self.driver, &mut one, k)?,
                Some(UnitId::HvcEcu) => calibration::apply(&mut self.hvc, &mut one, k)?,
                Some(UnitId::EngineEcu) => calibration::apply(&mut self.engine, &mut one, k)?,
                Some(UnitId::Mg1Ecu) => calibration::apply(&mut self.mg1, &mut one, k)?,
                Some(UnitId::Mg2Ecu) => calibration::apply(&mut self.mg2, &mut one, k)?,
                _ => return Err(format!("a calibration of unit {}, which has no parameters", e.unit)),
            };
        }
        Ok(())
    }

    /// One tick: every controller's frame for tick `k`, then the plant's
    /// step to `k + 1`. Returns the frames of tick `k` (with `Sensors(k)`).
    #[inline]
    pub fn tick(&mut self) -> &BusFrames {
        let sensors = *self.plant.sensors();
        let inputs = self.prev.inputs(&sensors);
        let driver = self.driver.step(&inputs);
        let hvc = self.hvc.step(&inputs);
        let engine = self.engine.step(&inputs);
        let mg1 = self.mg1.step(&inputs);
        let mg2 = self.mg2.step(&inputs);
        self.prev = BusFrames { sensors, driver, hvc, engine, mg1, mg2 };
        let p = &self.prev;
        self.plant.step(&PlantInputs { hvc: &p.hvc, engine: &p.engine, mg1: &p.mg1, mg2: &p.mg2 });
        &self.prev
    }
}

/// Whether one process can run this: lockstep, no XCP, and every swapped
/// unit a build of [`IN_LAUNCH_BUILDS`].
pub fn check_in_process(spec: &RunSpec) -> Result<(), Failure> {
    if spec.realtime {
        return Err(Failure::Input(
            "a real-time run paces the units' processes at 1 kHz; run it as a network (without --in-process)".into(),
        ));
    }
    if spec.xcp.is_some() {
        return Err(Failure::Input(
            "XCP is served from the plant's process (where the simulator's measurement sits); run it as a network (without --in-process)".into(),
        ));
    }
    if let Some((u, b)) = spec.swapped().iter().find(|(u, b)| in_launch_build(*u, b).is_none()) {
        let known: Vec<String> = IN_LAUNCH_BUILDS.iter().map(|(u, b)| format!("{}={b}", u.name())).collect();
        return Err(Failure::Input(format!(
            "{} runs {}, another build: one process steps only this workspace's builds ({} and the units' own, next to launch); run it as a network (without --in-process)",
            u.name(),
            b.display(),
            known.join(", ")
        )));
    }
    Ok(())
}

/// Runs the network in one process and writes `summary.json` and
/// `record.mf4` (and `signals.csv`) to the output directory.
pub fn run_in_process(spec: &RunSpec, out: &Output) -> Result<Summary, Failure> {
    check_in_process(spec)?;
    let builds = spec.in_launch_builds();
    let mut net = spec.network(&builds).map_err(Failure::Input)?;
    let mut rec = RunRecord::start(&record_setup(spec, out), spec.cycle.clone(), net.plant.sensors())?;
    let bar = crate::progress::bar(spec.ticks, out.progress);
    let started = Instant::now();
    const REPORT_EVERY: u64 = 1 << 14;
    let table = CalTable::new(spec.characteristics.clone());
    let mut schedule = Schedule::new(spec.calibration_events().map_err(Failure::Input)?, None);
    let mut due = Vec::new();
    let stop = crate::stop_flag();
    let mut interrupted = false;
    for k in 0..spec.ticks {
        if !schedule.is_idle() {
            schedule.due(k, &mut due);
            net.calibrate(&due).map_err(Failure::Input)?;
            rec.calibrated(&due.iter().map(|e| table.entry(e)).collect::<Vec<_>>())?;
        }
        rec.observe(net.tick())?;
        if k % REPORT_EVERY == 0 {
            crate::progress::update(&bar, k, started);
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                interrupted = true;
                break;
            }
        }
    }
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let (closed, summary) = rec.close();
    closed?;
    if interrupted {
        // the record is closed, readable up to the tick it stopped at
        return Err(Failure::Interrupted);
    }
    let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "launch".into());
    // every unit is this workspace's build of it, stepped inside `launch`
    let processes = UnitId::ALL
        .iter()
        .map(|u| {
            let name = builds.get(u).copied().unwrap_or(u.name());
            let build = format!("{name} {} (in launch)", env!("CARGO_PKG_VERSION"));
            ProcessInfo::of(*u, std::process::id(), &exe, &build, INTERFACE_HASH)
        })
        .collect();
    let info = RunInfo {
        mode: "in_process".into(),
        wait: "none (one process)".into(),
        network: spec.network_path.display().to_string(),
        processes,
    };
    let summary = summary.finish(net.plant.sensors(), net.plant.audit(), &spec.vehicle, &info, wall);
    write_json(&out.dir, &summary)?;
    Ok(summary)
}

fn record_setup(spec: &RunSpec, out: &Output) -> RecordSetup {
    RecordSetup {
        dir: out.dir.clone(),
        vehicle_path: spec.vehicle_path.clone(),
        vehicle_name: spec.vehicle.name().to_string(),
        cycle_source: spec.cycle_source.clone(),
        initial_soc_frac: spec.initial_soc_frac,
        raster_ms: spec.raster_ms,
        ticks: spec.ticks,
        params: spec.units.iter().map(|(u, c)| (u.name().to_string(), c.params.clone())).collect(),
        mdf: spec.record,
        csv: spec.record_csv,
        network: spec.network_path.display().to_string(),
        how: "in one process".to_string(),
        characteristics: spec.characteristics.iter().map(|c| (c.full_name(), c.value)).collect(),
    }
}
