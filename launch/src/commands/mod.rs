//! What each command of [`crate::cli`] does: resolve its arguments, run
//! the library function behind it, print its result. [`main`] is the whole
//! of `launch`'s `main`.

#[cfg(feature = "a2l")]
mod a2l;
mod bench;
mod can;
mod fmu;
mod optimize;
mod replay;
mod report;
mod run;
mod shared;
mod swap;
#[cfg(feature = "sweep")]
mod sweep;
mod validate;
#[cfg(feature = "web")]
mod web;

use std::process::ExitCode;

use clap::Parser;
use rig::Failure;

use crate::cli::{Bench, Cli, Command};

/// Parses the command line, runs the command, and maps its outcome to the
/// exit status (0 done, 1 failed while running, 2 bad input, 130
/// interrupted; `replay`: 1 when the unit's outputs differ).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    transport::log::init("launch");
    let result = match cli.command {
        Command::Run(a) => run::run(*a),
        Command::Compare(a) => run::compare(a),
        Command::Report(a) => report::report(&a.dir, a.vs.as_deref(), a.format.into()),
        Command::Swap(a) => swap::swap(a),
        Command::Sweep(a) => sweep(a),
        Command::Validate { network, vehicle, out, force, quiet } => {
            validate::validate(network, vehicle, out, force, quiet)
        }
        Command::Replay(a) => replay::replay(a),
        Command::Optimize(a) => optimize::optimize(a),
        Command::A2l(a) => a2l(a),
        Command::Dbc(a) => can::dbc(a),
        Command::CanLog(a) => can::can_log(a),
        Command::Bindings { language, out } => bindings(language, &out),
        Command::Fmu(crate::cli::FmuCommand::Export(a)) => fmu::export(a),
        Command::Monitor { run } => shared::watch(&run, None).map(|_| ExitCode::SUCCESS),
        Command::Web(a) => web_command(a),
        Command::Bench(Bench::Network { network, o, runs, xcp, web }) => bench::network(network, o, runs, (xcp, web)),
        Command::Bench(Bench::Latency(a)) => bench::latency(a),
        Command::Bench(Bench::Realtime { network, rounds, seconds, json, web }) => {
            bench::realtime(network, (rounds, seconds), json, web)
        }
        Command::BareUnit { unit, run } => return rig::bare::main(&unit, &run),
        Command::Agent { args } => agent(args),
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

/// `launch agent`: the remote gateway's own agent (`remote_agent`, next to
/// this `launch`), in this process's place.
/// `launch agent`: the remote gateway's `remote_agent` in this process's
/// place, with the options as given (it parses and checks them).
fn agent(args: Vec<std::ffi::OsString>) -> Result<ExitCode, Failure> {
    use std::os::unix::process::CommandExt;
    let bin = rig::builds::remote_agent_binary()?;
    // only returns if it could not run it
    let e = std::process::Command::new(&bin).args(args).exec();
    Err(Failure::runtime(format!("running {}: {e}", bin.display())))
}

/// `launch bindings c|python --out DIR`.
fn bindings(language: crate::cli::BindingLanguage, out: &std::path::Path) -> Result<ExitCode, Failure> {
    let written = match language {
        crate::cli::BindingLanguage::C => foreign::bindings::write_c(out),
        crate::cli::BindingLanguage::Python => foreign::bindings::write_python(out),
    }
    .map_err(|e| Failure::Input(format!("writing the bindings into {}: {e}", out.display())))?;
    println!("{}", written.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "sweep")]
fn sweep(a: crate::cli::SweepArgs) -> Result<ExitCode, Failure> {
    sweep::sweep(a)
}

#[cfg(not(feature = "sweep"))]
fn sweep(_: crate::cli::SweepArgs) -> Result<ExitCode, Failure> {
    Err(Failure::Input(shared::without("sweeps")))
}

#[cfg(feature = "web")]
fn web_command(a: crate::cli::WebArgs) -> Result<ExitCode, Failure> {
    web::web(a)
}

#[cfg(not(feature = "web"))]
fn web_command(_: crate::cli::WebArgs) -> Result<ExitCode, Failure> {
    Err(Failure::Input(shared::without("the browser desk")))
}

#[cfg(feature = "a2l")]
fn a2l(a: crate::cli::A2lArgs) -> Result<ExitCode, Failure> {
    a2l::a2l(a)
}

#[cfg(not(feature = "a2l"))]
fn a2l(_: crate::cli::A2lArgs) -> Result<ExitCode, Failure> {
    Err(Failure::Input(shared::without("the A2L writer")))
}
