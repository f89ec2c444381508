//! Validation of a vehicle spec: every impossible value is rejected with a
//! message that names the file, the key, the value and what is allowed.

use std::path::Path;

use input::InputError;

use crate::spec::*;

struct Check<'a> {
    path: &'a Path,
}

type R = Result<(), InputError>;

impl Check<'_> {
    fn fail(&self, key: &str, message: String) -> InputError {
        InputError::new(self.path, message).key(key)
    }

    /// `lo <= v <= hi`, finite.
    fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> R {
        if !v.is_finite() || v < lo || v > hi {
            return Err(self.fail(key, format!("{v} is out of range: allowed {lo} to {hi}")));
        }
        Ok(())
    }

    /// `0 < v <= hi`, finite.
    fn positive(&self, key: &str, v: f64, hi: f64) -> R {
        if !v.is_finite() || v <= 0.0 || v > hi {
            return Err(self.fail(key, format!("{v} is out of range: must be above 0 and at most {hi}")));
        }
        Ok(())
    }

    fn count(&self, key: &str, v: u32, lo: u32, hi: u32) -> R {
        if v < lo || v > hi {
            return Err(self.fail(key, format!("{v} is out of range: allowed {lo} to {hi}")));
        }
        Ok(())
    }

    fn below(&self, key: &str, v: f64, other_key: &str, other: f64) -> R {
        if v.partial_cmp(&other) != Some(std::cmp::Ordering::Less) {
            return Err(self.fail(key, format!("{v} must be below `{other_key}` ({other})")));
        }
        Ok(())
    }

    fn same_len(&self, key: &str, v: &[f64], axis_key: &str, axis: &[f64]) -> R {
        if v.len() != axis.len() {
            return Err(self.fail(
                key,
                format!("has {} values but `{axis_key}` has {} points; give one value per point", v.len(), axis.len()),
            ));
        }
        Ok(())
    }

    /// A map's axis: every point in `lo..=hi`, strictly increasing.
    fn axis(&self, key: &str, v: &[f64], lo: f64, hi: f64) -> R {
        self.each(key, v, |x| (lo..=hi).contains(&x), &format!("between {lo} and {hi}"))?;
        if let Some(i) = (1..v.len()).find(|&i| v[i] <= v[i - 1]) {
            return Err(self.fail(
                key,
                format!("must be strictly increasing: point {i} ({}) is not above the one before ({})", v[i], v[i - 1]),
            ));
        }
        Ok(())
    }

    fn each(&self, key: &str, v: &[f64], ok: impl Fn(f64) -> bool, what: &str) -> R {
        if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite() || !ok(**x)) {
            return Err(self.fail(key, format!("value {i} ({x}) must be {what}")));
        }
        Ok(())
    }
}

/// Largest difference between `ring` and `sun + 2 * pinion` the validator
/// accepts: profile-shifted gears absorb a small mismatch (Toyota's P410
/// power-split set, 30/23/78, is 2 teeth off the standard-gear condition).
pub const MESH_TOLERANCE_TEETH: u32 = 2;

fn check_planetary(c: &Check, prefix: &str, sun: u32, pinion: u32, ring: u32, planets: u32) -> R {
    c.count(&format!("gears.{prefix}_sun_teeth"), sun, 10, 200)?;
    c.count(&format!("gears.{prefix}_pinion_teeth"), pinion, 10, 200)?;
    c.count(&format!("gears.{prefix}_ring_teeth"), ring, 20, 400)?;
    c.count(&format!("gears.{prefix}_planet_count"), planets, 2, 8)?;
    let fit = sun as i64 + 2 * pinion as i64;
    if (ring as i64 - fit).unsigned_abs() > MESH_TOLERANCE_TEETH as u64 {
        return Err(c.fail(
            &format!("gears.{prefix}_ring_teeth"),
            format!(
                "{ring}: these gears cannot mesh: a planetary set needs ring = sun + 2 x pinion \
                 ({sun} + 2 x {pinion} = {fit}, within {MESH_TOLERANCE_TEETH} teeth for profile-shifted gears)"
            ),
        ));
    }
    if !(sun + ring).is_multiple_of(planets) {
        return Err(c.fail(
            &format!("gears.{prefix}_planet_count"),
            format!(
                "{planets}: {planets} equally spaced planets do not fit: (sun + ring) = {} must be divisible by the planet count",
                sun + ring
            ),
        ));
    }
    Ok(())
}

