//! The vehicle quasi-statically: for one step of the cycle, every way the
//! powertrain can meet the wheels' demand, each with its fuel and the power
//! it draws from the DC bus; and the battery, which turns that power into a
//! change of SOC.
//!
//! It books the losses the plant books, from the same vehicle file: the
//! road (aerodynamic, rolling, grade), the driveline's drag, the gear
//! meshes (the plant's Coulomb mesh friction), the machines' losses (the
//! [`PowerModel`] every controller prices torque with: copper, inverter,
//! iron and the loss maps), the boost converter (conduction, switching and
//! standby, at the bus voltage the machines need), the accessories, the
//! battery's resistance and coulombic efficiency, the engine's fuel map and
//! its start fuel. What it leaves out is what changes within a step: the
//! engine's and the machines' speed changes between operating points, the
//! torque lags, the controllers' errors.

use blocks::foc::TorqueLimits;
use vehicle::{PowerModel, RPM_TO_RADPS, Vehicle};

/// One step of the cycle: the wheels' demand from `t_s` to `t_s + dt_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub t_s: f64,
    pub dt_s: f64,
    /// Mean vehicle speed over the step (m/s).
    pub speed_mps: f64,
    /// Wheel torque the road and the inertia ask of the driveline, before
    /// the meshes' friction (N*m; negative: braking).
    pub wheel_torque_nm: f64,
}

/// One way of meeting a step's demand.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Choice {
    pub engine_on: bool,
    pub engine_speed_radps: f64,
    pub engine_torque_nm: f64,
    pub mg1_torque_nm: f64,
    pub mg2_torque_nm: f64,
    /// Fuel over the step (g), the start fuel not included.
    pub fuel_g: f64,
    /// What the machines draw from the DC bus (W; negative: they charge).
    pub bus_w: f64,
    /// The bus voltage the machines need (V).
    pub need_v: f64,
    /// Braking with an unloaded engine: charge beyond the battery's limit
    /// goes to the friction brakes instead (the choice stays possible).
    pub brakes_take_excess: bool,
}

/// The control grids (a finer grid: a better optimum, slower).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlGrid {
    /// Engine speed steps (rpm) from the loaded floor to the maximum.
    pub engine_speed_step_rpm: f64,
    /// Engine torque steps (N*m) up to the full-load curve.
    pub engine_torque_step_nm: f64,
    /// Splits of an EV torque between MG2 and MG1 (the clutch grounds the carrier).
    pub ev_splits: usize,
}

impl Default for ControlGrid {
    fn default() -> Self {
        ControlGrid { engine_speed_step_rpm: 100.0, engine_torque_step_nm: 4.0, ev_splits: 12 }
    }
}

impl ControlGrid {
    /// The same grid at half the steps.
    pub fn halved(&self) -> ControlGrid {
        ControlGrid {
            engine_speed_step_rpm: 0.5 * self.engine_speed_step_rpm,
            engine_torque_step_nm: 0.5 * self.engine_torque_step_nm,
            ev_splits: 2 * self.ev_splits,
        }
    }
}

/// A machine's torque limit and loss model.
#[derive(Debug, Clone)]
struct Machine {
    power: PowerModel,
    limits: TorqueLimits,
    /// √3 p for the voltage need: `V = √3 p |ω| |ψ|`.
    emf_v_per_radps_wb: f64,
    psi_wb: f64,
    lq_h: f64,
    torque_per_a: f64,
}

impl Machine {
    fn new(m: &vehicle::Motor) -> Machine {
        Machine {
            power: PowerModel::new(m),
            // the controllers' torque/power curve, without their derating near the top speed
            limits: TorqueLimits { speed_derate_start_frac: 1.0, ..m.controller_params().1 },
            emf_v_per_radps_wb: 3f64.sqrt() * m.pole_pairs_count as f64,
            psi_wb: m.pm_flux_linkage_wb,
            lq_h: m.q_inductance_h,
            torque_per_a: 1.5 * m.pole_pairs_count as f64 * m.pm_flux_linkage_wb,
        }
    }

