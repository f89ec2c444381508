//! `launch run`: resolve the network and its overrides into a [`RunSpec`],
//! and run it in one process ([`run_in_process`]) or as one process per
//! unit ([`crate::process::run_network`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Deserialize;

use bus::run::WaitStrategy;
use bus::{INTERFACE_HASH, TICK_S, TICKS_PER_S, UnitId};
use driver::Cycle;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use record::context::RunContext;
use record::mdf::FileInfo;
use record::summary::{ProcessInfo, RunInfo, write_json};
use record::{RecordOptions, Recorder, Summary, SummaryBuilder};
use vehicle::Vehicle;

use crate::Failure;
use crate::inprocess::InProcessNetwork;
use crate::network::{Network, UnitConfig};

/// Default record raster.
pub const DEFAULT_RASTER_MS: u64 = 10;
pub const DEFAULT_STALL_TIMEOUT_S: f64 = 10.0;
/// How long a unit may take to announce itself after it is started (a unit
/// of this project takes milliseconds).
pub const DEFAULT_ANNOUNCE_TIMEOUT_S: f64 = 5.0;

/// What to run, after the network file and the command line are combined.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub network_path: PathBuf,
    pub vehicle: Vehicle,
    pub vehicle_path: PathBuf,
    pub cycle: Cycle,
    /// `udds` or the cycle file's path, as the units load it.
    pub cycle_source: String,
    pub initial_soc_frac: f64,
    pub ticks: u64,
    pub raster_ms: u64,
    pub record_csv: bool,
    pub wait: WaitStrategy,
    pub stall_timeout_s: f64,
    pub announce_timeout_s: f64,
    pub units: BTreeMap<UnitId, UnitConfig>,
    /// Write record.mf4 (a latency measurement turns it off).
    pub record: bool,
    /// Units record timestamps of this many ticks (0: off).
    pub latency_probe_ticks: u64,
    /// CPUs each unit pins itself to (none: unpinned).
    pub cpus: BTreeMap<UnitId, Vec<usize>>,
    /// The plant ends the run early after this much wall time.
    pub max_wall_s: Option<f64>,
    /// Paced at 1 kHz of wall clock (`mode = "realtime"`, `--realtime`).
    pub realtime: bool,
    /// Real time: consecutive misses that make a unit lost.
    pub lost_after_misses: u64,
    /// Real time: the SCHED_FIFO priority every unit asks for.
    pub rt_priority: Option<u8>,
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub vehicle: Option<PathBuf>,
    pub cycle: Option<String>,
    pub duration_s: Option<f64>,
    pub raster_ms: Option<u64>,
    pub initial_soc_frac: Option<f64>,
    pub spin_us: Option<u32>,
    pub csv: bool,
    /// `--swap UNIT=BINARY`: these units run these binaries.
    pub swaps: Vec<(UnitId, PathBuf)>,
    /// `--realtime`.
    pub realtime: bool,
    /// `--fault UNIT.KEY=VALUE`.
    pub faults: Vec<(UnitId, String, toml::Value)>,
    /// `--lost-after N`.
    pub lost_after_misses: Option<u64>,
    /// `--priority N`.
    pub rt_priority: Option<u8>,
}

/// Parses `UNIT.KEY=VALUE`, a fault a unit injects (see [`bus::run::FaultSpec`]).
pub fn parse_fault(s: &str) -> Result<(UnitId, String, toml::Value), String> {
    let example = "e.g. mg2_ecu.kill_at_tick=5000, hvc_ecu.delay_us=300, mg1_ecu.drop_frac=0.01";
    let Some((lhs, value)) = s.split_once('=') else {
        return Err(format!("`{s}`: expected UNIT.KEY=VALUE, {example}"));
    };
    let Some((unit, key)) = lhs.trim().split_once('.') else {
        return Err(format!("`{s}`: expected UNIT.KEY=VALUE, {example}"));
    };
    let Some(u) = UnitId::from_name(unit) else {
        let known = UnitId::ALL[1..].iter().map(|u| u.name()).collect::<Vec<_>>().join(", ");
        return Err(format!("`{unit}` is not a unit; faults go into one of {known}"));
    };
    if u == UnitId::Plant {
        return Err("the plant holds the run's clock; faults go into a controller".into());
    }
    let v = value.trim();
    let value = if let Ok(i) = v.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(f) = v.parse::<f64>() {
        toml::Value::Float(f)
    } else {
        return Err(format!("`{s}`: the value `{v}` is not a number"));
    };
    Ok((u, key.trim().to_string(), value))
}

