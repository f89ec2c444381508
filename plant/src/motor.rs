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
//! `K_i = R ω_c`, so each axis closes as a first-order lag of bandwidth
//! `ω_c`) with feed-forward of the cross-coupling and back-EMF terms and a
//! voltage limit of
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
    /// The vehicle file's loss map over (|torque|, |speed| rad/s): what the
    /// dq model does not dissipate itself (iron, inverter, stray).
    pub loss_map: Option<blocks::Table2d>,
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
            loss_map: m.loss_map(),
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

    /// The DC bus voltage the inverter needs at a speed with the machine's
    /// present currents (space-vector modulation: `V_dc >= sqrt(3) |v|`,
    /// `|v| ≈ |ω_e| |ψ_dq|`, the resistive drop neglected).
    pub fn voltage_need_v(&self, s: &MotorState, speed_radps: f64) -> f64 {
        let psi_d = self.psi_wb + self.ld_h * s.id_a;
        let psi_q = self.lq_h * s.iq_a;
        3f64.sqrt() * (self.pole_pairs * speed_radps).abs() * psi_d.hypot(psi_q)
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
    /// The loss map's loss at the tick's torque and speed, drawn from the bus.
    pub map_loss_j: f64,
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
        let map = self.prepare(id_ref_a, iq_ref_a, speed_radps, dc_bus_v, dt_s);
        let mut sub = Substeps::new(s);
        for _ in 0..SUBSTEPS {
            map.substep(&mut sub);
        }
        sub.finish(self, &map, s, speed_radps, dt_s)
    }

    /// The constants of one tick: the sub-step as a linear map of the state
    /// `(i_d, i_q, x_d, x_q)` while the modulator is linear.
    fn prepare(&self, id_ref_a: f64, iq_ref_a: f64, speed_radps: f64, dc_bus_v: f64, dt_s: f64) -> TickMap {
        let h = dt_s / SUBSTEPS as f64;
        let we = self.pole_pairs * speed_radps;
        let v_max = dc_bus_v.max(0.0) / 3f64.sqrt();
        // the inverter protects itself: references beyond its current limit are scaled back
        let (mut id_ref, mut iq_ref) = (id_ref_a, iq_ref_a);
        let mag2 = id_ref * id_ref + iq_ref * iq_ref;
        if mag2 > self.max_current_a * self.max_current_a {
            let k = self.max_current_a / mag2.sqrt();
            id_ref *= k;
            iq_ref *= k;
        }
        let ld_h = self.ld_h / h;
        let lq_h = self.lq_h / h;
        let we_ld = we * self.ld_h;
        let we_lq = we * self.lq_h;
        let we_psi = we * self.psi_wb;
        let ki_h = self.ki * h;
        // backward Euler: [a b; c d] [id'; iq'] = [rd; rq],
        // rd = Ld/h id + vd, rq = Lq/h iq + vq - ω ψ
        let a = ld_h + self.r_ohm;
        let b = -we_lq;
        let c = we_ld;
        let d = lq_h + self.r_ohm;
        let inv_det = 1.0 / (a * d - b * c);
        // PI (with the integrator's update folded in) plus decoupling:
        // vd = -kd id - ω Lq iq + xd + kd id*,  vq = ω Ld id - kq iq + xq + kq iq* + ω ψ
        let kd = self.kp_d + ki_h;
        let kq = self.kp_q + ki_h;
        let vd = [-kd, -we_lq, 1.0, 0.0, kd * id_ref];
        let vq = [we_ld, -kq, 0.0, 1.0, kq * iq_ref + we_psi];
        let vd3 = [vd[0], vd[1], vd[4]];
        let vq3 = [vq[0], vq[1], vq[4]];
        // rd, rq as maps of the state, then the solve
        let rd = [ld_h + vd[0], vd[1], 1.0, 0.0, vd[4]];
        let rq = [vq[0], lq_h + vq[1], 0.0, 1.0, vq[4] - we_psi];
        let mut id = [0.0; 5];
        let mut iq = [0.0; 5];
        for k in 0..5 {
            id[k] = (d * rd[k] - b * rq[k]) * inv_det;
            iq[k] = (a * rq[k] - c * rd[k]) * inv_det;
        }
        TickMap {
            vd: vd3,
            vq: vq3,
            id,
            iq,
            id_ref,
            iq_ref,
            ki_h,
            v_max,
            v_max2: v_max * v_max,
            ld_h,
            lq_h,
            we_psi,
            a,
            b,
            c,
            d,
            inv_det,
            reluctance_h: self.ld_h - self.lq_h,
            psi_wb: self.psi_wb,
        }
    }

    /// Advances the rotor angle by `mid_speed_radps * dt_s` and returns the
    /// sampled phase currents and the electrical angle.
    pub fn sample(&self, s: &mut MotorState, mid_speed_radps: f64, dt_s: f64) -> ([f64; 3], f64) {
        s.rotor_angle_rad = wrap_angle(s.rotor_angle_rad + mid_speed_radps * dt_s);
        let theta_e = wrap_angle(s.rotor_angle_rad * self.pole_pairs);
        let (a, b, c) = dq0_to_abc(Dq0 { d: s.id_a, q: s.iq_a, zero: 0.0 }, theta_e);
        ([a, b, c], theta_e)
    }
}

