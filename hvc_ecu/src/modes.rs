//! The mode statechart of the report's Figure 4.2, in `statig`.
//!
//! ```text
//!                 torque > 0 and SOC < low, or SOC < emergency
//!                 (or power > start power, where enabled)
//!   ┌──────────────┐ ───────────────────────▶ ┌─────────────────┐
//!   │ ev_engine_off│                          │ engine_starting │ ICE 1, EV
//!   │ ICE 0, EV    │ ◀──┐                     └─────────────────┘
//!   │ clutch in    │    │ engine at rest            │ engine running at idle
//!   └──────────────┘    │                           ▼
//!              ┌─────────────────┐  braking > 1 s ┌─────────────┐
//!              │ engine_stopping │ ◀───────────── │ engine_idle │ ICE 1, EV
//!              │ ICE 0, EV       │  or SOC ≥ high └─────────────┘
//!              └─────────────────┘                  │       ▲ braking (torque < 0)
//!                       ▲                torque > 0 │       │ or speed < exit speed
//!                       │ SOC ≥ high     and > 20 mph ▼       │
//!                       └──────────────────────── ┌─────────────┐
//!                                                 │   hybrid    │ ICE 2, hybrid
//!                                                 └─────────────┘
//! ```
//!
//! `engine_starting` also gives up (to `engine_stopping`) if braking lasts
//! longer than the brake time or the engine has not fired in
//! [`START_TIMEOUT_S`]; `engine_stopping` engages the clutch once the engine
//! is nearly at rest or after [`STOP_TIMEOUT_S`] (the clutch then absorbs the
//! rest, conserving the momentum of the gear train).

use bus::{HvcState, start_reason};
use statig::prelude::*;

pub const START_TIMEOUT_S: f64 = 3.0;
pub const STOP_TIMEOUT_S: f64 = 2.0;
/// With a stop power set: how long the demand must stay below it before
/// the engine stops (no stop for a moment's lift of the pedal).
pub const LOW_POWER_STOP_S: f64 = 2.0;

/// Thresholds of the statechart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeParams {
    pub soc_low_frac: f64,
    pub soc_high_frac: f64,
    pub soc_emergency_frac: f64,
    pub hybrid_min_speed_mps: f64,
    pub hybrid_exit_speed_mps: f64,
    pub brake_clutch_time_s: f64,
    pub engine_start_power_w: Option<f64>,
    /// If set: in hybrid mode, with the SOC at or above the low limit, the
    /// engine stops once the power demand has stayed below this for
    /// [`LOW_POWER_STOP_S`] (the stock Prius's on/off by demand).
    pub engine_stop_power_w: Option<f64>,
    /// Above this speed EV is not possible (MG1, turning with the ring,
    /// would pass its speed limit): the engine starts.
    pub ev_max_speed_mps: f64,
    /// The engine counts as started when running at this speed or above.
    pub engine_started_radps: f64,
    /// The clutch may engage below this engine speed.
    pub engine_stopped_radps: f64,
    /// A friction clutch: `engine_stopping` tells it to engage once the
    /// engine is at rest and waits for the plant to report it locked (an
    /// ideal clutch locks in the tick it is told: EV at once).
    pub clutch_waits_for_lock: bool,
}

/// The event of each tick: what the statechart's guards look at.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Conditions {
    pub dt_s: f64,
    pub soc_frac: f64,
    /// Driver's wheel torque request; negative while braking.
    pub torque_req_nm: f64,
    /// Driver's wheel power request (>= 0).
    pub power_req_w: f64,
    pub speed_mps: f64,
    /// How long the driver has been braking without a break.
    pub braking_time_s: f64,
    /// The engine ECU reports the engine fuelled and firing.
    pub engine_running: bool,
    pub engine_speed_radps: f64,
    /// The engine is below its warm-up temperature (and the vehicle file
    /// asks for a warm-up): it runs, whatever the demand.
    pub engine_cold: bool,
    /// `Some`: an energy management strategy (ECMS) decides when the engine
    /// runs, in place of the SOC rules; the emergency SOC, the high SOC,
    /// the braking rule and the hybrid speeds still hold.
    pub engine_wanted: Option<bool>,
    /// The plant reports the clutch holding carrier 1.
    pub clutch_engaged: bool,
}

/// Shared storage of the statechart.
#[derive(Debug, Clone)]
pub struct ModeLogic {
    pub p: ModeParams,
    /// Why the engine was last started ([`start_reason`]).
    pub start_reason: u32,
    pub time_in_state_s: f64,
    /// How long the power demand has been below the stop power.
    pub low_power_s: f64,
    /// Transitions taken so far (for tests and records).
    pub transitions: u64,
}

impl ModeLogic {
    pub fn new(p: ModeParams) -> ModeLogic {
        ModeLogic { p, start_reason: start_reason::NONE, time_in_state_s: 0.0, low_power_s: 0.0, transitions: 0 }
    }

    /// Which rule of Fig. 4.2 (if any) starts the engine now.
    fn start_rule(&self, c: &Conditions) -> Option<u32> {
        if c.soc_frac < self.p.soc_emergency_frac {
            Some(start_reason::SOC_EMERGENCY)
        } else if c.speed_mps > self.p.ev_max_speed_mps {
            Some(start_reason::EV_SPEED)
        } else if c.engine_cold && c.soc_frac < self.p.soc_high_frac {
            Some(start_reason::WARM_UP)
        } else if let Some(wanted) = c.engine_wanted {
            (wanted && c.torque_req_nm > 0.0 && c.soc_frac < self.p.soc_high_frac).then_some(start_reason::ECMS)
        } else if c.torque_req_nm > 0.0 && c.soc_frac < self.p.soc_low_frac {
            Some(start_reason::SOC_LOW)
        } else if self
            .p
            .engine_start_power_w
            .is_some_and(|p| c.torque_req_nm > 0.0 && c.power_req_w > p && c.soc_frac < self.p.soc_high_frac)
        {
            Some(start_reason::POWER_DEMAND)
        } else {
            None
        }
    }

