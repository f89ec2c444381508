use std::path::{Path, PathBuf};

use super::*;

fn vehicles_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles")
}

fn seed_text() -> String {
    std::fs::read_to_string(vehicles_dir().join("seed-2013.toml")).unwrap()
}

/// Replaces the first line starting with `key =` (within the section the
/// text places it) by `key = value`.
fn with(text: &str, section: &str, key: &str, value: &str) -> String {
    let mut out = Vec::new();
    let mut in_section = section.is_empty();
    let mut done = false;
    for line in text.lines() {
        let t = line.trim_start();
        if let Some(name) = t.strip_prefix('[').and_then(|r| r.split_once(']')).map(|(n, _)| n)
            && !name.is_empty()
            && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            in_section = name == section;
        }
        if in_section && !done && (t.starts_with(&format!("{key} =")) || t.starts_with(&format!("{key}="))) {
            out.push(format!("{key} = {value}"));
            done = true;
        } else {
            out.push(line.to_string());
        }
    }
    assert!(done, "test bug: no key {section}.{key}");
    out.join("\n")
}

fn err(text: &str) -> InputError {
    Vehicle::from_toml_str(text, Path::new("vehicles/test.toml")).expect_err("should be rejected")
}

#[test]
fn both_vehicle_files_load() {
    for f in ["seed-2013.toml", "prius-2010.toml"] {
        let v = Vehicle::load(&vehicles_dir().join(f)).unwrap_or_else(|e| panic!("{e}"));
        assert!(v.ratios.k1 > 3.0 && v.ratios.k1 < 4.0);
        assert!((v.ratios.final_drive - 3.267).abs() < 0.001, "{}", v.ratios.final_drive);
        assert!((1.0 / v.ratios.rho2 - 2.636).abs() < 0.001);
    }
}

#[test]
fn eq15_and_its_inverse_agree() {
    let v = Vehicle::load(&vehicles_dir().join("seed-2013.toml")).unwrap();
    let r = v.ratios;
    let g = r.mg1_speed_radps(150.0, -400.0);
    assert!((r.engine_speed_radps(g, -400.0) - 150.0).abs() < 1e-9);
    // carrier grounded: Eq. 6 is Eq. 15 with the engine at rest
    let ring = 100.0;
    let mg2 = -ring / r.rho2;
    assert!((r.mg1_speed_radps(0.0, mg2) - (-ring / r.rho1)).abs() < 1e-9);
}

#[test]
fn optimal_line_is_monotone_and_near_the_best_point() {
    for f in ["seed-2013.toml", "prius-2010.toml"] {
        let v = Vehicle::load(&vehicles_dir().join(f)).unwrap();
        let ol = &v.optimal_line;
        let ys = ol.speed_radps.ys();
        assert!(ys.windows(2).all(|w| w[1] >= w[0]), "{f}: speed must not fall as power rises");
        // at every power the line's point burns no more than 2 % above any other feasible speed (above the loaded floor)
        for &p in &ol.speed_radps.xs()[1..] {
            let w = ol.speed_for_power_radps(p);
            let f_line = v.engine_maps.fuel_rate_gps(w, p / w);
            let lo = v.spec.engine.min_loaded_rpm() * RPM_TO_RADPS;
            let hi = v.spec.engine.max_speed_rpm * RPM_TO_RADPS;
            for i in 0..100 {
                let w2 = lo + (hi - lo) * i as f64 / 99.0;
                if p / w2 <= v.engine_maps.full_load_nm.eval(w2) {
                    let f2 = v.engine_maps.fuel_rate_gps(w2, p / w2);
                    assert!(f_line <= f2 * 1.02 + 1e-9, "{f}: at {p} W, {w} rad/s burns {f_line} g/s, {w2} rad/s {f2}");
                }
            }
        }
    }
}

