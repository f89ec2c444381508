//! `launch`: run a network of the plant and its ECUs.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use launch::Failure;
use launch::run::{Output, Overrides, RunSpec, run_in_process};

#[derive(Parser)]
#[command(name = "launch", version, about = "Run a soft-ECU network of a power-split hybrid vehicle")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a network file: simulate, record every signal, print the summary.
    Run(RunArgs),
}

#[derive(Args)]
struct RunArgs {
    /// The network file (e.g. networks/udds.toml).
    network: PathBuf,
    /// Step every unit in this one process (the networked mode arrives with
    /// the iceoryx2 transport).
    #[arg(long)]
    in_process: bool,
    /// Output directory [default: out/<network>-<vehicle>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Record every Nth tick (1 ms each) to signals.csv [default: the
    /// network's, else 10].
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(1..))]
    raster_ms: Option<u64>,
    /// Drive cycle: `udds` (built in) or a CSV with `time_s` and
    /// `speed_mph`, `speed_kmh` or `speed_mps`.
    #[arg(long, value_name = "NAME|PATH")]
    cycle: Option<String>,
    /// Vehicle file, instead of the network's.
    #[arg(long, value_name = "PATH")]
    vehicle: Option<PathBuf>,
    /// Simulate this long instead of the whole cycle.
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Initial battery SOC (0..1), instead of the network's.
    #[arg(long, value_name = "FRAC", allow_negative_numbers = true)]
    initial_soc: Option<f64>,
    /// Do not write signals.csv.
    #[arg(long)]
    no_csv: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_duration(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("`{s}`: must be a positive number of seconds")) }
}

fn run(a: RunArgs) -> Result<(), Failure> {
    if !a.in_process {
        return Err(Failure::Input(
            "this build runs the network in one process only: add --in-process (one process per unit over iceoryx2 is not built yet)".into(),
        ));
    }
    let o = Overrides {
        vehicle: a.vehicle,
        cycle: a.cycle,
        duration_s: a.duration,
        raster_ms: a.raster_ms,
        initial_soc_frac: a.initial_soc,
    };
    let spec = RunSpec::resolve(&a.network, &o)?;
    let dir = a.out.unwrap_or_else(|| {
        let stem = a.network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
        PathBuf::from("out").join(format!("{stem}-{}", spec.vehicle.name()))
    });
    let out = Output { dir: dir.clone(), csv: !a.no_csv, progress: !a.quiet && std::io::stderr().is_terminal() };
    let summary = run_in_process(&spec, &out)?;
    print!("{}", summary.table());
    println!("  {:<12} {}", "written", dir.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("launch: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
