//! The follower (`hvc_ecu_follow`): an HVC that plays a schedule instead of
//! deciding. `launch optimize` writes the optimal schedule of a cycle
//! (`schedule.csv`: for each step whether the engine runs, at what power and
//! speed, and the SOC the optimum passes through); the follower starts and
//! stops the engine and asks its power by the clock. It knows the cycle in
//! advance, which no car does: run through the full 1 kHz plant it shows
//! how much of the optimum the dynamic model keeps.
//!
//! The statechart stays the shell, as for ECMS: it still cranks, idles,
//! syncs and stops the engine, and its SOC limits and braking rule still
//! hold. A start is asked `lead_s` before the schedule's, as cranking and
//! the sync to the hybrid speed take that long. With
//! `soc_feedback_w_per_frac` above 0 the engine power is corrected by the
//! gap between the schedule's SOC and the battery's (what the plant's losses
//! beyond the model's take goes into fuel then, not into the battery).

use std::path::Path;

use input::ParamError;

/// The follower's parameters (`[units.hvc_ecu.params]` when the
/// `hvc_ecu_follow` binary runs as the HVC).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FollowTuning {
    /// The schedule (`launch optimize`'s `schedule.csv`); a path in a
    /// network file is relative to the file (every `*_file` parameter is).
    pub schedule_file: String,
    /// Share of the battery's limits the HVC plans to use.
    pub battery_limit_margin_frac: f64,
    /// A start is asked this long before the schedule's (s).
    pub lead_s: f64,
    /// Engine power added per unit of SOC below the schedule's (W; 0: none).
    pub soc_feedback_w_per_frac: f64,
}

impl Default for FollowTuning {
    fn default() -> Self {
        FollowTuning {
            schedule_file: String::new(),
            battery_limit_margin_frac: 0.95,
            lead_s: 1.0,
            soc_feedback_w_per_frac: 0.0,
        }
    }
}

/// One step of a schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduleStep {
    pub engine_on: bool,
    pub engine_power_w: f64,
    pub engine_speed_radps: f64,
    /// SOC at the step's start.
    pub soc_frac: f64,
}

/// A schedule: steps of `dt_s` from t = 0, for a vehicle and a cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub vehicle: String,
    pub cycle: String,
    pub dt_s: f64,
    pub steps: Vec<ScheduleStep>,
}

pub use optimum::SCHEDULE_HEADER;

impl Schedule {
    /// Parses `schedule.csv`: `# vehicle = NAME, cycle = NAME` comment,
    /// the header, then one row per step at equal steps from 0.
    pub fn parse(text: &str) -> Result<Schedule, String> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
        let (vehicle, cycle) = match lines.next() {
            Some((_, l)) => parse_origin(l)?,
            None => return Err("the file is empty; `launch optimize` writes schedule.csv".into()),
        };
        match lines.next() {
            Some((_, l)) if l == SCHEDULE_HEADER => {}
            Some((n, l)) => return Err(format!("line {n}: `{l}`: expected the header `{SCHEDULE_HEADER}`")),
            None => return Err("no header and no steps".into()),
        }
        let mut times = Vec::new();
        let mut steps = Vec::new();
        for (n, l) in lines {
            let (t, s) = parse_row(l).map_err(|e| format!("line {n}: `{l}`: {e}"))?;
            times.push(t);
            steps.push(s);
        }
        if steps.len() < 2 {
            return Err("fewer than two steps".into());
        }
        let dt_s = times[1] - times[0];
        let even = times.iter().enumerate().all(|(k, t)| (t - k as f64 * dt_s).abs() < 1e-6 * dt_s.max(1.0));
        if !(times[0] == 0.0 && dt_s > 0.0 && even) {
            return Err("the steps must start at time_s = 0 and be equally spaced".into());
        }
        Ok(Schedule { vehicle, cycle, dt_s, steps })
    }

    /// Reads and parses a schedule file; the error names it.
    pub fn load(path: &Path) -> Result<Schedule, String> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            format!(
                "schedule_file {}: {e}; make it with `launch optimize --vehicle V --cycle C` (it writes \
                 out/optimum-V-C/schedule.csv)",
                path.display()
            )
        })?;
        Schedule::parse(&text).map_err(|e| format!("schedule_file {}: {e}", path.display()))
    }

    /// The step at `t_s` (the last one after the end).
    pub fn at(&self, t_s: f64) -> &ScheduleStep {
        let k = (t_s.max(0.0) / self.dt_s) as usize;
        &self.steps[k.min(self.steps.len() - 1)]
    }

    /// The SOC the schedule passes through at `t_s` (linear between steps).
    pub fn soc_at(&self, t_s: f64) -> f64 {
        let x = t_s.max(0.0) / self.dt_s;
        let k = (x as usize).min(self.steps.len() - 1);
        let next = self.steps.get(k + 1).map_or(self.steps[k].soc_frac, |s| s.soc_frac);
        let f = (x - k as f64).clamp(0.0, 1.0);
        self.steps[k].soc_frac + f * (next - self.steps[k].soc_frac)
    }
}

