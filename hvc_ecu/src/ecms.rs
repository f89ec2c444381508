//! Equivalent consumption minimisation (ECMS, report section 2.2): the
//! energy management of the `hvc_ecu_ecms` build.
//!
//! Every [`EVAL_EVERY_TICKS`] ticks the strategy prices each way of meeting
//! the driver's wheel power `P_w` in grams of fuel per second:
//!
//! ```text
//! J(P_e) = m_fuel(P_e) + s(SOC) * P_batt(P_w, P_e) / LHV
//! P_t    = P_el(P_w, P_e) + P_boost + P_aux    battery terminal power: the
//!                                   machines' (with their losses), the boost
//!                                   converter's loss, the accessories
//! P_batt = P_t + R_batt * I^2       the battery's own loss, I = P_t / OCV
//!          (times the coulombic efficiency when charging: what is stored)
//! s(SOC) = s0 + k_soc * (SOC_target - SOC)        (SOC feedback)
//! ```
//!
//! `m_fuel` is the engine's fuel map at the speed the HVC would run it at
//! for that power (the optimal line, within MG1's speed limit by Eq. 15).
//! EV is `P_e = 0` with the engine off; the engine's candidates run from its
//! minimum power to what it can make at that speed, within the battery's
//! limits. The equivalence factor `s` turns battery energy into the fuel
//! it will cost (or save) later; raising it as SOC falls keeps the vehicle
//! charge-sustaining.
//!
//! On/off: the cost advantage of running the engine (EV cost minus the best
//! engine cost, g/s) is integrated; the engine is wanted once the integral
//! reaches the start cost `start_cost_g`, and no longer once it falls to
//! minus that. While the engine cannot drive (below the hybrid speed,
//! braking, at standstill) running it only costs its idle fuel, so an idling
//! engine is stopped after about `2 * start_cost_g / idle fuel` seconds.
//! The statechart of Fig. 4.2 stays the shell: it still starts, idles,
//! syncs and stops the engine, and its SOC limits and braking rule still
//! hold; ECMS replaces only its start/stop rules and the hybrid power split.

use blocks::FirstOrderLag;
use input::ParamError;

use vehicle::PowerModel;
use vehicle::Vehicle;

/// The strategy re-prices the options every 10 ms.
pub const EVAL_EVERY_TICKS: u64 = 10;
/// Engine power candidates between the minimum and the maximum.
const CANDIDATES: usize = 24;
/// The engine power request follows the optimum through this lag (s), so
/// that re-pricing never steps the engine torque.
const POWER_SMOOTHING_S: f64 = 0.3;

/// The ECMS build's tunable parameters (`[units.hvc_ecu.params]` when the
/// `hvc_ecu_ecms` binary runs as the HVC).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EcmsTuning {
    /// Share of the battery's limits the HVC plans to use.
    pub battery_limit_margin_frac: f64,
    /// SOC the feedback steers to [default: the middle of the vehicle's
    /// `soc_low_frac` .. `soc_high_frac`].
    pub soc_target_frac: Option<f64>,
    /// Equivalence factor at the target SOC (J of fuel per J from the battery).
    pub equivalence_factor: f64,
    /// Rise of the equivalence factor per unit of SOC below the target.
    pub soc_feedback_per_frac: f64,
    /// Rise of the equivalence factor per unit of SOC below the target and
    /// second (the integral part of the feedback; 0: proportional only).
    pub soc_feedback_per_frac_s: f64,
    /// The least power the engine is run at in hybrid [default: the
    /// vehicle's `engine_min_power_w`].
    pub engine_min_power_w: Option<f64>,
    /// Fuel the cost advantage must add up to before the engine starts (or
    /// fall to, negated, before it stops).
    pub start_cost_g: f64,
}

impl Default for EcmsTuning {
    fn default() -> Self {
        EcmsTuning {
            battery_limit_margin_frac: 0.95,
            soc_target_frac: None,
            equivalence_factor: 3.0,
            soc_feedback_per_frac: 15.0,
            soc_feedback_per_frac_s: 0.02,
            start_cost_g: 0.2,
            engine_min_power_w: None,
        }
    }
}

