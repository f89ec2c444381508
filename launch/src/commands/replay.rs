//! `launch replay RECORD --unit UNIT`.

use std::process::ExitCode;

use super::shared::show_progress;
use crate::cli::ReplayArgs;
use rig::Failure;

/// Replays one unit from a record; exit 0 if identical, 1 if not.
pub fn replay(a: ReplayArgs) -> Result<ExitCode, Failure> {
    let o = rig::replay::ReplayOptions {
        record: a.record,
        unit: a.unit,
        binary: a.bin,
        tolerance: a.tolerance,
        out: a.out.clone(),
        progress: show_progress(a.quiet),
    };
    let r = rig::replay::replay(&o)?;
    print!("{}", r.text());
    if let Some(dir) = &a.out {
        let path = dir.join("replay.json");
        let json = serde_json::to_string_pretty(&r).map_err(|e| Failure::Runtime(e.into()))?;
        std::fs::write(&path, json + "\n").map_err(|e| Failure::runtime(format!("writing {}: {e}", path.display())))?;
        println!("  written      {}", path.display());
    }
    Ok(if r.identical() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