/// Wraps an angle to [0, 2π). Angles here move by a fraction of a turn per
/// tick, so a subtraction is the common case; `rem_euclid` handles the rest.
#[inline]
fn wrap_angle(x: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    if (0.0..tau).contains(&x) {
        x
    } else if (tau..2.0 * tau).contains(&x) {
        x - tau
    } else if (-tau..0.0).contains(&x) {
        x + tau
    } else {
        x.rem_euclid(tau)
    }
}

/// One tick's sub-step, precomputed by [`MotorParams::prepare`].
#[derive(Debug, Clone, Copy)]
struct TickMap {
    /// `v_d = c_id i_d + c_iq i_q + x_d + const` as `[c_id, c_iq, const]`
    /// (and `v_q` with `x_q`).
    vd: [f64; 3],
    vq: [f64; 3],
    /// Rows `[c_id, c_iq, c_xd, c_xq, const]` of the next currents.
    id: [f64; 5],
    iq: [f64; 5],
    id_ref: f64,
    iq_ref: f64,
    ki_h: f64,
    v_max: f64,
    v_max2: f64,
    ld_h: f64,
    lq_h: f64,
    we_psi: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    inv_det: f64,
    reluctance_h: f64,
    psi_wb: f64,
}

#[inline(always)]
fn row(r: &[f64; 5], id: f64, iq: f64, xd: f64, xq: f64) -> f64 {
    (r[0] * id + r[1] * iq) + (r[2] * xd + r[3] * xq + r[4])
}

/// State and sums carried through the sub-steps of a tick.
#[derive(Debug, Clone, Copy)]
struct Substeps {
    id: f64,
    iq: f64,
    xd: f64,
    xq: f64,
    p_el: f64,
    i2: f64,
    t_sum: f64,
    limited: bool,
}

impl Substeps {
    /// The sub-steps from the state at the start of a tick, in which a
    /// subnormal current or integrator (below 2.2e-308 in magnitude, what a
    /// machine at rest decays to) is 0: arithmetic on subnormals takes the
    /// CPU's slow path, about a hundred times slower, and a machine at rest
    /// lingers there for thousands of ticks (it made the whole UDDS 1.7
    /// times slower; the record differs only in samples below 1e-304).
    fn new(s: &MotorState) -> Substeps {
        let flush = |x: f64| if x.is_subnormal() { 0.0 } else { x };
        Substeps {
            id: flush(s.id_a),
            iq: flush(s.iq_a),
            xd: flush(s.vd_int_v),
            xq: flush(s.vq_int_v),
            p_el: 0.0,
            i2: 0.0,
            t_sum: 0.0,
            limited: false,
        }
    }

