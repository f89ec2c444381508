//! A run in this one process: the spec checked for what one process can do
//! (lockstep, no XCP, every swapped unit an alternate build it steps too),
//! the network built (the `inprocess` crate), recorded and summarised as
//! the plant's process does it.

use inprocess::{Alternate, RunError};
use record::Summary;
use record::run::RecordSetup;

use crate::builds::{alternates_text, in_launch_build};
use crate::failure::Failure;
use crate::spec::{Output, RunSpec};

/// Whether one process can run this: lockstep, no XCP, and every swapped
/// unit an alternate build ([`Alternate`]) next to `launch`.
pub fn check_in_process(spec: &RunSpec) -> Result<(), Failure> {
    if spec.realtime {
        return Err(Failure::Input(
            "a real-time run paces the units' processes at 1 kHz; run it as a network (without --in-process)".into(),
        ));
    }
    if spec.xcp.is_some() {
        return Err(Failure::Input(
            "XCP is served from the plant's process (where the simulator's measurement sits); run it as a network (without --in-process)".into(),
        ));
    }
    if let Some((u, b)) = spec.swapped().iter().find(|(u, b)| in_launch_build(*u, b).is_none()) {
        return Err(Failure::Input(format!(
            "{} runs {}, another build: one process steps only this workspace's builds ({} and the units' own, next to launch); run it as a network (without --in-process)",
            u.name(),
            b.display(),
            alternates_text()
        )));
    }
    Ok(())
}

/// Runs the network in one process and writes `summary.json` and
/// `record.mf4` (and `signals.csv`) to the output directory.
pub fn run_in_process(spec: &RunSpec, out: &Output) -> Result<Summary, Failure> {
    check_in_process(spec)?;
    let builds: Vec<Alternate> = spec.in_launch_builds().into_values().collect();
    let net = spec.network(&builds).map_err(Failure::input)?;
    let bar = crate::progress::bar(spec.ticks, out.progress);
    let started = std::time::Instant::now();
    let run = inprocess::Run {
        net,
        builds: &builds,
        ticks: spec.ticks,
        setup: record_setup(spec, out),
        cycle: spec.cycle.clone(),
        vehicle: &spec.vehicle,
        network: spec.network_path.display().to_string(),
        table: bus::calibration::CalTable::new(spec.characteristics.clone()),
        calibration: spec.calibration_events().map_err(Failure::input)?,
        stop: &crate::failure::stop_flag(),
    };
    let result = run.go(|k| crate::progress::update(&bar, k, started));
    bar.finish_and_clear();
    result.map_err(|e| match e {
        RunError::Interrupted => Failure::Interrupted,
        RunError::Calibration(e) => Failure::input(e),
        RunError::Record(e) => Failure::Runtime(e),
    })
}

fn record_setup(spec: &RunSpec, out: &Output) -> RecordSetup {
    RecordSetup {
        dir: out.dir.clone(),
        vehicle_path: spec.vehicle_path.clone(),
        vehicle_name: spec.vehicle.name().to_string(),
        cycle_source: spec.cycle_source.clone(),
        initial_soc_frac: spec.initial_soc_frac,
        raster_ms: spec.raster_ms,
        ticks: spec.ticks,
        params: spec.units.iter().map(|(u, c)| (u.name().to_string(), c.params.clone())).collect(),
        mdf: spec.record,
        csv: spec.record_csv,
        network: spec.network_path.display().to_string(),
        how: "in one process".to_string(),
        characteristics: spec.characteristics.iter().map(|c| (c.full_name(), c.value)).collect(),
        can_logs: spec.can_logs.clone(),
        can_fd: spec.can_fd,
    }
}
