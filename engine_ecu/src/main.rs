//! The `engine_ecu` unit: the engine ECU, as its own process in a network.
//! `engine_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    transport::unit::controller_main(concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION")), |run| {
        let v = vehicle::Vehicle::load(&run.vehicle).map_err(|e| e.to_string())?;
        engine_ecu::EngineEcu::from_params(&v, &run.params(bus::UnitId::EngineEcu))
    })
}