    fn fits(&self, torque_nm: f64, speed_radps: f64) -> bool {
        speed_radps.abs() <= self.limits.max_speed_radps
            && torque_nm.abs() <= self.limits.limit_nm(speed_radps, torque_nm).0 + 1e-9
    }

    fn need_v(&self, torque_nm: f64, speed_radps: f64) -> f64 {
        let iq = torque_nm / self.torque_per_a;
        self.emf_v_per_radps_wb * speed_radps.abs() * self.psi_wb.hypot(self.lq_h * iq)
    }
}

/// The powertrain quasi-statically.
#[derive(Debug, Clone)]
pub struct Model {
    pub vehicle: Vehicle,
    mg1: Machine,
    mg2: Machine,
    gear: plant::gear_train::GearTrainParams,
    pub battery: plant::battery::BatteryParams,
    /// Equivalent inertia of everything the wheels turn, at the wheels (kg*m²).
    wheel_inertia_kgm2: f64,
    /// Energy to spin the engine up to idle at a start (J, from the battery).
    pub start_energy_j: f64,
    pub start_fuel_g: f64,
    /// What the HVC's statechart allows every strategy (its shell).
    pub shell: Shell,
}

/// The rules of the HVC's statechart that bind every strategy it hosts
/// (the vehicle file's `[control]`): a strategy starts the engine only to
/// drive and below `soc_high_frac`, the engine drives only above the
/// hybrid speed (and stays in hybrid down to the exit speed), and
/// regeneration fades out towards standstill.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shell {
    pub start_soc_max_frac: f64,
    pub hybrid_min_speed_mps: f64,
    pub hybrid_exit_speed_mps: f64,
}

impl Shell {
    fn of(v: &Vehicle) -> Shell {
        let c = &v.spec.control;
        Shell {
            start_soc_max_frac: c.soc_high_frac,
            hybrid_min_speed_mps: c.hybrid_speed_mps(false),
            hybrid_exit_speed_mps: c.hybrid_speed_mps(true),
        }
    }

    /// Whether the statechart lets a strategy take `c` in step `s` from
    /// `soc`, the engine running before it or not.
    #[inline]
    pub fn allows(&self, s: &Step, c: &Choice, was_on: bool, soc: f64) -> bool {
        if !c.engine_on {
            return true;
        }
        let start_ok = was_on || (s.wheel_torque_nm > 0.0 && soc < self.start_soc_max_frac);
        let hybrid_speed = if was_on { self.hybrid_exit_speed_mps } else { self.hybrid_min_speed_mps };
        start_ok && (c.engine_torque_nm == 0.0 || s.speed_mps > hybrid_speed)
    }
}

impl Model {
    pub fn new(v: &Vehicle) -> Model {
        let s = &v.spec;
        let r = &v.ratios;
        let m = v.mass_matrix_kgm2();
        let wheel_per_mg2 = r.rho2 / r.final_drive;
        let idle = s.engine.idle_speed_rpm * RPM_TO_RADPS;
        Model {
            vehicle: v.clone(),
            mg1: Machine::new(&s.mg1),
            mg2: Machine::new(&s.mg2),
            gear: plant::gear_train::GearTrainParams::from_vehicle(v),
            battery: plant::battery::BatteryParams::from_spec(&s.battery, v.battery_ocv.clone()),
            wheel_inertia_kgm2: m[1][1] / (wheel_per_mg2 * wheel_per_mg2),
            start_energy_j: 0.5 * m[0][0] * idle * idle,
            start_fuel_g: s.engine.start_fuel_g,
            shell: Shell::of(v),
        }
    }