#[test]
fn fuel_rate_is_continuous_and_positive() {
    let v = Vehicle::load(&vehicles_dir().join("prius-2010.toml")).unwrap();
    let m = &v.engine_maps;
    let w = 2000.0 * RPM_TO_RADPS;
    let f0 = m.fuel_rate_gps(w, 0.0);
    assert!(f0 > 0.0);
    assert!((m.fuel_rate_gps(w, 1e-9) - f0).abs() < 1e-6);
    let mut last = f0;
    for i in 1..=140 {
        let f = m.fuel_rate_gps(w, i as f64);
        assert!(f > last, "fuel must rise with torque at {i} N*m");
        last = f;
    }
}

#[test]
fn empty_and_missing_files() {
    let e = err("");
    assert!(e.message.contains("empty"), "{e}");
    let e = Vehicle::load(Path::new("no/such/vehicle.toml")).unwrap_err();
    assert!(e.to_string().contains("no/such/vehicle.toml") && e.to_string().contains("no such file"), "{e}");
}

#[test]
fn syntax_errors_and_unknown_keys_name_the_line() {
    let text = seed_text().replacen("mass_kg = 1250.0", "mass_kg = 1250.0\nmass_lb = 2755.0", 1);
    let e = err(&text);
    let line = text.lines().position(|l| l.starts_with("mass_lb")).unwrap() + 1;
    assert_eq!(e.line(), Some(line), "{e}");
    assert!(e.message.contains("mass_lb"), "{e}");
    let e = err(&seed_text().replacen("mass_kg = 1250.0", "mass_kg = = 1", 1));
    assert!(e.line().is_some(), "{e}");
    let seed = seed_text();
    let without = seed.lines().filter(|l| !l.starts_with("mass_kg")).collect::<Vec<_>>().join("\n");
    let e = err(&without);
    assert!(e.message.contains("mass_kg"), "{e}");
    assert!(!e.to_string().contains('\n'), "one line: {e}");
}

