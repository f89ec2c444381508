//! The whole network in one process: the plant and the five controllers
//! stepped by the tick contract of `bus` (each controller sees `Sensors(k)`
//! and the other controllers' frames of `k - 1`), recorded as the plant's
//! process records a network. No transport: the same `step`s the unit
//! binaries call, in a loop, so its record is bit-identical to a network's.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use bus::calibration::{self, CalEvent, CalTable, CalibrationError, Characteristic, Schedule};
use bus::{BusFrames, Controller, INTERFACE_HASH, UnitId};
use driver::{Cycle, Driver};
use engine_ecu::EngineEcu;
use hvc_ecu::HvcEcu;
use input::ParamError;
use mg1_ecu::Mg1Ecu;
use mg2_ecu::Mg2Ecu;
use plant::{Plant, PlantInputs};
use record::Summary;
use record::run::{RecordSetup, RunRecord};
use record::summary::{ProcessInfo, RunInfo, write_json};
use vehicle::Vehicle;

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

/// An alternate build of one of this workspace's units that one process
/// steps as well as its own process does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Alternate {
    /// The HVC with ECMS energy management (the `hvc_ecu_ecms` binary).
    HvcEcms,
    /// The HVC that plays `launch optimize`'s schedule (`hvc_ecu_follow`).
    HvcFollow,
    /// The HVC with the minimum principle's energy management (`hvc_ecu_adaptive`).
    HvcAdaptive,
}

impl Alternate {
    pub const ALL: [Alternate; 3] = [Alternate::HvcEcms, Alternate::HvcFollow, Alternate::HvcAdaptive];

    /// The unit it is a build of.
    pub fn unit(self) -> UnitId {
        match self {
            Alternate::HvcEcms | Alternate::HvcFollow | Alternate::HvcAdaptive => UnitId::HvcEcu,
        }
    }

