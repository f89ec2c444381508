//! The hybrid vehicle controller (HVC), the report's top-level ECU (section
//! 4.2): mode selection by the statechart of Figure 4.2 ([`modes`]), torque
//! request from the pedals, torque coordination between engine, MG1 and MG2,
//! brake blending, engine start/stop and the clutch on carrier 1.
//!
//! Torque coordination, by state:
//!
//! - **EV, engine off, clutch engaged**: the wheel torque request is split
//!   MG2 : MG1 = 1 : 1 (equal machines, near-equal ratios); regenerative
//!   braking uses both.
//! - **Clutch released (engine starting, idling, stopping)**: MG2 alone makes
//!   the wheel torque and cancels MG1's reaction on the ring (`k2 T_mg1`,
//!   with only the part of MG1's torque that reaches the sun gear: what
//!   spins MG1's rotor up or down does not; at speed, pulling the engine to
//!   rest swings MG1 by ~800 rad/s in under a second); MG1 cranks, idles
//!   free, or pulls the engine to rest.
//! - **Hybrid**: the engine power is the driver's wheel power plus a charge
//!   power looked up by SOC; its speed comes from the optimal power-speed
//!   line; MG1 holds that speed (Eq. 15). MG2 makes up exactly the wheel
//!   torque the driver asked for, so surplus engine power goes to MG1
//!   generation and the battery, never to the wheels (unlike the report's
//!   run at t = 480 s).
//! - **Braking**: regeneration up to the machines' limits and the battery's
//!   charge limit, faded out near standstill; the rest goes to the friction
//!   brakes.

mod config;
pub mod ecms;
pub mod follow;
pub mod modes;
pub mod pmp;

use blocks::{FirstOrderLag, RateLimiter};
use bus::{Controller, EngineMode, EngineState, HvcCmd, HvcState, Inputs, Sensors, TICK_S, UnitId, VehicleMode};
use statig::blocking::StateMachine;
use statig::prelude::IntoStateMachineExt;
use vehicle::{MPH_TO_MPS, PowerModel, RPM_TO_RADPS, Vehicle};

use config::{Braking, EngineCase, HvcConfig};
use ecms::{Ecms, EcmsTuning};
use follow::{FollowTuning, Follower};
use input::ParamError;
use modes::{Conditions, ModeLogic, ModeParams};
use pmp::{Pmp, PmpInputs, PmpTuning};

/// Smoothing of MG1's acceleration estimate (s).
const MG1_ACCEL_SMOOTHING_S: f64 = 0.005;
/// Rate of the engine speed target (rad/s²): cranking, speed changes, stopping.
const ENGINE_SPEED_RATE_RADPS2: f64 = 300.0;
/// In idle, MG1 holds the idle speed while the engine still makes more than
/// this torque (after leaving hybrid mode its torque decays with its lag);
/// below it MG1 lets go and the engine ECU's idle speed control holds the
/// engine on its own.
const IDLE_HANDOVER_TORQUE_NM: f64 = 8.0;
/// The rate-limited target is smoothed by a lag of this time constant, so the
/// acceleration it asks of MG1 fades in and out instead of stepping.
const ENGINE_SPEED_SMOOTHING_S: f64 = 0.05;
/// The clutch engages once the engine has come down to this speed: the
/// slip it then takes up in one tick is a jolt at the wheels.
pub const ENGINE_STOPPED_RPM: f64 = 3.0;
/// A friction clutch engages once the engine has come down to this speed:
/// the lock then ends the engine's deceleration (its own friction's, and
/// the clutch's as its pressure builds), which MG1's inertia couples to
/// the ring, at a few tens of rad/s².
pub const CLUTCH_ENGAGE_RADPS: f64 = 0.02;
/// With a friction clutch, MG1's speed loop lets the stopping engine go
/// below this speed (it would land it at its ramp's deceleration, about
/// 300 rad/s², which coming to rest ends in a tick): MG1 then pulls the
/// engine with [`LANDING_PULL_NM`] on carrier 1, and the engine comes to
/// rest at a few rad/s² before the clutch engages.
pub const ENGINE_LANDING_RADPS: f64 = 5.0;
/// MG1's pull on carrier 1 while the engine lands (N*m): more than the
/// ring's drag through MG1's inertia as the car accelerates, which would
/// otherwise hold the engine turning slowly against its own friction.
pub const LANDING_PULL_NM: f64 = 4.0;
/// EV runs up to this share of the speed at which MG1 (turning with the
/// ring while the engine stands) reaches its limit.
const EV_MAX_SPEED_SHARE: f64 = 0.9;

