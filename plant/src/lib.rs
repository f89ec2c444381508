//! The vehicle plant: the power-split gear train with the carrier-1 clutch,
//! the engine, MG1 and MG2 with their inverters, the battery (and boost
//! converter), the friction brakes and the vehicle's longitudinal dynamics.
//!
//! Physics is pure: [`Plant::step`] takes the actuator commands of tick `k`,
//! integrates over `[k, k+1)` ms and returns `Sensors(k+1)`. No IO, no clocks,
//! no panics on a bad number: a command that is not finite is replaced by
//! zero and flagged in [`bus::Sensors::fault_bits`].

pub mod battery;
pub mod engine;
pub mod gear_train;
pub mod motor;

use blocks::FirstOrderLag;
use bus::{EngineCmd, HvcCmd, Mg1Cmd, Mg2Cmd, PerUnit, Sensors, TICK_S, UnitId, fault};
use vehicle::{Ratios, Vehicle};

use battery::{BatteryParams, BatteryTick};
use engine::{EngineParams, EngineState, EngineTick};
use gear_train::{GearTrainInputs, GearTrainParams, GearTrainState, GearTrainStep};
use motor::{MotorParams, MotorState, MotorTick};
pub use vehicle::EnergyAudit;

/// The build label the plant binary announces.
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

/// The plant's parameters (`[units.plant.params]`; the vehicle file holds
/// its physics). Unknown keys are refused like everywhere.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantTuning {
    /// The engine starts at its ambient temperature (the FTP's cold start;
    /// `cold_start = true` in the network file, `--cold-start`), not warm.
    pub cold_start: bool,
}

/// The command-frame fields [`Plant::step`] reads, as `frame.field` (the
/// record's channel names): the plant's inputs, what an FMU of it takes.
/// Every other field of the command frames is the controllers' own (a test
/// fills them with noise and sees nothing move).
pub const COMMAND_INPUTS: [&str; 8] = [
    "hvc.friction_brake_torque_req_nm",
    "hvc.clutch_engage_flag",
    "engine.throttle_frac",
    "engine.fuel_enable_flag",
    "mg1.d_current_ref_a",
    "mg1.q_current_ref_a",
    "mg2.d_current_ref_a",
    "mg2.q_current_ref_a",
];

/// The actuator frames the plant applies over one tick.
#[derive(Debug, Clone, Copy)]
pub struct PlantInputs<'a> {
    pub hvc: &'a HvcCmd,
    pub engine: &'a EngineCmd,
    pub mg1: &'a Mg1Cmd,
    pub mg2: &'a Mg2Cmd,
}

#[derive(Debug, Clone)]
struct Params {
    gear: GearTrainParams,
    ratios: Ratios,
    mg1: MotorParams,
    mg2: MotorParams,
    battery: BatteryParams,
    engine: EngineParams,
    max_brake_nm: f64,
    electrical: vehicle::Electrical,
    aux_w: f64,
    wheel_radius_m: f64,
    /// A friction clutch's actuator; `None`: the ideal clutch.
    clutch: Option<ClutchActuator>,
}

/// The friction clutch's capacity follows its actuator's pressure, first
/// order: up towards the full capacity while told to engage, down to zero
/// while told to release. It counts as engaged (the flag the HVC waits for)
/// once carrier 1 is held at rest with the pressure at [`CLUTCH_LOCKED_FRAC`].
#[derive(Debug, Clone, Copy)]
struct ClutchActuator {
    capacity_nm: f64,
    /// The share of the gap to the target closed each tick.
    engage_per_tick: f64,
    release_per_tick: f64,
}

/// The pressure (of its full) at which the clutch counts as engaged: where
/// the vehicle file's engagement time ends.
pub const CLUTCH_LOCKED_FRAC: f64 = 0.95;

impl ClutchActuator {
    fn new(c: &vehicle::Clutch) -> ClutchActuator {
        let per_tick = |engaging| 1.0 - (-TICK_S / c.time_constant_s(engaging)).exp();
        ClutchActuator {
            capacity_nm: c.capacity_nm,
            engage_per_tick: per_tick(true),
            release_per_tick: per_tick(false),
        }
    }

    /// The capacity after one tick from `now`, told to engage or release.
    fn step(&self, now_nm: f64, engage: bool) -> f64 {
        let (target, per_tick) =
            if engage { (self.capacity_nm, self.engage_per_tick) } else { (0.0, self.release_per_tick) };
        now_nm + (target - now_nm) * per_tick
    }

