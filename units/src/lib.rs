//! The five controllers' `main`s (and the ECMS build's), each a whole
//! unit's process: [`unit_main::controller_main`] with the controller built
//! from the run file. They live here rather than in each binary so that the
//! network code they share (the transport, iceoryx2's services, every
//! frame's ports) is compiled once for all of them, not once per binary;
//! each `src/bin/` file is one call. The plant's `main` is its binary's.

pub mod host;

use std::process::ExitCode;

use bus::UnitId;
use unit_main::controller_main;

/// The `driver` unit: PI + feed-forward over the run's drive cycle.
pub fn driver() -> ExitCode {
    controller_main(driver::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        let cycle = driver::Cycle::by_name_or_path(&run.cycle)?;
        Ok(driver::Driver::from_params(&v, cycle, &run.params(UnitId::Driver))?)
    })
}

/// The `hvc_ecu` unit: the hybrid vehicle controller, rule-based.
pub fn hvc_ecu() -> ExitCode {
    controller_main(hvc_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(hvc_ecu::HvcEcu::from_params(&v, &run.params(UnitId::HvcEcu))?)
    })
}

/// `hvc_ecu_ecms`: the hybrid vehicle controller with ECMS energy
/// management, an alternate build of the `hvc_ecu` unit (the same frames,
/// the same interface).
pub fn hvc_ecu_ecms() -> ExitCode {
    controller_main(hvc_ecu::ECMS_BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(hvc_ecu::HvcEcu::ecms_from_params(&v, &run.params(UnitId::HvcEcu))?)
    })
}

/// `hvc_ecu_follow`: the hybrid vehicle controller that plays `launch
/// optimize`'s schedule of the run's cycle, an alternate build of the
/// `hvc_ecu` unit.
pub fn hvc_ecu_follow() -> ExitCode {
    controller_main(hvc_ecu::FOLLOW_BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        let cycle = driver::Cycle::by_name_or_path(&run.cycle)?;
        Ok(hvc_ecu::HvcEcu::follow_from_params(&v, &cycle.name, &run.params(UnitId::HvcEcu))?)
    })
}

/// `hvc_ecu_adaptive`: the hybrid vehicle controller with the minimum
/// principle's energy management, its co-state adapted from the SOC
/// (`hvc_ecu::pmp`), an alternate build of the `hvc_ecu` unit.
pub fn hvc_ecu_adaptive() -> ExitCode {
    controller_main(hvc_ecu::ADAPTIVE_BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(hvc_ecu::HvcEcu::adaptive_from_params(&v, &run.params(UnitId::HvcEcu))?)
    })
}

/// The `engine_ecu` unit: the engine controller.
pub fn engine_ecu() -> ExitCode {
    controller_main(engine_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(engine_ecu::EngineEcu::from_params(&v, &run.params(UnitId::EngineEcu))?)
    })
}

/// The `mg1_ecu` unit: the MG1 controller.
pub fn mg1_ecu() -> ExitCode {
    controller_main(mg1_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(mg1_ecu::Mg1Ecu::from_params(&v, &run.params(UnitId::Mg1Ecu))?)
    })
}

/// The `mg2_ecu` unit: the MG2 controller.
pub fn mg2_ecu() -> ExitCode {
    controller_main(mg2_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(mg2_ecu::Mg2Ecu::from_params(&v, &run.params(UnitId::Mg2Ecu))?)
    })
}
