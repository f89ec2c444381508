//! `launch`: run a network of the plant and its ECUs.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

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
    /// Run a network file: one process per unit in lockstep over iceoryx2
    /// (or all in this process with --in-process), record every signal to
    /// record.mf4, print the summary.
    Run(RunArgs),
    /// Run a network twice, as its file has it and with units swapped for
    /// other builds, and print the two side by side (fuel, SOC, tracking,
    /// starts, modes, wall time) with the differences; writes
    /// DIR/compare.json and each run's record and summary under DIR.
    Compare(CompareArgs),
    /// Run one unit alone, in lockstep, fed tick by tick from a record's
    /// inputs to it, and compare its outputs with the recorded ones: exit 0
    /// if identical (or within --tolerance), 1 with the first divergent tick
    /// and a count per signal if not. Needs a record of every tick
    /// (`launch run ... --raster-ms 1`).
    Replay(ReplayArgs),
    /// The report's figures (Figs. 5.2 to 5.11 and the energy audit) from a
    /// run directory's record.mf4 and summary.json, into DIR/figures/, and
    /// DIR/report.html, a static page with the summary and every figure.
    Report(ReportArgs),
    /// Swap a unit of a running real-time session for another build,
    /// without stopping the plant: the launcher of the run starts BINARY,
    /// checks its announcement (the unit, this network's interface hash),
    /// and hands the unit over at a tick boundary. Exit 0 when swapped; 1
    /// when refused or failed (the old process goes on as it was).
    Swap(SwapArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(Bench),
    /// (internal) a unit of the bare tick loop the network benchmark runs.
    #[command(hide = true)]
    BareUnit {
        unit: String,
        #[arg(long)]
        run: PathBuf,
    },
    /// (internal) the far end of a latency ping-pong.
    #[command(hide = true)]
    BenchPeer {
        /// `iox` or `uds`
        kind: String,
        #[arg(long)]
        prefix: Option<String>,
        #[arg(long, default_value_t = 0)]
        spin_us: u32,
        #[arg(long)]
        busy_poll: bool,
        #[arg(long)]
        dir: Option<PathBuf>,
        /// CPUs to pin to, comma-separated (empty: unpinned)
        #[arg(long, default_value = "")]
        cpus: String,
    },
}

#[derive(Subcommand)]
enum Bench {
    /// Wall time and ticks/s of a network: in one process, as six
    /// processes, and as the bare six-process tick loop with the same wait
    /// strategy and no physics.
    Network {
        /// Network file [default: networks/udds.toml].
        network: Option<PathBuf>,
        #[command(flatten)]
        o: CommonArgs,
        /// Runs of each (the minimum is reported).
        #[arg(long, default_value_t = 1)]
        runs: u32,
    },
    /// Inter-process latency on the network's own frames and services, with
    /// the baselines that bound it (atomics, bare iceoryx2, Unix socket
    /// ping-pongs), as p50/p90/p99/p99.9/max.
    Latency {
        /// Network file [default: networks/udds.toml].
        network: Option<PathBuf>,
        /// Write the measurements as JSON here.
        #[arg(long, value_name = "FILE.json")]
        out: Option<PathBuf>,
        /// Samples per measurement (ticks, or ping-pongs).
        #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(100..=10_000_000))]
        samples: u64,
        /// Every layout (one core, two cores, unpinned, restricted to 2
        /// cores) times every wait (block, spin then block, busy-poll).
        #[arg(long)]
        matrix: bool,
        /// Time bound of each measurement, seconds [default: 10, or 4 with --matrix].
        #[arg(long, value_parser = parse_duration)]
        budget_s: Option<f64>,
        /// The spin of "spin then block" [default: the network's, or 100].
        #[arg(long, value_name = "US")]
        spin_us: Option<u32>,
    },
}

#[derive(Args, Clone)]
struct CommonArgs {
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
    /// Poll (yielding the CPU) this long before blocking on an event,
    /// instead of the network's `wait.spin_us`; 0 blocks at once.
    #[arg(long, value_name = "US")]
    spin_us: Option<u32>,
}