impl EcmsTuning {
    /// Checks the values; the error names the parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |k: &str, v: f64, allowed: &str| Err(ParamError::range("hvc_ecu", k, v, allowed));
        let t = self;
        input::param_in("hvc_ecu", "battery_limit_margin_frac", t.battery_limit_margin_frac, (0.0, 1.0), true)?;
        if let Some(s) = t.soc_target_frac
            && !(s.is_finite() && s > 0.0 && s < 1.0)
        {
            return bad("soc_target_frac", s, "between 0 and 1");
        }
        if !(t.equivalence_factor.is_finite() && t.equivalence_factor > 0.0 && t.equivalence_factor <= 20.0) {
            return bad("equivalence_factor", t.equivalence_factor, "above 0 to 20");
        }
        if !(t.soc_feedback_per_frac.is_finite() && (0.0..=1000.0).contains(&t.soc_feedback_per_frac)) {
            return bad("soc_feedback_per_frac", t.soc_feedback_per_frac, "0 to 1000");
        }
        if !(t.soc_feedback_per_frac_s.is_finite() && (0.0..=100.0).contains(&t.soc_feedback_per_frac_s)) {
            return bad("soc_feedback_per_frac_s", t.soc_feedback_per_frac_s, "0 to 100");
        }
        if let Some(p) = t.engine_min_power_w
            && !(p.is_finite() && p >= 0.0)
        {
            return bad("engine_min_power_w", p, "0 or more");
        }
        if !(t.start_cost_g.is_finite() && t.start_cost_g > 0.0 && t.start_cost_g <= 100.0) {
            return bad("start_cost_g", t.start_cost_g, "above 0 to 100");
        }
        Ok(())
    }
}

/// What the strategy looks at, each evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EcmsInputs {
    pub soc_frac: f64,
    /// The driver's wheel power request (>= 0).
    pub wheel_torque_req_nm: f64,
    /// The wheel torque the machines are to make, as a generalised force on
    /// the MG2 coordinate (N*m at MG2).
    pub q_req_nm: f64,
    pub mg2_speed_radps: f64,
    /// The machines' torque limits at their speeds now (N*m, >= 0).
    pub mg1_limit_nm: f64,
    pub mg2_limit_nm: f64,
    /// The engine can drive at this vehicle speed (the statechart's hybrid
    /// speed, or its exit speed once in hybrid).
    pub hybrid_possible: bool,
    /// The engine speed range MG1's speed limit allows now (Eq. 15).
    pub engine_speed_lo_radps: f64,
    pub engine_speed_hi_radps: f64,
    /// The battery's limits the HVC plans with (W, >= 0).
    pub discharge_limit_w: f64,
    pub charge_limit_w: f64,
}

/// The strategy's decision, held between evaluations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcmsDecision {
    pub engine_wanted: bool,
    /// Engine power request for hybrid mode (smoothed).
    pub engine_power_w: f64,
    /// The equivalence factor of the last evaluation.
    pub equivalence: f64,
    /// The integrated cost advantage of running the engine (g).
    pub advantage_g: f64,
}

/// The ECMS energy management.
#[derive(Debug, Clone)]
pub struct Ecms {
    t: EcmsTuning,
    soc_target: f64,
    lhv_j_per_g: f64,
    min_power_w: f64,
    max_power_w: f64,
    idle_fuel_gps: f64,
    r_ohm: f64,
    charge_efficiency: f64,
    k1: f64,
    k2: f64,
    mg1: PowerModel,
    mg2: PowerModel,
    v: Vehicle,
    optimum_w: f64,
    power: FirstOrderLag,
    d: EcmsDecision,
    ticks: u64,
    /// The integral part of the equivalence factor.
    integral: f64,
}