    fn finish(self, p: &MotorParams, _m: &TickMap, s: &mut MotorState, speed_radps: f64, dt_s: f64) -> MotorTick {
        s.id_a = self.id;
        s.iq_a = self.iq;
        s.vd_int_v = self.xd;
        s.vq_int_v = self.xq;
        let n = SUBSTEPS as f64;
        let h = dt_s / n;
        let em = 1.5 * p.pole_pairs * self.t_sum / n;
        let copper = 1.5 * p.r_ohm * self.i2 * h;
        // switching loss grows with the current's magnitude, taken as its
        // RMS over the tick (the current barely changes within one)
        let i_mag = (self.i2 / n).sqrt();
        let inverter = 1.5 * p.inverter_r_ohm * self.i2 * h + p.inverter_sw_w_per_a * i_mag * dt_s;
        let map_w = p.loss_map.as_ref().map_or(0.0, |m| m.eval(em.abs(), speed_radps.abs()));
        MotorTick {
            em_torque_nm: em,
            shaft_torque_nm: em - p.iron_loss_w_per_radps2 * speed_radps,
            dc_power_w: 1.5 * self.p_el / n + inverter / dt_s + map_w,
            copper_loss_j: copper,
            inverter_loss_j: inverter,
            map_loss_j: map_w * dt_s,
            airgap_work_j: em * speed_radps * dt_s,
            voltage_limited: self.limited,
        }
    }
}

impl TickMap {
    /// One sub-step: the PI with anti-windup, the voltage limit, backward
    /// Euler on Eq. 23-24, and the sums for power and losses.
    #[inline(always)]
    fn substep(&self, s: &mut Substeps) {
        let (id, iq, xd, xq) = (s.id, s.iq, s.xd, s.xq);
        let mut vd = (self.vd[0] * id + self.vd[1] * iq) + (xd + self.vd[2]);
        let mut vq = (self.vq[0] * id + self.vq[1] * iq) + (xq + self.vq[2]);
        let m2 = vd * vd + vq * vq;
        s.limited = m2 > self.v_max2;
        let (id1, iq1) = if s.limited {
            // the modulator saturates: scale the voltage, hold the integrators
            let k = self.v_max / m2.sqrt();
            vd *= k;
            vq *= k;
            let rd = self.ld_h * id + vd;
            let rq = self.lq_h * iq + vq - self.we_psi;
            ((self.d * rd - self.b * rq) * self.inv_det, (self.a * rq - self.c * rd) * self.inv_det)
        } else {
            s.xd = xd + self.ki_h * (self.id_ref - id);
            s.xq = xq + self.ki_h * (self.iq_ref - iq);
            (row(&self.id, id, iq, xd, xq), row(&self.iq, id, iq, xd, xq))
        };
        s.id = id1;
        s.iq = iq1;
        s.p_el += vd * id1 + vq * iq1;
        s.i2 += id1 * id1 + iq1 * iq1;
        s.t_sum += iq1 * (self.psi_wb + self.reluctance_h * id1);
    }
}

