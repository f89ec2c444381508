//! What the HVC is configured with for a run (the vehicle and what follows
//! from it), and the pure decisions made from it: the pedals' torque
//! request, brake blending, the EV torque split.

use blocks::foc::TorqueLimits;
use bus::{EngineMode, HvcCmd, Sensors, VehicleMode};
use vehicle::{PowerModel, Vehicle};

use crate::ecms::EcmsInputs;

/// What the HVC is configured with for a run: the vehicle and what follows
/// from it. Fixed once made.
pub(crate) struct HvcConfig {
    pub(crate) v: Vehicle,
    pub(crate) mg1_limits: TorqueLimits,
    pub(crate) mg2_limits: TorqueLimits,
    pub(crate) mg1_power: PowerModel,
    pub(crate) mg2_power: PowerModel,
    pub(crate) idle_radps: f64,
    pub(crate) max_engine_radps: f64,
    pub(crate) mg1_max_radps: f64,
    /// MG1's rotor and sun gear inertia (kg*m^2): of MG1's torque, what
    /// accelerates them does not reach the ring.
    pub(crate) mg1_inertia_kgm2: f64,
}

/// What the strategy is told of a tick, to price the engine.
pub(crate) struct EngineCase<'a> {
    pub(crate) s: &'a Sensors,
    pub(crate) torque_req: f64,
    pub(crate) speeds: (f64, f64),
    pub(crate) limits: (f64, f64),
}

impl HvcConfig {
    pub(crate) fn ecms_inputs(&self, in_hybrid: bool, x: &EngineCase<'_>) -> EcmsInputs {
        let (r, s) = (self.v.ratios, x.s);
        EcmsInputs {
            soc_frac: s.battery_soc_frac,
            wheel_torque_req_nm: x.torque_req,
            q_req_nm: if x.torque_req > 0.0 { x.torque_req / r.wheel_per_mg2_torque() } else { 0.0 },
            mg2_speed_radps: s.mg2_speed_radps,
            mg1_limit_nm: self.mg1_limits.limit_nm(s.mg1_speed_radps, -1.0).0,
            mg2_limit_nm: self.mg2_limits.limit_nm(s.mg2_speed_radps, -1.0).0,
            hybrid_possible: self.hybrid_possible(in_hybrid, s.vehicle_speed_mps),
            engine_speed_lo_radps: x.speeds.0,
            engine_speed_hi_radps: x.speeds.1,
            discharge_limit_w: x.limits.0,
            charge_limit_w: x.limits.1,
        }
    }

    /// The engine can drive at `speed_mps` (the statechart's hybrid speed,
    /// or its exit speed once in hybrid).
    pub(crate) fn hybrid_possible(&self, in_hybrid: bool, speed_mps: f64) -> bool {
        speed_mps > self.v.spec.control.hybrid_speed_mps(in_hybrid)
    }

    /// How much of regeneration's share of braking is taken at `speed` (it
    /// fades out towards standstill).
    pub(crate) fn regen_fade(&self, speed: f64) -> f64 {
        self.v.spec.control.regen_share(speed)
    }
}

/// What braking can regenerate this tick: the clutch, the machines'
/// torque limits, the wheel speed, the power the battery can absorb (its
/// charge limit plus MG1's draw), the fade near standstill.
pub(crate) struct Braking {
    pub(crate) clutch: bool,
    pub(crate) lim_m: f64,
    pub(crate) lim_g: f64,
    pub(crate) wheel_w: f64,
    pub(crate) absorb_w: f64,
    pub(crate) fade: f64,
}

impl HvcConfig {
    /// The wheel torque the pedals ask for (braking negative).
    pub(crate) fn torque_request_nm(&self, d: &bus::DriverCmd, speed: f64) -> f64 {
        let v = &self.v;
        let drive_max = v.max_drive_wheel_torque_nm(speed);
        let brake_max = v.spec.brakes.max_wheel_torque_nm;
        let accel = d.accel_pedal_frac.clamp(0.0, 1.0);
        let brake = d.brake_pedal_frac.clamp(0.0, 1.0);
        if brake > 0.0 { -brake * brake_max } else { accel * drive_max }
    }

    /// Brake blending: (the wheel torque the machines make, the friction
    /// brakes' torque, the regenerated torque); regeneration first, up to
    /// the machines' and the battery's capacity, friction for the rest.
    pub(crate) fn blend(&self, torque_req: f64, b: &Braking) -> (f64, f64, f64) {
        if torque_req < 0.0 {
            let r = self.v.ratios;
            let wpm2 = r.wheel_per_mg2_torque();
            let want = -torque_req;
            let machine_cap = if b.clutch {
                b.lim_m * wpm2.abs() + b.lim_g * r.wheel_per_mg1_torque_ev().abs()
            } else {
                b.lim_m * wpm2.abs()
            };
            // what the battery can absorb, at the wheels (losses help: the
            // machines' losses are paid from the braking power)
            let battery_cap = if b.wheel_w > 1e-3 { b.absorb_w.max(0.0) / b.wheel_w } else { f64::INFINITY };
            let regen = want.min(machine_cap).min(battery_cap).max(0.0) * b.fade;
            (-regen, want - regen, regen)
        } else {
            (torque_req, 0.0, 0.0)
        }
    }

    /// EV with the clutch engaged: MG2 and MG1 share the torque 1:1, within
    /// the battery's discharge limit.
    pub(crate) fn ev_torques(
        &self,
        out: &mut HvcCmd,
        q_req: f64,
        (w_m, w_g): (f64, f64),
        (lim_m, lim_g): (f64, f64),
        dis_lim: f64,
    ) {
        out.vehicle_mode_enum = VehicleMode::Ev as u32;
        out.engine_mode_enum = EngineMode::Off as u32;
        let (mut t_m, mut t_g) = split_ev(q_req, self.v.ratios.k2, lim_m, lim_g);
        // battery discharge limit
        let p_el = self.mg2_power.electric_w(t_m, w_m) + self.mg1_power.electric_w(t_g, w_g);
        if p_el > dis_lim && p_el > 0.0 {
            let k = (dis_lim / p_el).clamp(0.0, 1.0);
            t_m *= k;
            t_g *= k;
        }
        out.mg2_torque_req_nm = t_m;
        out.mg1_torque_req_nm = t_g;
    }
}

/// Splits a generalised force `q` on the MG2 coordinate between MG2 (`t_m`)
/// and MG1 (`k2 t_g`) 1:1, each within its limit, the other taking what one
/// cannot.
pub(crate) fn split_ev(q: f64, k2: f64, lim_m: f64, lim_g: f64) -> (f64, f64) {
    let half = 0.5 * q;
    let mut t_m = half.clamp(-lim_m, lim_m);
    let mut t_g = (half / k2).clamp(-lim_g, lim_g);
    let rest = q - t_m - k2 * t_g;
    if rest != 0.0 {
        t_m = (t_m + rest).clamp(-lim_m, lim_m);
        let rest = q - t_m - k2 * t_g;
        t_g = (t_g + rest / k2).clamp(-lim_g, lim_g);
    }
    (t_m, t_g)
}