/// A unit's faults with `KEY = VALUE` set; `Err` names the key.
fn with_fault(f: &bus::run::FaultSpec, key: &str, value: &toml::Value) -> Result<bus::run::FaultSpec, String> {
    let mut t = toml::Table::try_from(f).map_err(|e| e.to_string())?;
    t.insert(key.to_string(), value.clone());
    bus::run::FaultSpec::deserialize(toml::Value::Table(t))
        .map_err(|e| e.message().split_whitespace().collect::<Vec<_>>().join(" "))
}

/// Parses `UNIT=BINARY` (a controller's name and a path).
pub fn parse_swap(s: &str) -> Result<(UnitId, PathBuf), String> {
    let known = || UnitId::ALL[1..].iter().map(|u| u.name()).collect::<Vec<_>>().join(", ");
    let Some((unit, binary)) = s.split_once('=') else {
        return Err(format!("`{s}`: expected UNIT=BINARY, e.g. hvc_ecu=target/release/hvc_ecu_ecms"));
    };
    let Some(u) = UnitId::from_name(unit.trim()) else {
        return Err(format!("`{unit}` is not a unit; the units that can be swapped are {}", known()));
    };
    if u == UnitId::Plant {
        return Err(format!(
            "the plant cannot be swapped: it is the simulator every ECU is checked against; swap one of {}",
            known()
        ));
    }
    if binary.trim().is_empty() {
        return Err(format!("`{s}`: no binary after `=`"));
    }
    Ok((u, PathBuf::from(binary.trim())))
}