/// Every impossible value gets a message naming its key and value.
#[test]
fn every_rejected_value_names_key_and_value() {
    let cases: &[(&str, &str, &str, &str)] = &[
        ("body", "mass_kg", "-5.0", "body.mass_kg"),
        ("body", "mass_kg", "nan", "body.mass_kg"),
        ("body", "wheel_radius_m", "0.0", "body.wheel_radius_m"),
        ("body", "wheel_inertia_kgm2", "-1.0", "body.wheel_inertia_kgm2"),
        ("body", "drag_coef", "-0.1", "body.drag_coef"),
        ("body", "frontal_area_m2", "0.0", "body.frontal_area_m2"),
        ("body", "rolling_resistance_coef", "0.5", "body.rolling_resistance_coef"),
        ("body", "air_density_kg_per_m3", "12.0", "body.air_density_kg_per_m3"),
        ("body", "gravity_mps2", "1.0", "body.gravity_mps2"),
        ("body", "road_grade_rad", "1.0", "body.road_grade_rad"),
        ("gears", "ps_ring_teeth", "58", "gears.ps_ring_teeth"),
        ("gears", "ps_sun_teeth", "3", "gears.ps_sun_teeth"),
        ("gears", "ps_pinion_teeth", "0", "gears.ps_pinion_teeth"),
        ("gears", "ps_planet_count", "5", "gears.ps_planet_count"),
        ("gears", "msr_ring_teeth", "78", "gears.msr_ring_teeth"),
        ("gears", "msr_planet_count", "1", "gears.msr_planet_count"),
        ("gears", "final_drive_teeth", "0", "gears.final_drive_teeth"),
        ("gears", "counter_drive_teeth", "2", "gears.counter_drive_teeth"),
        ("gears", "ring_inertia_kgm2", "-0.1", "gears.ring_inertia_kgm2"),
        ("gears", "driveline_drag_nm_per_radps", "-1.0", "gears.driveline_drag_nm_per_radps"),
        ("engine", "displacement_l", "0.0", "engine.displacement_l"),
        ("engine", "inertia_kgm2", "0.0", "engine.inertia_kgm2"),
        ("engine", "idle_speed_rpm", "7000.0", "engine.idle_speed_rpm"),
        ("engine", "firing_speed_rpm", "900.0", "engine.firing_speed_rpm"),
        ("engine", "torque_time_constant_s", "-1.0", "engine.torque_time_constant_s"),
        ("engine", "full_load_torque_nm", "[1.0, 2.0]", "engine.full_load_torque_nm"),
        (
            "engine",
            "full_load_speed_rpm",
            "[0.0, 1000.0, 1000.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0, 4500.0, 5000.0, 5500.0, 6000.0, 6500.0]",
            "engine.full_load_speed_rpm",
        ),
        (
            "engine",
            "motoring_torque_nm",
            "[5.0, -35.3, -36.8, -38.5, -40.7, -43.2, -46.0, -49.2, -52.7, -56.5, -60.8, -65.3, -70.2]",
            "engine.motoring_torque_nm",
        ),
        ("engine", "bsfc_torque_nm", "[5.0]", "engine.bsfc_g_per_kwh"),
        ("engine", "zero_torque_fuel_rate_gps", "[0.1]", "engine.zero_torque_fuel_rate_gps"),
        ("engine", "fuel_lhv_j_per_kg", "0.0", "engine.fuel_lhv_j_per_kg"),
        ("engine", "fuel_density_kg_per_l", "7.45", "engine.fuel_density_kg_per_l"),
        ("mg1", "pole_pairs_count", "0", "mg1.pole_pairs_count"),
        ("mg1", "stator_resistance_ohm", "0.0", "mg1.stator_resistance_ohm"),
        ("mg1", "d_inductance_h", "-0.001", "mg1.d_inductance_h"),
        ("mg1", "pm_flux_linkage_wb", "0.0", "mg1.pm_flux_linkage_wb"),
        ("mg1", "max_torque_nm", "900.0", "mg1.max_torque_nm"),
        ("mg1", "current_loop_bandwidth_hz", "5000.0", "mg1.current_loop_bandwidth_hz"),
        ("mg2", "max_speed_rpm", "-1.0", "mg2.max_speed_rpm"),
        ("mg2", "max_power_w", "0.0", "mg2.max_power_w"),
        ("mg2", "rotor_inertia_kgm2", "0.0", "mg2.rotor_inertia_kgm2"),
        ("mg2", "iron_loss_w_per_radps2", "-1.0", "mg2.iron_loss_w_per_radps2"),
        ("battery", "capacity_ah", "0.0", "battery.capacity_ah"),
        ("battery", "cell_count", "0", "battery.cell_count"),
        (
            "battery",
            "ocv_v",
            "[320.0, 300.0, 346.0, 352.0, 356.0, 360.0, 366.0, 375.0, 385.0, 397.0, 412.0]",
            "battery.ocv_v",
        ),
        ("battery", "ocv_soc_frac", "[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.5]", "battery.ocv_soc_frac"),
        ("battery", "internal_resistance_ohm", "0.0", "battery.internal_resistance_ohm"),
        ("battery", "max_discharge_current_a", "-250.0", "battery.max_discharge_current_a"),
        ("battery", "soc_min_frac", "0.95", "battery.soc_min_frac"),
        ("battery", "soc_max_frac", "1.5", "battery.soc_max_frac"),
        ("battery", "temperature_degc", "200.0", "battery.temperature_degc"),
        ("electrical", "aux_load_w", "-1.0", "electrical.aux_load_w"),
        ("battery", "charge_efficiency_frac", "1.5", "battery.charge_efficiency_frac"),
        ("gears", "mesh_efficiency_frac", "0.5", "gears.mesh_efficiency_frac"),
        ("engine", "start_fuel_g", "20.0", "engine.start_fuel_g"),
        ("brakes", "max_wheel_torque_nm", "0.0", "brakes.max_wheel_torque_nm"),
        ("control", "soc_low_frac", "0.75", "control.soc_low_frac"),
        ("control", "soc_high_frac", "0.95", "control.soc_high_frac"),
        ("control", "soc_emergency_frac", "0.20", "battery.soc_min_frac"),
        ("control", "hybrid_exit_speed_mph", "25.0", "control.hybrid_exit_speed_mph"),
        ("control", "brake_clutch_time_s", "-1.0", "control.brake_clutch_time_s"),
        ("control", "max_drive_power_w", "0.0", "control.max_drive_power_w"),
        ("control", "charge_power_w", "[1.0]", "control.charge_power_w"),
        ("control", "engine_min_power_w", "-1.0", "control.engine_min_power_w"),
        ("control", "regen_fade_speed_mps", "-1.0", "control.regen_fade_speed_mps"),
    ];
    for (section, key, value, want_key) in cases {
        let e = err(&with(&seed_text(), section, key, value));
        let text = e.to_string();
        assert_eq!(e.key.as_deref(), Some(*want_key), "{section}.{key} = {value}: {text}");
        assert!(text.starts_with("vehicles/test.toml"), "names the file: {text}");
        assert!(!text.contains('\n'), "one line: {text}");
        // the value (or, for tables, the point) appears in the message
        let shown = value.trim_start_matches('[').split(',').next().unwrap().trim();
        let numeric_scalar = !value.starts_with('[');
        if numeric_scalar && *want_key == format!("{section}.{key}") {
            let v: f64 = shown.parse().unwrap();
            assert!(text.contains(&format!("{v}")), "{section}.{key}: value {v} not in: {text}");
        }
    }
}

