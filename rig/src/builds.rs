//! Where a unit's build lives, in one place: the workspace's build of each
//! unit next to this `launch`, a binary a network file or `--swap` names,
//! the alternate builds one process can step as well (`hvc_ecu_ecms`), and
//! the remote gateway's stand-in. A run, a replay, a sweep and the
//! in-process engine all ask here.

use std::path::{Path, PathBuf};

use bus::UnitId;
use inprocess::Alternate;

use crate::failure::Failure;

/// What a launch built without the remote gateway says when asked for a remote unit.
pub const NO_REMOTE: &str = "this build has no remote units (zenoh): build them with `cargo build --release -p remote` (or `cargo build --release --workspace`), which puts `remote_unit` and `remote_agent` next to `launch`";

/// The directory of this executable, where the workspace's builds are.
pub fn launch_dir() -> PathBuf {
    std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)).unwrap_or_else(|| PathBuf::from("."))
}

/// The workspace's build of a unit: next to this executable.
pub fn default_binary(unit: UnitId) -> PathBuf {
    launch_dir().join(unit.name())
}

/// An alternate build's binary: next to this executable.
pub fn alternate_binary(a: Alternate) -> PathBuf {
    launch_dir().join(a.binary())
}

/// Checks that a unit's binary exists and is executable.
pub fn check_binary(unit: UnitId, path: &Path, default: bool) -> Result<(), Failure> {
    use std::os::unix::fs::PermissionsExt;
    let hint = if default {
        "; build the workspace first (`cargo build --release`), or name a binary in the network file's [units.UNIT] binary"
            .replace("UNIT", unit.name())
    } else {
        String::new()
    };
    match std::fs::metadata(path) {
        Err(_) => Err(Failure::Input(format!("{}: binary {} not found{hint}", unit.name(), path.display()))),
        Ok(m) if !m.is_file() => Err(Failure::Input(format!("{}: {} is not a file", unit.name(), path.display()))),
        Ok(m) if m.permissions().mode() & 0o111 == 0 => {
            Err(Failure::Input(format!("{}: {} is not executable (chmod +x it)", unit.name(), path.display())))
        }
        Ok(_) => Ok(()),
    }
}

/// The alternate build a unit's binary is, if it is the very file next to
/// this `launch` (another copy may be another build).
pub fn in_launch_build(u: UnitId, binary: &Path) -> Option<Alternate> {
    let real = std::fs::canonicalize(binary).ok()?;
    Alternate::ALL
        .into_iter()
        .find(|a| a.unit() == u && std::fs::canonicalize(alternate_binary(*a)).is_ok_and(|p| p == real))
}

/// `UNIT=BINARY` of every alternate build, for messages.
pub fn alternates_text() -> String {
    Alternate::ALL.iter().map(|a| format!("{}={}", a.unit().name(), a.binary())).collect::<Vec<_>>().join(", ")
}

/// The remote gateway's stand-in for a unit on another host (`remote_unit`,
/// next to this `launch`); the error says how to build it.
pub fn remote_unit_binary() -> Result<PathBuf, Failure> {
    let p = launch_dir().join("remote_unit");
    if p.is_file() { Ok(p) } else { Err(Failure::Input(NO_REMOTE.into())) }
}

/// The remote gateway's agent (`remote_agent`, next to this `launch`).
pub fn remote_agent_binary() -> Result<PathBuf, Failure> {
    let p = launch_dir().join("remote_agent");
    if p.is_file() { Ok(p) } else { Err(Failure::Input(NO_REMOTE.into())) }
}

/// The unit host (`unit_host`, next to this `launch`): the binary every
/// FMU and C-library unit runs in.
pub fn unit_host_binary() -> PathBuf {
    launch_dir().join("unit_host")
}

/// The workspace this `launch` was built in, if it is one: target/<profile>/launch -> the workspace (not
/// canonicalized: a venv's python is a symlink its path makes a venv).
pub fn workspace_dir() -> Option<PathBuf> {
    launch_dir().parent().and_then(Path::parent).map(Path::to_path_buf)
}

/// The FMU's binary, built by cargo in the workspace this `launch` was built in (into its own target directory, a
/// no-op when it is fresh); without that workspace, the one next to `launch`.
pub fn fmu_binary() -> Result<PathBuf, Failure> {
    let dir = launch_dir();
    let lib = dir.join("libfmu_abi.so");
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

/// The interpreter a Python unit runs in unless the network file names one:
/// the project's venv (`.venv/bin/python` of the workspace this `launch`
/// was built in, which `scripts/test` makes), else `python3` on the PATH.
pub fn default_python() -> Option<PathBuf> {
    if let Some(venv) = workspace_dir().map(|w| w.join(".venv/bin/python"))
        && venv.is_file()
    {
        return Some(venv);
    }
    std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|d| d.join("python3"))
        .find(|p| p.is_file())
}
