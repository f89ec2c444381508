//! What each command of [`crate::cli`] does: resolve its arguments, run
//! the library function behind it, print its result. [`main`] is the whole
//! of `launch`'s `main`.

mod a2l;
mod bench;
mod replay;
mod report;
mod run;
mod swap;
mod sweep;
mod validate;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Parser;

use crate::Failure;
use crate::cli::{Bench, Cli, Command, CommonArgs};
use crate::spec::{Overrides, RunSpec};

/// Parses the command line, runs the command, and maps its outcome to the
/// exit status (0 done, 1 failed while running, 2 bad input, 130
/// interrupted; `replay`: 1 when the unit's outputs differ).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    transport::log::init(match &cli.command {
        Command::Agent { .. } => "agent",
        // its messages beside the remote unit's own, in the unit's log
        Command::RemoteUnit { unit, host, .. } => Box::leak(format!("{unit}@{host}").into_boxed_str()),
        _ => "launch",
    });
    let result = match cli.command {
        Command::Run(a) => run::run(a),
        Command::Compare(a) => run::compare(a),
        Command::Report(a) => report::report(&a.dir, a.vs.as_deref(), a.format.into()),
        Command::Swap(a) => swap::swap(a),
        Command::Sweep(a) => sweep::sweep(a),
        Command::Validate { network, vehicle, out, force, quiet } => {
            validate::validate(network, vehicle, out, force, quiet)
        }
        Command::Replay(a) => replay::replay(a),
        Command::A2l(a) => a2l::a2l(a),
        Command::Monitor { run } => crate::monitor::run_tui(&run, None).map(|_| ExitCode::SUCCESS),
        Command::Bench(Bench::Network { network, o, runs, xcp }) => bench::network(network, o, runs, xcp),
        Command::Bench(Bench::Latency(a)) => bench::latency(a),
        Command::Bench(Bench::Realtime { network, rounds, seconds, json }) => {
            bench::realtime(network, rounds, seconds, json)
        }
        Command::BareUnit { unit, run } => return crate::bare::main(&unit, &run),
        Command::Agent { listen, units_dir, work_dir } => agent(listen, units_dir, work_dir),
        Command::RemoteUnit { host, endpoint, unit, binary, unit_args, run } => {
            return remote_unit(host, endpoint, unit, binary, unit_args, run);
        }
        Command::BenchPeer { kind, prefix, spin_us, busy_poll, dir, cpus } => {
            return bench::peer(&kind, prefix, spin_us, busy_poll, dir, &cpus);
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // the command's result, not a log line: always shown
            eprintln!("launch: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(feature = "remote")]
fn agent(listen: String, units_dir: PathBuf, work_dir: Option<PathBuf>) -> Result<ExitCode, Failure> {
    crate::remote::agent::agent(&crate::remote::agent::AgentArgs { listen, units_dir, work_dir }, &stop_flag())
}

#[cfg(feature = "remote")]
fn remote_unit(
    host: String,
    endpoint: String,
    unit: String,
    binary: String,
    unit_args: Vec<String>,
    run: PathBuf,
) -> ExitCode {
    crate::remote::proxy::main(&crate::remote::proxy::ProxyArgs { host, endpoint, unit, binary, unit_args, run })
}

#[cfg(not(feature = "remote"))]
fn agent(_: String, _: PathBuf, _: Option<PathBuf>) -> Result<ExitCode, Failure> {
    Err(Failure::Input(crate::NO_REMOTE.into()))
}

#[cfg(not(feature = "remote"))]
fn remote_unit(_: String, _: String, _: String, _: String, _: Vec<String>, _: PathBuf) -> ExitCode {
    eprintln!("launch: {}", crate::NO_REMOTE);
    ExitCode::from(2)
}

/// The overrides every command that runs a network takes.
fn overrides(o: &CommonArgs, csv: bool) -> Overrides {
    Overrides {
        vehicle: o.vehicle.clone(),
        cycle: o.cycle.clone(),
        duration_s: o.duration,
        hold_end: o.hold_end,
        max_record_gb: o.max_record_gb,
        raster_ms: o.raster_ms,
        initial_soc_frac: o.initial_soc,
        spin_us: o.spin_us,
        cold_start: o.cold_start,
        csv,
        ..Overrides::default()
    }
}

/// Set by Ctrl-C or SIGTERM: the run stops its units and ends.
fn stop_flag() -> Arc<AtomicBool> {
    crate::stop_flag()
}

/// `out/<prefix><network>-<vehicle>`.
fn default_out(network: &Path, prefix: &str, spec: &RunSpec) -> PathBuf {
    let stem = network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    PathBuf::from("out").join(format!("{prefix}{stem}-{}", spec.vehicle.name()))
}

/// Creates an output directory the user named (or the default one).
fn create_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::Input(format!("cannot create {}: {e}", dir.display())))
}

/// What runs, compares and validations write in their directory: all that
/// `--force` removes.
const RUN_OUTPUTS: &[&str] = &[
    "record.mf4",
    "summary.json",
    "run.toml",
    "logs",
    "figures",
    "report.html",
    "signals.csv",
    "calibration.toml",
    "ftp-bag1-cold",
    "ftp-bag3-hot",
    "ftp-cold-udds",
    "hwfet",
    "compare.json",
    "baseline",
    "swapped",
    "validate.json",
];

/// Where a command's results go, empty, so that they are never mixed with
/// an earlier run's: the default directory (`given` false) is moved aside
/// to `DIR.previous` (replacing the one there); a directory the user gave
/// that holds anything is refused, unless `force`, which removes what runs
/// wrote there (and refuses a directory holding anything else).
fn fresh_dir(dir: &Path, given: bool, force: bool) -> Result<(), Failure> {
    let entries: Vec<String> = match std::fs::read_dir(dir) {
        Ok(rd) => rd.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect(),
        Err(_) => Vec::new(),
    };
    if entries.is_empty() {
        return create_dir(dir);
    }
    let shown = |names: &[String]| {
        let mut v: Vec<&str> = names.iter().map(String::as_str).take(4).collect();
        if names.len() > 4 {
            v.push("...");
        }
        v.join(", ")
    };
    if !given && !force {
        let mut aside = dir.as_os_str().to_owned();
        aside.push(".previous");
        let aside = std::path::PathBuf::from(aside);
        let moved = std::fs::remove_dir_all(&aside)
            .or_else(|e| if e.kind() == std::io::ErrorKind::NotFound { Ok(()) } else { Err(e) })
            .and_then(|()| std::fs::rename(dir, &aside));
        moved
            .map_err(|e| Failure::Input(format!("cannot move {} aside to {}: {e}", dir.display(), aside.display())))?;
        eprintln!("launch: {} held an earlier run: moved to {}", dir.display(), aside.display());
        return create_dir(dir);
    }
    if !force {
        return Err(Failure::Input(format!(
            "{} is not empty (it holds {}): give another --out, or --force to replace the run in it",
            dir.display(),
            shown(&entries)
        )));
    }
    let foreign: Vec<String> = entries.iter().filter(|n| !RUN_OUTPUTS.contains(&n.as_str())).cloned().collect();
    if !foreign.is_empty() {
        return Err(Failure::Input(format!(
            "{}: --force removes only what a run writes, and it also holds {}: give another --out",
            dir.display(),
            shown(&foreign)
        )));
    }
    for n in &entries {
        let p = dir.join(n);
        let gone = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        gone.map_err(|e| Failure::Input(format!("--force: cannot remove {}: {e}", p.display())))?;
    }
    Ok(())
}

/// Whether to draw progress bars: asked for, and stderr is a terminal.
fn show_progress(quiet: bool) -> bool {
    use std::io::IsTerminal;
    !quiet && std::io::stderr().is_terminal()
}
