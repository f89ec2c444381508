//! The summary as the table a run prints.

use super::Summary;

/// The table's rows, `  key          value`.
struct Rows(String);

impl Rows {
    fn row(&mut self, k: &str, v: String) {
        self.0.push_str(&format!("  {k:<12} {v}\n"));
    }
}

/// Distance for the table: metres under a kilometre.
fn distance_text(km: f64, mi: f64) -> String {
    if km < 1.0 { format!("{:.0} m", km * 1000.0) } else { format!("{km:.2} km ({mi:.2} mi)") }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_else(|| "-".into())
}

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

impl Summary {
    /// The human-readable table printed at the end of a run.
    pub fn table(&self) -> String {
        let mut r = Rows(String::new());
        self.head_rows(&mut r);
        self.fuel_row(&mut r);
        self.state_rows(&mut r);
        self.energy_rows(&mut r);
        self.realtime_rows(&mut r);
        r.0
    }

    /// The network, the vehicle, a recomputed summary's note, the cycle.
    fn head_rows(&self, r: &mut Rows) {
        if self.recomputed.is_some() {
            r.row("network", format!("{}  (summary recomputed from the record)", self.network));
        } else {
            r.row("network", format!("{}  ({}, {})", self.network, self.mode, self.wait));
        }
        r.row("vehicle", self.vehicle.clone());
        if let Some(rc) = &self.recomputed {
            r.row(
                "cut short",
                format!(
                    "this run stopped at {:.1} s of {:.1} s and wrote no summary: this one is recomputed from its {}record \
                     (a row every {} ms), without the energy audit",
                    rc.recorded_ticks as f64 * bus::TICK_S,
                    rc.planned_ticks as f64 * bus::TICK_S,
                    if rc.record_finished { "" } else { "unfinished " },
                    rc.raster_ms
                ),
            );
        }
        let held = match self.cycle_held_from_s {
            Some(end) => format!(" (the cycle ends at {end:.1} s; its last speed held after it)"),
            None => String::new(),
        };
        r.row(
            "cycle",
            format!(
                "{}  {:.1} s, {}{held}",
                self.cycle,
                self.sim_time_s,
                distance_text(self.distance_km, self.distance_mi)
            ),
        );
    }

    /// Fuel and fuel economy (none for a drive too short to have one).
    fn fuel_row(&self, r: &mut Rows) {
        if self.mpg.is_none() && self.fuel_l_per_100km.is_none() {
            // too short a drive for a fuel economy (UDDS stands for its first 20 s)
            r.row(
                "fuel",
                format!(
                    "{:.1} g  (no L/100km or mpg: the vehicle drove {:.0} m{})",
                    self.fuel_g,
                    self.distance_km * 1000.0,
                    if self.fuel_g > 0.0 { "" } else { " and burnt no fuel" }
                ),
            );
        } else {
            r.row(
                "fuel",
                format!(
                    "{:.1} g  {} L/100km  {} mpg  (SOC-corrected {} mpg)",
                    self.fuel_g,
                    opt(self.fuel_l_per_100km, 2),
                    opt(self.mpg, 1),
                    opt(self.soc_corrected_mpg, 1)
                ),
            );
        }
    }

