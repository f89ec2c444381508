//! What the commands share: the overrides every run takes, the stop flag,
//! where a command's results go (never mixed with an earlier run's), and
//! whether to draw progress bars.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use rig::Failure;
use rig::spec::{Overrides, RunSpec};

use crate::cli::CommonArgs;

/// The overrides every command that runs a network takes.
pub fn overrides(o: &CommonArgs, csv: bool) -> Overrides {
    Overrides {
        vehicle: o.vehicle.clone(),
        cycle: o.cycle.clone(),
        duration_s: o.duration,
        hold_end: o.hold_end,
        max_record_gb: o.max_record_gb,
        raster_ms: o.raster_ms,
        initial_soc_frac: o.initial_soc,
        spin_us: o.spin_us,
        cold_start: o.cold_start,
        csv,
        ..Overrides::default()
    }
}

/// Set by Ctrl-C or SIGTERM: the run stops its units and ends.
pub fn stop_flag() -> Arc<AtomicBool> {
    rig::stop_flag()
}

/// `out/<prefix><network>-<vehicle>`.
pub fn default_out(network: &Path, prefix: &str, spec: &RunSpec) -> PathBuf {
    let stem = network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    PathBuf::from("out").join(format!("{prefix}{stem}-{}", spec.vehicle.name()))
}

/// Creates an output directory the user named (or the default one).
pub fn create_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::Input(format!("cannot create {}: {e}", dir.display())))
}

/// What runs, compares and validations write in their directory: all that
/// `--force` removes.
const RUN_OUTPUTS: &[&str] = &[
    "record.mf4",
    "summary.json",
    "run.toml",
    "logs",
    "figures",
    "report.html",
    "signals.csv",
    "calibration.toml",
    "ftp-bag1-cold",
    "ftp-bag3-hot",
    "ftp-cold-udds",
    "hwfet",
    "compare.json",
    "baseline",
    "swapped",
    "validate.json",
    "optimum.json",
    "schedule.csv",
    // a foreign unit's: FMUs unpacked, the Python units' contract module
    "fmu",
    "python",
    "latency",
];

/// Where a command's results go, empty, so that they are never mixed with
/// an earlier run's: the default directory (`given` false) is moved aside
/// to `DIR.previous` (replacing the one there); a directory the user gave
/// that holds anything is refused, unless `force`, which removes what runs
/// wrote there (and refuses a directory holding anything else).
pub fn fresh_dir(dir: &Path, given: bool, force: bool) -> Result<(), Failure> {
    let entries: Vec<String> = match std::fs::read_dir(dir) {
        Ok(rd) => rd.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect(),
        Err(_) => Vec::new(),
    };
    if entries.is_empty() {
        return create_dir(dir);
    }
    let shown = |names: &[String]| {
        let mut v: Vec<&str> = names.iter().map(String::as_str).take(4).collect();
        if names.len() > 4 {
            v.push("...");
        }
        v.join(", ")
    };
    if !given && !force {
        let mut aside = dir.as_os_str().to_owned();
        aside.push(".previous");
        let aside = std::path::PathBuf::from(aside);
        let moved = std::fs::remove_dir_all(&aside)
            .or_else(|e| if e.kind() == std::io::ErrorKind::NotFound { Ok(()) } else { Err(e) })
            .and_then(|()| std::fs::rename(dir, &aside));
        moved
            .map_err(|e| Failure::Input(format!("cannot move {} aside to {}: {e}", dir.display(), aside.display())))?;
        eprintln!("launch: {} held an earlier run: moved to {}", dir.display(), aside.display());
        return create_dir(dir);
    }
    if !force {
        return Err(Failure::Input(format!(
            "{} is not empty (it holds {}): give another --out, or --force to replace the run in it",
            dir.display(),
            shown(&entries)
        )));
    }
    let foreign: Vec<String> = entries.iter().filter(|n| !RUN_OUTPUTS.contains(&n.as_str())).cloned().collect();
    if !foreign.is_empty() {
        return Err(Failure::Input(format!(
            "{}: --force removes only what a run writes, and it also holds {}: give another --out",
            dir.display(),
            shown(&foreign)
        )));
    }
    for n in &entries {
        let p = dir.join(n);
        let gone = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        gone.map_err(|e| Failure::Input(format!("--force: cannot remove {}: {e}", p.display())))?;
    }
    Ok(())
}

/// Whether to draw progress bars: asked for, and stderr is a terminal.
pub fn show_progress(quiet: bool) -> bool {
    use std::io::IsTerminal;
    !quiet && std::io::stderr().is_terminal()
}

/// The terminal view of a running network (`launch monitor`, `run --monitor`).
#[cfg(feature = "monitor")]
pub fn watch(dir: &Path, done: Option<&AtomicBool>) -> Result<(), Failure> {
    monitor::run_tui(dir, done).map_err(|e| match e {
        monitor::Failure::Input(m) => Failure::Input(m),
        monitor::Failure::Runtime(m) => Failure::runtime(m),
    })
}

#[cfg(not(feature = "monitor"))]
pub fn watch(_: &Path, _: Option<&AtomicBool>) -> Result<(), Failure> {
    Err(Failure::Input(without("the terminal monitor")))
}

/// What a launch built without one of its default features says.
#[cfg(not(all(feature = "sweep", feature = "a2l", feature = "monitor", feature = "web")))]
pub fn without(what: &str) -> String {
    format!(
        "this launch was built without {what}: build it with its default features (`cargo build --release -p launch`)"
    )
}
