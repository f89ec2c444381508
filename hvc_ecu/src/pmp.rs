//! Pontryagin's minimum principle with SOC feedback: the energy management
//! of the `hvc_ecu_adaptive` build.
//!
//! The globally optimal run of a cycle (`launch optimize`, the `optimum`
//! crate) minimises, at every step, the Hamiltonian
//!
//! ```text
//! H(u) = m_fuel(u) + λ * (SOC - SOC_after(u))        (g, over the step)
//! ```
//!
//! over the controls `u` the powertrain allows, where the co-state `λ` is
//! what a unit of SOC is worth in fuel (`-dJ/dSOC` of the optimum's cost to
//! go). Charge sustaining keeps `λ` nearly constant over a cycle: a strategy
//! that knew it would be near the optimum. This one does not know it; it
//! adapts it from the SOC alone, no cycle preview:
//!
//! ```text
//! λ = λ0 * (1 + k_p * (SOC_target - SOC) + I),   dI/dt = k_i * (SOC_target - SOC)
//! ```
//!
//! `SOC_target` is the SOC at key-on (charge sustaining about where the
//! trip began) unless the tuning names one. Why this and not ECMS's
//! equivalence factor on an approximate price: the controls and their
//! prices are the optimum's own ([`optimum::Model`]: the same engine grid,
//! EV splits, machine, converter, battery and mesh losses), so the only
//! gap to the optimum left is the co-state's adaptation and the start and
//! stop decisions, each a number one can read off a run.
//!
//! On/off: the advantage of running the engine (H of EV minus the best H
//! with the engine driving, g/s) is integrated; the engine is wanted once
//! it adds up to `start_cost_g`, and given up once it falls to minus
//! `stop_cost_g` (stopping costs nothing but the next start: the small
//! margin only keeps it from chattering). Stopped by the statechart while
//! it cannot drive (braking, standing), it is wanted again only once
//! driving with it pays for a start. The statechart stays the shell.
//!
//! How close it comes is measured, not assumed: on the realistic Prius it
//! loses most against the optimum at launches, where the optimum (which
//! sees the cycle) has the engine running as the car pulls away, and this
//! strategy starts it only once EV has cost more for a while (README,
//! "Strategies against the optimum").

use blocks::FirstOrderLag;
use input::ParamError;
use optimum::{Choice, ControlGrid, Model, Step};
use vehicle::Vehicle;

/// The engine power request follows the optimum through this lag (s).
const POWER_SMOOTHING_S: f64 = 0.3;

/// The adaptive build's parameters (`[units.hvc_ecu.params]` when the
/// `hvc_ecu_adaptive` binary runs as the HVC).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PmpTuning {
    /// Share of the battery's limits the HVC plans to use.
    pub battery_limit_margin_frac: f64,
    /// SOC the feedback steers to [default: the SOC at key-on].
    pub soc_target_frac: Option<f64>,
    /// The co-state at the target SOC: grams of fuel a unit of SOC is worth.
    pub costate_g_per_frac: f64,
    /// Relative rise of the co-state per unit of SOC below the target.
    pub soc_feedback_per_frac: f64,
    /// Relative rise per unit of SOC below the target and second (the
    /// integral part; 0: proportional only).
    pub soc_feedback_per_frac_s: f64,
    /// Fuel the engine's advantage must add up to before it starts.
    pub start_cost_g: f64,
    /// Fuel its disadvantage must add up to before it stops (stopping
    /// costs nothing but the next start: this only keeps it from chattering).
    pub stop_cost_g: f64,
    /// The controls are priced again this often (s).
    pub eval_period_s: f64,
    /// The engine grid the controls are taken from (rpm, N*m).
    pub engine_speed_step_rpm: f64,
    pub engine_torque_step_nm: f64,
}

impl Default for PmpTuning {
    fn default() -> Self {
        PmpTuning {
            battery_limit_margin_frac: 0.95,
            soc_target_frac: None,
            costate_g_per_frac: 290.0,
            soc_feedback_per_frac: 3.0,
            soc_feedback_per_frac_s: 0.02,
            start_cost_g: 0.05,
            stop_cost_g: 0.1,
            eval_period_s: 0.1,
            engine_speed_step_rpm: 100.0,
            engine_torque_step_nm: 4.0,
        }
    }
}

impl PmpTuning {
    /// Checks the values; the error names the parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        let u = "hvc_ecu";
        let t = self;
        input::param_in(u, "battery_limit_margin_frac", t.battery_limit_margin_frac, (0.0, 1.0), true)?;
        if let Some(s) = t.soc_target_frac {
            input::param_in(u, "soc_target_frac", s, (0.0, 1.0), true)?;
        }
        input::param_in(u, "costate_g_per_frac", t.costate_g_per_frac, (0.0, 1e5), true)?;
        input::param_in(u, "soc_feedback_per_frac", t.soc_feedback_per_frac, (0.0, 1000.0), false)?;
        input::param_in(u, "soc_feedback_per_frac_s", t.soc_feedback_per_frac_s, (0.0, 100.0), false)?;
        input::param_in(u, "start_cost_g", t.start_cost_g, (0.0, 100.0), true)?;
        input::param_in(u, "stop_cost_g", t.stop_cost_g, (0.0, 100.0), true)?;
        input::param_in(u, "eval_period_s", t.eval_period_s, (0.001, 1.0), false)?;
        input::param_in(u, "engine_speed_step_rpm", t.engine_speed_step_rpm, (10.0, 1000.0), false)?;
        input::param_in(u, "engine_torque_step_nm", t.engine_torque_step_nm, (0.5, 50.0), false)?;
        Ok(())
    }
}

