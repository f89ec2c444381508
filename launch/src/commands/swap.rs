//! `launch swap RUN UNIT=BINARY`.

use std::process::ExitCode;
use std::time::Duration;

use crate::cli::SwapArgs;
use rig::Failure;

/// Asks a running real-time session's launcher to swap a unit, printing its answers.
pub fn swap(a: SwapArgs) -> Result<ExitCode, Failure> {
    let (unit, binary) = &a.swap;
    let timeout = Duration::from_secs_f64(a.timeout);
    let done = rig::supervise::request_swap(&a.run, *unit, binary, timeout, |m| println!("  {m}"))?;
    println!("  {done}");
    Ok(ExitCode::SUCCESS)
}
