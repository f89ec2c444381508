//! The `plant` unit: the vehicle plant as its own process, holding the
//! network's lockstep barrier. Because it sees every frame of every tick it
//! also records the run (`record.mf4`, optionally `signals.csv`) and writes
//! its summary (`summary.json`) into the run's output directory, as a HIL
//! simulator's recorder would, and serves XCP when the run asks: both are
//! observers of its loop.
//!
//! `plant --run RUN.toml`; prints `ready` on stdout once its ports exist;
//! exit statuses in `unit_main`.

use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use bus::calibration::{CalEvent, CalTable, Schedule};
use bus::{INTERFACE_HASH, UnitId};
use record::run::{RecordSetup, RunRecord};
use record::summary::{ProcessInfo, RealtimeSummary, RunInfo, XcpSpan, XcpSummary, write_json};
use transport::run::RunFile;
use transport::{NetError, NetSettings, Observer, PlantEnd, PlantRun, Tick, run_plant};
use unit_main::{EXIT_INPUT, EXIT_RUNTIME, exit_code, identity, load_run};
use xcp::XcpServer;

fn main() -> ExitCode {
    let run = match load_run(UnitId::Plant, plant::BUILD) {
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

/// The recorder, an observer of the plant's loop: every tick's frames and
/// calibration events into the record and the summary.
struct Recording<'a> {
    rec: RunRecord,
    table: &'a CalTable,
    /// When tick 0's frames were in.
    started: Option<Instant>,
}

impl Observer for Recording<'_> {
    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        self.started.get_or_insert_with(Instant::now);
        let recording = |e: anyhow::Error| NetError::Protocol(format!("recording: {e:#}"));
        if !t.calibrations.is_empty() {
            self.rec.calibrated(&record::run::entries(self.table, t.calibrations)).map_err(recording)?;
        }
        for o in t.overrides {
            let fields: Vec<(usize, f64)> =
                (1..bus::MAX_FIELDS).filter(|i| o.fields_mask >> i & 1 == 1).map(|i| (i, o.values[i])).collect();
            self.rec.overridden(t.k, o.frame_index as usize, o.can_id, &fields).map_err(recording)?;
        }
        self.rec.observe(t.row).map_err(recording)
    }
}

fn record_setup(run: &RunFile, vehicle_name: &str) -> RecordSetup {
    RecordSetup {
        dir: run.out_dir.clone(),
        vehicle_path: run.vehicle.clone(),
        vehicle_name: vehicle_name.to_string(),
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
        can_logs: run.can_logs.clone(),
        can_fd: run.can_fd,
    }
}

fn go(run: &RunFile) -> Result<(), (u8, String)> {
    let input = |e: String| (EXIT_INPUT, e);
    let runtime = |e: anyhow::Error| (EXIT_RUNTIME, format!("{e:#}"));
    let v = vehicle::Vehicle::load(&run.vehicle).map_err(|e| input(e.to_string()))?;
    let cycle = driver::Cycle::by_name_or_path(&run.cycle).map_err(|e| input(e.to_string()))?;
    let tuning: plant::PlantTuning =
        input::params(UnitId::Plant.name(), &run.params(UnitId::Plant)).map_err(|e| input(e.to_string()))?;
    let mut p = plant::Plant::tuned(&v, run.initial_soc_frac, &tuning);
    let table = CalTable::new(run.characteristics.clone());
    let planned: Vec<CalEvent> = run
        .calibration
        .iter()
        .map(|e| table.event(&e.unit, &e.param, e.value, e.tick))
        .collect::<Result<_, _>>()
        .map_err(|e| input(e.to_string()))?;
    let (mut xcp, live) = match &run.xcp {
        Some(cfg) => {
            let (server, rx) = XcpServer::start(cfg, run.characteristics.clone()).map_err(|e| input(e.to_string()))?;
            (Some(server), Some(rx))
        }
        None => (None, None),
    };
    let rec = RunRecord::start(&record_setup(run, v.name()), cycle, p.sensors()).map_err(runtime)?;
    let mut recording = Recording { rec, table: &table, started: None };
    let ready = || {
        println!("ready");
        let _ = std::io::stdout().flush();
    };
    let net = NetSettings::from_run(run);
    let mut plant_run = PlantRun::new(run.ticks);
    plant_run.schedule = Schedule::new(planned, live);
    plant_run.names = table.clone();
    plant_run.observers.push(&mut recording);
    if let Some(x) = xcp.as_mut() {
        plant_run.observers.push(x);
    }
    let end = run_plant::<transport::Ipc, _>(&mut p, &net, plant_run, ready);
    let ran = recording.started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    let xcp = xcp.map(xcp_summary);
    // whatever happened, what was recorded is written out
    let (closed, summary) = recording.rec.close();
    let end = end.map_err(|e| (exit_code(&e), e.to_string()))?;
    closed.map_err(runtime)?;
    let wall = match &end {
        // from tick 0's deadline, not from when its frames were in
        PlantEnd { realtime: Some(rt), .. } => rt.span_ns as f64 * 1e-9,
        _ => ran,
    };
    if let Some(probe) = &end.probe {
        unit_main::write_probe(run, UnitId::Plant, probe).map_err(|e| (EXIT_RUNTIME, e.to_string()))?;
    }
    let me = identity(UnitId::Plant, plant::BUILD);
    let mut processes = vec![ProcessInfo::of(UnitId::Plant, me.pid, &me.binary(), plant::BUILD, INTERFACE_HASH)];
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
fn xcp_summary(x: XcpServer) -> XcpSummary {
    let address = x.local_addr().to_string();
    let (st, h, spans) = x.finish();
    let dropped = h.dropped;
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
    XcpSummary {
        address,
        sessions_count: st.sessions,
        commands_count: st.commands,
        errors_count: st.errors,
        refused_count: st.refused,
        malformed_count: st.malformed,
        dtos_count: st.dtos,
        dropped_ticks: dropped,
        waits_count: h.waits,
        waited_s: h.waited_s,
        spans: spans
            .iter()
            .map(|s| XcpSpan {
                from_tick: s.from_tick,
                to_tick: s.to_tick,
                from_s: s.from_s,
                to_s: s.to_s,
                handed: s.handed,
                daq: s.daq,
            })
            .collect(),
    }
}