fn check_motor(c: &Check, name: &str, m: &Motor) -> R {
    let k = |s: &str| format!("{name}.{s}");
    c.count(&k("pole_pairs_count"), m.pole_pairs_count, 1, 16)?;
    c.positive(&k("stator_resistance_ohm"), m.stator_resistance_ohm, 10.0)?;
    c.positive(&k("d_inductance_h"), m.d_inductance_h, 1.0)?;
    c.positive(&k("q_inductance_h"), m.q_inductance_h, 1.0)?;
    c.positive(&k("pm_flux_linkage_wb"), m.pm_flux_linkage_wb, 10.0)?;
    c.positive(&k("max_current_a"), m.max_current_a, 5000.0)?;
    c.positive(&k("max_torque_nm"), m.max_torque_nm, 5000.0)?;
    c.positive(&k("max_power_w"), m.max_power_w, 1e6)?;
    c.positive(&k("max_speed_rpm"), m.max_speed_rpm, 50_000.0)?;
    c.positive(&k("rotor_inertia_kgm2"), m.rotor_inertia_kgm2, 10.0)?;
    c.range(&k("iron_loss_w_per_radps2"), m.iron_loss_w_per_radps2, 0.0, 1.0)?;
    c.range(&k("inverter_resistance_ohm"), m.inverter_resistance_ohm, 0.0, 1.0)?;
    c.range(&k("inverter_switching_loss_w_per_a"), m.inverter_switching_loss_w_per_a, 0.0, 100.0)?;
    // the plant's inverter runs at 10 kHz; a loop faster than ~1.5 kHz would not be stable there
    c.range(&k("current_loop_bandwidth_hz"), m.current_loop_bandwidth_hz, 10.0, 1500.0)?;
    check_loss_map(c, name, m)?;
    // the torque must be reachable within the current limit (q current only)
    let iq = m.max_torque_nm / (1.5 * m.pole_pairs_count as f64 * m.pm_flux_linkage_wb);
    if iq > m.max_current_a {
        return Err(c.fail(
            &k("max_torque_nm"),
            format!(
                "{}: needs {iq:.0} A of q current (T = 1.5 p psi iq), above `{name}.max_current_a` ({})",
                m.max_torque_nm, m.max_current_a
            ),
        ));
    }
    Ok(())
}

/// A machine's loss map: all three keys or none, one row per torque, one
/// value per speed, losses of 0 to 100 kW on axes that rise.
fn check_loss_map(c: &Check, name: &str, m: &Motor) -> R {
    let k = |s: &str| format!("{name}.{s}");
    let given = [m.loss_map_speed_rpm.is_empty(), m.loss_map_torque_nm.is_empty(), m.loss_map_w.is_empty()];
    if given.iter().all(|x| *x) {
        return Ok(());
    }
    if given.iter().any(|x| *x) {
        return Err(c.fail(
            &k("loss_map_w"),
            "a loss map needs all three of `loss_map_speed_rpm`, `loss_map_torque_nm` and `loss_map_w`".into(),
        ));
    }
    c.each(&k("loss_map_speed_rpm"), &m.loss_map_speed_rpm, |x| (0.0..=50_000.0).contains(&x), "between 0 and 50000")?;
    c.each(&k("loss_map_torque_nm"), &m.loss_map_torque_nm, |x| (0.0..=5000.0).contains(&x), "between 0 and 5000")?;
    if m.loss_map_w.len() != m.loss_map_torque_nm.len() {
        return Err(c.fail(
            &k("loss_map_w"),
            format!(
                "has {} rows but `{name}.loss_map_torque_nm` has {} points; give one row per torque",
                m.loss_map_w.len(),
                m.loss_map_torque_nm.len()
            ),
        ));
    }
    for (i, row) in m.loss_map_w.iter().enumerate() {
        if row.len() != m.loss_map_speed_rpm.len() {
            return Err(c.fail(
                &k("loss_map_w"),
                format!(
                    "row {i} has {} values but `{name}.loss_map_speed_rpm` has {} points",
                    row.len(),
                    m.loss_map_speed_rpm.len()
                ),
            ));
        }
        c.each(&k("loss_map_w"), row, |x| (0.0..=100_000.0).contains(&x), "between 0 and 100000 W")?;
    }
    let speeds: Vec<f64> = m.loss_map_speed_rpm.clone();
    if let Err(e) = blocks::Table2d::new(m.loss_map_torque_nm.clone(), speeds, &m.loss_map_w) {
        return Err(c.fail(&k("loss_map_w"), format!("is not a table: {e} (the axes must rise)")));
    }
    Ok(())
}

