//! The `plant` unit: the vehicle plant as its own process, holding the
//! network's lockstep barrier. Because it sees every frame of every tick it
//! also records the run (`record.mf4`, optionally `signals.csv`) and writes
//! its summary (`summary.json`) into the run's output directory, as a HIL
//! simulator's recorder would.
//!
//! `plant --run RUN.toml`; prints `ready` on stdout once its ports exist;
//! exit statuses in `transport::unit`.

use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use bus::{INTERFACE_HASH, UnitId};
use record::run::{RecordSetup, RunRecord};
use record::summary::{ProcessInfo, RealtimeSummary, RunInfo, write_json};
use transport::calibration::{CalEvent, CalTable, Schedule};
use transport::run::RunFile;
use transport::unit::{EXIT_INPUT, EXIT_RUNTIME, exit_code, identity, load_run};
use transport::xcp::XcpServer;
use transport::{NetError, NetSettings, PlantEnd, PlantExtras, run_plant_ext};

const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

fn main() -> ExitCode {
    let run = match load_run(UnitId::Plant, BUILD) {
        Ok(r) => r,
        Err(code) => return code,
    };
    match go(&run) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, msg)) => {
            tracing::error!("{msg}");
            // and to the launcher, which reads this pipe: the log may be on a full disk
            let _ = writeln!(std::io::stdout(), "error: {msg}").and_then(|_| std::io::stdout().flush());
            ExitCode::from(code)
        }
    }
}

fn go(run: &RunFile) -> Result<(), (u8, String)> {
    let input = |e: String| (EXIT_INPUT, e);
    let runtime = |e: anyhow::Error| (EXIT_RUNTIME, format!("{e:#}"));
    let v = vehicle::Vehicle::load(&run.vehicle).map_err(|e| input(e.to_string()))?;
    let cycle = driver::Cycle::by_name_or_path(&run.cycle).map_err(|e| input(e.to_string()))?;
    let tuning: plant::PlantTuning = input::params(UnitId::Plant.name(), &run.params(UnitId::Plant)).map_err(input)?;
    let mut p = plant::Plant::tuned(&v, run.initial_soc_frac, &tuning);
    let setup = RecordSetup {
        dir: run.out_dir.clone(),
        vehicle_path: run.vehicle.clone(),
        vehicle_name: v.name().to_string(),
        cycle_source: run.cycle.clone(),
        initial_soc_frac: run.initial_soc_frac,
        raster_ms: run.raster_ms,
        ticks: run.ticks,
        params: run.units.iter().map(|(u, r)| (u.clone(), r.params.clone())).collect(),
        mdf: run.record_mdf,
        csv: run.record_csv,
        network: run.network.clone(),
        how: format!("lockstep ({})", run.wait.describe()),
        characteristics: run.characteristics.iter().map(|c| (c.full_name(), c.value)).collect(),
    };
    let table = CalTable::new(run.characteristics.clone());
    let planned: Vec<CalEvent> =
        run.calibration.iter().map(|e| table.event(e)).collect::<Result<_, _>>().map_err(input)?;
    let (mut xcp, live) = match &run.xcp {
        Some(cfg) => {
            let (server, rx) = XcpServer::start(cfg, run.characteristics.clone()).map_err(|e| input(e.to_string()))?;
            (Some(server), Some(rx))
        }
        None => (None, None),
    };
    let tap = xcp.as_mut().map(|x| x as &mut dyn transport::Tap);
    let extras = PlantExtras { schedule: Schedule::new(planned, live), tap, names: table.clone() };
    let mut rec = RunRecord::start(&setup, cycle, p.sensors()).map_err(runtime)?;
    let mut started: Option<Instant> = None;
    let ready = || {
        println!("ready");
        let _ = std::io::stdout().flush();
    };
    let net = NetSettings::from_run(run);
    let end = run_plant_ext::<transport::Ipc, _>(&mut p, &net, run.ticks, bus::ALL_LIVE, extras, ready, |row, cal| {
        started.get_or_insert_with(Instant::now);
        if !cal.is_empty() {
            let entries: Vec<_> = cal.iter().map(|e| table.entry(e)).collect();
            rec.calibrated(&entries).map_err(|e| NetError::Protocol(format!("recording: {e:#}")))?;
        }
        rec.observe(row).map_err(|e| NetError::Protocol(format!("recording: {e:#}")))
    });
    let ran = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    let xcp = xcp.map(xcp_summary);
    // whatever happened, what was recorded is written out
    let (closed, summary) = rec.close();
    let end = end.map_err(|e| (exit_code(&e), e.to_string()))?;
    closed.map_err(runtime)?;
    let wall = match &end {
        // from tick 0's deadline, not from when its frames were in
        PlantEnd { realtime: Some(rt), .. } => rt.span_ns as f64 * 1e-9,
        _ => ran,
    };
    if let Some(probe) = &end.probe {
        transport::unit::write_probe(run, UnitId::Plant, probe).map_err(|e| (EXIT_RUNTIME, e))?;
    }
    let me = identity(UnitId::Plant, BUILD);
    let mut processes = vec![ProcessInfo::of(UnitId::Plant, me.pid, &me.binary(), BUILD, INTERFACE_HASH)];
    processes.extend(end.announcements.iter().map(ProcessInfo::from_announce));
    let mode = if run.realtime { "realtime" } else { "lockstep" };
    let info = RunInfo { mode: mode.into(), wait: run.wait.describe(), network: run.network.clone(), processes };
    let mut s = summary.finish(p.sensors(), p.audit(), &v, &info, wall);
    s.realtime = end.realtime.as_ref().map(RealtimeSummary::from_stats);
    s.xcp = xcp;
    write_json(&run.out_dir, &s).map_err(runtime)?;
    Ok(())
}

/// Ends the XCP slave (what is queued goes out) and says what it did.
fn xcp_summary(x: XcpServer) -> record::summary::XcpSummary {
    let address = x.local_addr().to_string();
    let (st, dropped) = x.finish();
    let not_sampled = if dropped > 0 { format!(", {dropped} ticks not sampled (queue full)") } else { String::new() };
    tracing::info!(
        "XCP: {} sessions, {} commands ({} errors, {} refused, {} malformed frames), {} DAQ packets{not_sampled}",
        st.sessions,
        st.commands,
        st.errors,
        st.refused,
        st.malformed,
        st.dtos,
    );
    record::summary::XcpSummary {
        address,
        sessions_count: st.sessions,
        commands_count: st.commands,
        errors_count: st.errors,
        refused_count: st.refused,
        malformed_count: st.malformed,
        dtos_count: st.dtos,
        dropped_ticks: dropped,
    }
}