/// The fastest EV speed (m/s): with the engine at rest MG1 turns at
/// `k2 ω_mg2` (Eq. 15), clutch or not; above this the engine must turn.
pub fn ev_max_speed_mps(v: &Vehicle) -> f64 {
    let r = v.ratios;
    let mg2_max = EV_MAX_SPEED_SHARE * v.spec.mg1.max_speed_rpm * RPM_TO_RADPS / r.k2;
    mg2_max * (r.rho2 / r.final_drive) * v.spec.body.wheel_radius_m
}

/// The HVC's tunable parameters (`[units.hvc_ecu.params]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HvcTuning {
    /// Share of the battery's limits the HVC plans to use (the rest absorbs
    /// the error of its loss estimate and one tick of delay).
    pub battery_limit_margin_frac: f64,
}

/// What [`HvcTuning`] allows, in calibration order (the ECMS build's
/// further parameters are set from the network file only).
pub const PARAMS: &[bus::ParamSpec] = &[bus::ParamSpec {
    name: "battery_limit_margin_frac",
    min: 0.0,
    max: 1.0,
    min_exclusive: true,
    doc: "share of the battery's power limits the HVC plans to use",
}];

impl Default for HvcTuning {
    fn default() -> Self {
        HvcTuning { battery_limit_margin_frac: 0.95 }
    }
}

/// The build label of the rule-based HVC binary.
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));
/// The build label of the ECMS binary (`hvc_ecu_ecms`).
pub const ECMS_BUILD: &str = concat!("hvc_ecu_ecms ", env!("CARGO_PKG_VERSION"));
/// The build label of the follower binary (`hvc_ecu_follow`).
pub const FOLLOW_BUILD: &str = concat!("hvc_ecu_follow ", env!("CARGO_PKG_VERSION"));
/// The build label of the adaptive binary (`hvc_ecu_adaptive`).
pub const ADAPTIVE_BUILD: &str = concat!("hvc_ecu_adaptive ", env!("CARGO_PKG_VERSION"));

/// How the HVC decides when the engine runs and, in hybrid, at what power:
/// one arm per strategy, each a near-pure function of the tick.
#[derive(Debug)]
pub enum Strategy {
    /// The rule-based HVC of Fig. 4.2: the statechart's SOC and power rules
    /// start and stop the engine; in hybrid the engine makes the driver's
    /// wheel power plus a charge power looked up by SOC.
    Rules,
    /// ECMS ([`ecms`]): it prices engine on against engine off and picks
    /// the hybrid power; the statechart stays the shell.
    Ecms(Box<Ecms>),
    /// The follower ([`follow`]): it plays `launch optimize`'s schedule by
    /// the clock (it knows the cycle, which a car does not).
    Follow(Box<Follower>),
    /// Pontryagin's minimum principle with SOC feedback ([`pmp`]): the
    /// optimum's own controls and prices, its co-state adapted from the SOC.
    Adaptive(Box<Pmp>),
}

impl Strategy {
    /// Whether the strategy wants the engine on now (`None`: the
    /// statechart's own rules decide).
    fn wants_engine(&mut self, cfg: &HvcConfig, in_hybrid: bool, x: EngineCase<'_>) -> Option<bool> {
        match self {
            Strategy::Rules => None,
            Strategy::Ecms(ecms) => Some(ecms.step(&cfg.ecms_inputs(in_hybrid, &x), TICK_S).engine_wanted),
            Strategy::Follow(f) => Some(f.engine_wanted(x.s.tick as f64 * TICK_S)),
            Strategy::Adaptive(p) => {
                let s = x.s;
                let i = PmpInputs {
                    soc_frac: s.battery_soc_frac,
                    speed_mps: s.vehicle_speed_mps,
                    wheel_torque_req_nm: x.torque_req,
                    hybrid_possible: cfg.hybrid_possible(in_hybrid, s.vehicle_speed_mps),
                    engine_running: s.engine_speed_radps > 0.5 * cfg.idle_radps,
                };
                Some(p.step(&i, TICK_S).engine_wanted)
            }
        }
    }