impl Ecms {
    pub fn new(v: &Vehicle, t: &EcmsTuning) -> Ecms {
        let c = &v.spec.control;
        let e = &v.spec.engine;
        let idle = e.idle_speed_rpm * vehicle::RPM_TO_RADPS;
        Ecms {
            t: *t,
            soc_target: t.soc_target_frac.unwrap_or(0.5 * (c.soc_low_frac + c.soc_high_frac)),
            lhv_j_per_g: e.fuel_lhv_j_per_kg / 1000.0,
            min_power_w: t.engine_min_power_w.unwrap_or(c.engine_min_power_w),
            max_power_w: v.optimal_line.max_power_w,
            idle_fuel_gps: v.engine_maps.fuel_rate_gps(idle, 0.0),
            r_ohm: v.spec.battery.internal_resistance_ohm,
            charge_efficiency: v.spec.battery.charge_efficiency_frac,
            k1: v.ratios.k1,
            k2: v.ratios.k2,
            mg1: PowerModel::new(&v.spec.mg1),
            mg2: PowerModel::new(&v.spec.mg2),
            v: v.clone(),
            optimum_w: 0.0,
            power: FirstOrderLag::new(POWER_SMOOTHING_S, 0.0),
            d: EcmsDecision {
                engine_wanted: false,
                engine_power_w: 0.0,
                equivalence: t.equivalence_factor,
                advantage_g: 0.0,
            },
            ticks: 0,
            integral: 0.0,
        }
    }

    pub fn soc_target_frac(&self) -> f64 {
        self.soc_target
    }

    /// The equivalence factor at a SOC.
    pub fn equivalence(&self, soc_frac: f64) -> f64 {
        (self.t.equivalence_factor + self.t.soc_feedback_per_frac * (self.soc_target - soc_frac) + self.integral)
            .clamp(0.5, 20.0)
    }

    /// The battery's chemical power (W) for a power drawn from the DC bus:
    /// through the boost converter (where there is one, taken at its highest
    /// voltage), plus the accessories and the battery's resistive loss; of a
    /// charging power only the coulombic efficiency's share is stored.
    fn chemical_w(&self, bus_w: f64, soc: f64) -> f64 {
        let el = &self.v.spec.electrical;
        let ocv = self.v.battery_ocv.eval(soc).max(1.0);
        let bus_v = el.boost_voltage_v.unwrap_or(ocv);
        let terminal_w = bus_w + el.boost_loss_w(bus_w / ocv, ocv, bus_v) + el.aux_load_w;
        let i = terminal_w / ocv;
        let chemical = terminal_w + self.r_ohm * i * i;
        if chemical < 0.0 { chemical * self.charge_efficiency } else { chemical }
    }

    /// The most power the engine makes within the speed range.
    fn power_cap_w(&self, hi: f64) -> f64 {
        (0.95 * self.v.engine_maps.full_load_nm.eval(hi) * hi).min(self.max_power_w)
    }

    /// Battery terminal power (W) of the machines' torques at their speeds.
    fn machines_w(&self, t_g: f64, w_g: f64, t_m: f64, w_m: f64) -> f64 {
        self.mg1.electric_w(t_g, w_g) + self.mg2.electric_w(t_m, w_m)
    }

