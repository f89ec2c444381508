//! `launch fmu export`: the plant, or the whole car, as an FMU.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fmu_export::{Export, Fmi, Kind};
use rig::Failure;

use crate::cli::FmuExportArgs;

pub fn export(a: FmuExportArgs) -> Result<ExitCode, Failure> {
    let vehicle = vehicle_path(&a.vehicle)?;
    if a.out.extension().is_none_or(|e| e != "fmu") {
        return Err(Failure::Input(format!("--out {}: an FMU's file name ends in .fmu", a.out.display())));
    }
    let binary = match a.binary {
        Some(b) if b.is_file() => b,
        Some(b) => return Err(Failure::Input(format!("--binary {}: no such file", b.display()))),
        None => rig::builds::fmu_binary()?,
    };
    let kind = if a.whole_car { Kind::WholeCar } else { Kind::Plant };
    let fmi = if a.fmi == 3 { Fmi::V3 } else { Fmi::V2 };
    let e = Export {
        kind,
        fmi,
        vehicle,
        binary,
        out: a.out.clone(),
        tool: format!("hev-soft-ecu launch {}", env!("CARGO_PKG_VERSION")),
    };
    let done = fmu_export::export(&e).map_err(Failure::Input)?;
    println!(
        "wrote {} (FMI {} co-simulation, {}, model identifier {}): {} inputs, {} outputs, {} parameters; {:.1} MB; guid {}",
        a.out.display(),
        fmi.version(),
        if a.whole_car { "the whole car" } else { "the plant" },
        done.model_identifier,
        done.inputs,
        done.outputs,
        done.parameters,
        done.bytes as f64 / 1e6,
        done.guid,
    );
    Ok(ExitCode::SUCCESS)
}

/// A vehicle file's path: as given, or `vehicles/NAME.toml` (here, then in the workspace of this `launch`).
fn vehicle_path(v: &Path) -> Result<PathBuf, Failure> {
    if v.is_file() {
        return Ok(v.to_path_buf());
    }
    let name = format!("{}.toml", v.display());
    let workspace = rig::builds::workspace_dir();
    let candidates = [Some(PathBuf::from("vehicles").join(&name)), workspace.map(|w| w.join("vehicles").join(&name))];
    candidates.into_iter().flatten().find(|p| p.is_file()).ok_or_else(|| {
        Failure::Input(format!(
            "--vehicle {}: no such file, nor vehicles/{name} (give a vehicle file's path, or prius-2010 or seed-2013)",
            v.display()
        ))
    })
}