#[test]
fn a_friction_clutch_must_hold_mg1_and_engage_in_a_sane_time() {
    let text = std::fs::read_to_string(vehicles_dir().join("prius-2010.toml")).unwrap();
    let e = err(&with(&text, "clutch", "capacity_nm", "300.0"));
    assert_eq!(e.key.as_deref(), Some("clutch.capacity_nm"), "{e}");
    assert!(e.to_string().contains("cannot hold MG1's full torque") && e.to_string().contains("360"), "{e}");
    let e = err(&with(&text, "clutch", "engagement_time_s", "0.0"));
    assert_eq!(e.key.as_deref(), Some("clutch.engagement_time_s"), "{e}");
    let e = err(&with(&text, "clutch", "release_time_s", "10.0"));
    assert_eq!(e.key.as_deref(), Some("clutch.release_time_s"), "{e}");
    // the seed vehicle keeps the ideal clutch
    assert!(Vehicle::load(&vehicles_dir().join("seed-2013.toml")).unwrap().spec.clutch.is_none());
}

#[test]
fn boost_voltage_must_step_up() {
    let text = std::fs::read_to_string(vehicles_dir().join("prius-2010.toml")).unwrap();
    let e = err(&with(&text, "electrical", "boost_voltage_v", "150.0"));
    assert_eq!(e.key.as_deref(), Some("electrical.boost_voltage_v"), "{e}");
}

#[test]
fn gear_mesh_message_explains() {
    // the report's Table 1 power-split counts: ring 58, sun 22, pinion 23
    let t = with(&seed_text(), "gears", "ps_sun_teeth", "22");
    let t = with(&t, "gears", "ps_ring_teeth", "58");
    let e = err(&t);
    assert!(e.message.contains("cannot mesh"), "{e}");
    assert!(e.message.contains("22 + 2 x 23 = 68"), "{e}");
}