/// What the strategy looks at, each evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PmpInputs {
    pub soc_frac: f64,
    pub speed_mps: f64,
    /// The driver's wheel torque request (N*m; negative: braking).
    pub wheel_torque_req_nm: f64,
    /// The engine can drive at this vehicle speed (the statechart allows hybrid).
    pub hybrid_possible: bool,
    /// The engine turns (the statechart has not stopped it).
    pub engine_running: bool,
}

/// The strategy's decision, held between evaluations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PmpDecision {
    pub engine_wanted: bool,
    /// Engine power for hybrid mode (smoothed) and the speed to run it at.
    pub engine_power_w: f64,
    pub engine_speed_radps: f64,
    /// The co-state of the last evaluation (g per unit of SOC).
    pub costate_g_per_frac: f64,
    /// The integrated advantage of running the engine (g).
    pub advantage_g: f64,
}

/// The minimum-principle energy management.
#[derive(Debug, Clone)]
pub struct Pmp {
    t: PmpTuning,
    model: Model,
    grid: ControlGrid,
    soc_target: Option<f64>,
    idle_fuel_gps: f64,
    min_power_w: f64,
    integral: f64,
    best: Option<Choice>,
    power: FirstOrderLag,
    d: PmpDecision,
    ticks: u64,
}

impl Pmp {
    pub fn new(v: &Vehicle, t: &PmpTuning) -> Pmp {
        let idle = v.spec.engine.idle_speed_rpm * vehicle::RPM_TO_RADPS;
        Pmp {
            t: *t,
            model: Model::new(v),
            grid: ControlGrid {
                engine_speed_step_rpm: t.engine_speed_step_rpm,
                engine_torque_step_nm: t.engine_torque_step_nm,
                ..ControlGrid::default()
            },
            soc_target: t.soc_target_frac,
            idle_fuel_gps: v.engine_maps.fuel_rate_gps(idle, 0.0),
            min_power_w: v.spec.control.engine_min_power_w,
            integral: 0.0,
            best: None,
            power: FirstOrderLag::new(POWER_SMOOTHING_S, 0.0),
            d: PmpDecision {
                engine_wanted: false,
                engine_power_w: 0.0,
                engine_speed_radps: 0.0,
                costate_g_per_frac: t.costate_g_per_frac,
                advantage_g: 0.0,
            },
            ticks: 0,
        }
    }

    /// The SOC the feedback steers to (`None` before the first tick, when
    /// it is the SOC at key-on).
    pub fn soc_target_frac(&self) -> Option<f64> {
        self.soc_target
    }

    /// The co-state at a SOC (g per unit of SOC).
    pub fn costate(&self, soc_frac: f64, target: f64) -> f64 {
        let rel = 1.0 + self.t.soc_feedback_per_frac * (target - soc_frac) + self.integral;
        self.t.costate_g_per_frac * rel.clamp(0.1, 10.0)
    }

    /// The Hamiltonian (g per second) of the best EV control and of the
    /// best control with the engine driving (and that control).
    pub fn price(&self, x: &PmpInputs, costate: f64) -> (f64, Option<(f64, Choice)>) {
        let m = &self.model;
        let step =
            Step { t_s: 0.0, dt_s: 1.0, speed_mps: x.speed_mps.max(0.0), wheel_torque_nm: x.wheel_torque_req_nm };
        let ocv = m.battery.ocv.eval(x.soc_frac);
        let h = |c: &Choice| {
            m.battery_step(x.soc_frac, ocv, c, 0.0, 1.0).map(|soc1| c.fuel_g + costate * (x.soc_frac - soc1))
        };
        let ev_h = m.ev_choices(&step, &self.grid, ocv).iter().filter_map(h).fold(f64::INFINITY, f64::min);
        if !x.hybrid_possible || x.wheel_torque_req_nm <= 0.0 {
            // the engine could only idle next to EV
            return (ev_h, None);
        }
        let mut best: Option<(f64, Choice)> = None;
        for c in m.engine_choices(&step, &self.grid, ocv).iter().filter(|c| c.engine_torque_nm > 0.0) {
            if let Some(j) = h(c)
                && best.is_none_or(|(b, _)| j < b)
            {
                best = Some((j, *c));
            }
        }
        (ev_h, best)
    }

