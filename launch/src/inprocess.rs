//! The whole network in one process: the plant and the five controllers
//! stepped by the tick contract of `bus` (each controller sees `Sensors(k)`
//! and the other controllers' frames of `k - 1`).

use std::collections::BTreeMap;

use bus::{BusFrames, Controller, UnitId};
use driver::{Cycle, Driver};
use engine_ecu::EngineEcu;
use hvc_ecu::HvcEcu;
use mg1_ecu::Mg1Ecu;
use mg2_ecu::Mg2Ecu;
use plant::{Plant, PlantInputs};
use vehicle::Vehicle;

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
        let empty = toml::Table::new();
        let p = |u: UnitId| params.get(&u).unwrap_or(&empty);
        let _: plant::PlantTuning = input::params(UnitId::Plant.name(), p(UnitId::Plant))?;
        Ok(InProcessNetwork {
            plant: Plant::new(v, initial_soc_frac),
            driver: Driver::from_params(v, cycle, p(UnitId::Driver))?,
            hvc: HvcEcu::from_params(v, p(UnitId::HvcEcu))?,
            engine: EngineEcu::from_params(v, p(UnitId::EngineEcu))?,
            mg1: Mg1Ecu::from_params(v, p(UnitId::Mg1Ecu))?,
            mg2: Mg2Ecu::from_params(v, p(UnitId::Mg2Ecu))?,
            prev: BusFrames::default(),
        })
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
