//! What every unit binary does (the binaries are the `units` crate's, and
//! the test-only builds'):
//! read its command line (`--run FILE`), end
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

use transport::run::RunFile;
use transport::{NetError, NetSettings, run_controller};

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
    transport::log::init(unit.name());
    let run = RunFile::load(path).map_err(|e| {
        tracing::error!("{e}");
        ExitCode::from(EXIT_INPUT)
    })?;
    die_with_parent(run.launcher_pid);
    if let Err(e) = transport::clock::pin(&run.cpus(unit)) {
        tracing::error!("{e}");
        return Err(ExitCode::from(EXIT_INPUT));
    }
    if run.realtime
        && let Some(p) = run.rt_priority
        && let Err(e) = transport::clock::set_fifo_priority(transport::clock::priority_of(unit, p))
    {
        // where the OS does not allow it, the run goes on and says so
        tracing::warn!("{e}");
    }
    Ok(run)
}

/// A unit's input that cannot be used (status 2): its vehicle, its cycle,
/// its parameters.
#[derive(Debug, thiserror::Error)]
pub enum BadInput {
    #[error("{0}")]
    File(#[from] input::InputError),
    #[error("{0}")]
    Params(#[from] input::ParamError),
}

/// Why a probe's timestamps could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{what} {}: {source}", path.display())]
pub struct WriteError {
    what: &'static str,
    path: std::path::PathBuf,
    source: std::io::Error,
}

/// Writes a unit's latency probe to `<out_dir>/latency/<unit>.json`.
pub fn write_probe<T: serde::Serialize>(run: &RunFile, unit: UnitId, probe: &T) -> Result<(), WriteError> {
    let dir = run.out_dir.join("latency");
    let path = dir.join(format!("{}.json", unit.name()));
    let err = |what, path: &std::path::Path, source| WriteError { what, path: path.to_path_buf(), source };
    std::fs::create_dir_all(&dir).map_err(|e| err("creating", &dir, e))?;
    let json = serde_json::to_string(probe).map_err(|e| err("encoding", &path, std::io::Error::other(e)))?;
    std::fs::write(&path, json).map_err(|e| err("writing", &path, e))
}

/// This process's announcement.
pub fn identity(unit: UnitId, build: &str) -> Announce {
    let binary = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| unit.name().to_string());
    Announce::new(unit, std::process::id(), &binary, build)
}

/// The whole `main` of a controller binary: `make` builds the controller
/// from the run file (an error is bad input, exit 2).
pub fn controller_main<C: Controller>(build: &str, make: impl FnOnce(&RunFile) -> Result<C, BadInput>) -> ExitCode {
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
    run_unit(&run, &mut ctl, &identity(unit, build))
}

/// Runs a controller built from `run` in the network, as `identity`, and
/// maps the outcome to the exit status.
pub fn run_unit<C: Controller>(run: &RunFile, ctl: &mut C, identity: &Announce) -> ExitCode {
    let unit = C::UNIT;
    let mut net = NetSettings::for_unit(run, unit);
    if restarted() {
        // one-shot faults are the first process's
        net.fault.kill_at_tick = None;
        net.fault.freeze_at_tick = None;
        net.wait_to_be_named = true;
    }
    match run_controller::<transport::Ipc, C>(ctl, &net, identity) {
        Ok(end) => match end.probe.map(|p| write_probe(run, unit, &p)) {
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

/// Whether the launcher started this process during a run ([`RESTART_ENV`]).
pub fn restarted() -> bool {
    std::env::var(RESTART_ENV).is_ok_and(|v| v == "1")
}
