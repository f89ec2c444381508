//! Vehicle files: the physical parameters of one vehicle and the calibration
//! of its controllers, typed, validated once, shared by the plant and every
//! controller.
//!
//! [`Vehicle::load`] reads a TOML file, rejects unknown keys and impossible
//! values with a message naming the file, the key, the value and the allowed
//! range, and builds the lookup tables and gear ratios everyone uses.

mod audit;
mod maps;
mod power;
mod spec;
mod validate;

use std::path::{Path, PathBuf};

pub use audit::EnergyAudit;
pub use input::InputError;
pub use maps::{EngineMaps, OptimalLine};
pub use power::PowerModel;
pub use spec::*;

/// rpm → rad/s.
pub const RPM_TO_RADPS: f64 = std::f64::consts::PI / 30.0;
/// m/s per mph.
pub const MPH_TO_MPS: f64 = 0.447_04;

/// Gear ratios derived from the tooth counts.
///
/// Sign convention (the report's): engine and ring positive when driving
/// forward; MG2 turns the other way (`ω_ring = -ρ2 ω_mg2`); with the carrier
/// grounded MG1 too (`ω_ring = -ρ1 ω_mg1`, Eq. 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ratios {
    /// ρ1 = sun / ring of the power-split set.
    pub rho1: f64,
    /// ρ2 = sun / ring of the motor speed reduction set.
    pub rho2: f64,
    /// Eq. 15: ω_mg1 = k1 ω_engine + k2 ω_mg2, k1 = (1 + ρ1) / ρ1.
    pub k1: f64,
    /// k2 = ρ2 / ρ1.
    pub k2: f64,
    /// G_d: ring speed over wheel speed (counter gear and final drive).
    pub final_drive: f64,
}

impl Ratios {
    fn from_gears(g: &Gears) -> Ratios {
        let rho1 = g.ps_sun_teeth as f64 / g.ps_ring_teeth as f64;
        let rho2 = g.msr_sun_teeth as f64 / g.msr_ring_teeth as f64;
        let final_drive = (g.counter_driven_teeth as f64 / g.counter_drive_teeth as f64)
            * (g.final_driven_teeth as f64 / g.final_drive_teeth as f64);
        Ratios { rho1, rho2, k1: (1.0 + rho1) / rho1, k2: rho2 / rho1, final_drive }
    }

    /// Eq. 15: MG1 speed from engine and MG2 speed (clutch released).
    #[inline]
    pub fn mg1_speed_radps(&self, engine_speed_radps: f64, mg2_speed_radps: f64) -> f64 {
        self.k1 * engine_speed_radps + self.k2 * mg2_speed_radps
    }

    /// Eq. 15 solved for the engine speed.
    #[inline]
    pub fn engine_speed_radps(&self, mg1_speed_radps: f64, mg2_speed_radps: f64) -> f64 {
        (mg1_speed_radps - self.k2 * mg2_speed_radps) / self.k1
    }

    /// MG2 speed for a wheel speed.
    #[inline]
    pub fn mg2_speed_from_wheel(&self, wheel_speed_radps: f64) -> f64 {
        -wheel_speed_radps * self.final_drive / self.rho2
    }

    /// Wheel torque per unit MG2 torque (negative: MG2 drives forward with negative torque).
    #[inline]
    pub fn wheel_per_mg2_torque(&self) -> f64 {
        -self.final_drive / self.rho2
    }

    /// Wheel torque per unit MG1 torque with the clutch engaged (carrier grounded).
    #[inline]
    pub fn wheel_per_mg1_torque_ev(&self) -> f64 {
        -self.final_drive / self.rho1
    }

    /// Wheel torque per unit engine torque through the mechanical path, with
    /// MG1 reacting the engine at constant speed: G_d / (1 + ρ1).
    #[inline]
    pub fn wheel_per_engine_torque(&self) -> f64 {
        self.final_drive / (1.0 + self.rho1)
    }
}

/// A validated vehicle: the file's values, the tables built from them, and
/// the derived gear ratios.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub spec: VehicleSpec,
    pub ratios: Ratios,
    pub engine_maps: EngineMaps,
    pub optimal_line: OptimalLine,
    pub battery_ocv: blocks::Table1d,
    pub charge_power: blocks::Table1d,
    /// Where it was loaded from (empty for a vehicle built in code).
    pub source: PathBuf,
}

