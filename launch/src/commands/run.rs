//! `launch run` and `launch compare`.

use std::process::ExitCode;

use super::{create_dir, default_out, overrides, show_progress, stop_flag};
use crate::Failure;
use crate::cli::{CompareArgs, RunArgs};
use crate::spec::{Output, Overrides, RunSpec};

/// Runs a network (as processes, or in this one) and prints its summary.
pub fn run(a: RunArgs) -> Result<ExitCode, Failure> {
    let o = Overrides {
        swaps: a.swap.clone(),
        realtime: a.realtime,
        faults: a.fault.clone(),
        lost_after_misses: a.lost_after,
        rt_priority: a.priority,
        ..overrides(&a.o, a.csv)
    };
    let spec = RunSpec::resolve(&a.network, &o)?;
    let dir = a.out.unwrap_or_else(|| default_out(&a.network, "", &spec));
    create_dir(&dir)?;
    let out = Output { dir: dir.clone(), progress: show_progress(a.quiet) };
    let summary = if a.in_process {
        crate::inprocess::run_in_process(&spec, &out)?
    } else {
        crate::supervise::run_network(&spec, &out, &stop_flag())?
    };
    print!("{}", summary.table());
    for line in swapped_lines(&spec, &summary) {
        println!("  {:<12} {line}", "swapped");
    }
    println!("  {:<12} {}", "written", dir.display());
    if a.report {
        super::report::report(&dir, None, report::Format::Png)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs a network as it is and with units swapped; prints both side by side.
pub fn compare(a: CompareArgs) -> Result<ExitCode, Failure> {
    let o = Overrides { swaps: a.swap.clone(), ..overrides(&a.o, false) };
    let dir = match a.out {
        Some(d) => d,
        None => default_out(&a.network, "compare-", &RunSpec::resolve(&a.network, &o)?),
    };
    create_dir(&dir)?;
    let c = crate::compare::compare(&a.network, &o, &dir, show_progress(a.quiet), &stop_flag())?;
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