    /// Cost of EV (g/s) and the best engine option (power, g/s).
    pub fn price(&self, x: &EcmsInputs) -> (f64, Option<(f64, f64)>) {
        let s = self.equivalence(x.soc_frac);
        let batt_cost = |terminal_w: f64| s * self.chemical_w(terminal_w, x.soc_frac) / self.lhv_j_per_g;
        let (k1, k2) = (self.k1, self.k2);
        let w_m = x.mg2_speed_radps;
        // EV: the clutch grounds the carrier, MG1 turns at k2 w_m and shares the torque 1:1
        let (t_m, t_g) = crate::config::split_ev(x.q_req_nm, k2, x.mg2_limit_nm, x.mg1_limit_nm);
        let ev_terminal = self.machines_w(t_g, k2 * w_m, t_m, w_m);
        let met = (t_m + k2 * t_g - x.q_req_nm).abs() < 1e-6 * (1.0 + x.q_req_nm.abs());
        let ev = if ev_terminal > x.discharge_limit_w || !met { f64::INFINITY } else { batt_cost(ev_terminal) };
        if !x.hybrid_possible || x.wheel_torque_req_nm <= 0.0 {
            // the engine could only idle next to EV
            return (ev, Some((0.0, ev + self.idle_fuel_gps)));
        }
        let (lo, hi) = (x.engine_speed_lo_radps, x.engine_speed_hi_radps.max(x.engine_speed_lo_radps));
        let cap = self.power_cap_w(hi);
        let p_min = self.min_power_w.min(cap);
        let mut best: Option<(f64, f64)> = None;
        for i in 0..CANDIDATES {
            let p_e = p_min + (cap - p_min) * i as f64 / (CANDIDATES - 1) as f64;
            let w_e = self.v.optimal_line.speed_for_power_radps(p_e).clamp(lo, hi);
            let t_e = p_e / w_e.max(1.0);
            // MG1 holds the engine speed (its torque balances the engine's
            // on the engine coordinate), MG2 makes up the wheel torque
            let t_g = -t_e / k1;
            let w_g = k1 * w_e + k2 * w_m;
            let t_m = x.q_req_nm - k2 * t_g;
            if t_g.abs() > x.mg1_limit_nm || t_m.abs() > x.mg2_limit_nm {
                continue;
            }
            let terminal = self.machines_w(t_g, w_g, t_m, w_m);
            if terminal > x.discharge_limit_w || -terminal > x.charge_limit_w {
                continue;
            }
            let j = self.v.engine_maps.fuel_rate_gps(w_e, t_e) + batt_cost(terminal);
            if best.is_none_or(|(_, b)| j < b) {
                best = Some((p_e, j));
            }
        }
        (ev, best)
    }

    /// One tick: re-prices every [`EVAL_EVERY_TICKS`], integrates the
    /// advantage, and returns the decision.
    pub fn step(&mut self, x: &EcmsInputs, dt_s: f64) -> EcmsDecision {
        if self.ticks.is_multiple_of(EVAL_EVERY_TICKS) {
            let dt = dt_s * EVAL_EVERY_TICKS as f64;
            self.integral =
                (self.integral + self.t.soc_feedback_per_frac_s * (self.soc_target - x.soc_frac) * dt).clamp(-2.0, 2.0);
            let (ev, best) = self.price(x);
            let advantage = match best {
                Some((p, j)) => {
                    self.optimum_w = p;
                    if ev.is_infinite() { f64::INFINITY } else { ev - j }
                }
                None => {
                    self.optimum_w = 0.0;
                    -self.idle_fuel_gps
                }
            };
            let c = self.t.start_cost_g;
            let acc = if advantage.is_infinite() { c } else { self.d.advantage_g + advantage * dt };
            self.d.advantage_g = acc.clamp(-c, c);
            if !self.d.engine_wanted && self.d.advantage_g >= c {
                self.d.engine_wanted = true;
            } else if self.d.engine_wanted && self.d.advantage_g <= -c {
                self.d.engine_wanted = false;
            }
            self.d.equivalence = self.equivalence(x.soc_frac);
        }
        self.ticks += 1;
        let target = if self.optimum_w > 0.0 { self.optimum_w } else { self.min_power_w };
        self.d.engine_power_w = self.power.step(target, dt_s);
        self.d
    }

    /// The smoothed engine power restarts from `p` (entering hybrid).
    pub fn reset_power(&mut self, p: f64) {
        self.power.reset_to(p);
    }

    pub fn decision(&self) -> EcmsDecision {
        self.d
    }
}