#[derive(Args)]
struct RunArgs {
    /// The network file (e.g. networks/udds.toml).
    network: PathBuf,
    /// Step every unit in this one process instead of one process per unit.
    #[arg(long)]
    in_process: bool,
    /// Output directory [default: out/<network>-<vehicle>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Record every Nth tick (1 ms each) [default: the network's, else 10].
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(1..))]
    raster_ms: Option<u64>,
    #[command(flatten)]
    o: CommonArgs,
    /// Run this unit's binary instead of the workspace's (repeatable), e.g.
    /// `--swap hvc_ecu=target/release/hvc_ecu_ecms`; also settable in the
    /// network file as `[units.UNIT] binary`.
    #[arg(long, value_name = "UNIT=BINARY", value_parser = launch::run::parse_swap)]
    swap: Vec<(bus::UnitId, PathBuf)>,
    /// Also write signals.csv.
    #[arg(long)]
    csv: bool,
    /// Also write the figures and report.html (as `launch report`).
    #[arg(long)]
    report: bool,
    /// Pace the ticks at 1 kHz of wall clock (as `mode = "realtime"` in the
    /// network file): a frame late by the next tick's deadline is a miss and
    /// its unit's last frame is held; the summary gives misses per unit and
    /// the tick lateness.
    #[arg(long)]
    realtime: bool,
    /// Inject a fault into a unit (repeatable; as `[units.UNIT] fault` in
    /// the network file): delay_us=N (hold each frame N us), drop_frac=P
    /// (drop frames with probability P; seed=N picks which), freeze_at_tick=K
    /// with freeze_ms=T (stop answering for T ms), kill_at_tick=K (SIGKILL
    /// itself), e.g. `--fault mg2_ecu.kill_at_tick=5000`.
    #[arg(long, value_name = "UNIT.KEY=VALUE", value_parser = launch::run::parse_fault)]
    fault: Vec<(bus::UnitId, String, toml::Value)>,
    /// Real time: a unit missing this many deadlines in a row (while the
    /// others answer) is lost [default: the network's, else 20].
    #[arg(long, value_name = "TICKS")]
    lost_after: Option<u64>,
    /// Real time: every unit asks for this SCHED_FIFO priority (1..99);
    /// where the OS does not allow it the run says so and goes on.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct CompareArgs {
    /// The network file (e.g. networks/udds.toml).
    network: PathBuf,
    /// The swapped run runs this unit's binary instead (repeatable), e.g.
    /// `--swap hvc_ecu=target/release/hvc_ecu_ecms`.
    #[arg(long, value_name = "UNIT=BINARY", value_parser = launch::run::parse_swap, required = true)]
    swap: Vec<(bus::UnitId, PathBuf)>,
    /// Output directory [default: out/compare-<network>-<vehicle>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Record every Nth tick (1 ms each) [default: the network's, else 10].
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(1..))]
    raster_ms: Option<u64>,
    #[command(flatten)]
    o: CommonArgs,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct ReplayArgs {
    /// The record (a run's record.mf4, recorded with --raster-ms 1).
    record: PathBuf,
    /// The unit to replay: driver, hvc_ecu, engine_ecu, mg1_ecu or mg2_ecu.
    #[arg(long, value_parser = parse_unit)]
    unit: bus::UnitId,
    /// The unit's binary [default: the workspace's build next to launch].
    #[arg(long, value_name = "BINARY")]
    bin: Option<PathBuf>,
    /// Relative tolerance for float signals: a value may differ by
    /// REL * max(|recorded|, |replayed|, 1); 0 compares bit for bit.
    #[arg(long, value_name = "REL", default_value_t = 0.0, allow_negative_numbers = true)]
    tolerance: f64,
    /// Keep the unit's run file, inputs, log and replay.json here
    /// [default: a temporary directory, removed afterwards].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct SwapArgs {
    /// The running run's output directory (its `launch run --out`; it holds run.toml).
    run: PathBuf,
    /// The unit and the binary to run for it, e.g. hvc_ecu=target/release/hvc_ecu_ecms.
    #[arg(value_name = "UNIT=BINARY", value_parser = launch::run::parse_swap)]
    swap: (bus::UnitId, PathBuf),
    /// Give up waiting for the launcher's answers after this long.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0, value_parser = parse_duration)]
    timeout: f64,
}