    fn locked(&self, g: &GearTrainState) -> bool {
        g.clutch_engaged && g.clutch_capacity_nm >= CLUTCH_LOCKED_FRAC * self.capacity_nm && g.engine_speed_radps == 0.0
    }
}

/// The plant: parameters, state, the last sensor frame and the energy audit.
#[derive(Debug, Clone)]
pub struct Plant {
    p: Params,
    gear: GearTrainState,
    mg1: MotorState,
    mg2: MotorState,
    engine: EngineState,
    brake: FirstOrderLag,
    soc: f64,
    dc_bus_v: f64,
    distance_m: f64,
    sensors: Sensors,
    audit: EnergyAudit,
}

fn finite(v: f64, faults: &mut u32) -> f64 {
    if v.is_finite() {
        v
    } else {
        *faults |= fault::BAD_COMMAND;
        0.0
    }
}

impl Plant {
    /// A plant at rest: vehicle stopped, engine off and warm, clutch engaged.
    pub fn new(v: &Vehicle, initial_soc_frac: f64) -> Plant {
        Plant::tuned(v, initial_soc_frac, &PlantTuning::default())
    }

    /// A plant at rest with its parameters (a cold engine for a cold start).
    pub fn tuned(v: &Vehicle, initial_soc_frac: f64, t: &PlantTuning) -> Plant {
        let s = &v.spec;
        let battery = BatteryParams::from_spec(&s.battery, v.battery_ocv.clone());
        let soc = initial_soc_frac.clamp(0.0, 1.0);
        let ocv = battery.ocv.eval(soc);
        let p = Params {
            gear: GearTrainParams::from_vehicle(v),
            ratios: v.ratios,
            mg1: MotorParams::from_spec(&s.mg1),
            mg2: MotorParams::from_spec(&s.mg2),
            engine: EngineParams::from_vehicle(v),
            battery,
            max_brake_nm: s.brakes.max_wheel_torque_nm,
            electrical: s.electrical.clone(),
            aux_w: s.electrical.aux_load_w,
            wheel_radius_m: s.body.wheel_radius_m,
            clutch: s.clutch.as_ref().map(ClutchActuator::new),
        };
        let gear = GearTrainState {
            engine_speed_radps: 0.0,
            mg2_speed_radps: 0.0,
            clutch_engaged: true,
            clutch_capacity_nm: s.clutch.as_ref().map_or(f64::INFINITY, |c| c.capacity_nm),
        };
        let dc_bus_v = p.electrical.bus_voltage_v(0.0, ocv);
        let mut plant = Plant {
            engine: p.engine.initial_state(t.cold_start),
            brake: FirstOrderLag::new(s.brakes.time_constant_s, 0.0),
            p,
            gear,
            mg1: MotorState::default(),
            mg2: MotorState::default(),
            soc,
            dc_bus_v,
            distance_m: 0.0,
            sensors: Sensors::default(),
            audit: EnergyAudit::default(),
        };
        plant.sensors = plant.initial_sensors();
        plant.audit.kinetic_energy_start_j = plant.kinetic_energy_j();
        plant.audit.kinetic_energy_end_j = plant.audit.kinetic_energy_start_j;
        plant
    }

    /// `Sensors(0)`: at rest, the battery already carrying the accessories.
    fn initial_sensors(&self) -> Sensors {
        let (dis, chg) = self.bus_limits_w(self.soc);
        let mut soc = self.soc;
        let bat = self.p.battery.step(&mut soc, self.p.aux_w, TICK_S);
        Sensors {
            tick: 0,
            battery_soc_frac: self.soc,
            battery_voltage_v: bat.voltage_v,
            battery_current_a: bat.current_a,
            battery_ocv_v: bat.ocv_v,
            battery_discharge_limit_w: dis,
            battery_charge_limit_w: chg,
            battery_temperature_degc: self.p.battery.temperature_degc,
            engine_coolant_temperature_degc: self.engine.coolant_degc,
            dc_bus_voltage_v: self.dc_bus_v,
            clutch_engaged_flag: 1,
            ..Sensors::default()
        }
    }

    /// Whether the clutch holds carrier 1: the ideal one as it was told, a
    /// friction clutch once it has locked.
    pub fn clutch_engaged(&self) -> bool {
        match &self.p.clutch {
            None => self.gear.clutch_engaged,
            Some(c) => c.locked(&self.gear),
        }
    }

