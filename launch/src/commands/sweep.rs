//! `launch sweep` and `launch sweep collect`.

use std::process::ExitCode;

use super::shared::{show_progress, stop_flag};
use crate::cli::{SweepArgs, SweepCommand};
use rig::Failure;
use sweep::{Outcome, Plan, PlanRecord, collect, default_out, jobs, run_row, write_plan};

/// The job arrays' variables that give a task its index, in the order read.
pub const INDEX_ENV: [&str; 2] = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"];

pub fn sweep(a: SweepArgs) -> Result<ExitCode, Failure> {
    if let Some(SweepCommand::Collect { dir }) = &a.collect {
        return collect_dir(dir);
    }
    let Some(file) = &a.sweep else {
        return Err(Failure::Input("give a sweep file (launch sweep FILE), or `launch sweep collect DIR`".into()));
    };
    let plan = Plan::load(file).map_err(|e| Failure::Input(e.to_string()))?;
    let out = a.out.clone().unwrap_or_else(|| default_out(file));
    if a.list {
        // every row checked: what a cluster's driver runs before it submits
        plan.check()?;
        if a.json {
            let text = serde_json::to_string_pretty(&PlanRecord::of(&plan)).map_err(Failure::runtime)?;
            println!("{text}");
        } else {
            print!("{}", list(&plan));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let index = match a.index {
        Some(i) => Some(i),
        None if a.jobs.is_none() => env_index()?,
        None => None,
    };
    if let Some(i) = index {
        return one(&plan, i, &out, &a);
    }
    plan.check()?;
    write_plan(&out, &plan)?;
    let jobs =
        a.jobs.map(|j| j as usize).unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let how = if plan.in_process { "each in one process" } else { "each as the network's processes" };
    if !a.quiet {
        let (n, net) = (plan.rows.len(), plan.network.display());
        eprintln!("sweep {}: {n} runs of {net}, {how}, {jobs} at a time", plan.path.display());
    }
    let progress = match (a.quiet, show_progress(a.quiet)) {
        (true, _) => jobs::Progress::Quiet,
        (false, true) => jobs::Progress::Bar,
        // a log's line per run where no bar is drawn
        (false, false) => jobs::Progress::Lines,
    };
    let report = jobs::run_all(&plan, &out, jobs, progress, &stop_flag())?;
    println!("sweep {}", plan.path.display());
    print!("{}", report.table(&out));
    Ok(if report.failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// One row: a job array's task (its own row checked: `--list` checks them
/// all, before the array is submitted) or a run of `--jobs` (ends with its
/// parent).
fn one(plan: &Plan, index: usize, out: &std::path::Path, a: &SweepArgs) -> Result<ExitCode, Failure> {
    let row = plan.row(index)?;
    if a.worker {
        let _ = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM);
        // a parent gone before that took effect: this run is nobody's
        if std::env::var(sweep::jobs::PARENT_ENV).ok() != Some(std::os::unix::process::parent_id().to_string()) {
            return Err(Failure::runtime("the sweep that started this run is gone"));
        }
    } else {
        plan.spec(row)?;
        write_plan(out, plan)?;
    }
    // SIGINT or SIGTERM (the sweep's end) stops the run, its record closed
    let outcome = run_row(plan, row, out, &stop_flag())?;
    if !a.quiet {
        match outcome {
            Outcome::Skipped => println!("run {} ({}): complete before, skipped", row.index, row.name),
            Outcome::Ran(s) => {
                println!("run {} ({}): {}", row.index, row.name, plan.describe(row));
                print!("{}", s.table());
                println!("  {:<12} {}", "written", sweep::row_dir(out, row).display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The index a job array gives its task, if any.
fn env_index() -> Result<Option<usize>, Failure> {
    for var in INDEX_ENV {
        if let Ok(v) = std::env::var(var) {
            return v.trim().parse().map(Some).map_err(|_| {
                Failure::Input(format!("{var}={v}: not a run's index (a whole number, 0 or more); or give --index"))
            });
        }
    }
    Ok(None)
}

/// The runs as a table: index, then every column (`-` where it does not apply).
fn list(plan: &Plan) -> String {
    let combine = match plan.combine {
        sweep::plan::Combine::Product => "product",
        sweep::plan::Combine::Zip => "zip",
    };
    let mut s = format!(
        "{}: {} runs of {} ({combine} of {} {}), {}\n",
        plan.path.display(),
        plan.rows.len(),
        plan.network.display(),
        plan.columns.iter().filter(|c| !c.sampled).count(),
        if plan.columns.iter().filter(|c| !c.sampled).count() == 1 { "axis" } else { "axes" },
        if plan.in_process { "each in one process" } else { "each as the network's processes" }
    );
    let mut cells: Vec<Vec<String>> = vec![
        std::iter::once("index".to_string())
            .chain(plan.columns.iter().map(|c| c.key.clone()))
            .chain(["name".into()])
            .collect(),
    ];
    for r in &plan.rows {
        let mut line = vec![r.index.to_string()];
        line.extend(r.values.iter().map(|v| v.as_ref().map_or("-".to_string(), |v| v.to_string())));
        line.push(r.name.clone());
        cells.push(line);
    }
    let widths: Vec<usize> =
        (0..cells[0].len()).map(|c| cells.iter().map(|l| l[c].chars().count()).max().unwrap_or(0)).collect();
    for l in cells {
        let padded: Vec<String> = l.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect();
        s += padded.join("  ").trim_end();
        s.push('\n');
    }
    s
}

fn collect_dir(dir: &std::path::Path) -> Result<ExitCode, Failure> {
    let c = collect::collect(dir)?;
    println!("sweep {}", c.plan.sweep);
    println!("  {:<12} {} of {} runs", "collected", c.table.rows, c.plan.rows.len());
    if !c.missing.is_empty() {
        let list: Vec<String> = c.missing.iter().take(20).map(|(i, _)| i.to_string()).collect();
        let more = if c.missing.len() > 20 { ", ..." } else { "" };
        println!("  {:<12} {} (not run, or failed): {}{more}", "missing", c.missing.len(), list.join(", "));
    }
    println!("  {:<12} {}", "table", c.csv.display());
    println!("  {:<12} {}", "parquet", c.parquet.display());
    println!("  {:<12} {} in {}", "figures", c.figures.len(), dir.join("figures").display());
    println!("  {:<12} {}", "page", c.html.display());
    Ok(ExitCode::SUCCESS)
}
