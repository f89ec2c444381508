//! `launch run` and `launch compare`.

use std::process::ExitCode;

use super::shared::{create_dir, default_out, fresh_dir, overrides, show_progress, stop_flag};
use crate::cli::{CompareArgs, RunArgs};
use rig::Failure;
use rig::spec::{Output, Overrides, RunSpec};

/// Runs a network (as processes, or in this one) and prints its summary.
pub fn run(a: RunArgs) -> Result<ExitCode, Failure> {
    let o = Overrides {
        swaps: a.swap.clone(),
        realtime: a.realtime,
        faults: a.fault.clone(),
        lost_after_misses: a.lost_after,
        rt_priority: a.priority,
        calibration: a.calibration.clone(),
        xcp: a.xcp.clone(),
        xcp_wait_s: a.xcp_wait,
        xcp_secret: a.xcp_secret.clone(),
        can_logs: a.can_log.clone(),
        can_fd: a.can_fd,
        ..overrides(&a.o, a.csv)
    };
    let o = if a.ftp { Overrides { cold_start: true, ..o } } else { o };
    let spec = RunSpec::resolve(&a.network, &o)?;
    if a.ftp {
        check_ftp(&spec)?;
    }
    let given = a.out.is_some();
    let dir = a.out.unwrap_or_else(|| default_out(&a.network, "", &spec));
    fresh_dir(&dir, given, a.force)?;
    say_record_size(&spec);
    let out = Output { dir: dir.clone(), progress: show_progress(a.quiet) && !a.monitor };
    if a.monitor && a.in_process {
        return Err(Failure::Input("--monitor watches a network of processes; leave out --in-process".into()));
    }
    if a.web.is_some() && a.in_process {
        return Err(Failure::Input("--web watches a network of processes; leave out --in-process".into()));
    }
    if a.can_server.is_some() && a.in_process {
        return Err(Failure::Input("--can-server serves a network of processes; leave out --in-process".into()));
    }
    // the desk: its layout checked and its port bound before the run starts (and the CAN server's)
    let _ = std::fs::remove_file(dir.join("run.toml"));
    let can = match &a.can_server {
        Some(addr) => Some(super::can::start_server(addr, &spec, a.can_fd, &dir, a.can_wait)?),
        None => None,
    };
    // the CAN view gets every tick: tick 0 waits for it to subscribe to the rows
    let spec = if can.is_some() { RunSpec { rows_hold_s: 5.0, ..spec } } else { spec };
    let desk = match &a.web {
        Some(addr) => Some(web_desk(addr, a.layout.as_deref(), &spec, &dir)?),
        None => None,
    };
    // the view in a thread of its own, until the run's end or `q` (a
    // run.toml left by an earlier run must not be what it watches)
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let view = a.monitor.then(|| {
        let (d, done) = (dir.clone(), done.clone());
        std::thread::spawn(move || super::shared::watch(&d, Some(&done)))
    });
    let ran = if a.in_process {
        rig::in_process::run_in_process(&spec, &out)
    } else {
        rig::supervise::run_network(&spec, &out, &stop_flag())
    };
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some(v) = view
        && let Ok(Err(e)) = v.join()
    {
        eprintln!("launch: the monitor: {e}");
    }
    let can = can.map(|c| c.finish());
    let mut summary = ran?;
    if let Some(d) = desk {
        finish_desk(d, &dir, &mut summary)?;
    }
    if let Some(c) = can {
        summary.can_server = Some(c);
        record::summary::write_json(&dir, &summary)?;
    }
    if a.ftp {
        let density = spec.vehicle.spec.engine.fuel_density_kg_per_l;
        summary.ftp = Some(ftp_bags(&a.network, &o, &dir, (&summary, density), a.quiet, a.in_process)?);
        record::summary::write_json(&dir, &summary)?;
    }
    print_run(&spec, &summary, &dir);
    if a.report {
        super::report::report(&dir, None, report::Format::Png)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// The run's summary as `launch run` prints it, with what was swapped and where everything went.
fn print_run(spec: &RunSpec, summary: &record::Summary, dir: &std::path::Path) {
    print!("{}", summary.table());
    for line in swapped_lines(spec, summary) {
        println!("  {:<12} {line}", "swapped");
    }
    println!("  {:<12} {}", "written", dir.display());
    for p in &spec.can_logs {
        println!("  {:<12} {}", "bus log", p.display());
    }
    if let Some(c) = &summary.can_server {
        println!(
            "  {:<12} {}: {} clients, {} frames sent, {} dropped, {} overrides applied, {} refused, {} malformed",
            "can server",
            c.address,
            c.clients_count,
            c.frames_sent,
            c.frames_dropped,
            c.overrides_count,
            c.refused_count,
            c.malformed_count + c.unsupported_count
        );
    }
}

#[cfg(feature = "web")]
type Desk = super::web::RunDesk;
#[cfg(not(feature = "web"))]
type Desk = ();

#[cfg(feature = "web")]
fn web_desk(
    addr: &str,
    layout: Option<&std::path::Path>,
    spec: &RunSpec,
    dir: &std::path::Path,
) -> Result<Desk, Failure> {
    super::web::RunDesk::start(addr, layout, spec, dir)
}

#[cfg(not(feature = "web"))]
fn web_desk(_: &str, _: Option<&std::path::Path>, _: &RunSpec, _: &std::path::Path) -> Result<Desk, Failure> {
    Err(Failure::Input(super::shared::without("the browser desk")))
}

#[cfg(feature = "web")]
fn finish_desk(d: Desk, dir: &std::path::Path, summary: &mut record::Summary) -> Result<(), Failure> {
    d.finish(dir, summary)
}

#[cfg(not(feature = "web"))]
fn finish_desk(_: Desk, _: &std::path::Path, _: &mut record::Summary) -> Result<(), Failure> {
    Ok(())
}

/// A record of over a quarter gigabyte is said before it is written.
fn say_record_size(spec: &RunSpec) {
    let gb = rig::spec::record_size_bytes(spec.ticks, spec.raster_ms, spec.record_csv) / 1e9;
    if spec.record && gb > 0.25 {
        eprintln!("launch: the record will take about {gb:.2} GB (a row every {} ms)", spec.raster_ms);
    }
}

/// Runs a network as it is and with units swapped; prints both side by side.
pub fn compare(a: CompareArgs) -> Result<ExitCode, Failure> {
    let o = Overrides { swaps: a.swap.clone(), ..overrides(&a.o, false) };
    let given = a.out.is_some();
    let dir = match a.out {
        Some(d) => d,
        None => default_out(&a.network, "compare-", &RunSpec::resolve(&a.network, &o)?),
    };
    fresh_dir(&dir, given, a.force)?;
    let c = rig::compare::compare(&a.network, &o, &dir, show_progress(a.quiet), &stop_flag())?;
    print!("{}", c.table());
    println!("  written      {}", dir.join("compare.json").display());
    // both runs' figures, each with the other overlaid
    super::report::report(&dir.join("swapped"), Some(&dir.join("baseline")), report::Format::Png)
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

/// `--ftp` runs the FTP: its cold UDDS must be the whole UDDS.
pub fn check_ftp(spec: &RunSpec) -> Result<(), Failure> {
    let udds = driver::Cycle::udds().map_err(|e| Failure::Input(e.to_string()))?;
    let whole = spec.ticks == (udds.duration_s() * bus::TICKS_PER_S as f64).round() as u64;
    if spec.realtime {
        return Err(Failure::Input("--ftp: the FTP's bags run in lockstep; leave out --realtime".into()));
    }
    if spec.cycle_source != "udds" || !whole {
        return Err(Failure::Input(format!(
            "--ftp: the FTP is the whole UDDS from a cold start; this run is {} over {:.1} s (give --cycle udds and no --duration)",
            spec.cycle_source,
            spec.ticks as f64 / bus::TICKS_PER_S as f64
        )));
    }
    Ok(())
}

/// Bags 1 and 3 of the FTP beside its cold UDDS (`cold`, and the fuel's
/// density), run as it was (in
/// this process, or as the network with its swaps), and the bag-weighted
/// figure.
pub fn ftp_bags(
    network: &std::path::Path,
    o: &Overrides,
    dir: &std::path::Path,
    (cold, fuel_density_kg_per_l): (&record::Summary, f64),
    quiet: bool,
    in_process: bool,
) -> Result<record::summary::Ftp, Failure> {
    let bag = |cold_start: bool, name: &str| -> Result<record::Summary, Failure> {
        let bo =
            Overrides { cycle: Some("udds".into()), duration_s: Some(FTP_BAG_S), cold_start, csv: false, ..o.clone() };
        let spec = RunSpec::resolve(network, &bo)?;
        let d = dir.join(name);
        create_dir(&d)?;
        let out = Output { dir: d, progress: show_progress(quiet) };
        if in_process {
            rig::in_process::run_in_process(&spec, &out)
        } else {
            rig::supervise::run_network(&spec, &out, &stop_flag())
        }
    };
    let bag1 = bag(true, "ftp-bag1-cold")?;
    let bag3 = bag(false, "ftp-bag3-hot")?;
    Ok(record::summary::Ftp::from_runs(&bag1, cold, &bag3, fuel_density_kg_per_l))
}

/// The FTP's first bag (cold transient) and its hot repeat: 505 s.
pub const FTP_BAG_S: f64 = 505.0;