#[derive(Args)]
struct ReportArgs {
    /// A run directory (what `launch run` wrote: record.mf4, summary.json).
    dir: PathBuf,
    /// Overlay a second run directory in another colour.
    #[arg(long, value_name = "OTHER_DIR")]
    vs: Option<PathBuf>,
    /// Image format of the figures.
    #[arg(long, value_enum, default_value_t = FormatArg::Png)]
    format: FormatArg,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum FormatArg {
    Png,
    Svg,
}

impl From<FormatArg> for report::Format {
    fn from(f: FormatArg) -> report::Format {
        match f {
            FormatArg::Png => report::Format::Png,
            FormatArg::Svg => report::Format::Svg,
        }
    }
}

fn make_report(dir: &std::path::Path, vs: Option<&std::path::Path>, format: report::Format) -> Result<(), Failure> {
    let t0 = std::time::Instant::now();
    let w = report::render(dir, vs, format).map_err(|e| {
        // a missing or unreadable run directory is the user's input
        if !dir.join("record.mf4").exists() || vs.is_some_and(|v| !v.join("record.mf4").exists()) {
            Failure::Input(format!("{e:#}"))
        } else {
            Failure::Runtime(e)
        }
    })?;
    println!(
        "  {:<12} {} figures in {} and {} ({:.1} s)",
        "report",
        w.figures.len(),
        dir.join("figures").display(),
        w.html.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn parse_unit(s: &str) -> Result<bus::UnitId, String> {
    bus::UnitId::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = bus::UnitId::ALL[1..].iter().map(|u| u.name()).collect();
        format!("`{s}` is not a unit; replay one of {}", names.join(", "))
    })
}

fn parse_duration(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("`{s}`: must be a positive number of seconds")) }
}

fn overrides(o: &CommonArgs, raster_ms: Option<u64>, csv: bool) -> Overrides {
    Overrides {
        swaps: Vec::new(),
        realtime: false,
        faults: Vec::new(),
        lost_after_misses: None,
        rt_priority: None,
        vehicle: o.vehicle.clone(),
        cycle: o.cycle.clone(),
        duration_s: o.duration,
        raster_ms,
        initial_soc_frac: o.initial_soc,
        spin_us: o.spin_us,
        csv,
    }
}

fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
    }
    flag
}

/// `out/<prefix><network>-<vehicle>`.
fn default_out(network: &std::path::Path, prefix: &str, spec: &RunSpec) -> PathBuf {
    let stem = network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    PathBuf::from("out").join(format!("{prefix}{stem}-{}", spec.vehicle.name()))
}

fn run(a: RunArgs) -> Result<(), Failure> {
    let o = Overrides {
        swaps: a.swap.clone(),
        realtime: a.realtime,
        faults: a.fault.clone(),
        lost_after_misses: a.lost_after,
        rt_priority: a.priority,
        ..overrides(&a.o, a.raster_ms, a.csv)
    };
    let spec = RunSpec::resolve(&a.network, &o)?;
    let dir = a.out.unwrap_or_else(|| default_out(&a.network, "", &spec));
    std::fs::create_dir_all(&dir).map_err(|e| Failure::Input(format!("cannot create {}: {e}", dir.display())))?;
    let out = Output { dir: dir.clone(), progress: !a.quiet && std::io::stderr().is_terminal() };
    let stop = stop_flag();
    let summary =
        if a.in_process { run_in_process(&spec, &out)? } else { launch::process::run_network(&spec, &out, &stop)? };
    print!("{}", summary.table());
    for line in swapped_lines(&spec, &summary) {
        println!("  {:<12} {line}", "swapped");
    }
    println!("  {:<12} {}", "written", dir.display());
    if a.report {
        make_report(&dir, None, report::Format::Png)?;
    }
    Ok(())
}

