//! Figures built from synthetic runs with known values: extents, titles, bands, maps, bars.

#![allow(clippy::unwrap_used)]

use super::*;
use std::collections::BTreeMap;

/// A 10 s run with known values: speed ramps 0 -> 20 m/s, SOC 0.62 ->
/// 0.66, MG2 -3000..+1000 rpm, the engine at 2000 rpm and 100 N*m when
/// fuelled.
fn synthetic() -> RunData {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let vehicle = vehicle::Vehicle::load(&root.join("vehicles/seed-2013.toml")).unwrap();
    let n = 1001;
    let time_s: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let frac = |i: usize| i as f64 / (n - 1) as f64;
    let mut signals = BTreeMap::new();
    let mut put = |name: &str, f: &dyn Fn(usize) -> f64| {
        signals.insert(name.to_string(), (0..n).map(f).collect::<Vec<f64>>());
    };
    put("sensors.vehicle_speed_mps", &|i| 20.0 * frac(i));
    put("driver.ref_speed_mps", &|i| 20.0 * frac(i));
    put("hvc.engine_torque_req_nm", &|i| if i > 500 { 110.0 } else { 0.0 });
    put("sensors.engine_torque_nm", &|i| if i > 500 { 100.0 } else { 0.0 });
    put("sensors.engine_speed_radps", &|i| if i > 500 { 2000.0 * RPM_TO_RADPS } else { 0.0 });
    put("sensors.engine_fuel_rate_gps", &|i| if i > 500 { 1.0 } else { 0.0 });
    put("sensors.battery_soc_frac", &|i| 0.62 + 0.04 * frac(i));
    put("sensors.mg1_speed_radps", &|i| (500.0 - 1000.0 * frac(i)) * RPM_TO_RADPS);
    put("sensors.mg1_torque_nm", &|_| -20.0);
    put("sensors.mg2_speed_radps", &|i| (1000.0 - 4000.0 * frac(i)) * RPM_TO_RADPS);
    put("sensors.mg2_torque_nm", &|i| 50.0 - 100.0 * frac(i));
    put("hvc.engine_mode_enum", &|i| if i > 500 { 2.0 } else { 0.0 });
    put("hvc.vehicle_mode_enum", &|i| if i > 500 { 1.0 } else { 0.0 });
    let losses = record::summary::Losses { engine_j: 1.4e6, mg2_j: 5.0e4, ..Default::default() };
    let energy_audit = record::summary::EnergyAuditSummary {
        fuel_chemical_j: 2.5e6,
        battery_chemical_j: -1.0e5,
        wheel_work_positive_j: 1.0e6,
        losses,
        ..Default::default()
    };
    let hvc =
        record::summary::ProcessInfo { unit: "hvc_ecu".into(), build: "hvc_ecu 9.9".into(), ..Default::default() };
    let summary = record::Summary { processes: vec![hvc], energy_audit, ..Default::default() };
    let cycle = driver::Cycle::udds().unwrap();
    let label = crate::data::label_of(&summary, &vehicle, &cycle);
    RunData { label, vehicle, cycle, summary, finished: true, time_s, signals }
}

/// `range` holds `[lo, hi]` with at most 10 % of the span to spare on each side.
fn fits(range: (f64, f64), lo: f64, hi: f64, what: &str) {
    let span = hi - lo;
    assert!(range.0 <= lo && range.1 >= hi, "{what}: {range:?} does not hold {lo}..{hi}");
    assert!(
        range.0 >= lo - 0.1 * span && range.1 <= hi + 0.1 * span,
        "{what}: {range:?} is much wider than {lo}..{hi}"
    );
}