    /// The steps of a speed trace, `dt_s` apart (linear between its points).
    pub fn steps(&self, times_s: &[f64], speeds_mps: &[f64], dt_s: f64) -> Vec<Step> {
        let end = times_s.last().copied().unwrap_or(0.0);
        let n = ((end - times_s.first().copied().unwrap_or(0.0)) / dt_s).floor() as usize;
        let t0 = times_s.first().copied().unwrap_or(0.0);
        let speed_at = |t: f64| {
            let i = times_s.partition_point(|&x| x <= t).clamp(1, times_s.len().max(2) - 1);
            if times_s.len() < 2 {
                return speeds_mps.first().copied().unwrap_or(0.0);
            }
            let (ta, tb) = (times_s[i - 1], times_s[i]);
            let k = if tb > ta { ((t - ta) / (tb - ta)).clamp(0.0, 1.0) } else { 0.0 };
            speeds_mps[i - 1] + k * (speeds_mps[i] - speeds_mps[i - 1])
        };
        (0..n)
            .map(|k| {
                let t = t0 + k as f64 * dt_s;
                let (v0, v1) = (speed_at(t), speed_at(t + dt_s));
                self.step_demand(t, dt_s, v0.max(0.0), v1.max(0.0))
            })
            .collect()
    }

    /// The demand of one step from `v0_mps` to `v1_mps`.
    pub fn step_demand(&self, t_s: f64, dt_s: f64, v0_mps: f64, v1_mps: f64) -> Step {
        let b = &self.vehicle.spec.body;
        let g = &self.gear;
        let r = b.wheel_radius_m;
        let vm = 0.5 * (v0_mps + v1_mps);
        let moving = vm > 1e-3;
        // the road at the step's mean of v² (the ramp's), the inertia exactly
        let v_sq = (v0_mps * v0_mps + v0_mps * v1_mps + v1_mps * v1_mps) / 3.0;
        let road_n = g.aero_n_per_mps2 * v_sq + g.grade_force_n + if moving { g.rolling_force_n } else { 0.0 };
        let ring_radps = vm / r * self.vehicle.ratios.final_drive;
        let drag_nm = g.drag_nm_per_radps * ring_radps * self.vehicle.ratios.final_drive;
        let inertia_nm = self.wheel_inertia_kgm2 * (v1_mps - v0_mps) / (r * dt_s);
        let wheel_torque_nm = if moving || v1_mps > 0.0 { inertia_nm + road_n * r + drag_nm } else { 0.0 };
        Step { t_s, dt_s, speed_mps: vm, wheel_torque_nm }
    }

    /// Every way of meeting a step's demand: EV (engine stopped, the clutch
    /// grounding the carrier, the torque split between MG2 and MG1), and the
    /// engine on at each (speed, torque) of the grid it can run at, MG1
    /// holding its speed and MG2 making up the wheels' torque; an idling
    /// engine too. Those never worth it (more fuel and more terminal power
    /// than another, at the open-circuit voltage `ocv_ref_v`) are left out.
    pub fn choices(&self, s: &Step, grid: &ControlGrid, ocv_ref_v: f64) -> (Vec<Choice>, Vec<Choice>) {
        (self.ev_choices(s, grid, ocv_ref_v), self.engine_choices(s, grid, ocv_ref_v))
    }

    /// MG2's speed at a step's speed.
    fn mg2_speed_radps(&self, s: &Step) -> f64 {
        let v = &self.vehicle;
        v.ratios.mg2_speed_from_wheel(s.speed_mps / v.spec.body.wheel_radius_m)
    }

    /// The EV half of [`Model::choices`].
    pub fn ev_choices(&self, s: &Step, grid: &ControlGrid, ocv_ref_v: f64) -> Vec<Choice> {
        let w_m = self.mg2_speed_radps(s);
        let mut ev = Vec::new();
        let splits = grid.ev_splits.max(1);
        for i in 0..=splits {
            if let Some(c) = self.ev_choice(s, w_m, i as f64 / splits as f64) {
                ev.push(c);
            }
        }
        pareto(self, ev, ocv_ref_v)
    }