pub(crate) fn validate(s: &VehicleSpec, path: &Path) -> R {
    let c = Check { path };
    if s.name.trim().is_empty() {
        return Err(c.fail("name", "must not be empty".into()));
    }
    check_body_and_gears(&c, s)?;
    check_engine(&c, s)?;
    check_motor(&c, "mg1", &s.mg1)?;
    check_motor(&c, "mg2", &s.mg2)?;
    check_battery_and_electrical(&c, s)?;
    check_clutch(&c, s)?;
    check_control(&c, s)
}

/// `engine.displacement_scale`: half to twice the file's engine (its maps
/// stay a family's within that).
pub(crate) fn check_scale(s: &VehicleSpec, path: &Path) -> R {
    Check { path }.range("engine.displacement_scale", s.engine.displacement_scale, 0.5, 2.0)
}

/// The friction clutch: enough capacity to hold MG1's full torque in EV
/// (its reaction on carrier 1 is `k1` times it), a time in milliseconds to
/// seconds.
fn check_clutch(c: &Check<'_>, s: &VehicleSpec) -> R {
    let Some(cl) = &s.clutch else {
        return Ok(());
    };
    c.positive("clutch.capacity_nm", cl.capacity_nm, 100_000.0)?;
    c.range("clutch.engagement_time_s", cl.engagement_time_s, 0.005, 5.0)?;
    c.range("clutch.release_time_s", cl.release_time_s, 0.005, 5.0)?;
    let k1 = crate::Ratios::from_gears(&s.gears).k1;
    let needed = k1 * s.mg1.max_torque_nm;
    if cl.capacity_nm < needed {
        return Err(c.fail(
            "clutch.capacity_nm",
            format!(
                "{} cannot hold MG1's full torque in EV: its reaction on carrier 1 is {needed:.0} N*m \
                 (k1 = {k1:.3} times mg1.max_torque_nm); give at least that",
                cl.capacity_nm
            ),
        ));
    }
    Ok(())
}

/// The body and the gear train.
fn check_body_and_gears(c: &Check<'_>, s: &VehicleSpec) -> R {
    let b = &s.body;
    c.range("body.mass_kg", b.mass_kg, 100.0, 20_000.0)?;
    c.range("body.wheel_radius_m", b.wheel_radius_m, 0.1, 1.0)?;
    c.range("body.wheel_inertia_kgm2", b.wheel_inertia_kgm2, 0.0, 100.0)?;
    c.range("body.drag_coef", b.drag_coef, 0.0, 2.0)?;
    c.range("body.frontal_area_m2", b.frontal_area_m2, 0.1, 20.0)?;
    c.range("body.rolling_resistance_coef", b.rolling_resistance_coef, 0.0, 0.1)?;
    c.range("body.air_density_kg_per_m3", b.air_density_kg_per_m3, 0.5, 2.0)?;
    c.range("body.gravity_mps2", b.gravity_mps2, 9.7, 9.9)?;
    c.range("body.road_grade_rad", b.road_grade_rad, -0.3, 0.3)?;

    let g = &s.gears;
    check_planetary(c, "ps", g.ps_sun_teeth, g.ps_pinion_teeth, g.ps_ring_teeth, g.ps_planet_count)?;
    check_planetary(c, "msr", g.msr_sun_teeth, g.msr_pinion_teeth, g.msr_ring_teeth, g.msr_planet_count)?;
    c.count("gears.counter_drive_teeth", g.counter_drive_teeth, 8, 200)?;
    c.count("gears.counter_driven_teeth", g.counter_driven_teeth, 8, 200)?;
    c.count("gears.final_drive_teeth", g.final_drive_teeth, 8, 200)?;
    c.count("gears.final_driven_teeth", g.final_driven_teeth, 8, 300)?;
    c.range("gears.ring_inertia_kgm2", g.ring_inertia_kgm2, 0.0, 10.0)?;
    c.range("gears.carrier_inertia_kgm2", g.carrier_inertia_kgm2, 0.0, 10.0)?;
    c.range("gears.ps_sun_inertia_kgm2", g.ps_sun_inertia_kgm2, 0.0, 10.0)?;
    c.range("gears.msr_sun_inertia_kgm2", g.msr_sun_inertia_kgm2, 0.0, 10.0)?;
    c.range("gears.driveline_drag_nm_per_radps", g.driveline_drag_nm_per_radps, 0.0, 1.0)?;
    c.range("gears.mesh_efficiency_frac", g.mesh_efficiency_frac, 0.8, 1.0)?;
    Ok(())
}