    /// `Sensors(k)` for the current tick `k`.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    pub fn audit(&self) -> &EnergyAudit {
        &self.audit
    }

    pub fn ratios(&self) -> &Ratios {
        &self.p.ratios
    }

    /// Kinetic energy of the vehicle and every rotating part.
    pub fn kinetic_energy_j(&self) -> f64 {
        self.p.gear.kinetic_energy_j(self.gear.q())
    }

    fn magnetic_energy_j(&self) -> f64 {
        self.p.mg1.magnetic_energy_j(self.mg1.id_a, self.mg1.iq_a)
            + self.p.mg2.magnetic_energy_j(self.mg2.id_a, self.mg2.iq_a)
    }

    /// What the inverters may take from (discharge) or give to (charge) the
    /// DC bus, after the accessory load and the boost converter's loss at
    /// the battery's current limits.
    fn bus_limits_w(&self, soc: f64) -> (f64, f64) {
        let b = &self.p.battery;
        let ocv = b.ocv.eval(soc);
        let (dis, chg) = b.limits_at_ocv_w(soc, ocv);
        let el = &self.p.electrical;
        let bus_v = self.dc_bus_v;
        let dis_loss = el.boost_loss_w(b.max_discharge_a, ocv - b.max_discharge_a * b.r_ohm, bus_v);
        let chg_loss = el.boost_loss_w(b.max_charge_a, ocv + b.max_charge_a * b.r_ohm, bus_v);
        ((dis - self.p.aux_w - dis_loss).max(0.0), chg + self.p.aux_w + chg_loss)
    }

    /// The bus voltage the machines need now: back-EMF and inductive drop,
    /// `sqrt(3) |ω_e ψ_dq|`, the larger of the two.
    fn machines_voltage_need_v(&self, w_g: f64, w_m: f64) -> f64 {
        self.p.mg1.voltage_need_v(&self.mg1, w_g).max(self.p.mg2.voltage_need_v(&self.mg2, w_m))
    }

    /// The electrical faults of a tick: battery current, SOC and power, an
    /// inverter at its voltage limit.
    fn electrical_faults(&self, bat: &BatteryTick, m1: &MotorTick, m2: &MotorTick) -> u32 {
        let p = &self.p;
        let mut faults = 0;
        if bat.current_a > p.battery.max_discharge_a * 1.01 || -bat.current_a > p.battery.max_charge_a * 1.01 {
            faults |= fault::BATTERY_CURRENT;
        }
        if self.soc < p.battery.soc_min || self.soc > p.battery.soc_max {
            faults |= fault::BATTERY_SOC;
        }
        if bat.power_infeasible {
            faults |= fault::BATTERY_POWER;
        }
        if m1.voltage_limited {
            faults |= fault::MG1_VOLTAGE;
        }
        if m2.voltage_limited {
            faults |= fault::MG2_VOLTAGE;
        }
        faults
    }

    /// A machine above its maximum speed.
    fn speed_faults(&self, w_e: f64, w_g: f64, w_m: f64) -> u32 {
        let p = &self.p;
        let mut faults = 0;
        if w_g.abs() > p.mg1.max_speed_radps {
            faults |= fault::MG1_OVERSPEED;
        }
        if w_m.abs() > p.mg2.max_speed_radps {
            faults |= fault::MG2_OVERSPEED;
        }
        if w_e > p.engine.max_speed_radps * 1.02 {
            faults |= fault::ENGINE_OVERSPEED;
        }
        faults
    }

    /// Books one tick's energies in the audit, each where the physics happened.
    fn book(
        &mut self,
        eng: &EngineTick,
        bat: &BatteryTick,
        (m1, m2): (&MotorTick, &MotorTick),
        gt: &GearTrainStep,
        (w_g, w_m): (f64, f64),
        boost_loss_w: f64,
    ) {
        let dt = TICK_S;
        let p = &self.p;
        let a = &mut self.audit;
        let e = &gt.energy;
        let mid_g = p.ratios.mg1_speed_radps(gt.mid_engine_speed_radps, gt.mid_mg2_speed_radps);
        a.fuel_chemical_j += eng.fuel_rate_gps * 1e-3 * p.engine.fuel_lhv_j_per_kg * dt;
        a.battery_chemical_j += bat.chemical_j;
        a.engine_work_j += e.engine_work_j;
        a.mg1_shaft_work_j += e.mg1_work_j;
        a.mg1_shaft_abs_j += e.mg1_work_j.abs();
        a.mg2_shaft_abs_j += e.mg2_work_j.abs();
        if eng.firing {
            a.engine_fuelled_work_j += e.engine_work_j;
        }
        a.mg2_shaft_work_j += e.mg2_work_j;
        a.mg1_dc_energy_j += m1.dc_power_w * dt;
        a.mg2_dc_energy_j += m2.dc_power_w * dt;
        a.mg1_copper_loss_j += m1.copper_loss_j;
        a.mg2_copper_loss_j += m2.copper_loss_j;
        a.mg1_inverter_loss_j += m1.inverter_loss_j;
        a.mg2_inverter_loss_j += m2.inverter_loss_j;
        a.mg1_map_loss_j += m1.map_loss_j;
        a.mg2_map_loss_j += m2.map_loss_j;
        a.engine_start_fuel_j += eng.start_fuel_rate_gps * 1e-3 * p.engine.fuel_lhv_j_per_kg * dt;
        a.battery_coulombic_loss_j += bat.coulombic_loss_j;
        a.gear_mesh_loss_j += e.mesh_loss_j;
        a.mg1_iron_loss_j += p.mg1.iron_loss_w_per_radps2 * w_g * mid_g * dt;
        a.mg2_iron_loss_j += p.mg2.iron_loss_w_per_radps2 * w_m * gt.mid_mg2_speed_radps * dt;
        a.battery_loss_j += bat.loss_j;
        a.boost_loss_j += boost_loss_w * dt;
        a.aux_j += p.aux_w * dt;
        a.aero_loss_j += e.aero_loss_j;
        a.rolling_loss_j += e.rolling_loss_j;
        a.friction_brake_j += e.brake_loss_j;
        a.grade_work_j += e.grade_work_j;
        a.driveline_loss_j += e.drag_loss_j;
        a.clutch_loss_j += e.clutch_loss_j;
        if e.wheel_work_j >= 0.0 {
            a.wheel_work_positive_j += e.wheel_work_j;
        } else {
            a.wheel_work_negative_j += e.wheel_work_j;
        }
    }

    /// Applies the commands of tick `k` over `[k, k+1)` and returns `Sensors(k+1)`.
    pub fn step(&mut self, u: &PlantInputs<'_>) -> &Sensors {
        let dt = TICK_S;
        let p = &self.p;
        let mut faults = 0u32;
        let throttle = finite(u.engine.throttle_frac, &mut faults);
        let brake_req = finite(u.hvc.friction_brake_torque_req_nm, &mut faults).clamp(0.0, p.max_brake_nm);
        let id1 = finite(u.mg1.d_current_ref_a, &mut faults);
        let iq1 = finite(u.mg1.q_current_ref_a, &mut faults);
        let id2 = finite(u.mg2.d_current_ref_a, &mut faults);
        let iq2 = finite(u.mg2.q_current_ref_a, &mut faults);
        let engage = u.hvc.clutch_engage_flag != 0;
        self.gear.clutch_engaged = engage;
        self.gear.clutch_capacity_nm = match &p.clutch {
            None => GearTrainState::ideal_capacity_nm(engage),
            Some(c) => c.step(self.gear.clutch_capacity_nm, engage),
        };

        let w_e = self.gear.engine_speed_radps;
        let w_m = self.gear.mg2_speed_radps;
        let w_g = p.ratios.mg1_speed_radps(w_e, w_m);

        let brake = self.brake.step(brake_req, dt);
        let eng = p.engine.tick(&mut self.engine, throttle, u.engine.fuel_enable_flag != 0, w_e, dt);
        let (m1, m2) = motor::tick_pair(
            &p.mg1,
            &mut self.mg1,
            (id1, iq1),
            w_g,
            &p.mg2,
            &mut self.mg2,
            (id2, iq2),
            w_m,
            self.dc_bus_v,
            dt,
        );

        let gt = p.gear.step(
            &self.gear,
            &GearTrainInputs {
                engine_torque_nm: eng.brake_torque_nm,
                mg1_torque_nm: m1.shaft_torque_nm,
                mg2_torque_nm: m2.shaft_torque_nm,
                brake_torque_nm: brake,
            },
            dt,
        );
        self.gear = gt.state;

        // DC bus and battery (Eq. 22: the battery carries what the inverters
        // draw, through the boost converter, and the accessories); the
        // converter's current from the battery's voltage of the tick before
        let inverters_w = m1.dc_power_w + m2.dc_power_w;
        let battery_v = self.sensors.battery_voltage_v.max(1.0);
        let boost_loss_w = p.electrical.boost_loss_w(inverters_w / battery_v, battery_v, self.dc_bus_v);
        let terminal_w = inverters_w + boost_loss_w + p.aux_w;
        let bat = p.battery.step(&mut self.soc, terminal_w, dt);

        faults |= self.electrical_faults(&bat, &m1, &m2);
        self.book(&eng, &bat, (&m1, &m2), &gt, (w_g, w_m), boost_loss_w);
        self.sense(&eng, &bat, (&m1, &m2), &gt, faults);
        self.audit.kinetic_energy_end_j = self.kinetic_energy_j();
        self.audit.magnetic_energy_end_j = self.magnetic_energy_j();
        &self.sensors
    }
}

