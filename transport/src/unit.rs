//! What every unit binary does: read its command line (`--run FILE`), end
//! itself when the launcher is gone, load the run file, build its controller,
//! run it in the network, and map the outcome to an exit status:
//!
//! | status | meaning |
//! |---|---|
//! | 0 | the run ended normally |
//! | 1 | failure while running (protocol error, stall, IO) |
//! | 2 | bad input: command line, run file, vehicle, parameters |
//! | 3 | refused: built with another interface than the network's |
//! | 143 | stopped by a termination request (SIGTERM/SIGINT) |

use std::path::PathBuf;
use std::process::ExitCode;

use bus::{Announce, Controller, UnitId};
use iceoryx2::prelude::ipc;

use crate::run::RunFile;
use crate::{NetError, NetSettings, run_controller};

pub const EXIT_RUNTIME: u8 = 1;
pub const EXIT_INPUT: u8 = 2;
pub const EXIT_REFUSED: u8 = 3;
pub const EXIT_TERMINATED: u8 = 143;

/// Set to `1` by the launcher when it starts a unit during a run (a restart
/// after the unit was lost, or a swap): such a process speaks only once the
/// launcher's roster names it, and the one-shot faults (`kill_at_tick`,
/// `freeze_at_tick`) are the first process's, so it does not inject them.
pub const RESTART_ENV: &str = "HEV_UNIT_RESTART";

/// The exit status for a network error.
pub fn exit_code(e: &NetError) -> u8 {
    match e {
        NetError::IncompatibleTypes { .. } | NetError::Refused(_) => EXIT_REFUSED,
        NetError::Terminated => EXIT_TERMINATED,
        _ => EXIT_RUNTIME,
    }
}

/// Parses `--run FILE` (and `--help`, `--version`). `Err` holds the exit.
pub fn run_file_arg(unit: UnitId, build: &str) -> Result<PathBuf, ExitCode> {
    let usage = format!(
        "usage: {} --run RUN.toml\n\nRuns the {} unit of a network, as `launch run` starts it; RUN.toml is the run file the launcher writes into the run's output directory.",
        unit.name(),
        unit.name()
    );
    let mut args = std::env::args().skip(1);
    let mut run = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--help" | "-h" => {
                println!("{usage}");
                return Err(ExitCode::SUCCESS);
            }
            "--version" | "-V" => {
                println!("{build}");
                return Err(ExitCode::SUCCESS);
            }
            "--run" => match args.next() {
                Some(p) => run = Some(PathBuf::from(p)),
                None => {
                    eprintln!("{}: --run needs a file\n{usage}", unit.name());
                    return Err(ExitCode::from(EXIT_INPUT));
                }
            },
            other => {
                eprintln!("{}: unknown argument `{other}`\n{usage}", unit.name());
                return Err(ExitCode::from(EXIT_INPUT));
            }
        }
    }
    run.ok_or_else(|| {
        eprintln!("{}: --run RUN.toml is required\n{usage}", unit.name());
        ExitCode::from(EXIT_INPUT)
    })
}

/// Asks the kernel to send SIGTERM when the launcher dies, and exits at once
/// if it is already gone.
pub fn die_with_parent(launcher_pid: Option<u32>) {
    #[cfg(target_os = "linux")]
    if let Some(pid) = launcher_pid {
        let _ = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM);
        if nix::unistd::getppid().as_raw() as u32 != pid {
            tracing::warn!("launcher (pid {pid}) is gone; not starting");
            std::process::exit(EXIT_TERMINATED as i32);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = launcher_pid;
}

/// Reads the command line and the run file, and ends the process with
/// status 2 on bad input.
pub fn load_run(unit: UnitId, build: &str) -> Result<RunFile, ExitCode> {
    let path = run_file_arg(unit, build)?;
    load_run_from(unit, &path)
}

/// Reads a run file (status 2 on bad input) and ties this process's life to
/// the launcher's.
pub fn load_run_from(unit: UnitId, path: &std::path::Path) -> Result<RunFile, ExitCode> {
    crate::log::init(unit.name());
    let run = RunFile::load(path).map_err(|e| {
        tracing::error!("{e}");
        ExitCode::from(EXIT_INPUT)
    })?;
    die_with_parent(run.launcher_pid);
    if let Err(e) = crate::clock::pin(&run.cpus(unit)) {
        tracing::error!("{e}");
        return Err(ExitCode::from(EXIT_INPUT));
    }
    if run.realtime
        && let Some(p) = run.rt_priority
        && let Err(e) = crate::clock::set_fifo_priority(p)
    {
        // where the OS does not allow it, the run goes on and says so
        tracing::warn!("{e}");
    }
    Ok(run)
}

/// Writes a unit's latency probe to `<out_dir>/latency/<unit>.json`.
pub fn write_probe<T: serde::Serialize>(run: &RunFile, unit: UnitId, probe: &T) -> Result<(), String> {
    let dir = run.out_dir.join("latency");
    std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let path = dir.join(format!("{}.json", unit.name()));
    let json = serde_json::to_string(probe).map_err(|e| e.to_string())?;
    std::fs::write(&path, json).map_err(|e| format!("writing {}: {e}", path.display()))
}

/// This process's announcement.
pub fn identity(unit: UnitId, build: &str) -> Announce {
    let binary = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| unit.name().to_string());
    Announce::new(unit, std::process::id(), &binary, build)
}

