//! `mg2_ecu` built with another frame layout (`bus/alt-interface`: its
//! `Mg2Cmd` has two more fields), so that a network's refusal of a unit of
//! another interface is tested against a real build. Tests only.

use std::process::ExitCode;

fn main() -> ExitCode {
    unit_main::controller_main(mg2_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(mg2_ecu::Mg2Ecu::from_params(&v, &run.params(bus::UnitId::Mg2Ecu))?)
    })
}
