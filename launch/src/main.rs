//! `launch`: run a network of the plant and its ECUs (see `launch --help`).
//! A thin command line over the launcher's library (`rig`), the sweeps, the
//! terminal monitor, XCP and the report: [`cli`] parses, [`commands`] does.

mod cli;
mod commands;

fn main() -> std::process::ExitCode {
    commands::main()
}
