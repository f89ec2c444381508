//! The `hvc_ecu` unit: the hybrid vehicle controller, as its own process in a network.
//! `hvc_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(hvc_ecu::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(hvc_ecu::HvcEcu::from_params(&v, &run.params(bus::UnitId::HvcEcu))?)
    })
}
