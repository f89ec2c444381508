//! `launch a2l`.

use std::process::ExitCode;

use crate::cli::A2lArgs;
use rig::Failure;
use rig::spec::{Overrides, RunSpec, a2l_name};

/// Writes the network's A2L and says what it holds.
pub fn a2l(a: A2lArgs) -> Result<ExitCode, Failure> {
    let o =
        Overrides { vehicle: a.vehicle.clone(), xcp: a.xcp.clone(), xcp_address_only: true, ..Overrides::default() };
    let spec = RunSpec::resolve(&a.network, &o)?;
    let address = match &spec.xcp {
        Some(x) => x.address.clone(),
        None => format!("127.0.0.1:{}", xcp::DEFAULT_PORT),
    };
    let addr = xcp::parse_address(&address).map_err(Failure::input)?;
    let name = a2l_name(&a.network);
    let description = format!("{} with {}", a.network.display(), spec.vehicle.name());
    let file = xcp::a2l::a2l(&name, &description, &spec.characteristics, &addr.ip().to_string(), addr.port())
        .map_err(Failure::runtime)?;
    let out = a.out.unwrap_or_else(|| std::path::PathBuf::from(format!("{name}.a2l")));
    file.write(&out, Some(&format!("written by launch {} for {}", env!("CARGO_PKG_VERSION"), a.network.display())))
        .map_err(|e| Failure::Input(format!("writing {}: {e}", out.display())))?;
    let m = &file.project.module;
    let (meas, chars) = m.iter().next().map(|m| (m.measurement.len(), m.characteristic.len())).unwrap_or((0, 0));
    println!(
        "{}: {meas} measurements, {chars} characteristics, XCP on UDP and TCP at {addr} (GET_ID `{name}`)",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
