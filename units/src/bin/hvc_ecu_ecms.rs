//! `hvc_ecu_ecms`: the hybrid vehicle controller with ECMS energy management
//! (`hvc_ecu::ecms`), an alternate build of the `hvc_ecu` unit: the same
//! statechart shell, the same frames, the same interface. Swap it in with
//! `launch run NETWORK --swap hvc_ecu=target/release/hvc_ecu_ecms`.
//! `hvc_ecu_ecms --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(hvc_ecu::ECMS_BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        Ok(hvc_ecu::HvcEcu::ecms_from_params(&v, &run.params(bus::UnitId::HvcEcu))?)
    })
}