/// Both machines of a tick, sub-stepped in one loop: the two are independent,
/// so their dependency chains overlap on the CPU.
#[allow(clippy::too_many_arguments)]
pub fn tick_pair(
    p1: &MotorParams,
    s1: &mut MotorState,
    refs1: (f64, f64),
    speed1_radps: f64,
    p2: &MotorParams,
    s2: &mut MotorState,
    refs2: (f64, f64),
    speed2_radps: f64,
    dc_bus_v: f64,
    dt_s: f64,
) -> (MotorTick, MotorTick) {
    let m1 = p1.prepare(refs1.0, refs1.1, speed1_radps, dc_bus_v, dt_s);
    let m2 = p2.prepare(refs2.0, refs2.1, speed2_radps, dc_bus_v, dt_s);
    let mut a = Substeps::new(s1);
    let mut b = Substeps::new(s2);
    for _ in 0..SUBSTEPS {
        m1.substep(&mut a);
        m2.substep(&mut b);
    }
    (a.finish(p1, &m1, s1, speed1_radps, dt_s), b.finish(p2, &m2, s2, speed2_radps, dt_s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use vehicle::{RPM_TO_RADPS, Vehicle};

    fn mg2() -> MotorParams {
        let v = Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap();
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
            assert!((s.iq_a - 200.0).abs() < 2.0, "iq {} at {speed} rad/s", s.iq_a);
            assert!((s.id_a + 50.0).abs() < 2.0, "id {} at {speed} rad/s", s.id_a);
        }
        let _ = s;
    }

    #[test]
    fn a_machine_at_rest_reaches_zero_current_not_subnormals() {
        let m = mg2();
        let mut s = MotorState { id_a: -3.0, iq_a: 5.0, ..MotorState::default() };
        let mut subnormal_ticks = 0;
        for _ in 0..20_000 {
            m.tick(&mut s, 0.0, 0.0, 0.0, 650.0, 0.001);
            let state = [s.id_a, s.iq_a, s.vd_int_v, s.vq_int_v];
            subnormal_ticks += usize::from(state.iter().any(|x| x.is_subnormal()));
        }
        // at most the tick on which each one passes through (then it is 0)
        assert!(subnormal_ticks <= 4, "{subnormal_ticks} ticks with a subnormal state");
        assert!([s.id_a, s.iq_a, s.vd_int_v, s.vq_int_v].iter().all(|x| x.abs() < 1e-250), "{s:?}");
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
            let iq = if k < 100 { 1.5 * k as f64 } else { 150.0 - 2.3 * (k - 100) as f64 };
            let t = m.tick(&mut s, -20.0, iq, 600.0, 650.0, 0.001);
            dc += t.dc_power_w * 0.001;
            loss += t.copper_loss_j + t.inverter_loss_j + t.map_loss_j;
            airgap += t.airgap_work_j;
        }
        let e1 = m.magnetic_energy_j(s.id_a, s.iq_a);
        let err = dc - loss - airgap - (e1 - e0);
        assert!(err.abs() < 1e-3 * dc.abs().max(1.0), "imbalance {err} J of {dc} J");
    }

    #[test]
    fn the_loss_map_adds_its_loss_at_the_operating_point_either_way() {
        let m = mg2();
        let map = m.loss_map.clone().expect("the Prius's MG2 has a loss map");
        let w = 3000.0 * RPM_TO_RADPS;
        for iq in [500.0 / 6.0, -500.0 / 6.0] {
            // 50 N*m motoring, then generating, at 3000 rpm, in steady state
            let mut s = MotorState::default();
            let mut t = MotorTick::default();
            for _ in 0..20 {
                t = m.tick(&mut s, 0.0, iq, w, 650.0, 0.001);
            }
            let want = map.eval(t.em_torque_nm.abs(), w);
            assert!((t.map_loss_j / 0.001 - want).abs() < 1e-9, "{} vs {want}", t.map_loss_j / 0.001);
            // the file's point: 821.1 W at 50 N*m and 3000 rpm
            assert!((want - 821.1).abs() < 5.0, "{want} W");
            let mech = t.em_torque_nm * w;
            let eta = if mech > 0.0 { mech / t.dc_power_w } else { t.dc_power_w / mech };
            assert!((0.88..0.95).contains(&eta), "efficiency {eta} at {} N*m", t.em_torque_nm);
        }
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
    fn pair_equals_two_singles() {
        let m = mg2();
        let (mut a, mut b) = (MotorState::default(), MotorState::default());
        let (mut c, mut d) = (MotorState::default(), MotorState::default());
        for k in 0..50 {
            let w = 10.0 * k as f64;
            let (t1, t2) = tick_pair(&m, &mut a, (-10.0, 100.0), w, &m, &mut b, (0.0, -50.0), -w, 650.0, 0.001);
            assert_eq!(t1, m.tick(&mut c, -10.0, 100.0, w, 650.0, 0.001));
            assert_eq!(t2, m.tick(&mut d, 0.0, -50.0, -w, 650.0, 0.001));
        }
        assert_eq!(a, c);
        assert_eq!(b, d);
    }

    #[test]
    fn sampled_phase_currents_give_back_dq() {
        let m = mg2();
        let mut s = MotorState { id_a: -30.0, iq_a: 120.0, ..Default::default() };
        let (abc, th) = m.sample(&mut s, 500.0, 0.001);
        let dq = blocks::transforms::abc_to_dq0(abc[0], abc[1], abc[2], th);
        assert!((dq.d + 30.0).abs() < 1e-9 && (dq.q - 120.0).abs() < 1e-9);
        assert!((0.0..std::f64::consts::TAU).contains(&th));
    }
}
