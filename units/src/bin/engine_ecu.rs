//! The `engine_ecu` unit: the engine controller, as its own process in a network.
//! `engine_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(engine_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(engine_ecu::EngineEcu::from_params(&v, &run.params(bus::UnitId::EngineEcu))?)
    })
}