    /// The engine power in hybrid (`entered`: hybrid began this tick), and
    /// its speed where the strategy sets one (`None`: the optimal line's
    /// for the power).
    fn hybrid_point(
        &mut self,
        v: &Vehicle,
        s: &Sensors,
        entered: bool,
        power_req: f64,
        chg_lim: f64,
    ) -> (f64, Option<f64>) {
        let engine_power_now = s.engine_torque_nm.max(0.0) * s.engine_speed_radps;
        let speed = |w: f64| Some(w).filter(|w| *w > 0.0);
        match self {
            Strategy::Rules => (power_req + v.charge_power.eval(s.battery_soc_frac).min(0.8 * chg_lim), None),
            Strategy::Ecms(ecms) => {
                if entered {
                    ecms.reset_power(engine_power_now);
                }
                (ecms.decision().engine_power_w, None)
            }
            Strategy::Follow(f) => {
                let (p, w) = f.engine_point(s.tick as f64 * TICK_S, s.battery_soc_frac);
                (p, speed(w))
            }
            Strategy::Adaptive(p) => {
                if entered {
                    p.reset_power(engine_power_now);
                }
                let d = p.decision();
                (d.engine_power_w, speed(d.engine_speed_radps))
            }
        }
    }
}

/// What the HVC remembers from one tick to the next.
struct HvcMemory {
    modes: StateMachine<ModeLogic>,
    engine_speed_target: RateLimiter,
    engine_speed_smooth: FirstOrderLag,
    braking_time_s: f64,
    last_state: HvcState,
    /// The engine has reached its warm-up temperature (or needs no warm-up).
    warmed_up: bool,
    /// MG1 holds the engine speed in idle (see [`IDLE_HANDOVER_TORQUE_NM`]).
    mg1_holds_idle: bool,
    mg1_last_speed_radps: Option<f64>,
    /// MG1's angular acceleration, from its speed, smoothed (rad/s^2).
    mg1_accel: FirstOrderLag,
}

/// The hybrid vehicle controller: its configuration, its calibratable
/// tuning, its strategy, and what it remembers.
pub struct HvcEcu {
    cfg: HvcConfig,
    tuning: HvcTuning,
    strategy: Strategy,
    st: HvcMemory,
}

impl std::fmt::Debug for HvcEcu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HvcEcu")
            .field("state", &self.state())
            .field("braking_time_s", &self.st.braking_time_s)
            .field("logic", self.st.modes.inner())
            .finish_non_exhaustive()
    }
}

impl HvcEcu {
    pub fn new(v: &Vehicle) -> HvcEcu {
        HvcEcu::tuned(v, &HvcTuning::default())
    }

    /// The HVC of a run, with `[units.hvc_ecu.params]`.
    pub fn from_params(v: &Vehicle, params: &toml::Table) -> Result<HvcEcu, ParamError> {
        let t: HvcTuning = input::params(UnitId::HvcEcu.name(), params)?;
        let p = &PARAMS[0];
        input::param_in("hvc_ecu", p.name, t.battery_limit_margin_frac, (p.min, p.max), p.min_exclusive)?;
        Ok(HvcEcu::tuned(v, &t))
    }

    /// The ECMS build's HVC (`hvc_ecu_ecms`), with `[units.hvc_ecu.params]`
    /// read as [`EcmsTuning`].
    pub fn ecms_from_params(v: &Vehicle, params: &toml::Table) -> Result<HvcEcu, ParamError> {
        let t: EcmsTuning = input::params(UnitId::HvcEcu.name(), params)?;
        t.validate()?;
        Ok(HvcEcu::with_ecms(v, &t))
    }

