/* MG2's torque controller, ported from the Rust unit (mg2_ecu, on
 * blocks::foc::TorqueController) to C, computing in the same order with
 * the same constants: limits, torque ramp, Clarke/Park of the sampled phase
 * currents, the torque trim's PI, torque to d/q current references with
 * field weakening. Used by the C library unit (mg2_lib.c) and by the
 * C-source FMU (make_c_fmu.py) of the tests. Compile without FMA
 * contraction (-ffp-contract=off) to keep Rust's rounding. */
#ifndef MG2_CTL_H
#define MG2_CTL_H

#include <math.h>

/* std::f64::consts::PI */
#define MG2_PI 3.14159265358979323846

typedef struct {
    /* the machine, as the vehicle file gives it */
    double pole_pairs, psi_wb, ld_h, lq_h, max_current_a;
    double max_torque_nm, max_power_w, max_speed_radps;
    double trim_gain_per_s;
    /* state */
    double trim_integrator, last_cmd_nm, slew_value;
    int last_limited;
} mg2_ctl;

typedef struct {
    double id_ref_a, iq_ref_a, torque_cmd_nm, id_meas_a, iq_meas_a, torque_est_nm, torque_limit_nm;
    int derated;
} mg2_out;

static double mg2_clamp(double x, double lo, double hi) {
    if (x < lo) x = lo;
    if (x > hi) x = hi;
    return x;
}

/* Rust's f64::signum for a number that is not NaN */
static double mg2_signum(double x) { return copysign(1.0, x); }

static void mg2_init(mg2_ctl *c, double pole_pairs, double psi_wb, double ld_h, double lq_h, double max_current_a,
                     double max_torque_nm, double max_power_w, double max_speed_rpm, double trim_gain_per_s) {
    c->pole_pairs = pole_pairs;
    c->psi_wb = psi_wb;
    c->ld_h = ld_h;
    c->lq_h = lq_h;
    c->max_current_a = max_current_a;
    c->max_torque_nm = max_torque_nm;
    c->max_power_w = max_power_w;
    c->max_speed_radps = max_speed_rpm * (MG2_PI / 30.0);
    c->trim_gain_per_s = trim_gain_per_s;
    c->trim_integrator = 0.0;
    c->last_cmd_nm = 0.0;
    c->slew_value = 0.0;
    c->last_limited = 1;
}

static double mg2_torque_nm(const mg2_ctl *c, double id, double iq) {
    return 1.5 * c->pole_pairs * (c->psi_wb * iq + (c->ld_h - c->lq_h) * id * iq);
}

static void mg2_current_refs(const mg2_ctl *c, double torque_nm, double speed_radps, double dc_bus_v, double *id_out,
                             double *iq_out, int *limited_out) {
    double t = isfinite(torque_nm) ? torque_nm : 0.0;
    double we = fabs(c->pole_pairs * speed_radps);
    double imax = c->max_current_a;
    double v_max = 0.92 * fmax(dc_bus_v, 0.0) / sqrt(3.0);
    double k0 = 1.5 * c->pole_pairs * c->psi_wb;
    double iq0 = t / k0;
    if (fabs(iq0) <= imax) {
        double lq_iq = c->lq_h * iq0;
        if (we * we * (lq_iq * lq_iq + c->psi_wb * c->psi_wb) <= v_max * v_max) {
            *id_out = 0.0;
            *iq_out = iq0;
            *limited_out = 0;
            return;
        }
    }
    int limited = 0;
    double id = 0.0, iq = 0.0;
    for (int i = 0; i < 3; i++) {
        double k = 1.5 * c->pole_pairs * (c->psi_wb + (c->ld_h - c->lq_h) * id);
        iq = k > 0.0 ? t / k : 0.0;
        double iq_cap = sqrt(fmax(imax * imax - id * id, 0.0));
        if (fabs(iq) > iq_cap) {
            iq = iq_cap * mg2_signum(iq);
            limited = 1;
        }
        if (we < 1e-3) break;
        double flux_max = v_max / we;
        double lq_iq = c->lq_h * iq;
        double room = flux_max * flux_max - lq_iq * lq_iq;
        if (room <= 0.0) {
            id = -fmin(c->psi_wb / c->ld_h, imax);
            double cap = fmin(flux_max / c->lq_h, sqrt(fmax(imax * imax - id * id, 0.0)));
            iq = mg2_signum(iq) * fmin(cap, fabs(iq));
            limited = 1;
            break;
        }
        double id_v = (sqrt(room) - c->psi_wb) / c->ld_h;
        id = fmax(fmin(id_v, 0.0), -imax);
    }
    double torque = mg2_torque_nm(c, id, iq);
    if (fabs(torque - t) > 1e-6 * (1.0 + fabs(t))) limited = 1;
    *id_out = id;
    *iq_out = iq;
    *limited_out = limited;
}

