//! `launch sweep FILE --jobs N`: every incomplete row, N at a time, each
//! in a process of its own (`launch sweep FILE --index I`, so a run that
//! crashes takes nothing else with it, and a run on this machine is the
//! very command a cluster's task runs), with a progress bar and an ETA.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use rig::Failure;
use rig::supervise::child::{Child, Spawn, describe};

use crate::plan::{Plan, Row};
use crate::row::is_complete;

/// The sweep's PID, in each run's environment (a run whose parent is no
/// longer it ends at once).
pub const PARENT_ENV: &str = "HEV_SWEEP_PARENT";

/// A run that failed: its row, why, and its log.
#[derive(Debug, Clone)]
pub struct Failed {
    pub index: usize,
    pub name: String,
    pub message: String,
    pub log: PathBuf,
}

/// What a sweep did.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub total: usize,
    pub ran: usize,
    pub skipped: usize,
    pub failed: Vec<Failed>,
    pub jobs: usize,
    pub wall_s: f64,
    /// The runs' processes, each from start to exit, added up.
    pub busy_s: f64,
}

impl Report {
    /// The closing lines.
    pub fn table(&self, out: &Path) -> String {
        let mut s = String::new();
        let per_s = if self.wall_s > 0.0 { self.ran as f64 / self.wall_s } else { 0.0 };
        let each = if self.ran > 0 { self.busy_s / self.ran as f64 } else { 0.0 };
        s += &format!("  {:<12} {}\n", "runs", self.total);
        s += &format!(
            "  {:<12} {} ({} at a time) in {:.1} s: {per_s:.2} runs/s, {each:.2} s per run in its process\n",
            "ran", self.ran, self.jobs, self.wall_s
        );
        s += &format!("  {:<12} {} (complete before)\n", "skipped", self.skipped);
        s += &format!("  {:<12} {}\n", "failed", self.failed.len());
        for f in &self.failed {
            s += &format!("    run {} ({}): {}; log {}\n", f.index, f.name, f.message, f.log.display());
        }
        s += &format!("  {:<12} {}\n", "written", out.display());
        s += &format!("  {:<12} launch sweep collect {}\n", "next", out.display());
        s
    }
}

/// A run going on.
struct Running<'a> {
    row: &'a Row,
    child: Child,
}

/// How loud a sweep is: a progress bar (on a terminal), else a line per
/// finished run (in a log), or only failures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    Bar,
    Lines,
    Quiet,
}

/// Runs every incomplete row, `jobs` at a time; a failed run is reported
/// and the others go on.
pub fn run_all(
    plan: &Plan,
    out: &Path,
    jobs: usize,
    progress: Progress,
    stop: &Arc<AtomicBool>,
) -> Result<Report, Failure> {
    let me = std::env::current_exe().map_err(|e| Failure::runtime(format!("finding launch's own executable: {e}")))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Failure::Input(format!("cannot create {}: {e}", logs.display())))?;
    let todo: Vec<&Row> = plan.rows.iter().filter(|r| !is_complete(out, &plan.columns, r)).collect();
    let mut report =
        Report { total: plan.rows.len(), skipped: plan.rows.len() - todo.len(), jobs, ..Report::default() };
    let bar = bar(todo.len() as u64, progress == Progress::Bar);
    let started = Instant::now();
    let mut queue = todo.into_iter();
    let mut running: Vec<Running> = Vec::new();
    loop {
        if stop.load(Ordering::Relaxed) {
            rig::supervise::child::stop_all(running.iter_mut().map(|r| &mut r.child));
            bar.abandon();
            return Err(Failure::Interrupted);
        }
        while running.len() < jobs {
            let Some(row) = queue.next() else { break };
            let log = logs.join(format!("{}.log", row.name));
            let args = vec![
                "sweep".to_string(),
                plan.path.display().to_string(),
                "--index".into(),
                row.index.to_string(),
                "--out".into(),
                out.display().to_string(),
                "--worker".into(),
                "--quiet".into(),
            ];
            let name = format!("run {}", row.index);
            let child = Child::spawn(Spawn {
                name: &name,
                binary: &me,
                args,
                log: Some(&log),
                stdout: std::process::Stdio::null(),
                env: vec![(PARENT_ENV, std::process::id().to_string())],
            })?;
            running.push(Running { row, child });
        }
        if running.is_empty() {
            break;
        }
        let mut i = 0;
        while i < running.len() {
            let Some(status) = running[i].child.poll() else {
                i += 1;
                continue;
            };
            let r = running.swap_remove(i);
            report.busy_s += r.child.age().as_secs_f64();
            if status.success() {
                report.ran += 1;
                if progress == Progress::Lines {
                    eprintln!("sweep: run {} done ({:.1} s)", r.row.name, r.child.age().as_secs_f64());
                }
            } else {
                // launch's own last word (with the lines it quotes), else
                // the last line there is
                let lines = r.child.tail(40);
                let from =
                    lines.iter().rposition(|l| l.starts_with("launch: ")).unwrap_or(lines.len().saturating_sub(1));
                let message = match lines.get(from..) {
                    Some(l) if !l.is_empty() => {
                        let l: Vec<&str> = l.iter().map(|s| s.trim()).collect();
                        l.join(" ").trim_start_matches("launch: ").to_string()
                    }
                    _ => format!("its process {}", describe(&status)),
                };
                let log = r.child.log().map(Path::to_path_buf).unwrap_or_default();
                bar.suspend(|| eprintln!("sweep: run {} ({}) failed: {message}", r.row.index, r.row.name));
                report.failed.push(Failed { index: r.row.index, name: r.row.name.clone(), message, log });
            }
            bar.inc(1);
            let per_s = bar.position() as f64 / started.elapsed().as_secs_f64().max(1e-3);
            bar.set_message(format!("{per_s:.2} runs/s, {} failed", report.failed.len()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    bar.finish_and_clear();
    report.wall_s = started.elapsed().as_secs_f64();
    report.failed.sort_by_key(|f| f.index);
    Ok(report)
}

fn bar(n: u64, show: bool) -> ProgressBar {
    let target = if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
    let bar = ProgressBar::with_draw_target(Some(n), target);
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} runs, ETA {eta}, {msg}") {
        bar.set_style(style);
    }
    bar.set_message("0 failed");
    bar
}