    /// The follower build's HVC (`hvc_ecu_follow`), with
    /// `[units.hvc_ecu.params]` read as [`FollowTuning`]; its schedule must
    /// be the optimum of this vehicle (by name) over `cycle`.
    pub fn follow_from_params(v: &Vehicle, cycle: &str, params: &toml::Table) -> Result<HvcEcu, ParamError> {
        let t: FollowTuning = input::params(UnitId::HvcEcu.name(), params)?;
        let f = Follower::new(&t, v.name(), cycle)?;
        let h = HvcEcu::tuned(v, &HvcTuning { battery_limit_margin_frac: t.battery_limit_margin_frac });
        Ok(HvcEcu { strategy: Strategy::Follow(Box::new(f)), ..h })
    }

    /// The adaptive build's HVC (`hvc_ecu_adaptive`), with
    /// `[units.hvc_ecu.params]` read as [`PmpTuning`].
    pub fn adaptive_from_params(v: &Vehicle, params: &toml::Table) -> Result<HvcEcu, ParamError> {
        let t: PmpTuning = input::params(UnitId::HvcEcu.name(), params)?;
        t.validate()?;
        let h = HvcEcu::tuned(v, &HvcTuning { battery_limit_margin_frac: t.battery_limit_margin_frac });
        Ok(HvcEcu { strategy: Strategy::Adaptive(Box::new(Pmp::new(v, &t))), ..h })
    }

    /// The HVC with ECMS energy management.
    pub fn with_ecms(v: &Vehicle, t: &EcmsTuning) -> HvcEcu {
        let h = HvcEcu::tuned(v, &HvcTuning { battery_limit_margin_frac: t.battery_limit_margin_frac });
        HvcEcu { strategy: Strategy::Ecms(Box::new(Ecms::new(v, t))), ..h }
    }

    /// The strategy (and its state, for ECMS).
    pub fn strategy(&self) -> &Strategy {
        &self.strategy
    }

    /// The ECMS state, in the ECMS build.
    pub fn ecms(&self) -> Option<&Ecms> {
        match &self.strategy {
            Strategy::Ecms(e) => Some(e),
            Strategy::Rules | Strategy::Follow(_) | Strategy::Adaptive(_) => None,
        }
    }

    pub fn tuned(v: &Vehicle, t: &HvcTuning) -> HvcEcu {
        let c = &v.spec.control;
        let e = &v.spec.engine;
        let idle = e.idle_speed_rpm * RPM_TO_RADPS;
        let p = ModeParams {
            soc_low_frac: c.soc_low_frac,
            soc_high_frac: c.soc_high_frac,
            soc_emergency_frac: c.soc_emergency_frac,
            hybrid_min_speed_mps: c.hybrid_min_speed_mph * MPH_TO_MPS,
            hybrid_exit_speed_mps: c.hybrid_exit_speed_mph * MPH_TO_MPS,
            brake_clutch_time_s: c.brake_clutch_time_s,
            engine_start_power_w: c.engine_start_power_w,
            engine_stop_power_w: c.engine_stop_power_w,
            ev_max_speed_mps: ev_max_speed_mps(v),
            engine_started_radps: 0.9 * idle,
            engine_stopped_radps: match v.spec.clutch {
                Some(_) => CLUTCH_ENGAGE_RADPS,
                None => ENGINE_STOPPED_RPM * RPM_TO_RADPS,
            },
            clutch_waits_for_lock: v.spec.clutch.is_some(),
        };
        let (_, mg1_limits) = v.spec.mg1.controller_params();
        let (_, mg2_limits) = v.spec.mg2.controller_params();
        let cfg = HvcConfig {
            v: v.clone(),
            mg1_limits,
            mg2_limits,
            mg1_power: PowerModel::new(&v.spec.mg1),
            mg2_power: PowerModel::new(&v.spec.mg2),
            idle_radps: idle,
            max_engine_radps: e.max_speed_rpm * RPM_TO_RADPS,
            mg1_max_radps: mg1_limits.max_speed_radps,
            mg1_inertia_kgm2: v.spec.mg1.rotor_inertia_kgm2 + v.spec.gears.ps_sun_inertia_kgm2,
        };
        let st = HvcMemory {
            modes: ModeLogic::new(p).state_machine(),
            engine_speed_target: RateLimiter::new(ENGINE_SPEED_RATE_RADPS2, ENGINE_SPEED_RATE_RADPS2, 0.0),
            engine_speed_smooth: FirstOrderLag::new(ENGINE_SPEED_SMOOTHING_S, 0.0),
            braking_time_s: 0.0,
            last_state: HvcState::EvEngineOff,
            warmed_up: false,
            mg1_holds_idle: false,
            mg1_last_speed_radps: None,
            mg1_accel: FirstOrderLag::new(MG1_ACCEL_SMOOTHING_S, 0.0),
        };
        HvcEcu { cfg, tuning: *t, strategy: Strategy::Rules, st }
    }

