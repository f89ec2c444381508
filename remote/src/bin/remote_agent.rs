//! `remote_agent`: takes units of networks launched on another host (the
//! network file's `[units.UNIT] host`). It listens on one zenoh endpoint,
//! starts the unit binaries of its units dir a launcher asks for (nothing
//! else: no other file, no unit it does not know, no launcher of another
//! interface), forwards their services, stderr and exit status, and stops
//! them when the run ends or their launcher is gone. `launch agent` runs
//! this same program.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[derive(Debug, Parser)]
#[command(name = "remote_agent", version, about = "Take units of networks launched on another host, over zenoh")]
struct Args {
    /// The zenoh endpoint to listen on, and nowhere else: tls/ADDRESS:PORT
    /// (with --ca, --cert and --key: only a launcher with a certificate of
    /// that CA gets in), or tcp/ADDRESS:PORT with --insecure.
    #[arg(long, value_name = "tls/ADDR:PORT")]
    listen: String,
    #[command(flatten)]
    link: remote::link::LinkArgs,
    /// The only directory it starts binaries from (e.g. target/release).
    #[arg(long, value_name = "DIR")]
    units_dir: PathBuf,
    /// Where each unit's run file goes [default: a fresh directory under $TMPDIR, removed at the end].
    #[arg(long, value_name = "DIR")]
    work_dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    transport::log::init("agent");
    let args =
        remote::agent::AgentArgs { listen: a.listen, link: a.link, units_dir: a.units_dir, work_dir: a.work_dir };
    match remote::agent::agent(&args, &rig::stop_flag()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("agent: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