/* the torque available at a speed; *derated when the speed derating cuts it */
static double mg2_limit_nm(const mg2_ctl *c, double speed_radps, double torque_sign, int *derated) {
    double w = fabs(speed_radps);
    double t = c->max_torque_nm;
    if (w * t > c->max_power_w) t = c->max_power_w / w;
    double start = 0.97 * c->max_speed_radps;
    int accelerating = torque_sign * speed_radps > 0.0;
    if (accelerating && w > start) {
        double k = mg2_clamp((c->max_speed_radps - w) / (c->max_speed_radps - start), 0.0, 1.0);
        *derated = 1;
        return t * k;
    }
    *derated = 0;
    return t;
}

/* the trim's PI (kp = 0) with anti-windup */
static double mg2_trim_step(mg2_ctl *c, double error, double dt_s, double lo, double hi) {
    if (!(lo <= hi)) {
        double x = lo;
        lo = hi;
        hi = x;
    }
    if (!isfinite(error)) error = 0.0;
    double p = 0.0 * error;
    double candidate = c->trim_integrator + c->trim_gain_per_s * error * dt_s;
    double unclamped = p + candidate;
    int pushing_out = (unclamped > hi && error > 0.0) || (unclamped < lo && error < 0.0);
    if (!pushing_out) c->trim_integrator = candidate;
    c->trim_integrator = mg2_clamp(c->trim_integrator, lo, hi);
    return mg2_clamp(p + c->trim_integrator, lo, hi);
}

static double mg2_slew_step(mg2_ctl *c, double target, double dt_s) {
    double rate = fabs(10.0 * c->max_torque_nm);
    if (isfinite(target)) {
        double delta = mg2_clamp(target - c->slew_value, -rate * dt_s, rate * dt_s);
        c->slew_value += delta;
    }
    return c->slew_value;
}

/* one tick: MG2's torque request from the HVC and the sampled machine */
static mg2_out mg2_step(mg2_ctl *c, double torque_req_nm, double speed_radps, double ia, double ib, double ic,
                        double angle_rad, double dc_bus_v, int voltage_limited, double dt_s) {
    mg2_out o;
    double req = isfinite(torque_req_nm) ? torque_req_nm : 0.0;
    int speed_derated;
    double lim = mg2_limit_nm(c, speed_radps, mg2_signum(req), &speed_derated);
    double cmd = mg2_clamp(mg2_slew_step(c, mg2_clamp(req, -lim, lim), dt_s), -lim, lim);
    double s = sin(angle_rad), co = cos(angle_rad);
    double alpha = (2.0 / 3.0) * (ia - 0.5 * (ib + ic));
    double beta = (ib - ic) * 0.5773502691896258;
    double d = alpha * co + beta * s;
    double q = alpha * s - beta * co;
    double est = mg2_torque_nm(c, d, q);
    int limited_now = speed_derated || fabs(req) > lim || voltage_limited;
    double trim_limit = 0.03 * c->max_torque_nm;
    double trim = (c->last_limited || voltage_limited || c->last_cmd_nm == 0.0)
                      ? c->trim_integrator
                      : mg2_trim_step(c, c->last_cmd_nm - est, dt_s, -trim_limit, trim_limit);
    int refs_limited;
    mg2_current_refs(c, cmd == 0.0 ? 0.0 : cmd + trim, speed_radps, dc_bus_v, &o.id_ref_a, &o.iq_ref_a,
                     &refs_limited);
    c->last_cmd_nm = cmd;
    c->last_limited = limited_now || refs_limited;
    o.torque_cmd_nm = cmd;
    o.id_meas_a = d;
    o.iq_meas_a = q;
    o.torque_est_nm = est;
    o.torque_limit_nm = lim;
    o.derated = limited_now || refs_limited;
    return o;
}

#endif
