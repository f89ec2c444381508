//! The progress bar of a long run: simulated seconds, real-time factor, ETA.

use std::time::Instant;

use bus::TICK_S;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `ticks` ticks, drawn on stderr when `show`.
pub fn bar(ticks: u64, show: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(ticks),
        if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {msg}") {
        bar.set_style(style);
    }
    bar
}

/// Moves the bar to tick `k` of a run started at `started`.
pub fn update(bar: &ProgressBar, k: u64, started: Instant) {
    let wall = started.elapsed().as_secs_f64();
    let sim = k as f64 * TICK_S;
    let total = bar.length().unwrap_or(k.max(1)) as f64 * TICK_S;
    let rtf = if wall > 0.0 { sim / wall } else { 0.0 };
    let eta = if rtf > 0.0 { (total - sim) / rtf } else { 0.0 };
    bar.set_position(k);
    bar.set_message(format!("{sim:.0}/{total:.0} s simulated, {rtf:.0}x real time, ETA {eta:.1} s"));
}