impl Plant {
    /// `Sensors(k+1)` of the state the step reached (and the converter's bus
    /// voltage for the next tick): the machines' phase currents sampled at
    /// the mid-step speed, the speeds, the battery and the faults.
    fn sense(
        &mut self,
        eng: &EngineTick,
        bat: &BatteryTick,
        (m1, m2): (&MotorTick, &MotorTick),
        gt: &GearTrainStep,
        faults: u32,
    ) {
        let dt = TICK_S;
        let mut faults = faults;
        let p = &self.p;
        let mid_g = p.ratios.mg1_speed_radps(gt.mid_engine_speed_radps, gt.mid_mg2_speed_radps);
        let (ph1, th1) = p.mg1.sample(&mut self.mg1, mid_g, dt);
        let (ph2, th2) = p.mg2.sample(&mut self.mg2, gt.mid_mg2_speed_radps, dt);
        let w_e1 = self.gear.engine_speed_radps;
        let w_m1 = self.gear.mg2_speed_radps;
        let w_g1 = p.ratios.mg1_speed_radps(w_e1, w_m1);
        faults |= self.speed_faults(w_e1, w_g1, w_m1);
        // the converter sets the bus for the next tick
        self.dc_bus_v = p.electrical.bus_voltage_v(self.machines_voltage_need_v(w_g1, w_m1), bat.voltage_v);
        let p = &self.p;
        let wheel = -p.gear.wheel_per_mg2 * w_m1;
        let v_new = wheel * p.wheel_radius_m;
        let v_old = self.sensors.vehicle_speed_mps;
        self.distance_m += 0.5 * (v_old + v_new) * dt;
        let bus_v = self.dc_bus_v.max(1e-9);
        let (dis, chg) = self.bus_limits_w(self.soc);
        self.sensors = Sensors {
            tick: self.sensors.tick + 1,
            vehicle_speed_mps: v_new,
            vehicle_accel_mps2: (v_new - v_old) / dt,
            distance_m: self.distance_m,
            wheel_speed_radps: wheel,
            ring_speed_radps: -p.ratios.rho2 * w_m1,
            engine_speed_radps: w_e1,
            engine_torque_nm: eng.brake_torque_nm,
            engine_fuel_rate_gps: eng.fuel_rate_gps,
            mg1_speed_radps: w_g1,
            mg1_torque_nm: m1.shaft_torque_nm,
            mg1_phase_a_current_a: ph1[0],
            mg1_phase_b_current_a: ph1[1],
            mg1_phase_c_current_a: ph1[2],
            mg1_rotor_angle_rad: th1,
            mg1_dc_current_a: m1.dc_power_w / bus_v,
            mg2_speed_radps: w_m1,
            mg2_torque_nm: m2.shaft_torque_nm,
            mg2_phase_a_current_a: ph2[0],
            mg2_phase_b_current_a: ph2[1],
            mg2_phase_c_current_a: ph2[2],
            mg2_rotor_angle_rad: th2,
            mg2_dc_current_a: m2.dc_power_w / bus_v,
            battery_soc_frac: self.soc,
            battery_voltage_v: bat.voltage_v,
            battery_current_a: bat.current_a,
            battery_ocv_v: bat.ocv_v,
            battery_discharge_limit_w: dis,
            battery_charge_limit_w: chg,
            battery_temperature_degc: p.battery.temperature_degc,
            engine_coolant_temperature_degc: self.engine.coolant_degc,
            dc_bus_voltage_v: self.dc_bus_v,
            friction_brake_torque_nm: gt.brake_torque_nm,
            clutch_torque_nm: gt.clutch_torque_nm,
            clutch_engaged_flag: self.clutch_engaged() as u32,
            fault_bits: faults,
            net_held_units_bits: 0,
            net_lost_units_bits: 0,
        };
    }
}