    /// The statechart's current leaf state.
    pub fn state(&self) -> HvcState {
        self.st.modes.state().id()
    }
}

impl Controller for HvcEcu {
    type Output = HvcCmd;
    const UNIT: UnitId = UnitId::HvcEcu;

    fn params(&self) -> &'static [bus::ParamSpec] {
        PARAMS
    }

    fn param(&self, index: usize) -> Option<f64> {
        (index == 0).then_some(self.tuning.battery_limit_margin_frac)
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), bus::CalibrationError> {
        if index != 0 {
            return Err(bus::CalibrationError::NotSettable { unit: "hvc_ecu", index });
        }
        self.tuning.battery_limit_margin_frac = value;
        Ok(())
    }

    fn step(&mut self, inputs: &Inputs<'_>) -> HvcCmd {
        let s = inputs.sensors;
        let d = inputs.driver;
        let v = &self.cfg.v;
        let r = v.ratios;
        let speed = s.vehicle_speed_mps;
        let wheel_w = s.wheel_speed_radps;

        // torque request from the pedals
        let torque_req = self.cfg.torque_request_nm(d, speed);
        self.st.braking_time_s = if torque_req < 0.0 { self.st.braking_time_s + TICK_S } else { 0.0 };
        let power_req = (torque_req * wheel_w).max(0.0);

        // the engine speed range MG1's speed limit allows (Eq. 15)
        let g_max = 0.95 * self.cfg.mg1_max_radps;
        let w_lo = ((-g_max - r.k2 * s.mg2_speed_radps) / r.k1).max(self.cfg.idle_radps);
        let w_hi = ((g_max - r.k2 * s.mg2_speed_radps) / r.k1).min(self.cfg.max_engine_radps).max(w_lo);
        let margin = self.tuning.battery_limit_margin_frac;
        let dis_lim = margin * s.battery_discharge_limit_w;
        let chg_lim = margin * s.battery_charge_limit_w;
        let engine_cold = self.engine_cold(s);
        let case = EngineCase { s, torque_req, speeds: (w_lo, w_hi), limits: (dis_lim, chg_lim) };
        let in_hybrid = self.st.last_state == HvcState::Hybrid;
        let engine_wanted = self.strategy.wants_engine(&self.cfg, in_hybrid, case);
        let cond = Conditions {
            dt_s: TICK_S,
            soc_frac: s.battery_soc_frac,
            torque_req_nm: torque_req,
            power_req_w: power_req,
            speed_mps: speed,
            braking_time_s: self.st.braking_time_s,
            engine_running: inputs.engine.engine_state_enum == EngineState::Running as u32,
            engine_speed_radps: s.engine_speed_radps,
            engine_cold,
            engine_wanted,
            clutch_engaged: s.clutch_engaged_flag != 0,
        };
        self.st.modes.handle(&cond);
        let state = self.state();
        let entered = state != self.st.last_state;
        self.st.last_state = state;

        // machine limits now
        let w_m = s.mg2_speed_radps;
        let w_g = s.mg1_speed_radps;
        let wpm2 = r.wheel_per_mg2_torque(); // wheel torque per MG2 torque (< 0)
        let lim_m = self.cfg.mg2_limits.limit_nm(w_m, -1.0).0;
        let lim_g = self.cfg.mg1_limits.limit_nm(w_g, -1.0).0;
        let fade = self.cfg.regen_fade(speed);
        // EV with both machines: the clutch holds carrier 1
        let clutch = state == HvcState::EvEngineOff;
        // with the clutch released MG1's torque is set by its own loop; the
        // HVC budgets the battery around what it does now
        let t_g_actual = s.mg1_torque_nm;
        let p_g_actual = if clutch { 0.0 } else { self.cfg.mg1_power.electric_w(t_g_actual, w_g) };
        let t_g_to_gear = self.mg1_torque_to_gear(t_g_actual, w_g);

        // brake blending: regeneration first, friction for the rest
        let braking = Braking { clutch, lim_m, lim_g, wheel_w, absorb_w: chg_lim + p_g_actual, fade };
        let (wheel_torque, friction, regen) = self.cfg.blend(torque_req, &braking);
        // wheel torque as a generalised force on the MG2 coordinate
        let q_req = wheel_torque / wpm2;

        let mut out = HvcCmd {
            tick: s.tick,
            wheel_torque_req_nm: torque_req,
            braking_time_s: self.st.braking_time_s,
            ..HvcCmd::default()
        };
        let modes = self.st.modes.inner();
        out.hvc_state_enum = state as u32;
        out.start_reason_enum = modes.start_reason;
        out.friction_brake_torque_req_nm = friction;
        out.regen_wheel_torque_nm = regen;
        // a friction clutch is told to engage once the engine is at rest,
        // and EV waits for it to lock
        let engaging =
            modes.p.clutch_waits_for_lock && state == HvcState::EngineStopping && modes.engine_at_rest(&cond);
        out.clutch_engage_flag = (clutch || engaging) as u32;

        // the engine speed target and its rate limit
        let now = Now { s, state, entered };
        let target = self.engine_speed_target(&now, power_req, chg_lim, (w_lo, w_hi), &mut out);
        if entered && matches!(state, HvcState::EngineStarting | HvcState::EngineStopping | HvcState::Hybrid) {
            self.st.engine_speed_target.reset_to(s.engine_speed_radps);
            self.st.engine_speed_smooth.reset_to(s.engine_speed_radps);
        }
        let w_target = self.st.engine_speed_smooth.step(self.st.engine_speed_target.step(target, TICK_S), TICK_S);
        out.engine_speed_target_radps = w_target;

        match state {
            HvcState::EvEngineOff => self.cfg.ev_torques(&mut out, q_req, (w_m, w_g), (lim_m, lim_g), dis_lim),
            _ => {
                let b = Budget { w_m, lim_m, dis_lim, chg_lim, p_g: p_g_actual };
                self.engine_on_torques(&mut out, &now, q_req, t_g_to_gear, &b);
            }
        }
        out
    }
}

