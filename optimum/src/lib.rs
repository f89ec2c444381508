//! The globally optimal energy management of a cycle: the least fuel any
//! strategy could burn over a speed trace, charge sustaining (the final SOC
//! at least the start's), by dynamic programming over time and SOC on the
//! vehicle file's own maps and losses, quasi-statically ([`model`]).
//!
//! It knows the whole cycle in advance, which no car does: it is the yard
//! stick every strategy is measured against (`launch optimize`).

pub mod dp;
pub mod model;
pub mod summary;

pub use dp::SocGrid;
pub use model::{Choice, ControlGrid, Model, Shell, Step};

use vehicle::Vehicle;

/// What to solve: the grids and the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Time step (s).
    pub dt_s: f64,
    /// SOC grid step (fraction).
    pub soc_step_frac: f64,
    pub soc_start_frac: f64,
    pub control: ControlGrid,
}

/// The grids `launch optimize` solves on unless told otherwise (a sweep's
/// optimum rows too): 1 s steps, SOC by 0.001.
pub const DEFAULT_DT_S: f64 = 1.0;
pub const DEFAULT_SOC_STEP_FRAC: f64 = 0.001;

impl Settings {
    /// The default grids ([`DEFAULT_DT_S`], [`DEFAULT_SOC_STEP_FRAC`], the
    /// default control grid) from a start SOC.
    pub fn from_soc(soc_start_frac: f64) -> Settings {
        Settings {
            dt_s: DEFAULT_DT_S,
            soc_step_frac: DEFAULT_SOC_STEP_FRAC,
            soc_start_frac,
            control: ControlGrid::default(),
        }
    }

    /// The same problem with every grid halved (time excepted).
    pub fn halved(&self) -> Settings {
        Settings { soc_step_frac: 0.5 * self.soc_step_frac, control: self.control.halved(), ..*self }
    }
}

/// One step of the optimal run, as written to `optimum.json`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Point {
    pub t_s: f64,
    pub speed_mps: f64,
    /// SOC at the step's start.
    pub soc_frac: f64,
    pub engine_on: bool,
    pub engine_speed_rpm: f64,
    pub engine_torque_nm: f64,
    pub engine_power_w: f64,
    pub mg1_torque_nm: f64,
    pub mg2_torque_nm: f64,
    /// What the machines drew from the DC bus (W).
    pub bus_w: f64,
    /// Fuel over the step, a start's included (g).
    pub fuel_g: f64,
    /// Chemical energy taken from the battery over the step (J; negative: charged).
    #[serde(default)]
    pub battery_chemical_j: f64,
    /// What a unit of SOC is worth in fuel at the step's start (g), `-dJ/dSOC`
    /// of the cost to go: the co-state of Pontryagin's minimum principle.
    pub costate_g_per_frac: Option<f64>,
}

/// The optimum of a cycle.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Optimum {
    pub vehicle: String,
    pub cycle: String,
    pub dt_s: f64,
    pub soc_step_frac: f64,
    pub engine_speed_step_rpm: f64,
    pub engine_torque_step_nm: f64,
    pub fuel_g: f64,
    /// Of it, the starts' fuel.
    pub start_fuel_g: f64,
    pub starts: u32,
    pub distance_m: f64,
    pub soc_start_frac: f64,
    pub soc_end_frac: f64,
    /// Net chemical energy taken from the battery (J; negative: charged).
    pub battery_chemical_j: f64,
    pub engine_work_j: f64,
    pub engine_on_frac: f64,
    /// The backward pass's cost from the start (g): the forward run's fuel
    /// differs from it by the interpolation between SOC points.
    pub cost_to_go_g: f64,
    pub points: Vec<Point>,
}

/// The header line of `schedule.csv` (after its `# vehicle = V, cycle = C` line).
pub const SCHEDULE_HEADER: &str = "time_s,engine_on,engine_power_w,engine_speed_rpm,soc_frac";

