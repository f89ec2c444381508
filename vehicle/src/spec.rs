//! The vehicle file's schema. Every value carries its unit in its name; every
//! section rejects unknown keys. Values are checked by [`crate::validate`].

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Short name, shown in summaries (`seed-2013`).
    pub name: String,
    pub description: String,
    pub body: Body,
    pub gears: Gears,
    pub engine: Engine,
    pub mg1: Motor,
    pub mg2: Motor,
    pub battery: Battery,
    pub electrical: Electrical,
    pub brakes: Brakes,
    /// The carrier-1 clutch's actuator; absent, an ideal clutch (locks and
    /// frees in the tick it is told, as the report's model).
    #[serde(default)]
    pub clutch: Option<Clutch>,
    pub control: Control,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Body {
    pub mass_kg: f64,
    pub wheel_radius_m: f64,
    /// All wheels together, about their axles.
    pub wheel_inertia_kgm2: f64,
    pub drag_coef: f64,
    pub frontal_area_m2: f64,
    pub rolling_resistance_coef: f64,
    pub air_density_kg_per_m3: f64,
    pub gravity_mps2: f64,
    pub road_grade_rad: f64,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gears {
    /// Power-split planetary set: sun (MG1), pinions (on carrier 1, engine), ring.
    pub ps_sun_teeth: u32,
    pub ps_pinion_teeth: u32,
    pub ps_ring_teeth: u32,
    pub ps_planet_count: u32,
    /// Motor speed reduction set: sun (MG2), pinions (carrier 2 grounded), ring.
    pub msr_sun_teeth: u32,
    pub msr_pinion_teeth: u32,
    pub msr_ring_teeth: u32,
    pub msr_planet_count: u32,
    pub counter_drive_teeth: u32,
    pub counter_driven_teeth: u32,
    pub final_drive_teeth: u32,
    pub final_driven_teeth: u32,
    pub ring_inertia_kgm2: f64,
    pub carrier_inertia_kgm2: f64,
    pub ps_sun_inertia_kgm2: f64,
    pub msr_sun_inertia_kgm2: f64,
    /// Viscous drag of the transaxle, referred to the ring gear.
    pub driveline_drag_nm_per_radps: f64,
    /// Efficiency of one gear mesh: each mesh loses `1 - η` of the torque it
    /// carries as friction (Coulomb, opposing the motion, so the loss grows
    /// with the load). Default 1: lossless meshes.
    #[serde(default = "one")]
    pub mesh_efficiency_frac: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Engine {
    pub name: String,
    pub displacement_l: f64,
    pub inertia_kgm2: f64,
    pub idle_speed_rpm: f64,
    pub max_speed_rpm: f64,
    /// Below this speed the engine does not fire.
    pub firing_speed_rpm: f64,
    /// First-order response of brake torque to the throttle command.
    pub torque_time_constant_s: f64,
    pub full_load_speed_rpm: Vec<f64>,
    pub full_load_torque_nm: Vec<f64>,
    /// Brake torque with the throttle closed or the fuel cut (negative), on
    /// the full-load speed axis.
    pub motoring_torque_nm: Vec<f64>,
    pub bsfc_speed_rpm: Vec<f64>,
    pub bsfc_torque_nm: Vec<f64>,
    /// One row per `bsfc_torque_nm`, one value per `bsfc_speed_rpm`.
    pub bsfc_g_per_kwh: Vec<Vec<f64>>,
    /// Fuel flow at zero brake torque (idling), on the BSFC speed axis.
    pub zero_torque_fuel_rate_gps: Vec<f64>,
    pub fuel_lhv_j_per_kg: f64,
    pub fuel_density_kg_per_l: f64,
    /// Fuel burnt at each start beyond the map's flow (the enrichment of the
    /// first firings), spread over the first [`START_FUEL_TIME_S`]. Default 0.
    #[serde(default)]
    pub start_fuel_g: f64,
    /// Lowest speed the HVC runs the loaded engine at (its optimal line
    /// starts here; below it the engine lugs). Default: the idle speed.
    #[serde(default)]
    pub min_loaded_speed_rpm: Option<f64>,
    /// The engine's thermal state: absent, always warm.
    #[serde(default)]
    pub thermal: Option<EngineThermal>,
    /// A sizing axis (`vehicle.engine.displacement_scale` in a sweep): the
    /// engine scaled to this times `displacement_l`, as engines of one
    /// family scale. Brake, motoring and map torques, idle fuel, inertia,
    /// start fuel and the thermal mass in proportion; BSFC at the same load
    /// (brake mean effective pressure) and every speed unchanged; the
    /// vehicle's mass unchanged. Default 1. A loaded vehicle's engine is
    /// already scaled (its scale then 1).
    #[serde(default = "one")]
    pub displacement_scale: f64,
}

/// A lumped thermal model of the engine (block, oil and coolant as one
/// mass): a share of the fuel's energy heats it, it loses heat to the air
/// around it, the thermostat holds it at `warm_degc`; its friction is
/// higher while it is cold (thicker oil), falling linearly to the warm
/// friction at `warm_degc`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EngineThermal {
    /// Heat capacity of block, oil and coolant together.
    pub heat_capacity_j_per_k: f64,
    /// Share of the fuel's power that heats the engine.
    pub heat_to_engine_frac: f64,
    /// Heat lost to the air around it while the thermostat is closed.
    pub heat_loss_w_per_k: f64,
    /// The thermostat's temperature: a warm engine.
    pub warm_degc: f64,
    /// Where a cold start starts (the FTP's test cell: 20-30 degC).
    pub ambient_degc: f64,
    /// Friction (and pumping) at `ambient_degc` over the warm friction.
    pub cold_friction_factor: f64,
}

/// Over how long an engine start's extra fuel is burnt.
pub const START_FUEL_TIME_S: f64 = 0.2;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    pub name: String,
    pub pole_pairs_count: u32,
    pub stator_resistance_ohm: f64,
    pub d_inductance_h: f64,
    pub q_inductance_h: f64,
    pub pm_flux_linkage_wb: f64,
    /// Peak phase current amplitude.
    pub max_current_a: f64,
    pub max_torque_nm: f64,
    pub max_power_w: f64,
    pub max_speed_rpm: f64,
    pub rotor_inertia_kgm2: f64,
    /// Iron loss `k * speed^2`.
    pub iron_loss_w_per_radps2: f64,
    /// Inverter conduction loss as a series resistance per phase.
    pub inverter_resistance_ohm: f64,
    /// Inverter switching loss per ampere of peak phase current.
    pub inverter_switching_loss_w_per_a: f64,
    /// Bandwidth of the inverter's dq current loop.
    pub current_loop_bandwidth_hz: f64,
    /// Measured or estimated losses of the machine and its inverter other
    /// than the stator copper loss the dq model already dissipates (iron,
    /// inverter conduction and switching, stray load), at the DC bus, over
    /// |shaft torque| x |speed|: one row per `loss_map_torque_nm`, one value
    /// per `loss_map_speed_rpm`. All three or none; absent: only the
    /// parametric losses above.
    #[serde(default)]
    pub loss_map_speed_rpm: Vec<f64>,
    #[serde(default)]
    pub loss_map_torque_nm: Vec<f64>,
    #[serde(default)]
    pub loss_map_w: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Battery {
    pub chemistry: String,
    pub cell_count: u32,
    pub capacity_ah: f64,
    pub ocv_soc_frac: Vec<f64>,
    pub ocv_v: Vec<f64>,
    pub internal_resistance_ohm: f64,
    pub max_discharge_current_a: f64,
    pub max_charge_current_a: f64,
    /// Hard limits: no discharge below `soc_min_frac`, no charge above `soc_max_frac`.
    pub soc_min_frac: f64,
    pub soc_max_frac: f64,
    pub temperature_degc: f64,
    /// Coulombic (charge) efficiency: of the charge put in, what is stored;
    /// the rest goes to side reactions (heat). Default 1.
    #[serde(default = "one")]
    pub charge_efficiency_frac: f64,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Electrical {
    /// Highest DC bus voltage of the boost converter; absent: no converter,
    /// the battery is on the bus.
    pub boost_voltage_v: Option<f64>,
    /// Set: the converter raises the bus only as far as the machines need
    /// (their back-EMF and inductive drop, `sqrt(3) |ω_e| |ψ_dq|`, plus this
    /// margin), between the battery's voltage and `boost_voltage_v`, as the
    /// Prius's does; absent: it holds `boost_voltage_v`.
    #[serde(default)]
    pub boost_voltage_margin_frac: Option<f64>,
    /// Conduction loss of the converter (inductor, switch and diode) as a
    /// series resistance in the battery current. Default 0.
    #[serde(default)]
    pub boost_resistance_ohm: f64,
    /// Switching loss per ampere of battery current while boosting, at
    /// `boost_voltage_v` (it scales with the bus voltage). Default 0.
    #[serde(default)]
    pub boost_switching_loss_w_per_a: f64,
    /// Gate drive, control and ripple losses while boosting, whatever the
    /// load (what makes the converter poor at light load). Default 0.
    #[serde(default)]
    pub boost_standby_w: f64,
    /// 12 V and accessory load (DC-DC converter, electric A/C at rest) taken
    /// from the battery's side of the converter.
    pub aux_load_w: f64,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Brakes {
    /// Friction brake torque at full pedal, all wheels together.
    pub max_wheel_torque_nm: f64,
    /// Response of the friction brakes.
    pub time_constant_s: f64,
}

/// The carrier-1 clutch as a wet friction clutch: a torque capacity that
/// follows its actuator's pressure (first order), slipping (at capacity,
/// the loss booked) until carrier 1 is at rest, then holding.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Clutch {
    /// Torque on carrier 1 it holds at full pressure.
    pub capacity_nm: f64,
    /// From released to 95 % of the capacity (three time constants).
    pub engagement_time_s: f64,
    /// From full capacity to 5 % of it.
    pub release_time_s: f64,
}

impl Clutch {
    /// Time constant of the pressure build-up (engaging) or decay.
    pub fn time_constant_s(&self, engaging: bool) -> f64 {
        let t = if engaging { self.engagement_time_s } else { self.release_time_s };
        t / 20f64.ln()
    }
}

/// Calibration of the controllers that depends on the vehicle (Fig. 4.2).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Below this SOC the engine starts on a positive torque request.
    pub soc_low_frac: f64,
    /// At this SOC the engine stops and the vehicle returns to EV.
    pub soc_high_frac: f64,
    /// Below this SOC the engine starts whatever the torque request.
    pub soc_emergency_frac: f64,
    /// Hybrid mode only above this speed.
    pub hybrid_min_speed_mph: f64,
    /// Hybrid mode ends below this speed (hysteresis).
    pub hybrid_exit_speed_mph: f64,
    /// Braking longer than this engages the clutch and stops the engine.
    pub brake_clutch_time_s: f64,
    /// Wheel torque at full accelerator pedal (pedal map).
    pub max_drive_wheel_torque_nm: f64,
    /// Wheel power at full accelerator pedal (pedal map).
    pub max_drive_power_w: f64,
    /// Battery charge power the engine adds in hybrid mode, by SOC.
    pub charge_power_soc_frac: Vec<f64>,
    pub charge_power_w: Vec<f64>,
    /// The engine is not run below this power in hybrid mode.
    pub engine_min_power_w: f64,
    /// If set: the engine also starts when the power request exceeds this
    /// (an extension of Fig. 4.2 for vehicles whose battery cannot carry EV
    /// mode alone).
    pub engine_start_power_w: Option<f64>,
    /// If set: in hybrid mode the engine stops when the power demand stays
    /// below this (and the SOC is at or above `soc_low_frac`): on/off by
    /// demand, as the stock Prius; absent: only the SOC and braking rules of
    /// Fig. 4.2 stop it.
    #[serde(default)]
    pub engine_stop_power_w: Option<f64>,
    /// If set (and the engine has a thermal model): below this coolant
    /// temperature the engine runs whatever the demand (warm-up: catalyst,
    /// cabin heat), as the stock Prius does after a cold start.
    #[serde(default)]
    pub warmup_coolant_degc: Option<f64>,
    /// Below this speed regeneration fades out and the friction brakes take over.
    pub regen_fade_speed_mps: f64,
}

impl Control {
    /// The speed above which the engine may drive (m/s): the hybrid speed,
    /// or, once in hybrid, the lower speed at which hybrid ends.
    pub fn hybrid_speed_mps(&self, in_hybrid: bool) -> f64 {
        let mph = if in_hybrid { self.hybrid_exit_speed_mph } else { self.hybrid_min_speed_mph };
        mph * crate::MPH_TO_MPS
    }

    /// The share of braking that regenerates at `speed_mps`: all of it above
    /// `regen_fade_speed_mps`, fading out towards standstill.
    pub fn regen_share(&self, speed_mps: f64) -> f64 {
        let fade = self.regen_fade_speed_mps;
        if fade > 0.0 { (speed_mps / fade).clamp(0.0, 1.0) } else { 1.0 }
    }
}

impl Motor {
    /// The machine as its controller sees it: field-oriented control
    /// parameters and torque limits.
    pub fn controller_params(&self) -> (blocks::foc::FocParams, blocks::foc::TorqueLimits) {
        (
            blocks::foc::FocParams {
                pole_pairs: self.pole_pairs_count as f64,
                psi_wb: self.pm_flux_linkage_wb,
                ld_h: self.d_inductance_h,
                lq_h: self.q_inductance_h,
                r_ohm: self.stator_resistance_ohm,
                max_current_a: self.max_current_a,
                voltage_margin_frac: 0.92,
            },
            blocks::foc::TorqueLimits {
                max_torque_nm: self.max_torque_nm,
                max_power_w: self.max_power_w,
                max_speed_radps: self.max_speed_rpm * crate::RPM_TO_RADPS,
                speed_derate_start_frac: 0.97,
                // full torque in 0.1 s
                slew_nm_per_s: 10.0 * self.max_torque_nm,
            },
        )
    }
}

impl Motor {
    /// The loss map as a table over (|torque| N*m, |speed| rad/s), if the
    /// file has one (a validated file's map always builds).
    pub fn loss_map(&self) -> Option<blocks::Table2d> {
        if self.loss_map_w.is_empty() {
            return None;
        }
        let speeds = self.loss_map_speed_rpm.iter().map(|x| x * crate::RPM_TO_RADPS).collect();
        blocks::Table2d::new(self.loss_map_torque_nm.clone(), speeds, &self.loss_map_w).ok()
    }
}

impl Engine {
    /// This engine scaled by its `displacement_scale` (see there), the
    /// scale then 1; as it is at a scale of 1.
    pub fn scaled(mut self) -> Engine {
        let k = self.displacement_scale;
        if k == 1.0 {
            return self;
        }
        let by = |v: &mut Vec<f64>| v.iter_mut().for_each(|x| *x *= k);
        by(&mut self.full_load_torque_nm);
        by(&mut self.motoring_torque_nm);
        by(&mut self.bsfc_torque_nm);
        by(&mut self.zero_torque_fuel_rate_gps);
        self.displacement_l *= k;
        self.inertia_kgm2 *= k;
        self.start_fuel_g *= k;
        if let Some(t) = &mut self.thermal {
            t.heat_capacity_j_per_k *= k;
            t.heat_loss_w_per_k *= k;
        }
        self.displacement_scale = 1.0;
        self
    }

    /// The lowest loaded speed (rpm): `min_loaded_speed_rpm`, else idle.
    pub fn min_loaded_rpm(&self) -> f64 {
        self.min_loaded_speed_rpm.unwrap_or(self.idle_speed_rpm)
    }
}

impl Electrical {
    /// The bus voltage the converter sets: what the machines need (`need_v`)
    /// plus the margin, between the battery's voltage and the maximum; the
    /// maximum without a margin; the battery's voltage without a converter.
    pub fn bus_voltage_v(&self, need_v: f64, battery_v: f64) -> f64 {
        match (self.boost_voltage_v, self.boost_voltage_margin_frac) {
            (Some(max), Some(m)) => (need_v * (1.0 + m)).clamp(battery_v.min(max), max),
            (Some(max), None) => max,
            (None, _) => battery_v,
        }
    }

    /// The converter's loss (W, >= 0) carrying `current_a` of battery
    /// current (either way) from `battery_v` up to `bus_v`: conduction
    /// always, switching and standby only while it boosts (at the battery's
    /// voltage its high-side switch simply conducts).
    pub fn boost_loss_w(&self, current_a: f64, battery_v: f64, bus_v: f64) -> f64 {
        let Some(max) = self.boost_voltage_v else { return 0.0 };
        let i = current_a.abs();
        let boosting = bus_v > battery_v + 1.0;
        let conduction = self.boost_resistance_ohm * i * i;
        if boosting {
            conduction + self.boost_switching_loss_w_per_a * i * bus_v / max + self.boost_standby_w
        } else {
            conduction
        }
    }
}
