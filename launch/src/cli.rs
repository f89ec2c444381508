//! The command line: `launch run | compare | replay | report | swap | bench`,
//! each command's arguments, and the parsers of their values. What each
//! command does is in [`crate::commands`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

mod results;
mod run;
pub use results::{OptimizeArgs, ReportArgs};
pub use run::RunArgs;

#[derive(Debug, Parser)]
#[command(name = "launch", version, about = "Run a soft-ECU network of a power-split hybrid vehicle")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a network file: one process per unit in lockstep over iceoryx2
    /// (or all in this process with --in-process), record every signal to
    /// record.mf4, print the summary.
    Run(Box<RunArgs>),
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
    /// Run the reference cycles (the FTP's cold UDDS, hot 505 s and the
    /// HWFET, in this process) and print the model against its dynamometer
    /// references, with their sources: FTP and HWFET fuel economy
    /// (SOC-corrected, the FTP bag-weighted per 40 CFR 600), engine-on
    /// share, starts, engine and machine efficiencies, audit closure;
    /// writes DIR/validate.json and each run under DIR.
    Validate {
        /// The network whose units and calibration run.
        #[arg(long, default_value = "networks/udds.toml")]
        network: PathBuf,
        /// Vehicle file, instead of the network's.
        #[arg(long, value_name = "PATH")]
        vehicle: Option<PathBuf>,
        /// Where the runs and validate.json go [default: out/validate-<vehicle>;
        /// an earlier validation there is moved to its name with `.previous`].
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Replace the validation in --out (without it, a directory that is not empty is refused).
        #[arg(long)]
        force: bool,
        /// No progress bars.
        #[arg(short, long)]
        quiet: bool,
    },
    /// The least fuel any strategy could burn over a cycle, charge
    /// sustaining (final SOC at least the start's): dynamic programming over
    /// time and SOC on the vehicle file's own maps and losses,
    /// quasi-statically, solved again on grids of half the step to show the
    /// grid is fine enough. Writes DIR/optimum.json: the fuel, the SOC
    /// trajectory, the engine's schedule and operating points.
    Optimize(OptimizeArgs),
    /// Watch a running network in the terminal: speed against the trace,
    /// SOC, modes, engine and machine speeds and torques, each unit's answer
    /// time and misses, the latest events (20 Hz). `q` quits; the run goes
    /// on untouched.
    Monitor {
        /// The run's output directory (its `launch run --out`; it holds run.toml).
        run: PathBuf,
    },
    /// The control desk in the browser, on a running network or a finished
    /// run: a page of plotters (per-pixel min/max envelopes of every tick),
    /// displays, sliders and input fields for the units' parameters (each
    /// change a calibration event at the next tick boundary, recorded as
    /// XCP's), and the run's state, from a layout; a finished run's page
    /// plots its record.mf4. Serves until Ctrl-C.
    Web(WebArgs),
    /// Write the network's A2L (ASAM MCD-2 MC) for XCP masters such as
    /// CANape, INCA or pyxcp: a MEASUREMENT per frame field, a
    /// CHARACTERISTIC per unit parameter with its range, the XCP on
    /// Ethernet IF_DATA (address, port, an event per raster: 1, 10, 100 ms).
    A2l(A2lArgs),
    /// Write the network's DBC, for CAN tools (CANalyzer, CANoe, SavvyCAN,
    /// cantools, python-can): every frame as CAN messages of fixed 11-bit
    /// identifiers (frame f's n-th message at 0x100 * (f + 1) + n: sensors
    /// 0x100, driver 0x200, hvc 0x300, engine 0x400, mg1 0x500, mg2 0x600),
    /// each field a signal scaled to its physics (the resolution each gets
    /// is in its comment; --list prints them), a 16-bit tick counter first
    /// in each, the senders and receivers from the network's units, a cycle
    /// time of 1 ms. Decodes `launch run --can-log`'s logs and
    /// `--can-server`'s frames.
    Dbc(DbcArgs),
    /// Write the bus log of a finished run from its record.mf4, as `launch
    /// run --can-log` writes it while the run goes (a row of the record is
    /// a tick's frames: a record of every tick needs `--raster-ms 1`).
    CanLog(CanLogArgs),
    /// Write what a controller from another toolchain builds against, from
    /// this build's contract: `c`, a C header (every frame as a struct with
    /// its layout asserted, a unit library's entry points, the interface
    /// hash); `python`, a Python module (ctypes frames with the type names
    /// iceoryx2 matches, the `Unit` base class a Python unit derives from).
    Bindings {
        /// `c` or `python`.
        #[arg(value_enum)]
        language: BindingLanguage,
        /// The directory to write into (made if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Our car in other tools, as an FMU: `launch fmu export --out
    /// prius.fmu` writes the plant (or with --whole-car the plant with our
    /// five controllers) as an FMI 2.0 (or --fmi 3) co-simulation FMU for
    /// Linux x86-64, its variables named as the record's channels, the
    /// vehicle file inside. Builds the FMU's binary (`cargo build --release
    /// -p fmu_abi`) the first time.
    #[command(subcommand)]
    Fmu(FmuCommand),
    /// Run a sweep file: many runs of a base network over its axes
    /// (vehicles, cycles, builds, unit parameters, initial SOC, seeds),
    /// each into OUT/runs/<index>-<values>/; a run already complete is
    /// skipped (so a stopped sweep resumes), a run that fails is reported
    /// and the others go on. `--list` prints the runs, `--index N` runs one
    /// (a job array's task: also from SLURM_ARRAY_TASK_ID or
    /// JOB_COMPLETION_INDEX), else all of them here, `--jobs` at a time.
    /// `launch sweep collect OUT` then tabulates them (CSV, Parquet,
    /// figures, HTML).
    Sweep(SweepArgs),
    /// Measure the network on this machine, with percentiles: `network`,
    /// its speed (wall time, ticks/s) in one process, as six processes and
    /// as the bare tick loop; `latency`, the time a frame takes between
    /// processes, with the baselines that bound it; `realtime`, the
    /// lateness at the 1 ms deadline against the machine's own bare loop.
    #[command(subcommand)]
    Bench(Bench),
    /// Take units of networks launched on another host (the network file's
    /// `[units.UNIT] host`): listen on one zenoh endpoint, start the unit
    /// binaries of DIR a launcher asks for (nothing else: no other file, no
    /// unit it does not know, no launcher of another interface), forward
    /// their services, stderr and exit status, and stop them when the run
    /// ends or their launcher is gone. Runs the remote gateway's
    /// `remote_agent` (built by `cargo build --release -p remote`), which
    /// takes every option: `launch agent --help` gives them.
    #[command(disable_help_flag = true)]
    Agent {
        /// The agent's options (`--listen tcp/ADDR:PORT --units-dir DIR
        /// [--work-dir DIR]`), given to `remote_agent` as they are.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, value_name = "OPTIONS")]
        args: Vec<std::ffi::OsString>,
    },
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

#[derive(Debug, Subcommand)]
pub enum Bench {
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
        /// Also as six processes with the plant serving XCP on TCP and a
        /// master sampling this many frame fields every tick (DAQ on the 1
        /// ms event): what measuring a run costs. Each round two runs whose
        /// master's sessions come and go every 100 ms (each DAQ's ticks
        /// against those without a master either side of it, timed by the
        /// plant; the mean of the comparisons), and a plain run,
        /// a run with the DAQ throughout and a plain run again (the DAQ's
        /// run against their mean).
        #[arg(long, value_name = "SIGNALS", num_args = 0..=1, default_missing_value = "50", value_parser = clap::value_parser!(u32).range(1..=200))]
        xcp: Option<u32>,
        /// Also as six processes with the browser desk serving a page
        /// (a client as a browser is, 1000 pixels a plotter) that plots
        /// this many signals: what watching a run from the desk costs.
        #[arg(long, value_name = "SIGNALS", num_args = 0..=1, default_missing_value = "20", value_parser = clap::value_parser!(u32).range(1..=36))]
        web: Option<u32>,
    },
    /// Inter-process latency on the network's own frames and services, with
    /// the baselines that bound it (atomics, bare iceoryx2, Unix socket
    /// ping-pongs), as p50/p90/p99/p99.9/max.
    Latency(LatencyArgs),
    /// Real-time lateness at the 1 ms deadline, the network against this
    /// machine's own bare deadline loop (a thread sleeping to each deadline
    /// as the plant does, at its priority, on its CPUs), interleaved in
    /// rounds: p50/p99/p99.9/max, the share woken over 1 ms late, the
    /// units' misses, and the ratio network / bare.
    Realtime {
        /// Network file [default: networks/udds-realtime.toml].
        network: Option<PathBuf>,
        /// Rounds of (bare loop, network).
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
        rounds: u32,
        /// Seconds of each segment.
        #[arg(long, default_value_t = 20.0, value_parser = rig::spec::parse_duration)]
        seconds: f64,
        /// Write the measurements as JSON here.
        #[arg(long, value_name = "FILE.json")]
        json: Option<PathBuf>,
        /// Each round also runs the network with the browser desk serving
        /// a page (a client as a browser is) that plots 20 signals.
        #[arg(long)]
        web: bool,
    },
}

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// Network file [default: networks/udds.toml].
    pub network: Option<PathBuf>,
    /// Write the measurements as JSON here.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Samples per measurement (ticks, or ping-pongs).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(100..=10_000_000))]
    pub samples: u64,
    /// Every layout (one core, two cores, unpinned, restricted to 2
    /// cores) times every wait (block, spin then block, busy-poll).
    #[arg(long)]
    pub matrix: bool,
    /// Time bound of each measurement, seconds [default: 10, or 4 with --matrix].
    #[arg(long, value_parser = rig::spec::parse_duration)]
    pub budget_s: Option<f64>,
    /// The spin of "spin then block" [default: the network's, or 100].
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u32>,
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub collect: Option<SweepCommand>,
    /// The sweep file (e.g. networks/sweep-ecms.toml).
    #[arg(required = true)]
    pub sweep: Option<PathBuf>,
    /// Check every run and print them (index, values, name); run nothing.
    #[arg(long)]
    pub list: bool,
    /// With --list: as JSON (the plan, for drivers such as contrib/dask_sweep.py).
    #[arg(long, requires = "list")]
    pub json: bool,
    /// Run only this row (checking only it: check them all with --list
    /// first) [default: $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, if set].
    #[arg(long, value_name = "N", conflicts_with_all = ["list", "jobs"])]
    pub index: Option<usize>,
    /// Runs at a time on this machine [default: the CPUs there are].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub jobs: Option<u64>,
    /// Output directory, shared by every task of a cluster's sweep
    /// [default: out/<file's stem>, `sweep-` in front unless it starts so].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// No progress bar, no line per run (failures are still said).
    #[arg(short, long)]
    pub quiet: bool,
    /// (internal) a run of `--jobs`: the parent checked the file, this process ends with it.
    #[arg(long, hide = true, requires = "index")]
    pub worker: bool,
}

