//! What a replay found: per signal, the ticks that differ, and the values
//! at the first divergent tick.

use bus::TICK_S;
use serde::Serialize;

/// One signal that differs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SignalDiff {
    pub signal: String,
    /// Ticks on which it differs.
    pub ticks: u64,
    pub first_tick: u64,
    /// The largest `|a - b| / max(|a|, |b|, 1)` seen.
    pub max_rel: f64,
}

/// A value at the first divergent tick.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FirstDiff {
    pub signal: String,
    pub recorded: f64,
    pub replayed: f64,
}

/// The outcome of a replay.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub record: String,
    pub unit: String,
    pub binary: String,
    pub build: String,
    pub vehicle: String,
    pub cycle: String,
    pub ticks: u64,
    pub tolerance: f64,
    /// The record was not finished (its run did not end normally).
    pub record_unfinished: bool,
    /// Ticks on which at least one signal differs.
    pub differing_ticks: u64,
    /// A real-time record: ticks on which the unit's recorded frame was not
    /// its own of that tick (held, or rewritten by a safe state), not compared.
    pub held_ticks: u64,
    pub first_divergent_tick: Option<u64>,
    pub first: Vec<FirstDiff>,
    pub signals: Vec<SignalDiff>,
    pub wall_time_s: f64,
}

impl ReplayReport {
    pub fn identical(&self) -> bool {
        self.differing_ticks == 0
    }

    /// What `launch replay` prints.
    pub fn text(&self) -> String {
        let mut s = format!(
            "replay {} ({}, build {}) on {}: {} ticks ({:.3} s) of {} over {}, in {:.2} s\n",
            self.unit,
            self.binary,
            self.build,
            self.record,
            self.ticks,
            self.ticks as f64 * TICK_S,
            self.vehicle,
            self.cycle,
            self.wall_time_s
        );
        if self.record_unfinished {
            s.push_str("  (the record is unfinished: its run did not end normally; every row it holds was replayed)\n");
        }
        if self.held_ticks > 0 {
            s.push_str(&format!(
                "  ({} ticks not compared: the real-time record holds the unit's previous frame or a safe state there)\n",
                self.held_ticks
            ));
        }
        if self.identical() {
            if self.tolerance == 0.0 {
                s.push_str(&format!("  identical: every signal of {} on every tick, bit for bit\n", self.unit));
            } else {
                s.push_str(&format!(
                    "  identical within tolerance {:e}: every signal of {} on every tick\n",
                    self.tolerance, self.unit
                ));
            }
            return s;
        }
        let k = self.first_divergent_tick.unwrap_or(0);
        s.push_str(&format!(
            "  differs: first at tick {k} ({:.3} s); {} of {} ticks differ{}\n",
            k as f64 * TICK_S,
            self.differing_ticks,
            self.ticks,
            if self.tolerance > 0.0 { format!(" beyond tolerance {:e}", self.tolerance) } else { String::new() }
        ));
        let w = self.signals.iter().map(|d| d.signal.len()).chain(self.first.iter().map(|d| d.signal.len())).max();
        let w = w.unwrap_or(10);
        s.push_str(&format!("  at tick {k}:\n"));
        for d in &self.first {
            s.push_str(&format!("    {:<w$}  recorded {:<24} replayed {}\n", d.signal, d.recorded, d.replayed));
        }
        s.push_str("  ticks that differ, per signal:\n");
        for d in &self.signals {
            s.push_str(&format!(
                "    {:<w$}  {:>9} ticks  first at tick {:<9} largest relative difference {:.3e}\n",
                d.signal, d.ticks, d.first_tick, d.max_rel
            ));
        }
        s
    }
}