/// The hybrid speed thresholds in m/s (for [`EcmsInputs::hybrid_possible`]).
pub fn hybrid_speeds_mps(v: &Vehicle) -> (f64, f64) {
    (v.spec.control.hybrid_speed_mps(false), v.spec.control.hybrid_speed_mps(true))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle::MPH_TO_MPS;

    fn seed() -> Vehicle {
        Vehicle::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml")).unwrap()
    }

    /// Cruising at 35 mph, asking 300 N*m at the wheels.
    fn cruise(v: &Vehicle, soc: f64) -> EcmsInputs {
        let speed = 35.0 * MPH_TO_MPS;
        let w_m = v.ratios.mg2_speed_from_wheel(speed / v.spec.body.wheel_radius_m);
        EcmsInputs {
            soc_frac: soc,
            wheel_torque_req_nm: 300.0,
            q_req_nm: 300.0 / v.ratios.wheel_per_mg2_torque(),
            mg2_speed_radps: w_m,
            mg1_limit_nm: 150.0,
            mg2_limit_nm: 300.0,
            hybrid_possible: true,
            engine_speed_lo_radps: 80.0,
            engine_speed_hi_radps: 500.0,
            discharge_limit_w: 80_000.0,
            charge_limit_w: 80_000.0,
        }
    }

    #[test]
    fn equivalence_rises_as_soc_falls() {
        let e = Ecms::new(&seed(), &EcmsTuning::default());
        let t = e.soc_target_frac();
        assert!((t - 0.65).abs() < 1e-12, "the middle of the 60-70 % window");
        assert!(e.equivalence(t - 0.05) > e.equivalence(t));
        assert!(e.equivalence(t) > e.equivalence(t + 0.05));
        assert_eq!(e.equivalence(t), EcmsTuning::default().equivalence_factor);
    }

    #[test]
    fn low_soc_makes_the_engine_cheaper_and_charging_harder() {
        let v = seed();
        let e = Ecms::new(&v, &EcmsTuning::default());
        let (ev_lo, best_lo) = e.price(&cruise(&v, 0.55));
        let (ev_hi, best_hi) = e.price(&cruise(&v, 0.75));
        let (p_lo, j_lo) = best_lo.unwrap();
        let (p_hi, j_hi) = best_hi.unwrap();
        assert!(ev_lo - j_lo > ev_hi - j_hi, "the engine's advantage grows as SOC falls");
        assert!(j_lo < ev_lo, "at 55 % SOC the engine is cheaper");
        assert!(p_lo >= p_hi, "and makes more power to charge: {p_lo} vs {p_hi}");
    }

    #[test]
    fn ev_beyond_the_battery_limit_starts_the_engine_at_once() {
        let v = seed();
        let mut e = Ecms::new(&v, &EcmsTuning::default());
        let x = EcmsInputs { discharge_limit_w: 1000.0, ..cruise(&v, 0.75) };
        assert!(e.price(&x).0.is_infinite());
        assert!(e.step(&x, 0.001).engine_wanted);
    }

    #[test]
    fn an_engine_that_cannot_drive_is_given_up_after_its_idle_fuel_adds_up() {
        let v = seed();
        let t = EcmsTuning::default();
        let mut e = Ecms::new(&v, &t);
        let x = EcmsInputs { discharge_limit_w: 1000.0, ..cruise(&v, 0.55) };
        assert!(e.step(&x, 0.001).engine_wanted);
        // standing still: running the engine only costs its idle fuel
        let stand = EcmsInputs { hybrid_possible: false, wheel_torque_req_nm: 0.0, q_req_nm: 0.0, ..cruise(&v, 0.65) };
        let idle_gps = v.engine_maps.fuel_rate_gps(v.spec.engine.idle_speed_rpm * vehicle::RPM_TO_RADPS, 0.0);
        let expect_s = 2.0 * t.start_cost_g / idle_gps;
        let mut ticks = 0u64;
        while e.step(&stand, 0.001).engine_wanted {
            ticks += 1;
            assert!(ticks < 100_000, "never given up");
        }
        let s = ticks as f64 * 0.001;
        assert!((s - expect_s).abs() < 0.05 * expect_s + 0.02, "given up after {s} s, expected {expect_s} s");
    }

    #[test]
    fn bad_tuning_names_the_parameter() {
        let bad = EcmsTuning { equivalence_factor: -1.0, ..EcmsTuning::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("equivalence_factor = -1"));
        let bad = EcmsTuning { soc_target_frac: Some(1.5), ..EcmsTuning::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("soc_target_frac"));
        assert!(EcmsTuning::default().validate().is_ok());
    }
}