fn parse_origin(l: &str) -> Result<(String, String), String> {
    let body = l.strip_prefix('#').ok_or("the first line must be `# vehicle = NAME, cycle = NAME`")?;
    let mut vehicle = None;
    let mut cycle = None;
    for part in body.split(',') {
        match part.split_once('=').map(|(k, v)| (k.trim(), v.trim())) {
            Some(("vehicle", v)) => vehicle = Some(v.to_string()),
            Some(("cycle", v)) => cycle = Some(v.to_string()),
            _ => {}
        }
    }
    match (vehicle, cycle) {
        (Some(v), Some(c)) => Ok((v, c)),
        _ => Err("the first line must be `# vehicle = NAME, cycle = NAME`".into()),
    }
}

fn parse_row(l: &str) -> Result<(f64, ScheduleStep), String> {
    let f: Vec<&str> = l.split(',').map(str::trim).collect();
    if f.len() != 5 {
        return Err(format!("{} fields, expected 5", f.len()));
    }
    let num = |i: usize, name: &str| -> Result<f64, String> {
        match f[i].parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!("{name} `{}` is not a finite number", f[i])),
        }
    };
    let engine_on = match f[1] {
        "0" => false,
        "1" => true,
        other => return Err(format!("engine_on `{other}` is neither 0 nor 1")),
    };
    let power = num(2, "engine_power_w")?;
    let speed = num(3, "engine_speed_rpm")?;
    let soc = num(4, "soc_frac")?;
    if power < 0.0 || speed < 0.0 || !(0.0..=1.0).contains(&soc) {
        return Err("engine power and speed must be 0 or more and soc_frac between 0 and 1".into());
    }
    let step = ScheduleStep {
        engine_on,
        engine_power_w: power,
        engine_speed_radps: speed * vehicle::RPM_TO_RADPS,
        soc_frac: soc,
    };
    Ok((num(0, "time_s")?, step))
}

/// The follower's strategy state.
#[derive(Debug, Clone)]
pub struct Follower {
    pub tuning: FollowTuning,
    pub schedule: Schedule,
}

impl Follower {
    /// The follower of a run: its tuning checked, its schedule loaded and
    /// checked against the run's vehicle and cycle.
    pub fn new(t: &FollowTuning, vehicle: &str, cycle: &str) -> Result<Follower, ParamError> {
        let unit = "hvc_ecu";
        let table = |message: String| ParamError::Table { unit: unit.into(), message };
        input::param_in(unit, "battery_limit_margin_frac", t.battery_limit_margin_frac, (0.0, 1.0), true)?;
        input::param_in(unit, "lead_s", t.lead_s, (0.0, 10.0), false)?;
        input::param_in(unit, "soc_feedback_w_per_frac", t.soc_feedback_w_per_frac, (0.0, 1e8), false)?;
        if t.schedule_file.is_empty() {
            return Err(table("schedule_file is missing: the follower plays `launch optimize`'s schedule.csv".into()));
        }
        let schedule = Schedule::load(Path::new(&t.schedule_file)).map_err(table)?;
        if schedule.vehicle != vehicle || schedule.cycle != cycle {
            return Err(table(format!(
                "schedule_file {} is the optimum of {} over {}, and this run is {vehicle} over {cycle}; \
                 run `launch optimize` for this vehicle and cycle",
                t.schedule_file, schedule.vehicle, schedule.cycle
            )));
        }
        Ok(Follower { tuning: t.clone(), schedule })
    }

    /// Whether the engine is to run at `t_s` (a start asked `lead_s` early).
    pub fn engine_wanted(&self, t_s: f64) -> bool {
        self.schedule.at(t_s).engine_on || self.schedule.at(t_s + self.tuning.lead_s).engine_on
    }

