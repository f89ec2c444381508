//! The `plant` unit: the vehicle plant as its own process, holding the
//! network's lockstep barrier. Because it sees every frame of every tick it
//! also records the run (`record.mf4`, optionally `signals.csv`) and writes
//! its summary (`summary.json`) into the run's output directory, as a HIL
//! simulator's recorder would.
//!
//! `plant --run RUN.toml`; prints `ready` on stdout once its ports exist;
//! exit statuses in `bus::unit`.

use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use bus::net::{NetError, NetSettings, PlantEnd, run_plant};
use bus::run::RunFile;
use bus::unit::{EXIT_INPUT, EXIT_RUNTIME, exit_code, identity, load_run};
use bus::{INTERFACE_HASH, UnitId};
use iceoryx2::prelude::ipc;
use record::context::RunContext;
use record::mdf::FileInfo;
use record::summary::{ProcessInfo, RunInfo, write_json};
use record::{RecordOptions, Recorder, SummaryBuilder};

const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

fn main() -> ExitCode {
    let run = match load_run(UnitId::Plant, BUILD) {
        Ok(r) => r,
        Err(code) => return code,
    };
    match go(&run) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, msg)) => {
            eprintln!("plant: {msg}");
            ExitCode::from(code)
        }
    }
}

fn go(run: &RunFile) -> Result<(), (u8, String)> {
    let input = |e: String| (EXIT_INPUT, e);
    let runtime = |e: anyhow::Error| (EXIT_RUNTIME, format!("{e:#}"));
    let v = vehicle::Vehicle::load(&run.vehicle).map_err(|e| input(e.to_string()))?;
    let cycle = driver::Cycle::by_name_or_path(&run.cycle).map_err(|e| input(e.to_string()))?;
    let _: plant::PlantTuning = input::params(UnitId::Plant.name(), &run.params(UnitId::Plant)).map_err(input)?;
    let mut p = plant::Plant::new(&v, run.initial_soc_frac);
    let params = run.units.iter().map(|(u, r)| (u.clone(), r.params.clone())).collect();
    let context = RunContext::gather(&run.vehicle, &run.cycle, run.initial_soc_frac, run.raster_ms, run.ticks, params)
        .map_err(runtime)?;
    let mut recorder = Recorder::create(&RecordOptions {
        dir: run.out_dir.clone(),
        raster_ms: run.raster_ms,
        mdf: run.record_mdf,
        csv: run.record_csv,
        info: FileInfo {
            comment: format!(
                "vehicle {}, cycle {}, network {}, lockstep ({})",
                v.name(),
                cycle.name,
                run.network,
                run.wait.describe()
            ),
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            properties: vec![context.property().map_err(runtime)?],
        },
    })
    .map_err(runtime)?;
    let mut summary = SummaryBuilder::new(cycle, p.sensors());
    let mut started: Option<Instant> = None;
    let net = NetSettings::from_run(run);
    let heard = run_plant::<ipc::Service, _>(
        &mut p,
        &net,
        run.ticks,
        || {
            println!("ready");
            let _ = std::io::stdout().flush();
        },
        |row| {
            if started.is_none() {
                started = Some(Instant::now());
            }
            summary.observe(row);
            recorder.observe(row).map_err(|e| NetError::Protocol(format!("recording: {e:#}")))
        },
    );
    let mut wall = started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
    if let Ok(PlantEnd { realtime: Some(rt), .. }) = &heard {
        // from tick 0's deadline, not from when its frames were in
        wall = rt.span_ns as f64 * 1e-9;
    }
    // whatever happened, what was recorded is written out
    let finished = recorder.finish();
    let end = heard.map_err(|e| (exit_code(&e), e.to_string()))?;
    finished.map_err(runtime)?;
    if let Some(p) = &end.probe {
        bus::unit::write_probe(run, UnitId::Plant, p).map_err(|e| (EXIT_RUNTIME, e))?;
    }
    let heard = end.announcements;
    let me = identity(UnitId::Plant, BUILD);
    let mut processes = vec![ProcessInfo::of(UnitId::Plant, me.pid, &me.binary(), BUILD, INTERFACE_HASH)];
    processes.extend(heard.iter().map(ProcessInfo::from_announce));
    let mode = if run.realtime { "realtime" } else { "lockstep" };
    let info = RunInfo { mode: mode.into(), wait: run.wait.describe(), network: run.network.clone(), processes };
    let mut s = summary.finish(p.sensors(), p.audit(), &v, &info, wall);
    s.realtime = end.realtime.as_ref().map(record::summary::RealtimeSummary::from_stats);
    write_json(&run.out_dir, &s).map_err(runtime)?;
    Ok(())
}