    /// Its binary's name (next to `launch`).
    pub fn binary(self) -> &'static str {
        match self {
            Alternate::HvcEcms => "hvc_ecu_ecms",
            Alternate::HvcFollow => "hvc_ecu_follow",
            Alternate::HvcAdaptive => "hvc_ecu_adaptive",
        }
    }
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

    /// Every unit with the network's `[units.X.params]`; the error names the
    /// unit and the parameter that is wrong.
    pub fn with_params(
        v: &Vehicle,
        cycle: Cycle,
        initial_soc_frac: f64,
        params: &BTreeMap<UnitId, toml::Table>,
    ) -> Result<InProcessNetwork, ParamError> {
        InProcessNetwork::with_builds(v, cycle, initial_soc_frac, params, &[])
    }

    /// As [`InProcessNetwork::with_params`], with some units of an
    /// [`Alternate`] build.
    pub fn with_builds(
        v: &Vehicle,
        cycle: Cycle,
        initial_soc_frac: f64,
        params: &BTreeMap<UnitId, toml::Table>,
        builds: &[Alternate],
    ) -> Result<InProcessNetwork, ParamError> {
        let empty = toml::Table::new();
        let p = |u: UnitId| params.get(&u).unwrap_or(&empty);
        let tuning: plant::PlantTuning = input::params(UnitId::Plant.name(), p(UnitId::Plant))?;
        let hvc = if builds.contains(&Alternate::HvcEcms) {
            HvcEcu::ecms_from_params(v, p(UnitId::HvcEcu))?
        } else if builds.contains(&Alternate::HvcAdaptive) {
            HvcEcu::adaptive_from_params(v, p(UnitId::HvcEcu))?
        } else if builds.contains(&Alternate::HvcFollow) {
            HvcEcu::follow_from_params(v, &cycle.name, p(UnitId::HvcEcu))?
        } else {
            HvcEcu::from_params(v, p(UnitId::HvcEcu))?
        };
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
    pub fn calibrate(&mut self, events: &[CalEvent]) -> Result<(), CalibrationError> {
        for e in events {
            let mut one = vec![*e];
            let k = e.tick;
            match UnitId::ALL.get(e.unit as usize) {
                Some(UnitId::Driver) => calibration::apply(&mut self.driver, &mut one, k)?,
                Some(UnitId::HvcEcu) => calibration::apply(&mut self.hvc, &mut one, k)?,
                Some(UnitId::EngineEcu) => calibration::apply(&mut self.engine, &mut one, k)?,
                Some(UnitId::Mg1Ecu) => calibration::apply(&mut self.mg1, &mut one, k)?,
                Some(UnitId::Mg2Ecu) => calibration::apply(&mut self.mg2, &mut one, k)?,
                _ => return Err(CalibrationError::NoUnit(format!("#{}", e.unit))),
            };
        }
        Ok(())
    }

    /// One tick: every controller's frame for tick `k`, then the plant's
    /// step to `k + 1`. Returns the frames of tick `k` (with `Sensors(k)`).
    #[inline]
    pub fn tick(&mut self) -> &BusFrames {
        self.tick_toward(None)
    }

    /// [`InProcessNetwork::tick`], the driver following `reference` (speed
    /// in m/s, acceleration in m/s^2) instead of its cycle where one is
    /// given (the whole-car FMU's target speed).
    #[inline]
    pub fn tick_toward(&mut self, reference: Option<(f64, f64)>) -> &BusFrames {
        let sensors = *self.plant.sensors();
        let inputs = self.prev.inputs(&sensors);
        let driver = match reference {
            None => self.driver.step(&inputs),
            Some((v_ref_mps, a_ref_mps2)) => self.driver.step_toward(&sensors, v_ref_mps, a_ref_mps2),
        };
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

/// Why a run in one process did not finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A calibration event a unit refused.
    #[error("{0}")]
    Calibration(#[from] CalibrationError),
    /// Recording or writing the summary failed.
    #[error("{0:#}")]
    Record(#[from] anyhow::Error),
    /// The stop flag was raised (SIGINT, SIGTERM); the record is closed, readable up to the tick it stopped at.
    #[error("interrupted")]
    Interrupted,
}

/// A run in one process: the network built, what it records and where,
/// its calibration events, and who watches its progress.
#[derive(Debug)]
pub struct Run<'a> {
    pub net: InProcessNetwork,
    /// The alternate builds it steps (for the summary's process list).
    pub builds: &'a [Alternate],
    pub ticks: u64,
    pub setup: RecordSetup,
    pub cycle: Cycle,
    pub vehicle: &'a Vehicle,
    /// The network file, for the summary.
    pub network: String,
    /// The run's characteristics, and the events at their ticks.
    pub table: CalTable,
    pub calibration: Vec<CalEvent>,
    /// Checked every [`Run::REPORT_EVERY`] ticks: raised, the run stops.
    pub stop: &'a AtomicBool,
}

impl Run<'_> {
    /// How often the progress is reported and the stop flag read.
    pub const REPORT_EVERY: u64 = 1 << 14;

    /// Runs it, calling `progress(k)` now and then, and writes
    /// `summary.json` and the record into the setup's directory.
    pub fn go(self, mut progress: impl FnMut(u64)) -> Result<Summary, RunError> {
        let Run { mut net, builds, ticks, setup, cycle, vehicle, network, table, calibration, stop } = self;
        let mut rec = RunRecord::start(&setup, cycle, net.plant.sensors())?;
        let started = Instant::now();
        let mut schedule = Schedule::new(calibration, None);
        let mut due = Vec::new();
        let mut interrupted = false;
        for k in 0..ticks {
            if !schedule.is_idle() {
                schedule.due(k, &mut due);
                net.calibrate(&due)?;
                rec.calibrated(&record::run::entries(&table, &due))?;
            }
            rec.observe(net.tick())?;
            if k % Run::REPORT_EVERY == 0 {
                progress(k);
                if stop.load(Ordering::Relaxed) {
                    interrupted = true;
                    break;
                }
            }
        }
        let wall = started.elapsed().as_secs_f64();
        let (closed, summary) = rec.close();
        closed?;
        if interrupted {
            return Err(RunError::Interrupted);
        }
        let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "launch".into());
        // every unit is this workspace's build of it, stepped inside `launch`
        let processes = UnitId::ALL
            .iter()
            .map(|u| {
                let name = builds.iter().find(|b| b.unit() == *u).map(|b| b.binary()).unwrap_or(u.name());
                let build = format!("{name} {} (in launch)", env!("CARGO_PKG_VERSION"));
                ProcessInfo::of(*u, std::process::id(), &exe, &build, INTERFACE_HASH)
            })
            .collect();
        let info = RunInfo { mode: "in_process".into(), wait: "none (one process)".into(), network, processes };
        let summary = summary.finish(net.plant.sensors(), net.plant.audit(), vehicle, &info, wall);
        write_json(&setup.dir, &summary)?;
        Ok(summary)
    }
}