fn compare(a: CompareArgs) -> Result<(), Failure> {
    let o = Overrides { swaps: a.swap.clone(), ..overrides(&a.o, a.raster_ms, false) };
    let dir = match a.out {
        Some(d) => d,
        None => {
            let spec = RunSpec::resolve(&a.network, &o)?;
            default_out(&a.network, "compare-", &spec)
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| Failure::Input(format!("cannot create {}: {e}", dir.display())))?;
    let progress = !a.quiet && std::io::stderr().is_terminal();
    let c = launch::compare::compare(&a.network, &o, &dir, progress, &stop_flag())?;
    print!("{}", c.table());
    println!("  written      {}", dir.join("compare.json").display());
    // both runs' figures, each with the other overlaid
    make_report(&dir.join("swapped"), Some(&dir.join("baseline")), report::Format::Png)?;
    Ok(())
}

/// Exit 0 if identical, 1 if not.
fn replay(a: ReplayArgs) -> Result<ExitCode, Failure> {
    let o = launch::replay::ReplayOptions {
        record: a.record,
        unit: a.unit,
        binary: a.bin,
        tolerance: a.tolerance,
        out: a.out.clone(),
        progress: !a.quiet && std::io::stderr().is_terminal(),
    };
    let r = launch::replay::replay(&o)?;
    print!("{}", r.text());
    if let Some(dir) = &a.out {
        let path = dir.join("replay.json");
        let json = serde_json::to_string_pretty(&r).map_err(|e| Failure::Runtime(e.into()))?;
        std::fs::write(&path, json + "\n")
            .map_err(|e| Failure::Runtime(anyhow::anyhow!("writing {}: {e}", path.display())))?;
        println!("  written      {}", path.display());
    }
    Ok(if r.identical() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// "hvc_ecu = target/release/hvc_ecu_ecms (hvc_ecu_ecms 0.1.0)" for each swapped unit.
fn swapped_lines(spec: &RunSpec, summary: &record::Summary) -> Vec<String> {
    spec.swapped()
        .iter()
        .map(|(u, b)| {
            let build = summary.processes.iter().find(|p| p.unit == u.name()).map(|p| p.build.clone());
            format!("{} = {} ({})", u.name(), b.display(), build.unwrap_or_else(|| "build unknown".into()))
        })
        .collect()
}

fn bench_network(network: Option<PathBuf>, o: CommonArgs, runs: u32) -> Result<(), Failure> {
    let network = network.unwrap_or_else(|| PathBuf::from("networks/udds.toml"));
    let spec = RunSpec::resolve(&network, &overrides(&o, None, false))?;
    let base = std::env::temp_dir().join(format!("launch-bench-{}", std::process::id()));
    let stop = stop_flag();
    let runs = runs.max(1);
    let mut inproc = Vec::new();
    let mut net = Vec::new();
    let mut bare = Vec::new();
    for r in 0..runs {
        let out = |name: &str| Output { dir: base.join(format!("{name}-{r}")), progress: false };
        let o = out("in-process");
        std::fs::create_dir_all(&o.dir).map_err(|e| Failure::Runtime(e.into()))?;
        inproc.push(run_in_process(&spec, &o)?.wall_time_s);
        let o = out("network");
        std::fs::create_dir_all(&o.dir).map_err(|e| Failure::Runtime(e.into()))?;
        net.push(launch::process::run_network(&spec, &o, &stop)?.wall_time_s);
        let o = out("bare");
        std::fs::create_dir_all(&o.dir).map_err(|e| Failure::Runtime(e.into()))?;
        bare.push(launch::process::run_bare(&spec, &o, &stop)?);
    }
    let _ = std::fs::remove_dir_all(&base);
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let ticks = spec.ticks as f64;
    println!(
        "network {} ({}, {} ticks), wait: {}, {} run(s), minimum wall time from tick 0",
        network.display(),
        spec.vehicle.name(),
        spec.ticks,
        spec.wait.describe(),
        runs
    );
    for (what, v) in [("in one process", &inproc), ("6 processes, lockstep", &net), ("bare 6-process tick loop", &bare)]
    {
        let t = min(v);
        println!("  {what:<26} {t:8.3} s  {:>9.0} ticks/s  {:>7.0}x real time", ticks / t, ticks / 1000.0 / t);
    }
    println!("  network / bare loop        {:8.2}", min(&net) / min(&bare));
    Ok(())
}

fn bench_latency(
    network: Option<PathBuf>,
    out: Option<PathBuf>,
    samples: u64,
    matrix: bool,
    budget_s: Option<f64>,
    spin_us: Option<u32>,
) -> Result<(), Failure> {
    let network = network.unwrap_or_else(|| PathBuf::from("networks/udds.toml"));
    let o = Overrides { spin_us, ..Overrides::default() };
    let spec = RunSpec::resolve(&network, &o)?;
    let opts = launch::latency::LatencyOptions {
        samples: samples as usize,
        matrix,
        budget: std::time::Duration::from_secs_f64(budget_s.unwrap_or(if matrix { 4.0 } else { 10.0 })),
    };
    let t0 = std::time::Instant::now();
    let show = std::io::stderr().is_terminal();
    let ms = launch::latency::measure(&spec, &opts, &mut |what| {
        if show {
            eprintln!("  measuring {what} ({:.0} s)", t0.elapsed().as_secs_f64());
        }
    })?;
    println!(
        "latency on {} ({} CPUs here), {} samples per measurement, {:.0} s",
        network.display(),
        bus::clock::available_cpus().len(),
        samples,
        t0.elapsed().as_secs_f64()
    );
    print!("{}", launch::latency::table(&ms));
    print!("{}", launch::latency::explain(&ms));
    if let Some(path) = out {
        let json = serde_json::to_string_pretty(&ms).map_err(|e| Failure::Runtime(e.into()))?;
        std::fs::write(&path, json + "\n")
            .map_err(|e| Failure::Input(format!("cannot write {}: {e}", path.display())))?;
        println!("written {}", path.display());
    }
    Ok(())
}

fn bench_peer(
    kind: &str,
    prefix: Option<String>,
    spin_us: u32,
    busy_poll: bool,
    dir: Option<PathBuf>,
    cpus: &str,
) -> ExitCode {
    let cpus: Vec<usize> = cpus.split(',').filter(|s| !s.is_empty()).filter_map(|s| s.parse().ok()).collect();
    if let Err(e) = bus::clock::pin(&cpus) {
        eprintln!("bench-peer: {e}");
        return ExitCode::from(2);
    }
    let r = match (kind, prefix, dir) {
        ("iox", Some(p), _) => {
            launch::latency::iox_peer(&p, bus::run::WaitStrategy { spin_us, busy_poll }).map_err(|e| e.to_string())
        }
        ("uds", _, Some(d)) => launch::latency::uds_peer(&d).map_err(|e| format!("{e:#}")),
        _ => Err("usage: bench-peer iox --prefix P | bench-peer uds --dir D".to_string()),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench-peer: {e}");
            ExitCode::from(1)
        }
    }
}

fn main() -> ExitCode {
    // iceoryx2 logs to stderr; this tool reports what matters itself
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run(a),
        Command::Compare(a) => compare(a),
        Command::Report(a) => make_report(&a.dir, a.vs.as_deref(), a.format.into()),
        Command::Swap(a) => {
            let (unit, binary) = &a.swap;
            launch::process::request_swap(&a.run, *unit, binary, Duration::from_secs_f64(a.timeout), |m| {
                println!("  {m}")
            })
            .map(|done| println!("  {done}"))
        }
        Command::Replay(a) => match replay(a) {
            Ok(code) => return code,
            Err(e) => Err(e),
        },
        Command::Bench(Bench::Network { network, o, runs }) => bench_network(network, o, runs),
        Command::Bench(Bench::Latency { network, out, samples, matrix, budget_s, spin_us }) => {
            bench_latency(network, out, samples, matrix, budget_s, spin_us)
        }
        Command::BareUnit { unit, run } => return launch::bare::main(&unit, &run),
        Command::BenchPeer { kind, prefix, spin_us, busy_poll, dir, cpus } => {
            return bench_peer(&kind, prefix, spin_us, busy_poll, dir, &cpus);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("launch: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