/// The brake pedal of the controlled stop when the driver is lost.
pub const CONTROLLED_STOP_BRAKE_FRAC: f64 = 0.3;

/// Which frames (frame order) the safe state rewrites when these units are
/// lost: a lost unit's own, and, for a lost HVC, every actuator frame it
/// commands (engine, MG1, MG2). A replay does not compare those.
pub fn safe_state_covers(lost: &PerUnit<bool>) -> PerUnit<bool> {
    let hvc = lost[UnitId::HvcEcu];
    lost.map(|u, &l| l || (hvc && matches!(u, UnitId::EngineEcu | UnitId::Mg1Ecu | UnitId::Mg2Ecu)))
}

impl Plant {
    /// Puts the frames of lost units in their safe state, in place:
    ///
    /// - a lost MG ECU: d/q current references and torque command zero (the
    ///   inverter brings the motor's current, and so its torque, to zero);
    /// - a lost engine ECU: throttle zero and fuel cut;
    /// - a lost driver: a controlled stop: accelerator released, brake pedal
    ///   at [`CONTROLLED_STOP_BRAKE_FRAC`] (the HVC brakes as for a driver,
    ///   regenerating where it can), held at standstill;
    /// - a lost HVC: every actuator it commands safe (both MGs zero, fuel
    ///   cut, torque requests zero), the friction brakes from the driver's
    ///   pedal (pedal fraction times the vehicle's maximum brake torque),
    ///   and the clutch held as it is: engaging or releasing it at speed
    ///   with nobody coordinating the motors is what could hurt.
    pub fn apply_safe_state(&self, row: &mut bus::BusFrames, lost: &PerUnit<bool>) {
        fn mg_zero(d: &mut f64, q: &mut f64, t: &mut f64) {
            (*d, *q, *t) = (0.0, 0.0, 0.0);
        }
        let hvc = lost[UnitId::HvcEcu];
        let covers = safe_state_covers(lost);
        let [driver, _, engine, mg1, mg2] = covers.into_array();
        if driver {
            row.driver.accel_pedal_frac = 0.0;
            row.driver.brake_pedal_frac = CONTROLLED_STOP_BRAKE_FRAC;
        }
        if hvc {
            let h = &mut row.hvc;
            h.wheel_torque_req_nm = 0.0;
            h.engine_power_req_w = 0.0;
            h.engine_torque_req_nm = 0.0;
            h.mg1_torque_req_nm = 0.0;
            h.mg2_torque_req_nm = 0.0;
            h.regen_wheel_torque_nm = 0.0;
            h.friction_brake_torque_req_nm = row.driver.brake_pedal_frac.clamp(0.0, 1.0) * self.p.max_brake_nm;
            h.clutch_engage_flag = self.gear.clutch_engaged as u32;
        }
        if engine {
            row.engine.throttle_frac = 0.0;
            row.engine.torque_target_nm = 0.0;
            row.engine.fuel_enable_flag = 0;
        }
        if mg1 {
            let m = &mut row.mg1;
            mg_zero(&mut m.d_current_ref_a, &mut m.q_current_ref_a, &mut m.torque_cmd_nm);
        }
        if mg2 {
            let m = &mut row.mg2;
            mg_zero(&mut m.d_current_ref_a, &mut m.q_current_ref_a, &mut m.torque_cmd_nm);
        }
    }
}

impl bus::PlantSide for Plant {
    fn sensors(&self) -> Sensors {
        self.sensors
    }

    fn step(&mut self, f: &bus::BusFrames) {
        Plant::step(self, &PlantInputs { hvc: &f.hvc, engine: &f.engine, mg1: &f.mg1, mg2: &f.mg2 });
    }

    fn safe_state(&self, row: &mut bus::BusFrames, lost: &PerUnit<bool>) {
        self.apply_safe_state(row, lost);
    }
}

#[cfg(test)]
mod tests;
