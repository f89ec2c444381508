//! The `mg2_ecu` unit: the MG2 controller, as its own process in a network.
//! `mg2_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(mg2_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(mg2_ecu::Mg2Ecu::from_params(&v, &run.params(bus::UnitId::Mg2Ecu))?)
    })
}