    /// The engine-on half of [`Model::choices`].
    pub fn engine_choices(&self, s: &Step, grid: &ControlGrid, ocv_ref_v: f64) -> Vec<Choice> {
        let v = &self.vehicle;
        let e = &v.spec.engine;
        let w_m = self.mg2_speed_radps(s);
        let mut on = Vec::new();
        if let Some(c) = self.engine_choice(s, w_m, e.idle_speed_rpm * RPM_TO_RADPS, 0.0) {
            on.push(c);
        }
        let lo = e.min_loaded_rpm();
        // below the hybrid exit speed the engine can only idle
        let drives = s.speed_mps > self.shell.hybrid_exit_speed_mps;
        let n_w = if drives { ((e.max_speed_rpm - lo) / grid.engine_speed_step_rpm).floor() as usize + 1 } else { 0 };
        for i in 0..n_w {
            let w_e = (lo + i as f64 * grid.engine_speed_step_rpm) * RPM_TO_RADPS;
            let t_max = v.engine_maps.full_load_nm.eval(w_e);
            let n_t = (t_max / grid.engine_torque_step_nm).floor() as usize;
            for j in 1..=n_t {
                if let Some(c) = self.engine_choice(s, w_m, w_e, j as f64 * grid.engine_torque_step_nm) {
                    on.push(c);
                }
            }
        }
        pareto(self, on, ocv_ref_v)
    }

    /// The generalised force on the MG2 coordinate that makes a wheel torque.
    fn q_for_wheel(&self, wheel_nm: f64) -> f64 {
        wheel_nm / self.vehicle.ratios.wheel_per_mg2_torque()
    }

    /// The machines' torque for the demand with the meshes' friction (which
    /// depends on the torques it adds to: a few fixed-point rounds).
    fn with_meshes(&self, s: &Step, t_g: impl Fn(f64) -> f64, q_extra: f64) -> (f64, f64) {
        let moving = s.speed_mps > 1e-3;
        let mut q = self.q_for_wheel(s.wheel_torque_nm) + q_extra;
        let mut tg = t_g(q);
        for _ in 0..4 {
            tg = t_g(q);
            let tm = q - self.vehicle.ratios.k2 * tg;
            let mesh = if moving { self.gear.mesh_friction_nm(tg, tm) } else { 0.0 };
            q = self.q_for_wheel(s.wheel_torque_nm + mesh) + q_extra;
        }
        (tg, q - self.vehicle.ratios.k2 * tg)
    }

    fn ev_choice(&self, s: &Step, w_m: f64, mg1_share: f64) -> Option<Choice> {
        let k2 = self.vehicle.ratios.k2;
        let w_g = k2 * w_m;
        let (t_g, t_m) = self.with_meshes(s, |q| mg1_share * q / k2, 0.0);
        let braking = s.wheel_torque_nm < 0.0;
        let (t_g, t_m) = if braking {
            // regenerate what the machines can (fading out towards
            // standstill, as the HVC does); the friction brakes take the rest
            let share = self.vehicle.spec.control.regen_share(s.speed_mps);
            (share * self.clamp(&self.mg1, t_g, w_g), share * self.clamp(&self.mg2, t_m, w_m))
        } else {
            (t_g, t_m)
        };
        if !(self.mg1.fits(t_g, w_g) && self.mg2.fits(t_m, w_m)) {
            return None;
        }
        Some(Choice {
            engine_on: false,
            mg1_torque_nm: t_g,
            mg2_torque_nm: t_m,
            bus_w: self.mg1.power.electric_w(t_g, w_g) + self.mg2.power.electric_w(t_m, w_m),
            need_v: self.mg1.need_v(t_g, w_g).max(self.mg2.need_v(t_m, w_m)),
            brakes_take_excess: braking,
            ..Choice::default()
        })
    }

    fn clamp(&self, m: &Machine, t: f64, w: f64) -> f64 {
        let lim = m.limits.limit_nm(w, t).0;
        t.clamp(-lim, lim)
    }

