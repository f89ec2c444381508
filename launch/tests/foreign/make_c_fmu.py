"""Builds MG2's controller (mg2_ctl.h, the C port of the mg2_ecu unit) as
an FMI 3.0 co-simulation FMU from C source with fmpy's tools: its template
(generate_model_description, create_fmu) gives the model description and
the C skeleton, whose initialisation and step are filled in here, and
build_platform_binary compiles it with cmake.

    python make_c_fmu.py OUT.fmu

The variables are C identifiers (the template's C uses them as names), so
a network maps them to the frames' fields with [units.mg2_ecu.fmu_map].
"""
import pathlib
import shutil
import sys
import tempfile
import zipfile

from fmpy.build import build_platform_binary
from fmpy.template import create_fmu, generate_model_description
from fmpy.util import create_zip_archive

HERE = pathlib.Path(__file__).resolve().parent

PARAMS = [
    ("pole_pairs_count", "4"),
    ("pm_flux_linkage_wb", "0.05"),
    ("d_inductance_h", "0.00015"),
    ("q_inductance_h", "0.0003"),
    ("max_current_a", "520"),
    ("max_torque_nm", "140"),
    ("max_power_w", "43000"),
    ("max_speed_rpm", "8700"),
    ("torque_trim_gain_per_s", "30"),
]
INPUTS = [
    "mg2_speed_radps",
    "mg2_phase_a_current_a",
    "mg2_phase_b_current_a",
    "mg2_phase_c_current_a",
    "mg2_rotor_angle_rad",
    "dc_bus_voltage_v",
    "fault_bits",
    "mg2_torque_req_nm",
]
OUTPUTS = [
    "d_current_ref_a",
    "q_current_ref_a",
    "torque_cmd_nm",
    "d_current_meas_a",
    "q_current_meas_a",
    "torque_est_nm",
    "speed_target_radps",
    "torque_limit_nm",
    "control_mode_enum",
    "derate_flag",
]

INIT = """fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Model* m = (Model*)instance;
    mg2_init(&m->ctl, m->pole_pairs_count, m->pm_flux_linkage_wb, m->d_inductance_h, m->q_inductance_h,
             m->max_current_a, m->max_torque_nm, m->max_power_w, m->max_speed_rpm, m->torque_trim_gain_per_s);
    return fmi3OK;
}"""

STEP = """    Model* m = (Model*)instance;
    UNUSED(currentCommunicationPoint);
    UNUSED(communicationStepSize);
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    /* the trim gain is tunable: calibrated between steps */
    m->ctl.trim_gain_per_s = m->torque_trim_gain_per_s;
    mg2_out o = mg2_step(&m->ctl, m->mg2_torque_req_nm, m->mg2_speed_radps, m->mg2_phase_a_current_a,
                         m->mg2_phase_b_current_a, m->mg2_phase_c_current_a, m->mg2_rotor_angle_rad,
                         m->dc_bus_voltage_v, ((unsigned)m->fault_bits & (1u << 4)) != 0, 0.001);
    m->d_current_ref_a = o.id_ref_a;
    m->q_current_ref_a = o.iq_ref_a;
    m->torque_cmd_nm = o.torque_cmd_nm;
    m->d_current_meas_a = o.id_meas_a;
    m->q_current_meas_a = o.iq_meas_a;
    m->torque_est_nm = o.torque_est_nm;
    m->speed_target_radps = 0.0;
    m->torque_limit_nm = o.torque_limit_nm;
    m->control_mode_enum = 0.0;
    m->derate_flag = o.derated ? 1.0 : 0.0;
    *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
    return fmi3OK;
}"""


def replace_once(text, old, new):
    if text.count(old) != 1:
        raise SystemExit(f"make_c_fmu: fmpy's template changed: `{old[:60]}` found {text.count(old)} times")
    return text.replace(old, new)


def main(out):
    md = generate_model_description(n_parameters=len(PARAMS), n_inputs=len(INPUTS), n_outputs=len(OUTPUTS))
    md.modelName = "Mg2C"
    md.description = "MG2 torque control (the mg2_ecu unit, in C)"
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    for v, (name, start) in zip(params, PARAMS):
        v.name, v.start, v.description = name, start, name
    params[-1].variability = "tunable"
    for v, name in zip(inputs, INPUTS):
        v.name, v.description = name, name
    for v, name in zip(outputs, OUTPUTS):
        v.name, v.description = name, name
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        skeleton = tmp / "skeleton.fmu"
        create_fmu(md, skeleton)
        unzipped = tmp / "fmu"
        with zipfile.ZipFile(skeleton) as z:
            z.extractall(unzipped)
        src = unzipped / "sources"
        shutil.copy(HERE / "mg2_ctl.h", src / "mg2_ctl.h")
        c = (src / "model.c").read_text()
        c = replace_once(c, '#include "fmi3Functions.h"', '#include "fmi3Functions.h"\n#include "mg2_ctl.h"')
        c = replace_once(c, "} Model;", "    mg2_ctl ctl;\n\n} Model;")
        c = replace_once(
            c,
            "fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {\n    UNUSED(instance);\n    return fmi3OK;\n}",
            INIT,
        )
        head = c.index("fmi3Status fmi3DoStep(")
        body = c.index("{", head) + 1
        end = c.index("\n}\n", body) + 2
        c = c[:body] + "\n" + STEP + c[end:]
        (src / "model.c").write_text(c)
        # Rust's rounding: no fused multiply-adds
        # (and libm: the step calls sin and cos)
        build_platform_binary(
            unzipped,
            cmake_options={
                "CMAKE_C_FLAGS:STRING": "-ffp-contract=off",
                "CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm",
            },
        )
        create_zip_archive(out, unzipped)


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]).resolve())
