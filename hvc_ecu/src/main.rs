//! The `hvc_ecu` unit: the hybrid vehicle controller, as its own process in a network.
//! `hvc_ecu --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    transport::unit::controller_main(concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION")), |run| {
        let v = vehicle::Vehicle::load(&run.vehicle).map_err(|e| e.to_string())?;
        hvc_ecu::HvcEcu::from_params(&v, &run.params(bus::UnitId::HvcEcu))
    })
}