impl RunSpec {
    pub fn resolve(network: &Path, o: &Overrides) -> Result<RunSpec, Failure> {
        let net = Network::load(network).map_err(|e| Failure::Input(e.to_string()))?;
        let vehicle_path = o.vehicle.clone().unwrap_or_else(|| net.vehicle_path.clone());
        let vehicle = Vehicle::load(&vehicle_path).map_err(|e| Failure::Input(e.to_string()))?;
        let cycle_name = o.cycle.clone().unwrap_or_else(|| net.cycle.clone());
        let cycle = Cycle::by_name_or_path(&cycle_name).map_err(|e| Failure::Input(e.to_string()))?;
        let duration_s = o.duration_s.or(net.file.duration_s).unwrap_or_else(|| cycle.duration_s());
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(Failure::Input(format!("--duration {duration_s}: must be a positive number of seconds")));
        }
        let raster_ms = o.raster_ms.or(net.file.raster_ms).unwrap_or(DEFAULT_RASTER_MS);
        if raster_ms == 0 {
            return Err(Failure::Input("--raster-ms 0: must be at least 1 (1 records every tick)".into()));
        }
        let initial_soc_frac = o.initial_soc_frac.unwrap_or(net.file.initial_soc_frac);
        let b = &vehicle.spec.battery;
        if !(initial_soc_frac.is_finite() && initial_soc_frac > b.soc_min_frac && initial_soc_frac < b.soc_max_frac) {
            return Err(Failure::Input(format!(
                "initial SOC {initial_soc_frac}: must be inside the battery's window of {} ({} to {})",
                vehicle.source.display(),
                b.soc_min_frac,
                b.soc_max_frac
            )));
        }
        let mut units = net.units.clone();
        let mut swapped = Vec::new();
        for (u, path) in &o.swaps {
            if swapped.contains(u) {
                return Err(Failure::Input(format!("--swap {}: given twice", u.name())));
            }
            swapped.push(*u);
            crate::process::check_binary(*u, path, false)?;
            if let Some(c) = units.get_mut(u) {
                c.binary = Some(path.clone());
            }
        }
        let realtime = o.realtime || net.file.mode == crate::network::Mode::Realtime;
        for (u, key, value) in &o.faults {
            let c = units.get_mut(u).ok_or_else(|| Failure::Input(format!("no unit {}", u.name())))?;
            c.fault = with_fault(&c.fault, key, value)
                .map_err(|e| Failure::Input(format!("--fault {}.{key}: {e}", u.name())))?;
        }
        for (u, c) in &units {
            c.fault.validate().map_err(|e| Failure::Input(format!("{}'s fault: {e}", u.name())))?;
        }
        for (u, c) in &units {
            if realtime {
                break;
            }
            if c.fault.drop_frac > 0.0 {
                return Err(Failure::Input(format!(
                    "{}: dropping frames needs a real-time run (mode = \"realtime\" or --realtime): in lockstep the plant waits for every frame",
                    u.name()
                )));
            }
            if c.restart != crate::network::Restart::Never {
                return Err(Failure::Input(format!(
                    "{}: restart = \"on-failure\" needs a real-time run (mode = \"realtime\" or --realtime): in lockstep a unit that ends ends the run",
                    u.name()
                )));
            }
        }
        if o.lost_after_misses == Some(0) {
            return Err(Failure::Input("--lost-after 0: at least 1".into()));
        }
        let cpus = units.iter().filter(|(_, c)| !c.cpus.is_empty()).map(|(u, c)| (*u, c.cpus.clone())).collect();
        let mut wait = net.file.wait;
        if let Some(s) = o.spin_us {
            wait.spin_us = s;
        }
        let spec = RunSpec {
            network_path: network.to_path_buf(),
            ticks: (duration_s * TICKS_PER_S as f64).round() as u64,
            raster_ms,
            record_csv: o.csv || net.file.record_csv,
            wait,
            stall_timeout_s: net.file.timeouts.stall_s.unwrap_or(DEFAULT_STALL_TIMEOUT_S),
            announce_timeout_s: net.file.timeouts.announce_s.unwrap_or(DEFAULT_ANNOUNCE_TIMEOUT_S),
            units,
            record: true,
            latency_probe_ticks: 0,
            cpus,
            max_wall_s: None,
            realtime,
            lost_after_misses: o
                .lost_after_misses
                .or(net.file.realtime.lost_after_misses)
                .unwrap_or(bus::run::DEFAULT_LOST_AFTER_MISSES),
            rt_priority: o.rt_priority.or(net.file.realtime.priority),
            vehicle,
            vehicle_path,
            cycle,
            cycle_source: cycle_name,
            initial_soc_frac,
        };
        // the parameters are checked here, before anything starts; a unit of
        // another build checks its own (it may take other ones)
        let mut params = spec.params();
        for (u, _) in spec.swapped() {
            params.insert(u, toml::Table::new());
        }
        InProcessNetwork::with_params(&spec.vehicle, spec.cycle.clone(), spec.initial_soc_frac, &params)
            .map_err(|e| Failure::Input(format!("{}: {e}", network.display())))?;
        Ok(spec)
    }

    /// The units that run another binary than the workspace's build.
    pub fn swapped(&self) -> Vec<(UnitId, PathBuf)> {
        self.units.iter().filter_map(|(u, c)| c.binary.clone().map(|b| (*u, b))).collect()
    }

    /// Every unit's parameters.
    pub fn params(&self) -> BTreeMap<UnitId, toml::Table> {
        self.units.iter().map(|(u, c)| (*u, c.params.clone())).collect()
    }

    /// The network built in this process, with the network file's parameters.
    pub fn network(&self) -> Result<InProcessNetwork, String> {
        InProcessNetwork::with_params(&self.vehicle, self.cycle.clone(), self.initial_soc_frac, &self.params())
    }
}

