//! `launch fmu export`: the plant, or the whole car, as an FMU.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fmu_export::{Export, Fmi, Kind};
use rig::Failure;

use crate::cli::FmuExportArgs;

/// The FMU's binary as cargo names it.
const LIBRARY: &str = "libfmu_abi.so";

pub fn export(a: FmuExportArgs) -> Result<ExitCode, Failure> {
    let vehicle = vehicle_path(&a.vehicle)?;
    if a.out.extension().is_none_or(|e| e != "fmu") {
        return Err(Failure::Input(format!("--out {}: an FMU's file name ends in .fmu", a.out.display())));
    }
    let binary = match a.binary {
        Some(b) if b.is_file() => b,
        Some(b) => return Err(Failure::Input(format!("--binary {}: no such file", b.display()))),
        None => build_binary()?,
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
    let workspace = rig::builds::launch_dir().parent().and_then(Path::parent).map(Path::to_path_buf);
    let candidates = [Some(PathBuf::from("vehicles").join(&name)), workspace.map(|w| w.join("vehicles").join(&name))];
    candidates.into_iter().flatten().find(|p| p.is_file()).ok_or_else(|| {
        Failure::Input(format!(
            "--vehicle {}: no such file, nor vehicles/{name} (give a vehicle file's path, or prius-2010 or seed-2013)",
            v.display()
        ))
    })
}

/// The FMU's binary, built by cargo in the workspace this `launch` was built in (into its own target directory, a
/// no-op when it is fresh); without that workspace, the one next to `launch`.
fn build_binary() -> Result<PathBuf, Failure> {
    let dir = rig::builds::launch_dir();
    let lib = dir.join(LIBRARY);
    let target = dir.parent().map(Path::to_path_buf);
    let workspace = target.as_deref().and_then(Path::parent).filter(|w| w.join("fmu_abi/Cargo.toml").is_file());
    let profile = dir.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let (Some(workspace), Some(target), "release" | "debug") = (workspace, target.as_ref(), profile) else {
        return if lib.is_file() {
            Ok(lib)
        } else {
            Err(Failure::Input(format!(
                "no FMU binary: {} is missing and this launch is not in its workspace; build it with `cargo build \
                 --release -p fmu_abi` and give it with --binary",
                lib.display()
            )))
        };
    };
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = std::process::Command::new(&cargo);
    cmd.current_dir(workspace).args(["build", "-p", "fmu_abi"]).env("CARGO_TARGET_DIR", target);
    if profile == "release" {
        cmd.arg("--release");
    }
    eprintln!(
        "launch: building the FMU's binary (cargo build{} -p fmu_abi)",
        if profile == "release" { " --release" } else { "" }
    );
    let status = cmd.status().map_err(|e| {
        Failure::runtime(format!(
            "running {}: {e} (or build fmu_abi yourself and give --binary)",
            cargo.to_string_lossy()
        ))
    })?;
    if !status.success() || !lib.is_file() {
        return Err(Failure::runtime(format!(
            "building the FMU's binary failed ({status}); see cargo's messages above"
        )));
    }
    Ok(lib)
}