    /// The engine power and speed at `t_s`, the power corrected by the SOC gap.
    pub fn engine_point(&self, t_s: f64, soc_frac: f64) -> (f64, f64) {
        let s = self.schedule.at(t_s);
        let gap = self.schedule.soc_at(t_s) - soc_frac;
        (s.engine_power_w + self.tuning.soc_feedback_w_per_frac * gap, s.engine_speed_radps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# vehicle = prius-2010, cycle = udds\n\
        time_s,engine_on,engine_power_w,engine_speed_rpm,soc_frac\n\
        0,0,0,0,0.65\n1,1,12000,1500,0.64\n2,1,15000,1600,0.645\n3,0,0,0,0.65\n";

    #[test]
    fn a_schedule_parses_and_is_looked_up_by_time() {
        let s = Schedule::parse(TEXT).unwrap();
        assert_eq!((s.vehicle.as_str(), s.cycle.as_str(), s.dt_s, s.steps.len()), ("prius-2010", "udds", 1.0, 4));
        assert!(!s.at(0.99).engine_on && s.at(1.0).engine_on && s.at(2.5).engine_power_w == 15000.0);
        assert!(!s.at(100.0).engine_on);
        assert!((s.soc_at(1.5) - 0.6425).abs() < 1e-12);
        let f = Follower { tuning: FollowTuning { lead_s: 0.5, ..FollowTuning::default() }, schedule: s };
        assert!(f.engine_wanted(0.6) && !f.engine_wanted(0.4) && f.engine_wanted(2.9) && !f.engine_wanted(3.2));
    }

    #[test]
    fn the_optimums_schedule_reads_back() {
        let point = |t_s: f64, on: bool| optimum::Point {
            t_s,
            speed_mps: 10.0,
            soc_frac: 0.65 - 0.001 * t_s,
            engine_on: on,
            engine_speed_rpm: if on { 1500.0 } else { 0.0 },
            engine_torque_nm: 0.0,
            engine_power_w: if on { 12_345.6 } else { 0.0 },
            mg1_torque_nm: 0.0,
            mg2_torque_nm: 0.0,
            bus_w: 0.0,
            fuel_g: 0.0,
            battery_chemical_j: 0.0,
            costate_g_per_frac: None,
        };
        let o = optimum::Optimum {
            vehicle: "prius-2010".into(),
            cycle: "udds".into(),
            dt_s: 1.0,
            soc_step_frac: 0.001,
            engine_speed_step_rpm: 100.0,
            engine_torque_step_nm: 4.0,
            fuel_g: 0.0,
            start_fuel_g: 0.0,
            starts: 1,
            distance_m: 0.0,
            soc_start_frac: 0.65,
            soc_end_frac: 0.65,
            battery_chemical_j: 0.0,
            engine_work_j: 0.0,
            engine_on_frac: 0.5,
            cost_to_go_g: 0.0,
            points: vec![point(0.0, false), point(1.0, true), point(2.0, true)],
        };
        let s = Schedule::parse(&o.schedule_csv()).unwrap();
        assert_eq!((s.vehicle.as_str(), s.cycle.as_str(), s.dt_s, s.steps.len()), ("prius-2010", "udds", 1.0, 3));
        assert!(s.at(1.5).engine_on && (s.at(1.5).engine_power_w - 12_345.6).abs() < 1e-9);
        assert!((s.at(2.0).engine_speed_radps - 1500.0 * vehicle::RPM_TO_RADPS).abs() < 1e-9);
        assert!((s.soc_at(2.0) - 0.648).abs() < 1e-9);
    }

    #[test]
    fn a_bad_schedule_says_which_line_and_why() {
        let bad = |text: &str| Schedule::parse(text).unwrap_err();
        assert!(bad("").contains("empty"));
        assert!(bad("time_s\n").contains("first line"));
        let h = "# vehicle = a, cycle = b\n";
        assert!(bad(&format!("{h}time_s,x\n")).contains("line 2"));
        let head = format!("{h}{SCHEDULE_HEADER}\n");
        assert!(bad(&format!("{head}0,2,0,0,0.5\n1,0,0,0,0.5\n")).contains("line 3: `0,2,0,0,0.5`: engine_on"));
        assert!(bad(&format!("{head}0,0,nan,0,0.5\n1,0,0,0,0.5\n")).contains("engine_power_w"));
        assert!(bad(&format!("{head}0,0,0,0,0.5\n2,0,0,0,0.5\n5,0,0,0,0.5\n")).contains("equally spaced"));
        assert!(bad(&format!("{head}0,0,-5,0,0.5\n1,0,0,0,0.5\n")).contains("0 or more"));
    }
}