/// What the optimal run did over a stretch of its cycle ([`Optimum::part`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Part {
    pub fuel_g: f64,
    pub distance_m: f64,
    pub battery_chemical_j: f64,
    pub engine_work_j: f64,
}

impl Optimum {
    /// The steps that start in `[from_s, to_s)`, added up: how an FTP bag of
    /// the optimal UDDS is weighed.
    pub fn part(&self, from_s: f64, to_s: f64) -> Part {
        let mut p = Part::default();
        for q in self.points.iter().filter(|q| q.t_s >= from_s && q.t_s < to_s) {
            p.fuel_g += q.fuel_g;
            p.distance_m += q.speed_mps * self.dt_s;
            p.battery_chemical_j += q.battery_chemical_j;
            p.engine_work_j += q.engine_power_w * self.dt_s;
        }
        p
    }

    /// The engine's schedule as `hvc_ecu_follow` reads it (`schedule.csv`):
    /// a comment naming the vehicle and the cycle, the header, one row a step.
    pub fn schedule_csv(&self) -> String {
        use std::fmt::Write;
        let mut s = format!("# vehicle = {}, cycle = {}\n", self.vehicle, self.cycle);
        s.push_str(SCHEDULE_HEADER);
        s.push('\n');
        for p in &self.points {
            let _ = writeln!(
                s,
                "{},{},{:.1},{:.1},{:.6}",
                p.t_s, p.engine_on as u8, p.engine_power_w, p.engine_speed_rpm, p.soc_frac
            );
        }
        s
    }
}

/// Why there is no optimum.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OptimizeError {
    #[error("the cycle is {0:.1} s long: there is nothing to optimise (it needs at least two steps)")]
    TooShort(f64),
    #[error(
        "at t = {t_s:.0} s the cycle asks {wheel_nm:.0} N*m at the wheels at {speed_mps:.1} m/s, \
         more than this vehicle can make in any mode"
    )]
    Unmeetable { t_s: f64, wheel_nm: f64, speed_mps: f64 },
    #[error(
        "no run from SOC {soc:.3} ends charge sustaining within the battery's window \
         ({min:.2} to {max:.2}); try another --soc-start"
    )]
    NoFeasibleRun { soc: f64, min: f64, max: f64 },
    #[error(
        "no run gets past t = {t_s:.0} s ({speed_mps:.1} m/s, asking {wheel_nm:.0} N*m at the wheels): \
         from any SOC and engine state the vehicle cannot follow the trace there within its machines', \
         engine's and battery's limits and the statechart's rules (a run's driver falls behind there); \
         the optimum is of a trace the vehicle can follow"
    )]
    CannotFollow { t_s: f64, speed_mps: f64, wheel_nm: f64 },
    #[error("the SOC grid step {0} is not between 1e-5 and 0.05")]
    BadGrid(f64),
}

