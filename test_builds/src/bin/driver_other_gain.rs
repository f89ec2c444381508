//! The driver built with a 5 % higher speed gain (`driver/alt-gain`): a
//! build that differs, for the tests of swap, compare and replay. Tests only.

use std::process::ExitCode;

fn main() -> ExitCode {
    unit_main::controller_main(driver::BUILD, |run| {
        let v = vehicle::Vehicle::load(&run.vehicle)?;
        let cycle = driver::Cycle::by_name_or_path(&run.cycle)?;
        Ok(driver::Driver::from_params(&v, cycle, &run.params(bus::UnitId::Driver))?)
    })
}
