//! A permanent-magnet synchronous machine with its inverter's dq current loop.
//!
//! The electrical dynamics (the report's Eq. 23-25, with the standard signs of
//! the cross-coupling terms: the printed Eq. 23 has `+L_d ω i_q` where the
//! physics has `-L_q ω i_q`) in the rotor frame:
//!
//! ```text
//! v_d = R i_d + L_d di_d/dt - ω_e L_q i_q
//! v_q = R i_q + L_q di_q/dt + ω_e (L_d i_d + ψ)
//! T   = 3/2 p (ψ i_q + (L_d - L_q) i_d i_q)
//! ```
//!
//! At 13,500 rpm and 4 pole pairs the electrical frequency is 900 Hz, beyond
//! what a 1 kHz loop can regulate, and forward Euler on these equations is
//! unstable at 1 ms. So, as in a real traction inverter, the fast current
//! loop lives here: a PI per axis (pole-zero cancelling gains `K_p = L ω_c`,
//! `K_i = R ω_c`) with decoupling feed-forward and a voltage limit of
//! `V_dc / √3` (space-vector modulation), run at [`SUBSTEPS`] × 1 kHz. The
//! electrical equations are integrated by backward Euler in each sub-step
//! (a 2×2 linear solve), which is stable at any speed.
//!
//! The MG controllers at 1 kHz send the d/q current references; the sensor
//! frame gets the sampled phase currents (through the inverse of Eq. 26) and
//! the electrical angle.

use blocks::transforms::{Dq0, dq0_to_abc};
use vehicle::{Motor, RPM_TO_RADPS};

/// Current-loop sub-steps per 1 ms tick (10 kHz, a typical PWM frequency).
pub const SUBSTEPS: usize = 10;

#[derive(Debug, Clone)]
pub struct MotorParams {
    pub pole_pairs: f64,
    pub r_ohm: f64,
    pub ld_h: f64,
    pub lq_h: f64,
    pub psi_wb: f64,
    pub max_current_a: f64,
    pub max_speed_radps: f64,
    pub iron_loss_w_per_radps2: f64,
    pub inverter_r_ohm: f64,
    pub inverter_sw_w_per_a: f64,
    kp_d: f64,
    kp_q: f64,
    ki: f64,
}

impl MotorParams {
    pub fn from_spec(m: &Motor) -> MotorParams {
        let wc = 2.0 * std::f64::consts::PI * m.current_loop_bandwidth_hz;
        MotorParams {
            pole_pairs: m.pole_pairs_count as f64,
            r_ohm: m.stator_resistance_ohm,
            ld_h: m.d_inductance_h,
            lq_h: m.q_inductance_h,
            psi_wb: m.pm_flux_linkage_wb,
            max_current_a: m.max_current_a,
            max_speed_radps: m.max_speed_rpm * RPM_TO_RADPS,
            iron_loss_w_per_radps2: m.iron_loss_w_per_radps2,
            inverter_r_ohm: m.inverter_resistance_ohm,
            inverter_sw_w_per_a: m.inverter_switching_loss_w_per_a,
            kp_d: m.d_inductance_h * wc,
            kp_q: m.q_inductance_h * wc,
            ki: m.stator_resistance_ohm * wc,
        }
    }

    /// Electromagnetic torque of Eq. 25.
    #[inline]
    pub fn torque_nm(&self, id: f64, iq: f64) -> f64 {
        1.5 * self.pole_pairs * (self.psi_wb * iq + (self.ld_h - self.lq_h) * id * iq)
    }

    /// Stored magnetic energy of the d/q inductances.
    #[inline]
    pub fn magnetic_energy_j(&self, id: f64, iq: f64) -> f64 {
        0.75 * (self.ld_h * id * id + self.lq_h * iq * iq)
    }
}

/// Electrical state of the machine and its current loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotorState {
    pub id_a: f64,
    pub iq_a: f64,
    /// Integrators of the current PIs (V).
    pub vd_int_v: f64,
    pub vq_int_v: f64,
    /// Mechanical rotor angle, wrapped to [0, 2π).
    pub rotor_angle_rad: f64,
}