    /// SOC, tracking, modes, engine starts, the FTP.
    fn state_rows(&self, r: &mut Rows) {
        let t = &self.time_share;
        r.row(
            "SOC",
            format!(
                "start {}  end {}  min {}  max {}",
                pct(self.soc_start_frac),
                pct(self.soc_end_frac),
                pct(self.soc_min_frac),
                pct(self.soc_max_frac)
            ),
        );
        r.row(
            "tracking",
            format!(
                "max {:.2} mph  rms {:.3} mph  (EV max {:.2}, hybrid max {:.2})  violations {}",
                self.speed_error_max_mph,
                self.speed_error_rms_mph,
                self.speed_error_ev_max_mph,
                self.speed_error_hybrid_max_mph,
                self.trace_violation_ticks
            ),
        );
        r.row(
            "modes",
            format!(
                "EV {}  hybrid {}  |  engine off {}  idle {}  power {}",
                pct(t.ev_frac),
                pct(t.hybrid_frac),
                pct(t.engine_off_frac),
                pct(t.engine_idle_frac),
                pct(t.engine_power_frac)
            ),
        );
        r.row("engine", format!("{} starts, {} clutch events", self.engine_start_count, self.clutch_event_count));
        if let Some(j) = &self.jerk {
            r.row(
                "jerk",
                format!(
                    "{:.0} m/s^3 moving (at {:.2} s), {:.0} at the clutch's events (at {:.2} s), {:.0} with the stops",
                    j.moving_max_mps3, j.moving_max_time_s, j.clutch_max_mps3, j.clutch_max_time_s, j.max_mps3
                ),
            );
        }
        if let Some(f) = &self.ftp {
            r.row(
                "FTP",
                format!(
                    "{:.1} mpg bag-weighted, SOC-corrected  (cold UDDS {:.1}, hot UDDS {:.1} mpg; 40 CFR 600)",
                    f.ftp_mpg, f.cold_udds_mpg, f.hot_udds_mpg
                ),
            );
        }
    }

    /// The energy audit, the faults, the run's ticks and wall time.
    fn energy_rows(&self, r: &mut Rows) {
        let a = &self.energy_audit;
        // the closure is a share of the fuel's energy, or of the machines'
        // when no fuel was burnt (EnergyAudit::closure_error_frac)
        let closure = if a.fuel_chemical_j > 0.0 {
            format!("closure {:.3} % of fuel", 100.0 * a.closure_error_frac)
        } else if a.sources_j.abs() + a.sinks_j.abs() > 1.0 {
            format!("closure {:.3} % of the machines' energy (no fuel burnt)", 100.0 * a.closure_error_frac)
        } else {
            format!("closure {:.1} J (nothing moved)", a.closure_error_j)
        };
        if self.recomputed.is_some() {
            r.row("energy", "not in the record (the plant's energy audit is written to the summary at the end)".into());
        } else {
            r.row(
                "energy",
                format!(
                    "fuel {:.2} MJ, battery {:+.3} MJ, wheels {:.2} MJ, friction brakes {:.3} MJ; {closure}",
                    a.fuel_chemical_j / 1e6,
                    a.battery_chemical_j / 1e6,
                    a.wheel_work_positive_j / 1e6,
                    a.friction_brake_j / 1e6,
                ),
            );
        }
        if !self.fault_ticks.is_empty() {
            let f: Vec<String> = self.fault_ticks.iter().map(|(k, v)| format!("{k} {v}")).collect();
            r.row("faults", format!("ticks with: {}", f.join(", ")));
        }
        if self.recomputed.is_some() {
            r.row("run", format!("{} ticks recorded (wall time not in the record)", self.ticks));
        } else {
            r.row(
                "run",
                format!("{} ticks in {:.2} s ({:.0}x real time)", self.ticks, self.wall_time_s, self.realtime_ratio),
            );
        }
    }

    /// A real-time run's lateness, misses and events.
    fn realtime_rows(&self, r: &mut Rows) {
        if let Some(rt) = &self.realtime {
            let missed: Vec<String> = rt
                .units
                .iter()
                .filter(|(_, m)| m.miss_ticks > 0 || m.lost_ticks > 0)
                .map(|(u, m)| {
                    let lost = if m.lost_ticks > 0 { format!(", lost {} ticks", m.lost_ticks) } else { String::new() };
                    format!("{u} {} (longest run {}{lost})", m.miss_ticks, m.longest_miss_run_ticks)
                })
                .collect();
            r.row(
                "real time",
                format!(
                    "lateness p50 {:.0} us  p99 {:.0} us  p99.9 {:.0} us  max {:.0} us;  missed {:.3} % of ticks{}",
                    rt.lateness_p50_us,
                    rt.lateness_p99_us,
                    rt.lateness_p999_us,
                    rt.lateness_max_us,
                    100.0 * rt.missed_tick_frac,
                    if missed.is_empty() { String::new() } else { format!(": {}", missed.join(", ")) }
                ),
            );
            for e in &rt.events {
                r.row("  event", format!("{:>9.3} s  {} {}: {}", e.time_s, e.unit, e.event, e.detail));
            }
        }
    }
}
