//! The `driver` unit: the driver (PI + feed-forward over the run's drive cycle), as its own process in a network.
//! `driver --run RUN.toml`; exit statuses in `transport::unit`.

use std::process::ExitCode;

fn main() -> ExitCode {
    units::controller_main(driver::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        let cycle = driver::Cycle::by_name_or_path(&run.cycle)?;
        Ok(driver::Driver::from_params(&v, cycle, &run.params(bus::UnitId::Driver))?)
    })
}
