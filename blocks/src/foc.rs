//! Field-oriented control references for a permanent-magnet synchronous
//! machine: torque to d/q current references within the current limit and
//! the inverter's voltage limit (field weakening), and torque from measured
//! d/q currents (Eq. 25).

/// The machine as its controller knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FocParams {
    pub pole_pairs: f64,
    pub psi_wb: f64,
    pub ld_h: f64,
    pub lq_h: f64,
    pub r_ohm: f64,
    /// Peak phase current amplitude.
    pub max_current_a: f64,
    /// Fraction of the `V_dc / √3` voltage limit the references may use,
    /// leaving headroom for the current loop.
    pub voltage_margin_frac: f64,
}

/// d/q current references for a torque.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CurrentRefs {
    pub id_a: f64,
    pub iq_a: f64,
    /// The torque these currents give (Eq. 25); below the request when limited.
    pub torque_nm: f64,
    /// The current or voltage limit cut the request.
    pub limited: bool,
}

impl FocParams {
    /// Eq. 25.
    #[inline]
    pub fn torque_nm(&self, id: f64, iq: f64) -> f64 {
        1.5 * self.pole_pairs * (self.psi_wb * iq + (self.ld_h - self.lq_h) * id * iq)
    }

    /// Currents for `torque_nm` at `speed_radps` (mechanical) on a DC bus of
    /// `dc_bus_v`. Below base speed `id = 0`; above it, the d current weakens
    /// the field just enough to keep the voltage inside the limit.
    pub fn current_refs(&self, torque_nm: f64, speed_radps: f64, dc_bus_v: f64) -> CurrentRefs {
        let t = if torque_nm.is_finite() { torque_nm } else { 0.0 };
        let we = (self.pole_pairs * speed_radps).abs();
        let imax = self.max_current_a;
        let v_max = self.voltage_margin_frac * dc_bus_v.max(0.0) / 3f64.sqrt();
        // fast path: q current alone, inside the current limit and the voltage ellipse
        let k0 = 1.5 * self.pole_pairs * self.psi_wb;
        let iq0 = t / k0;
        if iq0.abs() <= imax {
            let lq_iq = self.lq_h * iq0;
            if we * we * (lq_iq * lq_iq + self.psi_wb * self.psi_wb) <= v_max * v_max {
                return CurrentRefs { id_a: 0.0, iq_a: iq0, torque_nm: t, limited: false };
            }
        }
        let mut limited = false;
        let mut id: f64 = 0.0;
        let mut iq = 0.0;
        for _ in 0..3 {
            let k = 1.5 * self.pole_pairs * (self.psi_wb + (self.ld_h - self.lq_h) * id);
            iq = if k > 0.0 { t / k } else { 0.0 };
            // current limit, keeping the d current
            let iq_cap = (imax * imax - id * id).max(0.0).sqrt();
            if iq.abs() > iq_cap {
                iq = iq_cap * iq.signum();
                limited = true;
            }
            if we < 1e-3 {
                break;
            }
            // voltage ellipse (resistive drop neglected, covered by the margin)
            let flux_max = v_max / we;
            let lq_iq = self.lq_h * iq;
            let room = flux_max * flux_max - lq_iq * lq_iq;
            if room <= 0.0 {
                // not even full field weakening leaves room for this q current
                id = -(self.psi_wb / self.ld_h).min(imax);
                let cap = (flux_max / self.lq_h).min((imax * imax - id * id).max(0.0).sqrt());
                iq = iq.signum() * cap.min(iq.abs());
                limited = true;
                break;
            }
            let id_v = (room.sqrt() - self.psi_wb) / self.ld_h;
            id = id_v.min(0.0).max(-imax);
        }
        let torque = self.torque_nm(id, iq);
        if (torque - t).abs() > 1e-6 * (1.0 + t.abs()) {
            limited = true;
        }
        CurrentRefs { id_a: id, iq_a: iq, torque_nm: torque, limited }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mg2() -> FocParams {
        FocParams {
            pole_pairs: 4.0,
            psi_wb: 0.1,
            ld_h: 0.0003,
            lq_h: 0.0006,
            r_ohm: 0.02,
            max_current_a: 400.0,
            voltage_margin_frac: 0.92,
        }
    }

    #[test]
    fn below_base_speed_q_current_only() {
        let r = mg2().current_refs(207.0, 100.0, 650.0);
        assert_eq!(r.id_a, 0.0);
        assert!((r.iq_a - 345.0).abs() < 0.1);
        assert!((r.torque_nm - 207.0).abs() < 1e-6 && !r.limited);
        let r = mg2().current_refs(-100.0, -100.0, 650.0);
        assert!(r.iq_a < 0.0 && (r.torque_nm + 100.0).abs() < 1e-6);
    }

    #[test]
    fn above_base_speed_weakens_the_field_and_stays_in_the_ellipse() {
        let p = mg2();
        for speed in [900.0, 1100.0, 1400.0] {
            for t in [20.0, 40.0] {
                let r = p.current_refs(t, speed, 650.0);
                assert!(r.id_a < 0.0, "field weakening at {speed}");
                let we = 4.0 * speed;
                let vd = we * p.lq_h * r.iq_a;
                let vq = we * (p.psi_wb + p.ld_h * r.id_a);
                let v_max = 0.92 * 650.0 / 3f64.sqrt();
                assert!((vd * vd + vq * vq).sqrt() <= v_max * (1.0 + 1e-6), "voltage at {speed} rad/s, {t} Nm");
                assert!((r.id_a * r.id_a + r.iq_a * r.iq_a).sqrt() <= p.max_current_a * (1.0 + 1e-9));
            }
        }
    }

    #[test]
    fn current_limit_caps_torque() {
        let r = mg2().current_refs(500.0, 50.0, 650.0);
        assert!(r.limited);
        assert!((r.iq_a - 400.0).abs() < 1e-9);
        assert!(r.torque_nm < 500.0);
    }

    #[test]
    fn nan_torque_gives_zero_current() {
        let r = mg2().current_refs(f64::NAN, 50.0, 650.0);
        assert_eq!((r.id_a, r.iq_a), (0.0, 0.0));
    }
}

/// Limits of a traction machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    pub max_torque_nm: f64,
    pub max_power_w: f64,
    pub max_speed_radps: f64,
    /// Above this fraction of the maximum speed, torque that would accelerate
    /// the machine further is derated linearly to zero at the maximum.
    pub speed_derate_start_frac: f64,
    /// How fast the commanded torque may change (N*m/s): traction inverters
    /// ramp torque, and the HVC, one tick behind, can then balance the
    /// machines' power against the battery's limits.
    pub slew_nm_per_s: f64,
}