/// The engine: speeds, curves and the fuel map.
fn check_engine(c: &Check<'_>, s: &VehicleSpec) -> R {
    let e = &s.engine;
    c.range("engine.displacement_l", e.displacement_l, 0.1, 10.0)?;
    c.positive("engine.inertia_kgm2", e.inertia_kgm2, 10.0)?;
    c.range("engine.idle_speed_rpm", e.idle_speed_rpm, 300.0, 2000.0)?;
    c.range("engine.max_speed_rpm", e.max_speed_rpm, 1000.0, 12_000.0)?;
    c.below("engine.idle_speed_rpm", e.idle_speed_rpm, "engine.max_speed_rpm", e.max_speed_rpm)?;
    c.range("engine.firing_speed_rpm", e.firing_speed_rpm, 50.0, 2000.0)?;
    c.below("engine.firing_speed_rpm", e.firing_speed_rpm, "engine.idle_speed_rpm", e.idle_speed_rpm)?;
    c.positive("engine.torque_time_constant_s", e.torque_time_constant_s, 5.0)?;
    c.axis("engine.full_load_speed_rpm", &e.full_load_speed_rpm, 0.0, 20_000.0)?;
    c.axis("engine.bsfc_speed_rpm", &e.bsfc_speed_rpm, 0.0, 20_000.0)?;
    c.axis("engine.bsfc_torque_nm", &e.bsfc_torque_nm, f64::MIN_POSITIVE, 2000.0)?;
    c.same_len(
        "engine.full_load_torque_nm",
        &e.full_load_torque_nm,
        "engine.full_load_speed_rpm",
        &e.full_load_speed_rpm,
    )?;
    c.same_len(
        "engine.motoring_torque_nm",
        &e.motoring_torque_nm,
        "engine.full_load_speed_rpm",
        &e.full_load_speed_rpm,
    )?;
    c.each(
        "engine.full_load_torque_nm",
        &e.full_load_torque_nm,
        |x| (0.0..=2000.0).contains(&x),
        "between 0 and 2000",
    )?;
    c.each(
        "engine.motoring_torque_nm",
        &e.motoring_torque_nm,
        |x| (-500.0..=0.0).contains(&x),
        "between -500 and 0 (a motored engine absorbs torque)",
    )?;
    c.same_len(
        "engine.zero_torque_fuel_rate_gps",
        &e.zero_torque_fuel_rate_gps,
        "engine.bsfc_speed_rpm",
        &e.bsfc_speed_rpm,
    )?;
    c.each(
        "engine.zero_torque_fuel_rate_gps",
        &e.zero_torque_fuel_rate_gps,
        |x| (0.0..=10.0).contains(&x),
        "between 0 and 10",
    )?;
    check_bsfc(c, e)?;
    c.range("engine.fuel_lhv_j_per_kg", e.fuel_lhv_j_per_kg, 1e7, 1.5e8)?;
    c.range("engine.fuel_density_kg_per_l", e.fuel_density_kg_per_l, 0.5, 1.1)?;
    c.range("engine.start_fuel_g", e.start_fuel_g, 0.0, 10.0)?;
    if let Some(t) = &e.thermal {
        c.positive("engine.thermal.heat_capacity_j_per_k", t.heat_capacity_j_per_k, 1e7)?;
        c.range("engine.thermal.heat_to_engine_frac", t.heat_to_engine_frac, 0.0, 1.0)?;
        c.range("engine.thermal.heat_loss_w_per_k", t.heat_loss_w_per_k, 0.0, 1e5)?;
        c.range("engine.thermal.warm_degc", t.warm_degc, 0.0, 150.0)?;
        c.range("engine.thermal.ambient_degc", t.ambient_degc, -40.0, 50.0)?;
        c.below("engine.thermal.ambient_degc", t.ambient_degc, "engine.thermal.warm_degc", t.warm_degc)?;
        c.range("engine.thermal.cold_friction_factor", t.cold_friction_factor, 1.0, 5.0)?;
    }
    if let Some(w) = e.min_loaded_speed_rpm {
        c.range("engine.min_loaded_speed_rpm", w, e.idle_speed_rpm, e.max_speed_rpm)?;
    }
    Ok(())
}