    fn engine_choice(&self, s: &Step, w_m: f64, w_e: f64, t_e: f64) -> Option<Choice> {
        let r = &self.vehicle.ratios;
        let w_g = r.mg1_speed_radps(w_e, w_m);
        // MG1 balances the engine on its coordinate: T_e + k1 T_g = 0
        let t_g = -t_e / r.k1;
        let (t_g, mut t_m) = self.with_meshes(s, |_| t_g, 0.0);
        let braking = s.wheel_torque_nm < 0.0 && t_e == 0.0;
        if braking {
            t_m = self.vehicle.spec.control.regen_share(s.speed_mps) * self.clamp(&self.mg2, t_m, w_m);
        }
        if !(self.mg1.fits(t_g, w_g) && self.mg2.fits(t_m, w_m)) {
            return None;
        }
        let dt = s.dt_s;
        Some(Choice {
            engine_on: true,
            engine_speed_radps: w_e,
            engine_torque_nm: t_e,
            mg1_torque_nm: t_g,
            mg2_torque_nm: t_m,
            fuel_g: self.vehicle.engine_maps.fuel_rate_gps(w_e, t_e) * dt,
            bus_w: self.mg1.power.electric_w(t_g, w_g) + self.mg2.power.electric_w(t_m, w_m),
            need_v: self.mg1.need_v(t_g, w_g).max(self.mg2.need_v(t_m, w_m)),
            brakes_take_excess: braking,
        })
    }

    /// The battery over a step from `soc` at the open-circuit voltage
    /// `ocv_v`, the machines drawing `bus_w` at a need of `need_v`: the new
    /// SOC, or `None` beyond the battery's limits.
    #[inline]
    pub fn battery_step(&self, soc: f64, ocv_v: f64, c: &Choice, extra_bus_w: f64, dt_s: f64) -> Option<f64> {
        let el = &self.vehicle.spec.electrical;
        let b = &self.battery;
        let bus_w = c.bus_w + extra_bus_w;
        let bus_v = el.bus_voltage_v(c.need_v, ocv_v);
        let mut terminal_w = bus_w + el.boost_loss_w(bus_w / ocv_v, ocv_v, bus_v) + el.aux_load_w;
        let (dis, chg) = b.limits_at_ocv_w(soc, ocv_v);
        if terminal_w > dis {
            return None;
        }
        if terminal_w < -chg {
            if !c.brakes_take_excess {
                return None;
            }
            terminal_w = -chg;
        }
        let disc = ocv_v * ocv_v - 4.0 * b.r_ohm * terminal_w;
        if disc < 0.0 {
            return None;
        }
        let current = (ocv_v - disc.sqrt()) / (2.0 * b.r_ohm);
        let stored = if current < 0.0 { b.charge_efficiency * current } else { current };
        Some(soc - stored * dt_s / b.capacity_as)
    }
}

/// The choices that are never worth it left out: one is dominated by
/// another with no more fuel and no more terminal power at `ocv_ref_v`
/// (the SOC change is monotone in the terminal power). Within the window
/// the open-circuit voltage moves the converter's loss by a few watts at
/// most, which this neglects.
fn pareto(m: &Model, mut cs: Vec<Choice>, ocv_ref_v: f64) -> Vec<Choice> {
    let el = &m.vehicle.spec.electrical;
    let terminal = |c: &Choice| {
        let bus_v = el.bus_voltage_v(c.need_v, ocv_ref_v);
        c.bus_w + el.boost_loss_w(c.bus_w / ocv_ref_v, ocv_ref_v, bus_v)
    };
    let mut keyed: Vec<(f64, Choice)> = cs.drain(..).map(|c| (terminal(&c), c)).collect();
    keyed.sort_by(|a, b| a.1.fuel_g.total_cmp(&b.1.fuel_g).then(a.0.total_cmp(&b.0)));
    // the least terminal power among those kept so far (by fuel), with and without the brakes' excess
    let (mut min_any, mut min_strict) = (f64::INFINITY, f64::INFINITY);
    let mut kept = Vec::new();
    for (t, c) in keyed {
        let dominated = min_any <= t || (!c.brakes_take_excess && min_strict <= t);
        if dominated {
            continue;
        }
        if c.brakes_take_excess {
            min_any = min_any.min(t);
        } else {
            min_strict = min_strict.min(t);
        }
        kept.push(c);
    }
    kept
}
