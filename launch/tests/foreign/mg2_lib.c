/* MG2's controller as a C unit library: the entry points of
 * hev_contract.h (`launch bindings c`) around mg2_ctl.h.
 * cc -std=c11 -O2 -ffp-contract=off -fPIC -shared -I<bindings> mg2_lib.c -o libmg2.so -lm */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hev_contract.h"
#include "mg2_ctl.h"

HEV_EXPORT_INTERFACE_HASH(mg2_ecu);

#define MG2_VOLTAGE_FAULT (1u << 4)

static const char *const NAMES[] = {"pole_pairs_count", "pm_flux_linkage_wb", "d_inductance_h",
                                    "q_inductance_h",   "max_current_a",      "max_torque_nm",
                                    "max_power_w",      "max_speed_rpm",      "torque_trim_gain_per_s"};
#define N_NAMES (sizeof NAMES / sizeof NAMES[0])

/* defaults: the seed-2013 vehicle's MG2 (vehicles/seed-2013.toml), the
 * Rust unit's trim gain */
static const double DEFAULTS[] = {4, 0.050, 0.00015, 0.00030, 520.0, 140.0, 43000.0, 8700.0, 30.0};

void *hev_mg2_ecu_init(const hev_param *params, size_t n_params, char *error, size_t error_len) {
    double v[N_NAMES];
    for (size_t j = 0; j < N_NAMES; j++) v[j] = DEFAULTS[j];
    for (size_t i = 0; i < n_params; i++) {
        size_t j = 0;
        while (j < N_NAMES && strcmp(params[i].name, NAMES[j]) != 0) j++;
        if (j == N_NAMES) {
            snprintf(error, error_len, "unknown parameter `%s`", params[i].name);
            return NULL;
        }
        if (!(params[i].value > 0.0)) {
            snprintf(error, error_len, "parameter `%s` = %g: must be above 0", params[i].name, params[i].value);
            return NULL;
        }
        v[j] = params[i].value;
    }
    mg2_ctl *c = malloc(sizeof *c);
    if (!c) {
        snprintf(error, error_len, "out of memory");
        return NULL;
    }
    mg2_init(c, v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
    return c;
}

int hev_mg2_ecu_step(void *handle, const hev_inputs *in, hev_mg2_cmd *out) {
    mg2_ctl *c = handle;
    const hev_sensors *s = in->sensors;
#ifdef TEST_FAULT_AT_TICK
    /* the tests' faulty builds: 1 an error status, 2 a crash, 3 a hang */
    if (s->tick == TEST_FAULT_AT_TICK) {
        fprintf(stderr, "mg2_lib: test fault %d at tick %llu\n", TEST_FAULT, (unsigned long long)s->tick);
        fflush(stderr);
        if (TEST_FAULT == 1) return 3;
        if (TEST_FAULT == 2) *(volatile int *)0 = 1;
        if (TEST_FAULT == 3)
            for (;;) {
            }
    }
#endif
    mg2_out o = mg2_step(c, in->hvc->mg2_torque_req_nm, s->mg2_speed_radps, s->mg2_phase_a_current_a,
                         s->mg2_phase_b_current_a, s->mg2_phase_c_current_a, s->mg2_rotor_angle_rad,
                         s->dc_bus_voltage_v, (s->fault_bits & MG2_VOLTAGE_FAULT) != 0, HEV_TICK_S);
    out->d_current_ref_a = o.id_ref_a;
    out->q_current_ref_a = o.iq_ref_a;
    out->torque_cmd_nm = o.torque_cmd_nm;
    out->d_current_meas_a = o.id_meas_a;
    out->q_current_meas_a = o.iq_meas_a;
    out->torque_est_nm = o.torque_est_nm;
    out->speed_target_radps = 0.0;
    out->torque_limit_nm = o.torque_limit_nm;
    out->control_mode_enum = 0; /* torque control */
    out->derate_flag = (uint32_t)o.derated;
    return 0;
}

void hev_mg2_ecu_free(void *handle) { free(handle); }