/// The BSFC map: its shape, its values, and fuel flow rising with torque.
fn check_bsfc(c: &Check<'_>, e: &Engine) -> R {
    if e.bsfc_g_per_kwh.len() != e.bsfc_torque_nm.len() {
        return Err(c.fail(
            "engine.bsfc_g_per_kwh",
            format!(
                "has {} rows but `engine.bsfc_torque_nm` has {} points; give one row per torque",
                e.bsfc_g_per_kwh.len(),
                e.bsfc_torque_nm.len()
            ),
        ));
    }
    for (i, row) in e.bsfc_g_per_kwh.iter().enumerate() {
        if row.len() != e.bsfc_speed_rpm.len() {
            return Err(c.fail(
                "engine.bsfc_g_per_kwh",
                format!(
                    "row {i} has {} values but `engine.bsfc_speed_rpm` has {} points",
                    row.len(),
                    e.bsfc_speed_rpm.len()
                ),
            ));
        }
        c.each(
            "engine.bsfc_g_per_kwh",
            row,
            |x| (150.0..=5000.0).contains(&x),
            "between 150 and 5000 g/kWh (no engine beats ~200)",
        )?;
    }
    // fuel flow must rise with torque at every speed of the map
    for (j, rpm) in e.bsfc_speed_rpm.iter().enumerate() {
        let w = rpm * crate::RPM_TO_RADPS;
        let mut last = (0.0, e.zero_torque_fuel_rate_gps.get(j).copied().unwrap_or(0.0));
        for (i, t) in e.bsfc_torque_nm.iter().enumerate() {
            let flow = e.bsfc_g_per_kwh[i][j] * t * w / 3.6e6;
            if flow.partial_cmp(&last.1) != Some(std::cmp::Ordering::Greater) {
                return Err(c.fail(
                    "engine.bsfc_g_per_kwh",
                    format!(
                        "at {rpm} rpm the fuel flow falls from {:.4} g/s at {} N*m to {flow:.4} g/s at {t} N*m: more torque must burn more fuel",
                        last.1, last.0
                    ),
                ));
            }
            last = (*t, flow);
        }
    }
    Ok(())
}

/// The battery, the boost converter, the accessories and the brakes.
fn check_battery_and_electrical(c: &Check<'_>, s: &VehicleSpec) -> R {
    let bat = &s.battery;
    c.count("battery.cell_count", bat.cell_count, 1, 10_000)?;
    c.positive("battery.capacity_ah", bat.capacity_ah, 1000.0)?;
    c.same_len("battery.ocv_v", &bat.ocv_v, "battery.ocv_soc_frac", &bat.ocv_soc_frac)?;
    c.each("battery.ocv_soc_frac", &bat.ocv_soc_frac, |x| (0.0..=1.0).contains(&x), "between 0 and 1")?;
    c.each("battery.ocv_v", &bat.ocv_v, |x| x > 0.0 && x <= 2000.0, "above 0 and at most 2000")?;
    if let Some(i) = (1..bat.ocv_v.len()).find(|&i| bat.ocv_v[i] < bat.ocv_v[i - 1]) {
        return Err(c.fail(
            "battery.ocv_v",
            format!(
                "value {i} ({}) is below the one before: open-circuit voltage cannot fall as SOC rises",
                bat.ocv_v[i]
            ),
        ));
    }
    c.positive("battery.internal_resistance_ohm", bat.internal_resistance_ohm, 10.0)?;
    c.positive("battery.max_discharge_current_a", bat.max_discharge_current_a, 5000.0)?;
    c.positive("battery.max_charge_current_a", bat.max_charge_current_a, 5000.0)?;
    c.range("battery.soc_min_frac", bat.soc_min_frac, 0.0, 1.0)?;
    c.range("battery.soc_max_frac", bat.soc_max_frac, 0.0, 1.0)?;
    c.below("battery.soc_min_frac", bat.soc_min_frac, "battery.soc_max_frac", bat.soc_max_frac)?;
    c.range("battery.temperature_degc", bat.temperature_degc, -40.0, 80.0)?;
    c.range("battery.charge_efficiency_frac", bat.charge_efficiency_frac, 0.5, 1.0)?;

    let el = &s.electrical;
    if let Some(v) = el.boost_voltage_v {
        c.range("electrical.boost_voltage_v", v, 1.0, 2000.0)?;
        let max_ocv = bat.ocv_v.iter().cloned().fold(0.0, f64::max);
        if v <= max_ocv {
            return Err(c.fail("electrical.boost_voltage_v", format!("{v} must be above the battery's highest open-circuit voltage ({max_ocv}): a boost converter only steps up")));
        }
    }
    if let Some(m) = el.boost_voltage_margin_frac {
        c.range("electrical.boost_voltage_margin_frac", m, 0.0, 1.0)?;
    }
    c.range("electrical.boost_resistance_ohm", el.boost_resistance_ohm, 0.0, 1.0)?;
    c.range("electrical.boost_switching_loss_w_per_a", el.boost_switching_loss_w_per_a, 0.0, 100.0)?;
    c.range("electrical.boost_standby_w", el.boost_standby_w, 0.0, 5000.0)?;
    c.range("electrical.aux_load_w", el.aux_load_w, 0.0, 20_000.0)?;

    c.positive("brakes.max_wheel_torque_nm", s.brakes.max_wheel_torque_nm, 100_000.0)?;
    c.range("brakes.time_constant_s", s.brakes.time_constant_s, 0.0, 2.0)?;
    Ok(())
}