#[test]
fn the_boost_converter_boosts_only_as_far_as_the_machines_need_and_loses_accordingly() {
    let prius = Vehicle::load(&vehicles_dir().join("prius-2010.toml")).unwrap();
    let el = &prius.spec.electrical;
    // at rest the bus is the battery; the need plus its 20 % margin; at most 650 V
    assert_eq!(el.bus_voltage_v(0.0, 210.0), 210.0);
    assert!((el.bus_voltage_v(300.0, 210.0) - 360.0).abs() < 1e-9);
    assert_eq!(el.bus_voltage_v(1000.0, 210.0), 650.0);
    // passing through: conduction only (25 mOhm at 100 A: 250 W)
    assert!((el.boost_loss_w(100.0, 210.0, 210.0) - 250.0).abs() < 1e-9);
    // boosting to 650 V: plus 2 W/A of switching and 40 W of standby
    assert!((el.boost_loss_w(-100.0, 210.0, 650.0) - 490.0).abs() < 1e-9);
    // light load is where it is poor: 2 kW through it loses over 3 %
    let i = 2000.0 / 210.0;
    assert!(el.boost_loss_w(i, 210.0, 650.0) / 2000.0 > 0.03);
    // the seed vehicle has no converter
    let seed = Vehicle::load(&vehicles_dir().join("seed-2013.toml")).unwrap();
    assert_eq!(seed.spec.electrical.boost_loss_w(100.0, 360.0, 360.0), 0.0);
    assert_eq!(seed.spec.electrical.bus_voltage_v(500.0, 360.0), 360.0);
}

#[test]
fn new_loss_keys_are_checked() {
    let prius = std::fs::read_to_string(vehicles_dir().join("prius-2010.toml")).unwrap();
    for (section, key, value, want) in [
        ("gears", "mesh_efficiency_frac", "1.2", "gears.mesh_efficiency_frac"),
        ("battery", "charge_efficiency_frac", "0.2", "battery.charge_efficiency_frac"),
        ("engine", "start_fuel_g", "-1.0", "engine.start_fuel_g"),
        ("engine", "min_loaded_speed_rpm", "100.0", "engine.min_loaded_speed_rpm"),
        ("electrical", "boost_resistance_ohm", "-0.1", "electrical.boost_resistance_ohm"),
        ("electrical", "boost_voltage_margin_frac", "3.0", "electrical.boost_voltage_margin_frac"),
        ("mg2", "loss_map_torque_nm", "[0.0, 5.0]", "mg2.loss_map_w"),
        ("control", "engine_stop_power_w", "9000.0", "control.engine_stop_power_w"),
    ] {
        let e = err(&with(&prius, section, key, value));
        assert_eq!(e.key.as_deref(), Some(want), "{section}.{key} = {value}: {e}");
    }
}

#[test]
fn the_optimal_line_keeps_the_loaded_engine_above_its_floor() {
    let prius = Vehicle::load(&vehicles_dir().join("prius-2010.toml")).unwrap();
    let floor = prius.spec.engine.min_loaded_speed_rpm.unwrap() * RPM_TO_RADPS;
    assert!(floor > prius.spec.engine.idle_speed_rpm * RPM_TO_RADPS);
    for p in [0.0, 1000.0, 3000.0, 8000.0, 20_000.0] {
        assert!(prius.optimal_line.speed_for_power_radps(p) >= floor - 1e-9, "{p} W");
    }
    // without a floor the line may start at idle
    let seed = Vehicle::load(&vehicles_dir().join("seed-2013.toml")).unwrap();
    assert_eq!(seed.optimal_line.min_speed_radps, seed.spec.engine.idle_speed_rpm * RPM_TO_RADPS);
}