/// Solves a cycle given as a speed trace; `progress(done, total)` as the
/// backward pass goes (its steps are the work).
pub fn optimize(
    v: &Vehicle,
    cycle_name: &str,
    times_s: &[f64],
    speeds_mps: &[f64],
    st: &Settings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Optimum, OptimizeError> {
    if !(1e-5..=0.05).contains(&st.soc_step_frac) {
        return Err(OptimizeError::BadGrid(st.soc_step_frac));
    }
    let m = Model::new(v);
    let steps = m.steps(times_s, speeds_mps, st.dt_s);
    if steps.len() < 2 {
        return Err(OptimizeError::TooShort(steps.len() as f64 * st.dt_s));
    }
    let mut choices = Vec::with_capacity(steps.len());
    let ocv_ref = m.battery.ocv.eval(st.soc_start_frac);
    for s in &steps {
        let (ev, on) = m.choices(s, &st.control, ocv_ref);
        if ev.is_empty() && on.is_empty() {
            return Err(OptimizeError::Unmeetable { t_s: s.t_s, wheel_nm: s.wheel_torque_nm, speed_mps: s.speed_mps });
        }
        choices.push(dp::StepChoices { ev, on });
    }
    let b = &m.battery;
    let infeasible = || OptimizeError::NoFeasibleRun { soc: st.soc_start_frac, min: b.soc_min, max: b.soc_max };
    if !(b.soc_min..=b.soc_max).contains(&st.soc_start_frac) {
        return Err(infeasible());
    }
    let grid = SocGrid::around(st.soc_start_frac, st.soc_step_frac, b.soc_min, b.soc_max);
    let total = steps.len();
    let j = dp::backward(&m, &steps, &choices, grid, st.soc_start_frac, &|k| progress(k, total));
    let cost = dp::value_at(&j, st.soc_start_frac);
    let Some((_, run)) = dp::forward(&m, &steps, &choices, &j, st.soc_start_frac) else {
        // a step no state gets past (short of the last: the end's SOC is the start's to meet)
        return Err(match j.dead_end().and_then(|k| steps[..steps.len() - 1].get(k)) {
            Some(s) => OptimizeError::CannotFollow { t_s: s.t_s, speed_mps: s.speed_mps, wheel_nm: s.wheel_torque_nm },
            None => infeasible(),
        });
    };
    let mut o = summarise(&m, v, cycle_name, st, &steps, &run, cost);
    let mut was_on = false;
    for (k, p) in o.points.iter_mut().enumerate() {
        p.costate_g_per_frac = dp::costate_g_per_frac(&j, k, was_on, p.soc_frac);
        was_on = p.engine_on;
    }
    Ok(o)
}

fn summarise(
    m: &Model,
    v: &Vehicle,
    cycle: &str,
    st: &Settings,
    steps: &[Step],
    run: &[dp::Decision],
    cost: f64,
) -> Optimum {
    let mut o = Optimum {
        vehicle: v.name().to_string(),
        cycle: cycle.to_string(),
        dt_s: st.dt_s,
        soc_step_frac: st.soc_step_frac,
        engine_speed_step_rpm: st.control.engine_speed_step_rpm,
        engine_torque_step_nm: st.control.engine_torque_step_nm,
        fuel_g: 0.0,
        start_fuel_g: 0.0,
        starts: 0,
        distance_m: 0.0,
        soc_start_frac: st.soc_start_frac,
        soc_end_frac: run.last().map_or(st.soc_start_frac, |d| d.soc_after),
        battery_chemical_j: 0.0,
        engine_work_j: 0.0,
        engine_on_frac: 0.0,
        cost_to_go_g: cost,
        points: Vec::with_capacity(run.len()),
    };
    let mut on_s = 0.0;
    for (s, d) in steps.iter().zip(run) {
        let c = &d.choice;
        let start_g = if d.start { m.start_fuel_g } else { 0.0 };
        let power = c.engine_speed_radps * c.engine_torque_nm;
        o.fuel_g += c.fuel_g + start_g;
        o.start_fuel_g += start_g;
        o.starts += d.start as u32;
        o.distance_m += s.speed_mps * s.dt_s;
        let chemical_j = (d.soc_before - d.soc_after) * m.battery.capacity_as * m.battery.ocv.eval(d.soc_before);
        o.battery_chemical_j += chemical_j;
        o.engine_work_j += power * s.dt_s;
        if c.engine_on {
            on_s += s.dt_s;
        }
        o.points.push(Point {
            t_s: s.t_s,
            speed_mps: s.speed_mps,
            soc_frac: d.soc_before,
            engine_on: c.engine_on,
            engine_speed_rpm: c.engine_speed_radps / vehicle::RPM_TO_RADPS,
            engine_torque_nm: c.engine_torque_nm,
            engine_power_w: power,
            mg1_torque_nm: c.mg1_torque_nm,
            mg2_torque_nm: c.mg2_torque_nm,
            bus_w: c.bus_w,
            fuel_g: c.fuel_g + start_g,
            battery_chemical_j: chemical_j,
            costate_g_per_frac: None,
        });
    }
    let t = steps.len() as f64 * st.dt_s;
    o.engine_on_frac = if t > 0.0 { on_s / t } else { 0.0 };
    o
}

#[cfg(test)]
mod tests;