impl Vehicle {
    /// Reads, parses and validates a vehicle file.
    pub fn load(path: &Path) -> Result<Vehicle, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
        Vehicle::from_toml_str(&text, path)
    }

    /// Parses and validates vehicle TOML; `path` is used in messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Vehicle, InputError> {
        let spec: VehicleSpec = input::parse_toml(
            text,
            path,
            "a vehicle file needs [body], [gears], [engine], [mg1], [mg2], [battery], [electrical], [brakes] and [control]",
        )?;
        Vehicle::from_spec(spec, path)
    }

    /// Validates a spec and builds the derived data.
    pub fn from_spec(mut spec: VehicleSpec, path: &Path) -> Result<Vehicle, InputError> {
        // the scale's own bounds first, then every check on the engine it makes
        validate::check_scale(&spec, path)?;
        spec.engine = spec.engine.scaled();
        validate::validate(&spec, path)?;
        let t = |key: &str, r: Result<blocks::Table1d, blocks::TableError>| {
            r.map_err(|e| InputError::new(path, e.to_string()).key(key))
        };
        let engine_maps = EngineMaps::build(&spec.engine).map_err(|(key, e)| InputError::new(path, e).key(key))?;
        let optimal_line = OptimalLine::compute(&engine_maps, &spec.engine).map_err(|e| {
            InputError::new(path, format!("no optimal operating line: {e}")).key("engine.bsfc_g_per_kwh")
        })?;
        let battery_ocv = t(
            "battery.ocv_soc_frac",
            blocks::Table1d::new(spec.battery.ocv_soc_frac.clone(), spec.battery.ocv_v.clone()),
        )?;
        let charge_power = t(
            "control.charge_power_soc_frac",
            blocks::Table1d::new(spec.control.charge_power_soc_frac.clone(), spec.control.charge_power_w.clone()),
        )?;
        Ok(Vehicle {
            ratios: Ratios::from_gears(&spec.gears),
            spec,
            engine_maps,
            optimal_line,
            battery_ocv,
            charge_power,
            source: path.to_path_buf(),
        })
    }

    /// Maximum wheel torque of the accelerator pedal map at a vehicle speed:
    /// `min(max_drive_wheel_torque_nm, max_drive_power_w / wheel speed)`.
    /// The HVC and the driver's feed-forward use the same function.
    #[inline]
    pub fn max_drive_wheel_torque_nm(&self, vehicle_speed_mps: f64) -> f64 {
        let c = &self.spec.control;
        let wheel_radps = vehicle_speed_mps.abs() / self.spec.body.wheel_radius_m;
        if wheel_radps * c.max_drive_wheel_torque_nm > c.max_drive_power_w {
            c.max_drive_power_w / wheel_radps
        } else {
            c.max_drive_wheel_torque_nm
        }
    }

    /// Road load force at a speed (rolling, aerodynamic, grade), as the plant
    /// computes it for a moving vehicle.
    pub fn road_load_n(&self, vehicle_speed_mps: f64) -> f64 {
        let b = &self.spec.body;
        let v = vehicle_speed_mps;
        let roll = if v.abs() > 1e-3 {
            b.mass_kg * b.gravity_mps2 * b.road_grade_rad.cos() * b.rolling_resistance_coef * v.signum()
        } else {
            0.0
        };
        0.5 * b.air_density_kg_per_m3 * b.drag_coef * b.frontal_area_m2 * v * v.abs()
            + roll
            + b.mass_kg * b.gravity_mps2 * b.road_grade_rad.sin()
    }

    /// Mass of the vehicle plus the rotating inertias it drags along in EV
    /// mode (engine at rest), referred to the road.
    pub fn equivalent_mass_kg(&self) -> f64 {
        let m_mm = self.mass_matrix_kgm2()[1][1];
        let mg2_per_wheel = self.ratios.final_drive / self.ratios.rho2;
        let r = self.spec.body.wheel_radius_m;
        m_mm * mg2_per_wheel * mg2_per_wheel / (r * r)
    }

    /// The gear train's mass matrix over the generalised speeds
    /// `(ω_engine, ω_mg2)` (derivation in the plant's `gear_train` module):
    ///
    /// ```text
    /// | J_e + J_g k1²     J_g k1 k2                              |
    /// | J_g k1 k2         J_g k2² + J_m + (J_r + J_v / G_d²) ρ2² |
    /// ```
    pub fn mass_matrix_kgm2(&self) -> [[f64; 2]; 2] {
        let s = &self.spec;
        let r = &self.ratios;
        let g = &s.gears;
        let b = &s.body;
        let j_e = s.engine.inertia_kgm2 + g.carrier_inertia_kgm2;
        let j_g = s.mg1.rotor_inertia_kgm2 + g.ps_sun_inertia_kgm2;
        let j_m = s.mg2.rotor_inertia_kgm2 + g.msr_sun_inertia_kgm2;
        let j_v = b.mass_kg * b.wheel_radius_m * b.wheel_radius_m + b.wheel_inertia_kgm2;
        let gd = r.final_drive;
        let m00 = j_e + j_g * r.k1 * r.k1;
        let m01 = j_g * r.k1 * r.k2;
        let m11 = j_g * r.k2 * r.k2 + j_m + (g.ring_inertia_kgm2 + j_v / (gd * gd)) * r.rho2 * r.rho2;
        [[m00, m01], [m01, m11]]
    }

    /// Short display name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }
}

#[cfg(test)]
mod tests;
