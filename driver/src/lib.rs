//! The driver: follows a drive cycle with accelerator and brake pedals, by a
//! PI controller on the speed error plus a feed-forward of the force the
//! reference needs (inertia and road load), as the report's environment
//! model does (section 4.5).

pub mod cycle;

use blocks::{Pi, PiGains};
use bus::{Controller, DriverCmd, Inputs, TICK_S, UnitId};
use vehicle::Vehicle;

pub use cycle::{Cursor, Cycle};
pub use input::InputError;

/// The default speed-loop gain (N per (m/s) per kg).
#[cfg(not(feature = "alt-gain"))]
pub const SPEED_KP_PER_S: f64 = 2.0;
/// The `alt-gain` test build's: 5 % higher.
#[cfg(feature = "alt-gain")]
pub const SPEED_KP_PER_S: f64 = 2.1;

/// The build label a driver binary announces.
#[cfg(not(feature = "alt-gain"))]
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));
#[cfg(feature = "alt-gain")]
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"), " (alt-gain)");

/// The driver's tunable parameters (`[units.driver.params]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriverTuning {
    /// How far ahead the acceleration feed-forward looks.
    pub preview_s: f64,
    /// Speed PI, per kg of equivalent mass: N per (m/s) per kg.
    pub speed_kp_per_s: f64,
    /// N per m per kg.
    pub speed_ki_per_s2: f64,
    /// Brake pedal held at standstill when the trace is at zero.
    pub hold_brake_frac: f64,
}

impl Default for DriverTuning {
    fn default() -> Self {
        // closed-loop speed bandwidth of about 2 rad/s
        DriverTuning { preview_s: 0.05, speed_kp_per_s: SPEED_KP_PER_S, speed_ki_per_s2: 1.0, hold_brake_frac: 0.15 }
    }
}

/// What [`DriverTuning`] allows, in calibration order.
pub const PARAMS: &[bus::ParamSpec] = &[
    bus::ParamSpec {
        name: "preview_s",
        min: 0.0,
        max: 5.0,
        min_exclusive: false,
        doc: "how far ahead the driver's acceleration feed-forward looks",
    },
    bus::ParamSpec {
        name: "speed_kp_per_s",
        min: 0.0,
        max: 100.0,
        min_exclusive: false,
        doc: "speed PI proportional gain, N per (m/s) per kg of equivalent mass",
    },
    bus::ParamSpec {
        name: "speed_ki_per_s2",
        min: 0.0,
        max: 100.0,
        min_exclusive: false,
        doc: "speed PI integral gain, N per m per kg of equivalent mass",
    },
    bus::ParamSpec {
        name: "hold_brake_frac",
        min: 0.0,
        max: 1.0,
        min_exclusive: false,
        doc: "brake pedal held at standstill when the trace is at zero",
    },
];

impl DriverTuning {
    /// `PARAMS[index]`'s value.
    pub fn get(&self, index: usize) -> Option<f64> {
        [self.preview_s, self.speed_kp_per_s, self.speed_ki_per_s2, self.hold_brake_frac].get(index).copied()
    }
}

/// Calibration of the driver.
#[derive(Debug, Clone)]
pub struct DriverParams {
    pub vehicle: Vehicle,
    /// Speed PI, in N of tractive force per m/s of error.
    pub gains: PiGains,
    /// How far ahead the driver looks for the acceleration feed-forward.
    pub preview_s: f64,
    /// Brake pedal held at standstill when the trace is at zero.
    pub hold_brake_frac: f64,
    /// What the above were made from.
    pub tuning: DriverTuning,
}

impl DriverParams {
    pub fn for_vehicle(v: &Vehicle) -> DriverParams {
        DriverParams::tuned(v, &DriverTuning::default())
    }

    pub fn tuned(v: &Vehicle, t: &DriverTuning) -> DriverParams {
        let m = v.equivalent_mass_kg();
        DriverParams {
            vehicle: v.clone(),
            gains: PiGains { kp: t.speed_kp_per_s * m, ki_per_s: t.speed_ki_per_s2 * m },
            preview_s: t.preview_s,
            hold_brake_frac: t.hold_brake_frac,
            tuning: *t,
        }
    }
}