/// The whole `main` of a controller binary: `make` builds the controller
/// from the run file (an `Err` is bad input, exit 2).
pub fn controller_main<C: Controller>(build: &str, make: impl FnOnce(&RunFile) -> Result<C, String>) -> ExitCode {
    let unit = C::UNIT;
    let run = match load_run(unit, build) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let mut ctl = match make(&run) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(EXIT_INPUT);
        }
    };
    let mut net = NetSettings::for_unit(&run, unit);
    if std::env::var(RESTART_ENV).is_ok_and(|v| v == "1") {
        // one-shot faults are the first process's
        net.fault.kill_at_tick = None;
        net.fault.freeze_at_tick = None;
        net.wait_to_be_named = true;
    }
    match run_controller::<ipc::Service, C>(&mut ctl, &net, &identity(unit, build)) {
        Ok(end) => match end.probe.map(|p| write_probe(&run, unit, &p)) {
            Some(Err(e)) => {
                tracing::error!("{e}");
                ExitCode::from(EXIT_RUNTIME)
            }
            _ => ExitCode::SUCCESS,
        },
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// Checks a unit binary's command line the way every unit's own test does:
/// help, missing or bad arguments, a missing or malformed run file, and bad
/// parameters all give their exit status and a one-line reason.
pub fn check_binary_cli(binary: &std::path::Path, unit: UnitId) -> Result<(), String> {
    use std::process::Command;
    let run = |args: &[&str]| -> Result<(Option<i32>, String), String> {
        let o = Command::new(binary).args(args).output().map_err(|e| format!("running {}: {e}", binary.display()))?;
        Ok((o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout)))
    };
    let expect = |args: &[&str], code: i32, want: &str| -> Result<(), String> {
        let (c, text) = run(args)?;
        if c != Some(code) || !text.contains(want) || text.contains("panicked") {
            return Err(format!("{} {args:?}: expected status {code} and {want:?}, got {c:?}: {text}", unit.name()));
        }
        Ok(())
    };
    expect(&["--help"], 0, "--run RUN.toml")?;
    expect(&[], EXIT_INPUT as i32, "--run RUN.toml is required")?;
    expect(&["--bogus"], EXIT_INPUT as i32, "unknown argument `--bogus`")?;
    expect(&["--run"], EXIT_INPUT as i32, "--run needs a file")?;
    expect(&["--run", "/no/such/run.toml"], EXIT_INPUT as i32, "/no/such/run.toml")?;
    let stem = binary.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| unit.name().into());
    let dir = std::env::temp_dir().join(format!("unit-cli-{stem}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "this is = not [a run file").map_err(|e| e.to_string())?;
    expect(&["--run", bad.to_str().unwrap_or("")], EXIT_INPUT as i32, "bad.toml")?;
    // a run file whose parameters for this unit are wrong
    let vehicle = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml");
    let mut params = toml::Table::new();
    params.insert("no_such_param".into(), toml::Value::Integer(1));
    let prefix = format!("hevcli_{}_", std::process::id());
    let mut rf = RunFile::new(&prefix, &dir, &vehicle, "udds", 0.65, 10, &dir).with_unit(unit, binary, params);
    (rf.launcher_pid, rf.network, rf.stall_timeout_s, rf.announce_timeout_s) = (None, "test".into(), 1.0, 1.0);
    let path = dir.join("run.toml");
    rf.save(&path).map_err(|e| e.to_string())?;
    expect(&["--run", path.to_str().unwrap_or("")], EXIT_INPUT as i32, "no_such_param")?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
