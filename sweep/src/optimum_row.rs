//! A sweep's row of the optimum (`"build.hvc_ecu" = [..., "optimum"]`):
//! the row's vehicle, cycle and start SOC solved by dynamic programming
//! (`launch optimize`'s solve, on its default grids) instead of run, its
//! figures written as a run's summary so that `collect` tabulates and
//! draws it beside the strategies: the best any strategy could do at that
//! row's values.

use std::path::Path;

use anyhow::Context;
use optimum::Settings;
use record::Summary;
use rig::Failure;
use rig::spec::RunSpec;

/// The `build.hvc_ecu` value of the optimum's rows.
pub const OPTIMUM_BUILD: &str = "optimum";

/// Solves the row's problem, writes `optimum.json` and `summary.json` into
/// `dir`, and returns the summary.
pub fn solve_into(spec: &RunSpec, dir: &Path) -> Result<Summary, Failure> {
    let st = Settings::from_soc(spec.initial_soc_frac);
    let (v, c) = (&spec.vehicle, &spec.cycle);
    // the row's duration, as its run would have stopped there
    let end_s = spec.ticks as f64 / bus::TICKS_PER_S as f64;
    let n = c.times_s.iter().take_while(|t| **t <= end_s + 1e-9).count();
    let o = optimum::optimize(v, &c.name, &c.times_s[..n], &c.speeds_mps[..n], &st, &|_, _| ())
        .map_err(|e| Failure::Input(format!("the optimum of {} over {}: {e}", v.name(), c.name)))?;
    let s = optimum::summary::summary_of(&o, v, &spec.network_path.display().to_string());
    let write = |name: &str, text: String| -> Result<(), Failure> {
        crate::row::write_atomic(&dir.join(name), &text).map_err(Failure::Runtime)
    };
    write("optimum.json", serde_json::to_string_pretty(&o).context("encoding optimum.json")?)?;
    write("summary.json", serde_json::to_string_pretty(&s).context("encoding summary.json")?)?;
    Ok(s)
}