#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Tabulate a sweep's output directory: every complete run's values and
    /// figures as DIR/sweep.csv and DIR/sweep.parquet, the headline metrics
    /// against every axis in DIR/figures/, and DIR/sweep.html.
    Collect {
        /// The sweep's output directory (its `--out`).
        dir: PathBuf,
    },
}

#[derive(Debug, Args, Clone)]
pub struct CommonArgs {
    /// Record every Nth tick (1 ms each) [default: the network's, else 10].
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(1..))]
    pub raster_ms: Option<u64>,
    /// Drive cycle: `udds` or `hwfet` (built in) or a CSV with `time_s`
    /// and `speed_mph`, `speed_kmh` or `speed_mps`.
    #[arg(long, value_name = "NAME|PATH")]
    pub cycle: Option<String>,
    /// Vehicle file, instead of the network's.
    #[arg(long, value_name = "PATH")]
    pub vehicle: Option<PathBuf>,
    /// Simulate this long instead of the whole cycle (at most the cycle's
    /// length, unless --hold-end).
    #[arg(long, value_name = "SECONDS", value_parser = rig::spec::parse_duration, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// With a --duration past the cycle's end: hold the cycle's last speed
    /// to it (the summary says where the cycle ended).
    #[arg(long)]
    pub hold_end: bool,
    /// Refuse to start a run whose record would be larger than this
    /// [default: 2; the whole UDDS is 0.09 GB, 0.87 GB with --raster-ms 1].
    #[arg(long, value_name = "GB", value_parser = parse_gb)]
    pub max_record_gb: Option<f64>,
    /// Initial battery SOC (0..1), instead of the network's.
    #[arg(long, value_name = "FRAC", allow_negative_numbers = true)]
    pub initial_soc: Option<f64>,
    /// Start the engine cold, at its ambient temperature (the FTP's cold
    /// start), instead of warm [default: the network's `cold_start`].
    #[arg(long)]
    pub cold_start: bool,
    /// Poll (yielding the CPU) this long before blocking on an event,
    /// instead of the network's `wait.spin_us`; 0 blocks at once.
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u32>,
}