#[test]
fn every_figure_spans_its_data_and_names_the_run() {
    let r = synthetic();
    let figs = all(&[&r]);
    assert_eq!(figs.len(), 11);
    for f in &figs {
        assert!(f.title.contains("seed-2013, udds, hvc_ecu 9.9"), "{}", f.title);
        // an x-y figure names its x axis; the bar chart names its bars
        assert!(!f.x_label.is_empty() || f.bars.iter().all(|b| !b.label.is_empty()), "{}", f.file);
        assert!(f.y_label.contains('('), "{}: y label with a unit: {}", f.file, f.y_label);
    }
    let by = |name: &str| figs.iter().find(|f| f.file == name).unwrap();
    let mph = 20.0 * MPS_TO_MPH;
    fits(by("01_speed").x_range, 0.0, 10.0, "speed x");
    // UDDS stands still for its first 20 s: its EPA band is -2..2 mph,
    // and the synthetic speed leaves it (every such sample is marked)
    fits(by("01_speed").y_range, -2.0, mph, "speed y");
    let out = by("01_speed").series.iter().find(|s| s.label.starts_with("outside the band")).unwrap();
    let expected = r.get("sensors.vehicle_speed_mps").iter().filter(|v| **v * MPS_TO_MPH > 2.0 + 1e-9).count();
    assert_eq!(out.points.len(), expected);
    fits(by("02_engine_torque").y_range, 0.0, 110.0, "engine torque y");
    // SOC: the data 62..66 % and the 60 / 70 % limits
    fits(by("03_soc").y_range, 60.0, 70.0, "soc y");
    fits(by("04_mg2_speed").y_range, -3000.0, 1000.0, "mg2 y");
    fits(by("05_mg1_speed").y_range, -500.0, 500.0, "mg1 y");
    fits(by("07_engine_mg1_speed").y_range, -500.0, 2000.0, "engine/mg1 y");
    // the maps span their axes, the operating points lie inside
    let e = &r.vehicle.spec.engine;
    let b = by("08_engine_bsfc");
    fits(b.x_range, 0.0_f64.min(e.bsfc_speed_rpm[0]), *e.bsfc_speed_rpm.last().unwrap(), "bsfc x");
    let pts = &b.series.iter().find(|s| s.kind == Kind::Points).unwrap().points;
    assert!(!pts.is_empty() && pts.iter().all(|p| (p.0 - 2000.0).abs() < 1e-6 && p.1 == 100.0));
    let m = by("09_mg2_efficiency");
    let mg2 = &r.vehicle.spec.mg2;
    fits(m.x_range, -mg2.max_speed_rpm, mg2.max_speed_rpm, "mg2 map x");
    fits(m.y_range, -mg2.max_torque_nm, mg2.max_torque_nm, "mg2 map y");
    let h = m.heat.as_ref().unwrap();
    let eff: Vec<f64> = h.values.iter().flatten().cloned().filter(|v| v.is_finite()).collect();
    assert!(eff.iter().all(|v| *v > 0.0 && *v <= 100.0) && eff.iter().any(|v| *v > 85.0));
    // the energy bars are the summary's, in MJ
    let en = by("11_energy");
    let seg = |bar: &str, l: &str| {
        en.bars.iter().find(|b| b.label == bar).unwrap().segments.iter().find(|s| s.0 == l).unwrap().1
    };
    assert_eq!(seg("sources", "fuel"), 2.5);
    assert_eq!(seg("sources", "battery discharged"), 0.0);
    assert_eq!(seg("where it went", "battery charged"), 0.1);
    assert_eq!(seg("where it went", "engine"), 1.4);
    // both bars stand as high as the sources
    let height = |b: &Bar| b.segments.iter().map(|s| s.1).sum::<f64>();
    assert!((height(&en.bars[0]) - 2.5).abs() < 1e-12 && (height(&en.bars[1]) - 2.5).abs() < 1e-12);
    fits(en.y_range, 0.0, 2.5, "energy y");
}

#[test]
fn a_second_run_is_overlaid_in_its_own_colour() {
    let a = synthetic();
    let mut b = synthetic();
    b.label = "other run".into();
    let f = speed(&[&a, &b]);
    assert!(f.title.contains(" vs other run"));
    let speeds: Vec<&Series> = f.series.iter().filter(|s| s.label.starts_with("vehicle speed")).collect();
    assert_eq!(speeds.len(), 2);
    assert_ne!(speeds[0].color, speeds[1].color);
    assert!(speeds[1].label.contains("other run"));
}

#[test]
fn thinning_keeps_every_extreme() {
    let pts: Vec<(f64, f64)> =
        (0..100_000).map(|i| (i as f64, if i == 77_777 { 9.0 } else { (i % 7) as f64 })).collect();
    let t = thin(pts);
    assert!(t.len() <= MAX_POINTS + 2);
    assert!(t.iter().any(|p| p.1 == 9.0) && t.iter().any(|p| p.1 == 0.0));
    assert!(t.windows(2).all(|w| w[0].0 < w[1].0));
}