/// The tick's sensors and the statechart's state (`entered` on this tick).
struct Now<'a> {
    s: &'a Sensors,
    state: HvcState,
    entered: bool,
}

/// What a tick's torques are budgeted against: MG2's speed and torque
/// limit, the battery's limits (with the HVC's margin), MG1's electric power now.
struct Budget {
    w_m: f64,
    lim_m: f64,
    dis_lim: f64,
    chg_lim: f64,
    p_g: f64,
}

impl HvcEcu {
    /// Of MG1's torque, what reaches the sun gear (and, by it, the ring):
    /// the rest spins MG1 up or down, which is most of it while MG1 pulls
    /// the engine to rest at speed, or cranks it.
    fn mg1_torque_to_gear(&mut self, t_g: f64, w_g: f64) -> f64 {
        let a_g = match self.st.mg1_last_speed_radps.replace(w_g) {
            Some(last) => self.st.mg1_accel.step((w_g - last) / TICK_S, TICK_S),
            None => 0.0,
        };
        t_g - self.cfg.mg1_inertia_kgm2 * a_g
    }

    /// Whether the engine still warms up: until it first reaches the vehicle
    /// file's warm-up temperature (a warm engine cooling a little at a stop
    /// is not cold again).
    fn engine_cold(&mut self, s: &Sensors) -> bool {
        let warmup_degc = self.cfg.v.spec.control.warmup_coolant_degc;
        self.st.warmed_up |= warmup_degc.is_none_or(|t| s.engine_coolant_temperature_degc >= t);
        !self.st.warmed_up
    }

