//! The arguments of `launch run`: the network, where its results go, and
//! everything a run can be asked to do beside (swaps, faults, real time,
//! calibration, XCP, the desk, the CAN bus).

use std::path::PathBuf;

use clap::Args;

use super::{CommonArgs, parse_web_address, parse_xcp_address};

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The network file (e.g. networks/udds.toml).
    pub network: PathBuf,
    /// Step every unit in this one process instead of one process per unit.
    #[arg(long)]
    pub in_process: bool,
    /// Output directory [default: out/<network>-<vehicle>; an earlier run
    /// there is moved to out/<network>-<vehicle>.previous].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the run in --out (without it, a directory that is not empty is refused).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub o: CommonArgs,
    /// Run this unit's binary instead of the workspace's (repeatable), e.g.
    /// `--swap hvc_ecu=target/release/hvc_ecu_ecms`; or a controller from
    /// another toolchain, by its extension: an FMU (`mg2_ecu=mg2.fmu`), a C
    /// library (`mg1_ecu=libmg1.so`); also settable in the network file as
    /// `[units.UNIT] binary`, `fmu` or `library`.
    #[arg(long, value_name = "UNIT=BINARY|FMU|LIBRARY", value_parser = rig::spec::parse_swap)]
    pub swap: Vec<(bus::UnitId, PathBuf)>,
    /// Also write signals.csv.
    #[arg(long)]
    pub csv: bool,
    /// Also write the figures and report.html (as `launch report`).
    #[arg(long)]
    pub report: bool,
    /// The FTP's fuel economy: this run is its cold UDDS (the cycle must be
    /// `udds`, whole; the engine starts cold), and its bag 1 (the first
    /// 505 s, cold) and bag 3 (505 s warm) run in this process beside it,
    /// into DIR/ftp-bag1-cold and DIR/ftp-bag3-hot; the summary gains the
    /// bag-weighted figure (0.43 cold, 0.57 hot, per 40 CFR 600), each bag
    /// SOC-corrected.
    #[arg(long)]
    pub ftp: bool,
    /// Pace the ticks at 1 kHz of wall clock (as `mode = "realtime"` in the
    /// network file): a frame late by the next tick's deadline is a miss and
    /// its unit's last frame is held; the summary gives misses per unit and
    /// the tick lateness.
    #[arg(long)]
    pub realtime: bool,
    /// Inject a fault into a unit (repeatable; as `[units.UNIT] fault` in
    /// the network file): delay_us=N (hold each frame N us), drop_frac=P
    /// (drop frames with probability P; seed=N picks which), freeze_at_tick=K
    /// with freeze_ms=T (stop answering for T ms), kill_at_tick=K (SIGKILL
    /// itself), e.g. `--fault mg2_ecu.kill_at_tick=5000`.
    #[arg(long, value_name = "UNIT.KEY=VALUE", value_parser = rig::spec::parse_fault)]
    pub fault: Vec<(bus::UnitId, String, toml::Value)>,
    /// Real time: a unit missing this many deadlines in a row (while the
    /// others answer) is lost [default: the network's, else 20].
    #[arg(long, value_name = "TICKS")]
    pub lost_after: Option<u64>,
    /// Real time: every controller asks for this SCHED_FIFO priority (1..99),
    /// the plant for one more (it keeps the deadlines); where the OS does
    /// not allow it the run says so and goes on.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub priority: Option<u8>,
    /// Apply the calibration events of this file at their ticks: `[[event]]`
    /// tables of tick, unit, param, value (what a calibrated run writes to
    /// its calibration.toml, so a live-tuned run reruns bit for bit).
    #[arg(long, value_name = "FILE.toml")]
    pub calibration: Option<PathBuf>,
    /// Serve XCP on Ethernet (UDP and TCP) from the plant, for CANape,
    /// INCA or pyxcp: measure any frame field, calibrate any unit parameter
    /// (`launch a2l` writes the A2L); 127.0.0.1 unless an address is given
    /// (as `[xcp] address` in the network file).
    #[arg(long, value_name = "[ADDR:]PORT", value_parser = parse_xcp_address)]
    pub xcp: Option<String>,
    /// Watch the run in the terminal while it goes (as `launch monitor`;
    /// `q` closes the view, the run goes on); no progress bar then.
    #[arg(long)]
    pub monitor: bool,
    /// Serve the control desk in the browser while the run goes (as
    /// `launch web`): plotters, displays, sliders for the units'
    /// parameters, from a layout (--layout); on 127.0.0.1 unless an address
    /// is given (then with a token, printed). The desk closes with the run;
    /// `launch web DIR` opens the finished run.
    #[arg(long, value_name = "[ADDR:]PORT", num_args = 0..=1, default_missing_value = "8765", value_parser = parse_web_address)]
    pub web: Option<String>,
    /// The desk's layout (TOML) [default: the shipped layouts/default.toml].
    #[arg(long, value_name = "FILE.toml", requires = "web")]
    pub layout: Option<PathBuf>,
    /// Write a bus log of every tick's frames as CAN messages (repeatable),
    /// as its extension says: `.asc` (Vector ASC) or `.mf4` (ASAM MDF 4.1
    /// bus logging); `launch dbc` writes the DBC that decodes them. For
    /// BLF, convert the .asc: `python -m can.logconvert run.asc run.blf`.
    #[arg(long, value_name = "FILE")]
    pub can_log: Vec<PathBuf>,
    /// CAN FD: messages of up to 64 bytes, for --can-log and --can-server
    /// (as `launch dbc --fd`).
    #[arg(long)]
    pub can_fd: bool,
    /// Serve the frames live as CAN over the socketcand protocol (TCP; for
    /// python-can's `socketcand` interface and the tools that speak it), on
    /// 127.0.0.1 unless an address is given: every tick's messages as
    /// `launch dbc` describes them, stamped with the simulation time. A
    /// client's frame for a unit's message is applied at the next tick (and
    /// recorded in can_overrides.csv) only where the network file says
    /// `[units.UNIT] can_override = true`; else refused. A slow client never
    /// slows the run: what its queue cannot hold is dropped and counted.
    #[arg(long, value_name = "[ADDR:]PORT", value_parser = parse_web_address)]
    pub can_server: Option<String>,
    /// With --can-server: start the run once a client receives (is in raw
    /// mode), waiting at most this long [default: 30 s].
    #[arg(long, value_name = "SECONDS", num_args = 0..=1, default_missing_value = "30", requires = "can_server", value_parser = rig::spec::parse_duration)]
    pub can_wait: Option<f64>,
    /// With --xcp: hold tick 0 until a master has started its DAQ, at most
    /// this long [default: 30 s].
    #[arg(long, value_name = "SECONDS", num_args = 0..=1, default_missing_value = "30", value_parser = rig::spec::parse_duration)]
    pub xcp_wait: Option<f64>,
    /// With --xcp: lock calibration and DAQ behind seed and key, the key to
    /// a seed being its HMAC-SHA256 under this file's bytes (at least 16; a
    /// file only you can read, e.g. `head -c 32 /dev/urandom > xcp.secret;
    /// chmod 600 xcp.secret`). Needed for an address beyond 127.0.0.1 (as
    /// `[xcp] secret_file`).
    #[arg(long, value_name = "FILE")]
    pub xcp_secret: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}