impl TorqueLimits {
    /// The torque magnitude available at a speed, and whether it is derated
    /// below the plain torque/power curve. `torque_sign` is the sign of the
    /// torque asked for (derating only cuts torque that drives the speed up).
    pub fn limit_nm(&self, speed_radps: f64, torque_sign: f64) -> (f64, bool) {
        let w = speed_radps.abs();
        let mut t = self.max_torque_nm;
        if w * t > self.max_power_w {
            t = self.max_power_w / w;
        }
        let start = self.speed_derate_start_frac * self.max_speed_radps;
        let accelerating = torque_sign * speed_radps > 0.0;
        if accelerating && w > start {
            let k = ((self.max_speed_radps - w) / (self.max_speed_radps - start)).clamp(0.0, 1.0);
            return (t * k, true);
        }
        (t, false)
    }
}

/// What a torque controller produced for one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TorqueOutput {
    pub id_ref_a: f64,
    pub iq_ref_a: f64,
    /// The torque commanded after limits.
    pub torque_cmd_nm: f64,
    /// d/q currents from the sampled phase currents (Eq. 26).
    pub id_meas_a: f64,
    pub iq_meas_a: f64,
    /// Torque from the measured currents (Eq. 25).
    pub torque_est_nm: f64,
    pub torque_limit_nm: f64,
    /// A limit (torque, power, speed derating, current or voltage) cut the request.
    pub derated: bool,
}

