//! `remote_unit`: a unit on another host's stand-in on the plant's host,
//! which the launcher starts in the unit's place (`[units.UNIT] host`): it
//! asks the host's agent to start the unit, forwards its services both
//! ways, copies its stderr and ends with its exit status. `remote_unit
//! ping` is the bare zenoh ping-pong `launch bench latency` compares the
//! remote round trip with: it prints the round trips (ns) as JSON.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use transport::run::WaitStrategy;

#[derive(Debug, Parser)]
#[command(
    name = "remote_unit",
    version,
    about = "A remote unit's stand-in on the plant's host (the launcher starts it)"
)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct Args {
    #[command(subcommand)]
    ping: Option<Ping>,
    /// The unit's host (its `[hosts.NAME]`).
    #[arg(long, required = true)]
    host: Option<String>,
    /// The host's agent: tls/ADDRESS:PORT (or tcp/ with --insecure).
    #[arg(long, required = true)]
    endpoint: Option<String>,
    #[command(flatten)]
    link: remote::link::LinkArgs,
    /// The unit it stands in for.
    #[arg(long, required = true)]
    unit: Option<String>,
    /// The unit's binary, by its name in the agent's units dir.
    #[arg(long, required = true)]
    binary: Option<String>,
    /// An argument to give the unit (repeatable).
    #[arg(long = "unit-arg", allow_hyphen_values = true)]
    unit_args: Vec<String>,
    /// The run file.
    #[arg(long, required = true)]
    run: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Ping {
    /// The bare zenoh ping-pong to a host's agent: round trips (ns), as JSON.
    Ping {
        #[arg(long)]
        host: String,
        #[arg(long)]
        endpoint: String,
        #[command(flatten)]
        link: remote::link::LinkArgs,
        #[arg(long, default_value_t = 20_000)]
        samples: usize,
        /// Time bound, seconds.
        #[arg(long, default_value_t = 10.0)]
        budget_s: f64,
        #[arg(long, default_value_t = 0)]
        spin_us: u32,
        #[arg(long)]
        busy_poll: bool,
        /// CPUs to pin to, comma-separated (empty: unpinned).
        #[arg(long, default_value = "")]
        cpus: String,
    },
}

/// What `remote_unit ping` measures: to which agent, how much, how.
struct PingArgs {
    host: String,
    endpoint: String,
    link: remote::link::LinkArgs,
    samples: usize,
    budget_s: f64,
    wait: WaitStrategy,
    cpus: String,
}

fn ping(p: PingArgs) -> ExitCode {
    let PingArgs { host, endpoint, link, samples, budget_s, wait, cpus } = p;
    transport::log::init("ping");
    let security = match link.security("--endpoint", &endpoint) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("ping: {e}");
            return ExitCode::from(2);
        }
    };
    let cpus: Result<Vec<usize>, _> = cpus.split(',').filter(|c| !c.is_empty()).map(str::parse).collect();
    let Ok(cpus) = cpus else {
        eprintln!("ping: --cpus: a comma-separated list of CPU numbers");
        return ExitCode::from(2);
    };
    if let Err(e) = transport::clock::pin(&cpus) {
        eprintln!("ping: {e}");
        return ExitCode::from(2);
    }
    let budget = Duration::from_secs_f64(budget_s.clamp(0.001, 3600.0));
    match remote::pingpong::ping(&host, &endpoint, &security, &wait, samples, budget) {
        Ok(v) => {
            let text = v.iter().map(u64::to_string).collect::<Vec<_>>().join(",");
            println!("[{text}]");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ping: {e}");
            ExitCode::from(1)
        }
    }
}

fn main() -> ExitCode {
    let a = Args::parse();
    if let Some(Ping::Ping { host, endpoint, link, samples, budget_s, spin_us, busy_poll, cpus }) = a.ping {
        let wait = WaitStrategy { spin_us, busy_poll };
        return ping(PingArgs { host, endpoint, link, samples, budget_s, wait, cpus });
    }
    let (Some(host), Some(endpoint), Some(unit), Some(binary), Some(run)) =
        (a.host, a.endpoint, a.unit, a.binary, a.run)
    else {
        eprintln!("remote_unit: --host, --endpoint, --unit, --binary and --run are required");
        return ExitCode::from(2);
    };
    // its messages beside the remote unit's own, in the unit's log
    transport::log::init(format!("{unit}@{host}").leak());
    let security = match a.link.security("--endpoint", &endpoint) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("remote_unit: {e}");
            return ExitCode::from(2);
        }
    };
    remote::proxy::main(&remote::proxy::ProxyArgs {
        host,
        endpoint,
        security,
        unit,
        binary,
        unit_args: a.unit_args,
        run,
    })
}
