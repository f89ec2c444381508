//! `launch run`: resolve the network and its overrides, run, record, summarise.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use bus::{TICK_S, TICKS_PER_S};
use driver::Cycle;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use vehicle::Vehicle;

use crate::Failure;
use crate::inprocess::InProcessNetwork;
use crate::network::Network;
use crate::record::CsvRecorder;
use crate::summary::{Summary, SummaryBuilder};

/// Default record raster.
pub const DEFAULT_RASTER_MS: u64 = 10;

/// What to run, after the network file and the command line are combined.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub network_path: PathBuf,
    pub vehicle: Vehicle,
    pub cycle: Cycle,
    pub initial_soc_frac: f64,
    pub ticks: u64,
    pub raster_ms: u64,
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub vehicle: Option<PathBuf>,
    pub cycle: Option<String>,
    pub duration_s: Option<f64>,
    pub raster_ms: Option<u64>,
    pub initial_soc_frac: Option<f64>,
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
        Ok(RunSpec {
            network_path: network.to_path_buf(),
            vehicle,
            cycle,
            initial_soc_frac,
            ticks: (duration_s * TICKS_PER_S as f64).round() as u64,
            raster_ms,
        })
    }
}

/// Where a run writes, and how loud it is.
#[derive(Debug, Clone)]
pub struct Output {
    pub dir: PathBuf,
    pub csv: bool,
    pub progress: bool,
}

/// Runs the network in one process and writes `summary.json` (and
/// `signals.csv`) to the output directory.
pub fn run_in_process(spec: &RunSpec, out: &Output) -> Result<Summary, Failure> {
    std::fs::create_dir_all(&out.dir).with_context(|| format!("creating {}", out.dir.display()))?;
    let mut recorder = if out.csv { Some(CsvRecorder::create(&out.dir.join("signals.csv"))?) } else { None };
    let mut net = InProcessNetwork::new(&spec.vehicle, spec.cycle.clone(), spec.initial_soc_frac);
    let mut summary = SummaryBuilder::new(spec.cycle.clone(), net.plant.sensors());
    let bar = progress_bar(spec.ticks, out.progress);
    let started = Instant::now();
    const REPORT_EVERY: u64 = 1 << 14;
    for k in 0..spec.ticks {
        let row = net.tick();
        summary.observe(row);
        if k % spec.raster_ms == 0
            && let Some(r) = recorder.as_mut()
        {
            r.push(row)?;
        }
        if k % REPORT_EVERY == 0 {
            update_bar(&bar, k, started);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(r) = recorder {
        r.finish()?;
    }
    let summary = summary.finish(
        net.plant.sensors(),
        net.plant.audit(),
        &spec.vehicle,
        "in_process",
        &spec.network_path.display().to_string(),
        wall,
    );
    let json = serde_json::to_string_pretty(&summary).context("serialising the summary")?;
    let path = out.dir.join("summary.json");
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    Ok(summary)
}

fn progress_bar(ticks: u64, show: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(ticks),
        if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {msg}") {
        bar.set_style(style);
    }
    bar
}

fn update_bar(bar: &ProgressBar, k: u64, started: Instant) {
    let wall = started.elapsed().as_secs_f64();
    let sim = k as f64 * TICK_S;
    let total = bar.length().unwrap_or(k.max(1)) as f64 * TICK_S;
    let rtf = if wall > 0.0 { sim / wall } else { 0.0 };
    let eta = if rtf > 0.0 { (total - sim) / rtf } else { 0.0 };
    bar.set_position(k);
    bar.set_message(format!("{sim:.0}/{total:.0} s simulated, {rtf:.0}x real time, ETA {eta:.1} s"));
}