/// Sampled machine signals, as the sensor frame carries them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MachineSample {
    pub speed_radps: f64,
    pub phase_currents_a: [f64; 3],
    pub electrical_angle_rad: f64,
    pub dc_bus_v: f64,
    /// The inverter reported its voltage limit.
    pub voltage_limited: bool,
}

/// Torque control of a PMSM at 1 kHz: limits, torque to d/q current
/// references, and a slow integral torque trim closed on the torque estimated
/// from the sampled phase currents (Clarke/Park, Eq. 26), which removes any
/// steady error of the inverter's current loop. The trim is bounded and holds
/// while a limit is active (anti-windup).
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueController {
    pub foc: FocParams,
    pub limits: TorqueLimits,
    trim: crate::Pi,
    trim_limit_nm: f64,
    /// The torque commanded last tick: the sampled currents are its result.
    last_cmd_nm: f64,
    slew: crate::RateLimiter,
    last_limited: bool,
}

/// Integral gain of the torque trim unless a controller sets its own.
pub const DEFAULT_TRIM_GAIN_PER_S: f64 = 30.0;

impl TorqueController {
    pub fn new(foc: FocParams, limits: TorqueLimits) -> TorqueController {
        TorqueController::with_trim_gain(foc, limits, DEFAULT_TRIM_GAIN_PER_S)
    }

    pub fn with_trim_gain(foc: FocParams, limits: TorqueLimits, trim_gain_per_s: f64) -> TorqueController {
        TorqueController {
            foc,
            limits,
            trim: crate::Pi::new(crate::PiGains { kp: 0.0, ki_per_s: trim_gain_per_s }),
            trim_limit_nm: 0.03 * limits.max_torque_nm,
            last_cmd_nm: 0.0,
            last_limited: true,
            slew: crate::RateLimiter::new(limits.slew_nm_per_s, limits.slew_nm_per_s, 0.0),
        }
    }

    /// The trim loop's integral gain from the next step on.
    pub fn set_trim_gain(&mut self, trim_gain_per_s: f64) {
        self.trim.set_gains(crate::PiGains { kp: 0.0, ki_per_s: trim_gain_per_s });
    }

    pub fn step(&mut self, torque_req_nm: f64, m: &MachineSample, dt_s: f64) -> TorqueOutput {
        let req = if torque_req_nm.is_finite() { torque_req_nm } else { 0.0 };
        let (lim, speed_derated) = self.limits.limit_nm(m.speed_radps, req.signum());
        let cmd = self.slew.step(req.clamp(-lim, lim), dt_s).clamp(-lim, lim);
        let [a, b, c] = m.phase_currents_a;
        let dq = crate::transforms::abc_to_dq0(a, b, c, m.electrical_angle_rad);
        let est = self.foc.torque_nm(dq.d, dq.q);
        // the sample shows what last tick's references produced: trim on that
        let limited_now = speed_derated || req.abs() > lim || m.voltage_limited;
        let trim = if self.last_limited || m.voltage_limited || self.last_cmd_nm == 0.0 {
            self.trim.integrator()
        } else {
            self.trim.step(self.last_cmd_nm - est, dt_s, -self.trim_limit_nm, self.trim_limit_nm)
        };
        let refs = self.foc.current_refs(if cmd == 0.0 { 0.0 } else { cmd + trim }, m.speed_radps, m.dc_bus_v);
        self.last_cmd_nm = cmd;
        self.last_limited = limited_now || refs.limited;
        TorqueOutput {
            id_ref_a: refs.id_a,
            iq_ref_a: refs.iq_a,
            torque_cmd_nm: cmd,
            id_meas_a: dq.d,
            iq_meas_a: dq.q,
            torque_est_nm: est,
            torque_limit_nm: lim,
            derated: limited_now || refs.limited,
        }
    }

    /// Resets the trim and the torque ramp.
    pub fn reset(&mut self) {
        self.trim.reset_to(0.0);
        self.slew.reset_to(0.0);
    }
}
