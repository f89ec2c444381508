//! The sizes a run may write, checked before anything starts: its record
//! (the rows on its raster) and its bus logs (every tick).

use std::path::PathBuf;

use bus::TICKS_PER_S;

use super::DEFAULT_MAX_RECORD_GB;
use crate::failure::Failure;

/// The record's size for a run of `ticks`: its rows times the bytes of a
/// row (and of a CSV line).
pub fn record_size_bytes(ticks: u64, raster_ms: u64, csv: bool) -> f64 {
    let rows = ticks.div_ceil(raster_ms.max(1)) + 1;
    let channels = record::mdf_channels();
    // a CSV value is about 12 characters with its comma
    let csv_row = if csv { 12 * channels.len() } else { 0 };
    rows as f64 * (record::mdf::record_size_of(&channels) + csv_row) as f64
}

/// A record larger than the limit is refused before anything starts.
pub(super) fn check_record_size(
    duration_s: f64,
    raster_ms: u64,
    csv: bool,
    max_gb: Option<f64>,
) -> Result<(), Failure> {
    let limit_gb = max_gb.unwrap_or(DEFAULT_MAX_RECORD_GB);
    let ticks = (duration_s * TICKS_PER_S as f64).round() as u64;
    let gb = record_size_bytes(ticks, raster_ms, csv) / 1e9;
    if gb > limit_gb {
        return Err(Failure::Input(format!(
            "the record would take about {gb:.1} GB ({duration_s} s, a row every {raster_ms} ms{}), above the limit of \
             {limit_gb} GB: give a coarser --raster-ms, a shorter --duration, or --max-record-gb {} to allow it",
            if csv { ", and signals.csv" } else { "" },
            gb.ceil()
        )));
    }
    Ok(())
}

/// `--can-log`'s files: each a format ([`canbus::LogFormat`]), made absolute (the plant writes them, making
/// their directories), none twice, none larger than the record's limit.
pub(super) fn checked_can_logs(
    paths: &[PathBuf],
    duration_s: f64,
    fd: bool,
    max_gb: Option<f64>,
) -> Result<Vec<PathBuf>, Failure> {
    let limit_gb = max_gb.unwrap_or(DEFAULT_MAX_RECORD_GB);
    let ticks = (duration_s * TICKS_PER_S as f64).round() as u64;
    let bus = if fd { canbus::Bus::Fd } else { canbus::Bus::Classic };
    let mut out: Vec<PathBuf> = Vec::new();
    for p in paths {
        let format = canbus::LogFormat::of(p).map_err(|e| Failure::Input(format!("--can-log {e}")))?;
        let abs = std::path::absolute(p).map_err(|e| Failure::Input(format!("--can-log {}: {e}", p.display())))?;
        if out.contains(&abs) {
            return Err(Failure::Input(format!("--can-log {}: given twice", p.display())));
        }
        let gb = canbus::log_bytes(ticks, bus, format) / 1e9;
        if gb > limit_gb {
            return Err(Failure::Input(format!(
                "--can-log {}: the bus log of every tick would take about {gb:.1} GB ({duration_s} s), above the limit \
                 of {limit_gb} GB: give a shorter --duration, or --max-record-gb {} to allow it",
                p.display(),
                gb.ceil()
            )));
        }
        out.push(abs);
    }
    Ok(out)
}
