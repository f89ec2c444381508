//! `launch bench network`, `launch bench latency`, and the far end of a
//! latency ping-pong (`launch bench-peer`, internal).

use std::path::PathBuf;
use std::process::ExitCode;

use super::shared::{overrides, show_progress, stop_flag};
use crate::cli::{CommonArgs, LatencyArgs};
use rig::Failure;
use rig::spec::{Output, Overrides, RunSpec};

mod daq;

fn network_file(network: Option<PathBuf>) -> PathBuf {
    network.unwrap_or_else(|| PathBuf::from("networks/udds.toml"))
}

/// `launch bench realtime`: the network's lateness against the bare
/// deadline loop's, in rounds.
pub fn realtime(
    network: Option<PathBuf>,
    (rounds, seconds): (u32, f64),
    json: Option<PathBuf>,
    web: bool,
) -> Result<ExitCode, Failure> {
    let network = network.unwrap_or_else(|| PathBuf::from("networks/udds-realtime.toml"));
    let o = Overrides { duration_s: Some(seconds), realtime: true, ..Overrides::default() };
    let spec = RunSpec::resolve(&network, &o)?;
    let watched = |spec: &RunSpec, out: &Output, stop: &std::sync::Arc<std::sync::atomic::AtomicBool>| {
        watched_network(spec, out, stop, 20).map(|w| w.summary)
    };
    let watched: Option<rig::latency::realtime::Runner<'_>> = if web { Some(&watched) } else { None };
    let b = rig::latency::realtime::run(&network, &spec, (rounds, seconds), &stop_flag(), watched)?;
    rig::latency::realtime::print(&b);
    if let Some(p) = json {
        let text = serde_json::to_string_pretty(&b).map_err(|e| Failure::runtime(e.to_string()))?;
        std::fs::write(&p, text).map_err(|e| Failure::runtime(format!("writing {}: {e}", p.display())))?;
        println!("  written to {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Each layout's wall times, one a run.
#[derive(Default)]
struct Walls {
    inproc: Vec<f64>,
    net: Vec<f64>,
    /// With --xcp: a plain run after each DAQ run.
    net_after: Vec<f64>,
    net_rust: Vec<f64>,
    bare: Vec<f64>,
    with_xcp: Vec<f64>,
    /// Each XCP run's waits on the slave's queue: (count, seconds).
    xcp_waits: Vec<(u64, f64)>,
    /// With --xcp: a run of DAQ sessions coming and going a round.
    xcp_sessions: Vec<daq::Sessions>,
    with_web: Vec<f64>,
    /// What each run's page took (with --web).
    pages: Vec<String>,
}

/// Wall time and ticks/s: in one process, as six processes, and as the
/// bare six-process tick loop.
pub fn network(
    network: Option<PathBuf>,
    o: CommonArgs,
    runs: u32,
    (xcp, web): (Option<u32>, Option<u32>),
) -> Result<ExitCode, Failure> {
    let network = network_file(network);
    let spec = RunSpec::resolve(&network, &overrides(&o, false))?;
    let base = std::env::temp_dir().join(format!("launch-bench-{}", std::process::id()));
    // removed however the measurement ends
    struct Scratch(PathBuf);
    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    let _scratch = Scratch(base.clone());
    let runs = runs.max(1);
    // a foreign unit (an FMU, a library, a script) is measured against the
    // workspace's own build of it, in the same rounds
    let foreign: Vec<String> = spec
        .units
        .iter()
        .filter_map(|(u, c)| {
            c.foreign.as_ref().map(|f| format!("{} = {} {}", u.name(), f.kind.name(), f.path.display()))
        })
        .collect();
    let rust = (!foreign.is_empty()).then(|| spec.without_foreign());
    let w = measure(&spec, rust.as_ref(), &base, runs, (xcp, web))?;
    let _ = std::fs::remove_dir_all(&base);
    println!(
        "network {} ({}, {} ticks), wait: {}, {} run(s), minimum wall time from tick 0",
        network.display(),
        spec.vehicle.name(),
        spec.ticks,
        spec.wait.describe(),
        runs
    );
    for f in &foreign {
        println!("  foreign: {f}");
    }
    print_walls(&w, spec.ticks as f64, rust.is_some(), (xcp, web));
    Ok(ExitCode::SUCCESS)
}

/// `runs` rounds of each layout, interleaved, into `base`.
fn measure(
    spec: &RunSpec,
    rust: Option<&RunSpec>,
    base: &std::path::Path,
    runs: u32,
    (xcp, web): (Option<u32>, Option<u32>),
) -> Result<Walls, Failure> {
    let stop = stop_flag();
    let mut w = Walls::default();
    for r in 0..runs {
        let out = |name: &str| -> Result<Output, Failure> {
            let o = Output { dir: base.join(format!("{name}-{r}")), progress: false };
            std::fs::create_dir_all(&o.dir).map_err(|e| Failure::Runtime(e.into()))?;
            Ok(o)
        };
        w.inproc.push(rig::in_process::run_in_process(rust.unwrap_or(spec), &out("in-process")?)?.wall_time_s);
        w.net.push(rig::supervise::run_network(spec, &out("network")?, &stop)?.wall_time_s);
        // the network with the DAQ between two plain runs, measured against
        // their mean: the machine's drift, and what a run leaves to the next,
        // fall on both sides of it alike
        if let Some(n) = xcp {
            let (wall, waits) = daq::network_with_daq(spec, &out("xcp")?, &stop, n as usize)?;
            w.with_xcp.push(wall);
            w.xcp_waits.push(waits);
            w.net_after.push(rig::supervise::run_network(spec, &out("network-after")?, &stop)?.wall_time_s);
            w.xcp_sessions.push(daq::network_with_sessions(spec, &out("xcp-sessions")?, &stop, n as usize)?);
        }
        if let Some(rust) = rust {
            w.net_rust.push(rig::supervise::run_network(rust, &out("network-rust")?, &stop)?.wall_time_s);
        }
        w.bare.push(rig::supervise::run_bare(spec, &out("bare")?, &stop)?);
        if let Some(n) = xcp {
            // a second run of sessions, apart from the first: twice the
            // comparisons, in another of the VM's spells
            w.xcp_sessions.push(daq::network_with_sessions(spec, &out("xcp-sessions-2")?, &stop, n as usize)?);
        }
        if let Some(n) = web {
            let watched = watched_network(spec, &out("web")?, &stop, n as usize)?;
            w.with_web.push(watched.summary.wall_time_s);
            w.pages.push(watched.page);
        }
    }
    Ok(w)
}

/// The table: each layout's minimum wall time, and the ratios and costs.
fn print_walls(w: &Walls, ticks: f64, rust: bool, (xcp, web): (Option<u32>, Option<u32>)) {
    let row = |what: &str, t: f64| {
        println!("  {what:<28} {t:8.3} s  {:>9.0} ticks/s  {:>7.0}x real time", ticks / t, ticks / 1000.0 / t);
    };
    row(if rust { "in one process (Rust units)" } else { "in one process" }, minimum(&w.inproc));
    let nets: Vec<f64> = w.net.iter().chain(&w.net_after).copied().collect();
    row("6 processes, lockstep", minimum(&nets));
    if rust {
        row("6 processes, Rust units", minimum(&w.net_rust));
    }
    row("bare 6-process tick loop", minimum(&w.bare));
    if rust {
        println!(
            "  foreign / Rust units           {:8.2}  (lockstep wall time, 6 processes)",
            minimum(&w.net) / minimum(&w.net_rust)
        );
    }
    if let Some(n) = xcp {
        row(&format!("6 processes + XCP DAQ of {n}"), minimum(&w.with_xcp));
    }
    if let Some(n) = web {
        row(&format!("6 processes + desk, {n} signals"), minimum(&w.with_web));
    }
    println!("  network / bare loop        {:8.2}", minimum(&nets) / minimum(&w.bare));
    if xcp.is_some() {
        print_xcp(w, &nets);
    }
    if web.is_some() {
        let cost = 1.0 - minimum(&w.net) / minimum(&w.with_web);
        println!(
            "  desk cost                  {:8.1} % of the lockstep rate (a page, every tick plotted)",
            100.0 * cost
        );
        let (median, shown) = paired_costs(&w.net, &w.with_web);
        println!("  desk cost, run by run      {median:8.1} % median of [{shown}]");
        for p in &w.pages {
            println!("  {p}");
        }
    }
}

/// The least of `v` (infinity if empty).
fn minimum(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// The DAQ's costs: within runs of sessions, and of whole runs.
fn print_xcp(w: &Walls, nets: &[f64]) {
    let sessions: Vec<String> = w.xcp_sessions.iter().map(|s| s.count.to_string()).collect();
    let mut all: Vec<f64> = w.xcp_sessions.iter().flat_map(|s| s.costs_pct.iter().copied()).collect();
    all.sort_by(f64::total_cmp);
    let q = |f: f64| quantile(&all, f);
    if all.is_empty() {
        println!(
            "  XCP DAQ cost                    -    (the run is too short for spans with and without a DAQ: --duration 60 or more)"
        );
    } else {
        println!(
            "  XCP DAQ cost               {:8.1} % of the lockstep rate (within runs: each DAQ's ticks against those with no master either side; the mean of {})",
            mean(&all),
            all.len()
        );
        println!(
            "                             median {:.1} %, half of them from {:.1} to {:.1} %",
            q(0.5),
            q(0.25),
            q(0.75)
        );
        let means: Vec<f64> =
            w.xcp_sessions.iter().filter(|s| !s.costs_pct.is_empty()).map(|s| mean(&s.costs_pct)).collect();
        let (_, shown) = median_of(means);
        println!(
            "  XCP DAQ cost, run by run   [{shown}] % (means); {} sessions a run, every tick of each sampled once, in order",
            sessions.join(", ")
        );
    }
    let around: Vec<f64> = w.net.iter().zip(&w.net_after).map(|(a, b)| 0.5 * (a + b)).collect();
    let (median, shown) = paired_costs(&around, &w.with_xcp);
    println!("  XCP DAQ cost, whole runs   {median:8.1} % median of the rounds (every tick sampled)");
    let cost = 1.0 - minimum(nets) / minimum(&w.with_xcp);
    println!("  XCP DAQ cost, round by round [{shown}] %; minimum against minimum {:.1} %", 100.0 * cost);
    println!(
        "                             (a round: the DAQ's run against the mean of the plain runs before and after it)"
    );
    let waits: Vec<String> = w.xcp_waits.iter().map(|(n, s)| format!("{n} ({:.0} ms)", 1e3 * s)).collect();
    println!("  plant waited for the slave {} (times a run, and how long in all)", waits.join(", "));
}

/// Each run's cost of `with` against the plain network of the same round
/// (run next to it, or the mean of the two around it: less of the
/// machine's drift): their median, and all of them sorted.
fn paired_costs(net: &[f64], with: &[f64]) -> (f64, String) {
    median_of(net.iter().zip(with).map(|(n, v)| 100.0 * (1.0 - n / v)).collect())
}

/// The mean of `v` (NaN if empty).
fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The `f` quantile of `sorted` (the nearest rank; NaN if empty).
fn quantile(sorted: &[f64], f: f64) -> f64 {
    let last = sorted.len().saturating_sub(1);
    sorted.get((last as f64 * f).round() as usize).copied().unwrap_or(f64::NAN)
}

/// Costs, %: their median, and all of them sorted (one decimal).
fn median_of(mut costs: Vec<f64>) -> (f64, String) {
    costs.sort_by(f64::total_cmp);
    let shown: Vec<String> = costs.iter().map(|c| format!("{c:.1}")).collect();
    (quantile(&costs, 0.5), shown.join(", "))
}

/// A network run with the desk serving a page that plots `n` signals.
struct Watched {
    summary: record::Summary,
    /// What the page took and the desk dropped, for the table.
    page: String,
}

#[cfg(feature = "web")]
fn watched_network(
    spec: &RunSpec,
    out: &Output,
    stop: &std::sync::Arc<std::sync::atomic::AtomicBool>,
    n: usize,
) -> Result<Watched, Failure> {
    let (summary, page) = super::web::watched_network(spec, out, stop, n)?;
    Ok(Watched { summary, page })
}

#[cfg(not(feature = "web"))]
fn watched_network(
    _: &RunSpec,
    _: &Output,
    _: &std::sync::Arc<std::sync::atomic::AtomicBool>,
    _: usize,
) -> Result<Watched, Failure> {
    Err(Failure::Input(super::shared::without("the browser desk")))
}

/// Inter-process latency on the network's own frames, with its baselines.
pub fn latency(a: LatencyArgs) -> Result<ExitCode, Failure> {
    let LatencyArgs { network, out, samples, matrix, budget_s, spin_us } = a;
    let network = network_file(network);
    let spec = RunSpec::resolve(&network, &Overrides { spin_us, ..Overrides::default() })?;
    let opts = rig::latency::LatencyOptions {
        samples: samples as usize,
        matrix,
        budget: std::time::Duration::from_secs_f64(budget_s.unwrap_or(if matrix { 4.0 } else { 10.0 })),
    };
    let t0 = std::time::Instant::now();
    let show = show_progress(false);
    let ms = rig::latency::measure(&spec, &opts, &mut |what| {
        if show {
            eprintln!("  measuring {what} ({:.0} s)", t0.elapsed().as_secs_f64());
        }
    })?;
    println!(
        "latency on {} ({} CPUs here), {} samples per measurement, {:.0} s",
        network.display(),
        transport::clock::available_cpus().len(),
        samples,
        t0.elapsed().as_secs_f64()
    );
    print!("{}", rig::latency::table(&ms));
    print!("{}", rig::latency::explain(&ms));
    if let Some(path) = out {
        let json = serde_json::to_string_pretty(&ms).map_err(|e| Failure::Runtime(e.into()))?;
        std::fs::write(&path, json + "\n")
            .map_err(|e| Failure::Input(format!("cannot write {}: {e}", path.display())))?;
        println!("written {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The far end of a ping-pong: `iox --prefix P` or `uds --dir D`.
pub fn peer(
    kind: &str,
    prefix: Option<String>,
    spin_us: u32,
    busy_poll: bool,
    dir: Option<PathBuf>,
    cpus: &str,
) -> ExitCode {
    let cpus: Vec<usize> = cpus.split(',').filter(|s| !s.is_empty()).filter_map(|s| s.parse().ok()).collect();
    if let Err(e) = transport::clock::pin(&cpus) {
        tracing::error!("{e}");
        return ExitCode::from(2);
    }
    let r = match (kind, prefix, dir) {
        ("iox", Some(p), _) => {
            rig::latency::baselines::iox_peer(&p, transport::run::WaitStrategy { spin_us, busy_poll })
                .map_err(|e| e.to_string())
        }
        ("uds", _, Some(d)) => rig::latency::baselines::uds_peer(&d).map_err(|e| format!("{e:#}")),
        _ => Err("usage: bench-peer iox --prefix P | bench-peer uds --dir D".to_string()),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_take_the_nearest_rank_and_the_median_the_upper_middle() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!((quantile(&v, 0.0), quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 1.0)), (1.0, 2.0, 3.0, 4.0));
        assert_eq!(median_of(vec![4.0, 1.0, 3.0, 2.0]), (3.0, "1.0, 2.0, 3.0, 4.0".to_string()));
        assert!(quantile(&[], 0.5).is_nan());
    }
}