fn parse_xcp_address(s: &str) -> Result<String, String> {
    xcp::parse_address(s).map(|a| a.to_string()).map_err(|e| e.to_string())
}

/// `[ADDR:]PORT`, the address 127.0.0.1 unless given.
pub fn parse_web_address(s: &str) -> Result<String, String> {
    transport::run::listen_address(s).map(|a| a.to_string()).ok_or_else(|| {
        let s = s.trim();
        format!("`{s}`: expected [ADDR:]PORT, e.g. 8765 (127.0.0.1:8765) or 0.0.0.0:8765 for every interface")
    })
}

#[derive(Debug, Args)]
pub struct WebArgs {
    /// The run's output directory (its `launch run --out`): a running
    /// network (it holds run.toml), or a finished run (record.mf4).
    pub run: PathBuf,
    /// Where to serve: 127.0.0.1 unless an address is given (then every
    /// request needs the token it prints).
    #[arg(long, value_name = "[ADDR:]PORT", default_value = "8765", value_parser = parse_web_address)]
    pub web: String,
    /// The layout (TOML) [default: the shipped layouts/default.toml].
    #[arg(long, value_name = "FILE.toml")]
    pub layout: Option<PathBuf>,
    /// Stop serving once the run is over and this long has passed
    /// [default: serve until Ctrl-C].
    #[arg(long, value_name = "SECONDS", value_parser = rig::spec::parse_duration)]
    pub linger: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum FmuCommand {
    /// Write an FMU: inputs, the command fields the plant reads (throttle,
    /// fuel enable, brake, clutch, MG1 and MG2 d/q current references);
    /// outputs, every `Sensors` field; parameters, the initial SOC, the cold
    /// start and its ambient temperature, and another vehicle file. With
    /// --whole-car: the driver's cycle by name (or a target speed as
    /// input), every frame field and the fuel used as outputs. The physics
    /// steps at 1 ms inside; any communication step of whole milliseconds
    /// works.
    Export(FmuExportArgs),
}

#[derive(Debug, Args)]
pub struct FmuExportArgs {
    /// The vehicle file it carries (a path, or a name of vehicles/: `prius-2010`, `seed-2013`).
    #[arg(long, value_name = "VEHICLE", default_value = "vehicles/prius-2010.toml")]
    pub vehicle: PathBuf,
    /// The plant with the driver, HVC, engine ECU, MG1 and MG2 ECUs in one FMU.
    #[arg(long)]
    pub whole_car: bool,
    /// FMI version: 2 (2.0) or 3 (3.0).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub fmi: u8,
    /// Where the FMU goes (FILE.fmu).
    #[arg(long, value_name = "FILE.fmu")]
    pub out: PathBuf,
    /// The FMU's binary to use (a `libfmu_abi.so` built by `cargo build --release -p fmu_abi`) instead of
    /// building it.
    #[arg(long, value_name = "LIB.so")]
    pub binary: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BindingLanguage {
    C,
    Python,
}

#[derive(Debug, Args)]
pub struct DbcArgs {
    /// The network file (e.g. networks/udds.toml).
    pub network: PathBuf,
    /// Where to write it [default: <network>.dbc in the current directory, or <network>-fd.dbc].
    #[arg(long, value_name = "FILE.dbc")]
    pub out: Option<PathBuf>,
    /// CAN FD: messages of up to 64 bytes (fewer messages; the DBC says CAN FD).
    #[arg(long)]
    pub fd: bool,
    /// Also print every message and signal with its resolution and range.
    #[arg(long)]
    pub list: bool,
}

#[derive(Debug, Args)]
pub struct CanLogArgs {
    /// The run's output directory (its record.mf4).
    pub run: PathBuf,
    /// The bus log to write (repeatable), by its extension: `.asc` or `.mf4`
    /// [default: RUN/can.asc and RUN/can.mf4].
    #[arg(long, value_name = "FILE")]
    pub out: Vec<PathBuf>,
    /// CAN FD: messages of up to 64 bytes (as `launch dbc --fd`).
    #[arg(long)]
    pub fd: bool,
}

#[derive(Debug, Args)]
pub struct A2lArgs {
    /// The network file (e.g. networks/udds.toml).
    pub network: PathBuf,
    /// Where to write it [default: <network>.a2l in the current directory].
    #[arg(long, value_name = "FILE.a2l")]
    pub out: Option<PathBuf>,
    /// The XCP slave's address the A2L gives [default: the network's
    /// `[xcp] address`, else 127.0.0.1:5555].
    #[arg(long, value_name = "[ADDR:]PORT", value_parser = parse_xcp_address)]
    pub xcp: Option<String>,
    /// Vehicle file, instead of the network's (the units' parameters follow from it).
    #[arg(long, value_name = "PATH")]
    pub vehicle: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The network file (e.g. networks/udds.toml).
    pub network: PathBuf,
    /// The swapped run runs this unit's binary instead (repeatable), e.g.
    /// `--swap hvc_ecu=target/release/hvc_ecu_ecms`, or an FMU or C library
    /// (`--swap mg2_ecu=mg2.fmu`, `mg1_ecu=libmg1.so`).
    #[arg(long, value_name = "UNIT=BINARY|FMU|LIBRARY", value_parser = rig::spec::parse_swap, required = true)]
    pub swap: Vec<(bus::UnitId, PathBuf)>,
    /// Output directory [default: out/compare-<network>-<vehicle>; an
    /// earlier comparison there is moved to its name with `.previous`].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the comparison in --out (without it, a directory that is not empty is refused).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub o: CommonArgs,
    /// No progress bars.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The record (a run's record.mf4, recorded with --raster-ms 1).
    pub record: PathBuf,
    /// The unit to replay: driver, hvc_ecu, engine_ecu, mg1_ecu or mg2_ecu.
    #[arg(long, value_parser = parse_unit)]
    pub unit: bus::UnitId,
    /// The unit's binary [default: the workspace's build next to launch].
    #[arg(long, value_name = "BINARY")]
    pub bin: Option<PathBuf>,
    /// Relative tolerance for float signals: a value may differ by
    /// REL * max(|recorded|, |replayed|, 1); 0 compares bit for bit.
    #[arg(long, value_name = "REL", default_value_t = 0.0, allow_negative_numbers = true)]
    pub tolerance: f64,
    /// Keep the unit's run file, inputs, log and replay.json here
    /// [default: a temporary directory, removed afterwards].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct SwapArgs {
    /// The running run's output directory (its `launch run --out`; it holds run.toml).
    pub run: PathBuf,
    /// The unit and the binary to run for it, e.g. hvc_ecu=target/release/hvc_ecu_ecms.
    #[arg(value_name = "UNIT=BINARY", value_parser = rig::spec::parse_swap)]
    pub swap: (bus::UnitId, PathBuf),
    /// Give up waiting for the launcher's answers after this long.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0, value_parser = rig::spec::parse_duration)]
    pub timeout: f64,
}

pub fn parse_unit(s: &str) -> Result<bus::UnitId, String> {
    bus::UnitId::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = bus::UnitId::ALL[1..].iter().map(|u| u.name()).collect();
        format!("`{s}` is not a unit; replay one of {}", names.join(", "))
    })
}

fn parse_gb(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of gigabytes")),
    }
}