/// What one tick of the machine produced.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotorTick {
    /// Mean electromagnetic torque over the tick.
    pub em_torque_nm: f64,
    /// Shaft torque: electromagnetic torque minus the iron-loss drag.
    pub shaft_torque_nm: f64,
    /// Mean DC power the inverter drew (negative: generating).
    pub dc_power_w: f64,
    pub copper_loss_j: f64,
    pub inverter_loss_j: f64,
    /// Electrical energy converted at the air gap, T * ω over the sub-steps.
    pub airgap_work_j: f64,
    /// The voltage limit was reached in the last sub-step.
    pub voltage_limited: bool,
}

impl MotorParams {
    /// Runs the current loop for one tick at constant rotor speed.
    pub fn tick(
        &self,
        s: &mut MotorState,
        id_ref_a: f64,
        iq_ref_a: f64,
        speed_radps: f64,
        dc_bus_v: f64,
        dt_s: f64,
    ) -> MotorTick {
        let h = dt_s / SUBSTEPS as f64;
        let we = self.pole_pairs * speed_radps;
        let v_max = (dc_bus_v.max(0.0)) / 3f64.sqrt();
        // the inverter protects itself: references beyond its current limit are scaled back
        let (mut id_ref, mut iq_ref) = (id_ref_a, iq_ref_a);
        let mag = (id_ref * id_ref + iq_ref * iq_ref).sqrt();
        if mag > self.max_current_a {
            let k = self.max_current_a / mag;
            id_ref *= k;
            iq_ref *= k;
        }
        // backward Euler matrix, constant over the tick: [a b; c d] [id'; iq'] = rhs
        let a = self.ld_h / h + self.r_ohm;
        let b = -we * self.lq_h;
        let c = we * self.ld_h;
        let d = self.lq_h / h + self.r_ohm;
        let inv_det = 1.0 / (a * d - b * c);
        let mut torque_sum = 0.0;
        let mut p_dc_sum = 0.0;
        let mut copper = 0.0;
        let mut inverter = 0.0;
        let mut airgap = 0.0;
        let mut limited = false;
        for _ in 0..SUBSTEPS {
            let (id, iq) = (s.id_a, s.iq_a);
            let ed = id_ref - id;
            let eq = iq_ref - iq;
            let ff_d = self.r_ohm * id - we * self.lq_h * iq;
            let ff_q = self.r_ohm * iq + we * (self.ld_h * id + self.psi_wb);
            let xd = s.vd_int_v + self.ki * ed * h;
            let xq = s.vq_int_v + self.ki * eq * h;
            let mut vd = self.kp_d * ed + xd + ff_d;
            let mut vq = self.kp_q * eq + xq + ff_q;
            let vmag = (vd * vd + vq * vq).sqrt();
            if vmag > v_max {
                let k = if vmag > 0.0 { v_max / vmag } else { 0.0 };
                vd *= k;
                vq *= k;
                limited = true;
            } else {
                // integrate only while the modulator is linear (anti-windup)
                s.vd_int_v = xd;
                s.vq_int_v = xq;
                limited = false;
            }
            let rhs_d = self.ld_h / h * id + vd;
            let rhs_q = self.lq_h / h * iq + vq - we * self.psi_wb;
            let id_new = (d * rhs_d - b * rhs_q) * inv_det;
            let iq_new = (a * rhs_q - c * rhs_d) * inv_det;
            s.id_a = id_new;
            s.iq_a = iq_new;
            let t = self.torque_nm(id_new, iq_new);
            let i2 = id_new * id_new + iq_new * iq_new;
            let p_el = 1.5 * (vd * id_new + vq * iq_new);
            let p_inv = 1.5 * self.inverter_r_ohm * i2 + self.inverter_sw_w_per_a * i2.sqrt();
            torque_sum += t;
            p_dc_sum += p_el + p_inv;
            copper += 1.5 * self.r_ohm * i2 * h;
            inverter += p_inv * h;
            airgap += t * speed_radps * h;
        }
        let em = torque_sum / SUBSTEPS as f64;
        MotorTick {
            em_torque_nm: em,
            shaft_torque_nm: em - self.iron_loss_w_per_radps2 * speed_radps,
            dc_power_w: p_dc_sum / SUBSTEPS as f64,
            copper_loss_j: copper,
            inverter_loss_j: inverter,
            airgap_work_j: airgap,
            voltage_limited: limited,
        }
    }