/// Every number of both vehicle files, each in turn, replaced by an
/// impossible one (1e30, -1e30, and 0 where it divides): the file is
/// refused, and the message names the key (for a count that does not even
/// fit its type, the line).
#[test]
fn every_value_of_a_vehicle_file_has_physical_bounds() {
    /// Every number: its dotted key, its place in arrays, whether a count.
    fn leaves(prefix: &str, v: &toml::Value, out: &mut Vec<(String, Vec<usize>, bool)>, at: &mut Vec<usize>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    leaves(&key, x, out, &mut Vec::new());
                }
            }
            toml::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    at.push(i);
                    leaves(prefix, x, out, at);
                    at.pop();
                }
            }
            toml::Value::Float(_) => out.push((prefix.to_string(), at.clone(), false)),
            toml::Value::Integer(_) => out.push((prefix.to_string(), at.clone(), true)),
            _ => {}
        }
    }
    fn set(root: &mut toml::Value, key: &str, at: &[usize], new: toml::Value) {
        let mut v = root;
        for k in key.split('.') {
            v = v.get_mut(k).unwrap();
        }
        for &i in at {
            v = v.get_mut(i).unwrap();
        }
        *v = new;
    }
    let mut tried = 0;
    let mut wrong = Vec::new();
    for f in ["seed-2013.toml", "prius-2010.toml"] {
        let text = std::fs::read_to_string(vehicles_dir().join(f)).unwrap();
        let root: toml::Value = toml::from_str(&text).unwrap();
        let mut all = Vec::new();
        leaves("", &root, &mut all, &mut Vec::new());
        for (key, at, int) in &all {
            let bad: Vec<toml::Value> = if *int {
                vec![toml::Value::Integer(1 << 40), toml::Value::Integer(-1), toml::Value::Integer(0)]
            } else {
                vec![toml::Value::Float(1e30), toml::Value::Float(-1e30)]
            };
            for b in bad {
                let mut doc = root.clone();
                set(&mut doc, key, at, b.clone());
                let text = toml::to_string(&doc).unwrap();
                let e = match Vehicle::from_toml_str(&text, Path::new(f)) {
                    Ok(_) if *int && matches!(b, toml::Value::Integer(0 | -1)) => continue,
                    Ok(_) => {
                        wrong.push(format!("{f}: {key}{at:?} = {b} was accepted"));
                        continue;
                    }
                    Err(e) => e,
                };
                let shown = e.to_string();
                if !(shown.contains(key.as_str()) || e.line().is_some()) {
                    wrong.push(format!("{f}: {key}{at:?} = {b}: the message names neither key nor line: {shown}"));
                }
                tried += 1;
            }
        }
    }
    assert!(wrong.is_empty(), "{} of {tried}:\n{}", wrong.len(), wrong.join("\n"));
    assert!(tried > 1000, "{tried} values tried");
}

#[test]
fn a_displacement_scale_scales_the_engine_as_a_family_and_once() {
    let path = vehicles_dir().join("prius-2010.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let base = Vehicle::from_toml_str(&text, &path).unwrap();
    let big = Vehicle::from_toml_str(&with(&text, "engine", "displacement_scale", "1.25"), &path).unwrap();
    let (b, g) = (&base.engine_maps, &big.engine_maps);
    let w = 2500.0 * RPM_TO_RADPS;
    assert!((g.full_load_nm.eval(w) - 1.25 * b.full_load_nm.eval(w)).abs() < 1e-9);
    assert!((g.motoring_nm.eval(w) - 1.25 * b.motoring_nm.eval(w)).abs() < 1e-9);
    // the same BSFC at the same load, so 1.25 times the fuel for 1.25 times the torque
    assert!((g.bsfc.eval(1.25 * 60.0, w) - b.bsfc.eval(60.0, w)).abs() < 1e-9);
    assert!((g.fuel_gps.eval(1.25 * 60.0, w) - 1.25 * b.fuel_gps.eval(60.0, w)).abs() < 1e-9);
    let (be, ge) = (&base.spec.engine, &big.spec.engine);
    assert!((ge.displacement_l - 1.25 * be.displacement_l).abs() < 1e-12 && ge.inertia_kgm2 > be.inertia_kgm2);
    assert_eq!(ge.bsfc_speed_rpm, be.bsfc_speed_rpm, "speeds unchanged");
    // a loaded vehicle's engine is scaled already: building it again changes nothing
    assert_eq!(ge.displacement_scale, 1.0);
    let again = Vehicle::from_spec(big.spec.clone(), &path).unwrap();
    assert_eq!(again.spec.engine, big.spec.engine);
    // out of its bounds, refused naming the key
    let e = Vehicle::from_toml_str(&with(&text, "engine", "displacement_scale", "3.0"), &path).unwrap_err();
    assert!(e.to_string().contains("engine.displacement_scale") && e.to_string().contains("0.5 to 2"), "{e}");
}