/// The HVC's calibration: SOC limits in order, speeds, torque and power limits.
fn check_control(c: &Check<'_>, s: &VehicleSpec) -> R {
    let ct = &s.control;
    for (key, v) in [
        ("control.soc_low_frac", ct.soc_low_frac),
        ("control.soc_high_frac", ct.soc_high_frac),
        ("control.soc_emergency_frac", ct.soc_emergency_frac),
    ] {
        c.range(key, v, 0.0, 1.0)?;
    }
    // the SOC limits in order: min < emergency < low < high < max
    c.below("battery.soc_min_frac", s.battery.soc_min_frac, "control.soc_emergency_frac", ct.soc_emergency_frac)?;
    c.below("control.soc_emergency_frac", ct.soc_emergency_frac, "control.soc_low_frac", ct.soc_low_frac)?;
    c.below("control.soc_low_frac", ct.soc_low_frac, "control.soc_high_frac", ct.soc_high_frac)?;
    c.below("control.soc_high_frac", ct.soc_high_frac, "battery.soc_max_frac", s.battery.soc_max_frac)?;
    c.range("control.hybrid_min_speed_mph", ct.hybrid_min_speed_mph, 0.0, 100.0)?;
    c.range("control.hybrid_exit_speed_mph", ct.hybrid_exit_speed_mph, 0.0, 100.0)?;
    if ct.hybrid_exit_speed_mph > ct.hybrid_min_speed_mph {
        return Err(c.fail(
            "control.hybrid_exit_speed_mph",
            format!(
                "{} must not be above `control.hybrid_min_speed_mph` ({})",
                ct.hybrid_exit_speed_mph, ct.hybrid_min_speed_mph
            ),
        ));
    }
    c.range("control.brake_clutch_time_s", ct.brake_clutch_time_s, 0.0, 60.0)?;
    c.positive("control.max_drive_wheel_torque_nm", ct.max_drive_wheel_torque_nm, 100_000.0)?;
    c.positive("control.max_drive_power_w", ct.max_drive_power_w, 2e6)?;
    c.same_len(
        "control.charge_power_w",
        &ct.charge_power_w,
        "control.charge_power_soc_frac",
        &ct.charge_power_soc_frac,
    )?;
    c.each(
        "control.charge_power_soc_frac",
        &ct.charge_power_soc_frac,
        |x| (0.0..=1.0).contains(&x),
        "between 0 and 1",
    )?;
    c.each("control.charge_power_w", &ct.charge_power_w, |x| (0.0..=1e6).contains(&x), "between 0 and 1e6")?;
    c.range("control.engine_min_power_w", ct.engine_min_power_w, 0.0, 1e6)?;
    if let Some(p) = ct.engine_start_power_w {
        c.positive("control.engine_start_power_w", p, 2e6)?;
    }
    if let Some(t) = ct.warmup_coolant_degc {
        c.range("control.warmup_coolant_degc", t, -40.0, 150.0)?;
    }
    if let Some(stop) = ct.engine_stop_power_w {
        c.range("control.engine_stop_power_w", stop, 0.0, 2e6)?;
        let start = ct.engine_start_power_w.unwrap_or(f64::INFINITY);
        c.below("control.engine_stop_power_w", stop, "control.engine_start_power_w", start)?;
    }
    c.range("control.regen_fade_speed_mps", ct.regen_fade_speed_mps, 0.0, 20.0)?;
    Ok(())
}
