//! Running a network as one process per unit, and looking after them.
//!
//! The launcher builds nothing: it finds each unit's binary (the network
//! file's, or the workspace's build next to its own executable), gives the
//! run a fresh iceoryx2 prefix, cleans what dead runs left behind, writes the
//! run file, starts the plant and waits for it to say `ready`, starts the five
//! controllers, and then watches ([`supervisor`]): the announcements before
//! tick 0, progress from the plant, the exit of every child, and
//! Ctrl-C/SIGTERM. Stopping sends SIGTERM to every child it started (by
//! PID), then SIGKILL to any still alive 2 s later, and removes the run's
//! shared-memory resources. Children end themselves if the launcher dies
//! (the kernel's parent-death signal; see `unit_main`).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use record::Summary;

use crate::cleanup;
use crate::failure::{Failure, abs};
use crate::spec::{Output, RunSpec};

mod announce;
pub mod child;
mod plan;
mod supervisor;
mod swap;

pub use plan::{Kind, new_run, run_prefix};
pub use swap::request as request_swap;

/// Runs the network as six processes; returns the summary the plant wrote.
pub fn run_network(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<Summary, Failure> {
    start(spec, out, stop, Kind::Units)?;
    Ok(record::summary::read_json(&out.dir)?)
}

/// Runs the bare tick loop as six processes with the spec's wait strategy;
/// returns the plant's wall time from tick 0 to the end (s).
pub fn run_bare(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<f64, Failure> {
    start(spec, out, stop, Kind::Bare)?;
    let path = out.dir.join("bare.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: crate::bare::BareResult =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    Ok(v.wall_time_s)
}

fn start(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>, kind: Kind) -> Result<(), Failure> {
    // held until the run's processes and files are gone
    let held = crate::iox_root::hold()?;
    let root = held.path().to_path_buf();
    cleanup::stale_runs(&root);
    let logs = out.dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let binaries = plan::binaries(spec, kind)?;
    let prefix = new_run(&root)?;
    let run_path = abs(&out.dir.join("run.toml"));
    plan::run_file(spec, &prefix, &root, &out.dir, &binaries)
        .save(&run_path)
        .with_context(|| format!("writing {}", run_path.display()))?;
    let _ = std::fs::remove_file(out.dir.join("summary.json"));
    let _ = std::fs::remove_file(out.dir.join("bare.json"));
    if spec.units.values().any(|c| c.foreign.as_ref().is_some_and(|f| f.kind == transport::run::ForeignKind::Python)) {
        // the contract of this build, which a Python unit's interpreter imports
        let dir = out.dir.join("python");
        foreign::bindings::write_python(&dir).with_context(|| format!("writing {}", dir.display()))?;
    }
    if spec.realtime
        && let Some(p) = spec.rt_priority
    {
        // say it here, plainly, where the units could only say it in their logs
        let probe = std::thread::spawn(move || transport::clock::set_fifo_priority(p));
        if let Ok(Err(e)) = probe.join() {
            tracing::warn!("{e}");
        }
    }
    let paths = supervisor::Paths { run_file: &run_path, logs: &logs, prefix: &prefix, root: &root };
    let result = supervisor::supervise(spec, out, stop, &binaries, &paths);
    // whatever happened: this run's leftovers go
    cleanup::run(&prefix, &root);
    result
}