    /// Advances the rotor angle by `mid_speed_radps * dt_s` and returns the
    /// sampled phase currents and the electrical angle.
    pub fn sample(&self, s: &mut MotorState, mid_speed_radps: f64, dt_s: f64) -> ([f64; 3], f64) {
        let tau = std::f64::consts::TAU;
        s.rotor_angle_rad = (s.rotor_angle_rad + mid_speed_radps * dt_s).rem_euclid(tau);
        let theta_e = (s.rotor_angle_rad * self.pole_pairs).rem_euclid(tau);
        let (a, b, c) = dq0_to_abc(
            Dq0 {
                d: s.id_a,
                q: s.iq_a,
                zero: 0.0,
            },
            theta_e,
        );
        ([a, b, c], theta_e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use vehicle::Vehicle;

    fn mg2() -> MotorParams {
        let v = Vehicle::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml"),
        )
        .unwrap();
        MotorParams::from_spec(&v.spec.mg2)
    }

    #[test]
    fn current_loop_tracks_references_within_a_few_ms() {
        let m = mg2();
        let mut s = MotorState::default();
        for speed in [0.0, 300.0, 500.0] {
            s = MotorState::default();
            for _ in 0..5 {
                m.tick(&mut s, -50.0, 200.0, speed, 650.0, 0.001);
            }
            assert!(
                (s.iq_a - 200.0).abs() < 2.0,
                "iq {} at {speed} rad/s",
                s.iq_a
            );
            assert!(
                (s.id_a + 50.0).abs() < 2.0,
                "id {} at {speed} rad/s",
                s.id_a
            );
        }
        let _ = s;
    }

    #[test]
    fn torque_follows_eq25() {
        let m = mg2();
        let mut s = MotorState::default();
        let mut t = MotorTick::default();
        for _ in 0..10 {
            t = m.tick(&mut s, 0.0, 345.0, 100.0, 650.0, 0.001);
        }
        assert!((t.em_torque_nm - 207.0).abs() < 1.0, "{}", t.em_torque_nm);
    }

    #[test]
    fn electrical_power_balances_losses_and_airgap_work() {
        // p_el = copper + T*w + dE_mag/dt (+ backward-Euler dissipation, small)
        let m = mg2();
        let mut s = MotorState::default();
        let e0 = m.magnetic_energy_j(s.id_a, s.iq_a);
        let mut dc = 0.0;
        let mut loss = 0.0;
        let mut airgap = 0.0;
        for k in 0..200 {
            // references ramp, as a 1 kHz controller's do
            let iq = if k < 100 {
                1.5 * k as f64
            } else {
                150.0 - 2.3 * (k - 100) as f64
            };
            let t = m.tick(&mut s, -20.0, iq, 600.0, 650.0, 0.001);
            dc += t.dc_power_w * 0.001;
            loss += t.copper_loss_j + t.inverter_loss_j;
            airgap += t.airgap_work_j;
        }
        let e1 = m.magnetic_energy_j(s.id_a, s.iq_a);
        let err = dc - loss - airgap - (e1 - e0);
        assert!(
            err.abs() < 1e-3 * dc.abs().max(1.0),
            "imbalance {err} J of {dc} J"
        );
    }

    #[test]
    fn voltage_limit_is_flagged_at_high_speed_on_a_low_bus() {
        let m = mg2();
        let mut s = MotorState::default();
        let mut t = MotorTick::default();
        for _ in 0..10 {
            t = m.tick(&mut s, 0.0, 300.0, 1400.0, 200.0, 0.001);
        }
        assert!(t.voltage_limited);
        assert!(s.iq_a.is_finite() && s.id_a.is_finite());
    }

    #[test]
    fn sampled_phase_currents_give_back_dq() {
        let m = mg2();
        let mut s = MotorState {
            id_a: -30.0,
            iq_a: 120.0,
            ..Default::default()
        };
        let (abc, th) = m.sample(&mut s, 500.0, 0.001);
        let dq = blocks::transforms::abc_to_dq0(abc[0], abc[1], abc[2], th);
        assert!((dq.d + 30.0).abs() < 1e-9 && (dq.q - 120.0).abs() < 1e-9);
        assert!((0.0..std::f64::consts::TAU).contains(&th));
    }
}
