//! The engine: full-load and motoring curves, a first-order torque response,
//! firing above a minimum speed, fuel flow from the BSFC map, fuel cut.
//!
//! Brake torque = motoring torque (friction and pumping, always there) +
//! combustion torque, where the combustion torque follows
//! `throttle * (full load - motoring)` through a first-order lag and is zero
//! with the fuel cut or below the firing speed.
//!
//! Friction opposes motion: at rest it holds whatever it must (the clutch or
//! the one-way stop does that in the gear train), so the motoring torque
//! fades in over the first [`FRICTION_RAMP_RADPS`] instead of pushing a
//! stopped engine backwards. Each start burns `start_fuel_g` on top of the
//! map over its first firings.

use blocks::FirstOrderLag;
use vehicle::{EngineMaps, RPM_TO_RADPS, START_FUEL_TIME_S};

/// Below this speed the motoring torque fades linearly to zero at rest
/// (about 50 rpm: a regularised Coulomb friction).
pub const FRICTION_RAMP_RADPS: f64 = 5.0;
/// The temperature an engine without a thermal model reports.
pub const WARM_DEGC: f64 = 90.0;

#[derive(Debug, Clone)]
pub struct EngineParams {
    pub maps: EngineMaps,
    pub firing_speed_radps: f64,
    pub max_speed_radps: f64,
    pub time_constant_s: f64,
    pub fuel_lhv_j_per_kg: f64,
    pub start_fuel_g: f64,
    pub thermal: Option<vehicle::EngineThermal>,
}

#[derive(Debug, Clone)]
pub struct EngineState {
    combustion: FirstOrderLag,
    /// Was firing last tick.
    firing: bool,
    /// Start fuel still to burn (g).
    start_fuel_left_g: f64,
    /// Temperature of block, oil and coolant (without a thermal model: warm).
    pub coolant_degc: f64,
}

/// One tick of the engine.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EngineTick {
    pub brake_torque_nm: f64,
    /// All the fuel flow, the start enrichment included.
    pub fuel_rate_gps: f64,
    /// Of it, the start enrichment.
    pub start_fuel_rate_gps: f64,
    pub firing: bool,
}

impl EngineParams {
    pub fn from_vehicle(v: &vehicle::Vehicle) -> EngineParams {
        let e = &v.spec.engine;
        EngineParams {
            maps: v.engine_maps.clone(),
            firing_speed_radps: e.firing_speed_rpm * RPM_TO_RADPS,
            max_speed_radps: e.max_speed_rpm * RPM_TO_RADPS,
            time_constant_s: e.torque_time_constant_s,
            fuel_lhv_j_per_kg: e.fuel_lhv_j_per_kg,
            start_fuel_g: e.start_fuel_g,
            thermal: e.thermal.clone(),
        }
    }

    /// An engine at rest, warm, or at the ambient temperature for a cold start.
    pub fn initial_state(&self, cold_start: bool) -> EngineState {
        let coolant_degc = match &self.thermal {
            Some(t) if cold_start => t.ambient_degc,
            Some(t) => t.warm_degc,
            None => WARM_DEGC,
        };
        EngineState {
            combustion: FirstOrderLag::new(self.time_constant_s, 0.0),
            firing: false,
            start_fuel_left_g: 0.0,
            coolant_degc,
        }
    }

    /// Friction over the warm friction at the engine's temperature.
    pub fn friction_factor(&self, coolant_degc: f64) -> f64 {
        match &self.thermal {
            Some(t) => {
                let cold = ((t.warm_degc - coolant_degc) / (t.warm_degc - t.ambient_degc)).clamp(0.0, 1.0);
                1.0 + (t.cold_friction_factor - 1.0) * cold
            }
            None => 1.0,
        }
    }

    /// Heats the engine by its share of the fuel power, cools it to the
    /// ambient; the thermostat holds it at the warm temperature.
    fn warm_up(&self, s: &mut EngineState, fuel_rate_gps: f64, dt_s: f64) {
        if let Some(t) = &self.thermal {
            let heat_w = t.heat_to_engine_frac * fuel_rate_gps * 1e-3 * self.fuel_lhv_j_per_kg;
            let loss_w = t.heat_loss_w_per_k * (s.coolant_degc - t.ambient_degc);
            s.coolant_degc = (s.coolant_degc + (heat_w - loss_w) * dt_s / t.heat_capacity_j_per_k).min(t.warm_degc);
        }
    }