    /// One tick of `dt_s`: prices the controls every `eval_period_s`,
    /// integrates the advantage, and returns the decision.
    pub fn step(&mut self, x: &PmpInputs, dt_s: f64) -> PmpDecision {
        let target = *self.soc_target.get_or_insert(x.soc_frac);
        let every = ((self.t.eval_period_s / dt_s).round() as u64).max(1);
        if self.ticks.is_multiple_of(every) {
            let dt = dt_s * every as f64;
            let err = target - x.soc_frac;
            self.integral = (self.integral + self.t.soc_feedback_per_frac_s * err * dt).clamp(-0.5, 2.0);
            let costate = self.costate(x.soc_frac, target);
            let (ev, best) = self.price(x, costate);
            let advantage = match best {
                Some((j, c)) => {
                    self.best = Some(c);
                    if ev.is_infinite() { f64::INFINITY } else { ev - j }
                }
                None => {
                    self.best = None;
                    if ev.is_infinite() { 0.0 } else { -self.idle_fuel_gps }
                }
            };
            let (c, c_stop) = (self.t.start_cost_g, self.t.stop_cost_g);
            let mut acc = if advantage.is_infinite() { c } else { self.d.advantage_g + advantage * dt };
            if best.is_none() && !x.engine_running {
                // stopped (braking, standing): it is wanted again only once
                // driving with it pays for a start, not for what it paid before
                acc = acc.min(0.0);
                self.d.engine_wanted = false;
            }
            // running, its advantage is kept between -c_stop and c_stop;
            // stopped, between -c and c
            let (lo, hi) = if self.d.engine_wanted { (-c_stop, c_stop) } else { (-c, c) };
            self.d.advantage_g = acc.clamp(lo, hi);
            if !self.d.engine_wanted && self.d.advantage_g >= c {
                self.d.engine_wanted = true;
                self.d.advantage_g = c_stop;
            } else if self.d.engine_wanted && self.d.advantage_g <= -c_stop {
                self.d.engine_wanted = false;
                self.d.advantage_g = 0.0;
            }
            self.d.costate_g_per_frac = costate;
        }
        self.ticks += 1;
        let (p, w) = match self.best {
            Some(c) => (c.engine_speed_radps * c.engine_torque_nm, c.engine_speed_radps),
            None => (self.min_power_w, 0.0),
        };
        self.d.engine_power_w = self.power.step(p, dt_s);
        self.d.engine_speed_radps = w;
        self.d
    }

    /// The smoothed engine power restarts from `p` (entering hybrid).
    pub fn reset_power(&mut self, p: f64) {
        self.power.reset_to(p);
    }

    pub fn decision(&self) -> PmpDecision {
        self.d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prius() -> Vehicle {
        Vehicle::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap()
    }

    fn cruise(soc: f64) -> PmpInputs {
        PmpInputs {
            soc_frac: soc,
            speed_mps: 20.0,
            wheel_torque_req_nm: 250.0,
            hybrid_possible: true,
            engine_running: true,
        }
    }

    #[test]
    fn the_costate_rises_as_soc_falls_below_the_target() {
        let p = Pmp::new(&prius(), &PmpTuning::default());
        assert!(p.costate(0.60, 0.65) > p.costate(0.65, 0.65));
        assert!(p.costate(0.65, 0.65) > p.costate(0.70, 0.65));
        assert_eq!(p.costate(0.65, 0.65), PmpTuning::default().costate_g_per_frac);
    }

    #[test]
    fn a_dearer_soc_makes_the_engine_run_and_charge_harder() {
        let v = prius();
        let p = Pmp::new(&v, &PmpTuning::default());
        let (ev_lo, on_lo) = p.price(&cruise(0.6), 100.0);
        let (ev_hi, on_hi) = p.price(&cruise(0.6), 600.0);
        let (j_lo, c_lo) = on_lo.unwrap();
        let (j_hi, c_hi) = on_hi.unwrap();
        assert!(ev_hi - j_hi > ev_lo - j_lo, "the engine's advantage grows with the co-state");
        let power = |c: &Choice| c.engine_speed_radps * c.engine_torque_nm;
        assert!(power(&c_hi) > power(&c_lo), "and it makes more power: {} vs {}", power(&c_hi), power(&c_lo));
    }

    #[test]
    fn standing_still_the_engine_is_given_up_and_the_target_is_the_key_on_soc() {
        let mut p = Pmp::new(&prius(), &PmpTuning::default());
        let stand = PmpInputs { engine_running: true, ..PmpInputs { soc_frac: 0.64, ..PmpInputs::default() } };
        p.d.engine_wanted = true;
        let mut ticks = 0;
        while p.step(&stand, 0.001).engine_wanted {
            ticks += 1;
            assert!(ticks < 100_000, "never given up");
        }
        assert_eq!(p.soc_target_frac(), Some(0.64));
    }

    #[test]
    fn bad_tuning_names_the_parameter() {
        let bad = PmpTuning { costate_g_per_frac: 0.0, ..PmpTuning::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("costate_g_per_frac = 0"));
        assert!(PmpTuning::default().validate().is_ok());
    }
}