/// Where a run writes, and how loud it is.
#[derive(Debug, Clone)]
pub struct Output {
    pub dir: PathBuf,
    pub progress: bool,
}

/// The record options of a run.
pub fn record_options(spec: &RunSpec, dir: &Path, mode: &str) -> Result<RecordOptions, Failure> {
    let params = spec.units.iter().map(|(u, c)| (u.name().to_string(), c.params.clone())).collect();
    let context = RunContext::gather(
        &spec.vehicle_path,
        &spec.cycle_source,
        spec.initial_soc_frac,
        spec.raster_ms,
        spec.ticks,
        params,
    )?;
    Ok(RecordOptions {
        dir: dir.to_path_buf(),
        raster_ms: spec.raster_ms,
        mdf: spec.record,
        csv: spec.record_csv,
        info: FileInfo {
            comment: format!(
                "vehicle {}, cycle {}, network {}, {mode}",
                spec.vehicle.name(),
                spec.cycle.name,
                spec.network_path.display()
            ),
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            properties: vec![context.property()?],
        },
    })
}

/// Runs the network in one process and writes `summary.json` and
/// `record.mf4` (and `signals.csv`) to the output directory.
pub fn run_in_process(spec: &RunSpec, out: &Output) -> Result<Summary, Failure> {
    if spec.realtime {
        return Err(Failure::Input(
            "a real-time run paces the units' processes at 1 kHz; run it as a network (without --in-process)".into(),
        ));
    }
    if let Some((u, b)) = spec.swapped().first() {
        return Err(Failure::Input(format!(
            "{} runs {}, another build: one process steps only this build's units; run it as a network (without --in-process)",
            u.name(),
            b.display()
        )));
    }
    let mut recorder = Recorder::create(&record_options(spec, &out.dir, "in one process")?)?;
    let mut net = spec.network().map_err(Failure::Input)?;
    let mut summary = SummaryBuilder::new(spec.cycle.clone(), net.plant.sensors());
    let bar = progress_bar(spec.ticks, out.progress);
    let started = Instant::now();
    const REPORT_EVERY: u64 = 1 << 14;
    for k in 0..spec.ticks {
        let row = net.tick();
        summary.observe(row);
        recorder.observe(row)?;
        if k % REPORT_EVERY == 0 {
            update_bar(&bar, k, started);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    recorder.finish()?;
    let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "launch".into());
    // every unit is this workspace's build of it, stepped inside `launch`
    let processes = UnitId::ALL
        .iter()
        .map(|u| {
            let build = format!("{} {} (in launch)", u.name(), env!("CARGO_PKG_VERSION"));
            ProcessInfo::of(*u, std::process::id(), &exe, &build, INTERFACE_HASH)
        })
        .collect();
    let info = RunInfo {
        mode: "in_process".into(),
        wait: "none (one process)".into(),
        network: spec.network_path.display().to_string(),
        processes,
    };
    let summary = summary.finish(net.plant.sensors(), net.plant.audit(), &spec.vehicle, &info, wall);
    write_json(&out.dir, &summary)?;
    Ok(summary)
}

pub fn progress_bar(ticks: u64, show: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(ticks),
        if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {msg}") {
        bar.set_style(style);
    }
    bar
}

pub fn update_bar(bar: &ProgressBar, k: u64, started: Instant) {
    let wall = started.elapsed().as_secs_f64();
    let sim = k as f64 * TICK_S;
    let total = bar.length().unwrap_or(k.max(1)) as f64 * TICK_S;
    let rtf = if wall > 0.0 { sim / wall } else { 0.0 };
    let eta = if rtf > 0.0 { (total - sim) / rtf } else { 0.0 };
    bar.set_position(k);
    bar.set_message(format!("{sim:.0}/{total:.0} s simulated, {rtf:.0}x real time, ETA {eta:.1} s"));
}