impl Driver {
    /// The driver of a run: vehicle, cycle and `[units.driver.params]`.
    pub fn from_params(v: &Vehicle, cycle: Cycle, params: &toml::Table) -> Result<Driver, input::ParamError> {
        let t: DriverTuning = input::params(UnitId::Driver.name(), params)?;
        for (i, p) in PARAMS.iter().enumerate() {
            input::param_in("driver", p.name, t.get(i).unwrap_or(f64::NAN), (p.min, p.max), p.min_exclusive)?;
        }
        Ok(Driver::new(DriverParams::tuned(v, &t), cycle))
    }
}

/// The driver controller.
#[derive(Debug, Clone)]
pub struct Driver {
    p: DriverParams,
    cycle: Cycle,
    pi: Pi,
    mass_kg: f64,
    now: Cursor,
    ahead: Cursor,
}

impl Driver {
    pub fn new(p: DriverParams, cycle: Cycle) -> Driver {
        let mass_kg = p.vehicle.equivalent_mass_kg();
        Driver { pi: Pi::new(p.gains), p, cycle, mass_kg, now: Cursor::default(), ahead: Cursor::default() }
    }

    pub fn cycle(&self) -> &Cycle {
        &self.cycle
    }
}

impl Controller for Driver {
    type Output = DriverCmd;
    const UNIT: UnitId = UnitId::Driver;

    fn params(&self) -> &'static [bus::ParamSpec] {
        PARAMS
    }

    fn param(&self, index: usize) -> Option<f64> {
        self.p.tuning.get(index)
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), bus::CalibrationError> {
        let mut t = self.p.tuning;
        match index {
            0 => t.preview_s = value,
            1 => t.speed_kp_per_s = value,
            2 => t.speed_ki_per_s2 = value,
            3 => t.hold_brake_frac = value,
            _ => return Err(bus::CalibrationError::NotSettable { unit: "driver", index }),
        }
        let p = DriverParams::tuned(&self.p.vehicle, &t);
        self.pi.set_gains(p.gains);
        self.p = p;
        Ok(())
    }

    fn step(&mut self, inputs: &Inputs<'_>) -> DriverCmd {
        let t = inputs.sensors.tick as f64 * TICK_S;
        let v_ref = self.cycle.speed_at(&mut self.now, t);
        let a_ref = self.cycle.accel_at(&mut self.ahead, t + self.p.preview_s);
        self.step_toward(inputs.sensors, v_ref, a_ref)
    }
}

impl Driver {
    /// The pedals for tick `s.tick` toward a reference given from outside
    /// (the whole-car FMU's target speed and acceleration) instead of the
    /// cycle's: what [`Controller::step`] does with the cycle's.
    pub fn step_toward(&mut self, s: &bus::Sensors, v_ref: f64, a_ref: f64) -> DriverCmd {
        let v = s.vehicle_speed_mps;
        let veh = &self.p.vehicle;
        let r = veh.spec.body.wheel_radius_m;
        let max_drive_n = veh.max_drive_wheel_torque_nm(v) / r;
        let max_brake_n = veh.spec.brakes.max_wheel_torque_nm / r;
        let ff = self.mass_kg * a_ref + veh.road_load_n(v_ref);
        let err = v_ref - v;
        let stopped = v_ref <= 0.0 && v < 0.05;
        let force = if stopped {
            self.pi.reset_to(0.0);
            0.0
        } else {
            ff + self.pi.step(err, TICK_S, -max_brake_n - ff, max_drive_n - ff)
        };
        let (accel, mut brake) = if force >= 0.0 {
            ((force / max_drive_n).clamp(0.0, 1.0), 0.0)
        } else {
            (0.0, (-force / max_brake_n).clamp(0.0, 1.0))
        };
        if stopped {
            brake = brake.max(self.p.hold_brake_frac);
        }
        DriverCmd {
            tick: s.tick,
            accel_pedal_frac: accel,
            brake_pedal_frac: brake,
            ref_speed_mps: v_ref,
            ref_accel_mps2: a_ref,
            speed_error_mps: err,
        }
    }
}
