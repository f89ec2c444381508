//! `launch report DIR [--vs OTHER]`.

use std::path::Path;
use std::process::ExitCode;

use rig::Failure;

/// Renders a run directory's figures and page, and says where they went.
pub fn report(dir: &Path, vs: Option<&Path>, format: report::Format) -> Result<ExitCode, Failure> {
    let t0 = std::time::Instant::now();
    let w = report::render(dir, vs, format).map_err(|e| {
        // a missing or unreadable run directory is the user's input
        if !dir.join("record.mf4").exists() || vs.is_some_and(|v| !v.join("record.mf4").exists()) {
            Failure::Input(format!("{e:#}"))
        } else {
            Failure::Runtime(e)
        }
    })?;
    for label in &w.unfinished {
        println!(
            "  note: the record of {label} is unfinished (its run was stopped or killed): the figures end where it does"
        );
    }
    for label in &w.recomputed {
        println!(
            "  note: the run of {label} was cut short and wrote no summary.json: its summary is recomputed from the \
             record (at the record's raster, without the energy audit)"
        );
    }
    println!(
        "  {:<12} {} figures in {} and {} ({:.1} s)",
        "report",
        w.figures.len(),
        dir.join("figures").display(),
        w.html.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
