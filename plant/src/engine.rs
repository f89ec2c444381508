//! The engine: full-load and motoring curves, a first-order torque response,
//! firing above a minimum speed, fuel flow from the BSFC map, fuel cut.
//!
//! Brake torque = motoring torque (friction and pumping, always there) +
//! combustion torque, where the combustion torque follows
//! `throttle * (full load - motoring)` through a first-order lag and is zero
//! with the fuel cut or below the firing speed.

use blocks::FirstOrderLag;
use vehicle::{EngineMaps, RPM_TO_RADPS};

#[derive(Debug, Clone)]
pub struct EngineParams {
    pub maps: EngineMaps,
    pub firing_speed_radps: f64,
    pub max_speed_radps: f64,
    pub time_constant_s: f64,
    pub fuel_lhv_j_per_kg: f64,
}

#[derive(Debug, Clone)]
pub struct EngineState {
    combustion: FirstOrderLag,
}

/// One tick of the engine.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EngineTick {
    pub brake_torque_nm: f64,
    pub fuel_rate_gps: f64,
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
        }
    }

    pub fn initial_state(&self) -> EngineState {
        EngineState { combustion: FirstOrderLag::new(self.time_constant_s, 0.0) }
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
        let motoring = self.maps.motoring_nm.eval(w);
        let firing = fuel_enable && w >= self.firing_speed_radps;
        let target = if firing {
            let full = self.maps.full_load_nm.eval(w);
            // the fuel is cut at the speed limit
            let t = throttle_frac.clamp(0.0, 1.0) * (full - motoring);
            if w > self.max_speed_radps { 0.0 } else { t }
        } else {
            0.0
        };
        let combustion = s.combustion.step(target, dt_s);
        let brake = motoring + combustion;
        let fuel = if firing { self.maps.fuel_rate_gps(w, brake) } else { 0.0 };
        EngineTick { brake_torque_nm: brake, fuel_rate_gps: fuel, firing }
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
        let mut s = e.initial_state();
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
        let mut s = e.initial_state();
        let w = 2000.0 * RPM_TO_RADPS;
        let t = e.tick(&mut s, 1.0, false, w, 0.001);
        assert_eq!(t.fuel_rate_gps, 0.0);
        assert!(t.brake_torque_nm < 0.0, "motoring drag");
        // below the firing speed it does not fire even with fuel
        let t = e.tick(&mut s, 1.0, true, 100.0 * RPM_TO_RADPS, 0.001);
        assert!(!t.firing && t.fuel_rate_gps == 0.0);
    }

    #[test]
    fn fuelled_idle_burns_idle_fuel() {
        let e = engine();
        let mut s = e.initial_state();
        let w = 800.0 * RPM_TO_RADPS;
        let mut t = EngineTick::default();
        for _ in 0..2000 {
            // throttle that holds zero brake torque at idle
            t = e.tick(&mut s, 0.12, true, w, 0.001);
        }
        assert!(t.fuel_rate_gps > 0.05 && t.fuel_rate_gps < 0.2, "{}", t.fuel_rate_gps);
    }
}