    /// The engine speed the state asks for; in hybrid mode, from the engine
    /// power (the strategy's), which goes into `out`.
    fn engine_speed_target(
        &mut self,
        &Now { s, state, entered }: &Now<'_>,
        power_req: f64,
        chg_lim: f64,
        (w_lo, w_hi): (f64, f64),
        out: &mut HvcCmd,
    ) -> f64 {
        match state {
            HvcState::EvEngineOff => 0.0,
            HvcState::EngineStarting | HvcState::EngineIdle => self.cfg.idle_radps,
            HvcState::EngineStopping => 0.0,
            HvcState::Hybrid => {
                let v = &self.cfg.v;
                let (p_engine, w) = self.strategy.hybrid_point(v, s, entered, power_req, chg_lim);
                let p_engine = p_engine.max(v.spec.control.engine_min_power_w).min(v.optimal_line.max_power_w);
                out.engine_power_req_w = p_engine;
                // Eq. 15 bounds the engine speed by MG1's speed limit
                w.unwrap_or_else(|| v.optimal_line.speed_for_power_radps(p_engine)).clamp(w_lo, w_hi)
            }
        }
    }

    /// The torques with the clutch released (the engine on or stopping).
    fn engine_on_torques(
        &mut self,
        out: &mut HvcCmd,
        &Now { s, state, entered }: &Now<'_>,
        q_req: f64,
        t_g_to_gear: f64,
        b: &Budget,
    ) {
        let (v, r) = (&self.cfg.v, self.cfg.v.ratios);
        let (w_m, lim_m, dis_lim, chg_lim, p_g_actual) = (b.w_m, b.lim_m, b.dis_lim, b.chg_lim, b.p_g);
        // clutch released: MG2 makes the wheel torque and cancels MG1's reaction
        out.vehicle_mode_enum = if state == HvcState::Hybrid { VehicleMode::Hybrid } else { VehicleMode::Ev } as u32;
        out.engine_mode_enum = match state {
            HvcState::Hybrid => EngineMode::Power,
            HvcState::EngineStopping => EngineMode::Off,
            _ => EngineMode::Idle,
        } as u32;
        if state == HvcState::EngineIdle {
            if entered {
                self.st.mg1_holds_idle = true;
            }
            if s.engine_torque_nm.abs() < IDLE_HANDOVER_TORQUE_NM {
                self.st.mg1_holds_idle = false;
            }
        }
        let landing = state == HvcState::EngineStopping
            && self.st.modes.inner().p.clutch_waits_for_lock
            && s.engine_speed_radps <= ENGINE_LANDING_RADPS;
        let mg1_speed_mode = match state {
            HvcState::EngineIdle => self.st.mg1_holds_idle,
            HvcState::EngineStopping => !landing,
            _ => true,
        };
        out.mg1_speed_mode_flag = mg1_speed_mode as u32;
        let mut t_m = (q_req - r.k2 * t_g_to_gear).clamp(-lim_m, lim_m);
        // battery limits: MG1's power is what it is; MG2 gives way
        let p_g = p_g_actual;
        let p_m = self.cfg.mg2_power.electric_w(t_m, w_m);
        if p_m + p_g > dis_lim && p_m > 0.0 {
            let k = ((dis_lim - p_g).max(0.0) / p_m).clamp(0.0, 1.0);
            t_m *= k;
        }
        let charge_excess = -(p_m + p_g) - chg_lim;
        if charge_excess > 0.0 && w_m.abs() > 1.0 {
            // the engine delivers more than wheels and battery take
            // (its torque lags a falling request): MG2 generates less
            // for a moment, and the engine power request drops below
            t_m = (t_m + charge_excess / w_m).clamp(-lim_m, lim_m);
            if state == HvcState::Hybrid {
                out.engine_power_req_w = (out.engine_power_req_w - charge_excess).max(0.0);
            }
        }
        out.mg2_torque_req_nm = t_m;
        // landing: a gentle pull, so the engine comes to rest (its one-way
        // resistance then holds it) instead of hovering on the ring's drag
        out.mg1_torque_req_nm = if landing { -LANDING_PULL_NM / r.k1 } else { 0.0 };
        if state == HvcState::Hybrid {
            // torque for the power at the engine's current speed, within its full load
            let w_e = s.engine_speed_radps.max(self.cfg.idle_radps);
            let full = v.engine_maps.full_load_nm.eval(w_e);
            out.engine_torque_req_nm = (out.engine_power_req_w / w_e).min(full);
        }
    }
}

#[cfg(test)]
mod tests;
