//! The `mg1_ecu` unit: the MG1 controller, as its own process in a network.
//! `mg1_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(mg1_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(mg1_ecu::Mg1Ecu::from_params(&v, &run.params(bus::UnitId::Mg1Ecu))?)
    })
}