    pub fn tick(
        &self,
        s: &mut EngineState,
        throttle_frac: f64,
        fuel_enable: bool,
        speed_radps: f64,
        dt_s: f64,
    ) -> EngineTick {
        let w = speed_radps.max(0.0);
        let warm_motoring = self.maps.motoring_nm.eval(w) * (w / FRICTION_RAMP_RADPS).min(1.0);
        // a cold engine's extra friction: more indicated work for the same brake torque
        let extra_friction = (self.friction_factor(s.coolant_degc) - 1.0) * warm_motoring;
        let motoring = warm_motoring + extra_friction;
        let firing = fuel_enable && w >= self.firing_speed_radps;
        let target = if firing {
            let full = self.maps.full_load_nm.eval(w);
            // the fuel is cut at the speed limit
            let t = throttle_frac.clamp(0.0, 1.0) * (full - motoring);
            if w > self.max_speed_radps { 0.0 } else { t }
        } else {
            0.0
        };
        // no fuel, no combustion: the lag (the manifold filling) only shapes a firing engine's torque
        if !firing {
            s.combustion.reset_to(0.0);
        }
        let combustion = s.combustion.step(target, dt_s);
        let brake = motoring + combustion;
        if firing && !s.firing {
            s.start_fuel_left_g = self.start_fuel_g;
        }
        s.firing = firing;
        let start_g =
            if firing { (self.start_fuel_g / START_FUEL_TIME_S * dt_s).min(s.start_fuel_left_g) } else { 0.0 };
        s.start_fuel_left_g -= start_g;
        let start = start_g / dt_s;
        let fuel = if firing { self.maps.fuel_rate_gps(w, brake - extra_friction) + start } else { 0.0 };
        self.warm_up(s, fuel, dt_s);
        EngineTick { brake_torque_nm: brake, fuel_rate_gps: fuel, start_fuel_rate_gps: start, firing }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn engine() -> EngineParams {
        let v =
            vehicle::Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap();
        EngineParams::from_vehicle(&v)
    }

    #[test]
    fn torque_lags_the_throttle_and_reaches_full_load() {
        let e = engine();
        let mut s = e.initial_state(false);
        let w = 4000.0 * RPM_TO_RADPS;
        let first = e.tick(&mut s, 1.0, true, w, 0.001).brake_torque_nm;
        let mut last = first;
        for _ in 0..3000 {
            last = e.tick(&mut s, 1.0, true, w, 0.001).brake_torque_nm;
        }
        assert!(first < 0.0, "one tick in the torque has barely risen: {first}");
        assert!((last - 142.0).abs() < 0.5, "{last}");
    }

    #[test]
    fn no_fuel_no_combustion() {
        let e = engine();
        let mut s = e.initial_state(false);
        let w = 2000.0 * RPM_TO_RADPS;
        let t = e.tick(&mut s, 1.0, false, w, 0.001);
        assert_eq!(t.fuel_rate_gps, 0.0);
        assert!(t.brake_torque_nm < 0.0, "motoring drag");
        // below the firing speed it does not fire even with fuel
        let t = e.tick(&mut s, 1.0, true, 100.0 * RPM_TO_RADPS, 0.001);
        assert!(!t.firing && t.fuel_rate_gps == 0.0);
    }

    #[test]
    fn a_stopped_engine_makes_no_torque() {
        let e = engine();
        let mut s = e.initial_state(false);
        let t = e.tick(&mut s, 0.0, false, 0.0, 0.001);
        assert_eq!(t.brake_torque_nm, 0.0, "friction only opposes motion");
        // turning, it drags with its full motoring torque
        let t = e.tick(&mut s, 0.0, false, 100.0, 0.001);
        // (a warm engine not running cools a little: its friction rises with it)
        let k = e.friction_factor(s.coolant_degc);
        assert!((t.brake_torque_nm / e.maps.motoring_nm.eval(100.0) - k).abs() < 1e-6, "{}", t.brake_torque_nm);
        assert!(k < 1.001);
        assert!(t.brake_torque_nm < -10.0);
    }

    #[test]
    fn each_start_burns_its_start_fuel_once() {
        let e = engine();
        assert!(e.start_fuel_g > 0.0);
        let mut s = e.initial_state(false);
        let w = 1000.0 * RPM_TO_RADPS;
        let burn = |s: &mut EngineState, ms: usize| -> f64 {
            (0..ms).map(|_| e.tick(s, 0.2, true, w, 0.001).start_fuel_rate_gps * 0.001).sum()
        };
        let first = burn(&mut s, 1000);
        assert!((first - e.start_fuel_g).abs() < 1e-9, "{first} g");
        // no more while it keeps firing; a new start after a fuel cut burns it again
        assert_eq!(burn(&mut s, 1000), 0.0);
        e.tick(&mut s, 0.0, false, w, 0.001);
        assert!((burn(&mut s, 1000) - e.start_fuel_g).abs() < 1e-9);
    }

    #[test]
    fn a_cold_engine_drags_more_burns_more_and_warms_up() {
        let e = engine();
        let t = e.thermal.clone().expect("the Prius has a thermal model");
        let w = 1500.0 * RPM_TO_RADPS;
        let mut cold = e.initial_state(true);
        let mut warm = e.initial_state(false);
        assert_eq!(cold.coolant_degc, t.ambient_degc);
        assert_eq!(warm.coolant_degc, t.warm_degc);
        // motored without fuel: the cold engine's friction is the factor higher
        let c = e.tick(&mut cold, 0.0, false, w, 0.001).brake_torque_nm;
        let h = e.tick(&mut warm, 0.0, false, w, 0.001).brake_torque_nm;
        assert!((c / h - t.cold_friction_factor).abs() < 1e-9, "{c} vs {h}");
        // the same throttle: less brake torque, more fuel per unit of it
        let (mut tc, mut th) = (EngineTick::default(), EngineTick::default());
        for _ in 0..2000 {
            tc = e.tick(&mut cold, 0.4, true, w, 0.001);
            th = e.tick(&mut warm, 0.4, true, w, 0.001);
        }
        assert!(tc.fuel_rate_gps / tc.brake_torque_nm > th.fuel_rate_gps / th.brake_torque_nm);
        // it warms while it burns, and the thermostat holds it at warm
        assert!(cold.coolant_degc > t.ambient_degc);
        for _ in 0..2_000_000 {
            e.tick(&mut cold, 0.4, true, w, 0.001);
        }
        assert_eq!(cold.coolant_degc, t.warm_degc);
    }

    #[test]
    fn fuelled_idle_burns_idle_fuel() {
        let e = engine();
        let mut s = e.initial_state(false);
        let w = 800.0 * RPM_TO_RADPS;
        let mut t = EngineTick::default();
        for _ in 0..2000 {
            // throttle that holds zero brake torque at idle
            t = e.tick(&mut s, 0.12, true, w, 0.001);
        }
        assert!(t.fuel_rate_gps > 0.05 && t.fuel_rate_gps < 0.2, "{}", t.fuel_rate_gps);
    }
}