    /// In `engine_stopping`: the engine is at rest (or the stop timed out),
    /// so the clutch is told to engage.
    pub fn engine_at_rest(&self, c: &Conditions) -> bool {
        c.engine_speed_radps <= self.p.engine_stopped_radps || self.time_in_state_s > STOP_TIMEOUT_S
    }

    fn after_transition(&mut self, _source: &State, _target: &State, _context: &mut ()) {
        self.time_in_state_s = 0.0;
        self.transitions += 1;
    }
}

#[state_machine(
    initial = "State::ev_engine_off()",
    state(derive(Debug, Clone, Copy, PartialEq, Eq)),
    after_transition = "Self::after_transition"
)]
impl ModeLogic {
    /// EV, engine off, clutch engaged: MG1 and MG2 drive (and regenerate) 1:1.
    #[state]
    fn ev_engine_off(&mut self, event: &Conditions) -> Outcome<State> {
        self.time_in_state_s += event.dt_s;
        match self.start_rule(event) {
            Some(reason) => {
                self.start_reason = reason;
                Transition(State::engine_starting())
            }
            None => Handled,
        }
    }

    /// Clutch released, MG1 cranks the engine to idle speed; MG2 drives alone.
    #[state]
    fn engine_starting(&mut self, event: &Conditions) -> Outcome<State> {
        self.time_in_state_s += event.dt_s;
        let braking_stop = event.braking_time_s > self.p.brake_clutch_time_s && !event.engine_cold;
        if braking_stop || self.time_in_state_s > START_TIMEOUT_S {
            Transition(State::engine_stopping())
        } else if event.engine_running && event.engine_speed_radps >= self.p.engine_started_radps {
            Transition(State::engine_idle())
        } else {
            Handled
        }
    }

    /// ICE mode 1: the engine idles; the vehicle is in EV mode with MG2 alone.
    #[state]
    fn engine_idle(&mut self, event: &Conditions) -> Outcome<State> {
        self.time_in_state_s += event.dt_s;
        let p = &self.p;
        let emergency = event.soc_frac < p.soc_emergency_frac;
        // too fast for EV, or warming up: the engine keeps running
        let keep = event.speed_mps > p.ev_max_speed_mps || event.engine_cold;
        if (event.braking_time_s > p.brake_clutch_time_s && !keep)
            || (event.soc_frac >= p.soc_high_frac && !emergency && !keep)
            || (event.engine_wanted == Some(false) && !emergency)
        {
            Transition(State::engine_stopping())
        } else if (event.torque_req_nm > 0.0
            && event.speed_mps > p.hybrid_min_speed_mps
            && event.soc_frac < p.soc_high_frac
            && event.engine_wanted != Some(false))
            || emergency
        {
            Transition(State::hybrid())
        } else {
            Handled
        }
    }

    /// ICE mode 2, hybrid: the engine runs on its optimal line, MG1 holds
    /// its speed, MG2 makes up the wheel torque, surplus power charges.
    #[state]
    fn hybrid(&mut self, event: &Conditions) -> Outcome<State> {
        self.time_in_state_s += event.dt_s;
        let p = &self.p;
        let emergency = event.soc_frac < p.soc_emergency_frac;
        let low_power = p.engine_stop_power_w.is_some_and(|stop| event.power_req_w < stop);
        self.low_power_s = if low_power { self.low_power_s + event.dt_s } else { 0.0 };
        let too_fast = event.speed_mps > p.ev_max_speed_mps;
        let demand_stop = self.low_power_s >= LOW_POWER_STOP_S
            && event.soc_frac >= p.soc_low_frac
            && event.engine_wanted.is_none()
            && !too_fast
            && !event.engine_cold;
        if (event.soc_frac >= p.soc_high_frac && !too_fast)
            || (event.engine_wanted == Some(false) && !emergency)
            || demand_stop
        {
            Transition(State::engine_stopping())
        } else if event.torque_req_nm < 0.0 || (event.speed_mps < p.hybrid_exit_speed_mps && !emergency) {
            Transition(State::engine_idle())
        } else {
            Handled
        }
    }

    /// Fuel cut; MG1 pulls the engine to rest, then the clutch engages (a
    /// friction clutch: EV once the plant reports it locked).
    #[state]
    fn engine_stopping(&mut self, event: &Conditions) -> Outcome<State> {
        self.time_in_state_s += event.dt_s;
        let locked = !self.p.clutch_waits_for_lock || event.clutch_engaged;
        if self.engine_at_rest(event) && locked { Transition(State::ev_engine_off()) } else { Handled }
    }
}

impl State {
    /// The frame's view of the state.
    pub fn id(&self) -> HvcState {
        match self {
            State::EvEngineOff {} => HvcState::EvEngineOff,
            State::EngineStarting {} => HvcState::EngineStarting,
            State::EngineIdle {} => HvcState::EngineIdle,
            State::Hybrid {} => HvcState::Hybrid,
            State::EngineStopping {} => HvcState::EngineStopping,
        }
    }
}
